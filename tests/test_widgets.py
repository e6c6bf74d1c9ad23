"""Tests of the static slider generator (biped/widgets.py)."""

from __future__ import annotations

import base64
import json
import re
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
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


def _chromium_problems(tmp_path, head, body):
    """The book's browser checker on a bare page of ``head`` and ``body`` (skips without Debian chromium)."""
    if not Path("/usr/bin/chromium").exists():
        pytest.skip("Debian chromium not installed")
    playwright = pytest.importorskip("playwright.sync_api")
    sys.path.insert(0, str(Path(__file__).parent))
    import browser_check

    (tmp_path / "index.html").write_text(f"<!doctype html><html><head><meta charset='utf-8'>{head}</head>"
                                         f"<body>{body}</body></html>")
    with browser_check.serve(tmp_path) as url, playwright.sync_playwright() as pw:
        browser = browser_check.launch(pw)
        try:
            return browser_check.check_page(browser, url + "index.html")
        finally:
            browser.close()


@pytest.mark.browser
def test_static_slider_moves_in_chromium(tmp_path):
    """The generated slider passes the book's browser checker on a bare page."""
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
    assert _chromium_problems(tmp_path, "", body) == []


# ------------------------------------------------------ two-axis map slider
def _map_args(m=2, n=3):
    pose = [0, 0, 10, 400, 0, 800, 0, 1400, 50, 400, 500, 0]
    drawing = {"T": 0.7, "poses": [pose, pose], "foot": [-500, 0, 500, 0], "u": [[0, 10, -10], [5, 5, 5]]}
    drawings = [[dict(drawing, T=0.7 - 0.1 * j, u=[[i, 10 * j, -10], [5, 5, 5]]) for i in range(n)] for j in range(m)]
    drawings[0][0] = None  # nothing converged there
    readouts = [[f"r {i}, v {j}" for i in range(n)] for j in range(m)]
    shades = [["#440154" if (i + j) % 2 else "#fde725" for i in range(n)] for j in range(m)]
    return ("map", [0.5, 1.0, 2.0][:n], [0.6, 0.8, 1.0][:m], drawings, readouts, shades), {
        "joints": ["knee", "hip"], "torque_limit": 50.0, "time_limit": 0.8, "initial": (1, 2)}


def test_map_slider_follows_the_two_axis_contract():
    from biped.widgets import map_slider_html

    args, kwargs = _map_args()
    page = map_slider_html(*args, **kwargs)
    p = _Collect()
    p.feed(page)
    ranges = [a for t, a in p.tags if t == "input"]
    assert [(r["data-biped-slider"], r["data-biped-axis"], r["max"], r["value"]) for r in ranges] == [
        ("map", "ratio", "2", "2"), ("map", "speed", "1", "1")]
    assert any(t == "svg" and a.get("data-biped-output") == "map" for t, a in p.tags)
    assert any(t == "span" and a.get("data-biped-output") == "map" for t, a in p.tags)
    assert "r 2, v 1" in page  # the initial point's readout
    data = json.loads(next(s for s in p.scripts if s.lstrip().startswith("{")))
    assert data["g"][0][0] is None and data["g"][1][2]["u"][0] == [2, 10, -10]
    assert data["joints"] == ["knee", "hip"] and (data["U"], data["T"]) == (50.0, 0.8)
    assert not re.search(r"https?://", page)  # nothing external


@pytest.mark.parametrize("change, match", [
    ({"initial": (2, 0)}, "outside the grid"),
    ({"key": "9x"}, "slider key"),
    ({"readouts": [["a"]]}, "readouts must have shape"),
    ({"speeds": [0.6]}, ">= 2 speeds"),
])
def test_map_slider_bad_input(change, match):
    from biped.widgets import map_slider_html

    (key, ratios, speeds, drawings, readouts, shades), kwargs = _map_args()
    args = {"key": key, "ratios": ratios, "speeds": speeds, "drawings": drawings, "readouts": readouts,
            "shades": shades}
    for name in list(change):
        if name in args:
            args[name] = change.pop(name)
    with pytest.raises(ValueError, match=match):
        map_slider_html(*args.values(), **{**kwargs, **change})


