"""The docs site (mkdocs.yml) builds with warnings as errors and shows what it
should: every page of the nav, the API reference with the compiled core's
docstrings, "SPEC §N" links that land on the specification's headings, the
examples' code in the gallery; and the guides' code runs as written.

The site is built from the repository root in a subprocess (``mkdocs build
--strict``, the same as a person would), against the installed pmlrs: the
Python sources are read from python/, the compiled core's docstrings from the
installed extension module (scripts/docs_site/griffe_pmlrs.py).
"""

from __future__ import annotations

import html
import importlib.util
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("mkdocs", reason="the docs extra is not installed (pip install '.[docs]')")

import pmlrs

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

pytestmark = pytest.mark.skipif(
    not (ROOT / "mkdocs.yml").is_file() or not (ROOT / "python" / "pmlrs").is_dir(),
    reason="the source tree (mkdocs.yml, docs/, python/) is not beside the tests",
)

PAGES = [
    "index.html",
    "getting-started.html",
    "coming-from-scipy.html",
    "coming-from-python-control.html",
    "how-it-works.html",
    "spec.html",
    "conventions.html",
    "sweeps.html",
    "performance.html",
    "examples.html",
]
API = ["pmlrs", "references", "disturbances", "gains", "grids", "fitting", "sweeps", "control", "plots", "animation", "symbolic", "plants", "io"]
#: The guides whose code blocks run top to bottom in one namespace.
GUIDES = ["getting-started.md", "coming-from-scipy.md", "coming-from-python-control.md", "performance.md"]


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("site")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["NO_MKDOCS_2_WARNING"] = "1"
    start = time.perf_counter()
    run = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--config-file", str(ROOT / "mkdocs.yml"),
         "--site-dir", str(out)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=600, check=False,
    )
    elapsed = time.perf_counter() - start
    log = "\n".join(line for line in (run.stdout + run.stderr).splitlines() if "WARNING" in line or "ERROR" in line)
    assert run.returncode == 0, f"mkdocs build --strict failed ({elapsed:.0f} s):\n{log or run.stderr[-3000:]}"
    return out


def text(page: Path) -> str:
    """The page's text: tags removed, entities decoded."""
    return html.unescape(re.sub(r"<[^>]+>", "", page.read_text(encoding="utf-8")))


def first_sentence(doc: str | None) -> str:
    """The docstring's first sentence as the page shows it (without its markup)."""
    assert doc, "no docstring"
    line = doc.strip().split("\n\n")[0].replace("\n", " ")
    line = re.sub(r":[a-z]+:`~?([^`]+)`", r"\1", line).replace("`", "")
    return re.split(r"(?<=[.:])\s", line)[0]


@pytest.mark.parametrize("page", PAGES + [f"api/{name}.html" for name in API])
def test_every_page_is_built(site, page):
    assert (site / page).is_file(), f"{page} is missing from the built site"


def test_the_api_page_shows_pmlmodel_with_the_compiled_docstrings(site):
    page = (site / "api" / "pmlrs.html").read_text(encoding="utf-8")
    words = text(site / "api" / "pmlrs.html")
    assert 'id="pmlrs.PmlModel"' in page
    for method in ("from_function", "gradient", "value_and_gradient", "hessian", "cell"):
        assert f'id="pmlrs.PmlModel.{method}"' in page, f"PmlModel.{method} is not on the API page"
        # the compiled module's docstring (griffe reads only the stub, which has none)
        assert first_sentence(getattr(pmlrs.PmlModel, method).__doc__) in words, method
    assert first_sentence(pmlrs.PmlModel.__doc__) in words
    assert first_sentence(pmlrs.Tricycle.__doc__) in words
    # Python-source docstrings, parsed as numpydoc (a Parameters table)
    assert first_sentence(pmlrs.simulate.__doc__) in words
    assert re.search(r'id="pmlrs\.simulate".*?doc-section-title">Parameters:', page, re.S)
    for name in ("Controller", "Scenario", "SimResult", "simulate_batch", "load"):
        assert f'id="pmlrs.{name}"' in page, name


@pytest.mark.parametrize("name", API)
def test_each_api_page_documents_its_module(site, name):
    module = "pmlrs" if name == "pmlrs" else f"pmlrs.{name}"
    page = (site / "api" / f"{name}.html").read_text(encoding="utf-8")
    assert f'id="{module}"' in page
    assert page.count("doc doc-heading") >= 3, f"{module}: the module and fewer than two members"


def test_spec_citations_in_docstrings_link_to_the_spec(site):
    links = set(re.findall(r'href="\.\./spec\.html#([^"]+)"', (site / "api" / "pmlrs.html").read_text(encoding="utf-8")))
    assert "15-models-from-functions" in links, sorted(links)  # PmlModel.from_function's "SPEC §1.5"
    anchors = set(re.findall(r'id="([^"]+)"', (site / "spec.html").read_text(encoding="utf-8")))
    assert links <= anchors


