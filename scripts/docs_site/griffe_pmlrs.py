"""A griffe extension for the API pages of the docs site (mkdocs.yml loads it).

mkdocstrings reads pmlrs statically, with griffe. This extension fills in what
that misses and turns the docstrings' reStructuredText into Markdown:

- ``pmlrs._core`` is compiled (Rust, pyo3): griffe reads its signatures from the
  hand-written stub ``_core.pyi``, whose members carry no docstrings. The
  docstrings live in the compiled module; this extension imports it (from
  wherever Python finds pmlrs: the installed wheel, or an editable install) and
  copies each object's ``__doc__`` onto the stub's object. If pmlrs cannot be
  imported, the build warns (and so fails under ``--strict``) rather than
  publish an API page without the core's docstrings.
- A function the stub declares only by ``@overload`` (``PmlModel.fit``) has no
  implementation for griffe to attach the overloads to: it gets one, so it is listed.
- A class built by ``__new__`` (every pyo3 class, and Python subclasses of
  them) gets an ``__init__`` with ``__new__``'s parameters, which is what griffe
  and mkdocstrings read a class's signature from.
- "SPEC §N" becomes a link to that section of the specification page
  (docs/spec.md), where the site has it.
- ``name : {"a", "b"}, default "b"``: numpydoc (and griffe) take the first
  choice as the default, so the default is moved to the front.
- A paragraph after the items of a Parameters-like section (numpydoc has no
  end for a section but the next header) would be read as more items: it
  becomes a Notes section.
- The docstrings are numpydoc with reStructuredText bits that Markdown does not
  know: Sphinx roles (``:class:`Scenario```, ``:func:`~pmlrs.simulate```) become
  optional cross-references (a link where the target is on the site, code
  where it is not), ``text::`` before a literal block becomes ``text:``, and
  simple tables (``====  ====`` rules) become Markdown tables.
"""

from __future__ import annotations

import importlib
import inspect
import re
from functools import cache
from pathlib import Path
from typing import Any

import griffe
from markdown.extensions.toc import slugify

#: The specification the "SPEC §N" citations point to.
SPEC = Path(__file__).resolve().parents[2] / "docs" / "spec.md"

_logger = griffe.get_logger("griffe_pmlrs")

#: Docstrings Python gives slot wrappers and ``object`` methods: not pmlrs's words.
_GENERIC = (
    "Call self as a function.",
    "Create and return a new object.",
    "Initialize self.",
    "Helper for pickle.",
    "Return repr(self).",
)

_ROLE = re.compile(r":(?:py:)?(?:mod|class|func|meth|attr|data|obj|exc|const|type):`(?P<target>[^`]+)`")


class PmlrsDocstrings(griffe.Extension):
    """Docstrings of the compiled core, listed overloads, reST → Markdown."""

    def __init__(self, compiled: str = "pmlrs._core") -> None:
        super().__init__()
        self.compiled = compiled

    def on_package(self, *, pkg: griffe.Module, loader: griffe.GriffeLoader, **kwargs: Any) -> None:
        top, _, rest = self.compiled.partition(".")
        if pkg.name == top and rest in pkg.members:
            self._compiled_docstrings(pkg[rest], loader)
        for obj in _walk(pkg):
            if isinstance(obj, griffe.Class):
                _constructor(obj)
            if obj.docstring is not None:
                obj.docstring.value = markdown_docstring(obj.docstring.value, obj)

    def _compiled_docstrings(self, stub: griffe.Module, loader: griffe.GriffeLoader) -> None:
        try:
            runtime = importlib.import_module(stub.path)
        except ImportError as error:
            _logger.warning(
                f"cannot import {stub.path} ({error}): install pmlrs (pip install '.[docs]') "
                "so that the API pages show the compiled core's docstrings"
            )
            return
        copied = 0
        for obj in _walk(stub):
            if isinstance(obj, (griffe.Class, griffe.Module)):
                _list_overloaded(obj)
            relative = obj.path[len(stub.path) + 1 :]
            value: Any = runtime
            for part in relative.split(".") if relative else ():
                value = getattr(value, part, None)
            doc = _own_doc(value)
            if doc:
                obj.docstring = griffe.Docstring(
                    doc, parent=obj, parser=loader.docstring_parser, parser_options=loader.docstring_options
                )
                copied += 1
        if copied == 0:
            _logger.warning(f"no docstrings found in the compiled {stub.path}")


