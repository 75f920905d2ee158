"""NumPy reference evaluation of a symbolic plant's controllers (SPEC §8.3, §8.6).

The readable reference that the Rust evaluator of a plant's program is held
to, written independently of the program: the Lie terms are SymPy expressions
lambdified with ``modules="numpy"``, evaluated in plain loops, and the
channels of each variant (SPEC §2) come from

- ``exact``: the lambdified analytic partials of each atom;
- ``pml``: one :class:`pmlrs.numpy_reference.pml.PmlModel` per atom whose outputs
  are the atom's analytic channels sampled at its vertices (derivative PML
  models, SPEC §1.5);
- ``pml-cellwise``: one PmlModel per atom of its value; a channel is the
  cell-wise partial of that model (SPEC §1.4): 0 when it repeats an axis, the
  product of the multilinear slopes along its axes otherwise.

The tracking law is :func:`pmlrs.numpy_reference.lie.tracking_control`;
:func:`simulate` is a plain RK4 closed loop (SPEC §6) for tests.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike, NDArray

from ..numpy_reference.lie import LieTerms, check_gains, tracking_control
from ..numpy_reference.pml import PmlModel
from ..numpy_reference.primitives import VARIANTS
from .derive import atom_vertex_points, check_atom_tables
from .grid import Grid, as_grid
from .plant import SymbolicPlant
from .program import check_program
from .tape import evaluate_tape

__all__ = [
    "ReferenceController",
    "ProgramController",
    "lie_terms",
    "control",
    "simulate",
    "Trajectory",
    "cellwise_partial",
    "symbolic_reference",
]


def cellwise_partial(model: PmlModel, point: ArrayLike, axes: Sequence[int]) -> NDArray[np.float64]:
    """The cell-wise partial of ``model`` along the distinct ``axes`` at ``point`` (SPEC §1.4).

    ``Σ_c Π_{k∉axes} ω_k Π_{k∈axes} (2 c_k - 1)/Δ_k · V[σ + c]`` over the
    corners of the point's cell; a repeated axis gives 0 (the model is
    multilinear). Returns one value per model output.
    """
    axes = list(axes)
    if len(set(axes)) != len(axes):
        return np.zeros(model.n_outputs)
    sigma, t = model.cell(np.asarray(point, dtype=np.float64))
    if np.any(sigma < 0):
        return np.full(model.n_outputs, np.nan)
    table = model.values if not model.is_scalar else model.values[..., np.newaxis]
    total = np.zeros(model.n_outputs)
    for corner in itertools.product((0, 1), repeat=model.ndim):
        factor = 1.0
        for k, c in enumerate(corner):
            if k in axes:
                d = model.axes[k]
                factor *= (2 * c - 1) / (d[sigma[k] + 1] - d[sigma[k]])
            else:
                factor *= t[k] if c else 1.0 - t[k]
        total = total + factor * table[tuple(int(s) + c for s, c in zip(sigma, corner))]
    return total


def _resolve_grids(plant: SymbolicPlant, grids: Mapping[str, Grid | ArrayLike] | None) -> list[Grid]:
    """The plant's grids with ``grids`` overriding some coordinates by name
    (plain vertices keep the coordinate's boundary policy)."""
    own = plant.grids
    if grids is None:
        return list(own.values())
    if not isinstance(grids, Mapping):
        raise TypeError(f"grids must be a mapping {{coordinate name: Grid or vertices}}, got {type(grids).__name__}")
    for name in grids:
        if name not in own:
            raise ValueError(f"grids: unknown coordinate {name!r}; the PML coordinates are {tuple(own)}")
    return [as_grid(grids[name], f"grids[{name!r}]", g.boundary) if name in grids else g for name, g in own.items()]


class ReferenceController:
    """The tracking controller of a symbolic plant, in NumPy (SPEC §2, §5, §8.3).

    Parameters
    ----------
    plant : SymbolicPlant
    variant : {"exact", "pml", "pml-cellwise"}, default "pml"
    grids : mapping of str to Grid or array_like, optional
        Overrides of the plant's PML grids by coordinate name.
    gains : sequence of array_like, optional
        Per output ``F_i`` (length ``r_i``); default LQR (Q = I, R = 1).
    """

    def __init__(
        self,
        plant: SymbolicPlant,
        variant: str = "pml",
        grids: Mapping[str, Grid | ArrayLike] | None = None,
        gains: Sequence[ArrayLike] | None = None,
    ) -> None:
        if not isinstance(plant, SymbolicPlant):
            raise TypeError(f"plant must be a SymbolicPlant, got {type(plant).__name__}")
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
        self.plant = plant
        self.variant = variant
        self.gains = check_gains(gains, plant.relative_degrees)
        system, derivation = plant._system, plant._derivation
        self._system, self._derivation = system, derivation
        self.grids = _resolve_grids(plant, grids)
        if grids is not None:
            check_atom_tables(system, derivation, self.grids)
        X, P, C = list(system.states), list(system.parameters), list(derivation.channel_symbols)
        self._p = np.asarray(system.parameter_values, dtype=np.float64)
        flat = [e for chain in derivation.eta for e in chain] + list(derivation.b) + [e for row in derivation.A for e in row]
        self._lie = sp.lambdify(X + P + C, flat, modules="numpy")
        self._rhs = sp.lambdify(X + list(system.inputs) + P, list(system.dynamics), modules="numpy")
        self._channel_exprs = sp.lambdify(X + P, list(derivation.channel_expressions), modules="numpy")
        # per atom: its state indices and channel range
        self._atoms = []
        start = 0
        for atom, axes in enumerate(derivation.atom_axes):
            partials = [q for a, q in derivation.channels if a == atom]
            self._atoms.append(([system.coordinates[a] for a in axes], axes, partials, start))
            start += len(partials)
        self._models = [self._model(atom) for atom in range(len(self._atoms))] if variant != "exact" else []

    def _model(self, atom: int) -> PmlModel:
        """The atom's PML model: every channel (``pml``) or the value (``pml-cellwise``)."""
        states, axes, partials, start = self._atoms[atom]
        points = atom_vertex_points(self._system, axes, self.grids)
        count = len(partials) if self.variant == "pml" else 1
        columns = []
        for point in points:
            values = self._channel_exprs(*point, *self._p)
            columns.append([float(values[start + q]) for q in range(count)])
        shape = tuple(len(self.grids[a]) for a in axes)
        table = np.array(columns).reshape(shape + (count,))
        return PmlModel([self.grids[a].vertices for a in axes], table, [self.grids[a].boundary for a in axes])

    def channels(self, state: ArrayLike) -> NDArray[np.float64]:
        """The value of every channel at ``state`` with this variant's primitives."""
        X = np.asarray(state, dtype=np.float64)
        if self.variant == "exact":
            return np.array([float(v) for v in self._channel_exprs(*X, *self._p)])
        values: list[float] = []
        for (states, axes, partials, _), model in zip(self._atoms, self._models):
            z = X[states]
            if self.variant == "pml":
                values.extend(float(v) for v in model(z))
                continue
            for partial in partials:
                values.append(float(cellwise_partial(model, z, partial)[0]))
        return np.array(values)

    def lie_terms(self, state: ArrayLike) -> LieTerms:
        """The Lie terms ``η_j^(k)``, ``b``, ``A`` at ``state`` (SPEC §5, §8.2 item 3)."""
        X = np.asarray(state, dtype=np.float64)
        if X.shape != (self.plant.n_states,):
            raise ValueError(f"state must have shape ({self.plant.n_states},), got {X.shape}")
        flat = [float(v) for v in self._lie(*X, *self._p, *self.channels(X))]
        degrees = self.plant.relative_degrees
        p = len(degrees)
        derivatives, k = [], 0
        for r in degrees:
            derivatives.append(np.array(flat[k : k + r]))
            k += r
        b = np.array(flat[k : k + p])
        A = np.array(flat[k + p :]).reshape(p, self.plant.n_inputs)
        return LieTerms(derivatives, b, A)

    def control(self, t: float, state: ArrayLike, reference_derivatives: Sequence[ArrayLike]) -> NDArray[np.float64]:
        """μ of the tracking law (SPEC §5) for the reference's derivatives
        ``(η_r,i, ..., η_r,i^(r_i))`` per output."""
        return tracking_control(self.lie_terms(state), reference_derivatives, self.gains, t, state)

    def rhs(self, state: ArrayLike, mu: ArrayLike) -> NDArray[np.float64]:
        """The exact extended plant ``dX/dt`` (lambdified)."""
        return np.array([float(v) for v in self._rhs(*np.asarray(state, float), *np.asarray(mu, float), *self._p)])


class ProgramController:
    """The Lie terms of a plant from its compiled program alone (SPEC §8.4).

    What the Rust core does with a program, in NumPy: the atoms' PML tables are
    the ``channels`` tape evaluated at every vertex of the atom's grid (with
    the program's parameters; the other states 0), and the ``lie`` tape is fed
    the channel values of the variant.

    Parameters
    ----------
    program : dict
        A program (validated with :func:`~pmlrs.symbolic.program.check_program`).
    variant : {"exact", "pml", "pml-cellwise"}, default "pml"
    gains : sequence of array_like, optional
        Per output ``F_i``; default LQR (Q = I, R = 1).
    """

    def __init__(self, program: Mapping, variant: str = "pml", gains: Sequence[ArrayLike] | None = None) -> None:
        check_program(program)
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
        self.program = program
        self.variant = variant
        self.relative_degrees = tuple(program["relative_degrees"])
        self.gains = check_gains(gains, self.relative_degrees)
        self._n = len(program["state_names"])
        self._m = len(program["input_names"])
        self._p = np.asarray(program["parameters"], dtype=np.float64)
        tapes = program["tapes"]
        self._atoms = []  # (states, channels, first global channel, model)
        start = 0
        for atom in program["atoms"]:
            coords = [program["coordinates"][c] for c in atom["coordinates"]]
            states = [c["state"] for c in coords]
            vertices = [np.asarray(c["vertices"], dtype=np.float64) for c in coords]
            boundary = [c["boundary"] if c["boundary"] == "extrapolate" else tuple(c["boundary"]) for c in coords]
            count = len(atom["channels"])
            model = None
            if variant != "exact":
                mesh = np.meshgrid(*vertices, indexing="ij")
                x = np.zeros((mesh[0].size, self._n))
                for state, g in zip(states, mesh):
                    x[:, state] = g.ravel()
                values = evaluate_tape(tapes["channels"], x=x, p=self._p)[:, start : start + count]
                if variant == "pml-cellwise":
                    values = values[:, :1]
                model = PmlModel(vertices, values.reshape(tuple(v.size for v in vertices) + (values.shape[1],)), boundary)
            self._atoms.append((states, atom["channels"], start, model))
            start += count

    def channels(self, state: ArrayLike) -> NDArray[np.float64]:
        """The value of every channel at ``state`` with this variant's primitives."""
        X = np.asarray(state, dtype=np.float64)
        if self.variant == "exact":
            return evaluate_tape(self.program["tapes"]["channels"], x=X, p=self._p)
        values: list[float] = []
        for states, channels, _, model in self._atoms:
            assert model is not None  # built for the PML variants
            z = X[states]
            if self.variant == "pml":
                values.extend(np.atleast_1d(model(z)).tolist())
            else:
                values.extend(float(cellwise_partial(model, z, channel)[0]) for channel in channels)
        return np.array(values)

    def lie_terms(self, state: ArrayLike) -> LieTerms:
        """``η_j^(k)``, ``b`` and ``A`` at ``state``, from the ``lie`` tape."""
        X = np.asarray(state, dtype=np.float64)
        if X.shape != (self._n,):
            raise ValueError(f"state must have shape ({self._n},), got {X.shape}")
        flat = evaluate_tape(self.program["tapes"]["lie"], x=X, p=self._p, c=self.channels(X))
        p = len(self.relative_degrees)
        derivatives, k = [], 0
        for r in self.relative_degrees:
            derivatives.append(flat[k : k + r].copy())
            k += r
        return LieTerms(derivatives, flat[k : k + p].copy(), flat[k + p :].reshape(p, self._m).copy())

    def control(self, t: float, state: ArrayLike, reference_derivatives: Sequence[ArrayLike]) -> NDArray[np.float64]:
        """μ of the tracking law (SPEC §5)."""
        return tracking_control(self.lie_terms(state), reference_derivatives, self.gains, t, state)


def lie_terms(
    plant: SymbolicPlant, variant: str, state: ArrayLike, grids: Mapping[str, Grid | ArrayLike] | None = None
) -> LieTerms:
    """One-shot ``ReferenceController(plant, variant, grids).lie_terms(state)``."""
    return ReferenceController(plant, variant, grids).lie_terms(state)


def control(
    plant: SymbolicPlant,
    variant: str,
    t: float,
    state: ArrayLike,
    reference_derivatives: Sequence[ArrayLike],
    grids: Mapping[str, Grid | ArrayLike] | None = None,
    gains: Sequence[ArrayLike] | None = None,
) -> NDArray[np.float64]:
    """One-shot ``ReferenceController(plant, variant, grids, gains).control(t, state, ...)``."""
    return ReferenceController(plant, variant, grids, gains).control(t, state, reference_derivatives)


@dataclass(frozen=True)
class Trajectory:
    """A closed-loop run: samples at ``t``, states, controls μ, outputs and errors."""

    t: NDArray[np.float64]
    states: NDArray[np.float64]
    controls: NDArray[np.float64]
    outputs: NDArray[np.float64]
    reference: NDArray[np.float64]

    @property
    def errors(self) -> NDArray[np.float64]:
        """``e = η - η_r`` per sample and output."""
        return self.outputs - self.reference


def simulate(
    plant: SymbolicPlant,
    variant: str,
    reference_fn: Callable[[float], Sequence[ArrayLike]] | Any,
    x0: ArrayLike,
    dt: float,
    t_end: float,
    grids: Mapping[str, Grid | ArrayLike] | None = None,
    gains: Sequence[ArrayLike] | None = None,
) -> Trajectory:
    """Classic RK4 on the closed loop (SPEC §6), μ evaluated afresh at each stage.

    ``reference_fn(t)`` gives, per output i, ``(η_r,i, ..., η_r,i^(r_i))``; a
    reference object without a state of its own (``pmlrs.references.Ellipse()``,
    ``pmlrs.numpy_reference.references.ellipse_reference()``, ...) is accepted too and
    its ``derivatives(t)`` used. Samples at ``t_k = k dt`` for ``k dt <= t_end``.
    """
    if not callable(reference_fn) and hasattr(reference_fn, "derivatives"):
        reference_fn = reference_fn.derivatives
    ctrl = ReferenceController(plant, variant, grids, gains)
    count = int(np.floor(t_end / dt + 1e-9))
    X = np.array(x0, dtype=np.float64)
    output = sp.lambdify(list(plant._system.states) + list(plant._system.parameters), list(plant._system.outputs), modules="numpy")

    def closed_loop(t: float, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        mu = ctrl.control(t, X, reference_fn(t))
        return ctrl.rhs(X, mu), mu

    ts, states, controls, outputs, refs = [], [], [], [], []
    for k in range(count + 1):
        t = k * dt
        k1, mu = closed_loop(t, X)
        ts.append(t)
        states.append(X.copy())
        controls.append(mu)
        outputs.append([float(v) for v in output(*X, *ctrl._p)])
        refs.append([float(np.asarray(d)[0]) for d in reference_fn(t)])
        if k == count:
            break
        k2, _ = closed_loop(t + dt / 2, X + dt / 2 * k1)
        k3, _ = closed_loop(t + dt / 2, X + dt / 2 * k2)
        k4, _ = closed_loop(t + dt, X + dt * k3)
        X = X + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return Trajectory(np.array(ts), np.array(states), np.array(controls), np.array(outputs), np.array(refs))


def symbolic_reference(
    t: sp.Symbol, exprs: Sequence[sp.Expr], orders: Sequence[int]
) -> Callable[[float], list[NDArray[np.float64]]]:
    """A reference ``η_r(t)`` given by SymPy expressions of ``t`` (SPEC §8.5):
    returns ``reference_fn(t) -> [(η_r,i, ..., η_r,i^(orders[i])) per output]``."""
    if len(exprs) != len(orders):
        raise ValueError(f"one order per expression: got {len(exprs)} expressions and {len(orders)} orders")
    columns = []
    for e, r in zip(exprs, orders):
        e = sp.sympify(e)
        derivatives = [e]
        for _ in range(r):
            derivatives.append(sp.diff(derivatives[-1], t))
        columns.append(sp.lambdify([t], derivatives, modules="numpy"))

    def reference_fn(time: float) -> list[NDArray[np.float64]]:
        return [np.array([float(v) for v in f(time)]) for f in columns]

    return reference_fn
