"""Checking a symbolic plant's arguments and applying the dynamic extension (SPEC §8.1).

:func:`validate` turns the user's arguments into a :class:`Definition`: the
plant as written (for display, equality and pickling) and the
:class:`~pmlrs.symbolic.derive.System` that pmlrs derives from, in its own
real-valued symbols and after the dynamic extension. Every error names the
symbol, equation or output at fault.
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp
from sympy.core.function import AppliedUndef

from .derive import System
from .errors import (
    CoordinateError,
    DuplicateSymbolError,
    NonDifferentiableError,
    OutputInputError,
    ParameterError,
    SymbolicPlantError,
    SymbolicPlantTypeError,
    UndeclaredSymbolError,
    UnsupportedFunctionError,
    shortened,
)
from .grid import Grid, as_grid
from .tape import SUPPORTED_FUNCTIONS

__all__ = ["Definition", "validate"]

_SUPPORTED_NAMES = ", ".join(sorted(f.__name__ for f in SUPPORTED_FUNCTIONS))


@dataclass(frozen=True)
class Definition:
    """A validated symbolic plant: the user's definition and the extended system."""

    name: str
    states: tuple[sp.Symbol, ...]  # as given (physical states)
    inputs: tuple[sp.Symbol, ...]  # as given (physical inputs)
    dynamics: tuple[sp.Expr, ...]
    outputs: tuple[sp.Expr, ...]
    extension: tuple[tuple[sp.Symbol, int], ...]  # in input order
    parameters: tuple[tuple[sp.Symbol, float], ...]
    pml: tuple[tuple[sp.Symbol, Grid], ...]  # in state order
    physical_inputs: tuple[tuple[str, sp.Expr], ...]
    state_names: tuple[str, ...]  # extended
    input_names: tuple[str, ...]  # extended
    output_names: tuple[str, ...]
    position_outputs: tuple[int, ...]
    metric_outputs: tuple[tuple[str, int], ...]
    system: System
    physical_input_expressions: tuple[sp.Expr, ...]  # internal symbols
    symbol_names: tuple[str, ...]  # the extended states' symbol names (u, u_d1, ...)
    input_symbol_names: tuple[str, ...]  # the extended inputs' symbol names (u_d2, mu2, ...)
    downward_outputs: tuple[int, ...] = ()  # drawn negated (north-east-down z)

    def key(self) -> tuple:
        """What equality of plants compares: the definition, not the derivation."""
        return (
            self.name, self.states, self.inputs, self.dynamics, self.outputs, self.extension,
            self.parameters, self.pml, self.physical_inputs, self.state_names, self.input_names,
            self.output_names, self.position_outputs, self.metric_outputs, self.downward_outputs,
        )


def _article(noun: str) -> str:
    return f"{'an' if noun[0] in 'aeiou' else 'a'} {noun}"


def _short(value: object, limit: int = 60) -> str:
    return shortened(repr(value), limit)


def _sequence(value: object, what: str) -> list:
    if isinstance(value, sp.MatrixBase):
        if 1 not in value.shape:
            raise SymbolicPlantTypeError(f"{what} must be a vector, got a {value.shape[0]}x{value.shape[1]} matrix")
        return list(value)
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
        raise SymbolicPlantTypeError(f"{what} must be a sequence, got {type(value).__name__} ({_short(value)})")
    return list(value)


def _symbols(value: object, what: str) -> tuple[sp.Symbol, ...]:
    items = _sequence(value, what)
    if not items:
        raise SymbolicPlantError(f"{what} must hold at least one symbol, got an empty sequence")
    for k, s in enumerate(items):
        if not isinstance(s, sp.Symbol):
            raise SymbolicPlantTypeError(
                f"{what}[{k}] must be a SymPy Symbol, got {_short(s)} ({type(s).__name__}); "
                f"make it with sympy.symbols(...)"
            )
    return tuple(items)


def _expression(value: object, what: str) -> sp.Expr:
    if isinstance(value, (str, bytes)):
        raise SymbolicPlantTypeError(f"{what} must be a SymPy expression, got the string {value!r}")
    if isinstance(value, bool):
        raise SymbolicPlantTypeError(f"{what} must be a SymPy expression, got {value!r}")
    if isinstance(value, (numbers.Real, np.floating, np.integer)) and not isinstance(value, sp.Basic):
        value = sp.Float(float(value)) if not isinstance(value, (int, np.integer)) else sp.Integer(int(value))
    if not isinstance(value, sp.Expr) or isinstance(value, sp.MatrixBase):
        raise SymbolicPlantTypeError(
            f"{what} must be a SymPy expression, got {_short(value)} ({type(value).__name__})"
        )
    return value


