"""Hybrid simulation: events, impacts, leg bookkeeping, falls, and agreement of the integrators."""

from __future__ import annotations

import numpy as np
import pytest

from biped.dynamics import Model
from biped.impact import energy_loss, heel_strike
from biped.kinematics import relative_angles
from biped.simulate import walk

MODEL = Model()
# Straight-ish legs, stance tibia leaning back, pushed forward: the passive walker collapses in small steps.
X0 = np.concatenate([relative_angles(np.array([0.2, 0.1, 0.0, -0.1, -0.3])), [-1.5, 0.0, 0.0, 0.0, 0.0]])


@pytest.fixture(scope="module")
def two_steps():
    return walk(MODEL, X0, n_steps=2)


def test_two_steps_complete(two_steps) -> None:
    w = two_steps
    assert w.outcome == "completed: 2 steps" and not w.fell
    assert w.n_impacts == 2
    assert np.all(np.diff(w.t) >= 0)
    assert w.x.shape == (len(w.t), 10) and w.u.shape == (len(w.t), MODEL.n_u)


def test_impacts_happen_on_the_ground_moving_down(two_steps) -> None:
    for x in two_steps.x_minus:
        foot = MODEL.points(x[:5])["swing_foot"]
        assert abs(foot[1]) < 1e-9
        assert (MODEL.swing_foot_jacobian(x[:5])[:, :5] @ x[5:])[1] < 0


def test_post_impact_states_are_the_heel_strike_map(two_steps) -> None:
    w = two_steps
    for t_e, xm, xp in zip(w.impact_times, w.x_minus, w.x_plus):
        np.testing.assert_allclose(heel_strike(MODEL, xm)[0], xp, atol=1e-14)
        k_before, k_after = w.at(t_e, before_impact=True), w.at(t_e)
        assert k_after == k_before + 1
        np.testing.assert_array_equal(w.x[k_before], xm)
        np.testing.assert_array_equal(w.x[k_after], xp)


def test_energy_conserved_in_phases_and_lost_at_impacts(two_steps) -> None:
    w = two_steps
    T, V = MODEL.energy(w.x[:, :5], w.x[:, 5:])
    E = T + V  # potential referred to the current stance foot, which is on the ground: no shift at a swap
    for k in range(w.n_impacts + 1):
        Ek = E[w.step == k]
        assert np.ptp(Ek) < 1e-6 * abs(Ek[0])  # no torques: conserved to the adaptive tolerance
    for t_e, xm in zip(w.impact_times, w.x_minus):
        drop = E[w.at(t_e, before_impact=True)] - E[w.at(t_e)]
        assert drop == pytest.approx(energy_loss(MODEL, xm)[1], rel=1e-9, abs=1e-12)
        assert drop > 0


def test_leg_bookkeeping(two_steps) -> None:
    w = two_steps
    for k, (t_e, xm) in enumerate(zip(w.impact_times, w.x_minus)):
        before, after = w.at(t_e, before_impact=True), w.at(t_e)
        assert w.stance[after] == 1 - w.stance[before]
        assert w.step[after] == w.step[before] + 1
        # The new stance foot is where the swing foot struck, in the world frame.
        assert w.foot_x[after] == pytest.approx(w.foot_x[before] + MODEL.points(xm[:5])["swing_foot"][0], abs=1e-14)
    assert set(np.unique(w.stance)) == {0, 1}


def test_touch_at_start_of_step_is_ignored(two_steps) -> None:
    # Each step after an impact starts with the swing foot on the ground; the next impact comes later than min_phase.
    gaps = np.diff(two_steps.impact_times)
    assert np.all(gaps > two_steps.info["min_phase"])


def test_fixed_step_walk_agrees_with_adaptive(two_steps) -> None:
    w = walk(MODEL, X0, n_steps=2, method="rk4", h=1e-3)
    assert w.outcome == two_steps.outcome
    np.testing.assert_allclose(w.impact_times, two_steps.impact_times, atol=1e-6)
    np.testing.assert_allclose(w.x_plus, two_steps.x_plus, atol=1e-5)


