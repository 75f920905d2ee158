"""The figures (pmlrs.plots) and the paper's figure task: altitude drawn upward for an output whose
axis points down, the exact run overlaid on the paper figures, waypoints and segment joints
marked, every text at least 9 pt, ``ax=`` on every function and pyplot-managed figures
(issue 14: "the figures overlay exact and PML runs, mark waypoints/segment joints, draw
altitude (−z) upward with the axis labelled, and use readable fonts")."""

from __future__ import annotations

import dataclasses
import math
import types

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import matplotlib.text
import numpy as np
import pytest

import pmlrs
from pmlrs import _plants, plots
from pmlrs.paper import figures as paper_figures
from pmlrs.paper.scenarios import waypoint_times

VARIANTS = ("exact", "pml", "pml-cellwise")
#: Past the first joint of each waypoint scenario (5π ≈ 15.7 s; 2.5π ≈ 7.85 s), not the second.
T_END = {"tricycle-waypoints": 17.0, "quadrotor-waypoints": 9.0}


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.fixture(scope="module")
def runs():
    return {s: {v: pmlrs.simulate(s, controller=v, t_end=t) for v in VARIANTS} for s, t in T_END.items()}


@pytest.fixture(scope="module")
def tri(runs):
    return runs["tricycle-waypoints"]


@pytest.fixture(scope="module")
def quad(runs):
    return runs["quadrotor-waypoints"]


def _line(ax, label):
    lines = [ln for ln in ax.get_lines() if ln.get_label() == label]
    assert len(lines) == 1, [ln.get_label() for ln in ax.get_lines()]
    return lines[0]


def _labels(ax) -> list[str]:
    return [ln.get_label() for ln in ax.get_lines()]


def _vertical_lines(ax) -> list[float]:
    """The x of every vertical line (axvline) of ``ax``."""
    xs = []
    for ln in ax.get_lines():
        x = np.asarray(ln.get_xdata(), dtype=float)
        if x.size == 2 and x[0] == x[1] and np.allclose(ln.get_ydata(), [0, 1]):
            xs.append(float(x[0]))
    return xs


# ---------------------------------------------------------------------------
# altitude, not z
# ---------------------------------------------------------------------------
def test_the_scenario_table_knows_the_waypoint_times():
    """The times the figures mark are where the references pass SPEC §7's waypoints."""
    spec = {
        "tricycle-waypoints": [(0, 0), (10, 20), (26, 30), (18, 50), (2, 70)],
        "quadrotor-waypoints": [(0, 0, 0), (5, 0, 2), (4, 0, 3), (0, 0, 0)],
    }
    for name, points in spec.items():
        scenario = pmlrs.Scenario.named(name)
        times = waypoint_times(name)
        assert times[0] == 0.0 and times[-1] == pytest.approx(scenario.t_end)
        got = [scenario.reference.value(t)[: len(points[0])] for t in times]
        np.testing.assert_allclose(got, points, atol=1e-9)
    assert waypoint_times("tricycle-ellipse") is None and waypoint_times("no-such-scenario") is None


def test_a_downward_output_is_drawn_as_the_altitude_going_up(quad):
    pml, exact = quad["pml"], quad["exact"]
    assert _plants.info(pml).downward == {"z"}
    ax = plots.plot_path(pml, baseline=exact).axes[0]
    assert ax.get_zlabel() == "altitude −z [m]"
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"
    x, _y, z = _line(ax, "pml").get_data_3d()
    np.testing.assert_array_equal(x, pml.eta[:, 0])
    np.testing.assert_array_equal(z, -pml.eta[:, 2])
    np.testing.assert_array_equal(_line(ax, "reference").get_data_3d()[2], -pml.eta_ref[:, 2])
    np.testing.assert_array_equal(_line(ax, "exact").get_data_3d()[2], -exact.eta[:, 2])
    # the reference climbs from z = 0 to z = 2 m below the start (NED): the altitude goes down to −2
    assert ax.get_zlim()[0] < -1.9

    errors = plots.plot_position_errors(pml, baseline=exact).axes
    assert errors[2].get_ylabel() == "e_−z = zᵣ − z [m]"
    assert errors[0].get_ylabel() == "x − xᵣ [m]"
    np.testing.assert_array_equal(_line(errors[2], "pml").get_ydata(), -pml.error[:, 2])
    np.testing.assert_array_equal(_line(errors[0], "pml").get_ydata(), pml.error[:, 0])

    overview = plots.plot_result(pml).axes
    assert overview[0].get_zlabel() == "altitude −z [m]"
    assert [a.get_ylabel() for a in overview[1:]] == ["e_x [m]", "e_y [m]", "e_−z [m]", "e_ψ [rad]"]
    np.testing.assert_array_equal(_line(overview[3], "pml").get_ydata(), -pml.error[:, 2])

    compare = plots.plot_comparison(quad).axes[0]
    assert compare.get_zlabel() == "altitude −z [m]"
    z = next(ln.get_data_3d()[2] for ln in compare.get_lines() if ln.get_label().startswith("pml ("))
    np.testing.assert_array_equal(z, -pml.eta[:, 2])


