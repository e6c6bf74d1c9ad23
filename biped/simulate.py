"""Hybrid walking simulation: single-stance phases joined by heel strikes.

A step is integrated (:func:`biped.solver.simulate`) until the swing foot
reaches the ground moving downward; the rigid impact and leg swap
(:func:`biped.impact.heel_strike`) give the state of the next step, and so on.
The touch at the start of a step (the new swing foot leaves the ground at
height 0) is ignored: heel strike is looked for only after ``min_phase``
seconds.  The run stops cleanly, with the reason in :attr:`Walk.outcome`, when
the walker falls: the hip drops below ``hip_min``, or a knee, the hip or the
trunk top goes under the ground, or the new swing foot is under the ground
when the search for heel strike starts (it scuffed).

Examples
--------
>>> import numpy as np
>>> from biped.dynamics import Model
>>> from biped.kinematics import relative_angles
>>> model = Model()
>>> x0 = np.concatenate([relative_angles([0.2, 0.1, 0.0, -0.1, -0.3]), [-1.5, 0, 0, 0, 0]])
>>> run = walk(model, x0, n_steps=2)
>>> run.outcome, run.n_impacts, sorted(set(run.stance.tolist()))
('completed: 2 steps', 2, [0, 1])
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from .dynamics import Model
from .impact import heel_strike, impact_velocities
from .solver import simulate

__all__ = ["Walk", "walk", "PhaseEvent"]


@dataclass(frozen=True)
class Walk:
    """Result of :func:`walk`.

    At each heel strike the time appears twice: the last sample of a step is
    the pre-impact state, the first sample of the next one the post-impact
    state (relabelled).

    Attributes
    ----------
    t : ndarray, shape (M,)
        Time [s].
    x : ndarray, shape (M, 10)
        State ``(q, dq)`` in the coordinates of the current stance leg.
    u : ndarray, shape (M, n_u)
        Inputs [N m].
    stance : ndarray of int, shape (M,)
        Which physical leg is the stance leg (0 for the leg that starts in
        stance, 1 for the other).
    step : ndarray of int, shape (M,)
        Step index of each sample.
    foot_x : ndarray, shape (M,)
        World x-position of the stance foot [m] (the first stance foot is at
        ``x0_foot``), to draw consecutive steps in one frame.
    impact_times : ndarray, shape (K,)
        Times of the heel strikes [s].
    impulses : ndarray, shape (K, 2)
        Impulse of the ground on each new stance foot [N s].
    x_minus, x_plus : ndarray, shape (K, 10)
        States just before and just after each impact.
    outcome : str
        ``"completed: ..."``, ``"fell: ..."`` or ``"no heel strike: ..."``.
    info : dict
        ``"warnings"``: impacts whose vertical impulse is negative (the
        ground would have to pull) or that drive the old stance foot
        downward (it would not lift off); the run goes on, but such a step is
        not physical for a foot that can only push.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    stance: np.ndarray
    step: np.ndarray
    foot_x: np.ndarray
    impact_times: np.ndarray
    impulses: np.ndarray
    x_minus: np.ndarray
    x_plus: np.ndarray
    outcome: str
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def fell(self) -> bool:
        """Whether the walker fell."""
        return self.outcome.startswith("fell")

    @property
    def n_impacts(self) -> int:
        """Number of heel strikes."""
        return len(self.impact_times)

    def at(self, time: float, *, before_impact: bool = False) -> int:
        """Index of the last sample at or before ``time``.

        At an impact time there are two samples; the post-impact one is
        returned unless ``before_impact`` (then: the first sample at or after
        ``time``, the pre-impact state at the contact instant).
        """
        side = "left" if before_impact else "right"
        k = np.searchsorted(self.t, time, side=side) - (0 if before_impact else 1)
        return int(np.clip(k, 0, len(self.t) - 1))


class PhaseEvent:
    """A terminal event ``g(t, x)`` for :func:`biped.solver.simulate`, with a name.

    Parameters
    ----------
    name : str
    fn : callable ``(t, x) -> float``
    direction : int
        -1: only downward crossings count.
    """

    terminal = True

    def __init__(self, name: str, fn: Callable[[float, np.ndarray], float], direction: int = -1) -> None:
        self.name = name
        self.fn = fn
        self.direction = direction

    def __call__(self, t: float, x: np.ndarray) -> float:
        return float(self.fn(t, x))


