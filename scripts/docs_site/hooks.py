"""MkDocs hooks of the docs site (mkdocs.yml lists this file under ``hooks:``).

The pages under docs/ are also read on their own, in the repository, where they
link to files beside docs/ (``../README.md#…``, ``../examples/sweep.toml``,
``../BENCHMARKS.md``). The site holds only docs/, so MkDocs would report those
links as broken. Here each link that leaves docs/ and names a file of the
repository becomes a link to the site page that shows that file (``SITE_PAGES``),
or else plain text naming the file. A link to a file that does not exist is
left alone, so ``mkdocs build --strict`` still fails on it.

A page can also take a section of a repository file by its heading, with a line
``<!-- section: README.md "Where SPEC departs from the paper" -->``: the section
is read at build time, so the page stays what the README says.
"""

from __future__ import annotations

import posixpath
import re
from pathlib import Path
from typing import Any

#: Repository files (relative to the root) → the site page that shows them.
SITE_PAGES = {
    "README.md#where-spec-departs-from-the-paper": "how-it-works.md#where-spec-departs-from-the-paper",
    "examples/sweep.toml": "examples.md#sweep-toml",
}

_FENCE = re.compile(r"^(?P<fence>```+|~~~+).*?^(?P=fence)[ \t]*$", re.M | re.S)
_CODE = re.compile(r"(`+).+?\1", re.S)
_LINK = re.compile(r"(?P<bang>!?)\[(?P<text>[^\]\n]*)\]\((?P<target>[^)\s]+)\)")
_SECTION = re.compile(r'^<!-- section: (?P<file>\S+) "(?P<title>[^"]+)" -->[ \t]*$', re.M)


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any, **kwargs: Any) -> str:
    docs = Path(config["docs_dir"]).resolve()
    root = Path(config["config_file_path"]).resolve().parent
    page_dir = (docs / page.file.src_uri).parent
    markdown = _SECTION.sub(lambda m: _section(root / m["file"], m["title"], page_dir), markdown)
    return _outside_code(markdown, lambda text: _LINK.sub(lambda m: _relink(m, docs, root, page_dir, page), text))


def _outside_code(markdown: str, change) -> str:
    """``change`` applied to the text outside fenced blocks and code spans."""
    return _outside(_FENCE, markdown, lambda text: _outside(_CODE, text, change))


def _outside(pattern: re.Pattern, text: str, change) -> str:
    """``change`` applied to the parts of ``text`` between matches of ``pattern``."""
    out, position = [], 0
    for match in pattern.finditer(text):
        out += [change(text[position : match.start()]), match.group(0)]
        position = match.end()
    return "".join([*out, change(text[position:])])


def _relink(match: re.Match, docs: Path, root: Path, page_dir: Path, page: Any) -> str:
    target = match["target"]
    if re.match(r"^[a-z][a-z0-9+.-]*:|^#|^/", target):  # a URL, an anchor, an absolute path
        return match.group(0)
    path, _, anchor = target.partition("#")
    file = (page_dir / path).resolve()
    if file.is_relative_to(docs) or not file.is_relative_to(root) or not file.exists():
        return match.group(0)
    repo_path = file.relative_to(root).as_posix()
    page_uri = Path(page.file.src_uri).parent.as_posix()
    for key in (f"{repo_path}#{anchor}" if anchor else repo_path, repo_path):
        if key in SITE_PAGES:
            return f"{match['bang']}[{match['text']}]({posixpath.relpath(SITE_PAGES[key], page_uri or '.')})"
    text = match["text"] or repo_path
    if text.strip("`") == repo_path:
        return f"`{repo_path}` (in the repository)"
    return f"{text} (`{repo_path}` in the repository)"


def _section(file: Path, title: str, page_dir: Path) -> str:
    """The section of ``file`` under the heading ``title``, without the heading,
    up to the next heading of the same or a higher level, its relative links
    rewritten for a page in ``page_dir``."""
    text = file.read_text(encoding="utf-8")
    fences = [block.span() for block in _FENCE.finditer(text)]

    def headings(level: str):
        for heading in re.finditer(rf"^(?P<level>{level})[ \t]+(?P<title>.*?)[ \t]*$", text, re.M):
            if not any(a <= heading.start() < b for a, b in fences):
                yield heading

    start = next((h for h in headings("#+") if h["title"] == title), None)
    if start is None:
        raise ValueError(f"{file.name} has no heading {title!r} (a <!-- section: --> line asks for it)")
    level = len(start["level"])
    end = next((h.start() for h in headings(f"#{{1,{level}}}") if h.start() > start.end()), len(text))
    section = text[start.end() : end].strip("\n")

    def rebase(match: re.Match) -> str:
        target = match["target"]
        if re.match(r"^[a-z][a-z0-9+.-]*:|^#|^/", target):
            return match.group(0)
        moved = posixpath.relpath((file.parent / target).resolve().as_posix(), page_dir.resolve().as_posix())
        return f"{match['bang']}[{match['text']}]({moved})"

    return _outside_code(section, lambda part: _LINK.sub(rebase, part))
