"""Benchmark of the step optimisation: transcriptions and node counts, cold and warm start.

    .venv/bin/python bench/optimise.py [--quick]

For the ``kelly2017`` preset and the seed's final problem (``seed_c``) every
transcription is solved at several node counts: build time of the NLP, cost
(∫½Σu² dt), IPOPT iterations and wall time from the default cold start, the
largest transcription defect, and the end-state error of an open-loop
re-simulation with the adaptive integrator.  The warm start re-solves for
tibia/femur ratio 1.05 from the ratio-1 solution (a slider step).  Targets
(issue 4): kelly2017, Hermite–Simpson, 25 intervals: cold <= 0.5 s, warm
<= 0.15 s.  The wall times are medians of ``--repeat`` solves.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from biped.gait import resimulate
from biped.optimisation import StepProblem, preset

CASES = [
    ("multiple_shooting", 10), ("multiple_shooting", 25),
    ("trapezoidal", 25), ("trapezoidal", 50),
    ("hermite_simpson", 10), ("hermite_simpson", 25), ("hermite_simpson", 50),
]


def run(name: str, method: str, nodes: int, repeat: int) -> dict:
    problem = StepProblem(preset(name, method=method, nodes=nodes))
    cold = [problem.solve(check=False) for _ in range(repeat)]
    gait = cold[-1]
    _, err = resimulate(gait)
    warm = [problem.solve(ratio=1.05, warm_start=gait, check=False) for _ in range(repeat)]
    return {
        "preset": name, "method": method, "N": nodes, "build_s": problem.build_time_s,
        "status": gait.status, "cost": gait.cost, "iter": gait.iterations,
        "cold_s": statistics.median(g.solve_time_s for g in cold),
        "warm_iter": warm[-1].iterations, "warm_s": statistics.median(g.solve_time_s for g in warm),
        "defect": gait.max_defect, "resim": err,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="kelly2017 Hermite-Simpson N=25 only")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    jobs = [("kelly2017", "hermite_simpson", 25)] if args.quick else (
        [("kelly2017", m, n) for m, n in CASES] + [("seed_c", m, n) for m, n in CASES if n <= 25] + [("seed_periodic", "hermite_simpson", 25)])
    t0 = time.perf_counter()
    head = f"{'preset':<13} {'method':<18} {'N':>3} {'build s':>8} {'cost':>12} {'iter':>5} {'cold s':>7} " \
           f"{'warm it':>7} {'warm s':>7} {'defect':>8} {'resim err':>9}  status"
    print(head)
    print("-" * len(head))
    ok = True
    for name, method, nodes in jobs:
        r = run(name, method, nodes, args.repeat)
        print(f"{r['preset']:<13} {r['method']:<18} {r['N']:>3} {r['build_s']:>8.2f} {r['cost']:>12.4f} {r['iter']:>5} "
              f"{r['cold_s']:>7.3f} {r['warm_iter']:>7} {r['warm_s']:>7.3f} {r['defect']:>8.1e} {r['resim']:>9.2e}  "
              f"{r['status']}", flush=True)
        if (name, method, nodes) == ("kelly2017", "hermite_simpson", 25):
            ok = r["cold_s"] <= 0.5 and r["warm_s"] <= 0.15
    print(f"\ntarget kelly2017 hermite_simpson N=25: cold <= 0.5 s, warm <= 0.15 s: {'met' if ok else 'NOT met'}")
    print(f"total {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
