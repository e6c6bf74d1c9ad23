"""Tests of the ratio x speed co-design map (biped.sweep.sweep_map, sweep_grid, MapResult).

The driver is tested on analytic solvers (expected numbers computed here);
the committed map of the co-design chapter (book/_data/map2d.csv, written by
bench/map2d.py) is checked for shape and consistency, and a slice of it is
re-solved with the real step problem.
"""

from __future__ import annotations

import csv
import functools
import json
import math
from pathlib import Path

import numpy as np
import pytest

from biped.steps import human_step
from biped.sweep import (MAP_CSV_COLUMNS, InProcessExecutor, MapResult, PointSolution, map_step, sweep_grid,
                         sweep_map)

DATA = Path(__file__).resolve().parents[1] / "book" / "_data"


class _Bowl:
    """Picklable solver: cost ``a (r - r0)^2 + c``; records the warm starts it was given."""

    def __init__(self, r0: float, a: float = 2.0, c: float = 1.0) -> None:
        self.r0, self.a, self.c = r0, a, c
        self.warms: list[object] = []

    def __call__(self, r: float, warm):
        self.warms.append(warm)
        return PointSolution(r, self.a * (r - self.r0) ** 2 + self.c, True, warm=("at", r), converged=True)


def test_sweep_grid_solves_every_factory_up_and_down():
    grid = np.array([0.5, 1.0, 1.5, 2.0])
    centres = (0.8, 1.2, 1.9)
    res = sweep_grid([functools.partial(_Bowl, r0) for r0 in centres], grid, executor=InProcessExecutor(),
                     progress=False)
    assert len(res) == 3
    for s, r0 in zip(res, centres):
        expected = 2.0 * (grid - r0) ** 2 + 1.0
        np.testing.assert_allclose(s.cost_up, expected, rtol=0, atol=1e-15)
        np.testing.assert_allclose(s.cost_down, expected, rtol=0, atol=1e-15)
        assert s.best_ratio == grid[np.argmin(np.abs(grid - r0))]


def test_map_result_arrays_and_csv(tmp_path):
    grid, speeds = np.array([0.5, 1.0, 2.0]), np.array([0.6, 0.8])
    sweeps = sweep_grid([functools.partial(_Bowl, 1.0, c=v) for v in speeds], grid, executor=InProcessExecutor(),
                        progress=False)
    res = MapResult(grid, speeds, tuple(sweeps), ((0.4, 0.4 / 0.6), (0.5, 0.5 / 0.8)))
    expected = np.array([[2.0 * (r - 1.0) ** 2 + v for r in grid] for v in speeds])
    np.testing.assert_allclose(res.cost, expected, rtol=0, atol=1e-15)
    assert res.cost.shape == (2, 3) and res.verified.all()
    assert res.best_ratio.tolist() == [1.0, 1.0]
    text = res.to_csv(tmp_path / "m.csv")
    rows = list(csv.DictReader(text.splitlines()))
    assert list(rows[0]) == list(MAP_CSV_COLUMNS) and len(rows) == 6
    assert [float(r["speed"]) for r in rows] == [0.6] * 3 + [0.8] * 3
    assert math.isclose(float(rows[4]["duration"]), 0.625) and rows[4]["success"] == "True"
    assert (tmp_path / "m.csv").read_text() == text


def test_map_step_rules():
    h = map_step(0.8, "human", 0.5, 0.8)
    assert (h.step_length, h.duration) == (human_step(0.8).step_length, human_step(0.8).duration)
    c = map_step(0.8, "cadence", 0.5, 0.8)
    assert c.step_length == 0.5 and math.isclose(c.duration, 0.625)
    with pytest.raises(ValueError, match="step_rule must be one of"):
        map_step(0.8, "free", 0.5, 0.8)
    with pytest.raises(ValueError, match="walking speed"):
        map_step(-1.0, "cadence", 0.5, 0.8)


@pytest.mark.parametrize("kwargs, match", [
    ({"speeds": [0.8, 0.6]}, "speeds must be strictly increasing"),
    ({"speeds": [0.6, float("nan")]}, "speeds must be finite"),
    ({"ratios": [1.0]}, "at least 2"),
    ({"step_rule": "stride"}, "step_rule must be one of"),
    ({"config": 3}, "config must be a StepConfig or a preset name"),
    ({"executor": InProcessExecutor(), "workers": 2}, "not both"),
])
def test_sweep_map_bad_input(kwargs, match):
    args = {"config": "kelly2017", "ratios": [0.5, 1.0], "speeds": [0.6, 0.8], **kwargs}
    with pytest.raises(ValueError, match=match):
        sweep_map(args.pop("config"), args.pop("ratios"), args.pop("speeds"), progress=False, **args)