def _planar(downward: frozenset[str]) -> types.SimpleNamespace:
    """A made-up planar plant (x, and a height that may point down) with one result."""
    plant = _plants.PlantInfo(
        name="cart", state_names=("x", "h"), input_names=("mu1", "mu2"), output_names=("x", "h"),
        physical_input_names=("u1", "u2"), position_outputs=(0, 1), metric_outputs=types.MappingProxyType({}),
        coordinates=(), downward=downward,
    )
    t = np.linspace(0.0, 4.0, 81)
    ref = np.column_stack([t, 1.0 + t / 4])
    eta = ref + 0.2 * np.exp(-t)[:, None]
    return types.SimpleNamespace(t=t, state=eta.copy(), eta=eta, eta_ref=ref, error=eta - ref, metrics={},
                                 status="ok", message="", scenario="cart-climb", variant="pml", plant=plant,
                                 state_names=plant.state_names, output_names=plant.output_names)


def test_the_flip_follows_the_description_not_the_plant_name():
    up = _planar(frozenset())
    down = types.SimpleNamespace(**{**vars(up), "plant": dataclasses.replace(up.plant, downward=frozenset({"h"}))})
    ax = plots.plot_path(up).axes[0]
    assert ax.get_ylabel() == "h"  # no unit known for h
    np.testing.assert_array_equal(_line(ax, "pml").get_ydata(), up.eta[:, 1])
    ax = plots.plot_path(down).axes[0]
    assert ax.get_ylabel() == "altitude −h"
    np.testing.assert_array_equal(_line(ax, "pml").get_ydata(), -down.eta[:, 1])
    assert plots.plot_position_errors(down).axes[1].get_ylabel().startswith("e_−h = hᵣ − h")


def test_tricycle_axes_are_drawn_as_simulated(tri):
    ax = plots.plot_path(tri["pml"]).axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x [m]", "y [m]")
    np.testing.assert_array_equal(_line(ax, "pml").get_ydata(), tri["pml"].eta[:, 1])


# ---------------------------------------------------------------------------
# the exact run beside the pml one
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["path", "inputs", "errors"])
def test_the_paper_figures_overlay_the_exact_run(tri, quad, kind):
    draw = {"path": plots.plot_path, "inputs": plots.plot_tricycle_inputs, "errors": plots.plot_position_errors}
    for results in ([tri, quad] if kind != "inputs" else [tri]):
        pml, exact = results["pml"], results["exact"]
        fig = draw[kind](pml, baseline=exact)
        for ax in fig.axes:
            line = _line(ax, "exact")
            assert line.get_linestyle() == "--" and line.get_color() == plots.VARIANT_COLORS["exact"]
            assert _line(ax, "pml").get_linestyle() == "-"
        legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
        assert "exact" in legend and "pml" in legend
        if kind == "errors":
            np.testing.assert_array_equal(_line(fig.axes[1], "exact").get_ydata(), exact.error[:, 1])
        if kind == "inputs":
            np.testing.assert_array_equal(_line(fig.axes[0], "exact").get_ydata(),
                                          exact.state[:, exact.state_names.index("u")])
        title = fig.axes[0].get_title() if kind == "path" else fig.get_suptitle()
        assert title.endswith("[pml, exact dashed]")
        # one result alone still draws, without an exact line
        alone = draw[kind](pml)
        assert all("exact" not in _labels(ax) for ax in alone.axes)


