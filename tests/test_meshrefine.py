"""Tests of the mesh refinement (biped/meshrefine.py) and of ``codesign(refine_mesh=True)``.

kelly2017 on 4 Hermite-Simpson intervals is converged but rejected as
``inaccurate_mesh`` (biped.verification's calibration table); on 8 it is
verified under the leg rule, whose co-design optimum is interior (r* ~ 0.79).
Both are cheap, so the refined results are compared with solves made
directly (cold) on the fine mesh and with a fine sweep.
"""

from __future__ import annotations

import math

import pytest

from biped.codesign import FixedRatioSolver, codesign, codesign_sweep
from biped.meshrefine import MAX_INTERVALS, check_max_intervals, finer_mesh, refine_gait
from biped.optimisation import StepProblem, preset

COARSE, FINE = 4, 8


@pytest.fixture(scope="module")
def coarse_gait():
    gait = StepProblem(preset("kelly2017", nodes=COARSE)).solve(check=False)
    assert gait.converged and gait.reason == "inaccurate_mesh", gait.reason  # the premise of this module
    return gait


@pytest.fixture(scope="module")
def refined_leg():
    return codesign("kelly2017", nodes=COARSE, scaling="leg", refine_mesh=True)


def test_finer_mesh_doubles_up_to_the_limit():
    assert [finer_mesh(n, 100) for n in (25, 50, 51)] == [50, 100, None]
    assert MAX_INTERVALS == 200


@pytest.mark.parametrize("bad", [1, 2.5, True, "100"])
def test_bad_max_intervals_is_named(bad):
    with pytest.raises(ValueError, match="max_intervals"):
        check_max_intervals(bad)


def test_max_intervals_below_the_mesh_is_named():
    with pytest.raises(ValueError, match=r"max_intervals \(20\) is below the problem's 25"):
        check_max_intervals(20, 25)


def test_a_gait_rejected_on_4_intervals_is_verified_on_8(coarse_gait):
    fine = refine_gait(lambda n, g: StepProblem(preset("kelly2017", nodes=n)).solve(warm_start=g, check=False),
                       coarse_gait)
    assert fine.nodes == FINE and fine.success
    assert fine.stats["meshes"] == ((COARSE, "inaccurate_mesh"), (FINE, "verified"))
    # the same optimum as a cold solve on the fine mesh (computed independently)
    cold = StepProblem(preset("kelly2017", nodes=FINE)).solve()
    assert fine.cost == pytest.approx(cold.cost, rel=1e-6)


def test_refinement_stops_at_max_intervals(coarse_gait):
    calls = []
    out = refine_gait(lambda n, g: calls.append(n) or g, coarse_gait, max_intervals=7)
    assert calls == [] and out.nodes == COARSE and out.reason == "inaccurate_mesh"


def test_a_verified_gait_is_not_solved_again():
    gait = StepProblem(preset("kelly2017", nodes=FINE)).solve()
    out = refine_gait(lambda n, g: pytest.fail("solved again"), gait)
    assert out.stats["meshes"] == ((FINE, "verified"),) and out.cost == gait.cost


def test_codesign_refines_the_whole_result_onto_one_mesh(refined_leg):
    r = refined_leg
    assert r.success and r.nodes == FINE
    assert r.gait.nodes == r.gait_fixed.nodes == FINE
    coarse, fine = r.meshes
    assert coarse[0] == COARSE and coarse[3] < coarse[1]  # some coarse solve was rejected
    assert fine[0] == FINE and fine[1] == fine[3] >= 1  # every fine solve verified
    assert all(g.nodes == FINE and g.success for g in r.attempts)
    assert r.gait.stats["meshes"][-1] == (FINE, "verified")
    assert r.summary()["nodes"] == FINE


def test_refined_optimum_is_reoptimised_not_rechecked(refined_leg):
    # the co-design run directly on 8 intervals (cold starts) reaches the same interior optimum
    direct = codesign("kelly2017", nodes=FINE, scaling="leg")
    assert direct.success and direct.bound is None
    assert refined_leg.bound is None
    assert refined_leg.ratio == pytest.approx(direct.ratio, abs=1e-4)
    assert refined_leg.cost == pytest.approx(direct.cost, rel=1e-6)
    # and the coarse optimum's ratio is a different number: the refinement moved the design
    coarse = codesign("kelly2017", nodes=COARSE, scaling="leg")
    assert abs(coarse.ratio - refined_leg.ratio) > 1e-3


def test_refined_optimum_agrees_with_a_fine_sweep(refined_leg):
    sweep, best = codesign_sweep("kelly2017", points=7, ratio_bounds=(0.5, 1.1), scaling="leg", nodes=FINE,
                                 progress=False, refine=True)
    assert best.success
    # the bounded scalar search's xtol is 1e-4 in the ratio
    assert refined_leg.ratio == pytest.approx(best.ratio, abs=2e-3)
    assert refined_leg.cost <= best.cost * (1 + 1e-6)


def test_sweep_points_are_refined_and_continue_on_the_coarse_mesh():
    solver = FixedRatioSolver("kelly2017", "leg", nodes=COARSE, refine_mesh=True)
    point = solver(0.8, None)
    assert point.success and point.data.nodes == FINE
    assert point.warm.nodes == COARSE  # the next sweep point starts from the coarse gait
    cold = FixedRatioSolver("kelly2017", "leg", nodes=FINE).solve(0.8)
    assert point.cost == pytest.approx(cold.cost, rel=1e-6)
    assert not math.isclose(point.cost, point.warm.cost, rel_tol=1e-6)


def test_codesign_without_refinement_keeps_its_mesh():
    r = codesign("kelly2017", nodes=COARSE, scaling="leg", starts=())
    assert r.nodes == COARSE and len(r.meshes) == 1 and r.reason == "inaccurate_mesh"