def _walk(obj: griffe.Object):
    """``obj`` and every object defined in it (not imported into it)."""
    yield obj
    for member in obj.members.values():
        if not member.is_alias and isinstance(member, (griffe.Module, griffe.Class, griffe.Function, griffe.Attribute)):
            yield from _walk(member)


def _own_doc(value: Any) -> str | None:
    """The docstring of a runtime object, unless it is Python's generic one or,
    for a value (a constant), the one of its type."""
    doc = getattr(value, "__doc__", None)
    if value is None or not isinstance(doc, str) or not doc.strip():
        return None
    if not inspect.isclass(value) and doc == getattr(type(value), "__doc__", None):
        return None
    doc = inspect.cleandoc(doc)
    return None if doc.startswith(_GENERIC) else doc


def _list_overloaded(cls: griffe.Class | griffe.Module) -> None:
    """Give each function the stub declares only by ``@overload`` an implementation:
    the last overload's signature, shown after the others."""
    for name, overloads in getattr(cls, "overloads", {}).items():
        if name in cls.members or not overloads:
            continue
        last = overloads[-1]
        function = griffe.Function(
            name,
            lineno=last.lineno,
            endlineno=last.endlineno,
            parameters=last.parameters,
            returns=last.returns,
            decorators=[d for d in last.decorators if "overload" not in str(d.value)],
            parent=cls,
        )
        function.labels = set(last.labels) - {"overload"}
        function.overloads = list(overloads[:-1])  # the last one is the signature
        cls.set_member(name, function)


def _constructor(cls: griffe.Class) -> None:
    """An ``__init__`` with the parameters of the class's own ``__new__``."""
    new = cls.members.get("__new__")
    if "__init__" in cls.members or not isinstance(new, griffe.Function):
        return
    parameters = list(new.parameters)
    if parameters and parameters[0].name == "cls":
        parameters[0] = griffe.Parameter("self", kind=parameters[0].kind)
    init = griffe.Function("__init__", lineno=new.lineno, endlineno=new.endlineno,
                           parameters=griffe.Parameters(*parameters), returns="None", parent=cls)
    cls.set_member("__init__", init)


# --- reStructuredText → Markdown ---------------------------------------------


def markdown_docstring(text: str, obj: griffe.Object | None = None) -> str:
    """``text`` with Sphinx roles, ``::`` literal-block markers and simple tables
    turned into Markdown (code blocks are left as they are)."""
    text = _tables(text)
    text = _end_item_sections(text)
    text = _CHOICES.sub(_default_first, text)
    text = re.sub(r"(?m)^(\s*)::\s*$\n?", "", text)  # a bare "::" line
    text = re.sub(r"(?m)(\S)::[ \t]*$", r"\1:", text)  # "text::" ends a paragraph
    text = _ROLE.sub(lambda match: _crossref(match["target"], obj), text)
    return _outside_code(text, lambda part: _CITATION.sub(_spec_link, part))


_CITATION = re.compile(r"\bSPEC §(\d+(?:\.\d+)?)(?![\d.]*\d)")
#: Code spans, cross-references already made and doctest lines: no links inside.
_CODE = re.compile(r"``.+?``|`[^`\n]+`|<autoref .*?</autoref>|^\s*(?:>>>|\.\.\.) .*$", re.S | re.M)


def _outside_code(text: str, change) -> str:
    """``change`` applied to the parts of ``text`` outside code and cross-references."""
    out, position = [], 0
    for code in _CODE.finditer(text):
        out += [change(text[position : code.start()]), code.group(0)]
        position = code.end()
    return "".join([*out, change(text[position:])])


@cache
def _spec_anchors() -> dict[str, str]:
    """Section number → the anchor of its heading on the spec page."""
    if not SPEC.is_file():
        return {}
    anchors = {}
    for heading in re.findall(r"^#{1,6}[ \t]+(.*?)[ \t]*$", SPEC.read_text(encoding="utf-8"), re.M):
        number = re.match(r"§(\d+(?:\.\d+)?)\s", heading)
        if number:
            anchors[number.group(1)] = slugify(re.sub(r"[*_`]", "", heading), "-")
    return anchors


def _spec_link(match: re.Match) -> str:
    anchor = _spec_anchors().get(match.group(1))
    if anchor is None:
        return match.group(0)
    return f'<autoref identifier="{anchor}" optional>{match.group(0)}</autoref>'


def _crossref(target: str, obj: griffe.Object | None) -> str:
    short = target.startswith("~")
    target = target.lstrip("~").strip()
    target = target.removesuffix("()")
    title = target.rsplit(".", 1)[-1] if short else target.lstrip(".")
    identifier = _resolve(target, obj)
    return f'<autoref identifier="{identifier}" optional><code>{title}</code></autoref>'