def test_gait_drawing_of_a_real_gait():
    """Stance foot at the origin in every pose, swing foot from -D to +D, torques as the gait interpolates them."""
    import numpy as np

    from biped.codesign import FixedRatioSolver
    from biped.widgets import POSE_POINTS, gait_drawing

    gait = FixedRatioSolver("kelly2017", "leg", inertia_rule="physical").solve(1.0)
    d = gait_drawing(gait, poses=5, samples=11)
    assert d["T"] == round(gait.duration, 4) and len(d["poses"]) == 5
    poses = np.array(d["poses"]).reshape(5, len(POSE_POINTS), 2)
    assert np.abs(poses[:, 0]).max() <= 1  # stance foot [mm]
    D = 1e3 * gait.step_length
    assert abs(poses[0, -1, 0] + D) <= 1 and abs(poses[-1, -1, 0] - D) <= 1 and abs(poses[-1, -1, 1]) <= 1
    t = np.linspace(gait.t[0], gait.t[-1], 11)
    np.testing.assert_allclose(np.array(d["u"]).T / 10, gait.control(t), atol=0.05 + 1e-12)
    assert json.loads(json.dumps(d)) == d  # plain JSON


@pytest.mark.browser
def test_map_slider_passes_the_checker_in_chromium(tmp_path):
    """Both axes move picture and readout; legible in the theme's light and dark mode."""
    from biped.widgets import map_slider_html

    args, kwargs = _map_args(3, 3)
    body = map_slider_html(*args, **{**kwargs, "initial": (0, 1)})
    # the theme's colours, and myst-nb's dark mode, which puts HTML outputs on a light box with dark text
    theme = ("<style>:root { --pst-color-text-base: #222832; --pst-color-background: #fff; } "
             "html[data-theme=dark] { --pst-color-text-base: #ced6dd; --pst-color-text-muted: #9ca4af; "
             "--pst-color-background: #121212; } html[data-theme=dark] body { background: #121212; } "
             "html[data-theme=dark] div.output.text_html { background: #ced6dd; color: #222832; }</style>")
    assert _chromium_problems(tmp_path, theme, f'<div class="output text_html">{body}</div>') == []


def test_live_slider_walks_the_human_step_like_the_map():
    from biped.codesign import FixedRatioSolver
    from biped.steps import human_step
    from biped.sweep import sweep_map
    from biped.widgets import LiveCodesign

    solver = FixedRatioSolver("kelly2017", "leg", inertia_rule="physical")
    live = LiveCodesign(solver, step_rule="human", ratio_range=(0.5, 2.0), speed_range=(0.5, 1.0))
    gait = live.solve(1.5, 0.8)
    step = human_step(0.8, leg_length=0.8)
    assert gait.step_length == pytest.approx(step.step_length, rel=1e-12)
    assert gait.duration == pytest.approx(step.duration, rel=1e-12)
    point = sweep_map("kelly2017", [1.4, 1.5], [0.8], scaling="leg", inertia_rule="physical", progress=False)
    assert gait.cost == pytest.approx(point.cost[0, 1], rel=1e-5)  # the map's optimum at (1.5, 0.8)
    with pytest.raises(ValueError, match="step_rule must be one of"):
        LiveCodesign(solver, step_rule="stride")


# ------------------------------------------------------------ live slider
class _SlowSolver:
    """A real fixed-ratio solver whose solves take ``delay`` seconds longer (moves pile up meanwhile)."""

    def __init__(self, solver, delay):
        import threading

        self.inner, self.delay = solver, delay
        self.config, self.base, self.problem = solver.config, solver.base, solver.problem
        self.started = threading.Event()

    def solve(self, *args, **kwargs):
        import time

        self.started.set()
        time.sleep(self.delay)
        return self.inner.solve(*args, **kwargs)


@pytest.fixture(scope="module")
def live_solver():
    from biped.codesign import FixedRatioSolver

    solver = FixedRatioSolver("kelly2017", "leg")
    return solver, solver.solve(1.0)


def _rendered(gait, ratio, speed, live):
    """The PNG an independent GaitFigure draws for ``gait`` with the live slider's axes."""
    from biped.kinematics import JOINTS
    from biped.plotting import GaitFigure

    figure = live._view.figure
    fresh = GaitFigure([JOINTS[i] for i in gait.actuated], torque_limit=100.0, time_limit=figure.time_limit)
    fresh.update(gait, title=f"l_t/l_f = {ratio:.2f}, v = {speed:.2f} m/s")
    return fresh.png()


