"""Disturbances on the plant's state equations (issue 11, SPEC §6.4).

A disturbance adds ``d(t)`` to named state equations of the simulated plant,
``Ẋ = f(X, μ) + d(t)``, evaluated at every RK4 stage in the Rust loop. The
controller does not know it. Pick the states for the physics you want: wind
on the quadrotor is an acceleration on ``v1, v2, v3`` (force / mass), a gust
torque is on ``p, q, r``, lateral slip of the tricycle is a velocity on
``x, y``, and for a symbolic plant any state will do.

Examples
--------
>>> import pmlrs
>>> wind = pmlrs.disturbances.Step({"v1": 0.5}, at=10.0)      # 0.5 m/s² along x from t = 10 s
>>> res = pmlrs.simulate("quadrotor-spiral-descent", "exact", disturbance=wind, t_end=20.0)
>>> res.parameters["disturbance"]
{'kind': 'step', 'values': {'v1': 0.5}, 'at': 10.0}
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from pmlrs import _core
from pmlrs._validate import real, seed

__all__ = ["Disturbance", "Constant", "Step", "Sine", "Noise", "NOISE_COMPONENTS"]

#: Cosines per state in :class:`Noise` (the core's).
NOISE_COMPONENTS: int = _core.DISTURBANCE_NOISE_COMPONENTS


@dataclass(frozen=True)
class Disturbance:
    """Values (or amplitudes, or standard deviations) per state name; the base of the four kinds."""

    values: Mapping[str, float]
    kind: str = field(init=False, default="")

    def __post_init__(self) -> None:
        if not isinstance(self.values, Mapping) or not self.values:
            raise TypeError(f"values must be a non-empty mapping of state name to value, got {self.values!r}")
        object.__setattr__(self, "values", {str(k): real(f"values[{k!r}]", v) for k, v in self.values.items()})

    def _vector(self, plant: _core.Plant) -> list[float]:
        names = list(plant.state_names)
        out = [0.0] * len(names)
        for name, value in self.values.items():
            if name not in names:
                raise _core.ControlError(f"disturbance: unknown state {name!r} of the {plant.name}; expected one of {names}")
            out[names.index(name)] = value
        return out

    def _spec(self, plant: _core.Plant) -> tuple[str, list[float], float, float, int]:
        """What the core takes: ``(kind, values per state, a, b, seed)``."""
        return self.kind, self._vector(plant), 0.0, 0.0, 0

    def describe(self) -> dict[str, Any]:
        """The disturbance as plain data (recorded in ``SimResult.parameters``)."""
        return {"kind": self.kind, "values": dict(self.values)}


@dataclass(frozen=True)
class Constant(Disturbance):
    """``d(t) = values`` for all t."""

    kind: str = field(init=False, default="constant")


@dataclass(frozen=True)
class Step(Disturbance):
    """``d(t) = values`` from ``t = at`` on, 0 before."""

    at: float = 0.0
    kind: str = field(init=False, default="step")

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "at", real("at", self.at))

    def _spec(self, plant: _core.Plant) -> tuple[str, list[float], float, float, int]:
        return self.kind, self._vector(plant), self.at, 0.0, 0

    def describe(self) -> dict[str, Any]:
        """The step as plain data, with its time ``at``."""
        return {**super().describe(), "at": self.at}


@dataclass(frozen=True)
class Sine(Disturbance):
    """``d(t) = values · sin(2π frequency t + phase)``; ``frequency`` in Hz."""

    frequency: float = 1.0
    phase: float = 0.0
    kind: str = field(init=False, default="sine")

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "frequency", real("frequency", self.frequency))
        object.__setattr__(self, "phase", real("phase", self.phase))

    def _spec(self, plant: _core.Plant) -> tuple[str, list[float], float, float, int]:
        return self.kind, self._vector(plant), self.frequency, self.phase, 0

    def describe(self) -> dict[str, Any]:
        """The sine as plain data, with its ``frequency`` and ``phase``."""
        return {**super().describe(), "frequency": self.frequency, "phase": self.phase}


@dataclass(frozen=True)
class Noise(Disturbance):
    """Band-limited noise of standard deviation ``values[state]`` up to ``bandwidth`` Hz.

    Each named state gets a sum of :data:`NOISE_COMPONENTS` cosines,
    ``σ √(2/K) Σ_k cos(ω_k t + φ_k)``, with frequencies uniform in
    ``(0, bandwidth]`` and phases uniform in ``[0, 2π)``, drawn once from a
    ChaCha8 generator seeded ``seed``. Its variance over time is σ², its
    spectrum flat up to ``bandwidth``, and it is smooth, so RK4 integrates
    it as it integrates the plant.
    """

    bandwidth: float = 1.0
    seed: int = 0
    kind: str = field(init=False, default="noise")

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "bandwidth", real("bandwidth", self.bandwidth))
        object.__setattr__(self, "seed", seed("seed", self.seed))
        for name, v in self.values.items():
            if not (math.isfinite(v) and v >= 0):
                raise _core.ControlError(f"disturbance: the noise standard deviation of {name!r} must be finite "
                                         f"and >= 0, got {v!r}")

    def _spec(self, plant: _core.Plant) -> tuple[str, list[float], float, float, int]:
        return self.kind, self._vector(plant), self.bandwidth, 0.0, self.seed

    def describe(self) -> dict[str, Any]:
        """The noise as plain data, with its ``bandwidth`` and ``seed``."""
        return {**super().describe(), "bandwidth": self.bandwidth, "seed": self.seed}
