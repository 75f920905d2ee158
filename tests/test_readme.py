"""The README's "Your own plant" and "Real-world closed loop" examples run as
written, and the files its "Adding a built-in plant" table names exist for the
built-in plants."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import pmlrs

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def section(title: str) -> str:
    text = README.read_text(encoding="utf-8")
    start = text.index(f"## {title}\n")
    end = text.find("\n## ", start + 1)
    return text[start:end]


def test_your_own_plant_runs_as_written(capsys):
    code = re.search(r"```python\n(.*?)```", section("Your own plant"), re.S).group(1)
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    res = namespace["res"]
    assert res.status == "ok" and res.metrics["final_error"] < 0.5
    assert "atoms (2)" in capsys.readouterr().out


def test_the_real_world_loop_runs_as_written():
    code = re.search(r"```python\n(.*?)```", section("Real-world closed loop"), re.S).group(1)
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    res = namespace["res"]
    assert res.status == "ok"
    assert res.parameters["control_period"] == 0.02 and res.parameters["seed"] == 7
    assert res.parameters["controller_parameters"]["m"] == 0.75 and res.parameters["m"] == 0.7
    x, y, z = namespace["settled"]  # the README's "~(0.8, 0.1, 3.1) m"
    assert 0.6 < x < 1.0 and y < 0.15 and 2.6 < z < 3.6
    assert res.parameters["disturbance"] == {"kind": "step", "values": {"v1": 0.2}, "at": 5.0}
    code = re.search(r"```python\n(.*?)```", section("Real-world closed loop"), re.S).group(1)
    with_integral = code.replace("seed=7,", "seed=7, integral_action=True,")
    exec(compile(with_integral, "README.md", "exec"), namespace)
    x, y, z = namespace["settled"]  # the README's "~(0.08, 0.07, 0.12) m"
    assert x < 0.15 and y < 0.15 and z < 0.2
    believed = pmlrs.simulate("quadrotor-spiral-descent", controller="pml", control_period=0.02, control_delay=1,
                              noise={"x": 0.01, "y": 0.01, "z": 0.01}, seed=7)
    half = believed.t >= believed.t[-1] / 2
    assert abs(believed.error[half, :3]).max() < 5e-3  # "~2e-3 m" without the mass error


@pytest.mark.skipif(not (ROOT / "crates").is_dir(), reason="needs the source tree")
@pytest.mark.parametrize("name", ["tricycle", "quadrotor"])
def test_the_files_of_a_built_in_plant_exist(name):
    paths = re.findall(r"`((?:crates|python)/[^`]*<name>[^`]*)`", section("Adding a built-in plant"))
    assert len(paths) == 4
    for path in paths:
        assert (ROOT / path.replace("<name>", name)).is_file(), path
