"""The energetics chapter's study ("Which leg is best, for a human?"): writes book/_data/energetics_*.

Usage (from the repository root)::

    PYTHONPATH=$PWD python bench/energetics_book.py [--workers 2] [--part all|optima|curves|cadence|multispeed|gear]

Computes, with :mod:`biped.humanstudy` and :func:`biped.ratiotable.optimum`,
every solve mesh-refined (:mod:`biped.meshrefine`: a solve rejected as
``inaccurate_mesh`` is solved again on twice the intervals, up to
:data:`~biped.meshrefine.MAX_INTERVALS`; the multi-speed part excepted, whose
losses compare gaits of one mesh),

* ``energetics_optima.csv``: the co-designed ratio (multi-start over
  [0.5, 2]) of the human walker for every cost x mass rule x speed
  (:data:`~biped.humanstudy.HUMAN_COSTS`, :data:`~biped.humanstudy.MASS_RULES`,
  :data:`~biped.humanstudy.SPEEDS`) and of the robot (RABBIT, ``joule``) at
  Kelly's step, with the verdicts of every solve;
* ``energetics_curves.json``: ``J*(r)`` swept up and down at 1.12 m/s for
  every human cost and the robot, both mass rules;
* ``energetics_cadence.csv``: the free-cadence step of the human walker per
  cost and speed against the human relation;
* ``energetics_multispeed.csv``: one ratio for all speeds (torque-squared and metabolic costs,
  both mass rules) against each speed's own optimum;
* ``energetics_gear.csv``: RABBIT under the Joule cost with the gear ratio
  designed too (:func:`biped.humanstudy.gear_design`), both mass rules;
* ``energetics_meta.json``: per part the command, inputs, commit, whether
  ``biped/`` had uncommitted changes, and the wall time.

``--part`` runs one part (the other files are kept).  Prints each table and
the wall time.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from biped.humanstudy import HUMAN_COSTS, MASS_RULES, SPEEDS, free_cadence, gear_design, multispeed, ratio_curve
from biped.meshrefine import MAX_INTERVALS
from biped.ratiotable import optimum
from biped.sensitivity import markdown_table, write_csv
from biped.sweep import InProcessExecutor

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "book" / "_data"
CURVE_SPEED = 1.12
MULTISPEED_COSTS = ("torque_squared", "metabolic")
PARTS = ("optima", "curves", "cadence", "multispeed", "gear")


def optima_jobs() -> list[tuple]:
    jobs = [("human", c, rule, v) for v in SPEEDS for c in HUMAN_COSTS for rule in MASS_RULES]
    return jobs + [("robot", "joule", rule, None) for rule in MASS_RULES]


def curve_jobs() -> list[tuple]:
    jobs = [("human", c, rule, CURVE_SPEED) for c in HUMAN_COSTS for rule in MASS_RULES]
    return jobs + [("robot", "joule", rule, None) for rule in MASS_RULES]


def run_optima(executor) -> None:
    rows = [f.result() for f in [executor.submit(optimum, *job) for job in optima_jobs()]]
    write_csv(rows, OUT / "energetics_optima.csv")
    print(markdown_table(rows, ("walker", "cost", "mass_rule", "speed", "ratio", "where", "loss_nominal",
                                "local_optima", "nodes", "meshes", "solves", "converged", "verified_solves",
                                "reason", "wall_time_s")), flush=True)


def run_curves(executor) -> None:
    curves = [f.result() for f in [executor.submit(ratio_curve, *job) for job in curve_jobs()]]
    (OUT / "energetics_curves.json").write_text(json.dumps(curves, indent=0) + "\n", encoding="utf8")
    print(markdown_table(curves, ("walker", "cost", "mass_rule", "ratio_opt", "cost_opt", "nodes_opt", "solves",
                                  "converged_solves", "verified_solves", "refined_solves")), flush=True)


def run_cadence(executor) -> None:
    jobs = [(c, v) for c in HUMAN_COSTS for v in SPEEDS]
    rows = [f.result() for f in [executor.submit(free_cadence, *job) for job in jobs]]
    write_csv(rows, OUT / "energetics_cadence.csv")
    print(markdown_table(rows, ("cost", "speed", "step_length", "human_step_length", "cadence", "human_cadence",
                                "converged", "verified", "nodes")), flush=True)


def run_multispeed(executor) -> None:
    jobs = [(c, rule, SPEEDS) for c in MULTISPEED_COSTS for rule in MASS_RULES]
    rows = [r for f in [executor.submit(multispeed, *job) for job in jobs] for r in f.result()]
    write_csv(rows, OUT / "energetics_multispeed.csv")
    print(markdown_table(rows, ("cost", "mass_rule", "speed", "ratio_shared", "where", "ratio_own", "loss",
                                "verified", "success")), flush=True)


def run_gear(executor) -> None:
    rows = [r for f in [executor.submit(gear_design, rule) for rule in MASS_RULES] for r in f.result()]
    write_csv(rows, OUT / "energetics_gear.csv")
    print(markdown_table(rows, ("design", "mass_rule", "ratio", "where", "gear", "gear_where", "joule", "saving",
                                "solves", "verified_solves", "nodes")), flush=True)


def _git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True).stdout.strip()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--workers", type=int, default=1, help="worker processes (1: in this process)")
    ap.add_argument("--part", choices=("all",) + PARTS, default="all", help="what to compute")
    args = ap.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    commit, dirty = _git("rev-parse", "HEAD"), bool(_git("status", "--porcelain", "biped"))
    command = "PYTHONPATH=$PWD python bench/energetics_book.py " + " ".join(sys.argv[1:] if argv is None else argv)
    inputs = {"bounds": [0.5, 2.0], "speeds": list(SPEEDS), "costs": list(HUMAN_COSTS),
              "mass_rules": list(MASS_RULES), "curve_speed": CURVE_SPEED, "curve_points": 13,
              "multispeed_costs": list(MULTISPEED_COSTS), "nodes": "preset default (human 50, robot 25)",
              "mesh_refinement": f"2N while inaccurate_mesh, up to {MAX_INTERVALS} (multispeed: none)"}
    meta_path = OUT / "energetics_meta.json"
    runners = {"optima": run_optima, "curves": run_curves, "cadence": run_cadence, "multispeed": run_multispeed,
               "gear": run_gear}
    t_all = time.perf_counter()
    executor = InProcessExecutor() if args.workers == 1 else ProcessPoolExecutor(max_workers=args.workers)
    with executor:
        for part in PARTS:
            if args.part not in ("all", part):
                continue
            t0 = time.perf_counter()
            runners[part](executor)
            # re-read: another run of this script (another part) may have written it meanwhile
            meta = json.loads(meta_path.read_text()) if meta_path.exists() else {}
            meta[part] = {"command": command, "inputs": inputs, "commit": commit,
                          "biped_modified_since_commit": dirty, "wall_time_s": round(time.perf_counter() - t0, 1)}
            meta_path.write_text(json.dumps(meta, indent=1) + "\n", encoding="utf8")
    print(f"wall time {time.perf_counter() - t_all:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
