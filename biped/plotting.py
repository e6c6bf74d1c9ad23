"""Drawing the walker: stick figures (and, later, sequences and animations)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .dynamics import Model

__all__ = ["draw_walker"]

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
