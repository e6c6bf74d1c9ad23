"""Tests of the verification of optimised steps (biped/verification.py) and of the Gait's verdict."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from biped.dynamics import Model
from biped.gait import Gait, resimulate
from biped.optimisation import StepProblem, preset
from biped.solver import simulate
from biped.verification import (
    N_LOCAL, REASONS, TOLERANCES, Verdict, interval_error, resimulation_error, tolerances, tracking_replay,
    tvlqr_gains, verify,
)

X0 = np.array([0.25, 0.3, -0.2, 0.5, -0.4, 1.0, -0.5, 0.3, 0.8, -1.2])


def _replayed_gait(method: str, n: int = 8, seed: int = 0) -> Gait:
    """A gait whose node states are an accurate simulation of its own inputs (no NLP involved)."""
    rng = np.random.default_rng(seed)
    model = Model(passive=0)
    t = np.linspace(0.0, 0.4, n + 1)
    rows = n if method == "multiple_shooting" else n + 1
    u = rng.uniform(-20, 20, (rows, 4))
    u_mid = rng.uniform(-20, 20, (n, 4)) if method == "hermite_simpson" else None
    draft = Gait(t=t, x=np.zeros((n + 1, 10)), u=u, u_mid=u_mid, method=method, p=model.p, passive=0,
                 actuated=model.actuated, cost=0.0, cost_u2=0.0, converged=True, status="replayed",
                 iterations=0, solve_time_s=0.0, max_defect=0.0, max_violation=0.0, step_length=0.5,
                 duration=0.4)
    h = t[1] - t[0]
    traj = simulate(model, X0, t, draft.control, method="adaptive", rtol=1e-12, atol=1e-12, max_step=h / 8)
    return dataclasses.replace(draft, x=traj.x)


@pytest.mark.parametrize("method", ["multiple_shooting", "trapezoidal", "hermite_simpson"])
def test_a_gait_that_is_its_own_simulation_is_verified(method):
    gait = _replayed_gait(method)
    verdict = verify(gait)
    assert verdict.success and verdict.reason is None
    # the fixed-step check reproduces an adaptive (DOP853, 1e-12) simulation of the same inputs
    assert verdict.resim_angle_error < 1e-6 and verdict.resim_rate_error < 1e-5
    assert verdict.interval_rate_error < 1e-5 and verdict.tracked_rate_error < 1e-5
    assert verdict.feedback_fraction < 1e-5


def test_the_reported_deviation_is_the_one_put_in():
    gait = _replayed_gait("hermite_simpson", seed=1)
    x = gait.x.copy()
    x[5, 7] += 0.3  # one rate at one node
    x[-1, 2] -= 0.05  # one angle at the end
    angle, rate = resimulation_error(dataclasses.replace(gait, x=x))
    assert angle == pytest.approx(0.05, abs=1e-5) and rate == pytest.approx(0.3, abs=1e-5)
    # restarted at every node, a bad end node shows in the last interval only
    end = gait.x.copy()
    end[-1, 2] -= 0.05
    end[-1, 7] += 0.3
    assert interval_error(dataclasses.replace(gait, x=end)) == pytest.approx((0.05, 0.3), abs=1e-5)
    verdict = verify(dataclasses.replace(gait, x=end))
    assert verdict.reason == "inaccurate_mesh" and "0.3 rad/s" in verdict.message
    assert verdict.resim_rate_error == pytest.approx(0.3, abs=1e-5)


def test_reasons_come_in_order():
    gait = _replayed_gait("trapezoidal")
    assert verify(dataclasses.replace(gait, converged=False)).reason == "not_converged"
    bad_defect = dataclasses.replace(gait, max_defect=1e-2)
    assert verify(bad_defect).reason == "defect"
    assert verify(dataclasses.replace(bad_defect, converged=False)).reason == "not_converged"
    assert set(REASONS) == {"not_converged", "defect", "inaccurate_mesh", "not_trackable", "not_verified"}


def test_tolerances_per_method_and_nodes():
    for method in TOLERANCES:
        small, large = tolerances(method, 25), tolerances(method, 400)
        assert small["angle"] == large["angle"] and small["rate"] == large["rate"]
        # defects summed over N intervals stay a tenth of the rate tolerance
        assert large["defect"] * 400 <= 0.1 * large["rate"] + 1e-15
    with pytest.raises(ValueError, match="euler"):
        tolerances("euler", 10)


@pytest.fixture(scope="module")
def kelly():
    return {n: StepProblem(preset("kelly2017", nodes=n)).solve() for n in (10, 25)}


def test_kelly_hermite_simpson_25_is_verified_and_open_loop_stable(kelly):
    v = kelly[25].verdict
    assert kelly[25].success and kelly[25].reason is None and v.success and v.open_loop_stable
    # the documented measurements (biped.verification.TOLERANCES): open loop 0.017 rad/s
    assert v.resim_rate_error == pytest.approx(0.017, rel=0.05)
    assert v.interval_rate_error < 1e-4 and v.tracked_rate_error < 1e-3 and v.feedback_fraction < 1e-4


def test_kelly_hermite_simpson_10_is_verified_but_open_loop_unstable(kelly):
    coarse, fine = kelly[10], kelly[25]
    v = coarse.verdict
    assert coarse.converged and coarse.success and coarse.reason is None and not v.open_loop_stable
    # open loop 0.59 rad/s away at the end, but every interval is accurate to about 5e-4 rad/s ...
    assert v.resim_rate_error == pytest.approx(0.59, rel=0.05) and v.resim_rate_error > TOLERANCES[
        "hermite_simpson"]["rate"]
    assert interval_error(coarse) == (v.interval_angle_error, v.interval_rate_error)
    assert v.interval_rate_error < TOLERANCES["hermite_simpson"]["rate"] / N_LOCAL / 10
    assert v.interval_rate_error < v.resim_rate_error / 100
    # ... and a feedback of well under a thousandth of the torques holds it on the planned motion
    assert v.tracked_rate_error < 0.01 and v.feedback_fraction < 1e-3
    # a correct solution: its cost is the finer mesh's (the same optimum)
    assert coarse.cost == pytest.approx(fine.cost, rel=2e-3)
    # the walker, not the mesh, is what amplifies: the linearised step map grows errors ~6700-fold
    assert v.open_loop_growth > 1000 and v.open_loop_growth == pytest.approx(fine.verdict.open_loop_growth, rel=0.01)


@pytest.mark.parametrize("scale", [1.02, 0.97])
def test_torques_off_by_a_few_percent_are_rejected(kelly, scale):
    gait = kelly[25]
    bad = dataclasses.replace(gait, u=gait.u * scale, u_mid=gait.u_mid * scale)
    v = verify(bad)
    assert not v.success and v.reason in ("inaccurate_mesh", "not_trackable")
    # the feedback would have to supply about the torque error itself
    assert v.feedback_fraction == pytest.approx(abs(scale - 1), rel=0.25)


def test_the_feedback_fraction_decides_what_the_mesh_lets_through(kelly):
    gait = kelly[25]
    off = dataclasses.replace(gait, u=gait.u * 1.005, u_mid=gait.u_mid * 1.005)
    v = verify(off)
    # a 0.5 % torque error is inside the mesh tolerance and needs 0.5-0.6 % feedback: verified
    assert v.success and 0.004 < v.feedback_fraction < TOLERANCES["hermite_simpson"]["feedback"]
    strict = verify(off, {"feedback": 0.002})
    assert strict.reason == "not_trackable" and "0.2 %" in strict.message
    assert verify(gait, {"feedback": 0.002}).success


def test_tvlqr_gains_solve_the_riccati_recursion_and_stabilise_the_step(kelly):
    gait = kelly[25]
    track = tracking_replay(gait)
    S = track.A.shape[0]
    # the linearisation is the compiled RK4 step's: central differences along the open-loop run
    from biped.verification import _grid, _restarted, _rk4_step
    g = _grid(gait, 0.005)
    j, eps = S // 3, 1e-6
    x_ref = _restarted(gait, g)[j - 1]
    step = _rk4_step(tuple(gait.actuated))
    fd = np.column_stack([
        (np.asarray(step(x_ref + eps * e, g.u0[j], g.um[j], g.u1[j], gait.p, g.h[j])).ravel()
         - np.asarray(step(x_ref - eps * e, g.u0[j], g.um[j], g.u1[j], gait.p, g.h[j])).ravel()) / (2 * eps)
        for e in np.eye(10)])
    np.testing.assert_allclose(track.A[j], fd, atol=1e-6)
    # the gains are the Riccati recursion's, written out here in numpy
    tol = tolerances(gait.method, gait.nodes)
    q = np.array([1 / tol["angle"] ** 2] * 5 + [1 / tol["rate"] ** 2] * 5)
    r = 1 / (tol["feedback"] * np.sqrt(np.mean(g.u0 ** 2, axis=0))) ** 2
    P = np.diag(q) * g.h.sum()
    for k in range(S - 1, S - 40, -1):
        A, B = track.A[k], track.B[k]
        K = np.linalg.solve(np.diag(r) * g.h[k] + B.T @ P @ B, B.T @ P @ A)
        np.testing.assert_allclose(track.K[k], K, rtol=1e-6, atol=1e-9 * np.abs(K).max())
        P = np.diag(q) * g.h[k] + A.T @ P @ (A - B @ K)
    # closed loop, a state error grows at most ~20-fold over the step instead of ~6700-fold
    assert track.closed_loop_growth < track.open_loop_growth / 100
    np.testing.assert_allclose(tvlqr_gains(track.A, track.B, q, r, g.h, np.diag(q) * g.h.sum()), track.K)


def test_feedback_recovers_a_perturbed_start(kelly):
    gait = kelly[10]
    x = gait.x.copy()
    x[0, 5:] += 0.05  # start 0.05 rad/s off in every rate: the open loop amplifies it
    moved = dataclasses.replace(gait, x=x)
    open_loop = resimulation_error(moved)[1]
    tracked = tracking_replay(moved)
    assert open_loop > 1.0 and tracked.rate_error < 0.2 * open_loop


def test_a_coarse_mesh_is_inaccurate_restarted_at_every_node_too():
    gait = StepProblem(preset("kelly2017", nodes=2)).solve(check=False)
    assert gait.reason == "inaccurate_mesh"
    assert interval_error(gait)[1] > TOLERANCES["hermite_simpson"]["rate"]


def test_verdict_agrees_with_the_adaptive_reference(kelly):
    for gait in kelly.values():
        traj, end_error = resimulate(gait, rtol=1e-12, atol=1e-12)
        ref = float(np.max(np.abs(traj.x[:, 5:] - gait.x[:, 5:])))
        assert gait.verdict.resim_rate_error == pytest.approx(ref, abs=1e-3 * TOLERANCES["hermite_simpson"]["rate"])
        assert np.isfinite(end_error)


def test_resimulate_does_not_change_the_gait(kelly):
    gait = kelly[25]
    before = gait.summary()
    resimulate(gait)
    assert gait.summary() == before


def test_verdict_survives_save_and_load(kelly, tmp_path):
    for suffix in (".npz", ".json"):
        back = Gait.load(kelly[10].save(tmp_path / f"g{suffix}"))
        assert back.verdict == kelly[10].verdict and back.success and not back.verdict.open_loop_stable
    assert Verdict.from_dict(kelly[25].verdict.to_dict()) == kelly[25].verdict


def test_interval_control_is_control_inside_each_interval():
    for method in ("multiple_shooting", "trapezoidal", "hermite_simpson"):
        gait = _replayed_gait(method, n=5, seed=2)
        k = np.repeat(np.arange(5), 3)
        s = np.tile([0.1, 0.5, 0.9], 5)
        t = gait.t[k] + s * (gait.t[1] - gait.t[0])
        np.testing.assert_allclose(gait.interval_control(k, s), gait.control(t), atol=1e-12)


def _reference_linearised(gait, g, X_ref):
    """The RK4 step linearised the direct way: CasADi's Jacobian of the sympy dynamics (VM), chained in numpy."""
    import casadi as ca

    from biped.dynamics import Model
    from biped.params import PARAM_NAMES

    passive = [i for i in range(5) if i not in gait.actuated]
    f = Model(passive=passive[0] if passive else None).casadi_dynamics()
    S, n_u = g.u0.shape
    x, u, p = ca.SX.sym("x", 10), ca.SX.sym("u", n_u), ca.SX.sym("p", len(PARAM_NAMES))
    xdot = f(x, u, p)
    jac = ca.Function("ref_jac", [x, u, p], [xdot, ca.jacobian(xdot, ca.vertcat(x, u))]).map(S)
    h = g.h[:, None, None]
    eye = np.eye(10 + n_u)
    E, D = np.broadcast_to(eye[:10], (S, 10, 10 + n_u)), np.broadcast_to(eye[10:], (S, n_u, 10 + n_u))
    total, k, dk = np.zeros((S, 10, 10 + n_u)), np.zeros((S, 10)), np.zeros((S, 10, 10 + n_u))
    for weight, frac, uu in ((1.0, 0.0, g.u0), (2.0, 0.5, g.um), (2.0, 0.5, g.um), (1.0, 1.0, g.u1)):
        stage = X_ref + frac * g.h[:, None] * k
        ds = E + frac * h * dk
        xd, J = jac(stage.T, uu.T, np.tile(gait.p[:, None], S))
        k = np.asarray(xd).T
        J = np.asarray(J).reshape(10, S, 10 + n_u).transpose(1, 0, 2)
        dk = J @ np.concatenate([ds, D], axis=1)
        total += weight * dk
    step = E + h / 6 * total
    return step[:, :, :10], step[:, :, 10:]


