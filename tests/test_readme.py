"""The README's "Your own plant" example runs as written, and the files its
"Adding a built-in plant" table names exist for the built-in plants."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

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


@pytest.mark.skipif(not (ROOT / "crates").is_dir(), reason="needs the source tree")
@pytest.mark.parametrize("name", ["tricycle", "quadrotor"])
def test_the_files_of_a_built_in_plant_exist(name):
    paths = re.findall(r"`((?:crates|python)/[^`]*<name>[^`]*)`", section("Adding a built-in plant"))
    assert len(paths) == 4
    for path in paths:
        assert (ROOT / path.replace("<name>", name)).is_file(), path
