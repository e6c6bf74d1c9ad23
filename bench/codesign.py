"""Benchmark of the tibia/femur co-design: simultaneous solve and nested sweep.

Run: ``.venv/bin/python bench/codesign.py [--points 25] [--preset kelly2017]``

Prints one table: build times of the compiled problems, the simultaneous
co-design solve (both scaling rules), and the sweep (points, wall time, time
per point) cold (every ratio from the default guess) and warm (each ratio
from its neighbour, up and down), sequential and with the two branches on a
local Dask cluster of two workers (:func:`biped.sweep.executor`; its start-up
is timed apart), and a move of the live slider (:class:`biped.widgets.LiveCodesign`'s
callback, run without a browser).  Targets (issue 10): simultaneous co-design
<= 0.1 s; a 25-point warm sweep <= 0.5 s sequential; a slider move <= 50 ms.
The machine is shared: the times are single runs (the co-design solve a
median of 5, the slider of 7 moves) and noisy; the CPU column (this process's CPU time
over the same span, verification included; Dask workers not counted) is less
sensitive to the load.
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any


from biped.codesign import CodesignProblem, FixedRatioSolver, codesign, codesign_sweep
from biped.sweep import ratio_grid, sweep


_MARK = [0.0, 0.0]  # wall and CPU time at the last mark()


def mark() -> float:
    """Mark the start of a timed block (wall and CPU); returns the wall mark."""
    _MARK[:] = [time.perf_counter(), time.process_time()]
    return _MARK[0]


def row_slider(row: Any, solver: FixedRatioSolver, known: Any, grid: Any, moves: int = 7) -> None:
    """Moves of the live slider's ratio control, timed from the move until the new picture is shown.

    :class:`~biped.widgets.LiveCodesign` as in the notebook (background
    solve thread; ``wait`` until the picture is shown), without a browser.
    Each move goes to a ratio between the sweep's, so every move re-solves.
    Split: IPOPT (``solve_time_s``), verification (``verdict.time_s``), the
    rest of the solve call, and drawing and showing (persistent figure,
    artists moved, PNG into an ``ipywidgets.Image``).
    """
    from biped.widgets import LiveCodesign

    gaits = [pt.warm for pt in known.up if hasattr(pt.warm, "success")]  # the sweep's gaits as warm starts
    live = LiveCodesign(solver, gaits)
    box = live.widget()
    ratio_slider = box.children[0].children[0]
    walls, cpus = [], []
    for i in range(moves):
        value = round(1.0 + 0.05 * (i + 1) + 0.025, 3)
        t0, c0 = time.perf_counter(), time.process_time()
        ratio_slider.value = value
        live.wait()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        assert live.shown[0] == value
    solves = [h[4] for h in live.history[-moves:]]
    gaits = [live._known[(round(v, 6), round(live.speed, 6))] for v in (h[0] for h in live.history[-moves:])]
    ipopt = statistics.median(g.solve_time_s for g in gaits)
    verify = statistics.median(g.verdict.time_s for g in gaits)
    draw = statistics.median(w - s for w, s in zip(walls, solves))
    row(f"live slider move (median of {moves}: move -> picture shown)", moves, statistics.median(walls),
        statistics.median(walls), f"IPOPT {1e3 * ipopt:.0f} ms, verify {1e3 * verify:.1f} ms, rest of solve "
        f"{1e3 * (statistics.median(solves) - ipopt - verify):.1f} ms, draw+show {1e3 * draw:.1f} ms "
        "(target 0.05 s)", cpu=statistics.median(cpus))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--preset", default="kelly2017")
    ap.add_argument("--points", type=int, default=25)
    ap.add_argument("--no-parallel", action="store_true", help="skip the sweep on a 2-worker Dask cluster")
    args = ap.parse_args()
    rows: list[tuple[str, ...]] = []

    def row(what: str, n: int | str, wall: float, per: float | str, note: str = "", cpu: float | None = None) -> None:
        per_s = per if isinstance(per, str) else f"{per:.3f}"
        cpu = time.process_time() - _MARK[1] if cpu is None else cpu
        rows.append((what, str(n), f"{wall:.3f}", f"{cpu:.3f}", per_s, note))

    t0 = mark()
    fixed = {rule: FixedRatioSolver(args.preset, rule) for rule in ("segment", "leg")}
    row("build fixed-ratio problem (shared by both rules)", 1, time.perf_counter() - t0, "")
    for rule in ("segment", "leg"):
        t0 = mark()
        problem = CodesignProblem(args.preset, rule)
        row(f"build co-design problem ({rule})", 1, time.perf_counter() - t0, "")
        mark()
        nominal = fixed[rule].solve(1.0)
        row(f"fixed ratio 1.0, cold ({rule})", 1, nominal.solve_time_s, nominal.solve_time_s,
            f"{nominal.status}, {nominal.iterations} it")
        # one start (the nominal optimum): the simultaneous solve the target is about
        runs, cpus = [], []
        for _ in range(5):
            c0 = time.process_time()
            runs.append(codesign(args.preset, scaling=rule, fixed=nominal, problem=problem, starts=()))
            cpus.append(time.process_time() - c0)
        res = runs[-1]
        wall = statistics.median(r.solve_time_s for r in runs)
        where = "interior" if res.bound is None else f"{res.bound} bound"
        row(f"simultaneous co-design, one start ({rule}; median of 5)", 1, wall, wall,
            f"r*={res.ratio:.3f} {where}, {res.gait.status}, {res.gait.iterations} it (target 0.1 s)",
            cpu=statistics.median(cpus))
        # the default multi-start (codesign.default_starts): best of the local optima over the interval
        t0 = mark()
        multi = codesign(args.preset, scaling=rule, fixed=nominal, problem=problem)
        row(f"simultaneous co-design, default multi-start ({rule})", len(multi.candidates), time.perf_counter() - t0, "",
            f"r*={multi.ratio:.3f}; a fixed-ratio solve + a co-design solve per extra start")

    grid = ratio_grid(0.5, 2.0, args.points)
    rule = "leg"
    solver = fixed[rule]
    start = solver.solve(float(grid[0]))
    # The first warm-started solve builds IPOPT's warm-start instance of the NLP; time it apart.
    t0 = mark()
    solver.solve(float(grid[1]), start)
    row(f"first warm solve ({rule}; builds the warm-start solver)", 1, time.perf_counter() - t0, "")
    # cold: every ratio from the default initial guess
    t0 = mark()
    ok = 0
    for r in grid:
        ok += solver.solve(float(r)).success
    wall = time.perf_counter() - t0
    row(f"sweep cold, one branch ({rule})", args.points, wall, wall / args.points, f"{ok}/{args.points} converged")
    # warm, one branch
    t0 = mark()
    up = sweep(solver, grid, branches=("up",), warm_start=start, progress=False)
    wall = time.perf_counter() - t0
    gaits = [pt.data for pt in up.up]
    ipopt, verify = sum(g.solve_time_s for g in gaits), sum(g.verdict.time_s for g in gaits)
    row(f"sweep warm, up only ({rule})", args.points, wall, wall / args.points,
        f"{int(up.success.sum())}/{args.points} verified; IPOPT {ipopt:.3f} s, verify {verify:.3f} s, "
        f"rest {wall - ipopt - verify:.3f} s (target 0.5 s)")
    t0 = mark()
    both, _ = codesign_sweep(args.preset, ratios=grid, scaling=rule, solver=solver, warm_start=start, progress=False)
    wall = time.perf_counter() - t0
    row(f"sweep warm, up + down ({rule})", 2 * args.points, wall, wall / (2 * args.points),
        f"min r={both.best_ratio:.3f}, {int(both.branches_differ.sum())} points where branches differ")
    row_slider(row, solver, up, grid)
    if not args.no_parallel:
        from biped.sweep import executor

        t0 = mark()
        with executor(workers=2):
            pass
        row("start and stop a 2-worker Dask LocalCluster", 1, time.perf_counter() - t0, "")
        t0 = mark()
        par, _ = codesign_sweep(args.preset, ratios=grid, scaling=rule, warm_start=start, progress=False, workers=2)
        wall = time.perf_counter() - t0
        same = bool(abs(par.cost - both.cost).max() <= 1e-8 * abs(both.cost).max())
        row(f"sweep warm, up | down on 2 Dask workers ({rule})", 2 * args.points, wall, wall / (2 * args.points),
            f"incl. cluster start and each worker's build; equals sequential to 1e-8: {same}")

    header = ("what", "solves", "wall [s]", "cpu [s]", "per solve [s]", "note")
    widths = [max(len(r[i]) for r in rows + [header]) for i in range(len(header))]
    print(" | ".join(h.ljust(w) for h, w in zip(header, widths)))
    print("-+-".join("-" * w for w in widths))
    for r in rows:
        print(" | ".join(c.ljust(w) for c, w in zip(r, widths)))


if __name__ == "__main__":
    main()
