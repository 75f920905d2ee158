"""Figures, reports and the CLI read plant facts from the plant's description (pmlrs._plants).

A made-up plant that provides only a description (two position outputs, one
metric output, an input state) gets its figures, sizes, titles and summary
with no code that knows its name.
"""

from __future__ import annotations

import types

import numpy as np
import pytest

import pmlrs
from pmlrs import _plants, cli, paper, plots
from pmlrs._plants import Coordinate, PlantInfo


@pytest.mark.parametrize("plant", [pmlrs.Tricycle(), pmlrs.Quadrotor()])
def test_info_of_a_plant_its_name_and_a_result_agree(plant):
    by_plant = _plants.info(plant)
    assert _plants.info(plant.name) == by_plant
    scenario = next(n for n in pmlrs.scenarios() if pmlrs.Scenario.named(n).plant.name == plant.name)
    result = pmlrs.simulate(scenario, t_end=0.0)
    assert _plants.info(result) == _plants.info(result.plant)
    assert by_plant.position_outputs == tuple(plant.position_outputs)
    assert dict(by_plant.metric_outputs) == plant.metric_outputs
    assert [c.name for c in by_plant.coordinates] == list(plant.pml_coordinates)


def test_builtin_facts():
    tricycle, quadrotor = _plants.info("tricycle"), _plants.info("quadrotor")
    assert list(_plants.builtin_plants()) == ["tricycle", "quadrotor"]  # the scenario table's order
    assert not tricycle.three_d and quadrotor.three_d
    assert dict(quadrotor.metric_outputs) == {"yaw": 3} and not tricycle.metric_outputs
    assert [s for s, _sym, _unit in tricycle.input_panels] == ["u", "nu"] and quadrotor.input_panels == ()
    assert tricycle.position_unit == quadrotor.position_unit == "m"
    assert [c.periodic for c in quadrotor.coordinates] == [True, False, False]
    assert [c.uniform for c in quadrotor.coordinates] == [True, False, False]


def test_unknown_plant_name_is_a_value_error():
    with pytest.raises(ValueError, match="unknown plant 'boat'"):
        _plants.info("boat")
    with pytest.raises(TypeError):
        _plants.info(object())


@pytest.mark.parametrize("name", ["tricycle", "quadrotor"])
def test_uniform_grids_span_each_coordinates_default_vertices(name):
    grids = paper.uniform_grids(name, 9)
    for c in _plants.info(name).coordinates:
        np.testing.assert_array_equal(grids[c.name], np.linspace(c.vertices[0], c.vertices[-1], 9))


# ---------------------------------------------------------------------------
# a plant the package has never heard of
# ---------------------------------------------------------------------------
BOAT = PlantInfo(
    name="boat",
    state_names=("x", "y", "psi", "u", "r"),
    input_names=("mu1", "mu2"),
    output_names=("x", "y", "psi"),
    physical_input_names=("thrust", "rudder"),
    position_outputs=(0, 1),
    metric_outputs=types.MappingProxyType({"heading": 2}),
    coordinates=(Coordinate("psi", ("periodic", 2 * np.pi), tuple(np.linspace(-np.pi, np.pi, 9))),),
)


def _boat_result(n: int = 200, status: str = "ok") -> types.SimpleNamespace:
    t = np.linspace(0.0, 10.0, n)
    ref = np.stack([np.cos(t), np.sin(t), t / 10], axis=1)
    eta = ref + 0.1 * np.exp(-t)[:, None]
    state = np.column_stack([eta, np.ones(n), np.zeros(n)])
    err = eta - ref
    pos = np.sqrt(np.sum(err[:, :2] ** 2, axis=1))
    metrics = {"final_error": pos[-1], "max_error": pos.max(), "rms_error": np.sqrt(np.mean(pos**2)),
               "final_heading_error": abs(err[-1, 2]), "max_heading_error": np.abs(err[:, 2]).max(),
               "rms_heading_error": np.sqrt(np.mean(err[:, 2] ** 2))}
    return types.SimpleNamespace(
        t=t, state=state, eta=eta, eta_ref=ref, error=err, metrics=metrics, status=status,
        message="" if status == "ok" else "stopped", scenario="boat-circle", variant="pml", plant=BOAT,
        state_names=BOAT.state_names, output_names=BOAT.output_names,
    )


