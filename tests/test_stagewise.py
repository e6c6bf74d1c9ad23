"""The stage-wise step NLP of bench/stagewise.py (the fatrop experiment): same optimum as StepProblem, a layout that round-trips."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from biped.optimisation import StepProblem, preset
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from stagewise import StageLayout, StagewiseProblem, stage_nlp  # noqa: E402  (a benchmark's module, not the package's)


@pytest.fixture(scope="module")
def reference():
    """kelly2017 HS-25 solved by StepProblem (IPOPT), cold at ratio 1 and warm at ratio 1.05."""
    problem = StepProblem(preset("kelly2017"))
    cold = problem.solve()
    return problem, cold, problem.solve(ratio=1.05, warm_start=cold)


def test_layout_is_a_partition_with_the_stage_sizes():
    lay = StageLayout(25, 4)
    assert lay.nx == [25] * 26 and lay.nu == [28] * 25 + [4]
    idx = np.concatenate([lay.gather(name).ravel() for name in ("X", "A", "Z", "U", "Xm", "Um", "Am", "An")])
    assert np.array_equal(np.sort(idx), np.arange(lay.size))  # every entry in exactly one field
    assert lay.size == sum(lay.nx) + sum(lay.nu)


def test_layout_round_trip(reference):
    problem = reference[0]
    lay = StageLayout(problem.config.nodes, problem.model.n_u)
    w = np.random.default_rng(0).normal(size=problem.n_w)
    v = lay.from_step(w, problem.layout)
    assert np.array_equal(lay.to_step(v, problem.layout), w)
    assert np.array_equal(lay.from_step(lay.to_step(v, problem.layout), problem.layout), v)
    # the copies hold what they copy: Z = X_0 at every stage, An_k = A_{k+1}
    X0 = problem.layout.extract(w, "X")[0]
    assert all(np.array_equal(v[lay.index("Z", k)], X0) for k in range(26))
    A = problem.layout.extract(w, "A")
    assert all(np.array_equal(v[lay.index("An", k)], A[k + 1]) for k in range(25))


def test_stage_rows_vanish_at_the_step_problem_optimum(reference):
    """The two NLPs have the same feasible point and objective value (an independent IPOPT solution)."""
    import casadi as ca

    problem, cold, _ = reference
    built = stage_nlp(problem.config, problem.model.actuated, problem.parameters)
    nlp, lay = built["nlp"], built["layout"]
    P = problem.parameter_vector()
    v = lay.from_step(cold.w, problem.layout)
    g, f = (np.asarray(x).ravel() for x in ca.Function("gf", [nlp["x"], nlp["p"]], [nlp["g"], nlp["f"]])(v, P))
    assert np.max(np.maximum(built["lbg"] - g, g - built["ubg"])) < 1e-7
    assert np.all(v >= built["lbx"] - 1e-9) and np.all(v <= built["ubx"] + 1e-9)
    assert abs(f[0] - cold.cost) < 1e-10 * cold.cost
    assert sum(built["dims"]["ng"]) + sum(lay.nx[1:]) == len(g)


def test_fatrop_reaches_the_same_optimum_cold_and_warm(reference):
    _, cold, warm = reference
    sp = StagewiseProblem("kelly2017", solver="fatrop")
    gait = sp.solve()
    # fatrop stops at tol 1e-6 with dual infeasibility just below it: the cost agrees
    # to 1e-10, the states to a few 1e-5 (measured 2.3e-5), the torques to ~1e-3 N m
    assert gait.success, gait.reason
    assert abs(gait.cost - cold.cost) < 1e-6 * cold.cost
    assert np.max(np.abs(gait.x - cold.x)) < 1e-4
    again = sp.solve(ratio=1.05, warm_start=gait)
    assert again.success and again.stats["warm_start"]
    assert abs(again.cost - warm.cost) < 1e-6 * warm.cost
    assert np.max(np.abs(again.x - warm.x)) < 1e-4


def test_ipopt_on_the_stage_nlp_takes_the_same_path(reference):
    _, cold, _ = reference
    gait = StagewiseProblem("kelly2017", solver="ipopt").solve()
    assert gait.success
    assert abs(gait.cost - cold.cost) < 1e-9 * cold.cost
    assert np.max(np.abs(gait.x - cold.x)) < 1e-8
    assert gait.iterations == cold.iterations  # same iterates: the rows are linear combinations


def test_unsupported_configurations_and_warm_starts_are_refused(reference):
    with pytest.raises(ValueError, match="method 'trapezoidal'"):
        StagewiseProblem(preset("kelly2017", method="trapezoidal"))
    with pytest.raises(ValueError, match="solver must be one of"):
        StagewiseProblem("kelly2017", solver="snopt")
    sp = StagewiseProblem(preset("kelly2017", nodes=10), solver="ipopt")
    with pytest.raises(ValueError, match="warm_start must be a gait solved by this StagewiseProblem"):
        sp.solve(warm_start=reference[1])


def test_compressed_form_has_the_same_optimum(reference):
    """Midpoint states eliminated (the Hermite interpolant): same cost and states, 10 fewer controls per stage."""
    _, cold, _ = reference
    sp = StagewiseProblem("kelly2017", solver="ipopt", compressed=True)
    assert sp.dims["nu"][0] == 18 and sp.n_w == 1354 - 250
    gait = sp.solve()
    assert gait.success
    assert abs(gait.cost - cold.cost) < 1e-9 * cold.cost
    assert np.max(np.abs(gait.x - cold.x)) < 1e-8
    assert np.max(np.abs(gait.u_mid - cold.u_mid)) < 1e-6
    # the midpoint states the gait reports are the interpolant's, equal to the separated form's variables
    Xm = sp.reference.layout.extract(gait.w, "Xm")
    assert np.max(np.abs(Xm - sp.reference.layout.extract(cold.w, "Xm"))) < 1e-8


def test_a_failed_fatrop_solve_is_reported_not_verified():
    """An iteration limit: fatrop's flag as the status, not converged, not a result; check=True raises."""
    from biped.optimisation import OptimisationError

    sp = StagewiseProblem(preset("kelly2017", nodes=10, max_iter=3), solver="fatrop")
    gait = sp.solve(check=False)
    assert gait.status == "MaxIterExceeded" and not gait.converged
    assert not gait.success and gait.reason == "not_converged"
    with pytest.raises(OptimisationError, match=r"fatrop status 'MaxIterExceeded' after \d+ iterations"):
        sp.solve()


def test_bad_config_is_a_one_line_error():
    with pytest.raises(ValueError, match="config must be a StepConfig or a preset name, got 42"):
        StagewiseProblem(42)


def test_fatrop_refuses_a_mesh_it_was_measured_to_hang_on():
    with pytest.raises(ValueError, match="nodes=50"):
        StagewiseProblem(preset("kelly2017", nodes=50), solver="fatrop")
