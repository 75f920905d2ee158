"""The tracking controller (SPEC §2, §5) and its Lie terms.

:class:`Controller` is the dynamic-feedback-linearizing tracking law of one
plant with the primitives of one variant (``"exact"``, ``"pml"``,
``"pml-cellwise"``). Its gains default to LQR of every output's integrator
chain (Q = I, R = 1), computed with scipy (:func:`pmlrs.gains.default_gains`)
and handed to the Rust core.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pmlrs import _core
from pmlrs._validate import as_plant, believed_plant, real, real_array
from pmlrs.gains import default_gains

if TYPE_CHECKING:
    from pmlrs.symbolic import SymbolicPlant

__all__ = ["Controller", "LieTerms", "VARIANTS"]

#: The controller variants of SPEC §2.
VARIANTS = ("exact", "pml", "pml-cellwise")

Gains = Union[Sequence[Union[ArrayLike, None]], Mapping[Union[int, str], ArrayLike], None]


@dataclass(frozen=True)
class LieTerms:
    """The Lie terms of one state (SPEC §5): ``eta^(r) = b + A mu``.

    Attributes
    ----------
    derivatives : list of ndarray
        One 1-D array per output i: ``(eta_i, eta_i', ..., eta_i^(r_i - 1))``.
    b : ndarray, shape (n_outputs,)
        The drift.
    A : ndarray, shape (n_outputs, n_inputs)
        The decoupling matrix.
    """

    derivatives: list[NDArray[np.float64]]
    b: NDArray[np.float64]
    A: NDArray[np.float64]

    @property
    def relative_degrees(self) -> tuple[int, ...]:
        """``r_i = len(derivatives[i])``."""
        return tuple(len(d) for d in self.derivatives)

    def __eq__(self, other: object) -> bool:
        """Equal terms, entry by entry (the generated ``==`` compared arrays and raised)."""
        if not isinstance(other, LieTerms):
            return NotImplemented
        return (self.relative_degrees == other.relative_degrees
                and all(np.array_equal(a, b) for a, b in zip(self.derivatives, other.derivatives))
                and np.array_equal(self.b, other.b) and np.array_equal(self.A, other.A))

    __hash__ = None  # type: ignore[assignment]  # mutable arrays: not hashable


def _resolve_gains(gains: Gains, plant: _core.Plant) -> list[NDArray[np.float64]]:
    """Per-output gains: the defaults with the given outputs overridden."""
    resolved = default_gains(list(plant.relative_degrees))
    if gains is None:
        return resolved
    names = plant.output_names
    if isinstance(gains, Mapping):
        for key, value in gains.items():
            index = names.index(key) if isinstance(key, str) and key in names else key
            if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or not 0 <= index < len(names):
                raise _core.ControlError(
                    f"gains: unknown output {key!r}; expected an index < {len(names)} or one of {names}"
                )
            resolved[int(index)] = real_array(value, f"gains[{key!r}]")
        return resolved
    if isinstance(gains, (str, bytes)) or not isinstance(gains, (Sequence, np.ndarray)):
        raise TypeError(f"gains must be a sequence or mapping of 1-D arrays, got {type(gains).__name__}")
    if len(gains) != len(names):
        raise _core.ControlError(f"gains must give one array per output ({len(names)}), got {len(gains)}")
    return [resolved[i] if g is None else real_array(g, f"gains[{i}]") for i, g in enumerate(gains)]


def _vertex_overrides(grids: Mapping[str, Any] | None, plant: _core.Plant) -> dict[str, Any] | None:
    """``grids`` with each :class:`pmlrs.Grid` replaced by its vertices, its boundary the
    coordinate's own (SPEC §8.1); anything else is left for the core to check."""
    if grids is None or not isinstance(grids, Mapping):
        return grids  # type: ignore[return-value]
    from pmlrs.symbolic.grid import Grid

    coordinates = plant.pml_coordinates
    out = {}
    for name, grid in grids.items():
        if isinstance(grid, Grid) and name in coordinates:
            expected = coordinates[name][0]
            if grid.boundary != expected:
                raise _core.ControlError(
                    f"grids[{name!r}]: a Grid with boundary {grid.boundary!r}, but the {plant.name}'s "
                    f"coordinate {name!r} has {expected!r}; pass a Grid with that boundary, or the vertices"
                )
            grid = grid.vertices
        out[name] = grid
    return out


class Controller:
    """A dynamic-feedback-linearizing tracking controller (SPEC §5).

    Parameters
    ----------
    plant : Tricycle, Quadrotor or SymbolicPlant
        The plant the controller models (its parameters enter the primitives);
        a :class:`pmlrs.SymbolicPlant` is compiled (SPEC §8.4).
    variant : {"exact", "pml", "pml-cellwise"}, default "pml"
        What supplies the primitive functions and their derivatives (SPEC §2):
        the analytic ones, PML models with derivative PML models, or PML models
        with their cell-wise derivatives.
    grids : mapping of str to array_like or Grid, optional
        Vertex overrides of the PML grids by coordinate (``plant.pml_coordinates``
        names them; a :class:`pmlrs.Grid` with the coordinate's own boundary gives
        its vertices): tricycle ``"theta"`` (periodic, must span 2 pi) and ``"w"``;
        quadrotor ``"psi"`` (periodic, must span 2 pi), ``"theta"``, ``"phi"``.
        The plant's default grids otherwise.
    gains : sequence or mapping, optional
        ``F_i`` of length ``r_i`` per output (``F_i[k]`` multiplies ``e_i^(k)``):
        a sequence with one entry per output (``None`` keeps an output's
        default) or a mapping from output index or name to its gains. The
        default is LQR with Q = I, R = 1 (:func:`pmlrs.gains.default_gains`).

    Raises
    ------
    ControlError
        An unknown variant or grid coordinate, a bad grid, gains of the wrong
        length or not finite.
    TypeError
        ``plant`` is not a plant.

    Examples
    --------
    >>> import pmlrs
    >>> ctrl = pmlrs.Controller(pmlrs.Tricycle(), variant="pml")
    >>> terms = ctrl.lie_terms([5.0, 0.0, 1.5707963, 0.0, 2.5, 0.0])
    >>> terms.A.shape
    (2, 2)
    """

    def __init__(
        self,
        plant: _core.Plant | SymbolicPlant,
        variant: str = "pml",
        grids: Mapping[str, ArrayLike] | None = None,
        gains: Gains = None,
    ) -> None:
        plant = as_plant(plant, "plant")
        if not isinstance(variant, str):
            raise TypeError(f"variant must be a string, got {variant!r}")
        self._grids = _vertex_overrides(grids, plant)
        self._core = _core.Controller(plant, variant, self._grids, _resolve_gains(gains, plant))

    @property
    def plant(self) -> _core.Plant:
        """The plant the controller models."""
        return self._core.plant

    @property
    def variant(self) -> str:
        """``"exact"``, ``"pml"`` or ``"pml-cellwise"``."""
        return self._core.variant

    @property
    def gains(self) -> list[NDArray[np.float64]]:
        """The gains ``F_i`` of every output."""
        return self._core.gains

    @property
    def grids(self) -> dict[str, NDArray[np.float64]] | None:
        """The PML vertex grids by coordinate; ``None`` for the exact variant."""
        return self._core.grids

    @functools.cached_property
    def _recorded(self) -> tuple[dict[str, float], tuple[tuple[float, ...], ...], dict[str, tuple[float, ...]] | None]:
        """The model's parameters, the gains and the grids as plain numbers, as every result
        records them: read once (a controller does not change; the getters build arrays)."""
        grids = self.grids
        return (
            dict(self.plant.parameters),
            tuple(tuple(g.tolist()) for g in self.gains),
            None if grids is None else {k: tuple(v.tolist()) for k, v in grids.items()},
        )

    @property
    def relative_degrees(self) -> tuple[int, ...]:
        """Relative degree of every output."""
        return self.plant.relative_degrees

    def lie_terms(self, state: ArrayLike) -> LieTerms:
        """The Lie terms at ``state`` from this controller's primitives.

        Parameters
        ----------
        state : array_like, shape (n_states,)

        Returns
        -------
        LieTerms

        Raises
        ------
        ControlError
            ``state`` of the wrong length or not finite.
        """
        derivatives, b, A = self._core.lie_terms(state)
        return LieTerms(list(derivatives), b, A)

    def control(
        self,
        t: float,
        state: ArrayLike,
        reference: _core.Reference | Sequence[ArrayLike],
        reference_state: ArrayLike | None = None,
    ) -> NDArray[np.float64]:
        """The tracking control ``mu = A^-1 (v - b)`` at time ``t`` (SPEC §5).

        Parameters
        ----------
        t : float
        state : array_like, shape (n_states,)
            The plant state.
        reference : Reference or sequence of array_like
            A reference object, or per output ``(eta_r,i, ..., eta_r,i^(r_i))``.
        reference_state : array_like, optional
            The reference model's state (a reference object only); default its
            initial state.

        Returns
        -------
        ndarray, shape (n_inputs,)

        Raises
        ------
        SingularControlError
            ``|det A| < 1e-9`` or a non-finite A, b or mu; its ``t``, ``det``
            and ``state`` say where.
        ControlError
            Arrays of the wrong length or a non-finite state.
        """
        t = real("t", t)
        if isinstance(reference, _core.Reference):
            _core.check_reference(reference, self.plant)
            supplied = reference.derivatives(t, reference_state)
            derivatives = [d[: r + 1] for d, r in zip(supplied, self.relative_degrees)]
        elif reference_state is not None:
            raise TypeError("reference_state needs a reference object, not derivative arrays")
        else:
            derivatives = self._derivative_arrays(reference)
        return self._core.control(t, state, np.concatenate(derivatives))

    def _derivative_arrays(self, reference: Sequence[ArrayLike]) -> list[NDArray[np.float64]]:
        degrees = self.relative_degrees
        if isinstance(reference, (str, bytes)) or not isinstance(reference, (Sequence, np.ndarray)):
            raise TypeError(
                f"reference must be a Reference or a sequence of derivative arrays, got {type(reference).__name__}"
            )
        if len(reference) != len(degrees):
            raise _core.ControlError(
                f"reference must give one array per output ({len(degrees)}) of eta_r^(k), k = 0..r_i"
            )
        arrays = [real_array(d, f"reference[{i}]") for i, d in enumerate(reference)]
        for i, (d, r) in enumerate(zip(arrays, degrees)):
            if d.shape != (r + 1,):
                raise _core.ControlError(f"reference[{i}] must have shape ({r + 1},), got {d.shape}")
        return arrays

    @property
    def _default_gains(self) -> bool:
        """Whether the gains are the defaults of SPEC §5 (LQR, Q = I, R = 1)."""
        defaults = default_gains(list(self.relative_degrees))
        return all(np.array_equal(g, d) for g, d in zip(self.gains, defaults))

    def _reconfigured(
        self, believed: Mapping[str, float] | None = None, gains: Gains = None
    ) -> Controller:
        """This controller's variant and grids, its model with the ``believed`` parameters
        (model mismatch) and with ``gains`` (integral action's); itself when neither is given."""
        if believed is None and gains is None:
            return self
        model = self.plant if believed is None else believed_plant(self.plant, believed)
        return Controller(model, self.variant, self._grids, self.gains if gains is None else gains)

    def __reduce__(self) -> tuple[Any, ...]:
        return (Controller, (self.plant, self.variant, self._grids, self.gains))

    def __repr__(self) -> str:
        return f"Controller({self.plant!r}, variant={self.variant!r})"