def _check_functions(e: sp.Expr, what: str) -> None:
    """Refuse what neither SymPy's derivative nor the program can handle (SPEC §8.2, §8.4)."""
    for node in sp.preorder_traversal(e):
        if isinstance(node, AppliedUndef):
            raise NonDifferentiableError(
                f"{what} uses the undefined function {node}: SymPy cannot differentiate it; "
                f"write it out in the states and parameters"
            )
        if isinstance(node, (sp.Derivative, sp.Integral, sp.Subs)):
            raise NonDifferentiableError(f"{what} holds the unevaluated {type(node).__name__} {node}; call .doit() on it first")
        if isinstance(node, (sp.Symbol, sp.Number, sp.NumberSymbol)) or node.is_Add or node.is_Mul or node.is_Pow:
            if node.is_Number and not node.is_finite:
                raise SymbolicPlantError(f"{what} holds the non-finite constant {node}")
            continue
        if node is sp.zoo:
            raise SymbolicPlantError(f"{what} divides by zero (SymPy's complex infinity zoo, e.g. from u/(x - x))")
        if node == sp.I or node.is_number and node.is_extended_real is False:
            raise UnsupportedFunctionError(f"{what} holds the complex number {node}; plants are real")
        if isinstance(node, sp.Function) and node.func in SUPPORTED_FUNCTIONS:
            continue
        kind = getattr(node.func, "__name__", type(node).__name__)
        raise UnsupportedFunctionError(
            f"{what} uses {kind} ({_short(node)}), which pmlrs cannot compile; the supported functions "
            f"are {_SUPPORTED_NAMES} and powers"
        )


def _name_list(value: object, count: int, what: str) -> tuple[str, ...]:
    names = _sequence(value, what)
    if len(names) != count:
        raise SymbolicPlantError(f"{what} must give {count} names, got {len(names)}: {_short(names)}")
    for k, name in enumerate(names):
        if not isinstance(name, str) or not name:
            raise SymbolicPlantTypeError(f"{what}[{k}] must be a non-empty string, got {_short(name)}")
    seen: dict[str, int] = {}
    for k, name in enumerate(names):
        if name in seen:
            raise DuplicateSymbolError(f"{what}: {name!r} is given twice (entries {seen[name]} and {k})")
        seen[name] = k
    return tuple(names)


def _real(value: object, what: str) -> float:
    if isinstance(value, bool):
        raise SymbolicPlantTypeError(f"{what} must be a real number, got {value!r}")
    if isinstance(value, sp.Basic):
        if not (value.is_number and value.is_extended_real):
            raise SymbolicPlantTypeError(f"{what} must be a real number, got {_short(value)}")
        value = float(value)
    elif not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise SymbolicPlantTypeError(f"{what} must be a real number, got {_short(value)} ({type(value).__name__})")
    try:
        value = float(value)
    except OverflowError:  # an int past the float range
        raise ParameterError(f"{what} must be finite, got {_short(value)}, beyond the float range") from None
    if not np.isfinite(value):
        raise ParameterError(f"{what} must be finite, got {value!r}")
    return value


def _output_index(key: object, names: tuple[str, ...], what: str) -> int:
    if isinstance(key, str):
        if key not in names:
            raise SymbolicPlantError(f"{what}: unknown output {key!r}; the outputs are {names}")
        return names.index(key)
    if isinstance(key, bool) or not isinstance(key, (int, np.integer)):
        raise SymbolicPlantTypeError(f"{what}: an output is a name or an index, got {_short(key)}")
    if not 0 <= int(key) < len(names):
        raise SymbolicPlantError(f"{what}: output index {key} is out of range for {len(names)} outputs")
    return int(key)


