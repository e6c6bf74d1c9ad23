"""Which mesh for the energetics chapter's human table: 50 intervals with mesh refinement, or 100 throughout?

Run: ``PYTHONPATH=$PWD python bench/energetics_mesh.py [--workers 2] [--speeds 0.8]``.

For every human cost x mass rule at the given speeds, the chapter's row
(:func:`biped.ratiotable.optimum`, six starts over [0.5, 2]) is computed
twice: on the ``human`` preset's 50 intervals with mesh refinement
(``refine_mesh=True``: a row with a solve rejected as ``inaccurate_mesh`` is
re-optimised on 100, :mod:`biped.meshrefine`) and on 100 intervals without
it.  Prints per row the wall time, the row's mesh, the verified / solves on
each mesh, r* and the human ratio's loss, then the totals, the load average
(``uptime``) and the median row times.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from concurrent.futures import ProcessPoolExecutor

from biped.humanstudy import HUMAN_COSTS, MASS_RULES
from biped.ratiotable import optimum
from biped.sweep import InProcessExecutor

POLICIES = {"50+refine": {"refine_mesh": True}, "100": {"refine_mesh": False, "nodes": 100}}


def run(case: tuple, policy: str) -> dict:
    cost, rule, v = case
    return optimum("human", cost, rule, v, **POLICIES[policy])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--speeds", type=float, nargs="+", default=[0.8])
    args = ap.parse_args(argv)
    cases = [(c, r, v) for v in args.speeds for c in HUMAN_COSTS for r in MASS_RULES]
    print(f"load average before: {' '.join(f'{x:.1f}' for x in os.getloadavg())}", flush=True)
    t0 = time.perf_counter()
    pool = InProcessExecutor() if args.workers == 1 else ProcessPoolExecutor(max_workers=args.workers)
    with pool:
        futures = {(case, p): pool.submit(run, case, p) for case in cases for p in POLICIES}
        rows = {key: f.result() for key, f in futures.items()}
    print(f"{'cost':15s} {'rule':8s} {'v':>4s} {'policy':10s} {'t[s]':>6s} {'N':>4s} {'ver/solves per mesh':>22s} "
          f"{'r*':>6s} {'loss%':>6s} {'opt ok':>6s}")
    totals = {p: [0.0, 0, 0, []] for p in POLICIES}
    for case in cases:
        for p in POLICIES:
            r = rows[case, p]
            tot = totals[p]
            tot[0] += r["wall_time_s"]
            tot[1] += r["verified_solves"]
            tot[2] += r["solves"]
            tot[3].append(r["wall_time_s"])
            print(f"{case[0]:15s} {case[1]:8s} {case[2]:4.2f} {p:10s} {r['wall_time_s']:6.1f} {r['nodes']:4d} "
                  f"{r['meshes']:>22s} {r['ratio']:6.3f} {100 * r['loss_nominal']:6.2f} {str(r['verified']):>6s}")
    for p, (t, ver, n, times) in totals.items():
        print(f"{p:10s}: {t:7.1f} s of solves (median row {statistics.median(times):.1f} s), "
              f"{ver}/{n} solves verified on the rows' final meshes")
    print(f"wall time {time.perf_counter() - t0:.0f} s; load average after: "
          f"{' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
