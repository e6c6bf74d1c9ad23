"""Benchmark: fatrop (a Riccati-based interior-point NLP solver) against IPOPT + MUMPS on the step NLP.

    PYTHONPATH=$PWD .venv/bin/python bench/fatrop.py [--repeat 7] [--nodes 25]

Issue 10's targets for kelly2017 Hermite–Simpson N = 25: cold solve <= 25 ms,
warm re-solve at tibia/femur ratio 1.05 from the ratio-1 solution <= 10 ms,
cost 195.39521850638556 to 1e-6 relative.  Three rows, each a median of
``--repeat`` solves (wall and the NLP solver's CPU time):

* ``ipopt / block``: :class:`biped.optimisation.StepProblem` (the reference);
* ``ipopt / stage``: IPOPT on the stage-ordered NLP of ``bench/stagewise.py``
  (same optimum; does another ordering and size help MUMPS?);
* ``fatrop / stage``: fatrop on the stage-ordered NLP (``structure_detection
  = "manual"``); fatrop takes no multipliers from CasADi, so its warm start is
  primal only (small ``mu_init`` and ``bound_push``);
* ``... / compr.``: both on the compressed Hermite–Simpson form (midpoint
  states eliminated: 10 controls and 10 rows fewer per stage).

Agreement is with the reference's optimum (cold: ratio 1; warm: ratio 1.05):
relative cost difference and the largest state and input differences.  Every
gait is verified (:func:`biped.verification.verify`); ``verified`` says
whether the cold and the warm gait passed.  Then fatrop's own time split
(search direction = its Riccati factorisations and solves, function
evaluation).  The machine is shared: the load average is printed, and the
CPU times are the numbers to compare under load.  Do not run it with
``--nodes 50``: fatrop's HS-50 solve from the default guess did not return
within 120 s (see ``bench/stagewise.py``).  CasADi's wheel ships BLASFEO
built for the generic target (no AVX); to measure fatrop with BLASFEO built
for the machine, copy the ``casadi`` package directory, replace its
``libblasfeo.so*`` by ``make shared_library TARGET=X64_INTEL_HASWELL
BLAS_API=0`` of BLASFEO 0.1.4.2 and put the copy first on ``PYTHONPATH``
(``LD_PRELOAD`` does not reach libfatrop's own dependency).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
from typing import Any

REFERENCE_COST = 195.39521850638556


def _timed(solve: Any, solver: Any, **kw: Any) -> tuple[Any, float, float]:
    gait = solve(check=False, **kw)
    st = solver().stats()
    return gait, gait.solve_time_s, float(st.get("t_proc_total", float("nan")))


def run(kind: str, nodes: int, repeat: int) -> dict[str, Any]:
    """One row: cold and warm medians (wall, CPU), iterations, gaits and fatrop's split."""
    from biped.optimisation import StepProblem, preset
    from stagewise import StagewiseProblem  # bench/ is on sys.path when a bench script runs

    cfg = preset("kelly2017", nodes=nodes)
    opts = {"record_time": True}
    if kind == "ipopt / block":
        problem: Any = StepProblem(cfg, solver_options=opts)
    else:
        problem = StagewiseProblem(cfg, solver=kind.split(" /")[0], compressed=kind.endswith("compr."),
                                   solver_options=opts)
    cold = [_timed(problem.solve, lambda: problem._solver(False)) for _ in range(repeat)]
    gait = cold[-1][0]
    warm = [_timed(problem.solve, lambda: problem._solver(True), ratio=1.05, warm_start=gait)
            for _ in range(repeat)]
    med = statistics.median
    row = {"kind": kind, "n_w": problem.n_w, "n_g": problem.n_g, "cold": gait, "warm": warm[-1][0],
           "cold_s": med(c[1] for c in cold), "cold_cpu_s": med(c[2] for c in cold),
           "warm_s": med(c[1] for c in warm), "warm_cpu_s": med(c[2] for c in warm)}
    if kind.startswith("fatrop"):
        st = problem._solver(False).stats()["fatrop"]
        row["split"] = {"search direction": st["compute_sd_time"],
                        "evaluation": sum(st[k] for k in ("eval_hess_time", "eval_jac_time", "eval_cv_time",
                                                          "eval_grad_time", "eval_obj_time")),
                        "total": st["time_total"]}
    return row


