"""A sweep's runs: the points of a Cartesian grid, a table and/or random samples, cut into chunks
of one :func:`pmlrs.simulate_batch` call each (docs/sweeps.md).

Every swept name is a column of one value per run, in the C order of the dataset's dimensions
(``scenario``, ``variant``, the grid's names, ``run``), so a plan of 10^6 runs is a few arrays, not
10^6 dicts. Runs that share every *group*-level value (the options the core takes once per call)
form a group; a group is cut into chunks. A chunk is what a worker runs and what a store keeps, and
is named by a hash of everything that determines its results.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import math
import numbers
import pickle
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pmlrs import _core
from pmlrs._plants import uniform_grids
from pmlrs.simulation import Scenario
from pmlrs.sweeps.parameters import PLANT_PARAMETER, Parameter, resolve

__all__ = ["Plan", "Chunk", "plan"]

#: Runs timed to estimate what one more run costs a call.
PROBE_RUNS = 8

#: The ``scenario`` dimension (a list of scenario names): one call per scenario.
SCENARIO = Parameter("scenario", "group", "str", "the scenario (SPEC §7)")


@dataclasses.dataclass(frozen=True, eq=False)
class Chunk:
    """Runs of one group: one :func:`pmlrs.simulate_batch` call (picklable, sent to workers)."""

    #: The group's scenario, its options set (the core checked them when it was built).
    scenario: Scenario
    variant: str
    grids: dict[str, NDArray[np.float64]] | None
    #: Flat run indices into the sweep, ascending.
    indices: NDArray[np.int64]
    #: Per run, the simulated plant's parameters that differ from the scenario's (``None``: none do).
    plants: tuple[dict[str, float], ...] | None
    #: Per run, the offset of the initial state (``None``: the scenario's initial state).
    offsets: NDArray[np.float64] | None
    #: Per run, its noise stream: its index along the ``run`` dimension (SPEC §6.3).
    streams: NDArray[np.int64]
    record_every: int
    traces: bool

    @property
    def size(self) -> int:
        return int(self.indices.size)

    @property
    def key(self) -> str:
        """A hash of everything the chunk's results depend on, and of the pmlrs version."""
        from pmlrs import __version__

        h = hashlib.sha256(__version__.encode())
        h.update(pickle.dumps((self.scenario, self.variant, self.record_every, self.traces), protocol=5))
        for k in sorted(self.grids or {}):  # the bytes, not a list of floats (4x the grid's memory)
            h.update(f"{k}:{self.grids[k].size};".encode())  # type: ignore[index]
            h.update(np.ascontiguousarray(self.grids[k], dtype=np.float64).tobytes())  # type: ignore[index]
        h.update(b"-" if self.grids is None else b"grids")
        for array in (self.indices, self.streams, self.offsets):
            h.update(b"-" if array is None else np.ascontiguousarray(array).tobytes())
        h.update(pickle.dumps(None if self.plants is None else [sorted(p.items()) for p in self.plants]))
        return h.hexdigest()


