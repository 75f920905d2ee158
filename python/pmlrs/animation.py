"""Animations of a closed-loop run: the vehicle following its reference (issue 14).

:func:`animate` (also :meth:`pmlrs.SimResult.animate`) draws the path over the position outputs
(planar or 3-D, an axis that points down drawn as the altitude −z, going up), the reference
drawn ahead, and the vehicle at each frame. The vehicle's body comes from its states, by name
(:data:`BODIES`): a heading ``theta`` in the plane draws a segment of length ``L`` from the
position along the heading (SPEC §3); an attitude ``psi``, ``theta``, ``phi`` in 3-D draws the four
arms of length ``d`` (ZYX Euler angles, SPEC §4). A plant without those states is drawn as a point.
A steering angle (the tricycle's ``M tanh w``) is not drawn: no plant's description says which
state steers.
``.gif`` is written with Pillow (matplotlib's dependency); ``.mp4`` with ffmpeg from
imageio-ffmpeg (``pip install "pmlrs[animate]"``).
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["animate", "BODIES", "SUFFIXES"]

BODIES = {"heading": ("theta",), "attitude": ("psi", "theta", "phi")}
"""What a body is drawn from: the states it needs, by kind."""
SUFFIXES = (".gif", ".mp4")
"""The formats written."""


def _rotation(psi: float, theta: float, phi: float) -> NDArray[np.float64]:
    """Body to world, ZYX Euler angles (yaw ψ, pitch θ, roll φ)."""
    cps, sps, cth, sth, cph, sph = np.cos(psi), np.sin(psi), np.cos(theta), np.sin(theta), np.cos(phi), np.sin(phi)
    return np.array([
        [cps * cth, cps * sth * sph - sps * cph, cps * sth * cph + sps * sph],
        [sps * cth, sps * sth * sph + cps * cph, sps * sth * cph - cps * sph],
        [-sth, cth * sph, cth * cph],
    ])


def _writer(path: Path, fps: int) -> Any:
    from matplotlib import animation

    if path.suffix == ".gif":
        return animation.PillowWriter(fps=fps)
    try:
        import imageio_ffmpeg
    except ImportError:
        raise ImportError('SimResult.animate to .mp4 needs ffmpeg: pip install "pmlrs[animate]"') from None
    import matplotlib

    matplotlib.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
    return animation.FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])


def animate(result: Any, path: str | os.PathLike[str], *, fps: int = 20, frames: int = 150,
            dpi: int = 80) -> Path:
    """Write an animation of ``result`` to ``path`` (``.gif`` or ``.mp4``), atomically.

    Parameters
    ----------
    result : SimResult
    path : path
        ``.gif`` (Pillow) or ``.mp4`` (ffmpeg, ``pmlrs[animate]``).
    fps : int, default 20
        Frames per second of the file.
    frames : int, default 150
        Frames, spread evenly over the recorded samples (at most one per sample).
    dpi : int, default 80
        Resolution of the 6.4 × 4.8 in frames.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        Another suffix, a run without samples or with fewer than two position outputs, bad
        ``fps`` / ``frames`` / ``dpi``.
    """
    from matplotlib.animation import FuncAnimation
    from matplotlib.figure import Figure

    from pmlrs import _plants
    from pmlrs.plots import MIN_FONT_SIZE, _axis_label, _path_outputs

    target = Path(path)
    if target.suffix not in SUFFIXES:
        raise ValueError(f"path must end in {' or '.join(SUFFIXES)}, got {str(path)!r}")
    for name, value in (("fps", fps), ("frames", frames), ("dpi", dpi)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
            raise ValueError(f"{name} must be a positive integer, got {value!r}")
    if len(result.t) == 0:
        raise ValueError("the run has no samples to animate")
    plant = _plants.info(result)
    outputs = _path_outputs(plant)
    sign = np.array([-1.0 if plant.output_names[i] in plant.downward else 1.0 for i in outputs])
    eta, ref = result.eta[:, outputs] * sign, result.eta_ref[:, outputs] * sign
    states = list(result.state_names)
    three_d = len(outputs) == 3
    span = float(np.max(np.ptp(np.vstack([eta, ref]), axis=0))) or 1.0
    params = result.parameters
    body_kind = next((k for k, need in BODIES.items() if all(s in states for s in need)
                      and (k == "attitude") == three_d), None)
    # the body at its true size (L, d) unless that is under 4 % of the path: then enlarged, and said so
    true_size = float(params.get("d" if three_d else "L", 0.0))
    size = max(true_size, 0.04 * span)
    scale = size / true_size if true_size > 0 else float("inf")

    fig = Figure(figsize=(6.4, 4.8), dpi=dpi)
    ax: Any = fig.add_subplot(projection="3d" if three_d else None)
    labels = [_axis_label(plant.output_names[i], plant) for i in outputs]
    ax.set_xlabel(labels[0], fontsize=MIN_FONT_SIZE)
    ax.set_ylabel(labels[1], fontsize=MIN_FONT_SIZE)
    lo, hi = np.min(np.vstack([eta, ref]), axis=0) - size, np.max(np.vstack([eta, ref]), axis=0) + size
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    if three_d:
        ax.set_zlabel(labels[2], fontsize=MIN_FONT_SIZE)
        ax.set_zlim(lo[2], hi[2])
    else:
        ax.set_aspect("equal", adjustable="box")
    ax.plot(*ref.T, ":", color="0.4", lw=1, label="reference")
    trail, = ax.plot(*eta[:1].T, color="tab:orange", lw=1.5, label=f"{plant.name} ({result.variant})")
    body, = ax.plot(*eta[:1].T, color="k", lw=2.5)
    target_mark, = ax.plot(*ref[:1].T, "o", color="0.3", ms=4)
    stamp = fig.text(0.02, 0.02, "", fontsize=MIN_FONT_SIZE)
    if body_kind is not None:
        enlarged = f", drawn ×{scale:.0f}" if scale >= 1.5 and np.isfinite(scale) else ""
        body.set_label(f"body ({'arms' if three_d else 'heading'}{enlarged})")
    ax.legend(loc="upper right", fontsize=MIN_FONT_SIZE)
    ax.set_title(f"{result.scenario} [{result.variant}]", fontsize=MIN_FONT_SIZE + 1)
    picks = np.unique(np.linspace(0, len(result.t) - 1, min(int(frames), len(result.t))).round().astype(int))

    def outline(k: int) -> NDArray[np.float64]:
        p = eta[k]
        if body_kind == "heading":
            th = result.state[k, states.index("theta")]
            nose = p + size * np.array([np.cos(th), np.sin(th)]) * sign[:2]
            return np.array([p, nose])
        if body_kind == "attitude":
            r = _rotation(*(result.state[k, states.index(s)] for s in BODIES["attitude"]))
            arms = [r @ np.array(v) * size for v in ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0))]
            pts = [p + a * sign for a in arms]
            return np.array([pts[0], pts[1], p, pts[2], pts[3]])
        return np.array([p, p])

    def draw(i: int) -> tuple[Any, ...]:
        k = int(picks[i])
        for line, data in ((trail, eta[: k + 1]), (body, outline(k)), (target_mark, ref[k : k + 1])):
            if three_d:
                line.set_data(data[:, 0], data[:, 1])
                line.set_3d_properties(data[:, 2])
            else:
                line.set_data(data[:, 0], data[:, 1])
        stamp.set_text(f"t = {result.t[k]:.1f} s")
        return trail, body, target_mark, stamp

    movie = FuncAnimation(fig, draw, frames=len(picks), blit=False)
    # beside the target under a temporary name with its suffix (the writers go by it), then renamed
    tmp = target.with_name(f".{target.stem}.{secrets.token_hex(8)}.tmp{target.suffix}")
    try:
        movie.save(tmp, writer=_writer(target, int(fps)), dpi=dpi)
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return target
