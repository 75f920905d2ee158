"""The command line under refusals, interrupts and re-runs (issue 9, items 4, 13 and 19).

Whatever could hang or exhaust memory runs in a subprocess with a timeout (and a memory cap).
"""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import pmlrs
from pmlrs import paper, plots
from pmlrs.cli import main

QUICK_PAPER = ["--quick", "--scenario", "tricycle-ellipse", "--no-study", "--no-robustness", "--no-design", "--no-svg",
               "--jobs", "1", "-q"]


def pmlrs_cli(*args, timeout=120, **kwargs):
    return subprocess.run([sys.executable, "-m", "pmlrs", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, **kwargs)


def one_error_line(stderr: str) -> str:
    """The only line of ``stderr``, which must hold no progress-bar fragment and no traceback."""
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert "%|" not in stderr and "Traceback" not in stderr, stderr
    return lines[0]


def snapshot(root: Path) -> dict[str, tuple[bytes, int]]:
    """Every file under ``root``: its bytes and modification time."""
    return {p.relative_to(root).as_posix(): (p.read_bytes(), p.stat().st_mtime_ns)
            for p in sorted(root.rglob("*")) if p.is_file()}


def leftovers(out: Path) -> list[str]:
    """Staging or set-aside directories left beside ``out``."""
    return sorted(p.name for p in out.parent.iterdir() if p.name.startswith(f"{out.name}."))


def interrupt_after(proc: subprocess.Popen, seconds: float, group: bool) -> tuple[str, str, float]:
    """Ctrl-C (SIGINT to the process group, as a terminal does, or to the process only) after ``seconds``.

    Returns stdout, stderr and the seconds from the signal to the exit.
    """
    time.sleep(seconds)
    assert proc.poll() is None, "finished before the interrupt"
    sent = time.perf_counter()
    if group:
        os.killpg(proc.pid, signal.SIGINT)
    else:
        os.kill(proc.pid, signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise
    return out, err, time.perf_counter() - sent


@pytest.fixture
def previous_output(tmp_path):
    """A finished quick ``pmlrs paper`` run in tmp_path/out, and its snapshot."""
    out = tmp_path / "out"
    assert main(["paper", "--out", str(out), *QUICK_PAPER]) == 0
    return out, snapshot(out)


# ---------------------------------------------------------------------------
# item 19 (and 4): refusals of pmlrs run
# ---------------------------------------------------------------------------
def test_run_refusal_is_one_clean_line_and_exit_2():
    """Too many samples to record: exit 2, one line naming the CLI's option, no progress-bar fragment."""
    proc = pmlrs_cli("run", "tricycle-ellipse", "--t-end", "1e9")
    assert proc.returncode == 2, proc.stderr
    line = one_error_line(proc.stderr)
    assert line.startswith("pmlrs run: error: ") and "--record-every" in line, line


def test_run_recording_too_large_for_memory_exits_2():
    """Item 4: a recording that cannot be allocated is refused in one line (under a 2 GiB address-space cap)."""
    def cap():
        resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))

    proc = pmlrs_cli("run", "tricycle-ellipse", "--t-end", "200000", preexec_fn=cap, timeout=300)
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    assert "--record-every" in one_error_line(proc.stderr)


def test_run_record_every(tmp_path):
    out = tmp_path / "r.npz"
    proc = pmlrs_cli("run", "tricycle-ellipse", "--t-end", "20", "--record-every", "10", "--out", out, "-q")
    assert proc.returncode == 0, proc.stderr
    res = pmlrs.load(out)
    np.testing.assert_allclose(res.t, np.arange(201) * 0.1, rtol=0, atol=1e-9)
    full = pmlrs.simulate("tricycle-ellipse", t_end=20)
    assert res.metrics["rms_error"] == full.metrics["rms_error"]  # the metrics use every sample


@pytest.mark.parametrize("value", ["0", "-3", "2.5", str(2**70)])
def test_bad_record_every_is_one_line(value, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["run", "tricycle-ellipse", "--record-every", value])
    assert exc.value.code == 2
    line = one_error_line(capsys.readouterr().err)
    assert "argument --record-every" in line and ("must be" in line or "integer" in line), line


