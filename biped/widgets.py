"""Sliders for the co-design chapter: a static HTML/JS one and a live ipywidgets one.

* :func:`static_slider_html` writes a self-contained ``<input type="range">``
  that swaps pre-rendered images (base64 PNG data URIs) and a text readout.
  It needs no kernel and no network, so it works in the rendered book.  It
  follows the contract of ``tests/browser_check.py``: the range input carries
  ``data-biped-slider="KEY"``; every ``<img>`` and the readout carry
  ``data-biped-output="KEY"``.
* :func:`map_slider_html` writes a two-axis static slider (ratio x speed,
  both range inputs with ``data-biped-slider="KEY"`` and a
  ``data-biped-axis``) that draws the step, its joint torques and the grid
  as SVG in the browser from compact gait data (:func:`gait_drawing`): a
  few kilobytes per point instead of a raster frame, and the lines and text
  take their colours from CSS, so the slider reads in the theme's light and
  dark mode.
* :class:`LiveCodesign` re-solves the fixed-ratio step problem when an
  ipywidgets slider (ratio, walking speed) moves, warm-started from the
  nearest solution already found, in a background thread that drops
  superseded moves; one persistent :class:`biped.plotting.GaitFigure`
  shows the result.

:func:`biped.plotting.draw_gait`, :func:`biped.plotting.draw_torques` and
:func:`biped.plotting.gait_frames` draw the pictures both sliders show (they
stay importable from here).
"""

from __future__ import annotations

import html
import json
import re
import threading
from typing import Any, NamedTuple, Sequence

__all__ = ["figure_to_data_uri", "static_slider_html", "map_slider_html", "gait_drawing", "POSE_POINTS", "draw_gait",
           "draw_torques", "max_torque", "gait_frames", "LiveCodesign"]

from .plotting import draw_gait, draw_torques, figure_to_data_uri, gait_frames  # re-exported: the old names

_KEY = re.compile(r"^[A-Za-z][A-Za-z0-9_-]{0,40}$")


def _check_frames(key: str, frames: Sequence[Sequence[str]], readouts: Sequence[str], labels: Sequence[str] | None,
                  initial: int) -> tuple[list[list[str]], list[str], list[str]]:
    """Validated frames, readouts and labels of :func:`static_slider_html` (ValueError naming the value)."""
    _check_key(key)
    frames = [list(f) for f in frames]
    readouts = [str(r) for r in readouts]
    n = len(frames)
    if n < 2:
        raise ValueError(f"a slider needs at least 2 frames, got {n}")
    if len(readouts) != n:
        raise ValueError(f"need one readout per frame: {n} frames, {len(readouts)} readouts")
    n_img = len(frames[0])
    if n_img < 1 or any(len(f) != n_img for f in frames):
        raise ValueError(f"every frame needs the same number (>= 1) of images, got {[len(f) for f in frames]}")
    if not isinstance(initial, int) or not 0 <= initial < n:
        raise ValueError(f"initial frame must be an integer in [0, {n - 1}], got {initial!r}")
    labels = list(labels) if labels is not None else [f"{key} {j + 1}" for j in range(n_img)]
    if len(labels) != n_img:
        raise ValueError(f"need one label per image: {n_img} images, {len(labels)} labels")
    return frames, readouts, labels


def _check_key(key: Any) -> str:
    if not isinstance(key, str) or not _KEY.match(key):
        raise ValueError(f"slider key must be a letter followed by letters, digits, '_' or '-', got {key!r}")
    return key


_FRAME_SCRIPT = """(function () {
    var root = document.getElementById("biped-slider-KEY");
    var data = JSON.parse(document.getElementById("biped-slider-data-KEY").textContent);
    var slider = root.querySelector("input[data-biped-slider]");
    var imgs = root.querySelectorAll("img[data-biped-output]");
    var readout = root.querySelector("span[data-biped-output]");
    function show() {
      var i = Math.max(0, Math.min(data.frames.length - 1, parseInt(slider.value, 10) || 0));
      for (var j = 0; j < imgs.length; j++) { imgs[j].src = data.frames[i][j]; }
      readout.textContent = data.readouts[i];
    }
    slider.addEventListener("input", show);
    slider.addEventListener("change", show);
  })();"""


