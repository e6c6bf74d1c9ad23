"""Tests of the step optimisation (biped.steps, biped.optimisation, biped.gait, ``biped optimise``).

Every constraint block is checked at the solution with the *numpy* model
(independent of the CasADi expressions the NLP was built from): positions
from ``Model.points``, velocities by central differences of positions, the
impact by ``biped.impact.heel_strike``.  Small node counts keep the suite fast;
the tolerances (1e-6 on constraints) are IPOPT's default feasibility
tolerance with margin.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re

import numpy as np
import pytest

from biped.cli import main
from biped.dynamics import Model
from biped.gait import Gait, resimulate
from biped.impact import heel_strike
from biped.kinematics import absolute_angles, hip_flexion, knee_flexion
from biped.optimisation import (
    OptimisationError,
    StepConfig,
    StepProblem,
    initial_posture,
    preset,
    ratio_design,
)
from biped.params import Params, ratio_param_vector
from biped.steps import StepSpec, danion_step

TOL = 1e-6


def _model(gait: Gait) -> Model:
    return Model(Params.from_vector(gait.p), passive=gait.passive)


def _point_velocity(model: Model, x: np.ndarray, name: str, eps: float = 1e-6) -> np.ndarray:
    """Velocity of a point by a central difference along dq (independent of any Jacobian)."""
    q, dq = x[:5], x[5:]
    return (model.points(q + eps * dq)[name] - model.points(q - eps * dq)[name]) / (2 * eps)


@pytest.fixture(scope="module")
def kelly() -> Gait:
    return StepProblem(preset("kelly2017", nodes=12)).solve()


@pytest.fixture(scope="module")
def seed_c() -> Gait:
    return StepProblem(preset("seed_c", nodes=10)).solve()


# ----------------------------------------------------------------- steps
def test_step_from_speed_is_speed_over_frequency():
    s = StepSpec.from_speed(1.2, 2.0)
    assert s.step_length == pytest.approx(0.6) and s.duration == pytest.approx(0.5)
    stride = StepSpec.from_speed(1.2, 1.0, per="stride")  # one stride = two steps
    assert stride.step_length == pytest.approx(0.6) and stride.duration == pytest.approx(0.5)
    d = danion_step()
    assert d.step_length == pytest.approx(1.12 / (2 * 0.92)) and d.duration == pytest.approx(1 / (2 * 0.92))
    assert d.speed == pytest.approx(1.12)


@pytest.mark.parametrize("kwargs, word", [
    ({"speed": -1.0, "frequency": 1.0}, "speed"),
    ({"speed": 1.0, "frequency": 0.0}, "frequency"),
])
def test_step_from_speed_rejects_bad_values(kwargs, word):
    with pytest.raises(ValueError, match=word):
        StepSpec.from_speed(**kwargs)


def test_step_rejects_non_positive_duration_and_unreachable_step():
    with pytest.raises(ValueError, match="duration.*-0.5"):
        StepSpec(0.5, -0.5)
    # two 0.8 m legs reach feet at most 1.6 m apart
    with pytest.raises(ValueError, match="1.7"):
        StepSpec(1.7, 0.5).check_reach(0.8)
    with pytest.raises(ValueError, match="cannot be reached"):
        StepSpec(1.61, 0.5).check_reach(Params.default().leg_length)
    with pytest.raises(ValueError, match="cannot be reached"):
        StepProblem(preset("kelly2017", nodes=4)).solve(step=StepSpec(1.7, 0.7))


def test_seed_step_is_reachable():
    # the seed's eq. 19-20 numbers: L = V f = 1.0304 "m" (units m/s^2) in T = 1/f;
    # its swing foot goes from (-L, 0) to (L, 0) with the stance foot at the
    # origin, so the feet are L apart at heel strike: L is a step length D
    seed = StepSpec(1.12 * 0.92, 1 / 0.92)
    assert seed.check_reach(0.8) is seed
    assert seed.step_length == pytest.approx(1.0304) and seed.duration == pytest.approx(1.0870, abs=1e-4)
    assert seed.speed == pytest.approx(0.92**2 * 1.12)  # 0.948 m/s, not the quoted 1.12 m/s
    gait = StepProblem(preset("seed_a", nodes=10, step=seed)).solve()
    model = _model(gait)
    assert model.points(gait.x[0, :5])["swing_foot"] == pytest.approx([-1.0304, 0.0], abs=1e-9)
    assert model.points(gait.x[-1, :5])["swing_foot"] == pytest.approx([1.0304, 0.0], abs=1e-9)


def test_initial_posture_puts_feet_at_minus_d_and_mirror_at_plus_d():
    params = Params.default()
    q = initial_posture(params, 0.5, knee_bend=0.4)
    model = Model(params)
    assert model.points(q)["swing_foot"] == pytest.approx([-0.5, 0.0], abs=1e-12)
    stance, swing = knee_flexion(q)
    assert stance == pytest.approx(0.4) and swing == pytest.approx(0.4)
    from biped.kinematics import leg_swap_matrix

    assert model.points(leg_swap_matrix() @ q)["swing_foot"] == pytest.approx([0.5, 0.0], abs=1e-12)


def test_config_rejects_bad_values():
    with pytest.raises(ValueError, match="'no_such'"):
        StepConfig(constraints=("no_such",))
    with pytest.raises(ValueError, match="method"):
        preset("kelly2017", method="euler")
    with pytest.raises(ValueError, match="nodes"):
        preset("kelly2017", nodes=1)
    with pytest.raises(ValueError, match="'nope'"):
        preset("nope")
    with pytest.raises(ValueError, match="knee"):
        preset("kelly2017", passive="knee")


@pytest.mark.parametrize("field, value, shown", [
    ("max_iter", 0, "0"),
    ("max_iter", 2.5, "2.5"),
    ("knee_bend", -5, "-5"),
    ("knee_bend", 0.0, "0.0"),
    ("knee_bend", 4.0, "4.0"),
    ("tol", True, "True"),
    ("tol", -1e-6, "-1e-06"),
    ("mass_rule", "bogus", "'bogus'"),
    ("inertia_rule", "bogus", "'bogus'"),
])
def test_config_rejects_bad_solver_and_rule_values(field, value, shown):
    with pytest.raises(ValueError, match=rf"{field}.*got {re.escape(shown)}$"):
        StepConfig(**{field: value})


# ------------------------------------------------------- kelly2017 blocks
def test_kelly_solution_converges_and_reports(kelly):
    assert kelly.converged and kelly.status == "Solve_Succeeded"
    assert kelly.max_defect < TOL and kelly.max_violation < TOL
    assert kelly.cost_u2 == pytest.approx(2 * kelly.cost)
    assert kelly.actuated == (1, 2, 3, 4) and kelly.passive == 0  # point foot: passive ankle


def test_foot_boundary_points(kelly):
    model = _model(kelly)
    D = kelly.step_length
    assert model.points(kelly.x[0, :5])["swing_foot"] == pytest.approx([-D, 0.0], abs=TOL)
    assert model.points(kelly.x[-1, :5])["swing_foot"] == pytest.approx([D, 0.0], abs=TOL)


def test_periodic_through_the_numpy_impact_map(kelly):
    x_plus, _ = heel_strike(_model(kelly), kelly.x[-1], check=False)
    assert np.max(np.abs(x_plus - kelly.x[0])) < 1e-6


def test_foot_velocity_signs_and_clearance(kelly):
    model = _model(kelly)
    assert _point_velocity(model, kelly.x[0], "swing_foot")[1] >= -TOL
    assert _point_velocity(model, kelly.x[-1], "swing_foot")[1] <= TOL
    heights = model.points(kelly.x[:, :5])["swing_foot"][:, 1]
    assert heights.min() >= -TOL


def test_kelly_bounds_on_angles_rates_knees_torques(kelly):
    theta = absolute_angles(kelly.x[:, :5])
    rates = absolute_angles(kelly.x[:, 5:])
    assert np.abs(theta).max() <= math.pi / 2 + TOL
    assert np.abs(rates).max() <= 10 + TOL
    stance, swing = knee_flexion(kelly.x[:, :5])
    assert min(stance.min(), swing.min()) >= -TOL
    assert np.abs(kelly.u).max() <= 100 + TOL and np.abs(kelly.u_mid).max() <= 100 + TOL


def test_torque_bound_binds_when_tight():
    free = StepProblem(preset("kelly2017", nodes=8)).solve()
    limit = 0.8 * float(np.abs(free.u).max())
    tight = StepProblem(preset("kelly2017", nodes=8, torque_limit=limit)).solve()
    assert np.abs(tight.u).max() <= limit + TOL
    assert np.abs(tight.u).max() >= limit - 1e-3  # the bound is active
    assert tight.cost > free.cost


# ------------------------------------------------------------ seed blocks
def test_seed_c_blocks(seed_c):
    model = _model(seed_c)
    cfg = preset("seed_c")
    q = seed_c.x[:, :5]
    pts = model.points(q)
    for name in ("stance_knee", "hip", "swing_knee", "swing_foot", "trunk_top"):
        assert pts[name][:, 1].min() >= -TOL, name
    vx = [_point_velocity(model, x, "swing_foot")[0] for x in seed_c.x]
    assert min(vx) >= -TOL
    hip_v0 = _point_velocity(model, seed_c.x[0], "hip")
    hip_vT = _point_velocity(model, seed_c.x[-1], "hip")
    assert hip_v0[0] >= -TOL and hip_v0[1] >= -TOL and hip_vT[0] >= -TOL and hip_vT[1] <= TOL
    for values, (lo, hi) in ((hip_flexion(q), cfg.hip_flexion), (knee_flexion(q), cfg.knee_flexion)):
        for v in values:
            assert v.min() >= lo - TOL and v.max() <= hi + TOL
    trunk = absolute_angles(q)[:, 2]
    assert np.abs(trunk).max() <= math.radians(10) + TOL
    assert seed_c.actuated == (0, 1, 3, 4)  # the seed's passive stance hip


def test_boundary_states_are_imposed():
    gait = StepProblem(preset("seed_a", nodes=8)).solve()
    model = _model(gait)
    D = gait.step_length
    assert model.points(gait.x[0, :5])["swing_foot"] == pytest.approx([-D, 0.0], abs=1e-9)
    assert model.points(gait.x[-1, :5])["swing_foot"] == pytest.approx([D, 0.0], abs=1e-9)
    assert np.abs(gait.x[[0, -1], 5:]).max() < 1e-9  # rest to rest


def test_infeasible_problem_raises_with_status_and_named_constraints():
    # boundary states with the swing femur behind the trunk contradict Hyodo's 0-101 deg hip range
    cfg = preset("seed_a", nodes=6, constraints=("boundary_states", "joint_limits"))
    with pytest.raises(OptimisationError) as info:
        StepProblem(cfg).solve()
    err = info.value
    assert err.status == "Infeasible_Problem_Detected"
    assert err.iterations > 0 and not err.gait.success
    names = [n for n, _ in err.violations]
    assert any(n.startswith("boundary") for n in names) and any(n.startswith("joint_limits") for n in names)
    assert err.status in str(err)
    gait = StepProblem(cfg).solve(check=False)  # or returned unconverged on request
    assert not gait.success


# ------------------------------------------------------ transcriptions
@pytest.mark.parametrize("method", ["multiple_shooting", "trapezoidal", "hermite_simpson"])
def test_every_method_solves_kelly_and_resimulates(method):
    gait = StepProblem(preset("kelly2017", method=method, nodes=16)).solve()
    assert gait.converged and gait.max_defect < TOL
    _, err = resimulate(gait)
    # the verdict's fast fixed-step re-simulation agrees with the adaptive reference
    assert np.isfinite(err) and gait.resim_error == pytest.approx(err, rel=1e-2)
    # integral of 1/2 |u|^2 of the gait's own input interpolant, by dense quadrature
    t = np.linspace(0, gait.duration, 20001)
    dense = np.trapezoid(0.5 * np.sum(gait.control(t) ** 2, axis=1), t)
    rel = {"multiple_shooting": 1e-3, "trapezoidal": 2e-2, "hermite_simpson": 2e-3}[method]
    assert gait.cost == pytest.approx(dense, rel=rel)


def test_hermite_simpson_resimulation_error_shrinks_with_nodes():
    errs = []
    for n in (10, 20):
        gait = StepProblem(preset("kelly2017", nodes=n)).solve()
        errs.append(resimulate(gait)[1])
    assert errs[1] < errs[0] / 4  # fourth-order method: at least 4x better for 2x the nodes


def test_rk3_and_substeps():
    gait = StepProblem(preset("kelly2017", method="multiple_shooting", integrator="rk3", substeps=2, nodes=10)).solve()
    assert gait.converged and gait.u.shape == (10, 4)


# -------------------------------------------------- parameters and design
def test_ratio_at_solve_time_changes_the_walker():
    problem = StepProblem(preset("kelly2017", nodes=8))
    gait = problem.solve(ratio=1.3)
    assert gait.p == pytest.approx(Params.default().with_ratio(1.3).vector())
    assert Params.from_vector(gait.p).ratio == pytest.approx(1.3)


def test_design_variable_ratio():
    base = Params.default()
    problem = StepProblem(preset("kelly2017", nodes=8), design=ratio_design(base, lower=0.6, upper=1.6))
    gait = problem.solve()
    r = gait.design["ratio"]
    assert gait.converged and 0.6 - TOL <= r <= 1.6 + TOL
    assert gait.p == pytest.approx(np.asarray(ratio_param_vector(base, r), dtype=float))
    # the optimum over r is no worse than the fixed nominal ratio 1
    fixed = StepProblem(preset("kelly2017", nodes=8)).solve()
    assert gait.cost <= fixed.cost + 1e-6
    with pytest.raises(ValueError, match="design"):
        problem.solve(ratio=1.0)


def test_passive_joint_follows_the_argument():
    gait = StepProblem(preset("kelly2017", nodes=12, passive="stance_hip")).solve()
    assert gait.converged and gait.actuated == (0, 1, 3, 4) and gait.u.shape[1] == 4
    model = gait.model()
    assert model.passive == 2
    np.testing.assert_array_equal(model.B[:, :], np.eye(5)[:, [0, 1, 3, 4]])  # no column drives q3
    assert np.abs(gait.torques(np.linspace(0, gait.duration, 50))[:, 2]).max() == 0.0
    # the torques drive the model they were optimised for: replayed open-loop
    # they end near the optimiser's state, while the same replay with no
    # torque falls away by an order of magnitude more (an unforced walker)
    _, err = resimulate(gait)
    unforced = dataclasses.replace(gait, u=np.zeros_like(gait.u), u_mid=np.zeros_like(gait.u_mid))
    _, err_unforced = resimulate(unforced)
    assert np.isfinite(err) and err < 0.05 * err_unforced


# ------------------------------------------------------ warm start, files
def test_warm_start_from_own_solution_and_from_other_grid(kelly):
    problem = StepProblem(preset("kelly2017", nodes=12))
    again = problem.solve(warm_start=kelly)
    assert again.iterations <= 3 and again.stats["warm_start"]
    assert again.cost == pytest.approx(kelly.cost, rel=1e-6)
    finer = StepProblem(preset("kelly2017", nodes=20)).solve(warm_start=kelly)
    assert finer.converged and not finer.stats["warm_start"]


def test_duals_are_reused_only_for_the_same_nlp(kelly):
    # another passive joint gives an NLP of exactly the same sizes whose rows
    # mean other things: only the states may be reused
    other = StepProblem(preset("kelly2017", nodes=12, passive="stance_hip"))
    assert (other.n_w, other.n_g) == (len(kelly.w), len(kelly.lam_g))
    assert other.signature != kelly.stats["signature"]
    gait = other.solve(warm_start=kelly)
    assert gait.converged and not gait.stats["warm_start"]
    # the same NLP, built again, takes the duals; a gait without a signature (e.g. an older file) is a primal guess only
    same = StepProblem(preset("kelly2017", nodes=12))
    assert same.signature == kelly.stats["signature"] and same.solve(warm_start=kelly).stats["warm_start"]
    unsigned = dataclasses.replace(kelly, stats={})
    assert not same.solve(warm_start=unsigned).stats["warm_start"]


@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_save_load_roundtrip(kelly, tmp_path, suffix):
    path = kelly.save(tmp_path / f"gait{suffix}")
    back = Gait.load(path)
    for name in ("t", "x", "u", "u_mid", "p", "w", "lam_x", "lam_g"):
        np.testing.assert_array_equal(getattr(back, name), getattr(kelly, name))
    assert back.summary() == kelly.summary()
    assert back.actuated == kelly.actuated and back.constraints == kelly.constraints
    np.testing.assert_allclose(back.control([0.1, 0.33]), kelly.control([0.1, 0.33]))


def test_load_rejects_other_files(tmp_path):
    with pytest.raises(ValueError, match="npz or .json"):
        Gait.load(tmp_path / "gait.txt")
    other = tmp_path / "other.json"
    other.write_text("{}")
    with pytest.raises(ValueError, match="not a saved gait"):
        Gait.load(other)


# ------------------------------------------------------------------ CLI
def test_cli_json(capsys, tmp_path):
    out_file = tmp_path / "g.npz"
    rc = main(["optimise", "--nodes", "25", "--json", "--output", str(out_file)])  # N = 25: a verified gait
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    for key in ("success", "status", "cost", "cost_u2", "iterations", "solve_time_s",
                "max_defect", "resim_error", "step_length", "duration"):
        assert key in out
    assert out["success"] is True and out["cost_u2"] == pytest.approx(2 * out["cost"])
    assert out["step_length"] == 0.5 and out["duration"] == 0.7
    assert Gait.load(out_file).summary()["cost"] == pytest.approx(out["cost"])


def test_cli_speed_frequency_and_ratio(capsys):
    rc = main(["optimise", "--nodes", "6", "--json", "--speed", "0.8", "--frequency", "1.6", "--ratio", "1.2"])
    out = json.loads(capsys.readouterr().out)
    # N = 6 is accurate per interval and tracked, though its open-loop replay is not: verified
    assert rc == 0 and out["success"] and out["reason"] is None and out["open_loop_stable"] is False
    assert out["step_length"] == pytest.approx(0.5) and out["duration"] == pytest.approx(0.625)


@pytest.mark.parametrize("argv, word", [
    (["--step-length", "1.7"], "1.7"),
    (["--duration", "-1"], "-1"),
    (["--speed", "1.0"], "--frequency"),
    (["--preset", "nope"], "nope"),
])
def test_cli_bad_input_exits_2(capsys, argv, word):
    assert main(["optimise", "--nodes", "4", *argv]) == 2
    assert word in capsys.readouterr().err



def test_blocks_change_the_solution_when_they_bind():
    # without ground clearance the seed's first try goes below the ground
    a = StepProblem(preset("seed_a", nodes=10)).solve()
    heights = _model(a).points(a.x[:, :5])
    assert min(heights[k][:, 1].min() for k in ("stance_knee", "hip", "swing_knee", "swing_foot")) < -0.01
    # a trunk limit tighter than the free optimum's trunk swing binds and costs effort
    free = StepProblem(preset("kelly2017", nodes=8)).solve()
    swing = float(np.abs(absolute_angles(free.x[:, :5])[:, 2]).max())
    cfg = preset("kelly2017", nodes=8, constraints=preset("kelly2017").constraints + ("trunk",), trunk_limit=0.5 * swing)
    tight = StepProblem(cfg).solve()
    trunk = np.abs(absolute_angles(tight.x[:, :5])[:, 2]).max()
    assert trunk == pytest.approx(0.5 * swing, abs=1e-6)
    assert tight.cost > free.cost


def test_tight_angle_and_rate_bounds_bind():
    free = StepProblem(preset("kelly2017", nodes=8)).solve()
    theta_max = float(np.abs(absolute_angles(free.x[:, :5])).max())
    rate_max = float(np.abs(absolute_angles(free.x[:, 5:])).max())
    tight = StepProblem(preset("kelly2017", nodes=8, angle_limit=0.9 * theta_max, rate_limit=0.8 * rate_max)).solve()
    theta = np.abs(absolute_angles(tight.x[:, :5])).max()
    rate = np.abs(absolute_angles(tight.x[:, 5:])).max()
    assert theta <= 0.9 * theta_max + TOL and rate <= 0.8 * rate_max + TOL
    assert theta >= 0.9 * theta_max - 1e-4 or rate >= 0.8 * rate_max - 1e-4  # at least one binds
    assert tight.cost > free.cost


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(lower=0.0), "lower"),
        (dict(lower=-1.0), "lower"),
        (dict(upper=20.0), "upper"),
        (dict(lower=1.5, upper=1.2, initial=1.3), "lower < upper"),
        (dict(lower=0.5, upper=2.0, initial=3.0), "outside"),
        (dict(initial=float("nan")), "initial"),
    ],
)
def test_ratio_design_rejects_bad_bounds(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ratio_design(**kwargs)


# ------------------------------------------------------ IPOPT options
def test_fast_solve_gives_the_same_optimum_and_iterations():
    from biped.nlpsolver import FAST_SOLVE_OPTIONS, solver_options

    fast_cfg = preset("kelly2017", nodes=10)
    assert fast_cfg.fast_solve and not preset("seed_c").fast_solve
    for warm in (False, True):
        opts = solver_options(fast_cfg, warm)
        assert all(opts[k] == v for k, v in FAST_SOLVE_OPTIONS.items())
        assert not set(FAST_SOLVE_OPTIONS) & set(solver_options(fast_cfg.with_(fast_solve=False), warm))
        assert solver_options(fast_cfg, warm, {"ipopt.mu_strategy": "adaptive"})["ipopt.mu_strategy"] == "adaptive"
    fast = StepProblem(fast_cfg).solve()
    slow = StepProblem(fast_cfg.with_(fast_solve=False)).solve()
    assert fast.cost == pytest.approx(slow.cost, rel=1e-8) and abs(fast.iterations - slow.iterations) <= 1
    assert np.max(np.abs(fast.w - slow.w)) < 1e-5
    # a warm start at another walker: the same optimum either way, in no more iterations
    fast_warm = StepProblem(fast_cfg).solve(ratio=1.1, warm_start=fast)
    slow_warm = StepProblem(fast_cfg.with_(fast_solve=False)).solve(ratio=1.1, warm_start=slow)
    assert fast_warm.stats["warm_start"] and slow_warm.stats["warm_start"]
    assert fast_warm.cost == pytest.approx(slow_warm.cost, rel=1e-7) and fast_warm.iterations == slow_warm.iterations
    with pytest.raises(ValueError, match="fast_solve"):
        preset("kelly2017", fast_solve="yes")
