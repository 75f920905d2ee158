"""What pmlrs derives from a symbolic plant (SPEC §8.2–§8.3).

From the validated definition (:class:`System`) this module finds

1. the extended affine system ``Ẋ = f(X) + g(X) μ`` (with an error naming the
   state equation and input that enters non-affinely),
2. the atoms and, with the atoms as unknown functions, the Lie terms
   ``η_j^(k) = L_f^k h_j`` (k < r_j), ``b_j = L_f^{r_j} h_j`` and
   ``A_j = L_g L_f^{r_j - 1} h_j``, written in terms of channel symbols,
3. the relative degrees, by the "≢ 0" test: structurally zero, or
   numerically zero at 32 seeded random points of the grid box (unit boxes
   for the other states and the inputs) to a relative tolerance of 1e-12 of
   the expression's rounding magnitude (:func:`~pmlrs.symbolic.tape.tape_magnitude`),
4. the checks ``Σ r_j = n`` and "A nonsingular somewhere on the grid box".

Work is bounded: no ``simplify``; every derived expression is size-checked.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp

from .. import _core
from . import dag
from .atoms import AtomFinder, ChannelTable
from .errors import (
    AtomTableError,
    DecouplingError,
    ExpressionTooLargeError,
    NonAffineInputError,
    NonDifferentiableError,
    RelativeDegreeError,
    SymbolicPlantError,
    UnsupportedFunctionError,
)
from .grid import Grid
from .tape import UnsupportedExpression, compile_tape, evaluate_tape, tape_magnitude

__all__ = ["System", "Derivation", "derive", "ZERO_TOLERANCE", "SAMPLE_POINTS", "SAMPLE_SEED", "MAX_EXPRESSION_NODES"]

#: Relative tolerance of the numeric "≢ 0" test (SPEC §8.2 item 2).
ZERO_TOLERANCE = 1e-12
#: Number of random points of the numeric tests (SPEC §8.2 item 2).
SAMPLE_POINTS = 32
#: Seed of those points: derivation is deterministic.
SAMPLE_SEED = 20240810
#: A decoupling matrix whose row-scaled singular values have a ratio below this
#: at every sample point is singular on the grid box (SPEC §8.2 item 4).
SINGULAR_RATIO = 1e-10
#: Largest derived expression (distinct subexpressions) pmlrs compiles; the
#: quadrotor's largest Lie derivative has about 120.
MAX_EXPRESSION_NODES = 20_000


@dataclass(frozen=True)
class System:
    """A validated plant definition in pmlrs's internal (real) symbols, after
    the dynamic extension (SPEC §8.1)."""

    states: tuple[sp.Symbol, ...]
    inputs: tuple[sp.Symbol, ...]
    parameters: tuple[sp.Symbol, ...]
    parameter_values: tuple[float, ...]
    dynamics: tuple[sp.Expr, ...]
    outputs: tuple[sp.Expr, ...]
    coordinates: tuple[int, ...]  # state indices of the PML coordinates, ascending
    grids: tuple[Grid, ...]  # one per coordinate
    equation_labels: tuple[str, ...]  # "state equation 2 (theta)" per state
    output_labels: tuple[str, ...]  # "output 0 (x)" per output

    @property
    def loads(self) -> dict[sp.Symbol, tuple[str, int]]:
        """Tape loads of the states, inputs and parameters."""
        loads: dict[sp.Symbol, tuple[str, int]] = {s: ("x", i) for i, s in enumerate(self.states)}
        loads.update({s: ("u", i) for i, s in enumerate(self.inputs)})
        loads.update({s: ("p", i) for i, s in enumerate(self.parameters)})
        return loads


@dataclass
class Derivation:
    """Everything SPEC §8.2–§8.3 derives, in internal symbols."""

    drift: tuple[sp.Expr, ...]  # f(X), analytic
    input_matrix: tuple[tuple[sp.Expr, ...], ...]  # g(X), n × m, analytic
    relative_degrees: tuple[int, ...]
    atom_expressions: tuple[sp.Expr, ...]
    atom_axes: tuple[tuple[int, ...], ...]  # indices into System.coordinates
    channels: tuple[tuple[int, tuple[int, ...]], ...]  # (atom, local partial), global order
    channel_symbols: tuple[sp.Symbol, ...]
    channel_expressions: tuple[sp.Expr, ...]  # analytic partials
    eta: tuple[tuple[sp.Expr, ...], ...]  # per output, k = 0..r-1, in channel symbols
    b: tuple[sp.Expr, ...]
    A: tuple[tuple[sp.Expr, ...], ...]


def _check_size(e: sp.Expr, what: str) -> sp.Expr:
    if dag.size(e, MAX_EXPRESSION_NODES + 1) > MAX_EXPRESSION_NODES:
        raise ExpressionTooLargeError(
            f"{what} has more than {MAX_EXPRESSION_NODES} distinct subexpressions; pmlrs does not "
            "compile it (write the plant with fewer nested nonlinear terms, or choose other outputs)"
        )
    return e


class _Sampler:
    """The seeded random points of the numeric tests and the values there."""

    def __init__(self, system: System) -> None:
        rng = np.random.default_rng(SAMPLE_SEED)
        n, m = len(system.states), len(system.inputs)
        lo, hi = -np.ones(n), np.ones(n)
        for index, grid in zip(system.coordinates, system.grids):
            lo[index], hi[index] = grid.bounds
        self.x = rng.uniform(lo, hi, size=(SAMPLE_POINTS, n))
        self.u = rng.uniform(-1.0, 1.0, size=(SAMPLE_POINTS, m))
        self.p = np.asarray(system.parameter_values, dtype=np.float64)
        self.system = system
        self.loads = system.loads
        self._channel_values: dict[sp.Symbol, np.ndarray] = {}
        self._channel_expressions: dict[sp.Symbol, sp.Expr] = {}

    def has_channel(self, symbol: sp.Symbol) -> bool:
        return symbol in self._channel_expressions

    def register_channel(self, symbol: sp.Symbol, expression: sp.Expr) -> None:
        self._channel_expressions.setdefault(symbol, expression)

    def _channel(self, symbol: sp.Symbol) -> np.ndarray:
        values = self._channel_values.get(symbol)
        if values is None:
            tape = compile_tape([self._channel_expressions[symbol]], self.loads, shared=False)
            values = tape_magnitude(tape, x=self.x, p=self.p)[0][:, 0]
            self._channel_values[symbol] = values
        return values

    def evaluate(self, exprs: Sequence[sp.Expr], what: str) -> tuple[np.ndarray, np.ndarray]:
        """Values and rounding magnitudes of ``exprs`` at the points, shape (32, len)."""
        channels = list(self._channel_expressions)
        loads = dict(self.loads)
        loads.update({s: ("c", k) for k, s in enumerate(channels)})
        try:
            tape = compile_tape(exprs, loads, shared=False)
            # (a channel's own tape, e.g. the sign(θ) of Abs(θ)'s derivative, can fail as well)
            c = np.stack([self._channel(s) for s in channels], axis=-1) if channels else np.zeros((SAMPLE_POINTS, 0))
        except UnsupportedExpression as e:
            raise UnsupportedFunctionError(f"{what} uses {e.what}, which pmlrs cannot compile: {e.shown}") from None
        return tape_magnitude(tape, x=self.x, u=self.u, p=self.p, c=c)

    def all_zero(self, exprs: Sequence[sp.Expr], what: str) -> bool:
        """The "≡ 0" test of SPEC §8.2 item 2, for every expression of ``exprs``."""
        exprs = [e for e in exprs if e != 0]
        if not exprs:
            return True
        values, magnitudes = self.evaluate(exprs, what)
        for k, e in enumerate(exprs):
            value, magnitude = values[:, k], magnitudes[:, k]
            finite = np.isfinite(value) & np.isfinite(magnitude)
            if not finite.any():
                raise SymbolicPlantError(
                    f"{what} is not finite at any of the {SAMPLE_POINTS} sample points of the grid box, "
                    f"so pmlrs cannot decide whether it is zero: {e}"
                )
            if np.any(np.abs(value[finite]) > ZERO_TOLERANCE * magnitude[finite]):
                return False
        return True

    def is_zero(self, e: sp.Expr, what: str) -> bool:
        """The "≡ 0" test of SPEC §8.2 item 2."""
        return self.all_zero([e], what)


def split_affine(system: System, sampler: _Sampler) -> tuple[tuple[sp.Expr, ...], tuple[tuple[sp.Expr, ...], ...]]:
    """``f`` and ``g`` of ``Ẋ = f(X) + g(X) μ`` (SPEC §8.2 item 1)."""
    zero = {mu: sp.S.Zero for mu in system.inputs}
    inputs = set(system.inputs)
    drift, columns = [], []
    for i, F in enumerate(system.dynamics):
        label = system.equation_labels[i]
        row = []
        for j, mu in enumerate(system.inputs):
            d = sp.diff(F, mu)
            if d.free_symbols & inputs:
                for nu in sorted(d.free_symbols & inputs, key=lambda s: system.inputs.index(s)):
                    if not sampler.is_zero(sp.diff(d, nu), f"d²/d{mu}d{nu} of {label}"):
                        other = "" if nu == mu else f" (it multiplies the input {nu})"
                        raise NonAffineInputError(
                            f"{label} is not affine in the input {mu}{other}: d/d{mu} = {d} still "
                            f"depends on the inputs; after the dynamic extension every input must "
                            f"enter linearly (extend {mu} with extension={{{mu}: k}} if it is a "
                            f"physical input)"
                        )
            row.append(d.xreplace(zero))
        f = F.xreplace(zero)
        for e in (f, *row):
            if e.has(sp.nan, sp.zoo, sp.oo, -sp.oo):
                raise NonAffineInputError(
                    f"{label}: splitting it into drift and input terms at μ = 0 gives {e}; "
                    "write the equation so that it is defined at μ = 0"
                )
        drift.append(f)
        columns.append(tuple(row))
    return tuple(drift), tuple(columns)




def _partial(finder: AtomFinder, atom: int, partial: tuple[int, ...]) -> sp.Expr:
    """The analytic partial of atom ``atom`` along its local axes ``partial``."""
    e = finder.expressions[atom]
    if not partial:
        return e
    coords = finder.functions[atom].args
    d = sp.diff(e, *[coords[a] for a in partial])
    if d.has(sp.Derivative):
        raise NonDifferentiableError(
            f"SymPy cannot differentiate the atom a{atom} = {e} along "
            f"{', '.join(str(coords[a]) for a in partial)}: {d}"
        )
    return d


def derive(system: System) -> Derivation:
    """Run SPEC §8.2–§8.3 on a validated system.

    Raises
    ------
    NonAffineInputError, RelativeDegreeError, DecouplingError,
    NonDifferentiableError, UnsupportedFunctionError, AtomTableError,
    ExpressionTooLargeError
    """
    sampler = _Sampler(system)
    states = system.states
    n, m, p = len(states), len(system.inputs), len(system.outputs)
    drift, g_rows = split_affine(system, sampler)

    # atoms, as unknown functions of their coordinates (SPEC §8.3)
    coordinate_symbols = [states[i] for i in system.coordinates]
    finder = AtomFinder(coordinate_symbols, (*states, *system.inputs))
    dynamics_a = [finder.rewrite(F) for F in system.dynamics]
    outputs_a = [finder.rewrite(h) for h in system.outputs]
    zero = {mu: sp.S.Zero for mu in system.inputs}
    f_a = {s: F.xreplace(zero) for s, F in zip(states, dynamics_a)}
    f_a = {s: F for s, F in f_a.items() if F != 0}
    g_a = []  # m columns, as {state: component}
    for mu in system.inputs:
        column = {s: sp.diff(F, mu).xreplace(zero) for s, F in zip(states, dynamics_a)}
        g_a.append({s: c for s, c in column.items() if c != 0})
    channels = ChannelTable(finder)
    free_memo: dict = {}

    def lie(phi: sp.Expr, vector: dict, what: str) -> sp.Expr:
        return _check_size(dag.lie_derivative(phi, vector, free_memo), what)

    def channelize(e: sp.Expr, what: str) -> sp.Expr:
        c = channels.substitute(e)
        bad = dag.contains(c, lambda node: isinstance(node, (sp.Derivative, sp.Subs)))
        if bad is not None:
            raise NonDifferentiableError(f"SymPy cannot differentiate {bad.args[0]} in {what}")
        for (atom, partial), symbol in channels.symbols.items():
            if not sampler.has_channel(symbol):
                sampler.register_channel(symbol, _partial(finder, atom, partial))
        return c

    # relative degrees and Lie terms (SPEC §8.2 item 2-3)
    limit = n - p + 1  # every r_j >= 1 and Σ r_j = n
    degrees: list[int] = []
    eta: list[tuple[sp.Expr, ...]] = []
    b: list[sp.Expr] = []
    A: list[tuple[sp.Expr, ...]] = []
    for j, h in enumerate(outputs_a):
        label = system.output_labels[j]
        chain = [h]
        for k in range(limit):
            what = f"L_g L_f^{k} h of {label}"
            row = [channelize(lie(chain[-1], g, what), what) for g in g_a]
            if not sampler.all_zero(row, what):
                degrees.append(k + 1)
                what = f"the drift b (L_f^{k + 1} h) of {label}"
                b.append(channelize(lie(chain[-1], f_a, what), what))
                A.append(tuple(row))
                eta.append(tuple(channelize(e, f"L_f^{i} h of {label}") for i, e in enumerate(chain)))
                break
            if k + 1 < limit:
                chain.append(lie(chain[-1], f_a, f"L_f^{k + 1} h of {label}"))
        else:
            raise RelativeDegreeError(
                f"{label} has no relative degree <= {limit}: L_g L_f^k h is identically zero for "
                f"k < {limit}, so the inputs do not reach it within n - p + 1 = {limit} derivatives "
                f"(n = {n} states, p = {p} outputs); extend an input (extension={{input: k}}) or "
                f"choose another output"
            )
        if sum(degrees) > n:
            break
    if len(degrees) < p or sum(degrees) != n:
        shown = degrees + ["?"] * (p - len(degrees))
        raise RelativeDegreeError(
            f"the relative degrees r = ({', '.join(map(str, shown))}) of the outputs "
            f"({', '.join(system.output_labels)}) sum to {'more than ' if len(degrees) < p else ''}"
            f"{sum(degrees)}, but full-state linearization needs Σ r_j = n = {n} (the extended "
            f"system's states); extend an input (extension={{input: k}}) to add states"
            + ("" if sum(degrees) < n else " elsewhere, or choose other outputs")
        )

    # A nonsingular somewhere on the grid box (SPEC §8.2 item 4)
    values, _ = sampler.evaluate([e for row in A for e in row], "the decoupling matrix A")
    matrices = values.reshape(SAMPLE_POINTS, p, m)
    if not _nonsingular_somewhere(matrices):
        raise DecouplingError(
            f"the decoupling matrix A (rows L_g L_f^(r_j - 1) h_j, relative degrees {tuple(degrees)}) "
            f"is singular at all {SAMPLE_POINTS} sample points of the grid box: the outputs are not "
            f"decoupled by this extension (extend another input, or choose other outputs)"
        )

    order = channels.ordered()
    symbols = [channels.symbol(atom, partial) for atom, partial in order]  # every atom has its value channel
    expressions = [_partial(finder, atom, partial) for atom, partial in order]
    derivation = Derivation(
        drift=drift,
        input_matrix=g_rows,
        relative_degrees=tuple(degrees),
        atom_expressions=tuple(finder.expressions),
        atom_axes=tuple(finder.axes),
        channels=tuple(order),
        channel_symbols=tuple(symbols),
        channel_expressions=tuple(expressions),
        eta=tuple(eta),
        b=tuple(b),
        A=tuple(A),
    )
    check_atom_tables(system, derivation)
    return derivation


def _nonsingular_somewhere(matrices: np.ndarray) -> bool:
    """Some finite matrix whose row-scaled singular values have a ratio above SINGULAR_RATIO."""
    for M in matrices:
        if not np.all(np.isfinite(M)):
            continue
        scale = np.max(np.abs(M), axis=1, keepdims=True)
        if np.any(scale == 0):
            continue
        s = np.linalg.svd(M / scale, compute_uv=False)
        if s[-1] > SINGULAR_RATIO * s[0]:
            return True
    return False


def atom_vertex_points(system: System, axes: Sequence[int], grids: Sequence[Grid] | None = None) -> np.ndarray:
    """States at every vertex of an atom's grid (C order, last axis fastest);
    the other states are 0 (an atom depends only on its coordinates)."""
    grids = system.grids if grids is None else grids
    vertices = [grids[a].vertices for a in axes]
    mesh = np.meshgrid(*vertices, indexing="ij")
    points = np.zeros((mesh[0].size, len(system.states)))
    for a, g in zip(axes, mesh):
        points[:, system.coordinates[a]] = g.ravel()
    return points


def atom_tables(
    system: System, derivation: Derivation, grids: Sequence[Grid] | None = None
) -> list[np.ndarray]:
    """Each atom's channels sampled at its vertices: shape ``(n_1, ..., n_N, channels)``
    (SPEC §1.5: a derivative PML model is the analytic partial sampled on the vertices)."""
    grids = system.grids if grids is None else grids
    tables = []
    start = 0
    for atom, axes in enumerate(derivation.atom_axes):
        count = sum(1 for a, _ in derivation.channels if a == atom)
        shape = tuple(len(grids[a]) for a in axes)
        if math.prod(shape) * count > _core.MAX_TABLE_ENTRIES:
            raise AtomTableError(
                f"atom a{atom} = {derivation.atom_expressions[atom]}: its table of {'x'.join(map(str, shape))} "
                f"vertices and {count} channels exceeds the core's {_core.MAX_TABLE_ENTRIES} entries; use coarser grids"
            )
        exprs = derivation.channel_expressions[start : start + count]
        start += count
        points = atom_vertex_points(system, axes, grids)
        try:
            tape = compile_tape(exprs, system.loads)
        except UnsupportedExpression as e:
            raise UnsupportedFunctionError(
                f"the channels of atom a{atom} = {derivation.atom_expressions[atom]} use {e.what}, "
                f"which pmlrs cannot compile: {e.shown}"
            ) from None
        values = evaluate_tape(tape, x=points, p=np.asarray(system.parameter_values))
        tables.append(values.reshape(shape + (count,)))
    return tables


def check_atom_tables(system: System, derivation: Derivation, grids: Sequence[Grid] | None = None) -> None:
    """Every atom's PML table (value and derivative channels) is finite and, on a
    periodic axis, agrees at the seam (SPEC §1.2), as the core requires."""
    grids = system.grids if grids is None else grids
    tables = atom_tables(system, derivation, grids)
    for atom, (axes, table) in enumerate(zip(derivation.atom_axes, tables)):
        partials = [q for a, q in derivation.channels if a == atom]
        label = f"atom a{atom} = {derivation.atom_expressions[atom]}"
        bad = np.argwhere(~np.isfinite(table))
        if bad.size:
            *vertex, channel = (int(i) for i in bad[0])
            where = ", ".join(f"{system.states[system.coordinates[a]]} = {float(grids[a].vertices[v])!r}" for a, v in zip(axes, vertex))
            partial = partials[channel]
            what = "its value" if not partial else "its partial along " + ", ".join(
                str(system.states[system.coordinates[axes[q]]]) for q in partial
            )
            raise AtomTableError(
                f"{label}: {what} is not finite at the vertex ({where}), so its PML table cannot be "
                "built; move the vertices or the coordinate's grid away from the singularity"
            )
        boundary = [grids[a].boundary for a in axes]
        try:
            _core.PmlModel([grids[a].vertices for a in axes], table, boundary)
        except _core.PmlError as e:
            raise AtomTableError(f"{label} cannot be a PML model on its grid: {e}") from None
