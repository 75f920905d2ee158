"""The names a sweep can vary or fix, and what each one sets (docs/sweeps.md).

One table, :data:`PARAMETERS`, is the source of truth: :func:`resolve` finds a
name's entry for a scenario's plant (the plant describes itself: its state,
physical-input, parameter and PML-coordinate names), checks a value's type and
what Python alone can check, and tells whether the name varies within one
:func:`pmlrs.simulate_batch` call (*run* level: the simulated plant, the initial
state) or needs a call of its own (*group* level: every option the core takes
once per call). The core checks each group's options when its
:class:`~pmlrs.Scenario` is built, so ranges are not written twice.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from pmlrs import _core
from pmlrs._validate import seed as checked_seed
from pmlrs.controller import VARIANTS
from pmlrs.simulation import INTEGRATORS

__all__ = ["Parameter", "PARAMETERS", "resolve", "names"]


def _real(value: object, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(float(value)):
        raise TypeError(f"{where} must be a finite real number, got {value!r}")
    return float(value)


def _integer(value: object, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{where} must be an integer, got {value!r}")
    return int(value)


def _flag(value: object, where: str) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{where} must be True or False, got {value!r}")
    return bool(value)


def _text(value: object, where: str) -> str:
    if not isinstance(value, str):
        raise TypeError(f"{where} must be a str, got {value!r}")
    return value


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One entry of :data:`PARAMETERS`: a name (``prefix.<what>`` for a family) and how its values are read."""

    #: The name, or for a family the prefix before the dot (``noise`` of ``noise.x``).
    name: str
    #: ``"run"``: varies inside one simulate_batch call; ``"group"``: one call per value.
    level: str
    #: ``"real"``, ``"int"``, ``"bool"`` or ``"str"``: the type of its values.
    kind: str
    #: What a value sets, for the docs and for error messages.
    doc: str
    #: What names follow the dot, from the scenario's plant (``None``: no dot).
    members: Callable[[Any], Sequence[str]] | None = None
    #: A domain check Python alone can do (the core checks the rest per group).
    check: Callable[[Any, str], None] | None = None

    def read(self, value: object, where: str) -> Any:
        """``value`` as this parameter's type, or a ``TypeError`` / ``ControlError`` naming ``where``."""
        read = {"real": _real, "int": _integer, "bool": _flag, "str": _text}[self.kind]
        out = read(value, where)
        if self.check is not None:
            self.check(out, where)
        return out


def _at_least(bound: float) -> Callable[[Any, str], None]:
    def check(value: Any, where: str) -> None:
        if not value >= bound:
            raise _core.ControlError(f"{where} must be >= {bound:g}, got {value!r}")

    return check


def _above(bound: float) -> Callable[[Any, str], None]:
    def check(value: Any, where: str) -> None:
        if not value > bound:
            raise _core.ControlError(f"{where} must be > {bound:g}, got {value!r}")

    return check


def _seed(value: Any, where: str) -> None:
    checked_seed(where, value)


def _vertex_count(value: Any, where: str) -> None:
    _at_least(2)(value, where)
    if value > _core.MAX_TABLE_ENTRIES:  # refused before np.linspace tries to allocate them
        raise _core.ControlError(f"{where} must be at most pmlrs.MAX_TABLE_ENTRIES = {_core.MAX_TABLE_ENTRIES} "
                                 f"(the vertex values of a table), got {value!r}")


def _variant(value: Any, where: str) -> None:
    if value not in VARIANTS:
        raise _core.ControlError(f"{where} must be a controller variant, one of {list(VARIANTS)}; got {value!r}")


def _integrator(value: Any, where: str) -> None:
    if value not in INTEGRATORS:
        raise _core.ControlError(f"{where} must be an integrator, one of {list(INTEGRATORS)}; got {value!r}")


def _coordinates(plant: Any) -> list[str]:
    return list(plant.pml_coordinates)


