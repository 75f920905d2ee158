"""Reproduce the paper's tricycle ellipse figures (Fig. 4 path, Fig. 6 errors) for the
exact and the PML controller.

The scenario ``tricycle-ellipse`` (docs/spec.md §7) starts the tricycle 5 m off an
ellipse and lets each controller steer it on: ``exact`` uses the analytic model,
``pml`` the paper's PML models (13 vertices on θ and on the steering state w).
The script simulates both for the paper's 63 s, prints their errors and writes
into ``--out``:

- ``fig4_paths.png``  — reference and path, one panel per controller (pmlrs.plots, ``ax=``);
- ``fig6_errors.png`` — x and y errors of both controllers over time (matplotlib);
- ``compare.png``     — pmlrs.plots.plot_comparison, the README's figure;
- ``outputs.png``     — SimResult.plot(), each output against its reference.

Runs in about 3 s (most of it importing and drawing matplotlib).

    python examples/reproduce_figure.py --out /tmp/figures
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import pmlrs  # noqa: E402
import pmlrs.plots  # noqa: E402  (not imported by `import pmlrs`)


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    runs = {variant: pmlrs.simulate("tricycle-ellipse", controller=variant) for variant in ("exact", "pml")}
    for variant, res in runs.items():
        # rms_error is dominated by the shared initial transient (the 5 m start offset);
        # settled_error, the largest error over the second half, separates the two:
        # exact 5.7e-10 m, pml 0.18 m (its PML model of the kinematics is only approximate).
        print(f"{variant:>5}: status {res.status}, rms_error {res.metrics['rms_error']:.3f} m, "
              f"settled_error {res.metrics['settled_error']:.2g} m, final_error {res.metrics['final_error']:.2g} m")

    # Fig. 4: one panel per controller; every pmlrs.plots path function takes ax=.
    fig, axes = plt.subplots(1, 2, figsize=(10, 5), layout="constrained")
    for ax, (variant, res) in zip(axes, runs.items()):
        pmlrs.plots.plot_tricycle_path(res, ax=ax, title=f"Fig. 4, {variant} controller")
    fig.savefig(out / "fig4_paths.png", dpi=100)
    plt.close(fig)

    # Fig. 6, both controllers overlaid: plain matplotlib on the SimResult arrays.
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 5), layout="constrained")
    for variant, res in runs.items():
        for j, ax in enumerate(axes):
            ax.plot(res.t, res.error[:, j], color=pmlrs.plots.VARIANT_COLORS[variant], label=variant)
    for ax, name in zip(axes, runs["pml"].output_names):
        ax.set_ylabel(f"{name} − {name}_r [m]")
        ax.axhline(0.0, color="k", linewidth=0.5)
        ax.legend()
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("Fig. 6: tracking errors on the ellipse")
    fig.savefig(out / "fig6_errors.png", dpi=100)
    plt.close(fig)

    # The comparison page: paths, error norms on a log scale, distance from the exact run.
    written = pmlrs.plots.save_figure(pmlrs.plots.plot_comparison(runs), out / "compare")

    # SimResult.plot(): a pyplot figure (plt.show() would display it), one axes per output.
    axes = runs["pml"].plot()
    axes[0].figure.savefig(out / "outputs.png", dpi=100)
    plt.close("all")

    half = runs["pml"].t >= runs["pml"].t[-1] / 2
    print(f"pml, second half: max |x error| {np.abs(runs['pml'].error[half, 0]).max():.3f} m, "
          f"max |y error| {np.abs(runs['pml'].error[half, 1]).max():.3f} m")
    for name in ("fig4_paths.png", "fig6_errors.png", written[0].name, "outputs.png"):
        print(f"wrote {out / name}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(tempfile.gettempdir()) / "pmlrs-examples",
                        help="directory for the figures (default: %(default)s)")
    main(parser.parse_args().out)