def static_slider_html(
    key: str,
    frames: Sequence[Sequence[str]],
    readouts: Sequence[str],
    *,
    labels: Sequence[str] | None = None,
    initial: int = 0,
    title: str = "",
    image_width: int | None = None,
) -> str:
    """Self-contained HTML for a slider over pre-rendered frames.

    Parameters
    ----------
    key : str
        Unique name on the page (letters, digits, ``_``, ``-``; starts with a
        letter); used in ``data-biped-slider``/``data-biped-output`` and in
        the element ids.
    frames : sequence of sequences of str, shape (n_frames, n_images)
        For each slider position, the ``src`` of every image (data URIs, so
        the page works offline).
    readouts : sequence of str, length n_frames
        Text shown for each position (e.g. ``"l_t/l_f = 1.00, cost 123.4"``).
    labels : sequence of str, optional
        ``alt`` text of the images (one per image).
    initial : int
        Starting position.
    title : str
        Caption shown before the slider.
    image_width : int, optional
        CSS width of each image [px].

    Returns
    -------
    str
        HTML with one inline ``<script>``; no external resource.

    Examples
    --------
    >>> s = static_slider_html("demo", [["data:,a"], ["data:,b"]], ["one", "two"])
    >>> 'data-biped-slider="demo"' in s and 'max="1"' in s
    True
    """
    frames, readouts, labels = _check_frames(key, frames, readouts, labels, initial)
    style = f' style="width:{int(image_width)}px;max-width:100%"' if image_width else ' style="max-width:100%"'
    k = html.escape(key)
    imgs = "\n".join(
        f'  <img data-biped-output="{k}" data-biped-image="{j}" alt="{html.escape(labels[j])}"'
        f' src="{html.escape(frames[initial][j])}"{style}>'
        for j in range(len(labels))
    )
    caption = f'  <strong>{html.escape(title)}</strong><br>\n' if title else ""
    data = json.dumps({"frames": frames, "readouts": readouts})
    return f"""<div class="biped-static-slider" id="biped-slider-{k}">
{caption}  <input type="range" data-biped-slider="{k}" min="0" max="{len(frames) - 1}" step="1" value="{initial}" style="width:60%;vertical-align:middle" aria-label="{html.escape(title or key)}">
  <span data-biped-output="{k}" style="font-family:monospace;margin-left:1em">{html.escape(readouts[initial])}</span>
  <div>
{imgs}
  </div>
  <script type="application/json" id="biped-slider-data-{k}">{_script_safe(data)}</script>
  <script>
  {_FRAME_SCRIPT.replace("KEY", k)}
  </script>
</div>"""


def _script_safe(text: str) -> str:
    """JSON that cannot close the ``<script>`` element it sits in."""
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def max_torque(gait: Any, samples: int = 401) -> float:
    """Largest absolute torque of a gait on a dense time grid [N m].

    The transcription's interpolation (:meth:`biped.gait.Gait.control`) is
    sampled, so Hermite–Simpson midpoint torques count, not only the nodes'.

    Parameters
    ----------
    gait : Gait
    samples : int
        Number of time samples.

    Returns
    -------
    float
    """
    import numpy as np

    t = np.linspace(gait.t[0], gait.t[-1], samples)
    return float(np.max(np.abs(gait.control(t)), initial=0.0))


# --------------------------------------------------------------- live slider
class _View(NamedTuple):
    """The widgets :class:`LiveCodesign` writes to."""

    readout: Any  # ipywidgets.HTML
    image: Any  # ipywidgets.Image
    figure: Any  # biped.plotting.GaitFigure


