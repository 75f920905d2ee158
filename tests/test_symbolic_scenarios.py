"""The scenarios on symbolic plants (issue 10, Part 2): unicycle-ellipse and pvtol-circle (pmlrs.registry)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import pmlrs
from pmlrs import _core, _plants, paper, registry

NEW = ("unicycle-ellipse", "pvtol-circle")
VARIANTS = ("exact", "pml", "pml-cellwise")


def pmlrs_cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "pmlrs", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


def test_they_are_listed_after_the_core_scenarios():
    assert registry.names() == list(NEW)
    assert pmlrs.scenarios() == [*_core.scenario_names(), *NEW]


def test_the_plants_describe_themselves():
    unicycle, pvtol = pmlrs.plants.unicycle(), pmlrs.plants.pvtol()
    assert unicycle.state_names == ("x", "y", "theta", "v") and unicycle.input_names == ("v_d1", "omega")
    assert unicycle.relative_degrees == (2, 2)
    assert pvtol.state_names == ("x", "z", "theta", "vx", "vz", "omega", "T", "T_d1")
    assert pvtol.input_names == ("T_d2", "tau") and pvtol.relative_degrees == (4, 4)
    assert pvtol.parameters == {"m": 1.0, "J": 0.1, "g": 9.81}
    assert "pvtol" in pvtol.describe() and "T: 2 integrators" in pvtol.describe()
    boundary, vertices = unicycle.pml_coordinates["theta"]
    assert boundary == ("periodic", 2 * np.pi) and len(vertices) == 13
    boundary, vertices = pvtol.pml_coordinates["theta"]
    assert boundary == "extrapolate" and len(vertices) == 7
    with pytest.raises(ValueError, match="unknown coordinate 'phi'"):
        pmlrs.plants.pvtol(grids={"phi": [0, 1]})
    with pytest.raises(ValueError, match="m must be"):
        pmlrs.plants.pvtol(m=0.0)


@pytest.mark.parametrize("name", NEW)
def test_named_builds_them(name):
    sc = pmlrs.Scenario.named(name)
    assert sc.name == name and sc.dt == 0.01
    assert sc.plant.name == name.split("-")[0]
    assert sc.initial_state.shape == (sc.plant.n_states,)
    sc.initial_state[0] = 99.0  # a fresh state every time
    assert pmlrs.Scenario.named(name).initial_state[0] != 99.0
    info = _plants.info(sc.plant.name)
    assert info == _plants.info(sc.plant) and not info.three_d and not info.downward
    assert list(_plants.builtin_plants()) == ["tricycle", "quadrotor"]


def test_an_unknown_name_lists_every_scenario():
    with pytest.raises(pmlrs.ControlError, match=r"unknown scenario 'x'; expected one of \[.*'pvtol-circle'\]"):
        pmlrs.Scenario.named("x")


@pytest.fixture(scope="module")
def runs():
    return {(n, v): pmlrs.simulate(n, controller=v) for n in NEW for v in VARIANTS}


@pytest.mark.parametrize("name", NEW)
@pytest.mark.parametrize("variant", VARIANTS)
def test_every_variant_runs_to_the_horizon(runs, name, variant):
    res = runs[name, variant]
    sc = pmlrs.Scenario.named(name)
    assert res.status == "ok", res.message
    assert res.t[-1] == sc.t_end and (res.scenario, res.variant, res.plant) == (name, variant, sc.plant.name)
    assert set(res.metrics) == {"final_error", "max_error", "rms_error", "settled_error"}
    if variant == "exact":
        assert res.metrics["final_error"] < 1e-6
    else:  # model mismatch only: close to the exact run, bounded tracking error
        assert res.metrics["final_error"] < 0.2
        assert paper.path_deviation(res, runs[name, "exact"]) < 0.2


def test_the_pvtol_stays_near_hover(runs):
    for variant in VARIANTS:
        res = runs["pvtol-circle", variant]
        theta, thrust = res.state[:, 2], res.state[:, 6]
        assert np.max(np.abs(theta)) < 0.1 and np.min(thrust) > 0


def test_list_and_run(tmp_path):
    proc = pmlrs_cli("list")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[-2].split()[:2] == ["unicycle-ellipse", "unicycle"]
    assert lines[-1].split()[:2] == ["pvtol-circle", "pvtol"]
    plot = tmp_path / "out.png"
    proc = pmlrs_cli("run", "unicycle-ellipse", "--controller", "exact", "--plot", plot, "-q")
    assert proc.returncode == 0, proc.stderr
    assert "unicycle-ellipse [exact]: status ok" in proc.stdout
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_paper_draws_and_tables_them(tmp_path):
    expected = paper.expected_files(list(NEW), study=False, formats=("png",))
    for name in NEW:
        assert f"figures/{name}-path.png" in expected and f"figures/{name}-errors.png" in expected
    assert set(expected) <= set(paper.expected_files(study=False, formats=("png",)))
    report = paper.reproduce(tmp_path / "out", t_end=2.0, scenarios=list(NEW), study=False, formats=("png",),
                             jobs=1, progress=False)
    written = sorted(str(p.relative_to(report.out_dir)) for p in report.files)
    assert written == sorted(expected)
    assert {(r["scenario"], r["variant"], r["status"]) for r in report.rows} == {
        (n, v, "ok") for n in NEW for v in VARIANTS
    }
    text = (report.out_dir / "results.md").read_text()
    for name in NEW:
        assert f"| {name} | pml | ok |" in text
    index = (report.out_dir / "index.html").read_text()
    assert "Scenarios on symbolic plants" in index and "figures/pvtol-circle-path.png" in index