@dataclasses.dataclass(frozen=True, eq=False)
class Plan:
    """Every run of a sweep: dimensions, coordinates, one column per swept name, and the chunks."""

    #: The scenarios by name (one unless ``scenario`` is a dimension).
    scenarios: dict[str, Scenario]
    dims: tuple[str, ...]
    shape: tuple[int, ...]
    #: Coordinate values per dimension (a run dimension's parameters are in ``run_coords``).
    coords: dict[str, NDArray[Any]]
    #: Per-run values of the parameters that vary along ``run`` (samples and table columns).
    run_coords: dict[str, NDArray[Any]]
    #: Per run, the value of every swept name, fixed names included.
    columns: dict[str, NDArray[Any]]
    entries: dict[str, Parameter]
    fixed: dict[str, Any]
    seed: int | None
    record_every: int
    traces: bool

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    def point(self, index: int) -> dict[str, Any]:
        """The swept values of run ``index``, for messages."""
        return {k: _python(v[index]) for k, v in self.columns.items() if k not in self.fixed}

    def chunks(self, chunk_size: int) -> list[Chunk]:
        """The runs cut into chunks of at most ``chunk_size`` runs of one group each, in group order."""
        out: list[Chunk] = []
        for rows in _groups(self):
            for start in range(0, rows.size, chunk_size):
                out.append(self._chunk(rows[start:start + chunk_size]))
        return out

    def probe(self, runs: int = PROBE_RUNS) -> Chunk:
        """The sweep's first ``runs`` runs (of its first group) as a chunk (to measure what a run costs)."""
        return self._chunk(_groups(self)[0][:runs])

    def _value(self, name: str, rows: NDArray[np.int64]) -> Any:
        """The one value of a group-level ``name`` over ``rows``."""
        return _python(self.columns[name][rows[0]])

    @property
    def limited(self) -> bool:
        """Whether any run has an actuator limit (SPEC §6.6), so saturation is worth reporting."""
        return any(k.partition(".")[0] in ("limit", "limit_lo", "limit_hi") for k in self.entries) or any(
            sc.limits for sc in self.scenarios.values())

    def group_sizes(self) -> list[int]:
        """The runs of each group (one call of simulate_batch per chunk of at most ``chunk_size`` of
        them), every group's options checked by the core as its Scenario is built (what
        :meth:`chunks` checks, without their per-run arrays)."""
        groups = _groups(self)
        for rows in groups:
            self._scenario(rows)
        return [int(rows.size) for rows in groups]

    def _scenario(self, rows: NDArray[np.int64]) -> tuple[Scenario, str, dict[str, NDArray[np.float64]] | None]:
        """The group of ``rows``: its scenario with its options set, its variant and its PML grids."""
        group = {k: self._value(k, rows) for k, e in self.entries.items() if e.level == "group"}
        base = self.scenarios[group.pop("scenario")] if "scenario" in group else next(iter(self.scenarios.values()))
        variant = group.pop("variant")
        try:
            sc, grids = _group_scenario(base, group, self._believed(base, rows), self.seed)
        except (_core.ControlError, TypeError, ValueError) as exc:
            raise type(exc)(f"sweep point {self.point(int(rows[0]))}: {exc}") from None
        except MemoryError as exc:
            raise MemoryError(f"sweep point {self.point(int(rows[0]))}: {exc or 'out of memory'}") from None
        return sc, variant, None if variant == "exact" else grids

    def _chunk(self, rows: NDArray[np.int64]) -> Chunk:
        sc, variant, grids = self._scenario(rows)
        plants = self._plants(sc, rows)
        offsets = self._offsets(sc, rows)
        if plants is not None and all(p == plants[0] for p in plants):
            # one simulated plant for the whole chunk: the scenario's (one controller, not one per run)
            sc = dataclasses.replace(sc, plant=_core.with_parameters(sc.plant, plants[0], "plant"))
            plants = None
        run = np.unravel_index(rows, self.shape)[self.dims.index("run")] if "run" in self.dims else 0 * rows
        return Chunk(sc, variant, grids, rows, plants, offsets, np.asarray(run, dtype=np.int64),
                     self.record_every, self.traces)

    def _run_names(self, prefix: str) -> list[str]:
        return [k for k, e in self.entries.items() if e.level == "run" and (e is PLANT_PARAMETER) == (prefix == "")
                and (prefix == "" or k.startswith(prefix + "."))]

    def _believed(self, base: Scenario, rows: NDArray[np.int64]) -> dict[str, float]:
        """What a mismatched controller believes (SPEC §6.2): the unperturbed parameter of the runs,
        one value over a group (groups split on a swept base, :func:`_key_columns`)."""
        out = {}
        for name in self._run_names("mismatch"):
            p = name.partition(".")[2]
            out[p] = float(self.columns[p][rows[0]]) if p in self.columns else float(base.plant.parameters[p])
        return out

    def _plants(self, sc: Scenario, rows: NDArray[np.int64]) -> tuple[dict[str, float], ...] | None:
        bare, mismatch = self._run_names(""), self._run_names("mismatch")
        if not bare and not mismatch:
            return None
        nominal = sc.plant.parameters
        out = []
        for i in rows:
            p = {k: float(self.columns[k][i]) for k in bare}
            for name in mismatch:
                k = name.partition(".")[2]
                p[k] = p.get(k, nominal[k]) * (1.0 + float(self.columns[name][i]))
            out.append(p)
        return tuple(out)

    def _offsets(self, sc: Scenario, rows: NDArray[np.int64]) -> NDArray[np.float64] | None:
        names = self._run_names("dx0")
        if not names:
            return None
        offsets = np.zeros((rows.size, sc.plant.n_states))
        states = list(sc.plant.state_names)
        for name in names:
            offsets[:, states.index(name.partition(".")[2])] = self.columns[name][rows].astype(np.float64)
        return offsets


