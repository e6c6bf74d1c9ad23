"""Benchmark of the step optimisation: expression sizes, cold and warm solves, IPOPT's time split.

    .venv/bin/python bench/optimise.py [--quick] [--repeat 7] [--compiled] [--baseline 68446b5]

Prints these tables:

1. expression sizes (``n_instructions``) of the model the NLP evaluates: the
   sympy-generated relative-angle model (the old NLP's) and the closed form
   of :mod:`biped.compact`, for the inverse dynamics, its Hessian, the impact
   map, and the NLP's oracle functions as CasADi expands them ("plain") and
   simplified by common-subexpression elimination
   (:func:`biped.nlpsolver.simplified_oracle`, ``StepConfig.fast_solve``);
   the size of IPOPT's KKT system;
2. kelly2017 HS-25 with ``fast_solve`` off (the settings before) and on
   (the default of the preset), and with ``--compiled`` also compiled:
   build time, cold and warm CPU medians, iterations, cost, and IPOPT's own
   timing statistics of one cold solve (evaluation, symbolic and numeric
   KKT factorisation with its solves);
3. per preset, method and N: build time, cost (∫½Σu² dt), iterations, cold
   and warm (tibia/femur ratio 1.05 from the ratio-1 solution) solve time
   (medians of ``--repeat`` solves), the share of IPOPT's wall time spent in
   function evaluation, defect and re-simulation error;
4. with ``--baseline REV``: the same kelly2017 HS-25 row for the package at
   git revision REV (extracted to a temporary directory and run in a
   subprocess), and the ratios new/old.

Targets (issue 10): kelly2017 HS-25 cold <= 25 ms, warm <= 10 ms; cost
195.39521850638556 to 1e-6 relative, 15 ± 2 iterations; ``biped optimise
--json`` <= 1.5 s process time (warm caches).  The machine is shared: every
time is a median and still noisy; the CPU times (IPOPT's own, and the
process's user + system) are less sensitive to the load than wall times.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REFERENCE_COST, REFERENCE_ITER = 195.39521850638556, 15
CASES = [
    ("multiple_shooting", 10), ("trapezoidal", 25), ("hermite_simpson", 10), ("hermite_simpson", 25),
    ("hermite_simpson", 50),
]


def sizes() -> list[tuple[str, int, int]]:
    """(what, old n_instructions, new n_instructions)."""
    import casadi as ca

    from biped.compact import compact_functions, n_instructions
    from biped.dynamics import symbolic_functions
    from biped.impact import casadi_heel_strike
    from biped.params import PARAM_NAMES

    ref, new = symbolic_functions(), compact_functions()
    q, dq, a = ca.SX.sym("q", 5), ca.SX.sym("dq", 5), ca.SX.sym("a", 5)
    p = ca.SX.sym("p", len(PARAM_NAMES))
    old_id = ca.Function("old", [q, dq, a, p], [ref.mass_matrix(q, p) @ a + ref.bias(q, dq, p)])
    return [
        ("inverse dynamics M a + C", n_instructions(old_id), n_instructions(new.inverse_dynamics)),
        ("  its Hessian", n_instructions(old_id, True), n_instructions(new.inverse_dynamics, True)),
        ("mass matrix", n_instructions(ref.mass_matrix), n_instructions(new.mass_matrix)),
        ("heel-strike map", n_instructions(casadi_heel_strike()), n_instructions(new.heel_strike)),
        ("  its Hessian", n_instructions(casadi_heel_strike(), True), n_instructions(new.heel_strike, True)),
        ("impact residual (NLP's periodicity)", n_instructions(casadi_heel_strike()),
         n_instructions(new.impact_residual)),
    ]


def oracle_sizes(nlp: dict) -> dict[str, tuple[int, int]]:
    """Instructions of each oracle function: CasADi's expansion and the simplified one."""
    import casadi as ca

    from biped.nlpsolver import simplified_oracle

    solver = ca.nlpsol("sizes", "ipopt", nlp, {"expand": True, "ipopt.print_level": 0, "print_time": False})
    simple = simplified_oracle(nlp)
    mine = {"nlp_g": simple["nlp"], "nlp_jac_g": simple["jac_g"], "nlp_hess_l": simple["hess_lag"]}
    return {n: (int(solver.get_function(n).n_instructions()), int(f.n_instructions())) for n, f in mine.items()}


