"""Every "SPEC §N" citation in the sources lands on a heading of docs/spec.md.

The code, docstrings, CLI help and docs cite sections of the specification as
"SPEC §N" or "SPEC §N.M", sometimes as lists or ranges ("SPEC §3, §4, §8.1",
"SPEC §1.1–1.2", "SPEC §2–§7"), and sometimes across a line break inside a
comment. Each cited number must have a heading of its own in docs/spec.md.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "docs" / "spec.md"
#: Where citations are looked for, relative to the repository root.
SOURCES = ("crates", "src", "python/pmlrs", "docs", "README.md")
#: Text files that can hold citations (compiled modules and data are skipped).
SUFFIXES = {".rs", ".py", ".pyi", ".md", ".toml", ".txt", ".sh"}

_NUMBER = r"\d+(?:\.\d+)?"
# "SPEC", then spaces, line breaks or comment markers, then "§N" ...
_FIRST = re.compile(r"\bSPEC(?:\s+|//[/!]?|#|\*)*§(" + _NUMBER + r")")
# ... followed by more sections: ", §N", "/§N", " and §N", or a range "–N" / "–§N".
_MORE = re.compile(r"\s*(?:(,|/|\band\b|\bor\b)\s*§|([–-])\s*§?)(" + _NUMBER + r")")
_HEADING = re.compile(r"^#{1,6}\s.*$", re.MULTILINE)
_SECTION = re.compile(r"§(" + _NUMBER + r")(?![\d.]*\d)")


def _sources_present() -> bool:
    return all((ROOT / d).is_dir() for d in ("crates", "src", "python/pmlrs"))


def _files():
    for entry in SOURCES:
        path = ROOT / entry
        if path.is_file():
            yield path
        elif path.is_dir():
            for file in sorted(path.rglob("*")):
                if file.is_file() and file.suffix in SUFFIXES and "target" not in file.parts:
                    yield file


def _expand(first: str, last: str) -> list[str]:
    """The sections of the range first–last: both ends and, when it is
    unambiguous (same depth, same parent), every section between them."""
    a, b = first.split("."), last.split(".")
    if len(a) == len(b) and a[:-1] == b[:-1] and int(a[-1]) <= int(b[-1]):
        return [".".join(a[:-1] + [str(i)]) for i in range(int(a[-1]), int(b[-1]) + 1)]
    return [first, last]


def cited_sections(text: str) -> set[str]:
    """The section numbers cited as "SPEC §…" in ``text``."""
    found: set[str] = set()
    for match in _FIRST.finditer(text):
        previous = match.group(1)
        found.add(previous)
        position = match.end()
        while (more := _MORE.match(text, position)) is not None:
            number = more.group(3)
            if more.group(2):  # a range
                found.update(_expand(previous, number))
            else:
                found.add(number)
            previous, position = number, more.end()
    return found


def spec_headings() -> list[str]:
    """The section numbers that have a heading in docs/spec.md, in order."""
    text = SPEC.read_text(encoding="utf-8")
    numbers = []
    for heading in _HEADING.findall(text):
        numbers.extend(_SECTION.findall(heading))
    return numbers


def all_citations() -> dict[str, list[str]]:
    """Cited section → the files (relative to the root) that cite it."""
    where: dict[str, list[str]] = {}
    for file in _files():
        text = file.read_text(encoding="utf-8", errors="replace")
        for section in cited_sections(text):
            where.setdefault(section, []).append(str(file.relative_to(ROOT)))
    return where


needs_sources = pytest.mark.skipif(
    not _sources_present(),
    reason="the source tree (crates/, src/, python/pmlrs/) is not beside the tests "
    "(e.g. tests run against an installed wheel only); nothing to check citations in",
)


def test_the_citation_parser():
    text = (
        "(SPEC §3, §4, §8.1) SPEC §1.1–1.2 and SPEC §2–§4. SPEC §7's; SPEC\n"
        "    /// §1.2's seam rule. SPEC §5, paper §IV. SPEC's grids. SPECIAL §9"
    )
    assert cited_sections(text) == {"3", "4", "8.1", "1.1", "1.2", "2", "5", "7"}


@needs_sources
def test_every_cited_section_has_a_heading():
    assert SPEC.is_file(), f"{SPEC.relative_to(ROOT)} is missing: the SPEC § citations point to it"
    headings = set(spec_headings())
    citations = all_citations()
    # The sources cite the spec in hundreds of places; finding almost none means
    # the parser or the file walk broke, not that the docs are clean.
    assert len(citations) >= 10, f"suspiciously few cited sections: {sorted(citations)}"
    missing = {s: files for s, files in citations.items() if s not in headings}
    assert not missing, "cited sections without a heading in docs/spec.md: " + "; ".join(
        f"§{s} (cited in {', '.join(sorted(set(files))[:5])})" for s, files in sorted(missing.items())
    )


@needs_sources
def test_the_spec_headings_are_unique_and_cover_sections_1_to_8():
    numbers = spec_headings()
    duplicates = sorted({n for n in numbers if numbers.count(n) > 1})
    assert not duplicates, f"sections with more than one heading in docs/spec.md: {duplicates}"
    top = [n for n in numbers if "." not in n]
    assert top == [str(i) for i in range(1, 9)], f"top-level sections of docs/spec.md: {top}"


@needs_sources
def test_the_readme_and_conventions_point_to_the_spec():
    assert "docs/spec.md" in (ROOT / "README.md").read_text(encoding="utf-8")
    assert "spec.md" in (ROOT / "docs" / "conventions.md").read_text(encoding="utf-8")