def _group_scenario(base: Scenario, group: Mapping[str, Any], believed: Mapping[str, float],
                    seed: int | None) -> tuple[Scenario, dict[str, NDArray[np.float64]] | None]:
    """``base`` with a group's options set, checked by the core as the Scenario is built, and the
    group's PML grids (``None``: the plant's defaults)."""
    changes: dict[str, Any] = {k: group[k] for k in ("dt", "t_end", "control_period", "control_delay",
                                                     "integral_action", "integrator", "rtol", "atol") if k in group}
    noise = dict(base.noise or {})
    noise.update({k.partition(".")[2]: v for k, v in group.items() if k.startswith("noise.")})
    limits = {k: (-float(v), float(v)) if isinstance(v, numbers.Real) else (float(v[0]), float(v[1]))
              for k, v in (base.limits or {}).items()}
    for k, v in group.items():
        prefix, _, name = k.partition(".")
        lo, hi = limits.get(name, (-math.inf, math.inf))
        if prefix == "limit":
            limits[name] = (-v, v)
        elif prefix == "limit_lo":
            limits[name] = (v, hi)
        elif prefix == "limit_hi":
            limits[name] = (lo, v)
    controller = dict(base.controller_parameters or {})
    controller.update(believed)
    controller.update({k.partition(".")[2]: v for k, v in group.items() if k.startswith("controller.")})
    if noise:
        changes["noise"] = noise
        noise_seed = group.get("noise_seed", base.seed if base.seed is not None else seed)
        changes["seed"] = 0 if noise_seed is None else noise_seed
    if limits:
        changes["limits"] = limits
    if controller:
        changes["controller_parameters"] = controller
    sc = dataclasses.replace(base, **changes) if changes else base
    grids = None
    if any(k.partition(".")[0] == "vertices" for k in group):
        grids = {c: np.asarray(vertices) for c, (_, vertices) in sc.plant.pml_coordinates.items()}
        if "vertices" in group:
            grids.update(uniform_grids(sc.plant, group["vertices"]))
        for k, n in group.items():
            if k.startswith("vertices."):
                coordinate = k.partition(".")[2]
                grids[coordinate] = uniform_grids(sc.plant, n)[coordinate]
    return sc, grids


def _key_columns(p: Plan) -> list[str]:
    """The columns whose values make a group: the group-level names, and the base of a mismatched
    parameter that is swept per run (its controller believes it, and belief is per call)."""
    keys = [k for k, e in p.entries.items() if e.level == "group"]
    keys += [k.partition(".")[2] for k, e in p.entries.items()
             if k.startswith("mismatch.") and k.partition(".")[2] in p.columns]
    return keys