class LiveCodesign:
    """An ipywidgets slider pair (ratio, walking speed) that re-solves the step on every move.

    Each solve is warm-started from the nearest converged solution already
    found (in the scaled ``(ratio, speed)`` plane), so a small move costs a
    few IPOPT iterations.  The step follows the speed by ``step_rule``
    (:func:`biped.sweep.map_step`): ``"cadence"`` keeps the step length,
    ``T = D / v``; ``"human"`` lengthens the step too, as the co-design map
    (:func:`biped.sweep.sweep_map`) does, so the slider shows the map's
    values at its grid points.

    The picture is one persistent :class:`biped.plotting.GaitFigure` whose
    artists move, shown as PNG bytes in an ``ipywidgets.Image``.  A move
    only records the sliders' values; the solve runs in a background thread
    (``background=True``, so the kernel keeps reading the sliders) or at once.
    Moves that arrive while a solve runs supersede each other: only the
    latest is solved next, and a finished solve whose values are no longer
    the sliders' is not shown.  While a solve runs the readout says so, so
    the picture, the numbers and the verdict shown are always those of the
    sliders' values, or marked as the previous ones.

    Parameters
    ----------
    solver : biped.codesign.FixedRatioSolver
        The compiled fixed-ratio problem.
    gaits : iterable of Gait
        Solutions already known (e.g. from a sweep), used as warm starts.
    ratio_range : (float, float)
        Slider range of ``l_t / l_f``.
    speed_range : (float, float)
        Slider range of the walking speed [m/s].
    ratio : float
        Initial ratio.
    speed : float, optional
        Initial speed (default: the configuration's ``D / T``).
    step_rule : {"cadence", "human"}
        How the step follows the speed.
    background : bool
        Solve in a background thread (a notebook; :meth:`wait` blocks until
        the latest move is shown); ``False`` solves inside the slider's
        callback.

    Attributes
    ----------
    history : list of (ratio, speed, cost, success, wall_time_s)
        Every solve made by the slider.
    shown : (float, float, Gait or None) or None
        The ratio, speed and gait the readout shows (gait ``None``: the
        solve raised, the readout says why and that the picture is older).
    """

    def __init__(
        self,
        solver: Any,
        gaits: Sequence[Any] = (),
        *,
        ratio_range: tuple[float, float] = (0.5, 2.0),
        speed_range: tuple[float, float] = (0.4, 1.2),
        ratio: float = 1.0,
        speed: float | None = None,
        step_rule: str = "cadence",
        background: bool = True,
    ) -> None:
        from .params import Params
        from .sweep import STEP_RULES

        self.solver = solver
        self.step_length = float(solver.config.step.step_length)
        self.leg_length = float(solver.base.leg_length)
        if step_rule not in STEP_RULES:
            raise ValueError(f"step_rule must be one of {STEP_RULES}, got {step_rule!r}")
        self.step_rule = step_rule
        self.ratio_range = (float(ratio_range[0]), float(ratio_range[1]))
        self.speed_range = (float(speed_range[0]), float(speed_range[1]))
        for name, (lo, hi) in (("ratio_range", self.ratio_range), ("speed_range", self.speed_range)):
            if not 0 < lo < hi:
                raise ValueError(f"{name} must satisfy 0 < lo < hi, got {(lo, hi)!r}")
        self.ratio = float(ratio)
        self.speed = float(speed if speed is not None else solver.config.step.speed)
        self.background = bool(background)
        self._known: dict[tuple[float, float], Any] = {}
        for g in gaits:
            if g.converged:
                self._known[(round(Params.from_vector(g.p).ratio, 6), round(g.step_length / g.duration, 6))] = g
        self.history: list[tuple[float, float, float, bool, float]] = []
        self.shown: tuple[float, float, Any] | None = None
        self._lock = threading.Lock()
        self._pending: tuple[float, float] | None = None  # the latest values not yet solved
        self._worker: threading.Thread | None = None
        self._running = False  # the background thread is draining requests (set and cleared under the lock)
        self._view: _View | None = None  # once widget() is built

    def nearest(self, ratio: float, speed: float) -> Any | None:
        """The known (converged) solution closest to ``(ratio, speed)``, or ``None``."""
        if not self._known:
            return None
        dr = self.ratio_range[1] - self.ratio_range[0]
        dv = self.speed_range[1] - self.speed_range[0]
        key = min(self._known, key=lambda k: ((k[0] - ratio) / dr) ** 2 + ((k[1] - speed) / dv) ** 2)
        return self._known[key]

    def solve(self, ratio: float, speed: float) -> Any:
        """Optimal step at ``(ratio, speed)``, warm-started from the nearest known one.

        Returns
        -------
        biped.gait.Gait
        """
        import time

        from .sweep import map_step

        key = (round(float(ratio), 6), round(float(speed), 6))
        if key in self._known:
            return self._known[key]
        step = map_step(float(speed), self.step_rule, self.step_length, self.leg_length)
        t0 = time.perf_counter()
        gait = self.solver.solve(float(ratio), self.nearest(ratio, speed), step=step)
        wall = time.perf_counter() - t0
        self.history.append((float(ratio), float(speed), float(gait.cost), bool(gait.success), wall))
        if gait.converged:
            self._known[key] = gait
        return gait

    def widget(self) -> Any:
        """The ipywidgets box: two sliders, a readout and the picture of the gait and its torques."""
        import ipywidgets as w

        from .kinematics import JOINTS
        from .plotting import GaitFigure
        from .sweep import map_step

        r_slider = w.FloatSlider(value=self.ratio, min=self.ratio_range[0], max=self.ratio_range[1], step=0.05,
                                 description="l_t / l_f", continuous_update=False, readout_format=".2f")
        v_slider = w.FloatSlider(value=self.speed, min=self.speed_range[0], max=self.speed_range[1], step=0.05,
                                 description="speed [m/s]", continuous_update=False, readout_format=".2f")
        slowest = map_step(self.speed_range[0], self.step_rule, self.step_length, self.leg_length).duration
        joints = [JOINTS[i] for i in self.solver.problem.model.actuated]
        figure = GaitFigure(joints, torque_limit=100.0, time_limit=1.05 * slowest)
        readout, image = w.HTML(), w.Image(format="png")
        self._view = _View(readout, image, figure)

        def moved(*_: Any) -> None:
            self.request(r_slider.value, v_slider.value)

        r_slider.observe(moved, names="value")
        v_slider.observe(moved, names="value")
        with self._lock:  # the first picture at once, in this thread: the box never starts empty
            self._pending, self._running = (float(r_slider.value), float(v_slider.value)), True
        self._drain()
        return w.VBox([w.HBox([r_slider, v_slider]), readout, image])

    def request(self, ratio: float, speed: float) -> None:
        """Show the optimal step at ``(ratio, speed)``: solved at once, or next by the background thread.

        A request made while a solve runs replaces any earlier one that has
        not started (superseded moves are dropped).
        """
        with self._lock:
            self._pending = (float(ratio), float(speed))
            if self.background and not self._running:
                self._running = True
                self._worker = threading.Thread(target=self._drain, name="LiveCodesign", daemon=True)
                self._worker.start()
            if self.background and self._view is not None and self.shown is not None:
                # under the lock: a result shown later overwrites this, never the other way round
                r, v, _ = self.shown
                self._view.readout.value = (f"<code>solving at l_t/l_f = {ratio:.2f}, v = {speed:.2f} m/s …; "
                                       f"the picture is still l_t/l_f = {r:.2f}, v = {v:.2f} m/s</code>")
        if not self.background:
            self._drain()

    def wait(self, timeout: float | None = None) -> None:
        """Block until the background thread has shown the latest request."""
        worker = self._worker
        if worker is not None:
            worker.join(timeout)

    def _drain(self) -> None:
        """Solve the latest request until none is left; show a result only if it is still the latest."""
        while True:
            with self._lock:
                if self._pending is None:
                    self._running = False
                    return
                ratio, speed = self._pending
                self._pending = None
            n_before = len(self.history)
            try:
                gait: Any = self.solve(ratio, speed)
            except Exception as exc:  # noqa: BLE001 - shown in the readout; the slider stays usable
                gait = exc
            with self._lock:
                if self._pending is not None:  # superseded while solving: solve the newer values instead
                    continue
                if isinstance(gait, Exception):
                    self._show_error(ratio, speed, gait)
                else:
                    self._show(ratio, speed, gait, len(self.history) > n_before)

    def _show_error(self, ratio: float, speed: float, exc: Exception) -> None:
        self.shown = (ratio, speed, None)
        if self._view is not None:
            self._view.readout.value = (f"<code>l_t/l_f = {ratio:.2f}, v = {speed:.2f} m/s: no solution "
                                   f"({html.escape(type(exc).__name__)}: {html.escape(str(exc))}); "
                                   "the picture is of the previous values</code>")

    def _show(self, ratio: float, speed: float, gait: Any, solved: bool) -> None:
        self.shown = (ratio, speed, gait)
        if self._view is None:
            return
        readout, image, figure = self._view
        state = "verified" if gait.success else f"not verified ({gait.reason}; IPOPT: {gait.status})"
        how = (f"re-solved in {gait.iterations} iterations, {1e3 * self.history[-1][4]:.0f} ms" if solved
               else "already solved")
        figure.update(gait, title=f"l_t/l_f = {ratio:.2f}, v = {speed:.2f} m/s")
        image.value = figure.png()
        readout.value = (f"<code>l_t/l_f = {ratio:.2f}, v = {speed:.2f} m/s: cost ∫½Σu² dt = {gait.cost:.2f} "
                         f"N²m²s, {state}, {how}</code>")