def test_fall_is_detected_and_reported() -> None:
    # Stance knee bent, swing foot lifted, at rest: the walker sinks until the hip is too low.
    x0 = np.concatenate([relative_angles(np.array([0.5, -0.5, 0.0, 0.3, 1.2])), np.zeros(5)])
    assert MODEL.points(x0[:5])["swing_foot"][1] > 0.1
    w = walk(MODEL, x0, n_steps=3, hip_min=0.5)
    assert w.fell and w.outcome.startswith("fell: hip below 0.50 m")
    assert MODEL.points(w.x[-1, :5])["hip"][1] == pytest.approx(0.5, abs=1e-9)


def test_no_heel_strike_in_time() -> None:
    x0 = np.concatenate([relative_angles(np.array([0.05, 0.05, 0.0, -0.3, -0.3])), np.zeros(5)])
    w = walk(MODEL, x0, n_steps=1, t_max_step=0.05)
    assert w.outcome.startswith("no heel strike")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"x0": np.zeros(9)}, "x0 must be a finite array"),
        ({"n_steps": -1}, "n_steps must be a non-negative integer"),
        ({"h": 0.0}, "h must be positive"),
        ({"min_phase": 3.0}, "min_phase"),
        ({"hip_min": np.nan}, "hip_min must be a finite height >= 0"),
        ({"hip_min": -0.1}, "hip_min must be a finite height >= 0"),
        ({"hip_min": np.inf}, "hip_min must be a finite height >= 0"),
        ({"x0": np.concatenate([relative_angles(np.array([1.6, 0.0, 0.0, 0.0, 0.0])), np.zeros(5)])}, "already fallen"),
    ],
)
def test_bad_input(kwargs: dict, message: str) -> None:
    args = {"x0": X0} | kwargs
    with pytest.raises(ValueError, match=message):
        walk(MODEL, args.pop("x0"), **args)


def test_pulling_impulse_is_reported() -> None:
    # A hard push of the swing leg: the second impact needs the ground to pull (negative vertical impulse).
    x0 = np.concatenate([relative_angles(np.array([0.12, 0.19, 0.14, -0.05, -0.28])), [-1.95, 0.05, 0.27, 4.32, -3.32]])
    w = walk(MODEL, x0, n_steps=3)
    pulling = [k for k, imp in enumerate(w.impulses) if imp[1] < 0]
    assert pulling, "this start was chosen for a pulling impact"
    for k in pulling:
        assert any(msg.startswith(f"impact {k} ") and "the ground would pull" in msg for msg in w.info["warnings"])


def test_no_warnings_for_pushing_impacts(two_steps) -> None:
    assert np.all(two_steps.impulses[:, 1] > 0)
    assert not any("pull" in msg for msg in two_steps.info["warnings"])


@pytest.mark.parametrize("method", ["adaptive", "rk4"])
def test_constant_torque_work_in_a_step(method: str) -> None:
    # Within a step, E(t) - E(0) = u . B^T (q(t) - q(0)) for constant u (power u . B^T dq): independent of the integrator.
    u = np.array([2.0, -3.0, 1.0, 4.0])
    w = walk(MODEL, X0, n_steps=1, u=lambda _t: u, method=method)
    first = w.step == 0
    x = w.x[first]
    T, V = MODEL.energy(x[:, :5], x[:, 5:])
    work = (x[:, :5] - x[0, :5]) @ MODEL.B @ u
    np.testing.assert_allclose(T + V - T[0] - V[0], work, atol=1e-5)
    assert np.all(w.u[first] == u)
    passive = walk(MODEL, X0, n_steps=1, method=method)
    assert np.max(np.abs(passive.x[len(x) // 2] - x[len(x) // 2])) > 1e-3  # the torques do act