def test_fast_linearisation_gives_the_verdicts_and_numbers_of_the_direct_one(kelly, monkeypatch):
    """The compiled compact-model linearisation (gains only) changes no verdict and no number beyond rounding."""
    import biped.verification as V

    base = kelly[25]
    gaits = [kelly[10], base, dataclasses.replace(base, u=base.u * 1.005, u_mid=base.u_mid * 1.005),
             dataclasses.replace(base, u=base.u * 1.02, u_mid=base.u_mid * 1.02), _replayed_gait("trapezoidal")]
    tols = [None, None, {"feedback": 0.002}, None, None]  # the third: not trackable under a stricter tolerance
    fast = [verify(g, t) for g, t in zip(gaits, tols)]
    g = V._grid(base, V.H_VERIFY)
    after = V._restarted(base, g)
    X_ref = np.concatenate([base.x[:-1, None, :], after.reshape(base.nodes, g.m, 10)[:, :-1]], axis=1).reshape(-1, 10)
    A, B = V._linearised(base, g, X_ref)
    A0, B0 = _reference_linearised(base, g, X_ref)
    np.testing.assert_allclose(A, A0, rtol=0, atol=1e-10 * np.abs(A0).max())
    np.testing.assert_allclose(B, B0, rtol=0, atol=1e-10 * np.abs(B0).max())
    monkeypatch.setattr(V, "_linearised", _reference_linearised)
    direct = [verify(g, t) for g, t in zip(gaits, tols)]
    assert [v.reason for v in fast] == [v.reason for v in direct] == [None, None, "not_trackable", "inaccurate_mesh",
                                                                      None]
    for a, b in zip(fast, direct):
        assert a.success == b.success
        for name in Verdict._NUMBERS:
            assert getattr(a, name) == pytest.approx(getattr(b, name), rel=1e-7, abs=1e-12), name