def test_live_slider_drops_superseded_moves_and_shows_the_sliders_values(live_solver):
    from biped.widgets import LiveCodesign

    solver, g0 = live_solver
    slow = _SlowSolver(solver, delay=0.5)
    live = LiveCodesign(slow, [g0], ratio_range=(0.5, 2.0), speed_range=(0.5, 1.0))
    box = live.widget()
    ratio_slider, speed_slider = box.children[0].children
    readout, image = box.children[1], box.children[2]
    v = speed_slider.value
    assert live.shown[0] == 1.0 and live.history == [] and image.value == _rendered(g0, 1.0, v, live)
    shown = []
    show = live._show
    live._show = lambda r, s, g, solved: (shown.append(r), show(r, s, g, solved))
    ratio_slider.value = 1.1  # starts a background solve ...
    assert slow.started.wait(10)
    for r in (1.2, 1.3, 1.4):  # ... and these arrive while it runs
        ratio_slider.value = r
    assert "solving at l_t/l_f = 1.40" in readout.value and "still l_t/l_f = 1.00" in readout.value
    live.wait(60)
    assert [h[0] for h in live.history] == [1.1, 1.4]  # 1.2 and 1.3 superseded: never solved
    assert shown == [1.4]  # the finished 1.1 solve was not shown: 1.4 was already asked for
    r, s, gait = live.shown
    assert (r, s) == (ratio_slider.value, speed_slider.value) == (1.4, v)
    assert f"l_t/l_f = 1.40, v = {v:.2f} m/s: cost ∫½Σu² dt = {gait.cost:.2f}" in readout.value
    assert ("verified" if gait.success else "not verified") in readout.value
    assert gait.cost == pytest.approx(solver.solve(1.4, g0).cost, rel=1e-6)
    assert image.value == _rendered(gait, 1.4, v, live)  # the picture is the shown gait's
    # moving back to a solved point shows it again without a solve
    ratio_slider.value = 1.0
    live.wait(60)
    assert live.shown[0] == 1.0 and len(live.history) == 2 and "already solved" in readout.value
    assert image.value == _rendered(g0, 1.0, v, live)


def test_gait_figure_moves_its_artists_instead_of_making_new_ones(live_solver):
    from biped.kinematics import JOINTS
    from biped.plotting import GaitFigure

    solver, g0 = live_solver
    g1 = solver.solve(1.5, g0)
    fig = GaitFigure([JOINTS[i] for i in g0.actuated], torque_limit=100.0, time_limit=0.8)
    fig.update(g0, "a")
    first = fig.png()
    n_lines = [len(ax.lines) for ax in fig.fig.axes]
    fig.update(g1, "b")
    assert [len(ax.lines) for ax in fig.fig.axes] == n_lines and fig.png() != first
    # the artists hold the new gait: torques as it interpolates them, the last pose its end state
    t, u = fig._torques[0].get_data()
    np.testing.assert_allclose(u, g1.control(t)[:, 0], rtol=0, atol=1e-12)
    swing = g1.model().points(g1.x[-1, :5])["swing_foot"]
    np.testing.assert_allclose([*fig._swing.get_segments()[-1][-1]], swing)
    fig.update(g0, "a")
    assert fig.png() == first  # nothing of the other gait is left
    with pytest.raises(ValueError, match="torque curves"):
        GaitFigure(["knee"], torque_limit=100.0, time_limit=0.8).update(g0)


def test_live_slider_survives_a_failing_solve(live_solver):
    """An error in the background solve is shown in the readout; the next move solves again."""
    from biped.widgets import LiveCodesign

    solver, g0 = live_solver

    class Flaky(_SlowSolver):
        def solve(self, ratio, *args, **kwargs):
            if ratio > 1.9:
                raise ValueError(f"no step at ratio {ratio}")
            return self.inner.solve(ratio, *args, **kwargs)

    live = LiveCodesign(Flaky(solver, 0.0), [g0], ratio_range=(0.5, 2.0), speed_range=(0.5, 1.0))
    box = live.widget()
    ratio_slider, readout = box.children[0].children[0], box.children[1]
    ratio_slider.value = 1.95
    live.wait(60)
    assert live.shown[:2] == (1.95, live.speed) and live.shown[2] is None
    assert "no solution (ValueError: no step at ratio 1.95)" in readout.value and "previous" in readout.value
    ratio_slider.value = 1.2
    live.wait(60)
    assert live.shown[0] == 1.2 and live.shown[2].converged and "l_t/l_f = 1.20" in readout.value
