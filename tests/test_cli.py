"""The ``pmlrs`` command line, through subprocesses (``python -m pmlrs``)."""

from __future__ import annotations

import csv
import re
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pmlrs
from pmlrs import paper, plots

SCENARIOS = (
    "tricycle-ellipse",
    "tricycle-waypoints",
    "quadrotor-spiral-descent",
    "quadrotor-spiral-ascent",
    "quadrotor-waypoints",
    "tricycle-chaotic",
    "quadrotor-chaotic",
    # on symbolic plants (pmlrs.registry), listed after the core's
    "unicycle-ellipse",
    "pvtol-circle",
)
VARIANTS = ("exact", "pml", "pml-cellwise")


def pmlrs_cli(*args, cwd=None, timeout=300):
    return subprocess.run(
        [sys.executable, "-m", "pmlrs", *map(str, args)],
        capture_output=True, text=True, cwd=cwd, timeout=timeout,
    )


def png_size(path: Path) -> tuple[int, int]:
    """(width, height) from a PNG's IHDR chunk; asserts the file is a PNG."""
    data = path.read_bytes()[:33]
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def expected_px(size: tuple[float, float]) -> tuple[int, int]:
    return tuple(int(round(v * plots.DPI)) for v in size)


def assert_one_line_error(proc, code, *needles):
    assert proc.returncode == code, (proc.returncode, proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]
    assert "Traceback" not in proc.stderr


# ---------------------------------------------------------------------------
# help and list
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("sub", [[], ["list"], ["run"], ["paper"], ["study"]])
def test_help(sub):
    proc = pmlrs_cli(*sub, "--help")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: pmlrs")


def test_no_command_is_a_usage_error():
    proc = pmlrs_cli()
    assert proc.returncode == 2
    assert "error" in proc.stderr


def test_version():
    proc = pmlrs_cli("--version")
    assert proc.returncode == 0
    assert pmlrs.__version__ in proc.stdout


def test_list_names_every_scenario():
    proc = pmlrs_cli("list")
    assert proc.returncode == 0, proc.stderr
    for name in SCENARIOS:
        assert re.search(rf"^{re.escape(name)}\s", proc.stdout, re.M), name
    names = pmlrs_cli("list", "--names-only").stdout.split()
    assert sorted(names) == sorted(SCENARIOS)


def test_console_script_entry_point():
    """pyproject's [project.scripts] points at pmlrs.cli:main."""
    from pmlrs.cli import main

    assert main(["list", "--names-only"]) == 0


# ---------------------------------------------------------------------------
# run
# ---------------------------------------------------------------------------
def test_run_writes_result_and_plot(tmp_path):
    out, plot = tmp_path / "res.npz", tmp_path / "res.png"
    proc = pmlrs_cli("run", "quadrotor-spiral-descent", "--controller", "exact", "--t-end", "0.5",
                     "--out", out, "--plot", plot)
    assert proc.returncode == 0, proc.stderr
    assert "quadrotor-spiral-descent [exact]: status ok" in proc.stdout
    assert "RMS" in proc.stdout
    res = pmlrs.io.load(out)
    assert res.scenario == "quadrotor-spiral-descent" and res.variant == "exact"
    assert res.t[-1] == pytest.approx(0.5)
    assert png_size(plot) == expected_px(plots.figure_size("result", "quadrotor"))
    # the same run in-process gives the same numbers
    again = pmlrs.simulate("quadrotor-spiral-descent", controller="exact", t_end=0.5)
    np.testing.assert_array_equal(again.state, res.state)


def test_run_csv_and_dt(tmp_path):
    out = tmp_path / "res.csv"
    proc = pmlrs_cli("run", "tricycle-ellipse", "--dt", "0.05", "--t-end", "1", "--out", out, "-q")
    assert proc.returncode == 0, proc.stderr
    res = pmlrs.io.load(out)
    assert res.variant == "pml"  # the default controller
    np.testing.assert_allclose(res.t, np.arange(21) * 0.05, rtol=0, atol=1e-12)