# ------------------------------------------------- two-axis slider (vector)
#: Points of a pose in :func:`gait_drawing`, in drawing order.
POSE_POINTS: tuple[str, ...] = ("stance_foot", "stance_knee", "hip", "trunk_top", "swing_knee", "swing_foot")


def gait_drawing(gait: Any, *, poses: int = 7, samples: int = 31, foot_samples: int = 13) -> dict[str, Any]:
    """Compact drawing data of one gait for :func:`map_slider_html` (integers, so the JSON is small).

    Parameters
    ----------
    gait : biped.gait.Gait
    poses : int
        Poses at evenly spaced nodes from the first to the last (>= 2).
    samples : int
        Time samples of the torques, from 0 to ``T``.
    foot_samples : int
        Nodes of the swing foot's path.

    Returns
    -------
    dict
        ``T``: duration [s]; ``poses``: ``poses`` lists of 12 integers, the
        x and y [mm] of :data:`POSE_POINTS`; ``foot``: x, y [mm] of the swing
        foot, flattened; ``u``: one list per actuated joint of torques in
        units of 0.1 N m, interpolated as the transcription assumed.
    """
    import numpy as np

    if poses < 2 or samples < 2 or foot_samples < 2:
        raise ValueError(f"poses, samples and foot_samples must be >= 2, got {(poses, samples, foot_samples)!r}")
    model = gait.model()

    def mm(k: Any) -> Any:
        pts = model.points(gait.x[k, :5])
        return np.rint(1e3 * np.concatenate([pts[name] for name in POSE_POINTS], axis=-1)).astype(int)

    nodes = np.unique(np.linspace(0, gait.nodes, poses).round().astype(int))
    foot = np.unique(np.linspace(0, gait.nodes, foot_samples).round().astype(int))
    feet = np.rint(1e3 * model.points(gait.x[foot, :5])["swing_foot"]).astype(int)
    t = np.linspace(gait.t[0], gait.t[-1], samples)
    u = np.rint(10.0 * np.asarray(gait.control(t), dtype=float)).astype(int)
    return {"T": round(float(gait.duration), 4), "poses": [mm(k).tolist() for k in nodes],
            "foot": feet.ravel().tolist(), "u": u.T.tolist()}