def kkt_size(problem) -> dict[str, int]:
    """Sizes of IPOPT's primal-dual (augmented) system: variables, slacks of the inequalities, rows, nonzeros."""
    import numpy as np

    from biped.nlpsolver import simplified_oracle

    fns = simplified_oracle(problem._nlp)
    n_ineq = int(np.sum(problem._lbg < problem._ubg))
    return {"variables": problem.n_w, "equality rows": problem.n_g - n_ineq, "inequality rows": n_ineq,
            "KKT dimension": problem.n_w + n_ineq + problem.n_g,
            "Jacobian nonzeros": int(fns["jac_g"].sparsity_out(1).nnz()),
            "Hessian nonzeros (upper)": int(fns["hess_lag"].sparsity_out(0).nnz())}


_SPLIT = {"OverallAlgorithm": "IPOPT in all", "Function Evaluations": "function evaluation",
          "LinearSystemSymbolicFactorization": "KKT symbolic factorisation",
          "ComputeSearchDirection": "KKT factorisations and solves", "LinearSystemBackSolve": "  of which back solves"}


def ipopt_split(problem) -> dict[str, float]:
    """IPOPT's timing statistics of one cold solve [s, CPU], read from its output (file descriptor 1)."""
    import re

    from biped.nlpsolver import ipopt
    from biped.nlpsolver import solver_options

    opts = solver_options(problem.config, False, {"ipopt.print_level": 3, "ipopt.print_timing_statistics": "yes"})
    solver = ipopt("split", problem._nlp, opts, compiled=problem.compiled, simplify=problem.config.fast_solve)
    P = problem.parameter_vector()
    args = {"p": P, "lbx": problem._lbx, "ubx": problem._ubx, "lbg": problem._lbg, "ubg": problem._ubg,
            "x0": problem.initial_guess(P)}
    with tempfile.TemporaryFile(mode="w+") as out:
        sys.stdout.flush()
        saved = os.dup(1)
        os.dup2(out.fileno(), 1)
        try:
            solver(**args)
        finally:
            os.dup2(saved, 1)
            os.close(saved)
        out.seek(0)
        text = out.read()
    found = {m.group(1): float(m.group(2)) for m in re.finditer(r"^ *(\w[\w ]*?)\.+: +([0-9.]+)", text, re.M)}
    return {label: found.get(key, float("nan")) for key, label in _SPLIT.items()}


def settings_rows(repeat: int, compiled: bool) -> list[dict]:
    """kelly2017 HS-25 with ``fast_solve`` off and on (and compiled): CPU medians of cold and warm (ratio 1.05) solves."""
    from biped.optimisation import StepProblem, preset

    rows = []
    for fast, comp in [(False, False), (True, False)] + ([(True, True)] if compiled else []):
        t0 = time.perf_counter()
        problem = StepProblem(preset("kelly2017", fast_solve=fast), solver_options={"record_time": True},
                              compiled=comp)
        build = time.perf_counter() - t0
        cold, warm = [], []
        for _ in range(repeat):
            gait = problem.solve(check=False)
            cold.append(problem._solver(False).stats()["t_proc_total"])
        for _ in range(repeat):
            again = problem.solve(check=False, ratio=1.05, warm_start=gait)
            warm.append(problem._solver(True).stats()["t_proc_total"])
        rows.append({"label": "fast_solve on" + (", compiled" if comp else "") if fast else "fast_solve off (before)",
                     "build": build, "cost": gait.cost, "iter": gait.iterations, "warm_iter": again.iterations,
                     "cold_cpu": statistics.median(cold), "warm_cpu": statistics.median(warm),
                     "split": ipopt_split(problem)})
    return rows


def print_settings(repeat: int, compiled: bool) -> None:
    rows = settings_rows(repeat, compiled)
    print(f"\n{'kelly2017 HS-25':<26} {'build s':>8} {'cost':>18} {'iter':>5} {'cold cpu ms':>12} {'warm it':>8} "
          f"{'warm cpu ms':>12}")
    for r in rows:
        print(f"{r['label']:<26} {r['build']:>8.2f} {r['cost']:>18.12f} {r['iter']:>5} {1e3 * r['cold_cpu']:>12.1f} "
              f"{r['warm_iter']:>8} {1e3 * r['warm_cpu']:>12.1f}")
    print(f"{'IPOPT timing statistics, one cold solve [ms]':<46}" + "".join(f" {n:>9}" for n in ("off", "on", "compiled")[:len(rows)]))
    for label in _SPLIT.values():
        print(f"{label:<46}" + "".join(f" {1e3 * r['split'][label]:>9.0f}" for r in rows))