def test_the_spec_page_has_an_anchor_for_every_section(site):
    from markdown.extensions.toc import slugify

    anchors = set(re.findall(r'id="([^"]+)"', (site / "spec.html").read_text(encoding="utf-8")))
    headings = re.findall(r"^#{1,6}[ \t]+(§\d.*?)[ \t]*$", (DOCS / "spec.md").read_text(encoding="utf-8"), re.M)
    assert len(headings) >= 8
    for heading in headings:
        assert slugify(re.sub(r"[*_`]", "", heading), "-") in anchors, heading


def test_links_out_of_docs_land_on_site_pages(site):
    spec = (site / "spec.html").read_text(encoding="utf-8")
    assert 'href="how-it-works.html#where-spec-departs-from-the-paper"' in spec
    how = (site / "how-it-works.html").read_text(encoding="utf-8")
    section = how[how.index('id="where-spec-departs-from-the-paper"'):]
    assert "<table>" in section and "G2" in section  # the README's table, read at build time
    assert 'href="examples.html#sweep-toml"' in (site / "sweeps.html").read_text(encoding="utf-8")


def test_the_gallery_shows_every_example(site):
    gallery = (DOCS / "examples.md").read_text(encoding="utf-8")
    words = text(site / "examples.html")
    examples = sorted(
        path for path in [*(ROOT / "examples").glob("*.py"), *(ROOT / "examples").glob("*.toml")]
        if not path.name.startswith("test_")
    )
    assert examples
    for example in examples:
        relative = example.relative_to(ROOT).as_posix()
        assert f'--8<-- "{relative}"' in gallery, f"{relative} is not in docs/examples.md"
        lines = sorted((line.strip() for line in example.read_text(encoding="utf-8").splitlines()), key=len)
        for line in lines[-3:]:  # its longest lines, as code on the page
            assert line in words, f"{relative}: {line!r} is not on the examples page"


@pytest.mark.parametrize("guide", GUIDES)
def test_the_guides_code_runs_as_written(guide, tmp_path, monkeypatch):
    if "python-control" in guide:
        pytest.importorskip("control")
    import matplotlib

    matplotlib.use("Agg")
    monkeypatch.chdir(tmp_path)  # the guides write small files (a figure, a result)
    blocks = re.findall(r"```python\n(.*?)```", (DOCS / guide).read_text(encoding="utf-8"), re.S)
    assert blocks
    namespace: dict = {}
    for i, code in enumerate(blocks):
        where = f"docs/{guide} (block {i + 1})"
        exec(compile(code, where, "exec"), namespace)
        # a top-level line that the page says gives True (`expr  # True: ...`) does
        for claim in re.findall(r"^(\S[^#\n]*?)\s+# True\b", code, re.M):
            assert eval(compile(claim, where, "eval"), namespace), f"{where}: {claim} is not True"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / "docs_site" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_docstrings_become_markdown():
    pytest.importorskip("griffe")
    convert = _load("griffe_pmlrs").markdown_docstring
    doc = (
        "Summary (SPEC §1.5).\n\n"
        "================  =====\nclass             what\n================  =====\n:class:`Ellipse`  an ellipse\n================  =====\n\n"
        "Parameters\n----------\n"
        'variant : {"exact", "pml"}, default "pml"\n    The variant.\n\n'
        "A paragraph after the items, not an item.\n"
    )
    out = convert(doc)
    assert "| class | what |" in out and '<autoref identifier="Ellipse" optional><code>Ellipse</code></autoref>' in out
    assert 'variant : {"pml", "exact"}\n' in out  # numpydoc: the default is the first choice
    assert "Notes\n-----\nA paragraph after the items" in out
    assert '<autoref identifier="15-models-from-functions" optional>SPEC §1.5</autoref>' in out
    assert convert("``SPEC §1.5`` in code") == "``SPEC §1.5`` in code"


def test_links_out_of_docs_are_rewritten_and_broken_ones_kept():
    hooks = _load("hooks")

    class File:
        src_uri = "sweeps.md"

    class Page:
        file = File()

    config = {"docs_dir": str(DOCS), "config_file_path": str(ROOT / "mkdocs.yml")}
    markdown = (
        "[the spec file](../examples/sweep.toml), [BENCHMARKS.md](../BENCHMARKS.md), "
        "[gone](../no-such-file.md), `[code](../BENCHMARKS.md)`, [here](spec.md)"
    )
    out = hooks.on_page_markdown(markdown, page=Page(), config=config, files=None)
    assert "[the spec file](examples.md#sweep-toml)" in out
    assert "`BENCHMARKS.md` (in the repository)" in out
    assert "[gone](../no-such-file.md)" in out  # left for mkdocs --strict to report
    assert "`[code](../BENCHMARKS.md)`" in out and "[here](spec.md)" in out
