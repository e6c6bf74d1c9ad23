"""Tests of the browser checker itself, on small pages generated in a tmp dir.

A page that follows every rule passes; each broken page fails with the
expected message. The pages load the vendored MathJax (``_vendor/``, filled by
``make setup``) the way the book does.
"""

from __future__ import annotations

import base64
import io
import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
import browser_check  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
MATHJAX = ROOT / "_vendor" / "mathjax"
sys.path.insert(0, str(ROOT / "_ext"))
from biped_offline import FONT_AWESOME_CDN  # noqa: E402
REQUIRED = os.environ.get("BIPED_REQUIRE_BOOK") == "1"

pytestmark = pytest.mark.browser


def _png(colour: str, size=(24, 16)) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", size, colour).save(buf, format="PNG")
    return buf.getvalue()


def _data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode()


def _animation_html() -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation

    fig, ax = plt.subplots(figsize=(2, 1.5), dpi=40)
    (line,) = ax.plot([0, 1], [0, 0])
    ax.set_ylim(0, 3)

    def update(i):
        line.set_ydata([i, i])
        return (line,)

    anim = FuncAnimation(fig, update, frames=3, interval=100)
    html = anim.to_jshtml(default_mode="once")
    plt.close(fig)
    # As _ext/biped_offline.py does in the book: the icons from the vendored copy.
    return FONT_AWESOME_CDN.sub("font-awesome/css/font-awesome.min.css", html)


def _slider_html(key: str, live: bool = True) -> str:
    frames = [_data_uri(_png(c)) for c in ("red", "green", "blue")]
    labels = ["l_f = 0.30 m", "l_f = 0.40 m", "l_f = 0.50 m"]
    handler = (
        f"var i=+this.value;"
        f"document.querySelector('img[data-biped-output={key}]').src=F_{key}[i];"
        f"document.querySelector('span[data-biped-output={key}]').textContent=L_{key}[i];"
        if live
        else ""
    )
    return (
        f'<input type="range" data-biped-slider="{key}" min="0" max="2" step="1" '
        f'value="0" oninput="{handler}">'
        f'<span data-biped-output="{key}">{labels[0]}</span>'
        f'<img data-biped-output="{key}" src="{frames[0]}">'
        f"<script>var F_{key}={frames!r}, L_{key}={labels!r};</script>"
    )


HEAD = """<!DOCTYPE html><html><head><meta charset="utf-8"><title>{title}</title>
<link rel="icon" href="data:,">
<script>window.MathJax = {{"options": {{"processHtmlClass":
  "tex2jax_process|mathjax_process|math|output_area"}}}}</script>
<script defer src="mathjax/tex-chtml.js"></script></head><body>{body}</body></html>"""

GOOD_BODY = r"""
<h1>Good page</h1>
<p>Inline <span class="math notranslate nohighlight">\(E = \tfrac12 m v^2\)</span>.</p>
<div class="math notranslate nohighlight">\[M(q)\ddot q + C(q, \dot q) = B u\]</div>
<pre>code may show $$ and \( verbatim</pre>
<img src="figure.png" alt="figure">
"""


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    if not (MATHJAX / "tex-chtml.js").is_file():
        if REQUIRED:
            pytest.fail("_vendor/mathjax missing: run make setup")
        pytest.skip("_vendor/mathjax missing: run make setup")
    d = tmp_path_factory.mktemp("site")
    (d / "mathjax").symlink_to(MATHJAX, target_is_directory=True)
    (d / "font-awesome").symlink_to(MATHJAX.parent / "font-awesome", target_is_directory=True)
    (d / "figure.png").write_bytes(_png("black"))
    pages = {
        "good": GOOD_BODY + _animation_html() + _slider_html("ratio"),
        "broken_equation": GOOD_BODY
        + r'<div class="math notranslate nohighlight">\[\frac{a}{b\]</div>',
        # MathJax parses it but reports an error (merror node).
        "merror": GOOD_BODY + r'<div class="math notranslate nohighlight">\[\frac{a}\]</div>',
        "raw_tex": GOOD_BODY + r"<p>An unmatched opening \( is left as raw TeX.</p>",
        "missing_image": GOOD_BODY + '<img src="no-such-figure.png" alt="missing">',
        "external": GOOD_BODY + '<script src="https://cdn.example.invalid/lib.js"></script>',
        "console_error": GOOD_BODY + "<script>console.error('boom')</script>",
        "exception": GOOD_BODY + "<script>undefinedFunction()</script>",
        "dead_slider": GOOD_BODY + _slider_html("dead", live=False),
        # The frame image never changes: the JS that swaps it is disabled.
        "frozen_animation": GOOD_BODY
        + _animation_html().replace(
            "document.getElementById(this.img_id).src =", "void", 1
        ),
    }
    for name, body in pages.items():
        (d / f"{name}.html").write_text(HEAD.format(title=name, body=body), encoding="utf8")
    with browser_check.serve(d) as url:
        yield url


@pytest.fixture(scope="module")
def browser():
    if not Path(browser_check.CHROMIUM).exists():
        if REQUIRED:
            pytest.fail(f"{browser_check.CHROMIUM} missing: run make setup-browser")
        pytest.skip(f"{browser_check.CHROMIUM} missing: run make setup-browser")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = browser_check.launch(p)
        yield b
        b.close()


def _problems(browser, site, name):
    return browser_check.check_page(browser, f"{site}{name}.html")


def test_good_page_passes(browser, site):
    assert _problems(browser, site, "good") == []


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        # An unclosed brace: MathJax never finds the end of the equation.
        ("broken_equation", r"equation not typeset: \[\frac{a}{b\]"),
        ("merror", r"MathJax error: Missing argument for \frac"),
        ("raw_tex", "raw TeX left in text"),
        ("missing_image", "image not loaded: no-such-figure.png"),
        ("external", "request to a non-local host (aborted): https://cdn.example.invalid"),
        ("console_error", "console error: boom"),
        ("exception", "JavaScript exception"),
        ("dead_slider", 'slider "dead": moving it did not change the image'),
        ("frozen_animation", "animation 1"),
    ],
)
def test_broken_page_fails(browser, site, name, expected):
    problems = _problems(browser, site, name)
    assert any(expected in p for p in problems), problems


def test_missing_page_is_not_200(browser, site):
    problems = _problems(browser, site, "no_such_page")
    assert any("not 200" in p for p in problems), problems


def test_pages_from_toc_of_this_book():
    pages = browser_check.pages_from_toc(ROOT / "_toc.yml")
    assert pages[0] == "book/intro"
    assert "book/api" in pages
