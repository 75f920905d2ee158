"""Plants describe themselves (issue 10): the facts of SPEC §3–§4 that callers
used to hard-wire by plant name or state width."""

from __future__ import annotations

import numpy as np
import pytest

import pmlrs


@pytest.mark.parametrize(
    ("plant", "positions", "metrics", "coordinates"),
    [
        (pmlrs.Tricycle(), (0, 1), {}, {"theta": (2, True), "w": (3, False)}),
        (pmlrs.Quadrotor(), (0, 1, 2), {"yaw": 3}, {"psi": (3, True), "theta": (4, False), "phi": (5, False)}),
    ],
    ids=["tricycle", "quadrotor"],
)
def test_a_plant_describes_its_metrics_and_pml_coordinates(plant, positions, metrics, coordinates):
    assert plant.position_outputs == positions
    assert plant.metric_outputs == metrics
    assert list(plant.pml_coordinates) == list(coordinates)
    for name, (boundary, vertices) in plant.pml_coordinates.items():
        state, periodic = coordinates[name]
        assert plant.state_names[state] == name
        assert boundary == (("periodic", 2 * np.pi) if periodic else "extrapolate")
        # The controller's default grids are the description's.
        np.testing.assert_array_equal(pmlrs.Controller(plant, "pml").grids[name], vertices)
    run = pmlrs.simulate(pmlrs.Scenario.named(
        "tricycle-ellipse" if plant.name == "tricycle" else "quadrotor-spiral-descent"), "exact", t_end=0.1)
    expected = {f"{k}_{m}error" for k in ("final", "max", "rms", "settled") for m in ["", *(f"{n}_" for n in metrics)]}
    assert set(run.metrics) == expected


def test_descriptions_are_fresh_copies():
    plant = pmlrs.Tricycle()
    plant.pml_coordinates["theta"][1][:] = 0.0
    assert plant.pml_coordinates["theta"][1][0] == -np.pi
