"""Least-squares fits of PML vertex values to scattered samples (SPEC §1.6).

Call it as :meth:`pmlrs.PmlModel.fit`, which converts the arguments and checks the
grid. This module checks the samples and solves the sparse normal equations
``(WᵀW + λ DᵀD) V = Wᵀv``. The rows of ``W`` come from the Rust core
(:func:`pmlrs._core.interpolation_weights`), with the cell lookup and weights the
model evaluates with, so the fitted model reproduces the fit at every sample.
"""

from __future__ import annotations

import functools
import itertools
import math
import operator
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sparse
import scipy.sparse.linalg as sparse_linalg
from numpy.typing import NDArray

from pmlrs._core import PmlError, PmlModel, interpolation_weights

__all__ = ["FitReport", "UnconstrainedVerticesWarning", "DroppedSamplesWarning", "SINGULAR_PIVOT"]

#: A pivot of the normal matrix's factorisation below this fraction of its diagonal
#: entry makes the system numerically singular, an error (SPEC §1.6).
SINGULAR_PIVOT = 1e-10

#: The most floating-point operations, and entries, that :func:`_factor_cost` may
#: estimate for factoring the normal matrix: about a minute, and 3 GiB; a larger
#: grid is refused before anything is built (SPEC §1.6).
MAX_FACTOR_FLOPS = 1e11
MAX_FACTOR_ENTRIES = 1 << 28

#: Vertices a message names before "and N more".
_NAMED = 8
#: Unknowns of a box that :func:`_dissected` factors whole.
_LEAF = 64


class UnconstrainedVerticesWarning(UserWarning):
    """A fit with vertices no sample constrains: the roughness penalty alone sets them (SPEC §1.6)."""


class DroppedSamplesWarning(UserWarning):
    """A fit left out samples with a NaN value (``nan_policy="omit"``, SPEC §1.6)."""


@dataclass(frozen=True)
class FitReport:
    """What a fit used and how closely the fitted model matches it (SPEC §1.6).

    Returned by ``PmlModel.fit(..., full_output=True)``.

    Attributes
    ----------
    residual_rms, residual_max : float
        Root mean square and largest magnitude of ``m(p_s) - v_s`` over the samples
        used and every output, with ``m`` the fitted model.
    n_samples : int
        The samples used.
    n_dropped : int
        The samples left out for a NaN value (``nan_policy="omit"``).
    unconstrained : tuple of tuple of int
        The index tuples (into the vertex table, C order) of the vertices no sample
        constrains; a periodic seam vertex is listed at both ends of its axis.
    """

    residual_rms: float
    residual_max: float
    n_samples: int
    n_dropped: int
    unconstrained: tuple[tuple[int, ...], ...]