_MAP_STYLE = """#biped-slider-KEY { --bs-fg: var(--pst-color-text-base, #222); --bs-muted: var(--pst-color-text-muted, #595959);
  --bs-stance: #1f6fb4; --bs-swing: #c8322b; --bs-u0: #1f6fb4; --bs-u1: #b35900; --bs-u2: #2a8a3a; --bs-u3: #b2248f;
  color: var(--bs-fg); background-color: var(--pst-color-background, #fff); margin: 0.5em 0 1em; padding: 0.3em; }
.output:has(> #biped-slider-KEY), .output:has(> div > #biped-slider-KEY) { background: transparent; color: inherit; }
html[data-theme="dark"] #biped-slider-KEY { --bs-stance: #6fb3f0; --bs-swing: #ff8a80; --bs-u0: #6fb3f0;
  --bs-u1: #ffb366; --bs-u2: #7fd68b; --bs-u3: #f29ae0; }
#biped-slider-KEY .bs-controls label { display: inline-block; margin-right: 1.5em; white-space: nowrap; }
#biped-slider-KEY .bs-controls input { vertical-align: middle; width: 11em; max-width: 60vw; }
#biped-slider-KEY .bs-readout { display: block; font-family: monospace; font-size: 0.9em; margin: 0.3em 0; color: var(--bs-fg); }
#biped-slider-KEY .bs-box { overflow-x: auto; }
#biped-slider-KEY svg { width: 100%; min-width: 600px; height: auto; font-size: 14px; fill: var(--bs-fg); }
#biped-slider-KEY svg text { fill: var(--bs-fg); stroke: none; }
#biped-slider-KEY svg .ax { stroke: var(--bs-muted); fill: none; }
#biped-slider-KEY svg .st { stroke: var(--bs-stance); } #biped-slider-KEY svg .sw { stroke: var(--bs-swing); }
#biped-slider-KEY svg .tr { stroke: var(--bs-fg); }
#biped-slider-KEY svg .pose polyline, #biped-slider-KEY svg .u polyline { fill: none; stroke-width: 3;
  stroke-linecap: round; stroke-linejoin: round; }
#biped-slider-KEY svg .u polyline { stroke-width: 2; }
#biped-slider-KEY svg .here { fill: none; stroke: var(--bs-fg); stroke-width: 3; }"""


