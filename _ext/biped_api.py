"""Sphinx extension: API reference for the modules of ``biped`` that exist.

``book/api.md`` contains the marker line ``<!-- biped-api-modules -->``.  When
Sphinx reads that page, the marker is replaced by one section per module of
:data:`MODULES` whose file ``biped/<name>.py`` exists, each rendered with
``automodule`` (numpydoc docstrings through ``sphinx.ext.napoleon``).  Modules
that are planned but not written yet are listed as such, so the page never
references a module that is missing and the strict (``-W``) build keeps passing
while the package grows.  A new module is added to the reference by adding its
name to :data:`MODULES`.
"""

from __future__ import annotations

from pathlib import Path

MARKER = "<!-- biped-api-modules -->"
API_DOCNAME = "book/api"

#: Planned modules, in the order of the book's chapters.
MODULES: tuple[tuple[str, str], ...] = (
    ("params", "Physical parameters of the walker"),
    ("kinematics", "Forward kinematics and joint positions"),
    ("dynamics", "Euler-Lagrange equations of motion"),
    ("impact", "Heel-strike impact map"),
    ("solver", "Numerical integration of the single-stance dynamics"),
    ("simulate", "Multi-step simulation with impacts"),
    ("plotting", "Figures and animations"),
    ("optimisation", "Trajectory optimisation with CasADi"),
    ("codesign", "Tibia/femur co-design"),
)


def existing_modules(root: Path) -> list[tuple[str, str]]:
    """Return the ``(name, summary)`` pairs of :data:`MODULES` present under *root*."""
    pkg = root / "biped"
    return [(n, s) for n, s in MODULES if (pkg / f"{n}.py").is_file()]


def render(root: Path) -> str:
    """MyST Markdown that replaces :data:`MARKER` in ``book/api.md``."""
    present = existing_modules(root)
    names = {n for n, _ in present}
    missing = [n for n, _ in MODULES if n not in names]
    out: list[str] = []
    if present:
        out += ["```{eval-rst}", ".. autosummary::", ""]
        out += [f"   biped.{n}" for n, _ in present]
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
    for name, summary in present:
        out += [
            f"(api-{name})=",
            f"## `biped.{name}`: {summary.lower()}",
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
    return {"version": "1.0", "parallel_read_safe": True, "parallel_write_safe": True}
