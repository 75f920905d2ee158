"""SimResult.animate (issue 14, API.md): a GIF or MP4 of the vehicle following its reference,
written atomically, for planar and 3-D plants; bad arguments are named."""

from __future__ import annotations

import numpy as np
import pytest

import pmlrs
from pmlrs.animation import animate


@pytest.fixture(scope="module")
def runs():
    return {name: pmlrs.simulate(name, "pml", t_end=4.0) for name in ("tricycle-ellipse", "quadrotor-spiral-descent")}


@pytest.mark.parametrize("name", ["tricycle-ellipse", "quadrotor-spiral-descent"])
def test_a_gif_has_the_frames_asked_for(runs, name, tmp_path):
    from PIL import Image

    out = runs[name].animate(tmp_path / "run.gif", frames=12)
    with Image.open(out) as im:
        assert im.format == "GIF" and im.n_frames == 12
        first = np.asarray(im.convert("L"))
        im.seek(11)
        last = np.asarray(im.convert("L"))
    assert first.std() > 5 and np.abs(first.astype(int) - last.astype(int)).sum() > 0  # it moves
    assert [p.name for p in tmp_path.iterdir()] == ["run.gif"]  # no temporary file left


def test_an_mp4_needs_the_animate_extra(runs, tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    out = runs["tricycle-ellipse"].animate(tmp_path / "run.mp4", frames=8)
    head = out.read_bytes()[:12]
    assert b"ftyp" in head


def test_a_run_with_fewer_samples_than_frames_uses_each_sample(tmp_path):
    from PIL import Image

    res = pmlrs.simulate("tricycle-ellipse", "exact", t_end=0.05)
    with Image.open(animate(res, tmp_path / "short.gif")) as im:
        assert im.n_frames == len(res.t)


@pytest.mark.parametrize("kw, match", [
    ({"path": "run.png"}, r"path must end in \.gif or \.mp4"),
    ({"path": "run.gif", "fps": 0}, "fps must be a positive integer, got 0"),
    ({"path": "run.gif", "frames": 2.5}, "frames must be a positive integer, got 2.5"),
])
def test_bad_arguments_are_named(runs, tmp_path, kw, match):
    kw = dict(kw, path=tmp_path / kw["path"])
    with pytest.raises(ValueError, match=match):
        animate(runs["tricycle-ellipse"], **kw)


class _Captured(Exception):
    """Raised by the stand-in FuncAnimation: the figure and the frame function, before any file."""


def _scene(res, monkeypatch, tmp_path):
    """The figure ``animate(res)`` builds and its frame function (nothing is written)."""
    import matplotlib.animation

    def capture(fig, draw, **kwargs):
        raise _Captured(fig, draw)

    monkeypatch.setattr(matplotlib.animation, "FuncAnimation", capture)
    with pytest.raises(_Captured) as info:
        animate(res, tmp_path / "run.gif", frames=5)
    assert not list(tmp_path.iterdir())
    return info.value.args


def test_a_heading_is_drawn_as_the_documented_segment(runs, monkeypatch, tmp_path):
    """Audit F5: the docstring promised the steering w, never drawn; it now says what is drawn,
    a segment from the position along θ (length L, or enlarged to 4 % of the path)."""
    import pmlrs.animation

    assert "steering ``w`` if present" not in pmlrs.animation.__doc__
    res = runs["tricycle-ellipse"]
    fig, draw = _scene(res, monkeypatch, tmp_path)
    k = len(res.t) - 1
    draw(4)  # the last frame is the last sample
    body = fig.axes[0].get_lines()[2].get_xydata()
    theta = res.state[k, res.state_names.index("theta")]
    assert body.shape == (2, 2) and body[0] == pytest.approx(res.eta[k])
    step = body[1] - body[0]
    assert np.arctan2(step[1], step[0]) == pytest.approx(np.arctan2(np.sin(theta), np.cos(theta)))
    assert np.hypot(*step) >= res.parameters["L"]


def test_a_loaded_result_is_animated_as_the_live_one(monkeypatch, tmp_path):
    """Audit F3: a user plant's downward output was animated un-negated after save/load."""
    sp = pytest.importorskip("sympy")
    x, z, vx, vz, ux, uz = sp.symbols("x z vx vz ux uz")
    t = sp.Symbol("t")
    plant = pmlrs.SymbolicPlant([x, z, vx, vz], [ux, uz], [vx, vz, ux, uz + 9.81], [x, z], name="faller",
                                downward_outputs=["z"])
    live = pmlrs.simulate(pmlrs.Scenario(plant, pmlrs.references.Symbolic(t, [t, 1 + t]), [0, 1, 1, 1], 0.01, 1.0),
                          "exact")
    (tmp_path / "files").mkdir()
    live.save(tmp_path / "files" / "r.npz")
    loaded = pmlrs.load(tmp_path / "files" / "r.npz")
    scenes = []
    for k, res in enumerate((live, loaded)):
        (tmp_path / str(k)).mkdir()
        fig, draw = _scene(res, monkeypatch, tmp_path / str(k))
        draw(4)
        ax = fig.axes[0]
        scenes.append((ax.get_ylabel(), ax.get_ylim(), ax.get_lines()[1].get_xydata()))
    assert scenes[0][:2] == scenes[1][:2] and scenes[0][0] == "altitude −z [m]"
    assert scenes[0][2].tobytes() == scenes[1][2].tobytes() and scenes[0][2][-1, 1] == pytest.approx(-2.0)