def _resolve(target: str, obj: griffe.Object | None) -> str:
    """The full path of a role's target, as Sphinx would look it up from ``obj``."""
    if obj is None:
        return target.lstrip(".")
    module = obj.module
    if target.startswith("."):
        base = module if module.is_init_module or module.parent is None else module.parent
        return f"{base.path}{target}"
    scopes = []
    scope: Any = obj if isinstance(obj, (griffe.Class, griffe.Module)) else obj.parent
    while scope is not None:
        scopes.append(scope.path)
        scope = scope.parent
    for prefix in scopes:
        candidate = f"{prefix}.{target}"
        if _exists(candidate, obj):
            return candidate
    return target


def _exists(path: str, obj: griffe.Object) -> bool:
    try:
        obj.modules_collection.get_member(path)
    except (KeyError, ValueError, griffe.AliasResolutionError, griffe.CyclicAliasError):
        return False
    return True


#: numpydoc sections whose items are names (``name : type``); a free paragraph ends them.
_NAMED_ITEMS = {"parameters", "other parameters", "attributes", "receives", "raises", "warns"}
_ITEM = re.compile(r"^\*{0,2}[A-Za-z_][\w.]*(?:\s*,\s*\*{0,2}[A-Za-z_][\w.]*)*\s*(?::.*)?$")
_DASHES = re.compile(r"^\s*-{3,}\s*$")


def _end_item_sections(text: str) -> str:
    """A "Notes" header before a paragraph that follows, after a blank line, the
    items of a section of named items."""
    lines = text.split("\n")
    out: list[str] = []
    section = None
    for i, line in enumerate(lines):
        if line.strip() and not line[0].isspace() and i + 1 < len(lines) and _DASHES.match(lines[i + 1]):
            section = line.strip().lower()
        elif (
            section in _NAMED_ITEMS
            and line.strip()
            and not line[0].isspace()
            and not _DASHES.match(line)
            and out
            and not out[-1].strip()
            and not _ITEM.match(line)
        ):
            out.extend(["Notes", "-----"])
            section = "notes"
        out.append(line)
    return "\n".join(out)


def _cells(line: str, starts: list[int]) -> list[str]:
    """The cells of a table row whose columns start at ``starts``."""
    ends = [*starts[1:], None]
    return [line[a:b].strip().replace("|", "\\|") for a, b in zip(starts, ends)]


_CHOICES = re.compile(r"(?m)^(?P<head>\S[^:\n]*:\s*)\{(?P<choices>[^}\n]*)\},\s*default[ :=]\s*(?P<default>\S[^\n]*?)\s*$")


def _default_first(match: re.Match) -> str:
    choices = [c.strip() for c in match["choices"].split(",")]
    default = match["default"]
    if default in choices:
        choices.remove(default)
    return f"{match['head']}{{{', '.join([default, *choices])}}}"


_RULE = re.compile(r"^(?P<indent>\s*)=+(?:\s+=+)+\s*$")


def _tables(text: str) -> str:
    """reST simple tables (top rule, header, rule, rows, bottom rule) as Markdown."""
    lines = text.split("\n")
    out: list[str] = []
    i = 0
    while i < len(lines):
        rule = _RULE.match(lines[i])
        ends = [j for j in range(i + 1, len(lines)) if lines[j] == lines[i]] if rule else []
        if rule and len(ends) >= 2:
            head, bottom = ends[0], ends[1]
            starts = [m.start() for m in re.finditer(r"=+", lines[i])]
            indent = rule["indent"]
            rows = [_cells(line, starts) for line in lines[i + 1 : head]]
            body = [_cells(line, starts) for line in lines[head + 1 : bottom] if line.strip()]
            header = [" ".join(col) for col in zip(*rows)] if rows else [""] * len(starts)
            if out and out[-1].strip():
                out.append("")
            out.append(indent + "| " + " | ".join(header) + " |")
            out.append(indent + "|" + "---|" * len(starts))
            out.extend(indent + "| " + " | ".join(row) + " |" for row in body)
            i = bottom + 1
            if i < len(lines) and lines[i].strip():
                out.append("")
            continue
        out.append(lines[i])
        i += 1
    return "\n".join(out)


def _cells(line: str, starts: list[int]) -> list[str]:
    """The cells of a table row whose columns start at ``starts``."""
    ends = [*starts[1:], None]
    return [line[a:b].strip().replace("|", "\\|") for a, b in zip(starts, ends)]