#: Every sweepable name (docs/sweeps.md has the table with examples). A family's members come from
#: the scenario's plant, so a plant of one's own has its own names with no change here.
PARAMETERS: tuple[Parameter, ...] = (
    Parameter("variant", "group", "str", "the controller variant (SPEC §2)", check=_variant),
    Parameter("dt", "group", "real", "the time step [s]", check=_above(0.0)),
    Parameter("t_end", "group", "real", "the horizon [s]", check=_at_least(0.0)),
    Parameter("control_period", "group", "real", "sampled-data control period [s] (SPEC §6.1)", check=_above(0.0)),
    Parameter("control_delay", "group", "int", "computation delay in control periods (SPEC §6.1)",
              check=_at_least(0)),
    Parameter("integral_action", "group", "bool", "integral action with Q = I, R = 1 (SPEC §6.5)"),
    Parameter("integrator", "group", "str", "the integrator, rk4 or rk45 (SPEC §6.7)", check=_integrator),
    Parameter("rtol", "group", "real", "rk45's relative tolerance (SPEC §6.7)", check=_above(0.0)),
    Parameter("atol", "group", "real", "rk45's absolute tolerance (SPEC §6.7)", check=_at_least(0.0)),
    Parameter("noise_seed", "group", "int", "the sensor-noise generator's seed (SPEC §6.3)", check=_seed),
    Parameter("noise", "group", "real", "σ of the sensor noise on a state (SPEC §6.3)",
              members=lambda p: list(p.state_names), check=_at_least(0.0)),
    Parameter("limit", "group", "real", "a symmetric actuator limit (-b, b) on a physical input (SPEC §6.6)",
              members=lambda p: list(p.physical_input_names), check=_at_least(0.0)),
    Parameter("limit_lo", "group", "real", "the lower actuator limit of a physical input (SPEC §6.6)",
              members=lambda p: list(p.physical_input_names)),
    Parameter("limit_hi", "group", "real", "the upper actuator limit of a physical input (SPEC §6.6)",
              members=lambda p: list(p.physical_input_names)),
    Parameter("vertices", "group", "int", "uniform PML grid: vertices on every PML coordinate (SPEC §3)",
              check=_vertex_count),
    Parameter("vertices", "group", "int", "uniform PML grid: vertices on one PML coordinate (SPEC §3)",
              members=_coordinates, check=_vertex_count),
    Parameter("controller", "group", "real", "a plant parameter the controller believes (SPEC §6.2)",
              members=lambda p: list(p.parameters)),
    Parameter("mismatch", "run", "real",
              "relative error δ of a simulated plant parameter: the plant has p·(1 + δ), the controller "
              "believes p (SPEC §6.2)", members=lambda p: list(p.parameters), check=_above(-1.0)),
    Parameter("dx0", "run", "real", "an offset added to one initial state",
              members=lambda p: list(p.state_names)),
)

#: The simulated plant's own parameters (``m``, ``L``, ...): a bare name, run level.
PLANT_PARAMETER = Parameter("", "run", "real", "a parameter of the simulated plant (and of its controller)")


def resolve(name: object, plant: Any, where: str = "") -> Parameter:
    """The entry of ``name`` for ``plant`` (``m`` is its parameter, ``noise.x`` a member of a family);
    a ``ControlError`` listing the names there are, when it names nothing."""
    if not isinstance(name, str):
        raise TypeError(f"{where or 'a sweep parameter'} name must be a str, got {name!r}")
    prefix, dot, member = name.partition(".")
    for p in PARAMETERS:
        if p.name != prefix or (p.members is None) != (not dot):
            continue
        if p.members is None or member in p.members(plant):
            return p
        raise _core.ControlError(
            f"unknown sweep parameter {name!r}: {prefix}.<name> takes one of {list(p.members(plant))} "
            f"of the {plant.name}"
        )
    if not dot and name in plant.parameters:
        return PLANT_PARAMETER
    raise _core.ControlError(f"unknown sweep parameter {name!r}; expected one of {names(plant)}")


def names(plant: Any) -> list[str]:
    """Every name a sweep on ``plant`` takes, in :data:`PARAMETERS` order, then the plant's parameters."""
    out: list[str] = []
    for p in PARAMETERS:
        out += [p.name] if p.members is None else [f"{p.name}.{m}" for m in p.members(plant)]
    return out + list(plant.parameters)
