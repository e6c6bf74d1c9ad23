"""Sphinx extension: API reference for the modules of ``biped`` that exist.

``book/api.md`` contains the marker line ``<!-- biped-api-modules -->``.  When
Sphinx reads that page, the marker is replaced by one section per public
module ``biped/<name>.py`` (names not starting with ``_``), each rendered with
``automodule`` (numpydoc docstrings through ``sphinx.ext.napoleon``).  The
modules of :data:`ORDER` come first, in the order of the chapters, then any
other module alphabetically; the section title is the first line of the
module docstring, with reST roles (``:class:`Gait```) turned into literals so
that no raw role shows in a heading.  Planned modules that are not written yet
are listed as such, so the page never references a missing module and the
strict (``-W``) build keeps passing while the package grows; a module that
cannot be imported is listed with its error instead of failing the build
(the unit tests own import errors).  Subpackages (``biped/<name>/__init__.py``)
count as modules.

Module-level data whose ``repr`` is not a readable value (a dict of
functions such as ``biped.cli.COMMANDS``, anything with a memory address or
longer than :data:`MAX_VALUE_REPR` characters) is documented without its
value.
"""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

from sphinx.ext.autodoc import DataDocumenter
from sphinx.util.inspect import object_description

MARKER = "<!-- biped-api-modules -->"
API_DOCNAME = "book/api"

#: Chapter order of the modules: the model (kinematics, Lagrangian, impact),
#: integration and simulation, optimisation (configuration, vector layout,
#: constraint registry, transcription, NLP solver, guesses, problem,
#: verification, mesh refinement), co-design, walking, energetics, engines,
#: then the infrastructure.  Core modules missing from the package are
#: reported as planned; a module not listed here comes last.
ORDER: tuple[str, ...] = (
    "params", "kinematics", "dynamics", "compact", "impact",
    "solver", "simulate", "plotting",
    "steps", "problems", "layout", "blocks", "transcription", "nlpsolver", "guesses", "optimisation",
    "gait", "verification", "meshrefine", "costs",
    "codesign", "sweep", "sensitivity", "widgets",
    "control",
    "energetics", "multispeed", "ratiotable", "humanstudy",
    "engines", "export",
    "cache", "files", "cli",
)
#: Modules the book cannot do without; reported as planned when missing.
CORE: tuple[str, ...] = (
    "params", "kinematics", "dynamics", "impact", "solver", "simulate", "plotting",
    "optimisation", "codesign",
)
#: Longest value ``repr`` shown for module-level data.
MAX_VALUE_REPR = 80
_ROLE = re.compile(r":(?:py:)?[a-z]+:`~?([^`]+)`")


def module_summary(path: Path) -> str:
    """First line of the module docstring of *path* (without importing it)."""
    try:
        doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf8")))
    except (SyntaxError, UnicodeDecodeError):
        doc = None
    line = (doc or "").strip().splitlines()[0].strip() if doc else ""
    return _ROLE.sub(lambda m: f"`{m.group(1)}`", line).rstrip(".")


def _module_file(root: Path, name: str) -> Path:
    path = root / "biped" / f"{name}.py"
    return path if path.is_file() else root / "biped" / name / "__init__.py"


def existing_modules(root: Path) -> list[str]:
    """Public module names under ``root/biped`` (files and subpackages), chapter order first."""
    pkg = root / "biped"
    found = {p.stem for p in pkg.glob("*.py") if not p.stem.startswith("_")}
    found |= {p.parent.name for p in pkg.glob("*/__init__.py") if not p.parent.name.startswith("_")}
    return [n for n in ORDER if n in found] + sorted(found - set(ORDER))


def import_error(name: str) -> str | None:
    """None if ``biped.<name>`` imports, else the one-line error."""
    try:
        importlib.import_module(f"biped.{name}")
    except Exception as exc:  # noqa: BLE001 - reported on the page
        return f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
    return None


def render(root: Path) -> str:
    """MyST Markdown that replaces :data:`MARKER` in ``book/api.md``."""
    found = existing_modules(root)
    broken = {n: e for n in found if (e := import_error(n))}
    present = [n for n in found if n not in broken]
    missing = [n for n in CORE if n not in found]
    out: list[str] = []
    if present:
        out += ["```{eval-rst}", ".. autosummary::", ""]
        out += [f"   biped.{n}" for n in present]
        out += ["```", ""]
    else:
        out += ["No module of the `biped` package has been written yet.", ""]
    for name, err in broken.items():
        out += ["```{warning}", f"`biped.{name}` could not be imported ({err}); "
                "its reference is left out of this build.", "```", ""]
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
        summary = module_summary(_module_file(root, name))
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


class ReadableDataDocumenter(DataDocumenter):
    """Module data without an unreadable value (function reprs, addresses, long reprs)."""

    priority = DataDocumenter.priority + 1

    def should_suppress_value_header(self) -> bool:
        if super().should_suppress_value_header():
            return True
        try:
            text = object_description(self.object)
        except Exception:  # noqa: BLE001 - no value rather than a broken page
            return True
        return len(text) > MAX_VALUE_REPR or " at 0x" in text or "<function" in text


def setup(app):
    app.connect("source-read", _source_read)
    app.add_autodocumenter(ReadableDataDocumenter, override=True)
    return {"version": "1.1", "parallel_read_safe": True, "parallel_write_safe": True}
