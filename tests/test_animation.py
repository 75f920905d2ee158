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