# ----------------------------------------------------------- committed data
def _committed():
    rows = list(csv.DictReader((DATA / "map2d.csv").read_text().splitlines()))
    meta = json.loads((DATA / "map2d_meta.json").read_text())
    return rows, meta


def test_committed_map_is_complete_and_consistent():
    rows, meta = _committed()
    ratios, speeds = meta["inputs"]["ratios"], meta["inputs"]["speeds"]
    assert len(ratios) >= 16 and len(speeds) >= 8, "the chapter promises at least 16 ratios x 8 speeds"
    assert len(rows) == len(ratios) * len(speeds)
    for j, v in enumerate(speeds):
        for i, r in enumerate(ratios):
            row = rows[j * len(ratios) + i]
            assert math.isclose(float(row["speed"]), v) and math.isclose(float(row["ratio"]), r)
            step = human_step(v, leg_length=0.8)
            assert math.isclose(float(row["step_length"]), step.step_length, rel_tol=1e-12)
            assert math.isclose(float(row["duration"]), step.duration, rel_tol=1e-12)
            if row["cost"]:
                assert math.isclose(float(row["cost"]), min(float(row[c]) for c in ("cost_up", "cost_down")
                                                             if row[c]), rel_tol=1e-15)
            # a verified point has no reason, any other point says why
            assert (row["success"] == "True") == (row["reason"] == "")
    gaits = json.loads((DATA / "map2d_gaits.json").read_text())
    assert gaits["ratios"] == ratios and gaits["speeds"] == speeds
    for j, row in enumerate(gaits["points"]):
        for i, drawn in enumerate(row):
            csv_row = rows[j * len(ratios) + i]
            assert (drawn is None) == (csv_row["cost"] == ""), "a drawing for every converged point, only those"
            if drawn is not None:
                assert math.isclose(drawn["T"], float(csv_row["duration"]), abs_tol=1e-4)
                assert len(drawn["u"]) == 4 and len(drawn["poses"][0]) == 12


def test_a_slice_of_the_committed_map_resolves():
    """Re-solve the whole ratio sweep at one speed: the committed costs and verdicts, to 1e-6.

    The whole grid, not a subset: along a coarser grid the warm starts differ, and the step problem
    has neighbouring local optima (the branches differ at many points), so a subset may end on
    another one.
    """
    rows, meta = _committed()
    inputs = meta["inputs"]
    # a row whose branches both started cold only: re-solved alone (no speed neighbours) it must be the same
    cold = [v for v in inputs["speeds"]
            if all(s["branch_starts"] == ["cold"] for s in meta["seeds"] if math.isclose(s["speed"], v))]
    assert len(meta["seeds"]) == 2 * len(inputs["speeds"]) and cold, "no row of the map started cold only"
    ratios, v = inputs["ratios"], cold[0]
    res = sweep_map(inputs["preset"], ratios, [v], scaling=inputs["scaling"], step_rule=inputs["step_rule"],
                    inertia_rule=inputs["inertia_rule"], nodes=inputs["nodes"], progress=False)
    stored = [x for x in rows if math.isclose(float(x["speed"]), v)]
    np.testing.assert_allclose(res.cost[0], [float(x["cost"]) for x in stored], rtol=1e-6)
    assert res.verified[0].tolist() == [x["success"] == "True" for x in stored]


def test_cli_sweep_with_speeds_writes_the_map(tmp_path, capsys):
    from biped.cli import main

    out = tmp_path / "map.csv"
    code = main(["sweep", "--points", "2", "--speeds", "0.8", "0.6", "--step-rule", "cadence", "--quiet",
                 "-o", str(out)])
    rows = list(csv.DictReader(out.read_text().splitlines()))
    assert list(rows[0]) == list(MAP_CSV_COLUMNS) and len(rows) == 4
    assert [float(r["speed"]) for r in rows] == [0.6, 0.6, 0.8, 0.8]  # sorted
    assert all(float(r["step_length"]) == 0.5 for r in rows)  # cadence only: the preset's 0.5 m
    assert math.isclose(float(rows[2]["duration"]), 0.625)
    # exit 0 only when every point is verified, 1 otherwise (the rows say which and why)
    assert code == (0 if all(r["success"] == "True" for r in rows) else 1)