def run(name: str, method: str, nodes: int, repeat: int) -> dict:
    """One row: build, cold and warm medians (wall and CPU), IPOPT's split between evaluation and the rest."""
    from biped.gait import resimulate
    from biped.optimisation import StepProblem, preset

    t0 = time.perf_counter()
    problem = StepProblem(preset(name, method=method, nodes=nodes), solver_options={"record_time": True})
    build = time.perf_counter() - t0

    def timed(warm: bool, **kw):  # the gait and IPOPT's CPU times (total, evaluation) of its solve
        g = problem.solve(check=False, **kw)
        st = problem._solver(warm).stats()  # recorded with record_time, also by older versions
        return g, st["t_proc_total"], sum(v for k, v in st.items() if k.startswith("t_proc_nlp_"))

    cold = [timed(False) for _ in range(repeat)]
    gait = cold[-1][0]
    warm = [timed(True, ratio=1.05, warm_start=gait) for _ in range(repeat)]
    med = statistics.median
    _, err = resimulate(gait)
    return {
        "preset": name, "method": method, "N": nodes, "build_s": build, "status": gait.status,
        "cost": gait.cost, "iter": gait.iterations, "cold_s": med(g.solve_time_s for g, _, _ in cold),
        "cold_cpu_s": med(c for _, c, _ in cold), "eval_cpu_s": med(e for _, _, e in cold),
        "warm_iter": warm[-1][0].iterations, "warm_s": med(g.solve_time_s for g, _, _ in warm),
        "warm_cpu_s": med(c for _, c, _ in warm), "eval_share": med(e / c for _, c, e in cold),
        "defect": gait.max_defect, "resim": err,
    }


def cli_process(repeat: int) -> tuple[float, float]:
    """Median wall and CPU time [s] of ``python -m biped optimise --json --quiet`` (a new process each).

    Byte-code is cached in a temporary ``PYTHONPYCACHEPREFIX`` (a normal
    install has its ``.pyc`` files; this session's environment sets
    ``PYTHONDONTWRITEBYTECODE``); one run first warms it and the derivation cache.
    """
    root = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory() as pyc:
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        env.update(PYTHONPYCACHEPREFIX=pyc, PYTHONPATH=str(root))
        walls, cpus = [], []
        for i in range(repeat + 1):
            t0 = time.perf_counter()
            before = os.times()
            subprocess.run([sys.executable, "-m", "biped", "optimise", "--json", "--quiet"], env=env,
                           check=False, capture_output=True, cwd=root)
            after = os.times()
            if i:
                walls.append(time.perf_counter() - t0)
                cpus.append(after.children_user + after.children_system
                            - before.children_user - before.children_system)
    return statistics.median(walls), statistics.median(cpus)


