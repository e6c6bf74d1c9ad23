"""Drawings and animations: the right number of panels and frames, the free foot red, a GIF on disk."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.colors import to_rgba  # noqa: E402

from biped.dynamics import Model  # noqa: E402
from biped.kinematics import relative_angles  # noqa: E402
from biped.plotting import (  # noqa: E402
    SWING_COLOR,
    animate_states,
    animate_walk,
    draw_walker,
    frame_indices,
    plot_snapshots,
    save_gif,
)
from biped.simulate import walk  # noqa: E402

MODEL = Model()
X0 = np.concatenate([relative_angles(np.array([0.2, 0.1, 0.0, -0.1, -0.3])), [-1.5, 0.0, 0.0, 0.0, 0.0]])


@pytest.fixture(scope="module")
def two_steps():
    return walk(MODEL, X0, n_steps=2)


def test_draw_walker_swing_leg_red() -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    draw_walker(ax, MODEL, X0[:5], origin=0.5)
    pts = MODEL.points(X0[:5])
    red = [ln for ln in ax.lines if to_rgba(ln.get_color()) == to_rgba(SWING_COLOR)]
    xs = np.concatenate([ln.get_xdata() for ln in red])
    assert np.isclose(xs, pts["swing_foot"][0] + 0.5).any()
    plt.close(fig)


def test_snapshots_one_panel_per_time(two_steps) -> None:
    import matplotlib.pyplot as plt

    t_e = two_steps.impact_times[0]
    fig = plot_snapshots(MODEL, two_steps, [0.0, t_e, t_e + 0.05])
    assert len(fig.axes) == 3
    # The contact panel shows the pre-impact state: its red foot is on the ground.
    red = [ln for ln in fig.axes[1].lines if to_rgba(ln.get_color()) == to_rgba(SWING_COLOR)]
    assert min(np.min(ln.get_ydata()) for ln in red) == pytest.approx(0.0, abs=1e-9)
    plt.close(fig)


def test_frames_are_limited_and_end_at_the_end(two_steps) -> None:
    idx = frame_indices(two_steps, 30)
    assert len(idx) <= 30 and idx[-1] == len(two_steps.t) - 1
    with pytest.raises(ValueError, match="max_frames must be an integer >= 2"):
        frame_indices(two_steps, 1)


def test_gif_written(two_steps, tmp_path) -> None:
    from PIL import Image

    anim = animate_walk(MODEL, two_steps, max_frames=12)
    path = save_gif(anim, tmp_path / "walk.gif", fps=10)
    with Image.open(path) as im:
        assert im.format == "GIF" and im.n_frames == len(frame_indices(two_steps, 12))
    assert "<script" in anim.to_jshtml()


def test_animate_states_draws_each_configuration_at_its_origin() -> None:
    # A plain sequence of configurations (e.g. an optimised gait): one frame each, free foot red at its place.
    q = np.array([X0[:5], X0[:5] * 0.5, X0[:5] * 0.0])
    origins = np.array([0.0, 0.1, 0.3])
    anim = animate_states(MODEL, q, origins, times=[0.0, 0.1, 0.2])
    assert len(list(anim.new_frame_seq())) == 3
    for i in range(3):
        artists = anim._func(i)
        free_foot = [a for a in artists if hasattr(a, "get_xdata") and a.get_marker() == "o" and a.get_linestyle() == "None"][0]
        assert to_rgba(free_foot.get_color()) == to_rgba(SWING_COLOR)
        np.testing.assert_allclose(free_foot.get_xdata(), [MODEL.points(q[i])["swing_foot"][0] + origins[i]])
    assert artists[-1].get_text() == "t = 0.20 s"
    anim._init_draw()  # mark the animation as drawn: no 'deleted without rendering' warning at teardown


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"q": np.zeros((3, 4))}, r"q must be a finite array of shape \(F, 5\)"),
        ({"q": np.full((3, 5), np.nan)}, r"q must be a finite array"),
        ({"origins": np.zeros(2)}, r"origins must be a finite scalar or shape \(3,\)"),
        ({"times": np.zeros(2)}, r"times must have shape \(3,\)"),
        ({"labels": ["a"]}, "labels must have 3 entries"),
    ],
)
def test_animate_states_bad_input(kwargs: dict, message: str) -> None:
    args = {"q": np.zeros((3, 5)), "origins": 0.0} | kwargs
    with pytest.raises(ValueError, match=message):
        animate_states(MODEL, args.pop("q"), args.pop("origins"), **args)


def test_every_drawing_lives_in_plotting_and_the_old_names_still_import():
    import biped.gait as gait
    import biped.plotting as plotting
    import biped.widgets as widgets

    for name in ("plot_sequence", "plot_torques", "save_gait_gif"):
        assert getattr(gait, name) is getattr(plotting, name)
    for name in ("draw_gait", "draw_torques", "gait_frames", "figure_to_data_uri"):
        assert getattr(widgets, name) is getattr(plotting, name)
    with pytest.raises(AttributeError):
        gait.no_such_drawing  # noqa: B018


def test_palette_png_is_smaller_and_looks_the_same():
    import io

    import matplotlib.pyplot as plt
    from PIL import Image

    from biped.plotting import palette_png

    fig, ax = plt.subplots(figsize=(4, 2), dpi=72)
    x = np.linspace(0, 1, 12)
    mesh = ax.pcolormesh(x, x[:6], np.add.outer(x[:5], x[:11]), cmap="viridis")
    fig.colorbar(mesh)
    ax.plot(x, x / 2, "w-")
    full = io.BytesIO()
    fig.savefig(full, format="png", dpi=72, bbox_inches="tight")
    small = palette_png(fig)
    assert small == palette_png(fig)  # deterministic
    a = np.asarray(Image.open(io.BytesIO(full.getvalue())).convert("RGB"), dtype=float)
    b = np.asarray(Image.open(io.BytesIO(small)).convert("RGB"), dtype=float)
    assert a.shape == b.shape and Image.open(io.BytesIO(small)).mode == "P"
    assert np.abs(a - b).mean() < 2.0  # of 255: the same picture
    assert len(small) < 0.6 * len(full.getvalue())
    with pytest.raises(ValueError, match="colors"):
        palette_png(fig, colors=1)
    plt.close(fig)