def validate(
    states: object,
    inputs: object,
    dynamics: object,
    outputs: object,
    extension: object = None,
    parameters: object = None,
    pml: object = None,
    position_outputs: object = None,
    physical_inputs: object = None,
    name: object = "symbolic",
    state_names: object = None,
    input_names: object = None,
    output_names: object = None,
    metric_outputs: object = None,
    downward_outputs: object = None,
) -> Definition:
    """Check the arguments of :class:`~pmlrs.SymbolicPlant` (SPEC §8.1).

    Raises
    ------
    SymbolicPlantError (a ValueError) or SymbolicPlantTypeError (a TypeError)
        Subclassed by what is wrong; the message names the symbol, equation or
        output at fault.
    """
    if not isinstance(name, str) or not name:
        raise SymbolicPlantTypeError(f"name must be a non-empty string, got {_short(name)}")
    states = _symbols(states, "states")
    inputs = _symbols(inputs, "inputs")

    # parameters: every other free symbol, with a finite value (positive if its symbol is)
    if parameters is None:
        parameters = {}
    if not isinstance(parameters, Mapping):
        raise SymbolicPlantTypeError(f"parameters must be a mapping {{symbol: value}}, got {type(parameters).__name__}")
    params: list[tuple[sp.Symbol, float]] = []
    for key, value in parameters.items():
        if not isinstance(key, sp.Symbol):
            raise SymbolicPlantTypeError(f"parameters: every key must be a SymPy Symbol, got {_short(key)}")
        number = _real(value, f"parameter {key}")
        if key.is_positive and not number > 0:
            raise ParameterError(f"parameter {key} is declared positive, so it must be > 0, got {number!r}")
        params.append((key, number))

    # distinct symbols (by name: names identify states, inputs and parameters in the program)
    owner: dict[str, str] = {}
    for kind, symbols in (("state", states), ("input", inputs), ("parameter", [s for s, _ in params])):
        for s in symbols:
            if s.name in owner:
                raise DuplicateSymbolError(
                    f"the symbol {s.name} is declared twice: as {_article(owner[s.name])} and as {_article(kind)}"
                )
            owner[s.name] = kind

    # the dynamic extension (SPEC §8.1)
    if extension is None:
        extension = {}
    if not isinstance(extension, Mapping):
        raise SymbolicPlantTypeError(f"extension must be a mapping {{input: k}}, got {type(extension).__name__}")
    ext: dict[sp.Symbol, int] = {}
    for key, k in extension.items():
        if key not in inputs:
            kind = owner.get(str(getattr(key, "name", "")), "")
            raise UndeclaredSymbolError(
                f"extension: {key} is not an input" + (f" (it is {_article(kind)})" if kind else "") + f"; the inputs are {inputs}"
            )
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
            raise SymbolicPlantTypeError(f"extension[{key}] must be a number of integrators (int >= 1), got {_short(k)}")
        if k < 1:
            raise SymbolicPlantError(f"extension[{key}] must be at least 1 integrator, got {k}")
        ext[key] = int(k)
    created: dict[str, str] = {}  # name -> what created it
    for u in inputs:
        for i in range(1, ext.get(u, 0) + 1):
            new = f"{u.name}_d{i}"
            if new in owner or new in created:
                raise DuplicateSymbolError(
                    f"the extension of {u.name} creates the {'input' if i == ext[u] else 'state'} {new}, "
                    f"but {new} is already {_article(owner.get(new, 'created symbol'))}"
                )
            created[new] = u.name

    # expressions
    dynamics = [_expression(e, f"dynamics[{i}]") for i, e in enumerate(_sequence(dynamics, "dynamics"))]
    if len(dynamics) != len(states):
        raise SymbolicPlantError(
            f"dynamics must give one expression per state ({len(states)}: "
            f"{', '.join(s.name for s in states)}), got {len(dynamics)}"
        )
    outputs = [_expression(e, f"outputs[{j}]") for j, e in enumerate(_sequence(outputs, "outputs"))]
    if not outputs:
        raise SymbolicPlantError("outputs must hold at least one expression, got an empty sequence")
    if len(outputs) != len(inputs):
        raise SymbolicPlantError(
            f"a square decoupling matrix needs as many outputs as inputs: got {len(outputs)} outputs "
            f"and {len(inputs)} inputs ({', '.join(u.name for u in inputs)})"
        )
    labels = [f"dynamics[{i}] (d{s.name}/dt)" for i, s in enumerate(states)]
    declared = {s: "state" for s in states} | {u: "input" for u in inputs} | {s: "parameter" for s, _ in params}
    by_name = {s.name: s for s in declared}

    def check_symbols(e: sp.Expr, what: str, allowed: set, extra_names: Mapping[str, str] | None = None) -> None:
        extra_names = extra_names or {}
        for s in sorted(e.free_symbols, key=str):
            if s in allowed or s.name in extra_names:
                continue
            if s in declared:  # declared, but not allowed here
                raise OutputInputError(f"{what} uses the input {s}; an output may depend only on the states and parameters")
            if s.name in by_name:
                raise UndeclaredSymbolError(
                    f"{what} uses a symbol {s.name} whose assumptions ({s.assumptions0}) differ from the "
                    f"declared {declared[by_name[s.name]]} {s.name} ({by_name[s.name].assumptions0}); "
                    "use the same Symbol object"
                )
            raise UndeclaredSymbolError(
                f"{what} uses the symbol {s}, which is not a state, input or parameter; "
                f"give its value in parameters={{{s}: ...}}"
            )

    all_declared = set(declared)
    for e, what in zip(dynamics, labels):
        check_symbols(e, what, all_declared)
        _check_functions(e, what)
    output_allowed = set(states) | {s for s, _ in params}
    for j, e in enumerate(outputs):
        check_symbols(e, f"outputs[{j}] ({e})", output_allowed)
        _check_functions(e, f"outputs[{j}] ({e})")

    # PML coordinates (SPEC §8.1): physical states with a grid
    if pml is None:
        pml = {}
    if not isinstance(pml, Mapping):
        raise SymbolicPlantTypeError(f"pml must be a mapping {{state: Grid or vertices}}, got {type(pml).__name__}")
    grids: dict[sp.Symbol, Grid] = {}
    for key, value in pml.items():
        if key not in states:
            kind = declared.get(key) or ("extension state" if getattr(key, "name", None) in created else "")
            raise CoordinateError(
                f"pml: {key} is not a physical state" + (f" (it is {_article(kind)})" if kind else "")
                + f"; PML coordinates must be among the states {tuple(s.name for s in states)}"
            )
        grids[key] = as_grid(value, f"pml[{key}]")
    pml_items = tuple((s, grids[s]) for s in states if s in grids)

    # the extended system, in real internal symbols
    internal = {s: sp.Symbol(s.name, real=True) for s in declared}
    for new in created:
        internal_new = sp.Symbol(new, real=True)
        internal[internal_new] = internal_new
    to_internal = {s: internal[s] for s in declared}
    X = [internal[s] for s in states]
    U: list[sp.Symbol] = []
    F = [e.xreplace(to_internal) for e in dynamics]
    extended_labels = list(labels)
    for u in inputs:
        k = ext.get(u, 0)
        if not k:
            U.append(internal[u])
            continue
        chain = [internal[u]] + [sp.Symbol(f"{u.name}_d{i}", real=True) for i in range(1, k + 1)]
        X.extend(chain[:-1])
        F.extend(chain[1:])
        extended_labels.extend(f"the extension equation d{a}/dt = {b}" for a, b in zip(chain[:-1], chain[1:]))
        U.append(chain[-1])
    n, m = len(X), len(U)
    symbol_names = tuple(s.name for s in X)
    input_symbol_names = tuple(s.name for s in U)
    states_shown = symbol_names if state_names is None else _name_list(state_names, n, "state_names")
    inputs_shown = input_symbol_names if input_names is None else _name_list(input_names, m, "input_names")
    H = [e.xreplace(to_internal) for e in outputs]

    # names of the outputs, position and metric outputs (SPEC §6, §8.1)
    if output_names is None:
        default = []
        for j, h in enumerate(H):
            default.append(states_shown[X.index(h)] if h in X else f"y{j}")
        outputs_shown = tuple(default) if len(set(default)) == len(default) else tuple(f"y{j}" for j in range(len(H)))
    else:
        outputs_shown = _name_list(output_names, len(H), "output_names")
    if position_outputs is None:
        position = tuple(range(len(H)))
    else:
        keys = _sequence(position_outputs, "position_outputs")
        position = tuple(sorted({_output_index(k, outputs_shown, "position_outputs") for k in keys}))
        if not position:
            raise SymbolicPlantError("position_outputs must name at least one output")
    downward = () if downward_outputs is None else tuple(sorted(
        {_output_index(k, outputs_shown, "downward_outputs") for k in _sequence(downward_outputs, "downward_outputs")}))
    if metric_outputs is None:
        metrics = tuple((outputs_shown[j], j) for j in range(len(H)) if j not in position)
    else:
        if not isinstance(metric_outputs, Mapping):
            raise SymbolicPlantTypeError(f"metric_outputs must be a mapping {{metric name: output}}, got {type(metric_outputs).__name__}")
        metrics_list: list[tuple[str, int]] = []
        for key, out in metric_outputs.items():
            if not isinstance(key, str) or not key:
                raise SymbolicPlantTypeError(f"metric_outputs: a metric name must be a non-empty string, got {_short(key)}")
            j = _output_index(out, outputs_shown, f"metric_outputs[{key!r}]")
            if j in position:
                raise SymbolicPlantError(
                    f"metric_outputs[{key!r}]: output {outputs_shown[j]} is a position output; a metric output "
                    "is one that the position metrics leave out"
                )
            if j in [o for _, o in metrics_list]:
                raise SymbolicPlantError(f"metric_outputs: output {outputs_shown[j]} is named twice")
            metrics_list.append((key, j))
        metrics = tuple(metrics_list)

    # physical inputs: expressions of the extended state and inputs (SPEC §8.1)
    extra = dict(created)
    physical: tuple[tuple[str, sp.Expr], ...]
    if physical_inputs is None:
        physical = tuple((u.name, u) for u in inputs)
    elif isinstance(physical_inputs, Mapping):
        entries = []
        for key, e in physical_inputs.items():
            label = key.name if isinstance(key, sp.Symbol) else key
            if not isinstance(label, str) or not label:
                raise SymbolicPlantTypeError(f"physical_inputs: a name must be a string or Symbol, got {_short(key)}")
            entries.append((label, _expression(e, f"physical_inputs[{label!r}]")))
        physical = tuple(entries)
    else:
        items = _sequence(physical_inputs, "physical_inputs")
        if len(items) != len(inputs):
            raise SymbolicPlantError(
                f"physical_inputs given as a sequence must have one expression per input ({len(inputs)}), "
                f"got {len(items)}; give a mapping {{name: expression}} for other counts"
            )
        physical = tuple((u.name, _expression(e, f"physical_inputs[{k}]")) for k, (u, e) in enumerate(zip(inputs, items)))
    _name_list([label for label, _ in physical], len(physical), "physical input names")
    physical_internal = []
    by_created = {name: sp.Symbol(name, real=True) for name in created}
    for label, e in physical:
        what = f"the physical input {label} ({e})"
        check_symbols(e, what, all_declared, extra)
        _check_functions(e, what)
        mapping = dict(to_internal)
        mapping.update({s: by_created[s.name] for s in e.free_symbols if s not in declared and s.name in created})
        physical_internal.append(e.xreplace(mapping))

    coordinates = tuple(X.index(internal[s]) for s, _ in pml_items)
    system = System(
        states=tuple(X),
        inputs=tuple(U),
        parameters=tuple(internal[s] for s, _ in params),
        parameter_values=tuple(v for _, v in params),
        dynamics=tuple(F),
        outputs=tuple(H),
        coordinates=coordinates,
        grids=tuple(g for _, g in pml_items),
        equation_labels=tuple(extended_labels),
        output_labels=tuple(f"output {j} ({outputs_shown[j]})" for j in range(len(H))),
    )
    return Definition(
        name=name,
        states=states,
        inputs=inputs,
        dynamics=tuple(dynamics),
        outputs=tuple(outputs),
        extension=tuple((u, ext[u]) for u in inputs if u in ext),
        parameters=tuple(params),
        pml=pml_items,
        physical_inputs=physical,
        state_names=states_shown,
        input_names=inputs_shown,
        output_names=outputs_shown,
        position_outputs=position,
        metric_outputs=metrics,
        downward_outputs=downward,
        system=system,
        physical_input_expressions=tuple(physical_internal),
        symbol_names=symbol_names,
        input_symbol_names=input_symbol_names,
    )


def user_symbols(definition: Definition) -> dict[sp.Symbol, sp.Symbol]:
    """Internal symbol -> the user's symbol (for states, inputs and parameters)."""
    mapping: dict[sp.Symbol, Any] = {}
    for s in (*definition.states, *definition.inputs, *(s for s, _ in definition.parameters)):
        mapping[sp.Symbol(s.name, real=True)] = s
    return mapping
