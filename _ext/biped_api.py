"""Sphinx extension: API reference for the modules of ``biped`` that exist.

``book/api.md`` contains the marker line ``<!-- biped-api-modules -->``.  When
Sphinx reads that page, the marker is replaced by one section per public
module ``biped/<name>.py`` (names not starting with ``_``), each rendered with
``automodule`` (numpydoc docstrings through ``sphinx.ext.napoleon``).  The
modules of :data:`ORDER` come first, in the order of the chapters, then any
other module alphabetically; the section title is the first line of the
module docstring.  Planned modules that are not written yet are listed as
such, so the page never references a missing module and the strict (``-W``)
build keeps passing while the package grows.
"""

from __future__ import annotations

import ast
from pathlib import Path

MARKER = "<!-- biped-api-modules -->"
API_DOCNAME = "book/api"

#: Chapter order of the planned modules; these are reported when missing.
ORDER: tuple[str, ...] = (
    "params",
    "kinematics",
    "dynamics",
    "impact",
    "solver",
    "simulate",
    "plotting",
    "optimisation",
    "codesign",
)


def module_summary(path: Path) -> str:
    """First line of the module docstring of *path* (without importing it)."""
    try:
        doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf8")))
    except (SyntaxError, UnicodeDecodeError):
        doc = None
    line = (doc or "").strip().splitlines()[0].strip() if doc else ""
    return line.rstrip(".")


def existing_modules(root: Path) -> list[str]:
    """Public module names under ``root/biped``, chapter order first."""
    pkg = root / "biped"
    found = {p.stem for p in pkg.glob("*.py") if not p.stem.startswith("_")}
    return [n for n in ORDER if n in found] + sorted(found - set(ORDER))


def render(root: Path) -> str:
    """MyST Markdown that replaces :data:`MARKER` in ``book/api.md``."""
    present = existing_modules(root)
    missing = [n for n in ORDER if n not in present]
    out: list[str] = []
    if present:
        out += ["```{eval-rst}", ".. autosummary::", ""]
        out += [f"   biped.{n}" for n in present]
        out += ["```", ""]
    else:
        out += ["No module of the `biped` package has been written yet.", ""]
    if missing:
        out += [
            "```{note}",
            "Planned but not written yet: "
            + ", ".join(f"`biped.{n}`" for n in missing)
            + ".",
            "```",
            "",
        ]
    for name in present:
        summary = module_summary(root / "biped" / f"{name}.py")
        title = f"`biped.{name}`" + (f": {summary}" if summary else "")
        out += [
            f"(api-{name})=",
            f"## {title}",
            "",
            "```{eval-rst}",
            f".. automodule:: biped.{name}",
            "   :members:",
            "```",
            "",
        ]
    return "\n".join(out)


def _source_read(app, docname, source):
    if docname == API_DOCNAME and MARKER in source[0]:
        source[0] = source[0].replace(MARKER, render(Path(app.srcdir)))


def setup(app):
    app.connect("source-read", _source_read)
    return {"version": "1.1", "parallel_read_safe": True, "parallel_write_safe": True}