@pytest.mark.parametrize("argv, match", [
    (["--speeds", "0.6", "-1"], "--speeds: each speed must be in (0, 3] m/s, got -1.0"),
    (["--speeds", "0.6", "0.6"], "speeds must be strictly increasing"),
])
def test_cli_sweep_speeds_bad_input(argv, match, capsys):
    from biped.cli import main

    assert main(["sweep", "--points", "2", "--quiet", *argv]) == 2
    assert match in capsys.readouterr().err


def test_read_map_csv_round_trip(tmp_path):
    from biped.sweep import read_map_csv

    grid, speeds = np.array([0.5, 1.0, 2.0]), np.array([0.6, 0.8])
    sweeps = sweep_grid([functools.partial(_Bowl, 1.0, c=v) for v in speeds], grid, executor=InProcessExecutor(),
                        progress=False)
    res = MapResult(grid, speeds, tuple(sweeps), ((0.4, 0.4 / 0.6), (0.5, 0.5 / 0.8)))
    res.to_csv(tmp_path / "m.csv")
    back = read_map_csv(tmp_path / "m.csv")
    np.testing.assert_array_equal(back["cost"], res.cost)
    np.testing.assert_array_equal(back["ratios"], grid)
    np.testing.assert_array_equal(back["verified"], res.verified)
    assert back["duration"].tolist() == [0.4 / 0.6, 0.5 / 0.8] and (back["reason"] == "").all()
    (tmp_path / "bad.csv").write_text("speed,ratio\n0.6,0.5\n")
    with pytest.raises(ValueError, match="bad.csv"):
        read_map_csv(tmp_path / "bad.csv")
    with pytest.raises(ValueError, match="cannot read the map"):
        read_map_csv(tmp_path / "missing.csv")


# ------------------------------------------------------- speed continuation
class _Families:
    """Picklable solver with gait families; a warm start stays in its family.

    Family "a" costs ``(r - 1)^2 + v``, "b" ten more, and "c" is cheaper
    than "a" below r = 0.7 and dearer above.  From the default guess the
    solver lands in ``cold.get(v, "a")`` (kelly2017 lands in a costlier
    family at 0.90 m/s).
    """

    def __init__(self, v: float, cold=None) -> None:
        self.v, self.cold = v, {0.9: "b"} if cold is None else cold

    def __call__(self, r: float, warm):
        family = warm if warm is not None else self.cold.get(self.v, "a")
        cost = (r - 1.0) ** 2 + self.v + {"a": 0.0, "b": 10.0, "c": 0.5 * (r - 0.7)}[family]
        return PointSolution(r, cost, True, warm=family, converged=True)


def test_speed_continuation_starts_a_row_in_the_cheaper_family():
    from biped.sweep import speed_seeds

    grid, speeds = np.array([0.5, 1.0, 2.0]), [0.7, 0.8, 0.9]
    factories = [functools.partial(_Families, v) for v in speeds]
    plain = sweep_grid(factories, grid, executor=InProcessExecutor(), progress=False)
    assert np.allclose(plain[2].cost, (grid - 1) ** 2 + 0.9 + 10)  # cold: the whole fast row in the costly family
    sweeps, seeds = sweep_grid(factories, grid, executor=InProcessExecutor(), progress=False, continuation=True)
    np.testing.assert_allclose([s.cost for s in sweeps], [(grid - 1) ** 2 + v for v in speeds], rtol=0, atol=1e-15)
    # at 0.9 the first points come from 0.8 (the chain from the slowest speed); elsewhere the cold start is kept
    assert {k: s.start for k, s in seeds.items()} == {(0, "up"): "cold", (0, "down"): "cold", (1, "up"): "cold",
                                                      (1, "down"): "cold", (2, "up"): "from_slower",
                                                      (2, "down"): "from_slower"}
    fast = seeds[2, "down"]
    assert fast.ratio == 2.0 and set(fast.candidates) == {"cold", "from_slower"}  # 0.9 is the fastest speed
    assert fast.candidates["cold"].cost == pytest.approx(1 + 0.9 + 10) and fast.kept.cost == pytest.approx(1.9)
    assert fast.starts == ("from_slower", "cold")  # two distinct optima: the branch is swept from both
    assert set(seeds[1, "up"].candidates) == {"cold", "from_slower", "from_faster"}
    # from the fastest speed down, the costly family is carried to 0.8 too; from the slowest up it is not
    assert seeds[1, "up"].candidates["from_faster"].cost == pytest.approx(0.25 + 0.8 + 10)
    assert seeds[1, "up"].starts == ("cold", "from_faster")
    assert sweeps[2].up[0] is seeds[2, "up"].kept and sweeps[2].down[-1] is fast.kept  # not re-solved
    assert speed_seeds(factories, grid, executor=InProcessExecutor())[2, "up"].start == "from_slower"


