"""The energetics chapter's committed data (bench/energetics_book.py) against a fresh computation.

The study takes minutes, so the chapter reads it from ``book/_data/``; these
tests check that the files are complete and consistent, and rerun one row
(the torque-squared co-design of the human walker at 1.12 m/s, leg rule,
about 10 s) against its stored values.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from biped.codesign import SAME_OPTIMUM_TOL, bound_status
from biped.humanstudy import HUMAN_COSTS, MASS_RULES, SPEEDS, read_rows
from biped.ratiotable import human_step_at, optimum, walker_config

DATA = Path(__file__).resolve().parents[1] / "book" / "_data"


@pytest.fixture(scope="module")
def optima():
    return read_rows(DATA / "energetics_optima.csv")


def _row(rows, walker, cost, rule, speed=None):
    found = [r for r in rows if (r["walker"], r["cost"], r["mass_rule"]) == (walker, cost, rule)
             and (speed is None or math.isclose(r["speed"], speed, rel_tol=1e-9))]
    assert len(found) == 1, f"{len(found)} rows for {walker}/{cost}/{rule}/{speed}"
    return found[0]


def test_every_cost_rule_and_speed_is_in_the_table(optima):
    for v in SPEEDS:
        for cost in HUMAN_COSTS:
            for rule in MASS_RULES:
                _row(optima, "human", cost, rule, v)
    for rule in MASS_RULES:
        _row(optima, "robot", "joule", rule)
    assert len(optima) == len(SPEEDS) * len(HUMAN_COSTS) * len(MASS_RULES) + len(MASS_RULES)


def test_rows_are_consistent(optima):
    for r in optima:
        assert 0.5 <= r["ratio"] <= 2.0
        assert r["where"] == (bound_status(r["ratio"], (0.5, 2.0)) or "interior")
        # the co-design starts at the nominal optimum; where no start improves on it the
        # reported local optimum may be slightly worse (a flat curve), never by much
        assert r["cost_opt"] <= r["cost_nominal"] * 1.01
        assert math.isclose(r["loss_nominal"], r["cost_nominal"] / r["cost_opt"] - 1, rel_tol=1e-5, abs_tol=1e-6)  # costs stored to 7 digits
        assert 0 <= r["verified_solves"] <= r["converged"] <= r["solves"]
        assert r["local_optima"] >= 1
        # the reported optimum is one of the listed local optima (cheapest first, merged within
        # codesign.SAME_OPTIMUM_TOL); codesign prefers a verified gait, so a cheaper one is listed
        # only when the reported optimum is verified
        listed = [tuple(float(x) for x in item.split(":")) for item in r["optima"].split("; ")]
        assert any(abs(ri - r["ratio"]) < 1e-3 and math.isclose(ci, r["cost_opt"], rel_tol=SAME_OPTIMUM_TOL)
                   for ri, ci in listed), f"{r['optima']} does not list the optimum {r['ratio']}:{r['cost_opt']}"
        assert listed[0][1] >= r["cost_opt"] * (1 - SAME_OPTIMUM_TOL) or r["verified"]


def _levels(row):
    # "50: 5/6; 100: 2/2" -> [(50, 5, 6), (100, 2, 2)]
    return [(int(n), *map(int, vs.split("/"))) for n, vs in (m.split(": ") for m in row["meshes"].split("; "))]


def test_every_chapter_solve_is_verified_on_the_mesh_it_reports(optima):
    # the target of issue 12: 100 % of the chapter's solves converged and verified
    for r in optima:
        assert r["verified"] and r["nominal_verified"], (r["walker"], r["cost"], r["mass_rule"], r["speed"])
        assert r["verified_solves"] == r["converged"] == r["solves"] >= 1, r["meshes"]
    curves = json.loads((DATA / "energetics_curves.json").read_text())
    assert all(c["verified_solves"] == c["solves"] and all(c["verified"]) for c in curves)
    assert all(r["verified"] for r in read_rows(DATA / "energetics_cadence.csv"))
    assert all(r["verified"] and r["success"] for r in read_rows(DATA / "energetics_multispeed.csv"))
    assert all(r["verified"] and r["verified_solves"] == r["solves"] for r in read_rows(DATA / "energetics_gear.csv"))


def test_mesh_columns_are_consistent(optima):
    preset_nodes = {"human": 50, "robot": 25}
    for r in optima:
        levels = _levels(r)
        # refinement starts on the preset's mesh, doubles, and reports the last mesh
        assert levels[0][0] == preset_nodes[r["walker"]]
        assert [n for n, _, _ in levels] == [levels[0][0] * 2**k for k in range(len(levels))]
        assert levels[-1][0] == r["nodes"] and levels[-1][1:] == (r["verified_solves"], r["solves"])
        # on a refined mesh: the nominal start afresh and one solve per distinct coarse optimum
        assert all(0 <= v <= n for _, v, n in levels) and r["solves"] <= r["starts"] + 1


def test_gear_rows_compare_three_designs():
    from biped.params import GEAR_BOUNDS

    rows = read_rows(DATA / "energetics_gear.csv")
    assert {(r["design"], r["mass_rule"]) for r in rows} == {
        (d, rule) for d in ("nominal", "ratio", "ratio+gear") for rule in MASS_RULES}
    for rule in MASS_RULES:
        nominal, alone, both = (next(r for r in rows if (r["design"], r["mass_rule"]) == (d, rule))
                                for d in ("nominal", "ratio", "ratio+gear"))
        assert (nominal["ratio"], nominal["gear"]) == (1.0, 50.0) and alone["gear"] == 50.0
        # each design has the previous one inside its feasible set
        assert both["joule"] <= alone["joule"] * (1 + 1e-6) and alone["joule"] <= nominal["joule"] * (1 + 1e-6)
        assert GEAR_BOUNDS[0] <= both["gear"] <= GEAR_BOUNDS[1] and 0.5 <= both["ratio"] <= 2.0
        assert both["where"] == (bound_status(both["ratio"], (0.5, 2.0)) or "interior")
        assert both["gear_where"] == (bound_status(both["gear"], GEAR_BOUNDS) or "interior")
        for r in (alone, both):
            assert math.isclose(r["saving"], 1 - r["joule"] / nominal["joule"], rel_tol=1e-5, abs_tol=1e-7)
            # the joint torque the motors allow scales with the gear (motor_torque: 100 N m at G = 50)
            assert math.isclose(r["u_limit"], 100.0 * r["gear"] / 50.0, rel_tol=1e-6)


def test_human_rows_walk_the_human_step(optima):
    # s / L = (v / sqrt(g L))^0.42 with Winter's leg 0.53 H, written out here
    L = 0.53 * 1.75
    for r in optima:
        if r["walker"] == "human":
            assert math.isclose(r["step_length"], L * (r["speed"] / math.sqrt(9.81 * L)) ** 0.42, rel_tol=1e-6)
            assert math.isclose(r["duration"], r["step_length"] / r["speed"], rel_tol=1e-6)
            assert math.isclose(r["nominal_ratio"], 0.285 / 0.245, rel_tol=1e-6)


def test_curves_cover_the_interval_and_match_the_table(optima):
    curves = json.loads((DATA / "energetics_curves.json").read_text())
    assert {(c["walker"], c["cost"], c["mass_rule"]) for c in curves} == (
        {("human", c, rule) for c in HUMAN_COSTS for rule in MASS_RULES}
        | {("robot", "joule", rule) for rule in MASS_RULES})
    for c in curves:
        assert c["ratio"][0] == 0.5 and c["ratio"][-1] == 2.0 and 1.0 in c["ratio"]
        finite = [x for x in c["J"] if math.isfinite(x)]
        # the refined minimum is no worse than the grid's best point
        assert c["cost_opt"] <= min(finite) * (1 + 1e-9)
        assert 0 <= c["verified_solves"] <= c["converged_solves"] <= c["solves"]


def test_cadence_rows_compare_with_the_human_relation():
    rows = read_rows(DATA / "energetics_cadence.csv")
    L = 0.53 * 1.75
    assert {(r["cost"], r["speed"]) for r in rows} == {(c, v) for c in HUMAN_COSTS for v in SPEEDS}
    for r in rows:
        assert math.isclose(r["human_step_length"], L * (r["speed"] / math.sqrt(9.81 * L)) ** 0.42, rel_tol=1e-6)
        assert math.isclose(r["cadence"], 60 * r["speed"] / r["step_length"], rel_tol=1e-5)
        assert 0.25 - 1e-6 <= r["duration"] <= 1.5 + 1e-6


def test_multispeed_rows_share_one_ratio():
    rows = read_rows(DATA / "energetics_multispeed.csv")
    groups = {(r["cost"], r["mass_rule"]) for r in rows}
    assert {rule for _, rule in groups} == set(MASS_RULES)
    for cost, rule in groups:
        rr = [r for r in rows if (r["cost"], r["mass_rule"]) == (cost, rule)]
        assert sorted(r["speed"] for r in rr) == pytest.approx(sorted(SPEEDS))
        assert len({r["ratio_shared"] for r in rr}) == 1
        for r in rr:
            assert math.isclose(r["loss"], r["cost_shared"] / r["cost_own"] - 1, rel_tol=1e-5, abs_tol=1e-6)  # costs stored to 7 digits


def test_meta_names_the_command_and_commit():
    meta = json.loads((DATA / "energetics_meta.json").read_text())
    for part in ("optima", "curves", "cadence", "multispeed", "gear"):
        assert meta[part]["command"].startswith("PYTHONPATH=$PWD python bench/energetics_book.py")
        assert len(meta[part]["commit"]) == 40


def test_one_row_recomputed_matches_the_data(optima):
    stored = _row(optima, "human", "torque_squared", "leg", 1.12)
    live = optimum("human", "torque_squared", "leg", 1.12)
    assert live["where"] == stored["where"]
    assert abs(live["ratio"] - stored["ratio"]) < 1e-3
    assert math.isclose(live["cost_opt"], stored["cost_opt"], rel_tol=1e-4)
    assert math.isclose(live["cost_nominal"], stored["cost_nominal"], rel_tol=1e-4)
    assert (live["solves"], live["converged"], live["verified_solves"], live["nodes"], live["meshes"]) == (
        stored["solves"], stored["converged"], stored["verified_solves"], stored["nodes"], stored["meshes"])


def test_bad_input_names_the_value(tmp_path):
    with pytest.raises(ValueError, match="unknown walker 'cat'"):
        walker_config("cat", "metabolic")
    with pytest.raises(ValueError, match="missing.csv"):
        read_rows(tmp_path / "missing.csv")
    with pytest.raises(ValueError, match="walking speed"):
        human_step_at(-1.0)


def test_the_row_agrees_with_the_package_ratio_table(optima):
    # biped.ratiotable.table_case (the package's table) shares the chapter's co-design (one home, _case);
    # its own columns must still give the stored row
    from biped.ratiotable import table_case

    stored = _row(optima, "human", "torque_squared", "leg", 1.12)
    row = table_case("torque_squared", "leg", "fixed", 1.12, prune_starts=False)
    assert row["where"] == stored["where"]
    assert abs(row["ratio"] - stored["ratio"]) < 1e-3
    assert math.isclose(row["objective"], stored["cost_opt"], rel_tol=1e-4)
    assert math.isclose(row["objective_human"], stored["cost_nominal"], rel_tol=1e-4)