@pytest.mark.parametrize("where, code", [("simulate", 2), ("save", 1)])
def test_run_out_of_memory_is_one_line(where, code, tmp_path, monkeypatch, capsys):
    """No memory for the recording: a refusal (exit 2); later, while saving: a failure (exit 1)."""
    def no_memory(*args, **kwargs):
        raise MemoryError

    if where == "simulate":
        monkeypatch.setattr(pmlrs, "simulate", no_memory)
    else:
        monkeypatch.setattr(pmlrs.io, "save_result", no_memory)
    assert main(["run", "tricycle-ellipse", "--t-end", "0.1", "--out", str(tmp_path / "r.npz"), "-q"]) == code
    assert "out of memory" in one_error_line(capsys.readouterr().err)


def test_run_interrupted_exits_130_cleanly():
    """Ctrl-C during a long run: status 130 and only 'pmlrs: interrupted' (the progress bar is on)."""
    proc = subprocess.Popen([sys.executable, "-m", "pmlrs", "run", "tricycle-ellipse", "--t-end", "50000"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    _, err, _ = interrupt_after(proc, 2.0, group=True)
    assert proc.returncode == 130, err
    assert one_error_line(err) == "pmlrs: interrupted"


# ---------------------------------------------------------------------------
# item 13: paper and study replace their directory whole, or not at all
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("fault", [KeyboardInterrupt, OSError])
def test_failed_rerun_leaves_previous_output_untouched(fault, previous_output, monkeypatch, capsys):
    """A re-run stopped after its figures are written (before index.html) changes nothing."""
    out, before = previous_output

    def broken(*args, **kwargs):
        raise fault("disk full" if fault is OSError else None)

    monkeypatch.setattr(paper.entry, "_write_index", broken)  # where reproduce looks it up
    code = main(["paper", "--out", str(out), *QUICK_PAPER, "--t-end", "2"])
    assert code == (130 if fault is KeyboardInterrupt else 1)
    one_error_line(capsys.readouterr().err)
    assert snapshot(out) == before
    assert leftovers(out) == []


def test_interrupted_paper_subprocess_leaves_previous_output_untouched(previous_output):
    """Ctrl-C in a terminal (every process of the group, workers too) part-way through a re-run."""
    out, before = previous_output
    proc = subprocess.Popen([sys.executable, "-m", "pmlrs", "paper", "--out", str(out), "--t-end", "3", "--no-svg",
                             "--study-vertices", "5,9", "--jobs", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    _, err, _ = interrupt_after(proc, 4.0, group=True)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and err.strip().splitlines()[-1].strip() == "pmlrs: interrupted", err
    assert snapshot(out) == before
    assert leftovers(out) == []


def test_rerun_replaces_the_directory_whole(tmp_path):
    """A re-run without the study drops the previous study; the marker lists exactly the files; the
    directory keeps its mode and, reached through a symlink, stays behind the link."""
    real = tmp_path / "real"
    link = tmp_path / "link"
    link.symlink_to(real, target_is_directory=True)
    assert main(["paper", "--out", str(link), "--quick", "--scenario", "tricycle-ellipse", "--no-svg", "--no-design",
                 "--study-vertices", "5", "--jobs", "1", "-q"]) == 0
    assert (real / "study.md").is_file()
    real.chmod(0o750)
    assert main(["paper", "--out", str(link), *QUICK_PAPER]) == 0
    assert link.is_symlink() and (real / "index.html").is_file()
    assert not (real / "study.md").exists() and not (real / "figures" / "grid-study.png").exists()
    listed = (real / paper.MARKER).read_text().splitlines()[1:]
    assert sorted(listed) == sorted(f for f in paper.expected_files(["tricycle-ellipse"], study=False,
                                                                     formats=("png",)) if f != paper.MARKER)
    assert sorted(listed + [paper.MARKER]) == sorted(snapshot(real))
    assert real.stat().st_mode & 0o777 == 0o750
    assert leftovers(real) == [] and sorted(p.name for p in tmp_path.iterdir()) == ["link", "real"]


def test_study_rerun_replaces_the_directory_whole(tmp_path):
    out = tmp_path / "study"
    for vertices in ("5,7", "5"):
        assert main(["study", "--out", str(out), "--t-end", "0.5", "--vertices", vertices, "--no-svg", "-q",
                     "--jobs", "1"]) == 0
    assert sorted(snapshot(out)) == sorted([paper.MARKER, "study.csv", "study.md", "figures/grid-study.png"])
    assert "| pml | 7 |" not in (out / "study.md").read_text()
    assert leftovers(out) == []


@pytest.mark.parametrize("where", ["user-dir", "marked-dir-with-user-file", "cwd"])
def test_refuses_to_replace_files_pmlrs_did_not_write(where, previous_output, monkeypatch, capsys):
    out, _ = previous_output
    if where == "user-dir":
        out = out.parent / "mine"
        out.mkdir()
        (out / "notes.txt").write_text("mine")
    elif where == "marked-dir-with-user-file":
        (out / "figures" / "notes.txt").write_text("mine")
    else:
        monkeypatch.chdir(out / "figures")
    before = snapshot(out)
    args = ["paper", "--out", ".." if where == "cwd" else str(out), *QUICK_PAPER]
    assert main(args) == 2
    line = one_error_line(capsys.readouterr().err)
    assert line.startswith("pmlrs paper: error: refusing to replace"), line
    assert snapshot(out) == before
    assert leftovers(out) == []


def test_repeated_scenario_runs_once(tmp_path):
    out = tmp_path / "out"
    assert main(["paper", "--out", str(out), *QUICK_PAPER, "--scenario", "tricycle-ellipse"]) == 0
    rows = (out / "results.csv").read_text().splitlines()
    assert len(rows) == 1 + 3, rows
    assert (out / "index.html").read_text().count("<figcaption>") == 4


def test_absurd_jobs_count(tmp_path):
    """More workers than tasks are not started (2**40 used to overflow the pool's queue: a traceback)."""
    proc = pmlrs_cli("paper", "--out", tmp_path / "out", *QUICK_PAPER[:-3], "--jobs", str(2**40), "-q")
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "out" / "index.html").is_file()


def test_interrupt_cancels_queued_tasks(tmp_path):
    """Ctrl-C to the main process only: the pool's queued tasks are dropped, not all run first."""
    script = textwrap.dedent("""
        import sys, time
        from pmlrs import paper
        try:
            paper._run_tasks([(time.sleep, 1.0)] * 30, 2, False, "x", lambda arg, result: None)
        except KeyboardInterrupt:
            sys.exit(130)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    _, err, waited = interrupt_after(proc, 3.0, group=False)
    assert proc.returncode == 130, err
    assert waited < 5.0, waited  # the two running sleeps, not the 15 s of the queue


# ---------------------------------------------------------------------------
# single files are written atomically
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("fault", [KeyboardInterrupt, OSError])
@pytest.mark.parametrize("how", ["plot_result", "save_figure"])
def test_figure_write_that_fails_keeps_the_previous_file(how, fault, tmp_path, monkeypatch):
    result = pmlrs.simulate("tricycle-ellipse", controller="exact", t_end=0.5)
    path = tmp_path / "fig.png"
    if how == "plot_result":
        plots.plot_result(result, path)
    else:
        plots.save_figure(plots.plot_result(result), tmp_path / "fig", ("png",))
    before = path.read_bytes()
    assert before.startswith(b"\x89PNG")

    def half_written(self, fname, **kwargs):
        if hasattr(fname, "write"):
            fname.write(b"partial")
        else:
            Path(fname).write_bytes(b"partial")
        raise fault()

    from matplotlib.figure import Figure

    monkeypatch.setattr(Figure, "savefig", half_written)
    with pytest.raises(fault):
        if how == "plot_result":
            plots.plot_result(result, path)
        else:
            plots.save_figure(plots.plot_result(result), tmp_path / "fig", ("png",))
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig.png"]


def test_a_run_that_stops_early_exits_1_after_its_summary():
    # dt = 2 s is far too coarse for the tricycle: the run diverges at t = 4 s.
    proc = pmlrs_cli("run", "tricycle-ellipse", "--dt", "2", "--t-end", "60", "-q")
    assert proc.returncode == 1, proc.stderr
    assert "status diverged" in proc.stdout and "state diverged at t=4.0" in proc.stdout
    assert pmlrs_cli("run", "tricycle-ellipse", "--t-end", "1", "-q").returncode == 0


def test_an_interrupt_landing_in_a_finalizer_still_ends_the_command(monkeypatch, capsys):
    """Ctrl-C raised inside ``__del__`` or a weakref callback is only reported ("Exception
    ignored") by Python; the command delivers it again and exits 130 without a traceback."""
    from pmlrs import cli

    class Finalizer:
        def __del__(self):
            raise KeyboardInterrupt

    def command(args):
        Finalizer()  # collected at once: its KeyboardInterrupt is unraisable
        for _ in range(10**7):  # the re-delivered interrupt lands here
            pass
        return 0

    monkeypatch.setattr(cli, "_cmd_list", command)
    assert cli.main(["list"]) == 130
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.strip().splitlines()[-1] == "pmlrs: interrupted"
