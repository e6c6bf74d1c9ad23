"""The co-design map (ratio x walking speed) in this process and on Dask: writes book/_data/map2d*.

Usage (from the repository root)::

    PYTHONPATH=$PWD python bench/map2d.py [--workers 2 | --scheduler tcp://HOST:PORT] [--repeat N] [--no-write]

Solves the fixed-ratio step of :data:`PRESET` (leg rule, physical segments,
the human step of :func:`biped.steps.human_step` at each speed) on
:data:`RATIOS` x :data:`SPEEDS` with :func:`biped.sweep.sweep_map`: each
speed's ratio grid swept up and down, warm-started along the sweep, each
branch starting from the best verified of its first point solved cold and
continued along the speeds from both ends (:func:`biped.sweep.speed_seeds`).
It runs the map twice, through :class:`biped.sweep.InProcessExecutor` and through a
Dask ``LocalCluster`` of ``--workers`` processes (or an existing cluster),
prints the wall times, and asserts that both give the same costs and
verdicts to 1e-8.  Then it measures how path-independent the map is
(:func:`biped.sweep.path_gaps`: every point re-solved from the kept
solutions of its speed neighbours at the same ratio and of its ratio
neighbours at the same speed; how much lower can that get?) on the same
cluster.  The co-design chapter reads the committed map, re-solves
one speed of it live and checks it; ``tests/test_sweep_map.py`` re-solves a
slice.  Unless ``--no-write``, it writes

* ``book/_data/map2d.csv``: one row per grid point (:data:`biped.sweep.MAP_CSV_COLUMNS`);
* ``book/_data/map2d_gaits.json``: the kept gait of every point as compact
  drawing data (:func:`biped.widgets.gait_drawing`) for the chapter's static
  slider;
* ``book/_data/map2d_meta.json``: command, inputs, commit, timings, load,
  the speed continuation of every row's first points (``seeds``) and the
  path check (``path_check``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from biped.sweep import InProcessExecutor, MapResult, executor, path_gaps, ratio_grid, sweep_map
from biped.widgets import gait_drawing

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "book" / "_data"
PRESET = "kelly2017"
# 50 intervals: the light segments' gaits pass verification there, not on the preset's 25 (inaccurate_mesh)
MODEL = {"scaling": "leg", "inertia_rule": "physical", "step_rule": "human", "nodes": 50}
RATIOS = ratio_grid(0.5, 2.0, 16)
SPEEDS = np.round(np.arange(0.55, 0.90 + 1e-9, 0.05), 4)


def solve_count(res: MapResult) -> tuple[int, int]:
    """Solves of the speed continuation and in all: cold and chained both ways at the two end
    ratios of every speed, then each branch swept from each of its distinct first points."""
    n_seeds = 2 * 3 * len(res.speeds)
    sweeps = sum(len(row["branch_starts"]) for row in res.seed_rows())
    return n_seeds, n_seeds + sweeps * (len(res.ratios) - 1)


def run(pool) -> tuple[float, MapResult]:
    """Wall time [s] and result of the map through ``pool``."""
    t0 = time.perf_counter()
    res = sweep_map(PRESET, RATIOS, SPEEDS, executor=pool, progress=False, **MODEL)
    return time.perf_counter() - t0, res


def compare(a: MapResult, b: MapResult, tol: float = 1e-8) -> float:
    """Largest cost difference; raises AssertionError beyond ``tol`` or on different verdicts."""
    ca, cb = a.cost, b.cost
    assert np.array_equal(np.isnan(ca), np.isnan(cb)), "the two runs converged at different points"
    diff = float(np.nanmax(np.abs(ca - cb)))
    assert diff <= tol, f"costs differ by {diff:.3g} > {tol:g}"
    assert np.array_equal(a.verified, b.verified), "the two runs' verdicts differ"
    assert [r["reason"] for r in a.rows()] == [r["reason"] for r in b.rows()], "the two runs' reasons differ"
    return diff


def drawings(res: MapResult) -> dict:
    """The kept gait of every point as :func:`gait_drawing` data (``None`` where nothing converged)."""
    points = [[gait_drawing(res.solution(j, i).data, samples=25) if res.sweeps[j].success[i] else None
               for i in range(len(res.ratios))] for j in range(len(res.speeds))]
    return {"ratios": res.ratios.tolist(), "speeds": res.speeds.tolist(), "points": points}


#: A point whose re-solve from a speed neighbour is lower by more than this fraction counts as path-dependent.
PATH_RTOL = 1e-3


def path_check(res: MapResult, pool) -> dict:
    """:func:`biped.sweep.path_gaps` of the map, summarised (largest gap, points over :data:`PATH_RTOL`)."""
    t0 = time.perf_counter()
    by_kind = path_gaps(res, PRESET, executor=pool, **MODEL)
    gaps = np.fmax.reduce(list(by_kind.values()))
    over = [(float(res.speeds[j]), float(res.ratios[i]), float(gaps[j, i])) for j, i in zip(*np.nonzero(gaps > PATH_RTOL))]
    return {"re_solves": int(sum(np.isfinite(g).sum() for g in by_kind.values())), "time_s": time.perf_counter() - t0,
            "checked_points": int(np.isfinite(gaps).sum()), "largest_gap": float(np.nanmax(gaps)),
            "largest_gap_by_neighbour": {k: float(np.nanmax(g)) for k, g in by_kind.items()},
            "tolerance": PATH_RTOL, "points_over_tolerance": over}


def write(res: MapResult, timings: dict, args: argparse.Namespace, check: dict) -> None:
    res.to_csv(OUT / "map2d.csv")
    (OUT / "map2d_gaits.json").write_text(json.dumps(drawings(res), separators=(",", ":")) + "\n", encoding="utf8")
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=ROOT).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "biped"], capture_output=True, text=True, cwd=ROOT).stdout
    meta = {"command": "PYTHONPATH=$PWD python bench/map2d.py " + " ".join(sys.argv[1:]),
            "inputs": {"preset": PRESET, **MODEL, "ratios": RATIOS.tolist(), "speeds": SPEEDS.tolist()},
            "commit": commit, "biped_modified_since_commit": bool(dirty.strip()),
            "timings_s": timings, "load_average": list(os.getloadavg()),
            "seeds": res.seed_rows(), "path_check": check}
    (OUT / "map2d_meta.json").write_text(json.dumps(meta, indent=1) + "\n", encoding="utf8")
    print(f"wrote {OUT / 'map2d.csv'}, map2d_gaits.json and map2d_meta.json")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, default=2, help="Dask LocalCluster worker processes (default 2)")
    p.add_argument("--scheduler", default=None, help="an existing Dask scheduler instead, tcp://HOST:PORT")
    p.add_argument("--repeat", type=int, default=1, help="runs per executor; the median time is printed")
    p.add_argument("--no-write", action="store_true", help="do not write book/_data/map2d*")
    args = p.parse_args()
    runs = [run(InProcessExecutor()) for _ in range(args.repeat)]
    t_local, local = float(np.median([t for t, _ in runs])), runs[0][1]
    n_seeds, n_solves = solve_count(local)
    t0 = time.perf_counter()
    with executor(None if args.scheduler else args.workers, args.scheduler) as pool:
        t_start = time.perf_counter() - t0
        runs += [run(pool) for _ in range(args.repeat)]
        check = path_check(local, pool)
    t_dask = float(np.median([t for t, _ in runs[args.repeat:]]))
    diff = max(compare(local, res) for _, res in runs[1:])
    where = args.scheduler or f"LocalCluster, {args.workers} workers"
    print(f"map {len(SPEEDS)} speeds x {len(RATIOS)} ratios = {RATIOS.size * SPEEDS.size} points, "
          f"{n_solves} fixed-ratio solves (2 branches, {n_seeds} of them the speed continuation), {PRESET}, {MODEL}")
    print(f"| executor | wall time [s] (median of {args.repeat}) | per solve [ms] |\n| --- | --- | --- |")
    print(f"| InProcessExecutor | {t_local:.1f} | {1e3 * t_local / n_solves:.0f} |")
    print(f"| Dask ({where}) | {t_dask:.1f} | {1e3 * t_dask / n_solves:.0f} |")
    print(f"Dask cluster start {t_start:.1f} s; largest cost difference {diff:.2g} (<= 1e-8)")
    print(f"verified points: {int(local.verified.sum())} of {local.verified.size}; converged: "
          f"{int(np.isfinite(local.cost).sum())}; load average {os.getloadavg()[0]:.2f}")
    changed = [r for r in local.seed_rows() if r["kept"] != "cold"]
    print(f"speed continuation: {len(changed)} of {len(local.seed_rows())} first points kept from a neighbouring "
          f"speed: " + ", ".join(f"{r['speed']:.2f} m/s {r['branch']} (r = {r['ratio']:.1f}) {r['kept']} "
                                  f"{r['cost_' + r['kept']]:.2f} vs cold {r['cost_cold'] or float('nan'):.2f}"
                                  for r in changed))
    print(f"path check: {check['re_solves']} verified re-solves from the neighbours in {check['time_s']:.1f} s; "
          f"largest gap {check['largest_gap']:.2g}; {len(check['points_over_tolerance'])} points lower by more "
          f"than {PATH_RTOL:g}: {check['points_over_tolerance']}")
    if not args.no_write:
        write(local, {"in_process": t_local, "dask": t_dask, "dask_start": t_start, "solves": n_solves,
                      "seed_solves": n_seeds}, args, check)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
