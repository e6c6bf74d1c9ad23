"""Sphinx extension: keep the built book free of requests to other hosts.

Matplotlib's ``Animation.to_jshtml()`` output links the Font Awesome 4 icons
of its buttons from a CDN. This rewrites that link, in every page body, to the
copy vendored in ``_vendor/font-awesome`` (served as
``_static/font-awesome``), so animations work offline and the browser tests
(which abort and fail any non-local request) pass. Other remote resources are
left alone on purpose: the browser tests report them.

It also drops exact duplicates from each page's script list: sphinx-thebe
0.3.1 registers its inline configuration script (``const THEBE_JS_URL = ...``)
both with the application and with the already created builder under Sphinx
7.4, so every page declared the constant twice and threw a SyntaxError.
"""

from __future__ import annotations

import re

#: Remote Font Awesome 4 stylesheets (matplotlib uses 4.4.0 from maxcdn).
FONT_AWESOME_CDN = re.compile(
    r"https?://[^\"'\s>]*font-awesome[^\"'\s>]*/css/font-awesome(\.min)?\.css"
)
LOCAL = "_static/font-awesome/css/font-awesome.min.css"


def _rewrite(app, pagename, templatename, context, doctree):
    body = context.get("body")
    if body and FONT_AWESOME_CDN.search(body):
        context["body"] = FONT_AWESOME_CDN.sub(context["pathto"](LOCAL, 1), body)


def _script_key(js):
    attrs = getattr(js, "attributes", {}) or {}
    # Registered once with filename None and once with "" (same script).
    return (getattr(js, "filename", str(js)) or "", tuple(sorted((k, str(v)) for k, v in attrs.items())))


def _dedupe_scripts(app, pagename, templatename, context, doctree):
    scripts = context.get("script_files")
    if not scripts:
        return
    seen, out = set(), []
    for js in scripts:
        key = _script_key(js)
        if key not in seen:
            seen.add(key)
            out.append(js)
    context["script_files"] = out


def setup(app):
    app.connect("html-page-context", _rewrite)
    app.connect("html-page-context", _dedupe_scripts)
    return {"version": "1.0", "parallel_read_safe": True, "parallel_write_safe": True}