def test_a_better_first_point_does_not_make_the_rest_of_the_row_worse():
    """The continued seed is cheaper at the first ratio but leads into a family dearer further on."""
    grid, speeds = np.array([0.5, 0.6, 1.0, 2.0]), [0.55, 0.6]
    cold = {0.55: "a", 0.6: "c"}
    factories = [functools.partial(_Families, v, cold) for v in speeds]
    sweeps, seeds = sweep_grid(factories, grid, executor=InProcessExecutor(), progress=False, continuation=True)
    assert seeds[0, "up"].start == "from_faster" and seeds[0, "up"].starts == ("from_faster", "cold")
    a = (grid - 1) ** 2 + 0.55
    c = a + 0.5 * (grid - 0.7)
    np.testing.assert_allclose(sweeps[0].cost_up, np.minimum(a, c), rtol=0, atol=1e-15)  # c at 0.5, 0.6; a after
    assert sweeps[0].up[0].warm == "c" and sweeps[0].up[2].warm == "a"


def test_speed_continuation_keeps_a_verified_seed_over_a_cheaper_unverified_one():
    from biped.sweep import _best_seed

    ok = PointSolution(1.0, 5.0, True, converged=True)
    cheap = PointSolution(1.0, 4.0, False, converged=True, reason="not_trackable")
    same = PointSolution(1.0, 5.0 * (1 + 1e-9), True, converged=True)
    assert _best_seed({"cold": cheap, "from_slower": ok}) == "from_slower"
    assert _best_seed({"cold": same, "from_faster": ok}) == "cold"  # within SEED_RTOL: the first start wins
    assert _best_seed({"cold": cheap, "from_faster": PointSolution(1.0, math.nan, False)}) == "cold"
    from biped.sweep import _lowest

    assert _lowest([[cheap, ok], [ok, cheap]]) == (ok, ok)  # point by point the verified one
    with pytest.raises(ValueError, match="continuation"):
        sweep_grid([functools.partial(_Families, 0.8)], [0.5, 1.0], executor=InProcessExecutor(), progress=False,
                   warm_start="a", continuation=True)


def test_path_gaps_find_a_point_the_map_left_too_high():
    """Re-solved from its speed neighbours a map point comes back to its optimum; one made 10 % dearer shows it."""
    import dataclasses

    from biped.sweep import path_gaps

    kw = {"scaling": "leg", "step_rule": "cadence", "nodes": 10}
    res = sweep_map("kelly2017", [1.0, 1.2], [0.65, 0.7], progress=False, **kw)
    gaps = path_gaps(res, "kelly2017", **kw)
    assert set(gaps) == {"slower", "faster", "lower", "higher"}
    assert np.isnan(gaps["slower"][0]).all() and np.isnan(gaps["higher"][:, 1]).all()  # no such neighbour
    both = np.fmax.reduce(list(gaps.values()))
    assert both.shape == (2, 2) and np.all(np.abs(both) < 1e-6)  # the same optima along every path
    s = res.sweeps[1]
    dearer = [dataclasses.replace(p, cost=1.1 * p.cost) if i == 0 else p for i, p in enumerate(s.up)]
    worse = dataclasses.replace(res, sweeps=(res.sweeps[0], dataclasses.replace(
        s, up=tuple(dearer), down=tuple(dataclasses.replace(p, cost=1.1 * p.cost) if i == 0 else p
                                        for i, p in enumerate(s.down)))))
    gaps = np.fmax.reduce(list(path_gaps(worse, "kelly2017", **kw).values()))
    assert gaps[1, 0] == pytest.approx(1 - 1 / 1.1, rel=1e-5) and np.all(np.abs(gaps[[0, 1, 0], [0, 1, 1]]) < 1e-6)