def baseline(rev: str, repeat: int) -> dict:
    """The kelly2017 HS-25 row of the package at git revision ``rev`` (in a subprocess)."""
    root = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(["git", "-C", str(root), "archive", rev, "biped"], check=True, capture_output=True)
        subprocess.run(["tar", "-x", "-C", tmp], input=archive.stdout, check=True)
        code = (f"import sys, json; sys.path.insert(0, {str(root / 'bench')!r}); import optimise as b; "
                f"import biped; assert biped.__file__.startswith({tmp!r}), biped.__file__; "
                f"print(json.dumps(b.run('kelly2017', 'hermite_simpson', 25, {repeat})))")
        # cwd=tmp: ``python -c`` puts the working directory first on sys.path, which must not be this tree
        out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True,
                             env={**os.environ, "PYTHONPATH": tmp}, cwd=tmp)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="kelly2017 Hermite-Simpson N=25 only")
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--no-cli", action="store_true", help="skip timing the command-line process")
    ap.add_argument("--compiled", action="store_true",
                    help="also the compiled oracle (StepProblem(compiled=True); the first run compiles, ~20-45 s)")
    ap.add_argument("--baseline", metavar="REV", help="git revision of the old implementation to compare with")
    args = ap.parse_args(argv)
    print(f"{'expression':<38} {'old':>8} {'new':>8} {'old/new':>7}")
    for what, old, new in sizes():
        print(f"{what:<38} {old:>8} {new:>8} {old / new:>7.1f}")
    from biped.optimisation import StepProblem, preset

    kelly = StepProblem(preset("kelly2017"))
    print(f"\n{'kelly2017 HS-25 oracle function':<38} {'plain':>8} {'simple':>8} {'ratio':>7}")
    for fn, (plain, simple) in oracle_sizes(kelly._nlp).items():
        print(f"{fn:<38} {plain:>8} {simple:>8} {plain / simple:>7.2f}")
    print(f"\n{'kelly2017 HS-25 KKT system':<38} {'size':>8}")
    for what, n in kkt_size(kelly).items():
        print(f"{what:<38} {n:>8}")
    print_settings(args.repeat, args.compiled)
    jobs = [("kelly2017", "hermite_simpson", 25)] if args.quick else (
        [("kelly2017", m, n) for m, n in CASES] + [("seed_c", "hermite_simpson", 25),
                                                  ("seed_periodic", "hermite_simpson", 25)])
    head = (f"\n{'preset':<13} {'method':<18} {'N':>3} {'build s':>8} {'cost':>12} {'iter':>5} {'cold ms':>8} "
            f"{'cpu ms':>7} {'eval':>6} {'rest':>6} {'warm it':>7} {'warm ms':>8} {'cpu ms':>7} {'defect':>8} "
            f"{'resim err':>9}  status")
    print(head)
    print("-" * len(head))
    rows = {}
    for job in jobs:
        r = rows[job] = run(*job, args.repeat)
        print(f"{r['preset']:<13} {r['method']:<18} {r['N']:>3} {r['build_s']:>8.2f} {r['cost']:>12.6f} "
              f"{r['iter']:>5} {1e3 * r['cold_s']:>8.1f} {1e3 * r['cold_cpu_s']:>7.1f} {1e3 * r['eval_cpu_s']:>6.1f} "
              f"{1e3 * (r['cold_cpu_s'] - r['eval_cpu_s']):>6.1f} {r['warm_iter']:>7} {1e3 * r['warm_s']:>8.1f} "
              f"{1e3 * r['warm_cpu_s']:>7.1f} {r['defect']:>8.1e} {r['resim']:>9.2e}  {r['status']}", flush=True)
    print("(times are medians; cpu = IPOPT's CPU time, split into function evaluation 'eval' and the rest "
          "(linear algebra, MUMPS); wall times grow with the machine's load, cpu times much less)")
    k = rows[("kelly2017", "hermite_simpson", 25)]
    rel = abs(k["cost"] - REFERENCE_COST) / REFERENCE_COST
    print(f"\nkelly2017 HS-25: cost rel. change {rel:.1e} (<= 1e-6: {'ok' if rel <= 1e-6 else 'REGRESSION'}), "
          f"iterations {k['iter']} ({'ok' if abs(k['iter'] - REFERENCE_ITER) <= 2 else 'REGRESSION'}); "
          f"evaluation {100 * k['eval_share']:.0f} % of IPOPT's CPU time")
    print(f"{'target':<34} {'measured':>14} {'cpu':>10} {'target':>8}")
    print(f"{'HS-25 cold solve [ms]':<34} {1e3 * k['cold_s']:>14.1f} {1e3 * k['cold_cpu_s']:>10.1f} {25:>8}")
    print(f"{'HS-25 warm re-solve, ratio 1.05 [ms]':<34} {1e3 * k['warm_s']:>14.1f} {1e3 * k['warm_cpu_s']:>10.1f} "
          f"{10:>8}")
    if not args.no_cli:
        wall, cpu = cli_process(3)
        print(f"{'biped optimise --json, process [s]':<34} {wall:>14.2f} {cpu:>10.2f} {1.5:>8}")
    if args.baseline:
        old = baseline(args.baseline, args.repeat)
        print(f"old ({args.baseline}): build {old['build_s']:.2f} s, cold {1e3 * old['cold_s']:.1f} ms "
              f"(cpu {1e3 * old['cold_cpu_s']:.1f}), warm {1e3 * old['warm_s']:.1f} ms "
              f"(cpu {1e3 * old['warm_cpu_s']:.1f}), {old['iter']} it, cost {old['cost']:.9f}; ratios old/new: "
              f"build {old['build_s'] / k['build_s']:.1f}, cold {old['cold_s'] / k['cold_s']:.2f} "
              f"(cpu {old['cold_cpu_s'] / k['cold_cpu_s']:.2f}), warm {old['warm_s'] / k['warm_s']:.2f} "
              f"(cpu {old['warm_cpu_s'] / k['warm_cpu_s']:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
