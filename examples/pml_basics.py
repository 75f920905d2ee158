"""PML models on their own: build, evaluate, differentiate, and compare with scipy.

A :class:`pmlrs.PmlModel` samples a function at the vertices of a rectilinear
(possibly non-uniform) grid and interpolates multilinearly in between
(docs/spec.md §1). This script

1. builds a model from a function and the same model from a table of values,
2. evaluates it on points (the two query forms scipy users know),
3. takes its exact cell-wise gradient and compares it with the analytic one,
4. makes an axis periodic (a heading angle),
5. shows the boundary policies outside the grid, and
6. checks it against ``scipy.interpolate.RegularGridInterpolator`` (same values
   to round-off) and times both on 10^6 points.

It writes ``pml_basics.png`` (a 1-D model, its cell-wise slope and the analytic
derivative) into ``--out``. Runs in about 2 s.

    python examples/pml_basics.py --out /tmp/pml-basics
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no window: the figure goes to a file

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402
from scipy.interpolate import RegularGridInterpolator  # noqa: E402

import pmlrs  # noqa: E402


def f(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """The function to model: ``sin(x) · exp(y)``; ``points`` has shape (K, 2)."""
    return np.sin(points[:, 0]) * np.exp(points[:, 1])


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)

    # --- 1. Two ways to build the same model --------------------------------
    # A non-uniform x axis (denser where sin bends most) and a uniform y axis.
    x = np.array([0.0, 0.2, 0.5, 1.0, 1.6, 2.0])
    y = np.linspace(-1.0, 1.0, 9)
    from_function = pmlrs.PmlModel.from_function(f, [x, y])  # f is called once, on all 6 x 9 vertices
    X, Y = np.meshgrid(x, y, indexing="ij")  # the table: values[i, j] = f(x[i], y[j])
    table = np.sin(X) * np.exp(Y)
    model = pmlrs.PmlModel([x, y], table)
    print(model)  # ndim, shape and the boundary policy of each axis
    print("same vertex values:", np.array_equal(model.values, from_function.values))  # True

    # --- 2. Evaluation --------------------------------------------------------
    points = rng.uniform([0.0, -1.0], [2.0, 1.0], size=(1000, 2))  # (K, N): one point per row
    values = model(points)  # shape (1000,)
    as_tuple = model((points[:, 0], points[:, 1]))  # scipy's other form: a tuple of coordinate arrays
    print("tuple form equals array form:", np.array_equal(values, as_tuple))  # True
    print(f"f(0.3, 0.1) = {float(np.sin(0.3) * np.exp(0.1)):.5f}, model: {float(model([0.3, 0.1])):.5f}")
    # Between vertices the model is a bilinear blend of the four corners of a cell;
    # on this coarse grid it is off by up to 0.108 (printed).
    print(f"max |model - f| on 1000 random points: {np.abs(values - f(points)).max():.3f}")

    # --- 3. Gradients -----------------------------------------------------------
    # Inside a cell the model is exactly differentiable: d/dx_k is the slope of the
    # cell along axis k. It approximates the true derivative to first order in the
    # cell size; value_and_gradient does one cell lookup per point for both.
    value, grad = model.value_and_gradient(points)  # (1000,), (1000, 2)
    true_grad = np.stack([np.cos(points[:, 0]) * np.exp(points[:, 1]), f(points)], axis=-1)
    print(f"max |gradient - analytic gradient|: {np.abs(grad - true_grad).max():.3f}")
    print("value_and_gradient equals __call__ and gradient:",
          np.array_equal(value, values) and np.array_equal(grad, model.gradient(points)))
    # Halving the spacing quarters the value error and halves the gradient error.
    for n in (5, 9, 17, 33):
        uniform = pmlrs.PmlModel.from_function(f, [np.linspace(0, 2, n), np.linspace(-1, 1, n)])
        v, g = uniform.value_and_gradient(points)
        print(f"  {n:2d} x {n:2d} vertices: max value error {np.abs(v - f(points)).max():.1e}, "
              f"max gradient error {np.abs(g - true_grad).max():.1e}")

    # --- 4. A periodic axis -----------------------------------------------------
    # A heading angle wraps around: ("periodic", 2π) maps every θ into [-π, π).
    # The first and last vertex values must agree (cos(-π) = cos(π)).
    theta = np.linspace(-np.pi, np.pi, 13)
    cos_model = pmlrs.PmlModel([theta], np.cos(theta), boundary=("periodic", 2 * np.pi))
    wrapped = cos_model([[0.3], [0.3 + 2 * np.pi], [0.3 - 4 * np.pi]])
    print("periodic: cos model at 0.3, 0.3 + 2π, 0.3 - 4π:", np.round(wrapped, 6))  # all equal

    # --- 5. Boundary policies outside the grid --------------------------------
    outside = [2.5, 0.0]  # x = 2.5 is beyond the last x vertex (2.0)
    for policy in ("extrapolate", "clamp", "error"):
        m = pmlrs.PmlModel([x, y], table, boundary=policy)
        try:
            print(f"{policy:>11}: model(2.5, 0) = {float(m(outside)):.4f}")
        except pmlrs.OutOfBoundsError as exc:  # a PmlError, itself a ValueError
            print(f"{policy:>11}: OutOfBoundsError: {exc}")
    # One policy per axis: clamp x, extrapolate y.
    mixed = pmlrs.PmlModel([x, y], table, boundary=["clamp", "extrapolate"])
    print(f"clamp x, extrapolate y: model(2.5, 1.5) = {float(mixed([2.5, 1.5])):.4f}")

    # --- 6. Against scipy -------------------------------------------------------
    # RegularGridInterpolator(method="linear", bounds_error=False, fill_value=None)
    # is pmlrs's default "extrapolate" policy.
    rgi = RegularGridInterpolator((x, y), table, bounds_error=False, fill_value=None)
    wide = rng.uniform([-0.5, -1.5], [2.5, 1.5], size=(1000, 2))  # some points outside the grid
    print(f"max |pmlrs - scipy| inside and outside the grid: {np.abs(model(wide) - rgi(wide)).max():.1e}")
    many = rng.uniform([0.0, -1.0], [2.0, 1.0], size=(1_000_000, 2))
    start = time.perf_counter()
    model(many)
    middle = time.perf_counter()
    rgi(many)
    end = time.perf_counter()
    # Timings depend on the machine (BENCHMARKS.md has measured ones).
    print(f"10^6 points: pmlrs {1e3 * (middle - start):.0f} ms, scipy {1e3 * (end - middle):.0f} ms")

    # --- A picture: a coarse 1-D model, its slope, the true derivative --------
    t = np.linspace(-np.pi, np.pi, 7)
    coarse = pmlrs.PmlModel([t], np.sin(t))
    fine = np.linspace(-np.pi, np.pi, 801)
    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(6.4, 5.0), layout="constrained")
    top.plot(fine, np.sin(fine), ":", color="k", label="sin θ")
    top.plot(fine, coarse(fine[:, None]), label="PML model, 7 vertices")
    top.plot(t, np.sin(t), "o", color="C0")
    top.legend()
    bottom.plot(fine, np.cos(fine), ":", color="k", label="cos θ (analytic derivative)")
    bottom.plot(fine, coarse.gradient(fine[:, None])[:, 0], label="cell-wise slope of the model")
    # The paper's controllers use a *derivative PML model* instead: a PML model of
    # the analytic derivative on the same vertices (the "pml" variant; the slopes
    # above are the "pml-cellwise" variant).
    derivative_model = pmlrs.PmlModel([t], np.cos(t))
    bottom.plot(fine, derivative_model(fine[:, None]), "--", label="PML model of cos θ")
    bottom.set_xlabel("θ [rad]")
    bottom.legend()
    path = out / "pml_basics.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    print(f"wrote {path}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(tempfile.gettempdir()) / "pmlrs-examples",
                        help="directory for the figure (default: %(default)s)")
    main(parser.parse_args().out)
