"""Tests of the gear ratio as a design variable (biped.codesign.ratio_gear_design, the joule cost, motor_torque).

The kelly2017 walker (HS-25) under the ``joule`` cost with RABBIT's motors:
the rotor inertia ``G² J_m`` enters the dynamics and the copper loss
``Σ∫(u/(G k_t))² R dt`` falls with ``G``, so the optimum in ``G`` is
interior.  Every claim is checked against quantities computed here
independently (the parameter vector by hand, the Joule integral by numpy
from the gait's torques and the designed ``G``, neighbouring fixed designs
solved as ordinary step problems).
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from biped.cli import main
from biped.codesign import CodesignProblem, codesign, ratio_gear_design, with_motor
from biped.energetics import gait_costs, quadrature_samples
from biped.multispeed import multispeed_codesign
from biped.optimisation import StepProblem, preset
from biped.params import GEAR_BOUNDS, PARAM_NAMES, Motor, Params, check_gear_bounds, joint_gear_ratios

CONFIG = preset("kelly2017", cost="joule")


@pytest.fixture(scope="module")
def gear_result():
    return codesign(CONFIG, design_gear=True, starts=())


def test_design_puts_the_reflected_inertia_in_the_parameter_vector():
    base = Params.default()
    m = Motor.rabbit()
    d = ratio_gear_design(base, lower=0.5, upper=2.0)
    assert d.names == ("ratio", "gear")
    v = d.vector([1.3, 70.0])
    named = dict(zip(PARAM_NAMES, v))
    assert named["J_k"] == pytest.approx(70.0**2 * 3.32e-4, rel=1e-12)
    assert named["J_h"] == pytest.approx(70.0**2 * m.rotor_inertia, rel=1e-12)
    # the legs are those of the ratio rule
    legs = base.with_ratio(1.3).vector()
    assert np.allclose(v[:13], legs[:13], rtol=1e-12)
    # the nominal design is the nominal walker with RABBIT's motors (0.83 kg m^2 each)
    nominal = d.params(d.initial)
    assert nominal == with_motor(base, 50.0)
    assert nominal.J_k == pytest.approx(0.83, rel=1e-12)


def test_gear_bounds_and_initial_are_checked():
    assert check_gear_bounds(GEAR_BOUNDS) == (10.0, 200.0)
    with pytest.raises(ValueError, match=r"\[5, 2\]"):
        check_gear_bounds([5, 2])
    with pytest.raises(ValueError, match="gear_initial=300"):
        ratio_gear_design(gear_bounds=(10, 200), gear_initial=300)
    with pytest.raises(ValueError, match="gear bounds"):
        codesign(CONFIG, design_gear=True, gear_bounds=(0.0, 10.0))


def test_gear_is_read_back_from_the_rotor_inertia():
    m = Motor.rabbit()
    assert joint_gear_ratios(with_motor(Params.default(), 73.0)) == pytest.approx([73.0] * 5, rel=1e-12)
    assert joint_gear_ratios(Params.default()) == pytest.approx([m.gear_ratio] * 5)  # no rotors: G = 50


def test_gear_codesign_is_an_interior_verified_optimum(gear_result):
    r = gear_result
    assert r.success, r.reason
    assert r.gear is not None and r.gear_bound is None and r.bound is None
    lo, hi = GEAR_BOUNDS
    assert lo < r.gear < hi
    assert r.nominal_gear == 50.0
    assert r.cost < r.cost_fixed  # the nominal design (G = 50, r = 1) is feasible for the co-design
    assert r.gait.p[PARAM_NAMES.index("J_h")] == pytest.approx(r.gear**2 * Motor.rabbit().rotor_inertia, rel=1e-9)
    s = r.summary()
    assert s["gear"] == r.gear and s["local_optima"][0]["gear"] == pytest.approx(r.gear)


def test_joule_cost_recomputed_with_the_designed_gear(gear_result):
    g, m = gear_result.gait, Motor.rabbit()
    w, u, _ = quadrature_samples(g)
    joule = float(w @ ((u / (gear_result.gear * m.torque_constant)) ** 2).sum(axis=1)) * m.resistance
    assert g.stats["costs"]["joule"] == pytest.approx(joule, rel=1e-9)
    assert gait_costs(g)["joule"] == pytest.approx(joule, rel=1e-9)
    assert g.cost == pytest.approx(joule, rel=1e-6)  # the objective is the Joule loss itself


@pytest.mark.parametrize("field, factor, cost_factor", [("resistance", 3.0, 3.0), ("torque_constant", 2.0, 0.25)])
def test_motor_constants_scale_the_joule_cost_not_its_optimum(monkeypatch, gear_result, field, factor, cost_factor):
    # RABBIT's k_t and R are placeholders (biped.params.Motor.rabbit): the Joule cost is R / k_t^2 times
    # a function of the design, so changing them must scale J* and leave (r*, G*) where they are
    import biped.codesign
    import biped.costs

    motor = biped.costs._MOTOR
    monkeypatch.setattr(biped.costs, "_MOTOR", dataclasses.replace(motor, **{field: getattr(motor, field) * factor}))
    caches = (biped.codesign._codesign_problem, biped.codesign._step_problem)
    for c in caches:
        c.cache_clear()  # the compiled problems hold the old constants
    try:
        r = codesign(CONFIG, design_gear=True, starts=())
    finally:
        for c in caches:
            c.cache_clear()
    assert r.success, r.reason
    assert r.cost == pytest.approx(gear_result.cost * cost_factor, rel=1e-6)
    assert r.ratio == pytest.approx(gear_result.ratio, abs=1e-5)
    assert r.gear == pytest.approx(gear_result.gear, rel=1e-5)


@pytest.mark.parametrize("factor", [0.8, 1.25])
def test_neighbouring_gears_cost_more(gear_result, factor):
    r = gear_result
    walker = with_motor(Params.default().with_ratio(r.ratio), r.gear * factor)
    g = StepProblem(CONFIG).solve(params=walker, warm_start=r.gait)
    assert g.success, g.reason
    assert g.cost > r.cost * (1 + 1e-4)


def test_motor_torque_limit_moves_with_the_gear(gear_result):
    # joint limit 20 N m at G = 50 is 0.4 N m at the motor (the free optimum needs 0.73 N m);
    # torque_bounds is dropped (it ignores G)
    cons = tuple(c for c in CONFIG.constraints if c != "torque_bounds") + ("motor_torque",)
    r = codesign(CONFIG.with_(constraints=cons, torque_limit=20.0), design_gear=True, starts=())
    assert r.success, r.reason
    free = gear_result
    assert np.abs(np.vstack([free.gait.u, free.gait.u_mid])).max() / free.gear > 0.5
    for u in (r.gait.u, r.gait.u_mid):  # nodes and Hermite-Simpson midpoints
        assert np.abs(u).max() / r.gear <= 20.0 / 50.0 * (1 + 1e-6)
    assert np.abs(r.gait.u).max() / r.gear == pytest.approx(0.4, rel=1e-4)  # active
    assert r.cost > free.cost * (1 + 1e-3)  # and it costs


def test_multispeed_with_one_speed_is_the_single_gear_codesign(gear_result):
    multi = multispeed_codesign(CONFIG, [0.5 / 0.7], step_length=0.5, compare=False, design_gear=True)
    assert multi.success
    assert multi.ratio == pytest.approx(gear_result.ratio, abs=1e-5)
    assert multi.gear == pytest.approx(gear_result.gear, rel=1e-5)
    assert multi.cost == pytest.approx(gear_result.cost, rel=1e-6)


def test_codesign_problem_without_gear_rejects_design_gear():
    problem = CodesignProblem(CONFIG)
    with pytest.raises(ValueError, match="gear_bounds"):
        codesign(CONFIG, problem=problem, design_gear=True)
    with pytest.raises(ValueError, match=r"\(ratio, gear\)|give a ratio"):
        codesign(CONFIG, problem=problem, starts=[(1.0, 60.0)])


def test_cli_design_gear_json(capsys):
    rc = main(["codesign", "--cost", "joule", "--design-gear", "--starts", "1.0", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["success"]
    assert GEAR_BOUNDS[0] < out["gear"] < GEAR_BOUNDS[1] and out["gear_bounds"] == list(GEAR_BOUNDS)
    assert out["nominal_gear"] == 50.0 and out["local_optima"][0]["gear"] == pytest.approx(out["gear"])


@pytest.mark.parametrize("argv, match", [
    (["codesign", "--gear-bounds", "10", "100"], "--gear-bounds needs --design-gear"),
    (["codesign", "--design-gear", "--gear-bounds", "50", "20"], "--gear-bounds"),
])
def test_cli_bad_gear_options(capsys, argv, match):
    assert main(argv) == 2
    assert match in capsys.readouterr().err


def test_cli_human_metabolic_codesign_reports_the_ratio_and_its_local_optima(capsys):
    rc = main(["codesign", "--preset", "human", "--cost", "metabolic", "--starts", "0.7", "--prune-starts", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc in (0, 1)  # 1: not verified (the JSON says why)
    assert out["inputs"]["walker"] == "human" and out["inputs"]["cost"] == "metabolic"
    assert 0.5 <= out["ratio"] <= 2.0 and out["local_optima"]
    assert out["local_optima"][0]["ratio"] == pytest.approx(out["ratio"])
    assert out["local_optima"][0]["cost"] == pytest.approx(out["cost"])
    assert out["converged_attempts"] >= 1 and 1 <= len(out["starts"]) <= 2  # 0.7 pruned if already passed
    assert out["gear"] is None


def test_multispeed_shares_the_gear_and_reports_each_speeds_own():
    multi = multispeed_codesign(CONFIG, [0.6, 0.8], design_gear=True, nodes=10)
    assert multi.gaits[0].design["gear"] == pytest.approx(multi.gaits[1].design["gear"], abs=1e-8)  # shared
    assert GEAR_BOUNDS[0] < multi.gear < GEAR_BOUNDS[1]
    assert all(GEAR_BOUNDS[0] <= row["gear_own"] <= GEAR_BOUNDS[1] for row in multi.per_speed)
    assert multi.summary()["gear"] == multi.gear
