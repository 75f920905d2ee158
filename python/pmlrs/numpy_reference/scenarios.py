"""The scenarios of SPEC §7 (with docs/conventions.md for the chaotic ones).

``SCENARIOS[name]`` is a :class:`Scenario`: a named tuple
``(params, reference, initial_state, dt, t_end)``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .plants import plant_spec
from .quadrotor import QuadrotorParams, hover_state
from .references import (
    QuadrotorChaoticReference,
    Reference,
    TricycleChaoticReference,
    ellipse_reference,
    quadrotor_waypoints_reference,
    quarter_ellipse_chain,
    spiral_reference,
)
from .simulation import SimulationResult, simulate
from .spec import PlantParams
from .tricycle import TricycleParams

__all__ = ["Scenario", "SCENARIOS", "scenario_names", "run_scenario"]


class Scenario(NamedTuple):
    """A plant, a reference, an initial plant state and the time grid."""

    params: PlantParams
    reference: Reference
    initial_state: NDArray[np.float64]
    dt: float
    t_end: float

    @property
    def plant(self) -> str:
        """The name of the plant its parameters belong to, e.g. ``"tricycle"``."""
        return plant_spec(self.params).name


def _build() -> dict[str, Scenario]:
    tricycle = TricycleParams()
    quadrotor = QuadrotorParams()
    hover = hover_state(quadrotor)
    return {
        # Fig. 4-6: x_r = 10 cos 0.1t, y_r = 25 sin 0.1t
        "tricycle-ellipse": Scenario(
            tricycle,
            ellipse_reference(semi_axes=(10.0, 25.0), omega=0.1),
            np.array([5.0, 0.0, np.pi / 2, 0.0, 2.5, 0.0]),
            0.01,
            63.0,
        ),
        # Fig. 7-9: quarter ellipses through (0,0), (10,20), (26,30), (18,50), (2,70)
        "tricycle-waypoints": Scenario(
            tricycle,
            quarter_ellipse_chain(((0, 0), (10, 20), (26, 30), (18, 50), (2, 70)), rate=0.1),
            np.array([0.0, 0.0, np.pi / 2, 0.0, 2.0, 0.0]),
            0.01,
            20 * np.pi,
        ),
        # Fig. 10, eq. 28: z_r = -1 - t/10 (z down: this climbs)
        "quadrotor-spiral-descent": Scenario(
            quadrotor, spiral_reference(vertical_rate=-0.1), hover.copy(), 0.01, 40.0
        ),
        # Fig. 11 (choice): z_r = -1 + t/10
        "quadrotor-spiral-ascent": Scenario(
            quadrotor, spiral_reference(vertical_rate=0.1), hover.copy(), 0.01, 40.0
        ),
        # Fig. 12, eq. 30-32
        "quadrotor-waypoints": Scenario(
            quadrotor, quadrotor_waypoints_reference(), hover.copy(), 0.01, 15 * np.pi
        ),
        # docs/conventions.md: unicycle steered by a time-scaled Lorenz system
        "tricycle-chaotic": Scenario(
            tricycle,
            TricycleChaoticReference(V=1.0, k=0.02, tau=0.1),
            np.array([-1.0, 0.0, np.pi / 2, 0.0, 1.0, 0.0]),
            0.01,
            60.0,
        ),
        # docs/conventions.md: p_r = (0, 0, -1) + 0.05 (λ - λ(0)), τ = 0.05
        "quadrotor-chaotic": Scenario(
            quadrotor,
            QuadrotorChaoticReference(tau=0.05, scale=0.05, origin=(0.0, 0.0, -1.0)),
            hover.copy(),
            0.01,
            40.0,
        ),
    }


#: Every scenario of SPEC §7 by name.
SCENARIOS: dict[str, Scenario] = _build()
for _scenario in SCENARIOS.values():
    _scenario.initial_state.setflags(write=False)  # shared: copy before changing
del _scenario


def scenario_names() -> list[str]:
    """The names of :data:`SCENARIOS`, in SPEC §7's order."""
    return list(SCENARIOS)


def run_scenario(
    name: str,
    variant: str = "pml",
    dt: float | None = None,
    t_end: float | None = None,
    initial_state: ArrayLike | None = None,
    gains: Sequence[ArrayLike] | None = None,
    grids: Mapping[str, ArrayLike] | None = None,
    control_period: float | None = None,
    control_delay: int = 0,
    disturbance: Callable[[float], ArrayLike] | None = None,
    integral_gains: Sequence[float] | None = None,
    limits: Mapping[str, tuple[float, float]] | None = None,
) -> SimulationResult:
    """Simulate scenario ``name``; ``None`` arguments take the scenario's defaults
    (``control_period``, ``control_delay``: sampled-data control, SPEC §6.1;
    ``limits``: actuator limits, SPEC §6.6).

    Raises
    ------
    ValueError
        An unknown scenario name (or any error of :func:`simulate`).
    """
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}, expected one of {scenario_names()}")
    sc = SCENARIOS[name]
    return simulate(
        sc.params,
        variant,
        sc.reference,
        sc.initial_state if initial_state is None else initial_state,
        sc.dt if dt is None else dt,
        sc.t_end if t_end is None else t_end,
        gains=gains,
        grids=grids,
        control_period=control_period,
        control_delay=control_delay,
        disturbance=disturbance,
        integral_gains=integral_gains,
        limits=limits,
    )