def _fit(
    points: NDArray[np.float64],
    values: NDArray[np.float64],
    axes: tuple[NDArray[np.float64], ...],
    boundary: list[object],
    smoothing: float,
    nan_policy: str,
    full_output: bool,
) -> PmlModel | tuple[PmlModel, FitReport]:
    """:meth:`pmlrs.PmlModel.fit` (see its docstring) on float64 ``points`` and
    ``values`` and the checked grid ``axes``, ``boundary``."""
    if nan_policy not in ("omit", "raise"):
        raise PmlError(f"nan_policy: expected 'omit' or 'raise', got {nan_policy!r}")
    if not (np.isfinite(smoothing) and smoothing >= 0):
        raise PmlError(f"smoothing: must be finite and >= 0, got {smoothing!r}")
    points = _sample_points(points, len(axes))
    scalar = values.ndim == 1
    samples = _sample_values(values, points.shape[0])
    fold, shape = _unknowns(axes, boundary)
    _check_size(shape)
    vertices, weights = interpolation_weights(axes, points, boundary)  # checks the points
    vertices = vertices.view(np.int64)  # uint64 indices below 2^31, so the same bits
    nan = np.isnan(samples).any(axis=1)
    dropped = int(np.count_nonzero(nan))
    if dropped:
        first = int(np.flatnonzero(nan)[0])
        if nan_policy == "raise":
            raise PmlError(
                f"values: sample {first} is NaN (nan_policy='raise'); "
                f"drop it, or pass nan_policy='omit' to leave NaN samples out"
            )
        if dropped == nan.size:
            raise PmlError(f"values: all {dropped} samples are NaN; nothing to fit")
        warnings.warn(
            f"PmlModel.fit: left out {dropped} of {nan.size} samples whose value is NaN "
            f"(the first is sample {first})",
            DroppedSamplesWarning,
            stacklevel=2,
        )
        keep = ~nan
        points, samples, vertices, weights = points[keep], samples[keep], vertices[keep], weights[keep]

    unknowns = int(np.prod(shape))
    count = len(samples)
    columns = fold[vertices]  # W's nonzero columns, row by row
    free = np.bincount(columns.ravel(), weights=np.abs(weights.ravel()), minlength=unknowns) == 0
    table_shape = tuple(d.size for d in axes)
    unconstrained = tuple(tuple(int(i) for i in v) for v in np.argwhere(free[fold].reshape(table_shape)))
    if smoothing == 0:
        if count < unknowns:
            raise PmlError(
                f"PmlModel.fit: {count} samples cannot determine {unknowns} vertex values "
                f"without a roughness penalty; pass smoothing > 0 (SPEC §1.6) or at least "
                f"{unknowns} samples"
            )
        if unconstrained:
            raise PmlError(
                f"PmlModel.fit: no sample constrains {_vertices(unconstrained)}, so the least-squares "
                f"system is singular; pass smoothing > 0 to let the roughness penalty set them "
                f"(SPEC §1.6), or add samples in the cells next to them"
            )
    elif unconstrained:
        warnings.warn(
            f"PmlModel.fit: no sample constrains {_vertices(unconstrained)}; the roughness "
            f"penalty alone sets them (SPEC §1.6)",
            UnconstrainedVerticesWarning,
            stacklevel=2,
        )

    normal, rhs = _normal_equations(vertices, weights, columns, samples, fold, unknowns)
    if smoothing > 0:
        normal = normal + smoothing * _roughness(axes, boundary)
    solution = _solve(sparse.csc_array(normal), rhs, shape, smoothing)
    table = solution[fold].reshape(table_shape + (samples.shape[1],))
    model = PmlModel(axes, table[..., 0] if scalar else table, boundary)
    if not full_output:
        return model
    residual = np.asarray(model(points)).reshape(count, -1) - samples
    report = FitReport(
        residual_rms=float(np.sqrt(np.mean(residual**2))),
        residual_max=float(np.max(np.abs(residual))),
        n_samples=count,
        n_dropped=dropped,
        unconstrained=unconstrained,
    )
    return model, report


