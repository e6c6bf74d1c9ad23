"""All drawing: the walker, gaits, torques, filmstrips, animations, GIFs and slider images.

The free (swing) leg is always red, so a leg swap at heel strike is visible.
Animations of a :class:`biped.simulate.Walk` are resampled to at most
``max_frames`` frames and every frame updates the same line artists, so that
saving a GIF of two steps takes seconds.
"""

from __future__ import annotations

import base64
import io
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from .dynamics import Model

if TYPE_CHECKING:
    from .gait import Gait
    from .simulate import Walk

__all__ = [
    "draw_walker", "plot_snapshots", "animate_walk", "animate_states", "save_gif", "frame_indices",
    "plot_sequence", "plot_torques", "save_gait_gif", "draw_gait", "draw_torques", "gait_frames",
    "figure_to_data_uri", "palette_png", "GaitFigure",
]

STANCE_COLOR = "tab:blue"
SWING_COLOR = "tab:red"
TRUNK_COLOR = "0.25"


def draw_walker(
    ax: Any,
    model: Model,
    q: Any,
    *,
    origin: float = 0.0,
    show_coms: bool = True,
    ground: bool = True,
    alpha: float = 1.0,
    labels: bool = False,
) -> list[Any]:
    """Draw one configuration as a stick figure; the free (swing) leg is red.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    model : Model
    q : array_like, shape (5,)
        Joint angles [rad].
    origin : float
        World x-position of the stance foot [m].
    show_coms : bool
        Mark the centres of mass with circles.
    ground : bool
        Draw the ground line.
    alpha : float
        Opacity.
    labels : bool
        Annotate the joints.

    Returns
    -------
    list of matplotlib artists
    """
    pts = {k: v + np.array([origin, 0.0]) for k, v in model.points(q).items()}
    artists: list[Any] = []

    def segment(a: str, b: str, color: str, lw: float = 3.0) -> None:
        xy = np.array([pts[a], pts[b]])
        artists.extend(ax.plot(xy[:, 0], xy[:, 1], "-", color=color, lw=lw, alpha=alpha, solid_capstyle="round"))

    segment("stance_foot", "stance_knee", STANCE_COLOR)
    segment("stance_knee", "hip", STANCE_COLOR)
    segment("hip", "trunk_top", TRUNK_COLOR, 4.0)
    segment("hip", "swing_knee", SWING_COLOR)
    segment("swing_knee", "swing_foot", SWING_COLOR)
    joints = np.array([pts[k] for k in ("stance_knee", "hip", "swing_knee")])
    artists.extend(ax.plot(joints[:, 0], joints[:, 1], "o", color="k", ms=4, alpha=alpha))
    artists.extend(ax.plot(*pts["swing_foot"], "o", color=SWING_COLOR, ms=6, alpha=alpha))
    artists.extend(ax.plot(*pts["stance_foot"], "^", color=STANCE_COLOR, ms=8, alpha=alpha))
    if show_coms:
        G = model.coms(q) + np.array([origin, 0.0])
        artists.extend(ax.plot(G[:, 0], G[:, 1], "o", mfc="white", mec="k", ms=6, alpha=alpha))
    if labels:
        for name, xy in pts.items():
            artists.append(ax.annotate(name.replace("_", " "), xy, xytext=(6, 0), textcoords="offset points", fontsize=8))
    if ground:
        artists.append(ax.axhline(0.0, color="0.5", lw=1))
    ax.set_aspect("equal")
    return artists


def _limits(model: Model, walk: "Walk", margin: float = 0.15) -> tuple[tuple[float, float], tuple[float, float]]:
    return _limits_of(model, walk.x[:, :5], walk.foot_x, margin)


