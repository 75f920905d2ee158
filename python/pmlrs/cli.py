"""The ``pmlrs`` command line (also ``python -m pmlrs``).

::

    pmlrs list                                   # the scenarios of SPEC §7, then on symbolic plants (§8)
    pmlrs run SCENARIO [--controller V] [--dt S] [--t-end S] [--record-every K] [--out FILE.npz|.csv]
              [--plot FILE.png]
    pmlrs paper [--out DIR]                      # every paper experiment: figures, tables, index.html
    pmlrs study [grids] [--out DIR]              # only the grid-resolution study
    pmlrs study robustness [--runs N] [--out DIR] # Monte Carlo on a real-world loop (issue 11)
    pmlrs study design [--out DIR]               # placed grids against uniform and the paper's (issue 13)
    pmlrs sweep SPEC.toml [--scheduler ADDR] [--out FILE.nc|.zarr] [--store DIR]   # docs/sweeps.md

Bad arguments (an unknown scenario or variant, ``dt <= 0``, an unwritable
output, a run whose recording would be too large) exit with status 2 and a
one-line message on stderr; a failure while running exits with status 1, and
Ctrl-C with status 130. Work that takes more than a second shows a tqdm
progress bar on stderr (``--quiet`` hides it).

``paper`` and ``study`` write into a staging directory beside DIR and swap it
into place at the end, so an interrupted or failed run leaves the previous DIR
as it was. DIR is replaced whole: it must be absent, empty or a previous pmlrs
output (its ``.pmlrs-output`` lists what pmlrs wrote); a directory holding other
files is refused, never deleted.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from pmlrs.controller import VARIANTS
from pmlrs.simulation import DEFAULT_ATOL, DEFAULT_RTOL, INTEGRATORS

__all__ = ["main", "build_parser"]

RESULT_SUFFIXES = (".npz", ".csv")
PLOT_SUFFIXES = (".png", ".svg", ".pdf")
QUICK_T_END = 5.0
QUICK_VERTICES = (5, 9, 13, 25)
#: Runs per cell of the robustness study in ``pmlrs paper`` (``--quick``: QUICK_ROBUSTNESS_RUNS).
ROBUSTNESS_RUNS = 200
QUICK_ROBUSTNESS_RUNS = 10
MAX_RECORD_EVERY = 2**63 - 1


class UsageError(Exception):
    """A bad command-line argument found after parsing (exit status 2)."""


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line: ``pmlrs run: error: ...``."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


# ---------------------------------------------------------------------------
# argument types
# ---------------------------------------------------------------------------
def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def _nonnegative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return value


def _int_at_least(text: str, least: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < least:
        raise argparse.ArgumentTypeError(f"must be >= {least}, got {text}")
    return value


def _positive_int(text: str) -> int:
    return _int_at_least(text, 1)


def _nonnegative_int(text: str) -> int:
    return _int_at_least(text, 0)


def _record_every(text: str) -> int:
    value = _positive_int(text)
    if value > MAX_RECORD_EVERY:
        raise argparse.ArgumentTypeError(f"must be <= {MAX_RECORD_EVERY}, got {text}")
    return value


def _vertex_list(text: str) -> tuple[int, ...]:
    try:
        values = tuple(int(v) for v in text.replace(" ", "").split(",") if v)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None
    if not values or any(v < 2 for v in values):
        raise argparse.ArgumentTypeError(f"vertices per axis must be integers >= 2, got {text!r}")
    return tuple(sorted(set(values)))


# ---------------------------------------------------------------------------
# checks that need more than the argument itself
# ---------------------------------------------------------------------------
def _scenario_names() -> list[str]:
    import pmlrs

    return list(pmlrs.scenarios())


def _check_scenario(name: str) -> None:
    names = _scenario_names()
    if name not in names:
        raise UsageError(f"unknown scenario {name!r}; expected one of: {', '.join(names)}")


def _check_output_file(path: str, suffixes: Sequence[str], what: str) -> Path:
    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise UsageError(f"{what} {path!r} must end in {' or '.join(suffixes)}")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"cannot write {what} {path!r}: directory {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise UsageError(f"cannot write {what} {path!r}: permission denied")
    if p.is_dir():
        raise UsageError(f"cannot write {what} {path!r}: it is a directory")
    return p


def _check_output_dir(path: str) -> Path:
    """DIR for ``paper``/``study``: replaceable whole, in a directory where its staging copy can be made."""
    from pmlrs import paper

    p = Path(path)
    if p.exists() and not p.is_dir():
        raise UsageError(f"output directory {path!r} exists and is not a directory")
    try:
        paper.check_replaceable(p)
    except FileExistsError as exc:
        raise UsageError(str(exc)) from None
    parent = p.resolve().parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"cannot create output directory {path!r}: {exc.strerror or exc}") from None
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f"cannot write output directory {path!r}: {str(parent)!r} is not writable")
    return p


def _refusal(exc: Exception, flags: bool = True) -> UsageError:
    """A simulation refused before it ran (a bad combination of arguments), in the CLI's words
    (``flags``: keyword names as the command line's flags; a spec file's keys keep theirs)."""
    if str(exc):
        msg = str(exc).splitlines()[0]
    else:
        msg = "out of memory" if isinstance(exc, MemoryError) else type(exc).__name__
    return UsageError(re.sub(r"\brecord_every\b", "--record-every", msg) if flags else msg)


# ---------------------------------------------------------------------------
# subcommands
# ---------------------------------------------------------------------------
def _cmd_list(args: argparse.Namespace) -> int:
    import pmlrs
    from pmlrs.paper import scenario_description

    names = _scenario_names()
    if args.names_only:
        print("\n".join(names))
        return 0
    rows = []
    for name in names:
        sc = pmlrs.Scenario.named(name)
        rows.append((name, sc.plant.name, f"{sc.dt:g}", f"{sc.t_end:.6g}", scenario_description(name)))
    header = ("scenario", "plant", "dt [s]", "t_end [s]", "reference")
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header[:4])]
    print("  ".join(h.ljust(w) for h, w in zip(header, widths)) + "  " + header[4])
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r[:4], widths)) + "  " + r[4])
    return 0


def _progress(total: int, desc: str, quiet: bool) -> Any:
    from tqdm.auto import tqdm

    # shown only if the work takes more than a second
    return tqdm(total=total, desc=desc, delay=1.0, disable=quiet, leave=False, file=sys.stderr)


def _cmd_run(args: argparse.Namespace) -> int:
    _check_scenario(args.scenario)
    if args.integrator == "rk4" and (args.rtol is not None or args.atol is not None):
        raise UsageError("--rtol and --atol are tolerances of --integrator rk45 (rk4 steps with --dt)")
    out = _check_output_file(args.out, RESULT_SUFFIXES, "result file") if args.out else None
    plot = _check_output_file(args.plot, PLOT_SUFFIXES, "plot file") if args.plot else None
    import pmlrs

    steps = 1 + int(out is not None) + int(plot is not None)
    start = time.perf_counter()
    # the labels wait for the next update: an early refresh would print the bar at once, and tqdm
    # does not erase a bar it printed before its delay, so a refusal's message would be glued to it
    with _progress(steps, f"pmlrs run {args.scenario}", args.quiet) as bar:
        bar.set_postfix_str("simulating", refresh=False)
        try:
            result = pmlrs.simulate(args.scenario, controller=args.controller, dt=args.dt, t_end=args.t_end,
                                    record_every=args.record_every, integrator=args.integrator, rtol=args.rtol,
                                    atol=args.atol)
        except (pmlrs.PmlError, pmlrs.ControlError, MemoryError) as exc:
            # raised before the run starts: the arguments do not fit together, or the recording
            # they ask for does not fit in memory
            raise _refusal(exc) from None
        bar.update()
        if out is not None:
            bar.set_postfix_str("saving", refresh=False)
            from pmlrs.io import save_result

            save_result(result, out)
            bar.update()
        if plot is not None:
            bar.set_postfix_str("plotting", refresh=False)
            from pmlrs.paper.scenarios import waypoint_times
            from pmlrs.plots import plot_result

            plot_result(result, plot, waypoints=waypoint_times(args.scenario))  # joints marked
            bar.update()
    wall = time.perf_counter() - start
    _print_summary(result, wall)
    if out is not None:
        print(f"  wrote {out}")
    if plot is not None:
        print(f"  wrote {plot}")
    # A run that stopped early (singular, diverged) is a failure for scripts and CI.
    return 0 if result.status == "ok" else 1


def _print_summary(result: Any, wall: float) -> None:
    """The run's status and its error metrics (SPEC §6): the position error's, then each extra metric's
    (the quadrotor's yaw), with the units of the plant's outputs."""
    from pmlrs import _plants

    t = result.t
    span = f"t = {t[0]:g} .. {t[-1]:g} s" if len(t) else "no samples"
    print(f"{result.scenario} [{result.variant}]: status {result.status}, {len(t)} samples, {span} ({wall:.2f} s)")
    m = result.metrics or {}
    plant = _plants.info(result)
    errors = [("position", "", plant.position_unit)]
    errors += [(name, f"{name}_", _plants.UNITS.get(plant.output_names[k], ""))
               for name, k in plant.metric_outputs.items()]
    for what, key, unit in errors:
        settled, final, peak, rms = (f"{s}_{key}error" for s in ("settled", "final", "max", "rms"))
        if all(k in m for k in (final, peak, rms)):
            # the error after the transient first: whole-run figures are dominated by the start
            lead = f"after the transient {m[settled]:.4g} {unit} (max over t >= t_end/2), " if settled in m else ""
            print(f"  {what + ' error:':<16}{lead}final {m[final]:.4g} {unit}, max {m[peak]:.4g} {unit}, "
                  f"RMS {m[rms]:.4g} {unit}")
    if result.status != "ok" and result.message:
        print(f"  {result.message}")


def _cmd_paper(args: argparse.Namespace) -> int:
    from pmlrs import ControlError, paper

    t_end = args.t_end if args.t_end is not None else (QUICK_T_END if args.quick else None)
    vertices = args.study_vertices or (QUICK_VERTICES if args.quick else paper.STUDY_VERTICES)
    scenarios = args.scenario or None
    if scenarios:
        for name in scenarios:
            _check_scenario(name)
    out = _check_output_dir(args.out)
    formats = ("png",) if args.no_svg else ("png", "svg")
    try:
        report = paper.reproduce(
            out,
            t_end=t_end,
            scenarios=scenarios,
            study=not args.no_study,
            study_vertices=vertices,
            jobs=args.jobs,
            formats=formats,
            save_results=args.save_results,
            progress=not args.quiet,
            record_every=args.record_every,
            robustness_runs=0 if args.no_robustness else (
                args.robustness_runs or (QUICK_ROBUSTNESS_RUNS if args.quick else ROBUSTNESS_RUNS)),
            design=not args.no_design,
            animations=not (args.no_animations or args.quick),
        )
    except ControlError as exc:  # a simulation refused its arguments (e.g. too long a --t-end)
        raise _refusal(exc) from None
    n_fig = len(report.figures)
    bad = [r for r in report.rows if r["status"] != "ok"]
    print(f"pmlrs paper: {len(report.rows)} runs, {n_fig} figures, {len(report.files)} files in {out} "
          f"({report.wall_time:.1f} s)")
    for r in bad:
        print(f"  {r['scenario']} [{r['variant']}] stopped: {r['status']} — {r['message']}")
    print(f"  open {out / 'index.html'}")
    return 0


def _cmd_study(args: argparse.Namespace) -> int:
    from pmlrs import ControlError, paper

    if args.kind == "robustness":
        return _cmd_robustness(args)
    if args.kind == "design":
        return _cmd_design(args)
    out = _check_output_dir(args.out)
    vertices = args.vertices or paper.STUDY_VERTICES
    formats = ("png",) if args.no_svg else ("png", "svg")
    try:
        report = paper.grid_study(out, vertices=vertices, t_end=args.t_end, jobs=args.jobs, formats=formats,
                                  progress=not args.quiet, record_every=args.record_every)
    except ControlError as exc:
        raise _refusal(exc) from None
    print(f"pmlrs study: {len(report.study_rows)} runs, {len(report.files)} files in {out} "
          f"({report.wall_time:.1f} s)")
    return 0


def _cmd_robustness(args: argparse.Namespace) -> int:
    from pmlrs.paper.output import _staged_output
    from pmlrs.paper.robustness import robustness_study

    out = _check_output_dir(args.out if args.out != "pmlrs-study" else "pmlrs-robustness")
    formats = ("png",) if args.no_svg else ("png", "svg")
    with _staged_output(out) as staging:
        report = robustness_study(staging, runs=args.runs, seed=args.seed, t_end=args.t_end, formats=formats)
    print(f"pmlrs study robustness: {len(report['rows'])} runs in {report['wall_time']:.1f} s; "
          f"summary in {out / 'robustness.md'}")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    import numpy as np

    import pmlrs
    from pmlrs.sweeps.dataset import check_target, write
    from pmlrs.sweeps.spec import read_spec

    try:
        spec = read_spec(args.spec)
    except OSError as exc:
        raise UsageError(f"cannot read {args.spec}: {exc.strerror or exc}") from None
    except (pmlrs.ControlError, TypeError) as exc:
        raise _refusal(exc, flags=False) from None
    try:  # before the sweep runs: a bad --out would lose all its results
        out = check_target(args.out if args.out else Path(args.spec).with_suffix(".nc"))
    except (ValueError, OSError) as exc:
        raise UsageError(str(exc).replace("out=", "--out ", 1)) from None
    for key in ("chunk_size", "errors"):
        if getattr(args, key) is not None:
            spec[key] = getattr(args, key)
    spec.update(scheduler=args.scheduler, store=args.store, threads=args.threads, progress=not args.quiet)
    try:  # what the sweep checks before any run, by the same code; the sweep runs this plan
        checked = pmlrs.sweeps._checked(**spec)
    except (pmlrs.ControlError, TypeError, ValueError) as exc:  # a SweepStoreError too
        raise _refusal(exc, flags=False) from None
    plan = checked[0]
    if args.check:
        calls = sum(-(-n // spec.get("chunk_size", n)) for n in plan.group_sizes())
        shape = " x ".join(f"{d} {n}" for d, n in zip(plan.dims, plan.shape)) or "one point"
        print(f"pmlrs sweep: {args.spec} is valid: {plan.size} runs ({shape}), {calls} call(s) of simulate_batch "
              "at most")
        return 0
    start = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", pmlrs.sweeps.SweepWarning)
        try:
            ds = pmlrs.sweeps._run(*checked)
        except pmlrs.sweeps.SweepError as exc:  # a chunk failed at run time (--errors raise): not a bad spec
            raise RuntimeError(str(exc)) from None
        except (pmlrs.ControlError, TypeError, pmlrs.sweeps.SweepStoreError) as exc:
            raise _refusal(exc, flags=False) from None
    failures = []
    for w in caught:  # the sweep's own warning as one line; any other as Python shows it
        if issubclass(w.category, pmlrs.sweeps.SweepWarning):
            failures.append(str(w.message))
        else:
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    write(ds, out)
    status = ds["status"].values.ravel()
    counts = ", ".join(f"{k} {int((status == k).sum())}" for k in dict.fromkeys(status.tolist()))
    settled = ds["settled_error"].values if "settled_error" in ds else np.array([math.nan])
    finite = settled[np.isfinite(settled)]
    spread = f"; settled error {finite.min():.3g} .. {finite.max():.3g}" if finite.size else ""
    print(f"pmlrs sweep: {status.size} runs ({counts}) in {time.perf_counter() - start:.1f} s{spread}; "
          f"wrote {out}")
    bad = status == "error"
    if bad.any():
        print(f"pmlrs sweep: {failures[0] if failures else ds['message'].values.ravel()[bad][0]}", file=sys.stderr)
        return 1
    return 0


def _cmd_design(args: argparse.Namespace) -> int:
    from pmlrs.paper.design import design_study
    from pmlrs.paper.output import _staged_output

    out = _check_output_dir(args.out if args.out != "pmlrs-study" else "pmlrs-design")
    formats = ("png",) if args.no_svg else ("png", "svg")
    with _staged_output(out) as staging:
        report = design_study(staging, t_end=args.t_end, formats=formats)
    print(f"pmlrs study design: {len(report['rows'])} runs in {report['wall_time']:.1f} s; "
          f"tables and verdicts in {out / 'design.md'}")
    return 0


# ---------------------------------------------------------------------------
# parser
# ---------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of ``pmlrs`` (subcommands ``list``, ``run``, ``paper``, ``study``)."""
    parser = _Parser(
        prog="pmlrs",
        description="PML-model-based trajectory-tracking controllers for a tricycle robot and a quadrotor: "
                    "run the paper's scenarios and reproduce its figures.",
    )
    try:
        from pmlrs import __version__
    except ImportError:  # pragma: no cover
        __version__ = "unknown"
    parser.add_argument("--version", action="version", version=f"pmlrs {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    p = sub.add_parser("list", help="list the scenarios (SPEC §7, §8)",
                       description="List the scenarios of SPEC §7, then those on symbolic plants (SPEC §8), "
                       "with their plant, time step and horizon.")
    p.add_argument("--names-only", action="store_true", help="print only the names, one per line")
    p.set_defaults(func=_cmd_list)

    p = sub.add_parser("run", help="simulate one scenario",
                       description="Simulate one scenario under one controller variant and print its tracking "
                                   "errors; optionally save the result and plot it.")
    p.add_argument("scenario", metavar="SCENARIO", help="a scenario name (see 'pmlrs list')")
    p.add_argument("--controller", "-c", default="pml", choices=VARIANTS, metavar="V",
                   help="controller variant: exact | pml | pml-cellwise (default: pml)")
    p.add_argument("--dt", type=_positive_float, default=None, metavar="S",
                   help="time step in seconds (default: the scenario's)")
    p.add_argument("--t-end", type=_nonnegative_float, default=None, metavar="S",
                   help="horizon in seconds (default: the scenario's)")
    p.add_argument("--record-every", type=_record_every, default=1, metavar="K",
                   help="record every K-th sample (and the last) for long runs; the metrics use every sample "
                        "(default: 1)")
    p.add_argument("--integrator", default="rk4", choices=INTEGRATORS,
                   help="rk4: fixed steps of dt (default, the paper's); rk45: adaptive, as SciPy's RK45, "
                        "samples every dt (SPEC §6.7)")
    p.add_argument("--rtol", type=_positive_float, default=None, metavar="R",
                   help=f"rk45's relative tolerance (default {DEFAULT_RTOL:g})")
    p.add_argument("--atol", type=_nonnegative_float, default=None, metavar="A",
                   help=f"rk45's absolute tolerance (default {DEFAULT_ATOL:g})")
    p.add_argument("--out", "-o", default=None, metavar="FILE",
                   help="save the result to FILE.npz or FILE.csv (read back with pmlrs.load)")
    p.add_argument("--plot", default=None, metavar="FILE",
                   help="draw an overview figure to FILE.png (or .svg, .pdf)")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("paper", help="reproduce every experiment of the paper",
                       description="Run every scenario with the exact, pml and pml-cellwise controllers and write "
                                   "the paper's figures, Table I, results.md/.csv, the grid-resolution study, the "
                                   "robustness study and index.html into DIR.")
    p.add_argument("--out", "-o", default="pmlrs-paper", metavar="DIR",
                   help="output directory, replaced whole at the end; it must be absent, empty or an earlier "
                        "pmlrs output (default: pmlrs-paper/)")
    p.add_argument("--t-end", type=_positive_float, default=None, metavar="S",
                   help="one short horizon for every run instead of the scenarios' own")
    p.add_argument("--quick", action="store_true",
                   help=f"a quick check: --t-end {QUICK_T_END:g} and study vertices "
                        f"{','.join(map(str, QUICK_VERTICES))}")
    p.add_argument("--scenario", action="append", metavar="NAME",
                   help="only this scenario (repeatable; default: all)")
    p.add_argument("--study-vertices", type=_vertex_list, default=None, metavar="N,N,...",
                   help="vertices per axis of the grid-resolution study (default: 5,7,9,13,19,25,37,49)")
    p.add_argument("--no-study", action="store_true", help="skip the grid-resolution study")
    p.add_argument("--robustness-runs", type=_positive_int, default=None, metavar="N",
                   help=f"runs per cell of the robustness study (default: {ROBUSTNESS_RUNS}; --quick: "
                        f"{QUICK_ROBUSTNESS_RUNS})")
    p.add_argument("--no-robustness", action="store_true", help="skip the robustness study")
    p.add_argument("--no-design", action="store_true", help="skip the grid-design study")
    p.add_argument("--no-animations", action="store_true",
                   help="no animated GIF per plant (--quick has none either)")
    p.add_argument("--no-svg", action="store_true", help="write PNG figures only")
    p.add_argument("--save-results", action="store_true",
                   help="also save every run as DIR/data/<scenario>--<variant>.npz")
    p.add_argument("--record-every", type=_record_every, default=1, metavar="K",
                   help="record every K-th sample of each run, for long --t-end (default: 1)")
    p.add_argument("--jobs", "-j", type=_positive_int, default=None, metavar="N",
                   help="worker processes (default: the usable CPU cores)")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_paper)

    p = sub.add_parser("study", help="the grid-resolution, robustness or grid-design study",
                       description="grids (default): tracking error against the number of PML vertices per axis, "
                                   "both plants and both PML variants, with the exact controller as the floor: "
                                   "study.md, study.csv and figures/grid-study.png in DIR. robustness: Monte Carlo "
                                   "of every variant with and without integral action under parameter errors, "
                                   "sensor noise, sampled control, actuator limits and wind: robustness.md, "
                                   "robustness.csv and figures/robustness.png in DIR (default pmlrs-robustness/). "
                                   "design: placed grids (pmlrs.grids) against uniform ones and the paper's at "
                                   "equal budgets on training and held-out references: design.md, design.csv and "
                                   "figures/grid-design.png in DIR (default pmlrs-design/).")
    p.add_argument("kind", nargs="?", choices=("grids", "robustness", "design"), default="grids",
                   help="which study (default: grids)")
    p.add_argument("--runs", type=_positive_int, default=200, metavar="N",
                   help="robustness: runs per scenario x variant x integral action (default: 200)")
    p.add_argument("--seed", type=_nonnegative_int, default=0, metavar="S",
                   help="robustness: seed of the parameter draws, noise and wind (default: 0)")
    p.add_argument("--out", "-o", default="pmlrs-study", metavar="DIR",
                   help="output directory, replaced whole at the end; it must be absent, empty or an earlier "
                        "pmlrs output (default: pmlrs-study/)")
    p.add_argument("--vertices", type=_vertex_list, default=None, metavar="N,N,...",
                   help="vertices per axis (default: 5,7,9,13,19,25,37,49)")
    p.add_argument("--t-end", type=_positive_float, default=None, metavar="S",
                   help="one horizon for every run instead of the scenarios' own")
    p.add_argument("--record-every", type=_record_every, default=1, metavar="K",
                   help="record every K-th sample of each run, for long --t-end (default: 1)")
    p.add_argument("--no-svg", action="store_true", help="write PNG figures only")
    p.add_argument("--jobs", "-j", type=_positive_int, default=None, metavar="N",
                   help="worker processes (default: the usable CPU cores)")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_study)

    p = sub.add_parser("sweep", help="a parameter sweep or Monte Carlo study from a TOML spec",
                       description="Run the sweep that SPEC.toml describes (the keyword arguments of pmlrs.sweep; "
                                   "see examples/sweep.toml) in this process on all cores, or on the Dask cluster "
                                   "of --scheduler, and write its metrics as an xarray dataset to --out.")
    p.add_argument("spec", metavar="SPEC.toml", help="the sweep specification")
    p.add_argument("--out", "-o", default=None, metavar="FILE",
                   help="FILE.nc (netCDF) or FILE.zarr, written atomically (default: SPEC.nc beside the spec)")
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="run on the Dask scheduler at ADDR (tcp://host:8786); needs pmlrs[dask]")
    p.add_argument("--store", default=None, metavar="DIR",
                   help="keep finished chunks in DIR: running again with it computes only the missing ones")
    p.add_argument("--chunk-size", type=_positive_int, default=None, metavar="N",
                   help="runs per chunk (default: about 2 s of work each, from one run's measured cost)")
    p.add_argument("--errors", choices=("continue", "raise"), default=None,
                   help="a chunk that raises: record its runs as errors and go on (default), or stop")
    p.add_argument("--threads", type=_positive_int, default=None, metavar="N",
                   help="threads of the in-process executor (default: all cores)")
    p.add_argument("--check", action="store_true", help="only check the spec (as the sweep does before it runs) and count its runs")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_sweep)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``pmlrs`` command line; returns the exit status."""
    from pmlrs import _interrupts

    previous = _interrupts.install()  # a Ctrl-C Python could only report still ends the command
    try:
        return _main(argv)
    finally:
        sys.unraisablehook = previous


def _main(argv: Sequence[str] | None) -> int:
    try:
        args = build_parser().parse_args(argv)
        try:
            return int(args.func(args) or 0)
        except UsageError as exc:
            print(f"pmlrs {args.command}: error: {exc}", file=sys.stderr)
            return 2
        except MemoryError as exc:
            print(f"pmlrs {args.command}: error: out of memory{f': {exc}' if str(exc) else ''}", file=sys.stderr)
            return 1
        except (ValueError, TypeError, OSError, RuntimeError) as exc:
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            print(f"pmlrs {args.command}: error: {msg}", file=sys.stderr)
            return 1
    except KeyboardInterrupt:  # also while parsing, or importing pmlrs for --version and the checks
        print("pmlrs: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