def _agreement(gait: Any, ref: Any) -> tuple[float, float, float]:
    import numpy as np

    return (abs(gait.cost - ref.cost) / abs(ref.cost), float(np.max(np.abs(gait.x - ref.x))),
            float(np.max(np.abs(gait.u - ref.u))))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--nodes", type=int, default=25)
    args = ap.parse_args(argv)
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    kinds = ("ipopt / block", "ipopt / stage", "ipopt / compr.", "fatrop / stage", "fatrop / compr.")
    rows = [run(kind, args.nodes, args.repeat) for kind in kinds]
    ref = rows[0]
    head = (f"{'solver / NLP':<15} {'n_w':>5} {'n_g':>5} {'cold ms':>8} {'cpu':>6} {'it':>3} {'warm ms':>8} "
            f"{'cpu':>6} {'it':>3} {'cost':>18} {'d cost':>8} {'d x':>8} {'d u':>8} {'warm d':>8}  verified")
    print(f"\nkelly2017 Hermite-Simpson N = {args.nodes}; medians of {args.repeat}; cpu = the NLP solver's "
          "CPU time [ms]; d = difference from ipopt / block")
    print(head)
    print("-" * len(head))
    for r in rows:
        c, w = r["cold"], r["warm"]
        dc, dx, du = _agreement(c, ref["cold"])
        dw = _agreement(w, ref["warm"])[0]
        print(f"{r['kind']:<15} {r['n_w']:>5} {r['n_g']:>5} {1e3 * r['cold_s']:>8.1f} {1e3 * r['cold_cpu_s']:>6.1f} "
              f"{c.iterations:>3} {1e3 * r['warm_s']:>8.1f} {1e3 * r['warm_cpu_s']:>6.1f} {w.iterations:>3} "
              f"{c.cost:>18.12f} {dc:>8.1e} {dx:>8.1e} {du:>8.1e} {dw:>8.1e}  {c.success}/{w.success}"
              f"{'' if c.success and w.success else f' ({c.reason}/{w.reason})'}")
    if args.nodes == 25:
        rel = abs(ref["cold"].cost - REFERENCE_COST) / REFERENCE_COST
        print(f"reference cost {ref['cold'].cost:.11f} vs issue 10's {REFERENCE_COST} (rel. {rel:.1e})")
    fat = rows[3]
    sp = fat["split"]
    its = fat["cold"].iterations
    print(f"\nfatrop cold solve, its own split: total {1e3 * sp['total']:.1f} ms = search direction "
          f"{1e3 * sp['search direction']:.1f} ms ({1e3 * sp['search direction'] / its:.2f} ms per iteration) + "
          f"function evaluation {1e3 * sp['evaluation']:.1f} ms + rest")
    print(f"{'target (wall / cpu ms)':<34} {'ipopt/block':>15} {'fatrop':>15} {'fatrop/ipopt':>13} {'target':>7}")
    for what, key, target in (("cold solve", "cold", 25), ("warm re-solve, ratio 1.05", "warm", 10)):
        a, b = (f"{1e3 * r[key + '_s']:.1f} / {1e3 * r[key + '_cpu_s']:.1f}" for r in (ref, fat))
        ratio = f"{fat[key + '_s'] / ref[key + '_s']:.1f} / {fat[key + '_cpu_s'] / ref[key + '_cpu_s']:.1f}"
        print(f"{what:<34} {a:>15} {b:>15} {ratio:>13} {target:>7}")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
