"""Tests of the static slider generator (biped/widgets.py)."""

from __future__ import annotations

import base64
import json
import re
import sys
from html.parser import HTMLParser
from pathlib import Path

import pytest

from biped.widgets import figure_to_data_uri, static_slider_html


class _Collect(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags: list[tuple[str, dict]] = []
        self.scripts: list[str] = []
        self._in_script = False

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        self._in_script = tag == "script"

    def handle_endtag(self, tag):
        self._in_script = False

    def handle_data(self, data):
        if self._in_script:
            self.scripts.append(data)


def _frames(n, n_img=2):
    return [[f"data:image/png;base64,{base64.b64encode(f'{i}-{j}'.encode()).decode()}" for j in range(n_img)] for i in range(n)]


def test_slider_follows_the_browser_contract():
    frames = _frames(4)
    readouts = [f"r = {r}" for r in (0.5, 1.0, 1.5, 2.0)]
    page = static_slider_html("ratio", frames, readouts, initial=1, title="tibia/femur")
    p = _Collect()
    p.feed(page)
    ranges = [a for t, a in p.tags if t == "input"]
    assert len(ranges) == 1
    r = ranges[0]
    assert r["type"] == "range" and r["data-biped-slider"] == "ratio"
    assert (r["min"], r["max"], r["value"]) == ("0", "3", "1")
    imgs = [a for t, a in p.tags if t == "img"]
    assert [i["data-biped-output"] for i in imgs] == ["ratio", "ratio"]
    assert [i["src"] for i in imgs] == frames[1]  # the initial frame is shown
    assert any(t == "span" and a.get("data-biped-output") == "ratio" for t, a in p.tags)
    assert "r = 1.0" in page
    data = json.loads(next(s for s in p.scripts if s.lstrip().startswith("{")))
    assert data == {"frames": frames, "readouts": readouts}
    # nothing external: no http(s) URL anywhere
    assert not re.search(r"https?://", page)


def test_readout_cannot_break_out_of_the_script():
    page = static_slider_html("k", _frames(2, 1), ["</script><b>x", "ok"])
    assert page.count("</script>") == 2  # only the two real ones
    p = _Collect()
    p.feed(page)
    data = json.loads(next(s for s in p.scripts if s.lstrip().startswith("{")))
    assert data["readouts"][0] == "</script><b>x"


def test_figure_to_data_uri_is_a_png_and_deterministic():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(1, 1))
    ax.plot([0, 1], [1, 0])
    a, b = figure_to_data_uri(fig, dpi=30), figure_to_data_uri(fig, dpi=30)
    plt.close(fig)
    assert a == b
    assert base64.b64decode(a.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "args, kwargs, match",
    [
        (("1bad", _frames(2), ["a", "b"]), {}, "1bad"),
        (("k", _frames(1), ["a"]), {}, "at least 2 frames"),
        (("k", _frames(2), ["a"]), {}, "one readout per frame"),
        (("k", [["x"], ["y", "z"]], ["a", "b"]), {}, "same number"),
        (("k", _frames(2), ["a", "b"]), {"initial": 2}, "initial frame"),
        (("k", _frames(2), ["a", "b"]), {"labels": ["only one"]}, "one label per image"),
    ],
)
def test_bad_input(args, kwargs, match):
    with pytest.raises(ValueError, match=match):
        static_slider_html(*args, **kwargs)


@pytest.mark.browser
def test_static_slider_moves_in_chromium(tmp_path):
    """The generated slider passes the book's browser checker on a bare page."""
    if not Path("/usr/bin/chromium").exists():
        pytest.skip("Debian chromium not installed")
    playwright = pytest.importorskip("playwright.sync_api")
    sys.path.insert(0, str(Path(__file__).parent))
    import browser_check

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frames = []
    for i in range(3):
        fig, ax = plt.subplots(figsize=(1, 1))
        ax.plot([0, 1], [0, i])
        frames.append([figure_to_data_uri(fig, dpi=20)])
        plt.close(fig)
    body = static_slider_html("ratio", frames, ["a", "b", "c"])
    (tmp_path / "index.html").write_text(f"<!doctype html><html><head><meta charset='utf-8'></head><body>{body}</body></html>")
    with browser_check.serve(tmp_path) as url, playwright.sync_playwright() as pw:
        browser = browser_check.launch(pw)
        try:
            problems = browser_check.check_page(browser, url + "index.html")
        finally:
            browser.close()
    assert problems == []