def _sample_points(points: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    """``points`` as ``(S, N)``, refusing other shapes and S = 0."""
    if points.ndim == 1 and n == 1:
        points = points[:, np.newaxis]
    if points.ndim != 2 or points.shape[1] != n:
        raise PmlError(f"points: expected shape (S, {n}) for {n} axes, got {points.shape}")
    if points.shape[0] == 0:
        raise PmlError(f"points: no samples (shape {points.shape})")
    return points


def _sample_values(values: NDArray[np.float64], count: int) -> NDArray[np.float64]:
    """``values`` as ``(S, m)``, refusing other shapes and infinite entries."""
    if not (values.shape == (count,) or (values.ndim == 2 and values.shape[0] == count and values.shape[1] >= 1)):
        raise PmlError(f"values: expected shape ({count},) or ({count}, m) for {count} points, got {values.shape}")
    infinite = np.argwhere(np.isinf(values))
    if infinite.size:
        where = ", ".join(str(int(i)) for i in infinite[0])
        value = float(values[tuple(infinite[0])])
        raise PmlError(f"values[{where}] is not finite ({value!r}); only NaN samples can be left out")
    return values.reshape(count, -1)


def _unknowns(
    axes: Sequence[NDArray[np.float64]], boundary: Sequence[object]
) -> tuple[NDArray[np.int32], tuple[int, ...]]:
    """The unknown of each vertex (C order) and the unknowns' grid shape: on a periodic
    axis the last vertex is the first (SPEC §1.2's seam), so the axis has n_k - 1 unknowns."""
    per_axis = []
    for d, policy in zip(axes, boundary):
        index = np.arange(d.size)
        if _periodic(policy):
            index[-1] = 0
        per_axis.append(index)
    shape = tuple(int(index.max()) + 1 for index in per_axis)
    fold = np.ravel_multi_index(np.meshgrid(*per_axis, indexing="ij"), shape).ravel()
    # (A table has at most 2^31 vertices, so the indices fit in int32, as scipy prefers.)
    return fold.astype(np.int32), shape


def _check_size(shape: tuple[int, ...]) -> None:
    """Refuses a grid whose normal equations are too costly to factor (:func:`_factor_cost`)."""
    flops, entries = _factor_cost(shape)
    if flops > MAX_FACTOR_FLOPS or entries > MAX_FACTOR_ENTRIES:
        raise PmlError(
            f"PmlModel.fit: the normal equations of a grid of {math.prod(shape)} vertex values "
            f"(unknowns of shape {shape}) would take about {flops:.1e} floating-point operations and "
            f"{entries:.1e} factor entries to solve, more than the {MAX_FACTOR_FLOPS:.0e} and "
            f"{MAX_FACTOR_ENTRIES:.1e} allowed (SPEC §1.6); fit on fewer axes or fewer vertices per axis"
        )


def _factor_cost(shape: tuple[int, ...]) -> tuple[float, float]:
    """Estimated floating-point operations and entries (of L and U) of the normal matrix's
    sparse factors on the unknowns' grid ``shape``: a vertex is coupled to those that share a
    cell, so the factor costs what a nested dissection of the grid does (a
    one-vertex layer across the longest axis splits a box, :func:`_dissected`); a
    2 × … × 2 grid is one dense block."""
    flops, entries = _dissected(tuple(shape), (0,) * len(shape))
    return flops, 2 * entries  # L and U


@functools.lru_cache(maxsize=1 << 12)
def _dissected(sizes: tuple[int, ...], sides: tuple[int, ...]) -> tuple[float, float]:
    """:func:`_factor_cost` of a box of ``sizes`` bordered by separators on ``sides[k]``
    of its two faces across axis k: each separator is a dense front of its own unknowns
    and those of the separators next to it, a small box a band."""
    total = math.prod(sizes)
    border = math.prod(m + e for m, e in zip(sizes, sides)) - total
    k = max(range(len(sizes)), key=sizes.__getitem__)
    if total <= _LEAF or sizes[k] < 3:  # a band two layers wide, or dense
        band = min(total, 2 * (total // sizes[k])) + border
        return float(total) * band**2, float(total) * band
    layer = total // sizes[k]
    inner = sides[:k] + (min(2, sides[k] + 1),) + sides[k + 1 :]
    below = sizes[:k] + ((sizes[k] - 1) // 2,) + sizes[k + 1 :]
    above = sizes[:k] + (sizes[k] - 1 - below[k],) + sizes[k + 1 :]
    (f1, e1), (f2, e2) = _dissected(below, inner), _dissected(above, inner)
    return f1 + f2 + float(layer) * (layer + border) ** 2, e1 + e2 + float(layer) * (layer + border)


def _normal_equations(
    vertices: NDArray[np.int64],
    weights: NDArray[np.float64],
    columns: NDArray[np.int32],
    samples: NDArray[np.float64],
    fold: NDArray[np.int32],
    unknowns: int,
) -> tuple[sparse.csc_array, NDArray[np.float64]]:
    """``WᵀW`` and ``Wᵀv`` on the unknowns (SPEC §1.6), where row s of W holds
    ``weights[s]`` in ``columns[s]``. A sample touches only its cell's 2^N corners, so
    ``WᵀW`` is one dense 2^N × 2^N block per occupied cell (:func:`_cell_blocks`),
    scattered onto the unknowns of the cell's corners."""
    cells, index = np.unique(vertices[:, 0], return_inverse=True)  # cells by their corner 0's vertex
    offsets = vertices[0] - vertices[0, 0]  # of each corner from corner 0, alike in every cell
    corners = fold[cells[:, np.newaxis] + offsets]  # (cells, 2^N) unknowns
    size = offsets.size
    rows = np.broadcast_to(corners[:, :, np.newaxis], (cells.size, size, size))
    cols = np.broadcast_to(corners[:, np.newaxis, :], (cells.size, size, size))
    blocks = _cell_blocks(index.reshape(-1), weights, cells.size)
    normal = sparse.csc_array((blocks.ravel(), (rows.ravel(), cols.ravel())), shape=(unknowns, unknowns))
    normal.eliminate_zeros()  # (blocks of samples on a cell face)
    rhs = np.empty((unknowns, samples.shape[1]))
    for output, v in enumerate(samples.T):
        rhs[:, output] = np.bincount(columns.ravel(), weights=(weights * v[:, np.newaxis]).ravel(), minlength=unknowns)
    return normal, rhs


def _cell_blocks(index: NDArray[np.intp], weights: NDArray[np.float64], cells: int) -> NDArray[np.float64]:
    """``Σ_s w_s w_sᵀ`` over the samples of each cell (``index[s]`` the cell of sample s):
    ``(cells, 2^N, 2^N)``. One matrix product per cell, or one pass over the samples
    per pair of corners (a, b) where those are fewer (many cells of few corners)."""
    size = weights.shape[1]
    blocks = np.empty((cells, size, size))
    if cells <= size * (size + 1) // 2:
        order = np.argsort(index, kind="stable")
        bounds = np.searchsorted(index[order], np.arange(cells + 1))
        by_cell = weights[order]
        for cell, (lo, hi) in enumerate(itertools.pairwise(bounds)):
            np.matmul(by_cell[lo:hi].T, by_cell[lo:hi], out=blocks[cell])
    else:
        by_corner = np.ascontiguousarray(weights.T)
        for a, b in itertools.combinations_with_replacement(range(size), 2):
            blocks[:, a, b] = blocks[:, b, a] = np.bincount(index, weights=by_corner[a] * by_corner[b], minlength=cells)
    return blocks


def _periodic(policy: object) -> bool:
    return isinstance(policy, tuple) and policy[0] == "periodic"


def _roughness(axes: Sequence[NDArray[np.float64]], boundary: Sequence[object]) -> sparse.csr_array:
    """``DᵀD`` of SPEC §1.6 on the unknowns (C order): ``Σ_k ⊗_j G_j`` with
    ``G_k = L_kᵀ diag(a_k) L_k`` (the weighted second differences along axis k) and
    ``G_j = diag(a_j)`` (the dual-cell widths) on the other axes."""
    factors = [_axis_roughness(d, _periodic(p)) for d, p in zip(axes, boundary)]
    terms = [
        functools.reduce(
            lambda left, right: sparse.kron(left, right, format="csr"),
            [along if j == k else sparse.diags_array(widths) for j, (widths, along) in enumerate(factors)],
        )
        for k in range(len(factors))
    ]
    return sparse.csr_array(functools.reduce(operator.add, terms))


def _axis_roughness(d: NDArray[np.float64], periodic: bool) -> tuple[NDArray[np.float64], sparse.csr_array]:
    """One axis's dual-cell widths ``a`` (per unknown) and ``Lᵀ diag(a) L``, where row i
    of L is the second divided difference at vertex i (SPEC §1.6)."""
    h = np.diff(d)
    if periodic:
        size = h.size  # the last vertex is the first
        below, above = np.roll(h, 1), h
        centres = np.arange(size)
    else:
        size = d.size
        below, above = np.concatenate([[0.0], h]), np.concatenate([h, [0.0]])
        centres = np.arange(1, size - 1)
    widths = (below + above) / 2
    if centres.size == 0:  # two vertices, not periodic: no second difference
        return widths, sparse.csr_array((size, size))
    hm, hp = below[centres], above[centres]
    scale = 2 / (hm + hp)
    rows = np.tile(np.arange(centres.size), 3)
    cols = np.concatenate([(centres - 1) % size, centres, (centres + 1) % size])
    data = np.concatenate([scale / hm, -scale * (1 / hm + 1 / hp), scale / hp])
    second = sparse.csr_array((data, (rows, cols)), shape=(centres.size, size))
    return widths, sparse.csr_array(second.T @ sparse.diags_array(widths[centres]) @ second)


def _solve(
    normal: sparse.csc_array, rhs: NDArray[np.float64], shape: tuple[int, ...], smoothing: float
) -> NDArray[np.float64]:
    """Solves the symmetric positive (semi)definite normal equations by a sparse LU with
    diagonal pivots (a Cholesky in effect); a pivot below :data:`SINGULAR_PIVOT` of its
    diagonal entry, or an exactly zero one, is an error naming the vertex."""
    try:
        lu = sparse_linalg.splu(
            normal, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
        )
    except RuntimeError:  # SuperLU: "Factor is exactly singular"
        raise _singular(None, shape, smoothing) from None
    # U's k-th pivot belongs to the unknown that the column permutation puts k-th.
    pivots = np.abs(lu.U.diagonal())[lu.perm_c]
    weak = np.flatnonzero(pivots <= SINGULAR_PIVOT * normal.diagonal())
    if weak.size:
        raise _singular(int(weak[0]), shape, smoothing)
    return lu.solve(rhs)


def _singular(unknown: int | None, shape: tuple[int, ...], smoothing: float) -> PmlError:
    near = "" if unknown is None else f" at vertex {tuple(int(i) for i in np.unravel_index(unknown, shape))}"
    given = "the samples and the roughness penalty do" if smoothing > 0 else "the samples do"
    # (a penalty so large that the samples' part rounds away leaves only its own null space)
    advice = ("add samples, or lower smoothing" if smoothing > 0 else "pass smoothing > 0 or add samples")
    return PmlError(
        f"PmlModel.fit: {given} not determine every vertex value (the normal equations are "
        f"singular{near}); {advice} (SPEC §1.6)"
    )


def _vertices(indices: tuple[tuple[int, ...], ...]) -> str:
    """``"vertices (0, 1), (2, 3) and 5 more"`` for a message."""
    named = ", ".join(str(v) for v in indices[:_NAMED])
    more = f" and {len(indices) - _NAMED} more" if len(indices) > _NAMED else ""
    noun = "vertex" if len(indices) == 1 else f"{len(indices)} vertices:"
    return f"{noun} {named}{more}"