def _check_map(key: str, ratios: Any, speeds: Any, drawings: Any, readouts: Any, shades: Any,
               initial: tuple[int, int]) -> tuple[Any, Any]:
    """Validated grid of :func:`map_slider_html` (ValueError naming the value)."""
    import numpy as np

    _check_key(key)
    r, v = np.asarray(ratios, dtype=float), np.asarray(speeds, dtype=float)
    if r.ndim != 1 or v.ndim != 1 or r.size < 2 or v.size < 2:
        raise ValueError(f"a two-axis slider needs >= 2 ratios and >= 2 speeds, got shapes {r.shape}, {v.shape}")
    for name, grid in (("drawings", drawings), ("readouts", readouts), ("shades", shades)):
        if len(grid) != v.size or any(len(row) != r.size for row in grid):
            raise ValueError(f"{name} must have shape (speeds, ratios) = ({v.size}, {r.size})")
    j, i = initial
    if not (0 <= j < v.size and 0 <= i < r.size):
        raise ValueError(f"initial (speed, ratio) index {initial!r} is outside the grid ({v.size}, {r.size})")
    return r, v


def map_slider_html(
    key: str,
    ratios: Sequence[float],
    speeds: Sequence[float],
    drawings: Sequence[Sequence[dict[str, Any] | None]],
    readouts: Sequence[Sequence[str]],
    shades: Sequence[Sequence[str | None]],
    *,
    joints: Sequence[str],
    torque_limit: float,
    time_limit: float,
    initial: tuple[int, int] = (0, 0),
    description: str = "",
    map_caption: Sequence[str] = ("the grid",),
) -> str:
    """Self-contained HTML for a two-axis static slider (ratio x speed) drawn as SVG in the browser.

    Two range inputs (``data-biped-axis="ratio"`` and ``"speed"``, both
    ``data-biped-slider="KEY"``) pick a grid point; a script redraws the
    SVG (``data-biped-output="KEY"``: the strobe picture of the step, the
    joint torques and a map of the grid with the point marked) and the
    readout from compact JSON (:func:`gait_drawing`).  Lines and text take
    their colours from CSS (the theme's text colour, and light and dark
    palettes), so the slider reads in both colour modes; only the map's
    cells carry their own colours.

    Parameters
    ----------
    key : str
        Unique name on the page (see :func:`static_slider_html`).
    ratios : sequence of float, length n
        Tibia/femur ratios of the grid, increasing.
    speeds : sequence of float, length m
        Walking speeds [m/s], increasing.
    drawings : nested sequence, shape (m, n)
        :func:`gait_drawing` of each point, ``None`` where nothing converged.
    readouts : nested sequence of str, shape (m, n)
        Text for each point (cost, verdict...).
    shades : nested sequence of str or None, shape (m, n)
        CSS colour of each map cell (e.g. the relative cost), ``None``: empty.
    joints : sequence of str
        Legend names of the torque curves (one per list of ``u``).
    torque_limit : float
        Symmetric torque axis [N m].
    time_limit : float
        Time axis [s].
    initial : (int, int)
        Starting (speed index, ratio index).
    description : str
        Accessible description of the picture (``aria-label``).
    map_caption : sequence of str
        Lines above the map of the grid (what the shades mean; at most 3).

    Returns
    -------
    str
        HTML with one ``<style>``, one JSON and one script element; no external resource.
    """
    r, v = _check_map(key, ratios, speeds, drawings, readouts, shades, initial)
    k = html.escape(key)
    data = {"r": [round(float(x), 4) for x in r], "v": [round(float(x), 4) for x in v], "g": drawings,
            "txt": [[str(t) for t in row] for row in readouts], "shade": shades, "joints": [html.escape(str(n)) for n in joints],
            "U": float(torque_limit), "T": float(time_limit),
            "cap": [html.escape(str(c)) for c in map_caption][:3]}
    j0, i0 = initial
    inputs = "".join(
        f'<label>{label} <input type="range" data-biped-slider="{k}" data-biped-axis="{axis}" min="0" '
        f'max="{n - 1}" step="1" value="{val}" aria-label="{label}"></label>'
        for label, axis, n, val in (("l_t / l_f", "ratio", r.size, i0), ("speed", "speed", v.size, j0)))
    return f"""<div class="biped-static-slider biped-map-slider" id="biped-slider-{k}">
<style>{_MAP_STYLE.replace("KEY", k)}</style>
<div class="bs-controls">{inputs}</div>
<span class="bs-readout" data-biped-output="{k}">{html.escape(str(readouts[j0][i0]))}</span>
<div class="bs-box"><svg data-biped-output="{k}" viewBox="0 0 960 350" role="img" aria-label="{html.escape(description or key)}"></svg></div>
<script type="application/json" id="biped-slider-data-{k}">{_script_safe(json.dumps(data, separators=(",", ":")))}</script>
<script>{_MAP_SCRIPT.replace("KEY", k)}</script>
</div>"""


