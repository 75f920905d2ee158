"""The compiled program of a symbolic plant: the contract with the Rust core (SPEC §8.4).

A program is plain JSON data::

    {"format": "pmlrs-program", "version": 2,
     "name": str, "state_names": [...], "input_names": [...], "output_names": [...],
     "physical_input_names": [...], "parameter_names": [...], "parameters": [float...],
     "positive_parameters": [int...] (optional),
     "actuation": [["input", j] | ["chain", [state...]] | null, ...],
     "relative_degrees": [int...], "position_outputs": [int...], "downward_outputs": [int...] (optional),
     "metric_outputs": [[output_index, name], ...],
     "coordinates": [{"name": str, "state": int, "vertices": [float...],
                      "boundary": "extrapolate" | ["periodic", float]}],
     "atoms": [{"name": "a0", "expression": str, "coordinates": [int...],
                "channels": [[...], ...]}],
     "tapes": {"rhs": TAPE, "output": TAPE, "physical_inputs": TAPE,
               "channels": TAPE, "lie": TAPE}}
    TAPE = {"ops": [[opname, args...], ...], "outputs": [register...]}

- ``actuation`` says per physical input what an actuator limit clips
  (SPEC §6.6): the new input ``j`` it is affine in, or the compensator chain
  (extension states of one input, in order) whose first state it is affine
  in; ``null`` when neither (it cannot be limited).
- ``atoms[i].coordinates`` index ``coordinates`` (ascending, i.e. state order);
  ``atoms[i].channels`` lists the atom-local axis positions each channel
  differentiates by, sorted (``[]`` the value, always first; ``[a]`` a first
  partial; ``[a, b]`` with a <= b a second partial; ...). The global channel
  index k counts over atoms in order, channels in listed order.
- Tapes (ops: :mod:`pmlrs.symbolic.tape`): ``rhs`` (x, u, p -> Ẋ, n outputs,
  the exact extended model), ``output`` (x, p -> η), ``physical_inputs``
  (x, u, p), ``channels`` (x, p -> the analytic value of every channel, K
  outputs; channel k reads only the states of its atom's coordinates), ``lie``
  (x, p, c -> η_j^(k) for j = 0..p-1, k = 0..r_j-1, then b_0..b_{p-1}, then A
  row-major). In ``lie`` every atom is read through its channels ``c``, so one
  tape serves the three variants (SPEC §2): ``exact`` feeds it the ``channels``
  tape, ``pml`` PML models of each analytic channel sampled on the atom's
  vertices, ``pml-cellwise`` the cell-wise partials of the atom's value model
  (0 when a local axis repeats).
- Parameters are loads (``["p", i]``) in every tape; PML tables are sampled
  with the program's ``parameters``. ``positive_parameters`` index those whose
  symbol is declared positive: the core refuses a value <= 0 for them, also in
  ``with_parameters`` (a controller's belief).

:func:`check_program` validates a program as hostile input.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, TypeGuard

import sympy as sp

from .. import _core
from .errors import ProgramError, UnsupportedFunctionError
from .tape import BINARY_OPS, LOAD_OPS, UNARY_OPS, UnsupportedExpression, compile_tape

if TYPE_CHECKING:
    from .definition import Definition
    from .derive import Derivation

__all__ = [
    "PROGRAM_FORMAT",
    "PROGRAM_VERSION",
    "TAPE_NAMES",
    "MAX_PROGRAM_OPS",
    "build_program",
    "program_bytes",
    "check_program",
]

PROGRAM_FORMAT = "pmlrs-program"
PROGRAM_VERSION = _core.PROGRAM_VERSION
#: The tapes of a program and the loads each may use.
TAPE_NAMES = ("rhs", "output", "physical_inputs", "channels", "lie")
TAPE_LOADS = {
    "rhs": ("x", "u", "p"),
    "output": ("x", "p"),
    "physical_inputs": ("x", "u", "p"),
    "channels": ("x", "p"),
    "lie": ("x", "p", "c"),
}
#: Most ops (over all tapes) a loader accepts.
MAX_PROGRAM_OPS = 10_000_000
#: Highest total derivative order of a channel a loader accepts (the core's).
MAX_CHANNEL_ORDER = _core.MAX_CHANNEL_ORDER
#: Relative tolerance of a periodic coordinate's span (SPEC §1.2).
PERIOD_RTOL = 1e-12


# ---------------------------------------------------------------------------
# building
# ---------------------------------------------------------------------------
def _compile(name: str, exprs: list[sp.Expr], labels: list[str], loads: Mapping[sp.Symbol, tuple[str, int]]) -> dict:
    try:
        return compile_tape(exprs, loads)
    except UnsupportedExpression as e:
        where = next((label for label, x in zip(labels, exprs) if x.has(e.expr)), f"the {name} tape")
        raise UnsupportedFunctionError(
            f"{where} uses {e.what}, which pmlrs cannot compile ({e.shown}); the program's functions are "
            f"{', '.join(UNARY_OPS[1:])}, atan2 and powers"
        ) from None


def build_program(definition: Definition, derivation: Derivation) -> dict[str, Any]:
    """Compile a derived plant into its program (SPEC §8.4)."""
    system = definition.system
    loads = system.loads
    channel_loads = dict(loads)
    channel_loads.update({s: ("c", k) for k, s in enumerate(derivation.channel_symbols)})
    out_names = definition.output_names

    lie_exprs: list[sp.Expr] = []
    lie_labels: list[str] = []
    for j, chain in enumerate(derivation.eta):
        for k, e in enumerate(chain):
            lie_exprs.append(e)
            lie_labels.append(f"η^({k}) of output {out_names[j]}")
    for j, e in enumerate(derivation.b):
        lie_exprs.append(e)
        lie_labels.append(f"the drift b of output {out_names[j]}")
    for j, row in enumerate(derivation.A):
        for i, e in enumerate(row):
            lie_exprs.append(e)
            lie_labels.append(f"A[{j}, {i}]")

    channel_labels = []
    atoms = []
    for i, (expr, axes) in enumerate(zip(derivation.atom_expressions, derivation.atom_axes)):
        partials = [list(q) for a, q in derivation.channels if a == i]
        channel_labels += [f"channel {q} of atom a{i} = {expr}" for q in partials]
        atoms.append({"name": f"a{i}", "expression": str(expr), "coordinates": list(axes), "channels": partials})

    coordinates = []
    for state, grid in zip(system.coordinates, system.grids):
        boundary = grid.boundary if isinstance(grid.boundary, str) else ["periodic", float(grid.boundary[1])]
        coordinates.append({
            "name": definition.state_names[state],
            "state": int(state),
            "vertices": [float(v) for v in grid.vertices],
            "boundary": boundary,
        })

    tapes = {
        "rhs": _compile("rhs", list(system.dynamics), list(system.equation_labels), loads),
        "output": _compile("output", list(system.outputs), list(system.output_labels), loads),
        "physical_inputs": _compile(
            "physical_inputs", list(definition.physical_input_expressions),
            [f"the physical input {label}" for label, _ in definition.physical_inputs], loads,
        ),
        "channels": _compile("channels", list(derivation.channel_expressions), channel_labels, loads),
        "lie": _compile("lie", lie_exprs, lie_labels, channel_loads),
    }
    program = {
        "format": PROGRAM_FORMAT,
        "version": PROGRAM_VERSION,
        "name": definition.name,
        "state_names": list(definition.state_names),
        "input_names": list(definition.input_names),
        "output_names": list(out_names),
        "physical_input_names": [label for label, _ in definition.physical_inputs],
        "actuation": actuation(definition),
        "parameter_names": [s.name for s in system.parameters],
        "parameters": [float(v) for v in system.parameter_values],
        "positive_parameters": [k for k, (symbol, _) in enumerate(definition.parameters) if symbol.is_positive],
        "relative_degrees": list(derivation.relative_degrees),
        "position_outputs": list(definition.position_outputs),
        "downward_outputs": list(definition.downward_outputs),
        "metric_outputs": [[j, name] for name, j in definition.metric_outputs],
        "coordinates": coordinates,
        "atoms": atoms,
        "tapes": tapes,
    }
    check_program(program)
    return program


def actuation(definition: Definition) -> list[Any]:
    """What an actuator limit clips for each physical input (SPEC §6.6): ``["input", j]``
    when it is affine in the new input ``j`` alone, ``["chain", states]`` when it is
    affine in the first state of one input's extension chain alone (and no later
    one), ``None`` otherwise."""
    system = definition.system
    X, U = system.states, system.inputs
    chains, offset = [], len(definition.states)
    for _, k in definition.extension:  # extension states follow the physical ones, in input order
        chains.append(list(range(offset, offset + k)))
        offset += k
    result: list[Any] = []
    for e in definition.physical_input_expressions:
        on_inputs = [j for j, u in enumerate(U) if e.has(u)]
        on_chains = [c for c in chains if any(e.has(X[s]) for s in c)]
        entry: list[Any] | None = None
        if len(on_inputs) + len(on_chains) == 1:
            if on_inputs:
                variable, entry = U[on_inputs[0]], ["input", on_inputs[0]]
            else:
                chain = on_chains[0]
                variable, entry = X[chain[0]], ["chain", chain]
                if any(e.has(X[s]) for s in chain[1:]):
                    entry = None
            if entry is not None and sp.simplify(sp.diff(e, variable, 2)) != 0:
                entry = None
        result.append(entry)
    return result


def program_bytes(program: Mapping[str, Any]) -> bytes:
    """A program as compact UTF-8 JSON (no NaN or infinity: a program holds none)."""
    return json.dumps(program, separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode("utf-8")


# ---------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------
_KEYS = (
    "format", "version", "name", "state_names", "input_names", "output_names", "physical_input_names",
    "actuation", "parameter_names", "parameters", "relative_degrees", "position_outputs", "metric_outputs",
    "coordinates", "atoms", "tapes",
)
#: Keys a program may leave out (older programs have none of them).
_OPTIONAL_KEYS = ("downward_outputs", "positive_parameters")


def _fail(path: str, message: str) -> ProgramError:
    return ProgramError(f"{path}: {message}")


def _is_int(value: object) -> TypeGuard[int]:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_float(value: object) -> TypeGuard[float]:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _list(value: object, path: str, length: int | None = None) -> list:
    if not isinstance(value, list):
        raise _fail(path, f"expected a list, got {type(value).__name__}")
    if length is not None and len(value) != length:
        raise _fail(path, f"expected {length} entries, got {len(value)}")
    return value


def _index(value: object, bound: int, path: str) -> int:
    if not _is_int(value):
        raise _fail(path, f"expected an integer index, got {value!r}")
    if not 0 <= value < bound:
        raise _fail(path, f"index {value} is out of range [0, {bound})")
    return value


def _names(value: object, path: str, length: int | None = None, minimum: int = 0) -> list[str]:
    names = _list(value, path, length)
    if len(names) < minimum:
        raise _fail(path, f"expected at least {minimum} names, got {len(names)}")
    for k, name in enumerate(names):
        if not isinstance(name, str) or not name:
            raise _fail(f"{path}[{k}]", f"expected a non-empty string, got {name!r}")
    if len(set(names)) != len(names):
        raise _fail(path, f"names must be distinct, got {names!r}")
    return names


def _check_tape(tape: object, path: str, loads: tuple[str, ...], sizes: Mapping[str, int], n_outputs: int) -> list[int]:
    """Validate one tape; return, per register, the bit set of the states it reads."""
    if not isinstance(tape, dict) or set(tape) != {"ops", "outputs"}:
        raise _fail(path, "a tape is {'ops': [...], 'outputs': [...]}")
    ops = _list(tape["ops"], f"{path}.ops")
    reads: list[int] = []
    for r, op in enumerate(ops):
        where = f"{path}.ops[{r}]"
        if not isinstance(op, list) or not op or not isinstance(op[0], str):
            raise _fail(where, f"an op is [name, args...], got {op!r}")
        name, args = op[0], op[1:]
        if name in LOAD_OPS:
            if name not in loads:
                raise _fail(where, f"the {path.rsplit('.', 1)[-1]} tape may not load {name!r} (allowed: {', '.join(loads)})")
            if len(args) != 1:
                raise _fail(where, f"{name!r} takes one index, got {len(args)} arguments")
            index = _index(args[0], sizes[name], where)
            reads.append(1 << index if name == "x" else 0)
        elif name == "const":
            if len(args) != 1 or not _is_float(args[0]):
                raise _fail(where, f"'const' takes one finite number, got {args!r}")
            reads.append(0)
        elif name == "powi":
            if len(args) != 2:
                raise _fail(where, f"'powi' takes a register and an integer exponent, got {len(args)} arguments")
            a = _index(args[0], r, where)
            if not _is_int(args[1]) or not -(2**31) <= args[1] < 2**31:
                raise _fail(where, f"'powi' needs a 32-bit integer exponent, got {args[1]!r}")
            reads.append(reads[a])
        elif name in BINARY_OPS:
            if len(args) != 2:
                raise _fail(where, f"{name!r} takes two registers, got {len(args)} arguments")
            a, b = _index(args[0], r, where), _index(args[1], r, where)
            reads.append(reads[a] | reads[b])
        elif name in UNARY_OPS:
            if len(args) != 1:
                raise _fail(where, f"{name!r} takes one register, got {len(args)} arguments")
            reads.append(reads[_index(args[0], r, where)])
        else:
            raise _fail(where, f"unknown op {name!r}")
    outputs = _list(tape["outputs"], f"{path}.outputs", n_outputs)
    return [reads[_index(o, len(ops), f"{path}.outputs[{k}]")] for k, o in enumerate(outputs)]


def check_program(program: object) -> None:
    """Validate a program (SPEC §8.4) as a loader must: types, lengths, register
    ordering, op arity, finite constants and vertices, known ops, and the loads
    each tape may use.

    Raises
    ------
    ProgramError
        The first problem found, with the path of the offending entry.
    """
    if not isinstance(program, dict):
        raise _fail("program", f"expected a JSON object, got {type(program).__name__}")
    missing = [k for k in _KEYS if k not in program]
    extra = sorted(set(program) - set(_KEYS) - set(_OPTIONAL_KEYS), key=str)
    if missing or extra:
        raise _fail("program", f"missing keys {missing}, unknown keys {extra}")
    if program["format"] != PROGRAM_FORMAT:
        raise _fail("format", f"expected {PROGRAM_FORMAT!r}, got {program['format']!r}")
    if not _is_int(program["version"]) or program["version"] != PROGRAM_VERSION:
        raise _fail("version", f"this pmlrs reads version {PROGRAM_VERSION}, got {program['version']!r}")
    if not isinstance(program["name"], str) or not program["name"]:
        raise _fail("name", f"expected a non-empty string, got {program['name']!r}")
    n = len(_names(program["state_names"], "state_names", minimum=1))
    m = len(_names(program["input_names"], "input_names", minimum=1))
    p = len(_names(program["output_names"], "output_names", length=m))
    n_physical = len(_names(program["physical_input_names"], "physical_input_names"))
    if n_physical != m:
        raise _fail("physical_input_names", f"expected one per input ({m}), got {n_physical}")
    for k, entry in enumerate(_list(program["actuation"], "actuation", n_physical)):
        where = f"actuation[{k}]"
        if entry is None:
            continue
        if not isinstance(entry, list) or len(entry) != 2 or entry[0] not in ("input", "chain"):
            raise _fail(where, f'expected ["input", j], ["chain", [states...]] or null, got {entry!r}')
        if entry[0] == "input":
            _index(entry[1], m, where)
            continue
        chain = _list(entry[1], where)
        for s in chain:
            _index(s, n, where)
        if not chain or len(set(chain)) != len(chain):
            raise _fail(where, f"a chain needs distinct states, at least one, got {chain!r}")
    n_params = len(_names(program["parameter_names"], "parameter_names"))
    values = _list(program["parameters"], "parameters", n_params)
    for k, v in enumerate(values):
        if not _is_float(v):
            raise _fail(f"parameters[{k}]", f"expected a finite number, got {v!r}")
    positive = _list(program.get("positive_parameters", []), "positive_parameters")
    for k, i in enumerate(positive):
        _index(i, n_params, f"positive_parameters[{k}]")
        if values[i] <= 0:
            raise _fail(f"parameters[{i}]", f"declared positive, got {values[i]!r}")
    if len(set(positive)) != len(positive):
        raise _fail("positive_parameters", f"repeats a parameter: {positive!r}")

    degrees = _list(program["relative_degrees"], "relative_degrees", p)
    for j, r in enumerate(degrees):
        if not _is_int(r) or r < 1:
            raise _fail(f"relative_degrees[{j}]", f"expected an integer >= 1, got {r!r}")
    if sum(degrees) != n:
        raise _fail("relative_degrees", f"must sum to the number of states {n}, got {sum(degrees)}")
    position = _list(program["position_outputs"], "position_outputs")
    for k, j in enumerate(position):
        _index(j, p, f"position_outputs[{k}]")
    if not position or position != sorted(set(position)):
        raise _fail("position_outputs", f"expected distinct output indices in ascending order (at least one), got {position!r}")
    for k, j in enumerate(_list(program.get("downward_outputs", []), "downward_outputs")):
        _index(j, p, f"downward_outputs[{k}]")
    metrics = _list(program["metric_outputs"], "metric_outputs")
    seen_outputs, seen_names = set(), set()
    for k, entry in enumerate(metrics):
        where = f"metric_outputs[{k}]"
        if not isinstance(entry, list) or len(entry) != 2 or not isinstance(entry[1], str) or not entry[1]:
            raise _fail(where, f"expected [output_index, name], got {entry!r}")
        j = _index(entry[0], p, where)
        if j in position or j in seen_outputs or entry[1] in seen_names:
            raise _fail(where, f"output {j} ({entry[1]!r}) is a position output or is named twice")
        seen_outputs.add(j)
        seen_names.add(entry[1])

    coordinates = _list(program["coordinates"], "coordinates")
    states_seen: list[int] = []
    for k, c in enumerate(coordinates):
        where = f"coordinates[{k}]"
        if not isinstance(c, dict) or set(c) != {"name", "state", "vertices", "boundary"}:
            raise _fail(where, "expected {'name', 'state', 'vertices', 'boundary'}")
        state = _index(c["state"], n, f"{where}.state")
        if c["name"] != program["state_names"][state]:
            raise _fail(f"{where}.name", f"expected the state's name {program['state_names'][state]!r}, got {c['name']!r}")
        if states_seen and state <= states_seen[-1]:
            raise _fail(f"{where}.state", "coordinates must be distinct states in ascending order")
        states_seen.append(state)
        vertices = _list(c["vertices"], f"{where}.vertices")
        if len(vertices) < 2:
            raise _fail(f"{where}.vertices", f"needs at least 2 vertices, got {len(vertices)}")
        for i, v in enumerate(vertices):
            if not _is_float(v):
                raise _fail(f"{where}.vertices[{i}]", f"expected a finite number, got {v!r}")
            if i and not v > vertices[i - 1]:
                raise _fail(f"{where}.vertices[{i}]", f"vertices must be strictly increasing: {v!r} <= {vertices[i - 1]!r}")
        boundary = c["boundary"]
        if boundary != "extrapolate":
            if not (isinstance(boundary, list) and len(boundary) == 2 and boundary[0] == "periodic"
                    and _is_float(boundary[1]) and boundary[1] > 0):
                raise _fail(f"{where}.boundary", f"expected 'extrapolate' or ['periodic', P > 0], got {boundary!r}")
            span = vertices[-1] - vertices[0]
            if abs(span - boundary[1]) > PERIOD_RTOL * boundary[1]:
                raise _fail(f"{where}.boundary", f"the period {boundary[1]!r} must equal the span of the vertices {span!r}")

    atoms = _list(program["atoms"], "atoms")
    atom_names = set()
    channel_atoms: list[int] = []  # the atom of every global channel
    for i, atom in enumerate(atoms):
        where = f"atoms[{i}]"
        if not isinstance(atom, dict) or set(atom) != {"name", "expression", "coordinates", "channels"}:
            raise _fail(where, "expected {'name', 'expression', 'coordinates', 'channels'}")
        if not isinstance(atom["name"], str) or not atom["name"] or atom["name"] in atom_names:
            raise _fail(f"{where}.name", f"expected a distinct non-empty string, got {atom['name']!r}")
        atom_names.add(atom["name"])
        if not isinstance(atom["expression"], str):
            raise _fail(f"{where}.expression", "expected a string")
        axes = _list(atom["coordinates"], f"{where}.coordinates")
        for a, c in enumerate(axes):
            _index(c, len(coordinates), f"{where}.coordinates[{a}]")
        if not axes or axes != sorted(set(axes)):
            raise _fail(f"{where}.coordinates", f"expected distinct coordinate indices in ascending order (at least one), got {axes!r}")
        channels = _list(atom["channels"], f"{where}.channels")
        if not channels or channels[0] != []:
            raise _fail(f"{where}.channels", "the first channel must be [] (the value)")
        seen = set()
        for q, channel in enumerate(channels):
            cw = f"{where}.channels[{q}]"
            channel = _list(channel, cw)
            for a in channel:
                _index(a, len(axes), cw)
            if channel != sorted(channel) or len(channel) > MAX_CHANNEL_ORDER or tuple(channel) in seen:
                raise _fail(cw, f"expected a new sorted list of at most {MAX_CHANNEL_ORDER} local axes, got {channel!r}")
            seen.add(tuple(channel))
            channel_atoms.append(i)
    K = len(channel_atoms)

    tapes = program["tapes"]
    if not isinstance(tapes, dict) or set(tapes) != set(TAPE_NAMES):
        raise _fail("tapes", f"expected exactly the tapes {list(TAPE_NAMES)}")
    total = sum(len(t["ops"]) if isinstance(t, dict) and isinstance(t.get("ops"), list) else 0 for t in tapes.values())
    if total > MAX_PROGRAM_OPS:
        raise _fail("tapes", f"{total} ops exceed the limit of {MAX_PROGRAM_OPS}")
    sizes = {"x": n, "u": m, "p": n_params, "c": K}
    outputs = {
        "rhs": n, "output": p, "physical_inputs": n_physical, "channels": K,
        "lie": sum(degrees) + p + p * m,
    }
    for name in TAPE_NAMES:
        reads = _check_tape(tapes[name], f"tapes.{name}", TAPE_LOADS[name], sizes, outputs[name])
        if name == "channels":  # channel k reads only its atom's coordinates
            for k, (atom, bits) in enumerate(zip(channel_atoms, reads)):
                allowed = 0
                for c in atoms[atom]["coordinates"]:
                    allowed |= 1 << coordinates[c]["state"]
                if bits & ~allowed:
                    bad = [i for i in range(n) if bits >> i & 1 and not allowed >> i & 1]
                    raise _fail(
                        f"tapes.channels.outputs[{k}]",
                        f"channel {k} of atom {atoms[atom]['name']} reads the states {bad}, which are not its coordinates",
                    )
