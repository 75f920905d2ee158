"""The scripts in examples/ run as a newcomer runs them, and they and the README's
Python code pass ``mypy --strict`` (issue 14: examples, and the README's traps)."""

from __future__ import annotations

import ast
import dataclasses
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import pmlrs

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))
#: Each example runs in well under 30 s on 2 cores; this is the margin for a loaded CI machine.
TIMEOUT = 180
#: mypy --strict, with the third-party packages that ship no type information
#: (SymPy, python-control, SciPy, pandas: imported as Any) and Dask's unannotated
#: constructors (LocalCluster, Client) let through.
MYPY_CONFIG = """\
[mypy]
strict = True
untyped_calls_exclude = distributed

[mypy-sympy.*,control.*,scipy.*,pandas.*]
ignore_missing_imports = True
"""

pytestmark = pytest.mark.skipif(not EXAMPLES, reason="needs the source tree's examples/")


def test_every_example_is_listed():
    names = {p.name for p in EXAMPLES}
    assert {"pml_basics.py", "reproduce_figure.py", "custom_reference.py", "grid_study.py", "monte_carlo.py",
            "python_control.py", "custom_plant.py", "robustness.py", "sweep.py"} <= names
    section = (ROOT / "README.md").read_text(encoding="utf-8").split("\n## Examples\n", 1)[1].split("\n## ", 1)[0]
    assert names == set(re.findall(r"\(examples/(\w+\.py)\)", section)), "README's Examples list"


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_an_example_is_a_script_a_newcomer_can_read(path):
    text = path.read_text(encoding="utf-8")
    doc = ast.get_docstring(ast.parse(text))
    assert doc and re.search(r"Runs in about \d+ s", doc), "a module docstring saying what it shows and how long"
    assert 'if __name__ == "__main__":' in text and '"--out"' in text
    assert not re.search(r"\bpmlrs\._", text), "public API only"


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_an_example_runs(path, tmp_path):
    out = tmp_path / "out"
    before = sorted(p.name for p in path.parent.iterdir())
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, str(path), "--out", str(out)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=TIMEOUT)
    assert proc.returncode == 0, f"{path.name} exited {proc.returncode}:\n{proc.stderr}"
    assert proc.stdout.strip(), "an example says what it found"
    assert out.is_dir() and any(out.iterdir()), "its files go into --out"
    assert sorted(p.name for p in path.parent.iterdir()) == before, "nothing written into the source tree"


def readme_blocks() -> list[tuple[int, str]]:
    """``(line, code)`` of every python block of the README, ``line`` where its code starts."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return [(text.count("\n", 0, m.start(1)) + 1, m.group(1)) for m in re.finditer(r"```python\n(.*?)```", text, re.S)]


@pytest.fixture(scope="module")
def mypy_report(tmp_path_factory):
    """One ``mypy --strict`` run over examples/*.py and the README's blocks, each block
    its own module ``readme_line_<N>.py`` (N: its first line in README.md)."""
    pytest.importorskip("mypy")
    work = tmp_path_factory.mktemp("mypy")
    (work / "mypy.ini").write_text(MYPY_CONFIG)
    blocks = []
    for line, code in readme_blocks():
        blocks.append(work / f"readme_line_{line}.py")
        blocks[-1].write_text(code, encoding="utf-8")
    proc = subprocess.run(
        [sys.executable, "-m", "mypy", "--config-file", str(work / "mypy.ini"), "--cache-dir", str(work / "cache"),
         "--no-error-summary", "--hide-error-context", *map(str, EXAMPLES), *map(str, blocks)],
        cwd=work, capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode in (0, 1), proc.stdout + proc.stderr  # 2: mypy itself failed
    return proc.stdout, blocks


def test_the_examples_pass_mypy_strict(mypy_report):
    report, _ = mypy_report
    problems = [line for line in report.splitlines() if "examples" in line]
    assert not problems, "\n".join(problems)


def test_the_readme_code_passes_mypy_strict(mypy_report):
    report, blocks = mypy_report
    assert len(blocks) >= 8
    problems = [line for line in report.splitlines() if "readme_line_" in line]
    assert not problems, "README.md (readme_line_N: the block starting at line N):\n" + "\n".join(problems)


def test_the_typed_scenario_constructor_matches_the_fields():
    """Scenario declares, for type checkers only, the constructor that accepts what
    __post_init__ converts (a SymbolicPlant, a list as initial_state); its parameters
    must stay the dataclass's fields, in order, with the same defaults."""
    source = Path(pmlrs.simulation.__file__).read_text(encoding="utf-8")
    scenario = next(n for n in ast.parse(source).body if isinstance(n, ast.ClassDef) and n.name == "Scenario")
    init = next(n for n in ast.walk(scenario) if isinstance(n, ast.FunctionDef) and n.name == "__init__")
    params = [a.arg for a in init.args.args[1:]]
    defaults = [ast.literal_eval(d) for d in init.args.defaults]
    fields = dataclasses.fields(pmlrs.Scenario)
    assert params == [f.name for f in fields]
    assert defaults == [f.default for f in fields if f.default is not dataclasses.MISSING]