# ---------------------------------------------------------------------------
# waypoints and segment joints
# ---------------------------------------------------------------------------
def test_waypoints_are_marked_on_paths_and_joints_on_time_axes(tri, quad):
    joint = 5 * math.pi  # the only joint within 17 s
    times = waypoint_times("tricycle-waypoints")
    for fig in (plots.plot_position_errors(tri["pml"], baseline=tri["exact"], waypoints=times),
                plots.plot_tricycle_inputs(tri["pml"], baseline=tri["exact"], waypoints=times)):
        for ax in fig.axes:
            assert _vertical_lines(ax) == [joint]
        assert "segment joints" in [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    # without waypoints, none
    assert all(_vertical_lines(ax) == [] for ax in plots.plot_position_errors(tri["pml"]).axes)

    ax = plots.plot_path(tri["pml"], waypoints=times).axes[0]
    marks = _line(ax, "waypoints")
    assert marks.get_marker() == "D" and marks.get_linestyle() == "None"
    # the two waypoints the 17 s run reaches, (0, 0) and (10, 20)
    np.testing.assert_allclose(np.column_stack(marks.get_data()), [(0, 0), (10, 20)], atol=0.05)

    ax = plots.plot_path(quad["pml"], waypoints=waypoint_times("quadrotor-waypoints")).axes[0]
    x, y, z = _line(ax, "waypoints").get_data_3d()
    np.testing.assert_allclose(np.column_stack([x, y, z]), [(0, 0, 0), (5, 0, -2)], atol=0.05)  # altitude −z

    compare = plots.plot_comparison(quad, waypoints=waypoint_times("quadrotor-waypoints"))
    assert "waypoints" in _labels(compare.axes[0])
    for ax in compare.axes[1:]:
        assert _vertical_lines(ax) == [2.5 * math.pi]


def test_the_scenario_task_draws_exact_beside_pml_with_joints(tmp_path, monkeypatch):
    """pmlrs paper's task for one scenario: every paper figure has the exact run and the joints, the
    captions say so, and no figure is left in pyplot."""
    drawn = {}

    def keep(fig, stem, formats=("png",)):
        drawn[str(stem).rsplit("/", 1)[1]] = fig
        return []

    monkeypatch.setattr(plots, "save_figure", keep)
    before = plt.get_fignums()
    job = paper_figures._ScenarioJob("tricycle-waypoints", str(tmp_path), 17.0, ("png",), False, None)
    _rows, figures = paper_figures._scenario_task(job)
    assert plt.get_fignums() == before
    assert sorted(drawn) == ["fig07-tricycle-waypoints-path", "fig08-tricycle-waypoints-inputs",
                             "fig09-tricycle-waypoints-errors", "tricycle-waypoints-compare"]
    for stem in ("fig07-tricycle-waypoints-path", "fig08-tricycle-waypoints-inputs",
                 "fig09-tricycle-waypoints-errors"):
        assert all("exact" in _labels(ax) for ax in drawn[stem].axes), stem
    assert "waypoints" in _labels(drawn["fig07-tricycle-waypoints-path"].axes[0])
    assert _vertical_lines(drawn["fig09-tricycle-waypoints-errors"].axes[0]) == [5 * math.pi]
    captions = {f.stem.rsplit("/", 1)[1]: f.caption for f in figures}
    assert "the pml controller's run (solid) beside the exact controller's (dashed)" in \
        captions["fig07-tricycle-waypoints-path"]
    assert "white diamonds: the waypoints" in captions["fig07-tricycle-waypoints-path"]
    assert "segment joints" in captions["fig09-tricycle-waypoints-errors"]


def test_captions_say_the_altitude_is_drawn_upward(tmp_path, monkeypatch):
    monkeypatch.setattr(plots, "save_figure", lambda *a, **k: [])
    job = paper_figures._ScenarioJob("quadrotor-waypoints", str(tmp_path), 3.0, ("png",), False, None)
    _rows, figures = paper_figures._scenario_task(job)
    captions = {f.stem.rsplit("/", 1)[1]: f.caption for f in figures}
    assert "the altitude −z is drawn upward (z points down" in captions["fig12-quadrotor-waypoints-path"]
    assert "e_−z = zᵣ − z" in captions["quadrotor-waypoints-errors"]
    assert not any("a climb is drawn going down" in c for c in captions.values())


# ---------------------------------------------------------------------------
# readable fonts
# ---------------------------------------------------------------------------
def _study_rows():
    rows = []
    for plant, scenario, paper_n in (("tricycle", "tricycle-ellipse", 13), ("quadrotor", "quadrotor-spiral-descent", 7)):
        rows.append(dict(plant=plant, scenario=scenario, variant="exact", grid="exact", vertices=0, status="ok",
                         rms_error=1.5, tail_max_error=0.004, deviation_from_exact=0.0))
        for variant in ("pml", "pml-cellwise"):
            for n in (5, 9, 13):
                rows.append(dict(plant=plant, scenario=scenario, variant=variant, grid="uniform", vertices=n,
                                 status="ok" if n > 5 or variant == "pml" else "diverged", rms_error=1.5 + 1 / n,
                                 tail_max_error=1 / n**2, deviation_from_exact=2 / n**2))
            rows.append(dict(plant=plant, scenario=scenario, variant=variant, grid="paper", vertices=paper_n,
                             status="ok", rms_error=1.49, tail_max_error=0.1, deviation_from_exact=0.1))
    return rows


def _small_texts(fig) -> list[tuple[str, float]]:
    fig.draw_without_rendering()  # makes the tick labels
    return [(t.get_text(), t.get_fontsize()) for t in fig.findobj(matplotlib.text.Text)
            if t.get_visible() and t.get_text().strip() and t.get_fontsize() < plots.MIN_FONT_SIZE]


FIGURES = {
    "tricycle path": lambda tri, quad: plots.plot_path(tri["pml"], baseline=tri["exact"],
                                                       waypoints=waypoint_times("tricycle-waypoints")),
    "quadrotor path": lambda tri, quad: plots.plot_path(quad["pml"], baseline=quad["exact"],
                                                        waypoints=waypoint_times("quadrotor-waypoints")),
    "inputs": lambda tri, quad: plots.plot_tricycle_inputs(tri["pml"], baseline=tri["exact"],
                                                           waypoints=waypoint_times("tricycle-waypoints")),
    "tricycle errors": lambda tri, quad: plots.plot_position_errors(tri["pml"], baseline=tri["exact"]),
    "quadrotor errors": lambda tri, quad: plots.plot_position_errors(quad["pml"], baseline=quad["exact"],
                                                                     waypoints=waypoint_times("quadrotor-waypoints")),
    "tricycle compare": lambda tri, quad: plots.plot_comparison(tri, waypoints=waypoint_times("tricycle-waypoints")),
    "quadrotor compare": lambda tri, quad: plots.plot_comparison(quad, waypoints=waypoint_times("quadrotor-waypoints")),
    "grid study": lambda tri, quad: plots.plot_grid_study(_study_rows()),
    "tricycle result": lambda tri, quad: plots.plot_result(tri["pml"], baseline=tri["exact"]),
    "quadrotor result": lambda tri, quad: plots.plot_result(quad["pml"]),
    "SimResult.plot": lambda tri, quad: quad["pml"].plot()[0].figure,
}


@pytest.mark.parametrize("name", list(FIGURES))
def test_every_text_is_at_least_9_pt(tri, quad, name):
    fig = FIGURES[name](tri, quad)
    assert not _small_texts(fig), _small_texts(fig)


def test_the_paper_task_figures_are_readable(tmp_path, monkeypatch):
    drawn = []
    monkeypatch.setattr(plots, "save_figure", lambda fig, *a, **k: drawn.append(fig) or [])
    for scenario in ("tricycle-waypoints", "quadrotor-spiral-descent"):
        paper_figures._scenario_task(paper_figures._ScenarioJob(scenario, str(tmp_path), 2.0, ("png",), False, None))
    assert len(drawn) == 4 + 3
    for fig in drawn:
        assert not _small_texts(fig), (fig.get_suptitle() or fig.axes[0].get_title(), _small_texts(fig))


# ---------------------------------------------------------------------------
# ax= and pyplot
# ---------------------------------------------------------------------------
def test_every_plot_function_returns_a_pyplot_figure_and_takes_ax(tri, quad):
    pml = tri["pml"]
    made = [plots.plot_tricycle_path(pml), plots.plot_quadrotor_path(quad["pml"]), plots.plot_path(pml),
            plots.plot_tricycle_inputs(pml), plots.plot_position_errors(pml), plots.plot_comparison(tri),
            plots.plot_grid_study(_study_rows()), plots.plot_result(pml)]
    for fig in made:
        assert plt.fignum_exists(fig.number)
    plt.close("all")

    fig, ax = plt.subplots()
    assert plots.plot_tricycle_path(pml, ax=ax) is fig and plots.plot_path(pml, ax=ax) is fig
    assert "pml" in _labels(ax)
    fig3 = plt.figure()
    ax3 = fig3.add_subplot(projection="3d")
    assert plots.plot_quadrotor_path(quad["pml"], ax=ax3) is fig3 and plots.plot_path(quad["pml"], ax=ax3) is fig3
    with pytest.raises(ValueError, match="3-D Axes"):
        plots.plot_quadrotor_path(quad["pml"], ax=ax)
    with pytest.raises(TypeError, match="one matplotlib Axes"):
        plots.plot_tricycle_path(pml, ax=[ax])

    fig, axes = plt.subplots(2, 1)
    assert plots.plot_tricycle_inputs(pml, ax=axes, baseline=tri["exact"]) is fig
    assert all("exact" in _labels(a) for a in axes) and fig.get_suptitle() == ""
    fig, axes = plt.subplots(2, 1)
    assert plots.plot_position_errors(pml, ax=axes, title="mine") is fig and axes[0].get_title() == "mine"
    with pytest.raises(ValueError, match="2 matplotlib Axes"):
        plots.plot_position_errors(pml, ax=axes[:1])

    fig, axes = plt.subplots(1, 3)
    assert plots.plot_comparison(tri, ax=axes) is fig
    fig, axes = plt.subplots(3, 2)
    assert plots.plot_grid_study(_study_rows(), ax=axes) is fig
    assert axes[0, 0].get_legend() is not None
    fig, axes = plt.subplots(1, 5)
    assert plots.plot_result(pml, ax=axes) is fig


def test_detached_figures_stay_out_of_pyplot(tri):
    before = plt.get_fignums()
    with plots._detached():
        fig = plots.plot_comparison(tri)
    assert plt.get_fignums() == before
    assert not hasattr(fig, "number")
    assert plt.fignum_exists(plots.plot_path(tri["pml"]).number)  # outside it, pyplot again


def test_a_user_plant_is_drawn_from_its_own_description():
    """The plot looked its plant up by name: every user plant failed ("unknown plant"), and one
    named like a shipped plant was drawn with that plant's conventions (z flipped)."""
    sp = pytest.importorskip("sympy")
    z, v, u = sp.symbols("z v u")
    t = sp.Symbol("t")
    for name, downward in [("lift", None), ("quadrotor", None), ("ned", ["z"])]:
        plant = pmlrs.SymbolicPlant([z, v], [u], [v, u - 9.81], [z], name=name, downward_outputs=downward)
        res = pmlrs.simulate(pmlrs.Scenario(plant, pmlrs.references.Symbolic(t, [1 + t]), [1, 1], 0.01, 2.0), "exact")
        axes = np.ravel(res.plot())
        drawn = axes[0].get_lines()[1].get_ydata()[-1]
        assert drawn == pytest.approx(-3.0 if downward else 3.0)
        assert axes[0].get_ylabel() == ("altitude −z [m]" if downward else "z [m]")
        plt.close(axes[0].figure)