def test_run_with_the_adaptive_integrator(tmp_path):
    out = tmp_path / "res.npz"
    proc = pmlrs_cli("run", "tricycle-ellipse", "--controller", "exact", "--t-end", "1", "--integrator", "rk45",
                     "--rtol", "1e-9", "--atol", "1e-9", "--out", out, "-q")
    assert proc.returncode == 0, proc.stderr
    res = pmlrs.io.load(out)
    assert res.parameters["integrator"] == "rk45" and res.parameters["rtol"] == 1e-9
    again = pmlrs.simulate("tricycle-ellipse", "exact", t_end=1.0, integrator="rk45", rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(again.state, res.state)


BAD_ARGUMENTS = [
    (["run", "tricycle-ellipse", "--integrator", "euler"], ["invalid choice", "euler"]),
    (["run", "tricycle-ellipse", "--rtol", "1e-6"], ["--rtol and --atol are tolerances of --integrator rk45"]),
    (["run", "tricycle-ellipse", "--integrator", "rk45", "--atol", "-1"], ["--atol", ">= 0"]),
    (["run", "no-such-scenario"], ["unknown scenario", "no-such-scenario", "tricycle-ellipse"]),
    (["run", "tricycle-ellipse", "--controller", "fuzzy"], ["invalid choice", "fuzzy"]),
    (["run", "tricycle-ellipse", "--dt", "0"], ["--dt", "> 0"]),
    (["run", "tricycle-ellipse", "--dt", "-0.01"], ["--dt"]),
    (["run", "tricycle-ellipse", "--dt", "nan"], ["--dt"]),
    (["run", "tricycle-ellipse", "--dt", "abc"], ["--dt", "number"]),
    (["run", "tricycle-ellipse", "--t-end", "-1"], ["--t-end"]),
    (["run", "tricycle-ellipse", "--out", "/no/such/dir/r.npz"], ["cannot write", "does not exist"]),
    (["run", "tricycle-ellipse", "--out", "result.txt"], [".npz", ".csv"]),
    (["run", "tricycle-ellipse", "--plot", "/no/such/dir/r.png"], ["cannot write"]),
    (["run"], ["SCENARIO"]),
    (["paper", "--t-end", "0"], ["--t-end"]),
    (["paper", "--scenario", "nope"], ["unknown scenario", "nope"]),
    (["paper", "--study-vertices", "1,5"], ["--study-vertices"]),
    (["paper", "--jobs", "0"], ["--jobs"]),
    (["study", "--vertices", "x"], ["--vertices"]),
    (["frobnicate"], ["invalid choice"]),
]


@pytest.mark.parametrize("args, needles", BAD_ARGUMENTS)
def test_bad_arguments_exit_2_with_one_line(args, needles, tmp_path, monkeypatch, capsys):
    """In-process (fast): every bad argument is exit status 2 and one line on stderr."""
    from pmlrs.cli import main

    monkeypatch.chdir(tmp_path)
    try:
        code = main(args)
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    captured = capsys.readouterr()
    proc = subprocess.CompletedProcess(args, code, captured.out, captured.err)
    assert_one_line_error(proc, 2, *needles)
    assert not list(tmp_path.iterdir())  # nothing written


@pytest.mark.parametrize("index", [0, 1, 2, 7, 12])
def test_bad_arguments_through_a_subprocess(index, tmp_path):
    args, needles = BAD_ARGUMENTS[index]
    proc = pmlrs_cli(*args, cwd=tmp_path)
    assert_one_line_error(proc, 2, *needles)


@pytest.mark.parametrize("sub", ["paper", "study"])
def test_unwritable_output_directory(sub, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    proc = pmlrs_cli(sub, "--out", blocker / "sub", "--t-end", "0.1")
    assert_one_line_error(proc, 2, "output directory")
    from pmlrs.cli import main

    assert main([sub, "--out", str(blocker), "--t-end", "0.1"]) == 2


# ---------------------------------------------------------------------------
# paper and study
# ---------------------------------------------------------------------------
STUDY_N = (5, 9)


@pytest.fixture(scope="module")
def paper_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper") / "out"
    proc = pmlrs_cli("paper", "--out", out, "--t-end", "1.5", "--robustness-runs", "3",
                     "--study-vertices", ",".join(map(str, STUDY_N)), timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "index.html" in proc.stdout
    return out


def test_paper_writes_every_expected_file(paper_dir):
    expected = paper.expected_files(robustness=True, design=True, animations=True)
    animated = ["tricycle-ellipse", "quadrotor-spiral-descent", "unicycle-ellipse", "pvtol-circle"]  # one per plant
    assert [f for f in expected if f.endswith(".gif")] == [f"figures/{n}-animation.gif" for n in animated]
    missing = [f for f in expected if not (paper_dir / f).is_file()]
    assert not missing
    empty = [f for f in expected if (paper_dir / f).stat().st_size == 0]
    assert not empty
    # the paper's figure numbers are all there
    names = {p.name for p in (paper_dir / "figures").iterdir()}
    for number in range(4, 13):
        assert any(n.startswith(f"fig{number:02d}-") and n.endswith(".png") for n in names), number


def test_paper_pngs_are_images_of_the_expected_size(paper_dir):
    import matplotlib.image as mpimg

    checked = 0
    for png in sorted((paper_dir / "figures").glob("*.png")):
        name = png.stem
        plant = "quadrotor" if "quadrotor" in name else "tricycle"
        if name == "grid-study":
            size = plots.figure_size("study", n_plants=2)
        elif name == "robustness":
            size = plots.figure_size("robustness", n_plants=2)
        elif name == "grid-design":
            size = plots.figure_size("design", n_plants=2)
        else:
            kind = name.rsplit("-", 1)[1]
            size = plots.figure_size(kind, plant)
        assert png_size(png) == expected_px(size), name
        img = mpimg.imread(png)
        assert img.shape[:2] == expected_px(size)[::-1]
        # not blank: a figure has both light background and dark ink
        gray = img[..., :3].mean(axis=2)
        assert gray.max() > 0.9 and gray.min() < 0.3, name
        assert gray.std() > 0.02, name
        checked += 1
    expected = paper.expected_files(robustness=True, design=True, animations=True)
    assert checked == len([f for f in expected if f.endswith(".png")])


def test_svgs_are_svg(paper_dir):
    svgs = list((paper_dir / "figures").glob("*.svg"))
    assert svgs
    for svg in svgs:
        head = svg.read_text(errors="replace")[:500]
        assert "<svg" in head or "<?xml" in head


def test_every_text_in_the_saved_figures_is_at_least_9_pt(paper_dir):
    """The SVGs keep their text as text (svg.fonttype none), in points: each figure's smallest font
    (tick labels, legends, notes) is readable at 100 % (issue 14)."""
    for svg in sorted((paper_dir / "figures").glob("*.svg")):
        sizes = [float(v) for v in re.findall(r"font-size: ?([\d.]+)px", svg.read_text(errors="replace"))]
        assert sizes, svg.name
        assert min(sizes) >= plots.MIN_FONT_SIZE, (svg.name, min(sizes))


def test_results_md_lists_every_scenario_and_variant(paper_dir):
    text = (paper_dir / "results.md").read_text()
    for scenario in SCENARIOS:
        for variant in VARIANTS:
            assert re.search(rf"^\| {re.escape(scenario)} \| {re.escape(variant)} \| (ok|singular|diverged) \|",
                             text, re.M), (scenario, variant)
    assert "RMS(pml)/RMS(exact)" in text
    assert "RMS(pml-cellwise)/RMS(exact)" in text


def test_results_csv(paper_dir):
    with open(paper_dir / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert {(r["scenario"], r["variant"]) for r in rows} == {(s, v) for s in SCENARIOS for v in VARIANTS}
    for r in rows:
        assert r["status"] in ("ok", "singular", "diverged")
        assert float(r["t_final"]) <= 1.5 + 1e-9
        if r["variant"] == "exact":
            assert float(r["rms_ratio_to_exact"]) == 1.0
        if r["status"] == "ok":
            assert float(r["rms_error"]) >= 0
        is_quad = r["scenario"].startswith("quadrotor")
        assert (r["rms_yaw_error"] not in ("", "nan")) == is_quad
    # the CSV's numbers are the simulations' own
    ref = pmlrs.simulate("tricycle-ellipse", controller="pml", t_end=1.5)
    row = next(r for r in rows if r["scenario"] == "tricycle-ellipse" and r["variant"] == "pml")
    assert float(row["rms_error"]) == ref.metrics["rms_error"]
    assert float(row["final_error"]) == ref.metrics["final_error"]


def test_table_one(paper_dir):
    md = (paper_dir / "table1.md").read_text()
    assert "matches Table I" in md
    assert "-3.7321" in md and "0.9659" in md and "0.0079" in md
    with open(paper_dir / "table1.csv") as fh:
        rows = list(csv.reader(fh))
    values = np.array([[float(v) for v in r[1:]] for r in rows[1:]])
    np.testing.assert_array_equal(np.round(values, 4), paper.PAPER_TABLE_I)


def test_study_tables(paper_dir):
    with open(paper_dir / "study.csv") as fh:
        rows = list(csv.DictReader(fh))
    for plant in ("tricycle", "quadrotor"):
        for integral in ("False", "True"):  # every run also with integral action (SPEC §6.5)
            prow = [r for r in rows if r["plant"] == plant and r["integral_action"] == integral]
            assert sum(r["variant"] == "exact" for r in prow) == 1
            for variant in ("pml", "pml-cellwise"):
                got = sorted(int(r["vertices"]) for r in prow if r["variant"] == variant and r["grid"] == "uniform")
                assert got == list(STUDY_N)
                assert sum(r["variant"] == variant and r["grid"] == "paper" for r in prow) == 1
    md = (paper_dir / "study.md").read_text()
    assert "## tricycle" in md and "## quadrotor" in md
    assert "integral action: max, 2nd half [m]" in md and "With integral action (Q = I, R = 1):" in md


def test_index_html_shows_every_figure(paper_dir):
    text = (paper_dir / "index.html").read_text()
    pngs = sorted(p.relative_to(paper_dir).as_posix() for p in (paper_dir / "figures").glob("*.png"))
    gifs = sorted(p.relative_to(paper_dir).as_posix() for p in (paper_dir / "figures").glob("*.gif"))
    for image in pngs + gifs:
        assert f"src='{image}'" in text, image
    assert gifs and text.count("<figcaption>") == len(pngs) + len(gifs)
    for number in range(4, 13):
        assert f"Fig. {number} —" in text


def test_study_subcommand(tmp_path):
    out = tmp_path / "study"
    proc = pmlrs_cli("study", "--out", out, "--t-end", "0.5", "--vertices", "5,7", "--no-svg", "-q")
    assert proc.returncode == 0, proc.stderr
    for name in ("study.csv", "study.md", "figures/grid-study.png"):
        assert (out / name).is_file(), name
    assert not (out / "figures" / "grid-study.svg").exists()
    assert png_size(out / "figures" / "grid-study.png") == expected_px(plots.figure_size("study", n_plants=2))


def test_reproduce_in_process_with_saved_results(tmp_path):
    """The Python entry point: a subset of scenarios, no study, runs saved as .npz."""
    report = paper.reproduce(tmp_path, t_end=0.5, scenarios=["tricycle-ellipse"], study=False,
                             formats=("png",), save_results=True, jobs=1, progress=False)
    expected = paper.expected_files(["tricycle-ellipse"], study=False, formats=("png",))
    assert sorted(p.relative_to(tmp_path).as_posix() for p in report.files if p.parent.name != "data") == \
        sorted(expected)
    assert [(r["scenario"], r["variant"]) for r in report.rows] == [("tricycle-ellipse", v) for v in VARIANTS]
    for variant in VARIANTS:
        saved = pmlrs.io.load(tmp_path / "data" / f"tricycle-ellipse--{variant}.npz")
        row = next(r for r in report.rows if r["variant"] == variant)
        assert saved.variant == variant
        assert saved.metrics["rms_error"] == row["rms_error"]
    assert not (tmp_path / "study.md").exists()
    assert "study.md" not in (tmp_path / "index.html").read_text()