# Draws the three panels of map_slider_html into its SVG; ES5, no library.
_MAP_SCRIPT = """(function () {
  var root = document.getElementById("biped-slider-KEY");
  var D = JSON.parse(document.getElementById("biped-slider-data-KEY").textContent);
  var inR = root.querySelector('input[data-biped-axis="ratio"]');
  var inV = root.querySelector('input[data-biped-axis="speed"]');
  var svg = root.querySelector("svg[data-biped-output]");
  var readout = root.querySelector("span[data-biped-output]");
  var nr = D.r.length, nv = D.v.length;
  function f(x, d) { return (+x).toFixed(d); }
  function line(pts, cls, extra) {
    return '<polyline class="' + cls + '" points="' + pts.join(" ") + '"' + (extra || "") + '/>';
  }
  function text(x, y, s, extra) { return '<text x="' + f(x, 1) + '" y="' + f(y, 1) + '"' + (extra || "") + '>' + s + '</text>'; }
  // walker panel: x in [-0.75, 0.75] m, y in [-0.05, 1.55] m
  var S = 190, X0 = 10, Y0 = 320;
  function wx(mm) { return f(X0 + (mm / 1000 + 0.75) * S, 1); }
  function wy(mm) { return f(Y0 - (mm / 1000 + 0.05) * S, 1); }
  function walker(g) {
    var out = [line([wx(-750) + "," + wy(0), wx(750) + "," + wy(0)], "ax")];
    var foot = [];
    for (var k = 0; k < g.foot.length; k += 2) foot.push(wx(g.foot[k]) + "," + wy(g.foot[k + 1]));
    out.push(line(foot, "sw", ' fill="none" stroke-width="1.5" stroke-dasharray="2 4"'));
    for (var p = 0; p < g.poses.length; p++) {
      var q = g.poses[p], P = [];
      for (var m = 0; m < 6; m++) P.push(wx(q[2 * m]) + "," + wy(q[2 * m + 1]));
      var op = f(0.25 + 0.75 * p / (g.poses.length - 1), 2);
      out.push('<g class="pose" opacity="' + op + '">' + line(P.slice(0, 3), "st") + line([P[2], P[3]], "tr") +
               line([P[2], P[4], P[5]], "sw") + '</g>');
    }
    out.push(text(X0 + 8, 24, "the step, t = 0 (faint) to T"));
    out.push(line([wx(200) + "," + wy(-30), wx(700) + "," + wy(-30)], "ax", ' stroke-width="2"'));
    out.push(text(+wx(450), +wy(-30) + 16, "0.5 m", ' text-anchor="middle" font-size="12"'));
    return out.join("");
  }
  // torque panel
  var TX0 = 380, TX1 = 650, TY0 = 30, TY1 = 290;
  function tx(t) { return f(TX0 + (TX1 - TX0) * t / D.T, 1); }
  function ty(u) { return f((TY0 + TY1) / 2 - (TY1 - TY0) / 2 * u / D.U, 1); }
  function torques(g) {
    var out = ['<rect class="ax" x="' + TX0 + '" y="' + TY0 + '" width="' + (TX1 - TX0) + '" height="' + (TY1 - TY0) + '"/>',
               line([TX0 + "," + ty(0), TX1 + "," + ty(0)], "ax")];
    var ticks = [-D.U, -D.U / 2, 0, D.U / 2, D.U];
    for (var a = 0; a < ticks.length; a++) out.push(text(TX0 - 6, +ty(ticks[a]) + 5, f(ticks[a], 0), ' text-anchor="end"'));
    for (var b = 0; b <= D.T + 1e-9; b += 0.2) out.push(text(+tx(b), TY1 + 20, f(b, 1), ' text-anchor="middle"'));
    out.push(text((TX0 + TX1) / 2, TY1 + 40, "t [s]", ' text-anchor="middle"'));
    out.push(text(TX0 - 48, (TY0 + TY1) / 2, "torque [N m]",
                  ' text-anchor="middle" transform="rotate(-90 ' + (TX0 - 48) + ' ' + (TY0 + TY1) / 2 + ')"'));
    out.push(text(TX0, TY0 - 10, "joint torques"));
    for (var j = 0; j < g.u.length; j++) {
      var P = [], n = g.u[j].length;
      for (var s = 0; s < n; s++) P.push(tx(g.T * s / (n - 1)) + "," + ty(g.u[j][s] / 10));
      out.push('<g class="u">' + line(P, "", ' style="stroke: var(--bs-u' + (j % 4) + ')"') + '</g>');
      out.push('<g class="u">' + line([(TX1 + 12) + "," + (TY0 + 12 + 22 * j), (TX1 + 32) + "," + (TY0 + 12 + 22 * j)], "",
               ' style="stroke: var(--bs-u' + (j % 4) + ')"') + '</g>' + text(TX1 + 38, TY0 + 17 + 22 * j, D.joints[j], ' font-size="12"'));
    }
    return out.join("");
  }
  // map panel: ratio across, speed up
  var MX0 = 700, MX1 = 940, MY0 = 175, MY1 = 295;
  function grid(j0, i0) {
    var w = (MX1 - MX0) / nr, h = (MY1 - MY0) / nv, out = [];
    for (var c = 0; c < D.cap.length; c++) out.push(text(MX0, MY0 - 10 - 18 * (D.cap.length - 1 - c), D.cap[c], c ? ' font-size="12"' : ""));
    for (var j = 0; j < nv; j++) for (var i = 0; i < nr; i++) {
      var c = D.shade[j][i];
      out.push('<rect x="' + f(MX0 + i * w, 1) + '" y="' + f(MY1 - (j + 1) * h, 1) + '" width="' + f(w, 1) + '" height="' +
               f(h, 1) + '" style="fill:' + (c || "none") + '"/>');
    }
    out.push('<rect class="here" x="' + f(MX0 + i0 * w, 1) + '" y="' + f(MY1 - (j0 + 1) * h, 1) + '" width="' + f(w, 1) +
             '" height="' + f(h, 1) + '"/>');
    out.push(text(MX0, MY1 + 20, f(D.r[0], 1)) + text(MX1, MY1 + 20, f(D.r[nr - 1], 1), ' text-anchor="end"'));
    out.push(text((MX0 + MX1) / 2, MY1 + 40, "l_t / l_f", ' text-anchor="middle"'));
    out.push(text(MX0 - 6, MY1 - 2, f(D.v[0], 2), ' text-anchor="end" font-size="12"'));
    out.push(text(MX0 - 6, MY0 + 12, f(D.v[nv - 1], 2), ' text-anchor="end" font-size="12"'));
    out.push(text(MX0 - 6, (MY0 + MY1) / 2 + 5, "v", ' text-anchor="end" font-style="italic"'));
    return out.join("");
  }
  function show() {
    var i = Math.max(0, Math.min(nr - 1, parseInt(inR.value, 10) || 0));
    var j = Math.max(0, Math.min(nv - 1, parseInt(inV.value, 10) || 0));
    var g = D.g[j][i];
    var body = g ? walker(g) + torques(g) : text(40, 160, "no converged solution at this point");
    svg.innerHTML = body + grid(j, i);
    readout.textContent = D.txt[j][i];
  }
  inR.addEventListener("input", show); inR.addEventListener("change", show);
  inV.addEventListener("input", show); inV.addEventListener("change", show);
  show();
})();"""