def _groups(p: Plan) -> list[NDArray[np.int64]]:
    """The run indices of each group, ascending, groups in order of their first run."""
    keys = _key_columns(p)
    if not keys:
        return [np.arange(p.size, dtype=np.int64)]
    codes = np.stack([np.unique(p.columns[k], return_inverse=True)[1].ravel() for k in keys], axis=1)
    _, first, inverse = np.unique(codes, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    inverse = inverse.ravel()
    by_group = np.argsort(inverse, kind="stable")
    bounds = np.cumsum(np.bincount(inverse, minlength=len(first)))
    pieces = np.split(by_group.astype(np.int64), bounds[:-1])
    return [pieces[g] for g in order]


def _python(value: Any) -> Any:
    """A NumPy scalar as the Python value (``5``, not ``np.int64(5)``), for messages and the core."""
    return value.item() if hasattr(value, "item") else value


@contextlib.contextmanager
def _laid_out(what: str) -> Iterator[None]:
    """Arrays of one value per run: a sweep too large for them is refused, naming ``what``."""
    try:
        yield
    except (MemoryError, ValueError) as exc:  # ValueError: NumPy's "array is too big"
        raise _core.ControlError(f"a sweep of {what} does not fit in memory ({exc or 'out of memory'})") from None


def _distinct(values: NDArray[Any], where: str) -> NDArray[Any]:
    """The values of a dimension, refused when one is given twice (``ds.sel`` would return both)."""
    _, first, counts = np.unique(values, return_index=True, return_counts=True)
    if np.any(counts > 1):
        twice = _python(values[first[counts > 1][0]])
        raise _core.ControlError(f"{where} lists {twice!r} twice: a dimension's values must differ")
    return values


def _values(name: str, values: object, where: str, entry: Parameter) -> NDArray[Any]:
    """A list of values for ``name`` read as the entry's type; an empty list is refused."""
    if isinstance(values, (str, bytes)) or not isinstance(values, (Sequence, np.ndarray)):
        raise TypeError(f"{where} must be a list of values, got {values!r}")
    if len(values) == 0:
        raise _core.ControlError(f"{where} is empty: a swept parameter needs at least one value")
    read = [entry.read(v, f"{where}[{i}]") for i, v in enumerate(values)]
    return np.array(read, dtype=_dtype(entry.kind, read))


def _dtype(kind: str, values: Sequence[Any]) -> Any:
    """The array type of a parameter's values: integers as int64, or uint64 for seeds of 2**63 and
    more (NumPy would make them float64 and round them), or objects beyond both."""
    if kind == "str":
        return object
    if kind != "int":
        return None
    lo, hi = min(values), max(values)
    return np.int64 if -(2**63) <= lo and hi < 2**63 else np.uint64 if 0 <= lo and hi < 2**64 else object


def _draw(name: str, spec: object, count: int, rng: np.random.Generator, entry: Parameter) -> NDArray[Any]:
    """``count`` random values of ``name``: uniform in ``(lo, hi)`` for a number (integers:
    ``lo..hi``), uniform among a list of choices for a str or bool."""
    where = f"samples[{name!r}]"
    if entry.kind in ("str", "bool"):
        choices = _values(name, spec, where, entry)
        return choices[rng.integers(0, len(choices), size=count)]
    if isinstance(spec, (str, bytes)) or not isinstance(spec, (Sequence, np.ndarray)) or len(spec) != 2:
        raise TypeError(f"{where} must be a range (lo, hi), got {spec!r}")
    lo, hi = entry.read(spec[0], f"{where}[0]"), entry.read(spec[1], f"{where}[1]")
    if not lo <= hi:
        raise _core.ControlError(f"{where} = {spec!r}: an empty range (lo > hi)")
    if entry.kind == "int":
        dtype = _dtype("int", (lo, hi))
        if dtype is object:
            raise _core.ControlError(f"{where} = {spec!r}: integer bounds must lie within -2**63 .. 2**64 - 1")
        return rng.integers(lo, hi, size=count, endpoint=True, dtype=dtype)
    if not np.isfinite(hi - lo):
        raise _core.ControlError(f"{where} = {spec!r}: the range's width hi - lo must be finite")
    return rng.uniform(lo, hi, size=count)


def plan(
    scenario: str | Scenario | Sequence[str],
    controller: str = "pml",
    *,
    variants: Sequence[str] | None = None,
    grid: Mapping[str, Sequence[Any]] | None = None,
    table: Mapping[str, Sequence[Any]] | None = None,
    samples: Mapping[str, Any] | None = None,
    count: int | None = None,
    seed: int | None = None,
    fixed: Mapping[str, Any] | None = None,
    record_every: int = 1 << 62,
    traces: bool = False,
    **_: Any,
) -> Plan:
    """Check every name and value of a sweep and lay its runs out: :func:`pmlrs.sweep`'s arguments
    (the others are ignored, so a spec's keywords can be passed whole)."""
    if not isinstance(controller, str):
        raise TypeError(f"controller must be a variant name (a sweep builds its controllers), got {controller!r}")
    variants = [controller] if variants is None else variants
    scenarios = _scenarios(scenario)
    grid, fixed = dict(grid or {}), dict(fixed or {})
    for arg, m in (("grid", grid), ("fixed", fixed), ("table", table or {}), ("samples", samples or {})):
        if not isinstance(m, Mapping):
            raise TypeError(f"{arg} must be a mapping of parameter name to values, got {m!r}")
    if table is not None and samples is not None:
        raise TypeError("table and samples both give the 'run' dimension: pass one of them")
    if samples is not None and count is None:
        raise TypeError("samples needs count: the number of random runs")
    if count is not None and samples is None:
        raise TypeError("count is the number of random samples: pass samples too")
    entries: dict[str, Parameter] = {}
    for source, names in (("grid", grid), ("table", table or {}), ("samples", samples or {}), ("fixed", fixed)):
        for name in names:
            if name in ("scenario", "variant"):
                raise _core.ControlError(
                    f"{source}[{name!r}]: sweep {name}s with the {'scenario argument' if name == 'scenario' else 'variants argument'}"
                )
            if name in entries:
                raise _core.ControlError(f"{source}[{name!r}]: {name!r} is given twice")
            found = {resolve(name, sc.plant, f"{source}[{name!r}]") for sc in scenarios.values()}
            entries[name] = found.pop()
    axes: dict[str, NDArray[Any]] = {}
    if len(scenarios) > 1:
        axes["scenario"] = np.array(list(scenarios), dtype=object)
    variant_entry = resolve("variant", next(iter(scenarios.values())).plant)
    variant_values = _distinct(_values("variant", variants, "variants", variant_entry), "variants")
    if len(variant_values) > 1:
        axes["variant"] = variant_values
    for name, values in grid.items():
        axes[name] = _distinct(_values(name, values, f"grid[{name!r}]", entries[name]), f"grid[{name!r}]")
    run: dict[str, NDArray[Any]] = {}
    if table is not None:
        run = {k: _values(k, v, f"table[{k!r}]", entries[k]) for k, v in table.items()}
        lengths = {k: len(v) for k, v in run.items()}
        if len(set(lengths.values())) > 1:
            raise _core.ControlError(f"table columns must have one length, got {lengths}")
    if samples is not None:
        if isinstance(count, bool) or not isinstance(count, (int, np.integer)):
            raise TypeError(f"count must be an integer (the number of random runs), got {count!r}")
        if count < 1:
            raise _core.ControlError(f"count must be a positive integer, got {count!r}")
        rng = np.random.default_rng(seed)
        with _laid_out(f"count={count!r} random runs"):
            run = {k: _draw(k, v, int(count), rng, entries[k]) for k, v in samples.items()}
    fixed_values = {k: entries[k].read(v, f"fixed[{k!r}]") for k, v in fixed.items()}
    checked: dict[str, dict[str, NDArray[Any]]] = {
        "grid": {k: axes[k] for k in grid},
        "table": run if table is not None else {},
        "fixed": {k: np.array([v]) for k, v in fixed_values.items()},
    }
    for source, columns_of in checked.items():
        for name, column in columns_of.items():
            for i, v in enumerate(column):
                where = f"{source}[{name!r}]" + (f"[{i}]" if source != "fixed" else "")
                _check_plant_value(name, entries[name], v, where, scenarios)
    for name in samples or {}:
        for v in (run[name].min(), run[name].max()) if entries[name].kind == "real" else ():
            _check_plant_value(name, entries[name], v, f"samples[{name!r}]", scenarios)
    dims = tuple(axes) + (("run",) if run else ())
    shape = tuple(len(v) for v in axes.values()) + ((len(next(iter(run.values()))),) if run else ())
    size = math.prod(shape)
    columns: dict[str, NDArray[Any]] = {}
    with _laid_out(f"{size} runs ({' x '.join(map(str, shape))})"):
        index = np.indices(shape, dtype=np.int64).reshape(len(shape), size) if shape else np.zeros((0, 1), np.int64)
        for d, (name, axis) in enumerate(axes.items()):
            columns[name] = axis[index[d]]
        for name, draws in run.items():
            columns[name] = draws[index[-1]]
        for name, value in fixed_values.items():
            columns[name] = np.full(size, value, dtype=object if isinstance(value, str) else None)
    if "variant" not in columns:
        columns["variant"] = np.full(size, variant_values[0], dtype=object)
    entries["variant"] = variant_entry
    if "scenario" in axes:
        entries["scenario"] = SCENARIO
    times = {(float(fixed_values.get("dt", sc.dt)), float(fixed_values.get("t_end", sc.t_end)))
             for sc in scenarios.values()}
    if traces and (any(n in axes or n in run for n in ("dt", "t_end")) or len(times) > 1):
        raise _core.ControlError("traces need one time grid: dt and t_end cannot vary over the sweep")
    if traces:
        _check_one_layout(scenarios)
    return Plan(scenarios, dims, shape, axes, run, columns, entries, fixed_values, seed, record_every, traces)


def _check_one_layout(scenarios: Mapping[str, Scenario]) -> None:
    """Traces are arrays over one set of signal names (the first scenario's plant's): scenarios of
    plants with other states, inputs or outputs are refused, not truncated and mislabelled."""
    from pmlrs.sweeps.execute import TRACED

    layouts = {name: tuple(tuple(getattr(sc.plant, f)) for f in TRACED.values()) for name, sc in scenarios.items()}
    first, *others = layouts
    for name in others:
        if layouts[name] != layouts[first]:
            field = next(f for f, a, b in zip(TRACED.values(), layouts[first], layouts[name]) if a != b)
            raise _core.ControlError(
                f"traces need one plant's signals, but the scenarios {first!r} and {name!r} have other "
                f"{field} ({', '.join(getattr(scenarios[first].plant, field))} and "
                f"{', '.join(getattr(scenarios[name].plant, field))}): sweep them with traces of their own"
            )


def _check_plant_value(name: str, entry: Parameter, value: Any, where: str, scenarios: Mapping[str, Scenario]) -> None:
    """A simulated plant's parameter (``m``) or its relative error (``mismatch.m``), checked by the core
    on each scenario's plant before any run."""
    if entry is not PLANT_PARAMETER and not name.startswith("mismatch."):
        return
    p = name.partition(".")[2] or name
    for sc in scenarios.values():
        v = float(value) if entry is PLANT_PARAMETER else sc.plant.parameters[p] * (1.0 + float(value))
        _core.with_parameters(sc.plant, {p: v}, where)


def _scenarios(scenario: object) -> dict[str, Scenario]:
    if isinstance(scenario, Scenario):
        return {scenario.name: scenario}
    if isinstance(scenario, str):
        return {scenario: Scenario.named(scenario)}
    if isinstance(scenario, Sequence) and not isinstance(scenario, str) and len(scenario) == 0:
        raise _core.ControlError("scenario is an empty list: a sweep needs at least one scenario")
    if isinstance(scenario, Sequence) and all(isinstance(s, str) for s in scenario):
        if len(set(scenario)) != len(scenario):
            raise _core.ControlError(f"scenario lists a name twice: {list(scenario)}")
        return {s: Scenario.named(s) for s in scenario}
    raise TypeError(f"scenario must be a scenario name, a pmlrs.Scenario or a list of names, got {scenario!r}")
