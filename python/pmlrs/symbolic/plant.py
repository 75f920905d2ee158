"""A plant given by its SymPy equations (SPEC §8).

:class:`SymbolicPlant` validates the definition (SPEC §8.1), derives the
extended affine system, relative degrees, Lie terms, atoms and channels
(SPEC §8.2–§8.3) once, and compiles everything into a program that the Rust
core evaluates (SPEC §8.4, :meth:`SymbolicPlant.program`).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike, NDArray

from .._validate import real_array
from ..gains import default_gains
from .atoms import Atom
from .definition import Definition, user_symbols, validate
from .derive import Derivation, derive
from .errors import ProgramError
from .grid import Boundary, Grid
from .program import PROGRAM_FORMAT, PROGRAM_VERSION, build_program, check_program, program_bytes
from .tape import evaluate_tape

__all__ = ["SymbolicPlant"]

#: Version of the pickled state of a SymbolicPlant.
_PICKLE_VERSION = 1


class SymbolicPlant:
    """A plant written in SymPy, with the three controllers of SPEC §2 (SPEC §8).

    Parameters
    ----------
    states : sequence of sympy.Symbol
        The physical states, in order.
    inputs : sequence of sympy.Symbol
        The physical inputs, in order; as many as outputs.
    dynamics : sequence of sympy.Expr
        ``dX/dt``, one expression per state, in the states, inputs and parameters.
    outputs : sequence of sympy.Expr
        The outputs η, in the states and parameters (never the inputs).
    extension : mapping of Symbol to int, optional
        ``{input: k}``: k >= 1 integrators before the input (dynamic
        extension). The input becomes a state followed by the states
        ``<name>_d1 … <name>_d<k-1>``; the new input ``<name>_d<k>`` takes its
        place among the inputs. Extended states follow the physical ones, in
        input order.
    parameters : mapping of Symbol to float, optional
        The value of every other free symbol (finite). Parameters stay
        parameters in the compiled program. A symbol declared positive
        (``sp.Symbol("m", positive=True)``) needs a value > 0, here and in
        :meth:`with_parameters` or ``controller_parameters``.
    pml : mapping of Symbol to Grid or array_like, optional
        The PML coordinates: physical states with their grid (plain vertices
        extrapolate).
    position_outputs : sequence of str or int, optional
        Outputs whose error norm the position metrics use; default all.
    physical_inputs : sequence or mapping of sympy.Expr, optional
        Expressions of the extended state and inputs for plots and limits
        (a mapping gives their names); default the original inputs.
    name : str, default "symbolic"
    state_names, input_names : sequence of str, optional
        Display names of the extended states and inputs.
    output_names : sequence of str, optional
        Display names of the outputs; default the state's name for an output
        that is a state, ``y<j>`` otherwise.
    metric_outputs : mapping of str to str or int, optional
        ``{metric name: output}`` for outputs that are not position outputs and
        get metrics of their own (the quadrotor's ``{"yaw": "psi"}``); default
        every non-position output under its own name.
    downward_outputs : sequence of str or int, optional
        Outputs whose axis points down (the z of a north-east-down frame, as the
        quadrotor's): figures draw them negated, as an altitude. Default none.

    Raises
    ------
    SymbolicPlantError
        (a ValueError; a subclass says what) an undeclared or duplicate symbol,
        a non-finite parameter, a wrong number of equations, an input entering
        non-affinely, an output using an input, a PML coordinate that is not a
        physical state, a bad grid, relative degrees that do not sum to the
        number of states, a decoupling matrix singular on the whole grid box,
        an expression SymPy cannot differentiate or pmlrs cannot compile.
    SymbolicPlantTypeError
        (a TypeError) arguments of the wrong type.

    Examples
    --------
    >>> import numpy as np, sympy as sp, pmlrs
    >>> x, v, a = sp.symbols("x v a")
    >>> plant = pmlrs.SymbolicPlant([x, v], [a], [v, a], [x], name="double-integrator")
    >>> plant.relative_degrees
    (2,)
    """

    def __init__(
        self,
        states: Sequence[sp.Symbol],
        inputs: Sequence[sp.Symbol],
        dynamics: Sequence[sp.Expr],
        outputs: Sequence[sp.Expr],
        extension: Mapping[sp.Symbol, int] | None = None,
        parameters: Mapping[sp.Symbol, float] | None = None,
        pml: Mapping[sp.Symbol, Grid | ArrayLike] | None = None,
        position_outputs: Sequence[str | int] | None = None,
        physical_inputs: Sequence[sp.Expr] | Mapping[str, sp.Expr] | None = None,
        name: str = "symbolic",
        state_names: Sequence[str] | None = None,
        input_names: Sequence[str] | None = None,
        *,
        output_names: Sequence[str] | None = None,
        metric_outputs: Mapping[str, str | int] | None = None,
        downward_outputs: Sequence[str | int] | None = None,
    ) -> None:
        definition = validate(
            states, inputs, dynamics, outputs, extension, parameters, pml, position_outputs,
            physical_inputs, name, state_names, input_names, output_names, metric_outputs, downward_outputs,
        )
        self._setup(definition, derive(definition.system), None)

    def _setup(self, definition: Definition, derivation: Derivation, program: dict | None) -> None:
        self._definition = definition
        self._system = definition.system
        self._derivation = derivation
        self._program = program
        self._to_user = user_symbols(definition)
        self._compiled: Any = None

    # -- names and sizes ----------------------------------------------------
    @property
    def name(self) -> str:
        """The plant's name."""
        return self._definition.name

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the extended states (SPEC §8.1's order)."""
        return self._definition.state_names

    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of the extended inputs μ."""
        return self._definition.input_names

    @property
    def output_names(self) -> tuple[str, ...]:
        """Names of the outputs η."""
        return self._definition.output_names

    @property
    def physical_input_names(self) -> tuple[str, ...]:
        """Names of the physical inputs."""
        return tuple(label for label, _ in self._definition.physical_inputs)

    @property
    def n_states(self) -> int:
        """Number of extended states."""
        return len(self._system.states)

    @property
    def n_inputs(self) -> int:
        """Number of inputs μ (equal to the number of outputs)."""
        return len(self._system.inputs)

    @property
    def n_outputs(self) -> int:
        """Number of outputs."""
        return len(self._system.outputs)

    @property
    def relative_degrees(self) -> tuple[int, ...]:
        """``r_j`` of every output (SPEC §8.2 item 2); they sum to ``n_states``."""
        return self._derivation.relative_degrees

    @property
    def parameters(self) -> dict[str, float]:
        """The parameters by name, in definition order."""
        return {s.name: v for s, v in self._definition.parameters}

    def with_parameters(self, **parameters: float) -> Any:
        """The compiled plant (a ``pmlrs._core.Plant``) with some parameters replaced, by name: what a
        controller believes in a model-mismatch study (SPEC §6.2). Unknown names and values the
        plant refuses are ``ControlError``; ``Controller``, ``Scenario`` and ``simulate`` take it."""
        return self.__pmlrs_plant__().with_parameters(**parameters)

    @property
    def actuation(self) -> dict[str, Any]:
        """Per physical input, what an actuator limit on it clips (SPEC §6.6): the new input it is
        affine in, or the compensator chain whose first state it is affine in; ``None``: it
        cannot be limited."""
        return self.__pmlrs_plant__().actuation

    @property
    def position_outputs(self) -> tuple[int, ...]:
        """Indices of the outputs whose error norm the position metrics use (SPEC §6)."""
        return self._definition.position_outputs

    @property
    def metric_outputs(self) -> dict[str, int]:
        """Outputs with metrics of their own, ``{name: output index}`` (SPEC §6)."""
        return dict(self._definition.metric_outputs)

    @property
    def downward_outputs(self) -> tuple[int, ...]:
        """Indices of the outputs whose axis points down (drawn negated, as an altitude)."""
        return self._definition.downward_outputs

    @property
    def pml_coordinates(self) -> dict[str, tuple[Boundary, NDArray[np.float64]]]:
        """``{state name: (boundary, vertices)}`` in PML-axis (state) order, as for
        the built-in plants."""
        return {
            self.state_names[i]: (grid.boundary, grid.vertices.copy())
            for i, grid in zip(self._system.coordinates, self._system.grids)
        }

    @property
    def grids(self) -> dict[str, Grid]:
        """``{state name: Grid}`` of the PML coordinates."""
        return {self.state_names[i]: grid for i, grid in zip(self._system.coordinates, self._system.grids)}

    @property
    def gains(self) -> list[NDArray[np.float64]]:
        """The default LQR gains (Q = I, R = 1) of every output's chain (SPEC §5, §8.2 item 5)."""
        return default_gains(list(self.relative_degrees))

    # -- the equations ------------------------------------------------------
    def _user(self, e: sp.Expr) -> sp.Expr:
        return e.xreplace(self._to_user)

    @property
    def states(self) -> tuple[sp.Symbol, ...]:
        """The extended state symbols (the user's for physical states and
        extended inputs, new real symbols ``<name>_d<i>`` for the others)."""
        return tuple(self._user(s) for s in self._system.states)

    @property
    def inputs(self) -> tuple[sp.Symbol, ...]:
        """The extended input symbols μ."""
        return tuple(self._user(s) for s in self._system.inputs)

    @property
    def dynamics(self) -> tuple[sp.Expr, ...]:
        """The extended dynamics ``dX/dt = f(X) + g(X) μ``, one per extended state."""
        return tuple(self._user(e) for e in self._system.dynamics)

    @property
    def drift(self) -> tuple[sp.Expr, ...]:
        """``f(X)`` of the extended affine system (SPEC §8.2 item 1)."""
        return tuple(self._user(e) for e in self._derivation.drift)

    @property
    def input_matrix(self) -> sp.Matrix:
        """``g(X)``, n_states × n_inputs (SPEC §8.2 item 1)."""
        return sp.Matrix([[self._user(e) for e in row] for row in self._derivation.input_matrix])

    @property
    def outputs(self) -> tuple[sp.Expr, ...]:
        """The outputs η(X)."""
        return tuple(self._user(e) for e in self._system.outputs)

    @property
    def atoms(self) -> tuple[Atom, ...]:
        """The atoms that PML models replace, with their channels (SPEC §8.3)."""
        names = self.state_names
        coords = self._system.coordinates
        atoms = []
        for i, (expr, axes) in enumerate(zip(self._derivation.atom_expressions, self._derivation.atom_axes)):
            coordinates = tuple(names[coords[a]] for a in axes)
            partials = tuple(
                tuple(coordinates[q] for q in partial) for atom, partial in self._derivation.channels if atom == i
            )
            atoms.append(Atom(f"a{i}", self._user(expr), coordinates, partials))
        return tuple(atoms)

    @property
    def n_channels(self) -> int:
        """Number of channels K (SPEC §8.3)."""
        return len(self._derivation.channels)

    # -- numeric evaluation through the program ------------------------------
    def _vector(self, value: ArrayLike, size: int, what: str) -> NDArray[np.float64]:
        array = real_array(value, what)
        if array.ndim == 0 or array.shape[-1] != size:
            raise ValueError(f"{what} must have shape (..., {size}), got {array.shape}")
        return array

    def rhs(self, state: ArrayLike, mu: ArrayLike) -> NDArray[np.float64]:
        """The exact extended right-hand side ``dX/dt`` (the program's ``rhs`` tape)."""
        x = self._vector(state, self.n_states, "state")
        u = self._vector(mu, self.n_inputs, "mu")
        return evaluate_tape(self.program()["tapes"]["rhs"], x=x, u=u, p=self._parameter_vector())

    def output(self, state: ArrayLike) -> NDArray[np.float64]:
        """The output η(X) (the ``output`` tape)."""
        x = self._vector(state, self.n_states, "state")
        return evaluate_tape(self.program()["tapes"]["output"], x=x, p=self._parameter_vector())

    def physical_inputs(self, state: ArrayLike, mu: ArrayLike) -> NDArray[np.float64]:
        """The physical inputs at ``state`` under ``mu`` (the ``physical_inputs`` tape)."""
        x = self._vector(state, self.n_states, "state")
        u = self._vector(mu, self.n_inputs, "mu")
        return evaluate_tape(self.program()["tapes"]["physical_inputs"], x=x, u=u, p=self._parameter_vector())

    def _parameter_vector(self) -> NDArray[np.float64]:
        return np.asarray(self._system.parameter_values, dtype=np.float64)

    # -- the program (SPEC §8.4) --------------------------------------------
    def program(self) -> dict[str, Any]:
        """The compiled program: plain JSON data that the Rust core evaluates (SPEC §8.4).

        Returns a fresh copy of the dict, so it may be modified freely.
        """
        if self._program is None:
            self._program = build_program(self._definition, self._derivation)
        return json.loads(json.dumps(self._program))

    def program_bytes(self) -> bytes:
        """:meth:`program` as compact UTF-8 JSON."""
        if self._program is None:
            self._program = build_program(self._definition, self._derivation)
        return program_bytes(self._program)

    def __pmlrs_plant__(self) -> Any:
        """The compiled plant the Rust core simulates and controls (SPEC §8.4),
        validated there and built once; ``pmlrs.Controller``, ``Scenario`` and
        ``simulate`` call this."""
        if self._compiled is None:
            from pmlrs import _core

            self._compiled = _core.program_plant(self.program_bytes().decode("utf-8"))
        return self._compiled

    # -- description ----------------------------------------------------------
    def describe(self) -> str:
        """A text description: the extended system, relative degrees, atoms and channels."""
        d, s = self._definition, self._system
        lines = [f"SymbolicPlant {d.name!r}: {self.n_states} states, {self.n_inputs} inputs, {self.n_outputs} outputs"]
        lines.append("extended system dX/dt = f(X) + g(X) mu:")
        mu = self.input_names
        # expressions are printed with the display names of the states and inputs
        shown = {x: sp.Symbol(name) for x, name in zip(s.states, self.state_names)}
        shown.update({u: sp.Symbol(name) for u, name in zip(s.inputs, mu)})
        for i, name in enumerate(self.state_names):
            f = self._derivation.drift[i].xreplace(shown)
            terms = [str(f)] if f != 0 else []
            for j, gij in enumerate(self._derivation.input_matrix[i]):
                if gij != 0:
                    gij = gij.xreplace(shown)
                    terms.append(f"{mu[j]}" if gij == 1 else f"({gij})*{mu[j]}")
            symbol = d.symbol_names[i]
            note = "" if name == symbol else f"    [{name} is the symbol {symbol}]"
            lines.append(f"  d{name}/dt = {' + '.join(terms) if terms else '0'}{note}")
        if d.extension:
            lines.append("dynamic extension: " + ", ".join(f"{u.name}: {k} integrator{'s' if k > 1 else ''}" for u, k in d.extension))
        if d.parameters:
            lines.append("parameters: " + ", ".join(f"{sym.name} = {v!r}" for sym, v in d.parameters))
        lines.append("outputs (relative degree):")
        for j, name in enumerate(self.output_names):
            tags = []
            if j in self.position_outputs:
                tags.append("position")
            tags += [f"metric {m!r}" for m, o in d.metric_outputs if o == j]
            lines.append(f"  {name} = {s.outputs[j].xreplace(shown)}  (r = {self.relative_degrees[j]}; {', '.join(tags)})")
        lines.append("gains (LQR, Q = I, R = 1): " + "; ".join(
            f"{name}: ({', '.join(f'{v:.6g}' for v in F)})" for name, F in zip(self.output_names, self.gains)
        ))
        if s.coordinates:
            lines.append("PML coordinates:")
            for name, (boundary, vertices) in self.pml_coordinates.items():
                lines.append(f"  {name}: {vertices.size} vertices in [{vertices[0]:.6g}, {vertices[-1]:.6g}], {boundary!r}")
        else:
            lines.append("PML coordinates: none (all three variants are the exact controller)")
        atoms = self.atoms
        lines.append(f"atoms ({len(atoms)}) and channels ({self.n_channels}):" if atoms else "atoms: none")
        k = 0
        for atom in atoms:
            lines.append(f"  {atom}")
            for partial in atom.partials:
                lines.append(f"    c{k}: {_partial_label(atom.name, partial)}")
                k += 1
        lines.append("physical inputs: " + ", ".join(
            f"{label} = {e.xreplace(shown)}" for label, e in zip(self.physical_input_names, d.physical_input_expressions)
        ))
        return "\n".join(lines)

    def __repr__(self) -> str:
        return (
            f"SymbolicPlant({self.name!r}, states={self.state_names}, inputs={self.input_names}, "
            f"outputs={self.output_names}, relative_degrees={self.relative_degrees}, atoms={len(self._derivation.atom_expressions)})"
        )

    # -- equality and pickling ------------------------------------------------
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SymbolicPlant):
            return NotImplemented
        return self._definition.key() == other._definition.key()

    def __hash__(self) -> int:
        return hash(self._definition.key())

    def __reduce__(self):
        state = {
            "version": _PICKLE_VERSION,
            "definition": self._definition,
            "derivation": self._derivation,
            "program": self.program_bytes(),
        }
        return (_restore, (state,))


_SUPERSCRIPTS = str.maketrans("0123456789", "⁰¹²³⁴⁵⁶⁷⁸⁹")


def _partial_label(atom: str, partial: tuple[str, ...]) -> str:
    """``a0``, ``∂a0/∂theta``, ``∂²a0/∂theta²``, ``∂²a6/∂psi∂theta``, ..."""
    if not partial:
        return atom
    order = "" if len(partial) == 1 else str(len(partial)).translate(_SUPERSCRIPTS)
    groups: list[list] = []
    for z in partial:
        if groups and groups[-1][0] == z:
            groups[-1][1] += 1
        else:
            groups.append([z, 1])
    below = "".join(f"∂{z}" + ("" if k == 1 else str(k).translate(_SUPERSCRIPTS)) for z, k in groups)
    return f"∂{order}{atom}/{below}"


def _restore(state: dict) -> SymbolicPlant:
    """Unpickle a :class:`SymbolicPlant` without deriving it again; the stored
    program is validated (:func:`check_program`) and must describe the stored
    definition."""
    if not isinstance(state, dict) or state.get("version") != _PICKLE_VERSION:
        raise ProgramError(f"cannot unpickle a SymbolicPlant of pickle version {state.get('version') if isinstance(state, dict) else None!r}")
    definition, derivation, data = state["definition"], state["derivation"], state["program"]
    if not isinstance(definition, Definition) or not isinstance(derivation, Derivation) or not isinstance(data, bytes):
        raise ProgramError("a pickled SymbolicPlant holds a definition, a derivation and program bytes")
    try:
        program = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ProgramError(f"the pickled program is not JSON: {e}") from None
    check_program(program)
    expected = {
        "format": PROGRAM_FORMAT, "version": PROGRAM_VERSION, "name": definition.name,
        "state_names": list(definition.state_names), "input_names": list(definition.input_names),
        "output_names": list(definition.output_names),
        "relative_degrees": list(derivation.relative_degrees),
    }
    for key, value in expected.items():
        if program[key] != value:
            raise ProgramError(f"the pickled program's {key} ({program[key]!r}) does not match its definition ({value!r})")
    if len(program["atoms"]) != len(derivation.atom_expressions) or sum(len(a["channels"]) for a in program["atoms"]) != len(derivation.channels):
        raise ProgramError("the pickled program's atoms and channels do not match its derivation")
    plant = SymbolicPlant.__new__(SymbolicPlant)
    plant._setup(definition, derivation, program)
    return plant