def test_figure_sizes_follow_the_description():
    assert plots.figure_size("path", BOAT) == plots.figure_size("path", "tricycle")  # planar
    assert plots.figure_size("errors", BOAT) == (6.4, 1.0 + 1.45 * 3)
    assert plots.figure_size("compare", BOAT) == plots.figure_size("compare", "quadrotor")  # one metric panel
    with pytest.raises(ValueError, match="depends on the plant"):
        plots.figure_size("path")


def _texts(fig) -> list[str]:
    return [t.get_text() for ax in fig.axes for t in (ax.title, ax.xaxis.label, ax.yaxis.label)] + [
        fig.get_suptitle()]


def test_made_up_plant_gets_its_figures():
    result = _boat_result()
    errors = plots.plot_position_errors(result)
    assert len(errors.axes) == 3
    assert errors.get_suptitle() == "boat-circle: position and heading errors [pml]"
    assert "ψ − ψᵣ [rad]" in _texts(errors)

    path = plots.plot_path(result)
    assert path.axes[0].name != "3d" and path.axes[0].get_xlabel() == "x [m]"
    assert path.axes[0].get_title() == "boat-circle: reference and boat path [pml]"

    compare = plots.plot_comparison({"exact": result, "pml": _boat_result(status="diverged")})
    texts = _texts(compare)
    assert "heading error |ψ − ψᵣ|" in texts and "|e_ψ| [rad]" in texts
    assert len(compare.axes) == 1 + 3  # path, error norm, heading, distance from exact

    overview = plots.plot_result(result)
    texts = _texts(overview)
    assert len(overview.axes) == 1 + 3 + 1  # path, three output errors, the input state u
    assert "u₁ [m/s]" in texts and "e_ψ [rad]" in texts
    assert overview.get_suptitle().startswith("boat-circle: path, errors and inputs u₁ [pml]")

    inputs = plots.plot_tricycle_inputs(result)
    assert inputs.get_suptitle() == "boat-circle: control inputs u₁ [pml]"
    assert np.allclose(plots.error_norm(result), np.sqrt(np.sum(result.error[:, :2] ** 2, axis=1)))


def test_made_up_plant_gets_its_summary_and_grids(capsys):
    cli._print_summary(_boat_result(), 0.1)
    out = capsys.readouterr().out.splitlines()
    assert out[1].startswith("  position error: final ") and out[1].endswith(" m")
    assert out[2].startswith("  heading error:  final ") and out[2].endswith(" rad")
    grids = paper.uniform_grids(BOAT, 5)
    assert list(grids) == ["psi"]
    np.testing.assert_array_equal(grids["psi"], np.linspace(-np.pi, np.pi, 5))


def test_made_up_plant_gets_its_report_row():
    from pmlrs.paper.runs import _row

    result = _boat_result()
    row = _row("boat-circle", "pml", result, result)
    assert row["plant"] == "boat"
    assert row["rms_heading_error"] == result.metrics["rms_heading_error"]
    assert np.isnan(row["rms_yaw_error"])  # the built-in plants' metric columns are always there
    assert row["deviation_from_exact"] == 0.0


def test_uniform_grids_refuse_more_vertices_than_a_table_holds_before_allocating():
    with pytest.raises(ValueError, match=r"at most pmlrs.MAX_TABLE_ENTRIES = 2147483648 \(a table's entries\), "
                                         r"got 2147483649 for theta"):
        _plants.uniform_grids("tricycle", 2**31 + 1)