def _events(model: Model, hip_min: float) -> tuple[PhaseEvent, PhaseEvent, PhaseEvent]:
    def heights(x: np.ndarray) -> dict[str, np.ndarray]:
        return model.points(x[:5])

    strike = PhaseEvent("heel strike", lambda t, x: heights(x)["swing_foot"][1])
    hip_low = PhaseEvent(f"hip below {hip_min:.2f} m", lambda t, x: heights(x)["hip"][1] - hip_min)

    def lowest(t: float, x: np.ndarray) -> float:
        pts = heights(x)
        return min(pts[k][1] for k in ("stance_knee", "hip", "swing_knee", "trunk_top"))

    under = PhaseEvent("a knee, the hip or the trunk under the ground", lowest)
    return strike, hip_low, under


def walk(
    model: Model,
    x0: Any,
    *,
    n_steps: int = 2,
    u: Callable[[float], Any] | None = None,
    method: str = "adaptive",
    h: float = 1e-3,
    dt_out: float = 0.005,
    t_max_step: float = 2.0,
    min_phase: float = 0.02,
    hip_min: float = 0.3,
    rtol: float = 1e-9,
    atol: float = 1e-11,
    x0_foot: float = 0.0,
) -> Walk:
    """Simulate ``n_steps`` steps, or until the walker falls.

    Parameters
    ----------
    model : Model
    x0 : array_like, shape (10,)
        Initial state ``(q, dq)``.
    n_steps : int
        Number of heel strikes to simulate.
    u : callable ``u(t_step) -> (n_u,)``, optional
        Open-loop torques as a function of the time since the start of the
        current step [s]; none (passive) by default.
    method : {"adaptive", "rk4", "rk3"}
        Integrator (:func:`biped.solver.simulate`); the events are located to
        rounding either way.
    h : float
        Fixed-step methods: the step [s].
    dt_out : float
        Adaptive method: output spacing [s].
    t_max_step : float
        Longest step [s]; a phase without heel strike in that time ends the run.
    min_phase : float
        Heel strike is searched for only after this time into a step [s],
        to ignore the touch of the foot that just left the ground.
    hip_min : float
        The walker has fallen when the hip is lower than this [m]; finite, >= 0.
    rtol, atol : float
        Adaptive method: tolerances.
    x0_foot : float
        World x-position of the first stance foot [m].

    Returns
    -------
    Walk

    Raises
    ------
    ValueError
        For a bad state, a non-positive step count or times, a non-finite or
        negative ``hip_min``, or an initial
        state already fallen (hip below ``hip_min`` or a link under the ground).
    """
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (10,) or not np.all(np.isfinite(x0)):
        raise ValueError(f"x0 must be a finite array of shape (10,), got {x0!r}")
    if int(n_steps) != n_steps or n_steps < 0:
        raise ValueError(f"n_steps must be a non-negative integer, got {n_steps!r}")
    for name, value in (("h", h), ("dt_out", dt_out), ("t_max_step", t_max_step), ("min_phase", min_phase)):
        if not value > 0:
            raise ValueError(f"{name} must be positive, got {value!r}")
    if not (np.isfinite(hip_min) and hip_min >= 0):
        # NaN or a negative height would silently switch the fall check off.
        raise ValueError(f"hip_min must be a finite height >= 0 m, got {hip_min!r}")
    if min_phase >= t_max_step:
        raise ValueError(f"min_phase ({min_phase}) must be shorter than t_max_step ({t_max_step})")
    strike, hip_low, under = _events(model, hip_min)
    falls = [hip_low, under]
    for ev in falls:
        if ev(0.0, x0) < 0:
            raise ValueError(f"the initial state has already fallen ({ev.name}): x0 = {x0}")
    u_fn = (lambda _t: np.zeros(model.n_u)) if u is None else u
    dt = h if method != "adaptive" else dt_out
    options: dict[str, Any] = {"method": method, "rtol": rtol, "atol": atol}

    ts: list[np.ndarray] = []
    xs: list[np.ndarray] = []
    us: list[np.ndarray] = []
    stance_l: list[np.ndarray] = []
    step_l: list[np.ndarray] = []
    foot_l: list[np.ndarray] = []
    impact_times: list[float] = []
    impulses: list[np.ndarray] = []
    x_minus_l: list[np.ndarray] = []
    x_plus_l: list[np.ndarray] = []
    t0, x_start, leg, foot = 0.0, x0, 0, float(x0_foot)
    outcome = ""
    warnings: list[str] = []

    def keep(traj_t: np.ndarray, traj_x: np.ndarray, traj_u: np.ndarray, k: int) -> None:
        ts.append(traj_t)
        xs.append(traj_x)
        us.append(traj_u)
        stance_l.append(np.full(len(traj_t), leg))
        step_l.append(np.full(len(traj_t), k))
        foot_l.append(np.full(len(traj_t), foot))

    def grid(start: float, stop: float) -> np.ndarray:
        n = max(1, int(np.ceil((stop - start) / dt - 1e-9)))
        return start + (stop - start) * np.linspace(0.0, 1.0, n + 1)

    for k in range(n_steps + 1):
        if k == n_steps:
            outcome = f"completed: {n_steps} step{'s' if n_steps != 1 else ''}"
            ts.append(np.array([t0]))
            xs.append(x_start[None, :])
            us.append(np.asarray(u_fn(0.0), dtype=float).reshape(1, model.n_u))
            stance_l.append(np.array([leg]))
            step_l.append(np.array([k]))
            foot_l.append(np.array([foot]))
            break
        t_step0 = t0

        def u_phase(t: float, t_step0: float = t_step0) -> np.ndarray:
            return np.asarray(u_fn(t - t_step0), dtype=float)

        # Part 1: leave the ground (no heel-strike search) when the swing foot starts on it.
        x_here = x_start
        t_here = t0
        if k > 0 or strike(0.0, x_start) <= 1e-6:
            part = simulate(model, x_here, grid(t0, t0 + min_phase), u_phase, events=falls, **options)
            keep(part.t[:-1], part.x[:-1], part.u[:-1], k)
            t_here, x_here = float(part.t[-1]), part.x[-1]
            if part.terminated:
                outcome = f"fell: {falls[part.event].name} at t = {t_here:.3f} s"
                keep(part.t[-1:], part.x[-1:], part.u[-1:], k)
                break
            if strike(t_here, x_here) < 0:
                outcome = (
                    f"fell: the swing foot is under the ground {min_phase:g} s into step {k} "
                    f"(t = {t_here:.3f} s): it scuffed"
                )
                keep(part.t[-1:], part.x[-1:], part.u[-1:], k)
                break
        # Part 2: until heel strike, a fall, or the longest step.
        evs = [strike, *falls]
        stop = t_step0 + t_max_step
        part = simulate(model, x_here, grid(t_here, stop), u_phase, events=evs, **options)
        keep(part.t, part.x, part.u, k)
        t_end, x_end = float(part.t[-1]), part.x[-1]
        if not part.terminated:
            outcome = f"no heel strike: step {k} lasted {t_max_step:g} s without touching down"
            break
        if part.event != 0:
            outcome = f"fell: {evs[part.event].name} at t = {t_end:.3f} s"
            break
        try:
            x_plus, impulse = heel_strike(model, x_end)
        except ValueError as exc:
            outcome = f"fell: heel strike rejected at t = {t_end:.3f} s ({exc})"
            break
        # A rigid unilateral contact can only push, and the old stance foot should lift off:
        # report (not hide) impacts where the map needs the ground to pull, or drives the old foot down.
        if impulse[1] < 0:
            warnings.append(f"impact {len(impact_times)} at t = {t_end:.3f} s: vertical impulse {impulse[1]:.3g} N s < 0 (the ground would pull)")
        dqe, _ = impact_velocities(model, x_end[:5], x_end[5:])
        if dqe[6] < 0:
            warnings.append(f"impact {len(impact_times)} at t = {t_end:.3f} s: the old stance foot moves down at {dqe[6]:.3g} m/s after impact")
        impact_times.append(t_end)
        impulses.append(impulse)
        x_minus_l.append(x_end)
        x_plus_l.append(x_plus)
        foot = foot + float(model.points(x_end[:5])["swing_foot"][0])
        leg = 1 - leg
        t0, x_start = t_end, x_plus

    def cat(parts: list[np.ndarray], shape: tuple[int, ...]) -> np.ndarray:
        return np.concatenate(parts) if parts else np.zeros((0,) + shape)

    n_u = model.n_u
    return Walk(
        t=cat(ts, ()),
        x=cat(xs, (10,)),
        u=cat([np.asarray(a).reshape(len(a), n_u) for a in us], (n_u,)),
        stance=cat(stance_l, ()).astype(int),
        step=cat(step_l, ()).astype(int),
        foot_x=cat(foot_l, ()),
        impact_times=np.array(impact_times),
        impulses=np.array(impulses).reshape(-1, 2),
        x_minus=np.array(x_minus_l).reshape(-1, 10),
        x_plus=np.array(x_plus_l).reshape(-1, 10),
        outcome=outcome,
        info={"method": method, "min_phase": min_phase, "hip_min": hip_min, "warnings": warnings},
    )