def plot_snapshots(
    model: Model,
    walk: "Walk",
    times: Sequence[float],
    *,
    titles: Sequence[str] | None = None,
    axes: Any = None,
) -> Any:
    """The seed's Fig. 6: the walker at chosen times, one panel each, in one world frame.

    Parameters
    ----------
    model : Model
    walk : Walk
    times : sequence of float
        Times [s]; at an impact time the pre-impact sample (the contact
        instant) is drawn.
    titles : sequence of str, optional
    axes : sequence of matplotlib Axes, optional
        One per time; a new figure when omitted.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    if axes is None:
        fig, axes = plt.subplots(1, len(times), figsize=(3.2 * len(times), 3.6), sharey=True)
        axes = np.atleast_1d(axes)
    else:
        fig = axes[0].figure
    xlim, ylim = _limits(model, walk)
    for i, (ax, time) in enumerate(zip(axes, times)):
        k = walk.at(time, before_impact=True)
        draw_walker(ax, model, walk.x[k, :5], origin=float(walk.foot_x[k]))
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_title(titles[i] if titles is not None else f"t = {walk.t[k]:.3f} s")
        ax.set_xlabel("x [m]")
    axes[0].set_ylabel("y [m]")
    return fig


def frame_indices(walk: "Walk", max_frames: int = 60) -> np.ndarray:
    """Sample indices of at most ``max_frames`` frames evenly spaced in time, always with the last sample."""
    if int(max_frames) != max_frames or max_frames < 2:
        raise ValueError(f"max_frames must be an integer >= 2, got {max_frames!r}")
    times = np.linspace(walk.t[0], walk.t[-1], int(max_frames))
    idx = np.array([walk.at(t) for t in times])
    idx[-1] = len(walk.t) - 1
    return np.unique(idx)


def _limits_of(model: Model, q: np.ndarray, origins: np.ndarray, margin: float = 0.15) -> tuple[tuple[float, float], tuple[float, float]]:
    P = np.stack([v for v in model.points(q).values()], axis=1)  # (M, 6, 2)
    xs = P[:, :, 0] + origins[:, None]
    ys = P[:, :, 1]
    return (float(xs.min()) - margin, float(xs.max()) + margin), (min(float(ys.min()), 0.0) - margin / 2, float(ys.max()) + margin)


def animate_states(
    model: Model, q: Any, origins: Any = 0.0, *, times: Any = None, labels: Sequence[str] | None = None,
    limits: tuple[tuple[float, float], tuple[float, float]] | None = None, fps: int = 20,
    figsize: tuple[float, float] | None = None, dpi: int = 80,
) -> Any:
    """Animation of any sequence of configurations: the stick figure, the free foot red.

    The building block of :func:`animate_walk`; use it for anything that has
    joint angles over time, e.g. an optimised gait (``q = gait.x[:, :5]``).

    Parameters
    ----------
    model : Model
    q : array_like, shape (F, 5)
        Joint angles of the ``F`` frames [rad] (stance foot at its origin).
    origins : float or array_like, shape (F,)
        World x-position of the stance foot in each frame [m].
    times : array_like, shape (F,), optional
        Shown as ``t = ... s`` in each frame (unless ``labels`` is given).
    labels : sequence of str, optional
        Text shown in each frame.
    limits : ((xmin, xmax), (ymin, ymax)), optional
        Axis limits [m]; by default those of the frames, with a margin.
    fps : int
        Frames per second of playback.
    figsize : (float, float), optional
        Figure size [in]; by default 4 in high and as wide as the motion needs.
    dpi : int

    Returns
    -------
    matplotlib.animation.FuncAnimation
        Use ``.to_jshtml()`` for an HTML/JS player, or :func:`save_gif`.

    Raises
    ------
    ValueError
        For ``q`` not of shape (F, 5) with F >= 1, or ``origins``, ``times``
        or ``labels`` of another length, or non-finite values.
    """
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation

    q, origins, labels = _frames_checked(q, origins, times, labels)
    fig, ax = _animation_axes(model, q, origins, limits, figsize, dpi)
    stance = ax.plot([], [], "-o", color=STANCE_COLOR, lw=3, ms=4)[0]
    trunk = ax.plot([], [], "-", color=TRUNK_COLOR, lw=4)[0]
    swing = ax.plot([], [], "-o", color=SWING_COLOR, lw=3, ms=4)[0]
    free_foot = ax.plot([], [], "o", color=SWING_COLOR, ms=7)[0]
    label = ax.text(0.02, 0.95, "", transform=ax.transAxes, va="top")
    P = model.points(q)
    plt.close(fig)  # the animation keeps the figure; do not show a static copy

    def update(i: int) -> list[Any]:
        ox = origins[i]

        def xy(*names: str) -> tuple[np.ndarray, np.ndarray]:
            pts = np.array([P[n][i] for n in names])
            return pts[:, 0] + ox, pts[:, 1]

        stance.set_data(*xy("stance_foot", "stance_knee", "hip"))
        trunk.set_data(*xy("hip", "trunk_top"))
        swing.set_data(*xy("hip", "swing_knee", "swing_foot"))
        free_foot.set_data(*xy("swing_foot"))
        label.set_text(labels[i])
        return [stance, trunk, swing, free_foot, label]

    return FuncAnimation(fig, update, frames=len(q), interval=1000.0 / fps, blit=False)


def _frames_checked(q: Any, origins: Any, times: Any, labels: Sequence[str] | None
                    ) -> tuple[np.ndarray, np.ndarray, Sequence[str]]:
    """The frames of :func:`animate_states`, validated: ``q`` (F, 5), ``origins`` (F,), ``labels`` (F)."""
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != 5 or len(q) < 1 or not np.all(np.isfinite(q)):
        raise ValueError(f"q must be a finite array of shape (F, 5), got shape {q.shape}")
    n = len(q)
    origins = np.broadcast_to(np.asarray(origins, dtype=float), (n,)) if np.ndim(origins) == 0 else np.asarray(origins, dtype=float)
    if origins.shape != (n,) or not np.all(np.isfinite(origins)):
        raise ValueError(f"origins must be a finite scalar or shape ({n},), got shape {origins.shape}")
    if labels is None:
        if times is not None:
            times = np.asarray(times, dtype=float)
            if times.shape != (n,):
                raise ValueError(f"times must have shape ({n},), got {times.shape}")
            labels = [f"t = {t:.2f} s" for t in times]
        else:
            labels = [""] * n
    if len(labels) != n:
        raise ValueError(f"labels must have {n} entries, got {len(labels)}")
    return q, origins, labels


def _animation_axes(model: Model, q: np.ndarray, origins: np.ndarray,
                    limits: tuple[tuple[float, float], tuple[float, float]] | None,
                    figsize: tuple[float, float] | None, dpi: int) -> tuple[Any, Any]:
    """Figure and axes of an animation: equal aspect, the ground line, axes in metres.

    By default the limits are those of the frames with a margin, and the
    figure is 4 in high and as wide as the motion needs.
    """
    import matplotlib.pyplot as plt

    xlim, ylim = _limits_of(model, q, origins) if limits is None else limits
    if figsize is None:
        height = 4.0
        figsize = (max(3.5, height * (xlim[1] - xlim[0]) / (ylim[1] - ylim[0]) + 1.0), height)
    fig, ax = plt.subplots(figsize=figsize, dpi=dpi)
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_aspect("equal")
    ax.axhline(0.0, color="0.5", lw=1)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    fig.tight_layout()
    return fig, ax


def animate_walk(
    model: Model,
    walk: "Walk",
    *,
    max_frames: int = 60,
    fps: int = 20,
    figsize: tuple[float, float] | None = None,
    dpi: int = 80,
) -> Any:
    """Animation of a walk: the stick figure (free foot red) and the time.

    Parameters
    ----------
    model : Model
    walk : Walk
    max_frames : int
        At most this many frames (evenly spaced in time).
    fps : int
        Frames per second of playback.
    figsize : (float, float), optional
        Figure size [in]; by default 4 in high and as wide as the walk needs.
    dpi : int

    Returns
    -------
    matplotlib.animation.FuncAnimation
        Use ``.to_jshtml()`` for an HTML/JS player, or :func:`save_gif`.
    """
    idx = frame_indices(walk, max_frames)
    labels = [f"t = {walk.t[k]:.2f} s   step {walk.step[k]}" for k in idx]
    return animate_states(
        model,
        walk.x[idx, :5],
        walk.foot_x[idx],
        labels=labels,
        limits=_limits(model, walk),  # the whole walk, not only the frames shown
        fps=fps,
        figsize=figsize,
        dpi=dpi,
    )


def save_gif(animation: Any, path: str | Path, fps: int = 20) -> Path:
    """Write an animation as a GIF with Pillow; returns the path."""
    from matplotlib.animation import PillowWriter

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    animation.save(str(path), writer=PillowWriter(fps=fps))
    return path


# ------------------------------------------------------------------- gaits
def plot_sequence(ax: Any, gait: Gait, frames: int = 7, spacing: float | None = None) -> None:
    """Stick figures of the step at ``frames`` evenly spaced nodes, drawn side by side.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    gait : Gait
    frames : int
        Number of figures (>= 2).
    spacing : float, optional
        Horizontal offset between figures [m]; by default each figure is
        drawn where it is (stance foot at the origin), faded from early to late.
    """
    if frames < 2:
        raise ValueError(f"frames must be >= 2, got {frames!r}")
    model = gait.model()
    idx = np.unique(np.linspace(0, gait.nodes, frames).round().astype(int))
    for j, k in enumerate(idx):
        origin = 0.0 if spacing is None else j * spacing
        alpha = 1.0 if spacing is not None else 0.25 + 0.75 * j / (len(idx) - 1)
        draw_walker(ax, model, gait.x[k, :5], origin=origin, show_coms=False, alpha=alpha)
    foot = np.array(model.points(gait.x[:, :5])["swing_foot"])
    if spacing is None:
        ax.plot(foot[:, 0], foot[:, 1], ":", color="tab:red", lw=1)


def plot_torques(ax: Any, gait: Gait, samples: int = 201, *, ylim: float | None = None) -> None:
    """The joint torques of the step against time, interpolated as the transcription assumed.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    gait : Gait
    samples : int
        Time samples of the curves.
    ylim : float, optional
        Symmetric y-limit [N m] (keeps several pictures comparable); by
        default matplotlib's autoscaling.
    """
    from .kinematics import JOINTS

    t = np.linspace(gait.t[0], gait.t[-1], samples)
    u = gait.control(t)
    for j, i in enumerate(gait.actuated):
        ax.plot(t, u[:, j], label=JOINTS[i].replace("_", " "))
    ax.set_xlabel("t [s]")
    ax.set_ylabel("torque [N m]")
    if ylim is not None:
        ax.set_ylim(-ylim, ylim)
    ax.legend(fontsize=8)


def save_gait_gif(gait: Gait, path: str | Path, fps: int = 20, frames: int = 40) -> Path:
    """Write an animation of the step as a GIF (Pillow).

    Parameters
    ----------
    gait : Gait
    path : str or Path
        Output file, ending in ``.gif``.
    fps, frames : int
        Playback rate and number of frames.

    Returns
    -------
    Path

    Raises
    ------
    GaitFileError
        If ``path`` does not end in ``.gif`` or cannot be written (checked before drawing).
    """
    from .files import atomic_path, check_output

    path = check_output(path, (".gif",), "the animation (--gif)")
    times = np.linspace(gait.t[0], gait.t[-1], frames)
    states = np.column_stack([np.interp(times, gait.t, gait.x[:, i]) for i in range(5)])
    anim = animate_states(gait.model(), states, 0.0, times=times, fps=fps)
    with atomic_path(path) as tmp:  # an interrupted write leaves no half GIF
        save_gif(anim, tmp, fps=fps)
    return path


# --------------------------------------------------------- slider pictures
def figure_to_data_uri(fig: Any, *, dpi: float = 72) -> str:
    """A matplotlib figure as a ``data:image/png;base64,...`` URI.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    dpi : float
        Resolution of the PNG; small values keep the page light.

    Returns
    -------
    str
    """
    buf = io.BytesIO()
    # Fixed metadata: the same figure gives the same bytes (deterministic notebook output).
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def palette_png(fig: Any, *, dpi: float | None = None, colors: int = 256) -> bytes:
    """A matplotlib figure as an 8-bit palette PNG: about a third of the bytes of the RGBA one.

    Line plots and colour maps need far fewer than 256 colours, so the
    picture looks the same (median-cut palette, no dithering) while the page
    that shows it gets lighter.  Register it for a notebook's inline figures
    with ``get_ipython().display_formatter.formatters["image/png"].for_type(Figure, palette_png)``.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    dpi : float, optional
        Resolution (default: the figure's, as the inline backend uses).
    colors : int
        Palette size, 2..256.

    Returns
    -------
    bytes
        The PNG (tight bounding box, as the inline backend draws it; no
        timestamp, so the same figure gives the same bytes).
    """
    from PIL import Image

    if not 2 <= int(colors) <= 256:
        raise ValueError(f"colors must be in 2..256, got {colors!r}")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=fig.dpi if dpi is None else dpi, bbox_inches="tight",
                facecolor=fig.get_facecolor(), edgecolor=fig.get_edgecolor(), metadata={"Software": None})
    image = Image.open(io.BytesIO(buf.getvalue())).convert("RGB")
    out = io.BytesIO()
    image.quantize(colors=int(colors), method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE).save(
        out, format="png", optimize=True)
    return out.getvalue()


def draw_gait(ax: Any, gait: Any, *, snapshots: int = 6, title: str | None = None) -> None:
    """Strobe picture of one step (:func:`plot_sequence`) on fixed axes.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    gait : biped.gait.Gait
    snapshots : int
        Number of poses, from the first to the last node (>= 2).
    title : str, optional
    """
    if snapshots < 2:
        raise ValueError(f"snapshots must be >= 2, got {snapshots!r}")
    plot_sequence(ax, gait, frames=snapshots)
    # Fixed limits so that the frames of a slider line up.
    ax.set_xlim(-0.75, 0.75)
    ax.set_ylim(-0.05, 1.55)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if title:
        ax.set_title(title)


def draw_torques(ax: Any, gait: Any, *, ylim: float | None = None, title: str | None = None) -> None:
    """Joint torques of a gait against time (:func:`plot_torques`) with a zero line.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    gait : biped.gait.Gait
    ylim : float, optional
        Symmetric y-limit [N m] (keeps several pictures comparable).
    title : str, optional
    """
    ax.axhline(0.0, color="0.6", lw=0.8)
    plot_torques(ax, gait, ylim=ylim)
    if title:
        ax.set_title(title)


def gait_frames(gaits: Sequence[Any], titles: Sequence[str], *, torque_ylim: float | None = None,
                dpi: float = 60) -> list[list[str]]:
    """Two small PNG data URIs per gait (strobe picture, torques), for :func:`static_slider_html`.

    Parameters
    ----------
    gaits : sequence of biped.gait.Gait
    titles : sequence of str
        Title of each gait's pictures.
    torque_ylim : float, optional
        Common torque axis limit [N m]; default: the largest torque of all gaits.
    dpi : float

    Returns
    -------
    list of [gait_uri, torque_uri]
    """
    import matplotlib.pyplot as plt

    if torque_ylim is None:
        from .widgets import max_torque

        torque_ylim = 1.1 * max(max_torque(g) for g in gaits)
    out = []
    for gait, title in zip(gaits, titles):
        fig1, ax1 = plt.subplots(figsize=(3.6, 3.4))
        draw_gait(ax1, gait, title=title)
        fig1.tight_layout()
        fig2, ax2 = plt.subplots(figsize=(4.4, 3.4))
        draw_torques(ax2, gait, ylim=torque_ylim, title=title)
        fig2.tight_layout()
        out.append([figure_to_data_uri(fig1, dpi=dpi), figure_to_data_uri(fig2, dpi=dpi)])
        plt.close(fig1)
        plt.close(fig2)
    return out


# ------------------------------------------------------ live slider picture
class GaitFigure:
    """One persistent picture of a gait (strobe of the step, joint torques), redrawn by moving its artists.

    The live slider (:class:`biped.widgets.LiveCodesign`) shows a new gait on
    every move.  Building a figure each time costs about 100 ms; here the
    axes, ticks, labels and legend are rendered once (Agg, no pyplot) and
    kept as a background, and :meth:`update` only sets the data of the
    poses, the swing foot's path, the torque curves and the title and draws
    those artists over the background (blitting); :meth:`png` encodes the
    pixels (a few milliseconds).

    Parameters
    ----------
    joints : sequence of str
        Legend names of the torque curves, one per actuated joint.
    torque_limit : float
        Symmetric torque axis [N m].
    time_limit : float
        Time axis [s] (the longest step the picture will show; a longer one
        widens it and re-renders the background).
    snapshots : int
        Poses of the strobe picture, from the first to the last node (>= 2).
    figsize : (float, float)
        Figure size [in].
    dpi : float
        Resolution [pixels per inch].

    Examples
    --------
    >>> fig = GaitFigure(["knee", "hip"], torque_limit=50.0, time_limit=0.8)
    >>> fig.png()[:8] == b"\\x89PNG\\r\\n\\x1a\\n"
    True
    """

    def __init__(self, joints: Sequence[str], *, torque_limit: float, time_limit: float, snapshots: int = 6,
                 figsize: tuple[float, float] = (9.0, 3.4), dpi: float = 72) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        if snapshots < 2:
            raise ValueError(f"snapshots must be >= 2, got {snapshots!r}")
        for name, value in (("torque_limit", torque_limit), ("time_limit", time_limit)):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        self.fig = Figure(figsize=figsize, dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        self.ax_gait, self.ax_u = self.fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.3]})
        ax = self.ax_gait
        ax.set_xlim(-0.75, 0.75)  # the limits of draw_gait, so the pictures line up with the static slider's
        ax.set_ylim(-0.05, 1.55)
        ax.set_aspect("equal")
        ax.axhline(0.0, color="0.5", lw=1)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        from matplotlib.collections import LineCollection
        from matplotlib.colors import to_rgba

        alphas = 0.25 + 0.75 * np.arange(snapshots) / (snapshots - 1)

        def line(axes: Any, *args: Any, **kw: Any) -> Any:
            return axes.plot([], [], *args, animated=True, **kw)[0]

        def poses(color: str, lw: float) -> Any:  # one polyline per pose, faded from early to late
            return ax.add_collection(LineCollection([], colors=[to_rgba(color, a) for a in alphas], linewidths=lw,
                                                    capstyle="round", joinstyle="round", animated=True))

        self.snapshots = int(snapshots)
        self._stance, self._trunk, self._swing = poses(STANCE_COLOR, 3), poses(TRUNK_COLOR, 4), poses(SWING_COLOR, 3)
        self._foot = line(ax, ":", color=SWING_COLOR, lw=1)
        self.ax_u.axhline(0.0, color="0.6", lw=0.8)
        self.ax_u.set_ylim(-torque_limit, torque_limit)
        self.ax_u.set_xlim(0.0, time_limit)
        self.ax_u.set_xlabel("t [s]")
        self.ax_u.set_ylabel("torque [N m]")
        self._torques = [line(self.ax_u, "-", label=str(n).replace("_", " ")) for n in joints]
        self.ax_u.legend(fontsize=8, loc="upper right")
        self._title = self.fig.text(0.02, 0.97, "", va="top", fontsize=10, animated=True)
        self.fig.tight_layout(rect=(0, 0, 1, 0.93))
        self._background: Any = None
        self.time_limit = float(time_limit)

    @property
    def artists(self) -> list[Any]:
        """The artists :meth:`update` moves (poses, foot path, torque curves, title)."""
        return [self._stance, self._trunk, self._swing, self._foot, *self._torques, self._title]

    def update(self, gait: "Gait", title: str = "", samples: int = 201) -> None:
        """Show ``gait``: set the artists' data and draw them over the kept background.

        Parameters
        ----------
        gait : biped.gait.Gait
            Its number of inputs must be the number of ``joints``.
        title : str
        samples : int
            Time samples of the torque curves.
        """
        if gait.n_u != len(self._torques):
            raise ValueError(f"the figure has {len(self._torques)} torque curves, the gait {gait.n_u} inputs")
        P = gait.model().points(gait.x[:, :5])
        nodes = np.unique(np.linspace(0, gait.nodes, self.snapshots).round().astype(int))
        nodes = np.resize(nodes, self.snapshots)  # fewer nodes than poses: repeat the first ones
        for artist, names in ((self._stance, ("stance_foot", "stance_knee", "hip")), (self._trunk, ("hip", "trunk_top")),
                              (self._swing, ("hip", "swing_knee", "swing_foot"))):
            artist.set_segments(np.stack([P[n][nodes] for n in names], axis=1))  # (poses, points, 2)
        self._foot.set_data(P["swing_foot"][:, 0], P["swing_foot"][:, 1])
        t = np.linspace(gait.t[0], gait.t[-1], samples)
        u = gait.control(t)
        for j, artist in enumerate(self._torques):
            artist.set_data(t, u[:, j])
        self._title.set_text(title)
        if float(gait.t[-1]) > self.time_limit:  # a longer step than planned: widen the time axis
            self.time_limit = float(gait.t[-1])
            self.ax_u.set_xlim(0.0, self.time_limit)
            self._background = None
        self._blit()

    def _blit(self) -> None:
        if self._background is None:  # the static parts, rendered once (animated artists are skipped)
            self.canvas.draw()
            self._background = self.canvas.copy_from_bbox(self.fig.bbox)
        self.canvas.restore_region(self._background)
        for artist in self.artists:
            artist.axes.draw_artist(artist) if artist.axes is not None else self.fig.draw_artist(artist)

    def png(self, compress_level: int = 1) -> bytes:
        """The current picture as PNG bytes (fast zlib level by default)."""
        from PIL import Image

        if self._background is None:
            self._blit()
        buf = io.BytesIO()
        Image.fromarray(np.asarray(self.canvas.buffer_rgba())).save(buf, format="png", compress_level=compress_level)
        return buf.getvalue()
