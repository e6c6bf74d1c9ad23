"""Which leg is best, for a human? The study behind the energetics chapter.

Four kinds of result, each a list of rows (dicts; :func:`biped.sensitivity.write_csv`
and :func:`read_rows` store them), each row carrying the verdicts of its
solves (``converged``: IPOPT; ``verified``: :attr:`biped.gait.Gait.success`,
with the ``reason`` when not):

:func:`biped.ratiotable.optimum`
    the simultaneous co-design (:func:`biped.codesign.codesign`) of the
    tibia/femur ratio for one cost, mass rule and speed, multi-started over
    the bounds (the nominal ratio and :func:`biped.codesign.default_starts`):
    the best converged local optimum, where it lies, every distinct local
    optimum found, and what the human's own ratio loses against it (the
    row builder lives with the package's ratio table, its one home);
:func:`ratio_curve`
    the nested co-design: the fixed-ratio optimum on a grid, warm-started
    and swept up and down (:func:`biped.sweep.sweep`), the lower envelope and
    its refined minimum (the ``J*(r)`` curves of the chapter, and an
    independent check of the optimum);
:func:`free_cadence`
    the step duration a decision variable (``free_duration``): the step
    length and cadence the cost chooses at a speed, against the human
    relation of :func:`biped.energetics.human_step_length`;
:func:`multispeed`
    one ratio for several speeds (:class:`biped.multispeed.MultiSpeedProblem`),
    one row per speed with what it loses to the shared ratio;
:func:`gear_design`
    the robot with its motors' gear ratio a design variable too
    (:func:`biped.codesign.codesign`, ``design_gear=True``): the nominal
    design, the ratio alone and the ratio with the gear, under the Joule cost.

The walkers are :data:`biped.ratiotable.WALKERS`: Winter's
(:meth:`biped.params.Params.human`) in the ``human`` preset, and RABBIT
(:meth:`biped.params.Params.rabbit`, with its rotors) in the ``kelly2017``
preset under the ``joule`` cost.  At a speed ``v`` the step is the human
one, ``D = s(v)``, ``T = D / v`` (:func:`biped.ratiotable.human_step_at`).
Every solve is mesh-refined (:mod:`biped.meshrefine`) unless said otherwise:
a gait rejected for its mesh is solved again on twice the intervals.

Examples
--------
>>> HUMAN_COSTS, SPEEDS
(('torque_squared', 'positive_work', 'metabolic'), (0.8, 1.12, 1.4))
"""

from __future__ import annotations

import math
import time
from typing import Any, Sequence

import numpy as np

from .codesign import DEFAULT_RATIO_BOUNDS, FixedRatioSolver, bound_status, codesign, default_starts
from .energetics import human_cadence, human_step_length
from .meshrefine import MAX_INTERVALS, refine_gait
from .multispeed import MultiSpeedProblem
from .optimisation import StepProblem
from .params import Params
from .ratiotable import TABLE_COSTS, TABLE_MASS_RULES, human_step_at, nominal_gait, optimum, walker_config
from .sweep import ratio_grid, refine_minimum, sweep

__all__ = [
    "HUMAN_COSTS",
    "MASS_RULES",
    "SPEEDS",
    "ratio_curve",
    "free_cadence",
    "multispeed",
    "GEAR_CONSTRAINTS",
    "gear_starts",
    "gear_design",
    "read_rows",
]

#: Costs of the human walker (:data:`biped.costs.COSTS`); ``joule`` is the robot's.
HUMAN_COSTS: tuple[str, ...] = TABLE_COSTS
#: Mass rules of the study (:meth:`biped.params.Params.with_ratio`).
MASS_RULES: tuple[str, ...] = TABLE_MASS_RULES
#: Walking speeds of the study [m/s] (slow, Danion et al.'s 1.12, brisk).
SPEEDS: tuple[float, ...] = (0.8, 1.12, 1.4)


def ratio_curve(walker: str, cost: str, mass_rule: str, speed: float | None = None, *,
                bounds: Sequence[float] = DEFAULT_RATIO_BOUNDS, points: int = 13, refine_mesh: bool = True,
                max_intervals: int = MAX_INTERVALS) -> dict[str, Any]:
    """``J*(r)``: the fixed-ratio optimum on a grid, swept up and down, and its refined minimum.

    Parameters
    ----------
    walker, cost, mass_rule, speed, bounds
        As :func:`optimum`.
    points : int
        Grid points over the bounds (13 over (0.5, 2) include r = 1).
    refine_mesh, max_intervals
        Mesh refinement of each point (:class:`biped.codesign.FixedRatioSolver`):
        a point rejected for its mesh is solved again on 2N... intervals from
        its gait, and the sweep continues from the coarse gait.

    Returns
    -------
    dict
        ``walker, cost, mass_rule, speed``; ``ratio``, ``J_up``,
        ``J_down``, ``J`` (the objective's lower envelope, ``nan`` where no
        branch converged), ``converged``, ``verified`` and ``nodes`` (the mesh)
        of the kept point, lists over the grid; ``ratio_opt``, ``cost_opt``
        (refined minimum) and its ``verified``/``reason``/``nodes_opt``;
        ``solves``, ``converged_solves``, ``verified_solves`` over both
        branches and the refinement (each on its final mesh) and
        ``refined_solves`` (how many of them needed a finer mesh).
    """
    config = walker_config(walker, cost, speed)
    solver = FixedRatioSolver(config, mass_rule, refine_mesh=refine_mesh, max_intervals=max_intervals)
    nominal = nominal_gait(solver, walker)
    result = sweep(solver, ratio_grid(bounds[0], bounds[1], points),
                   warm_start=nominal if nominal.converged else None, progress=False)
    best = refine_minimum(solver, result)
    points_all = list(result.up) + list(result.down)
    kept = [result.solution(i) for i in range(len(result.ratios))]
    gait = best.data
    return {
        "walker": walker, "cost": cost, "mass_rule": mass_rule,
        "speed": float(gait.step_length / gait.duration),
        "ratio": [float(r) for r in result.ratios],
        "J_up": [float(c) for c in result.cost_up], "J_down": [float(c) for c in result.cost_down],
        "J": [float(c) for c in result.cost],
        "converged": [bool(p.converged) for p in kept], "verified": [bool(p.success) for p in kept],
        "nodes": [int(p.data.nodes) if p.data is not None else config.nodes for p in kept],
        "ratio_opt": min(max(float(best.ratio), bounds[0]), bounds[1]), "cost_opt": float(best.cost),
        "verified_opt": bool(best.success), "reason_opt": best.reason or "", "nodes_opt": int(gait.nodes),
        "refined_solves": sum(p.data is not None and p.data.nodes > config.nodes for p in points_all + [best]),
        "solves": len(points_all) + 1,
        "converged_solves": sum(bool(p.converged) for p in points_all) + int(bool(best.converged)),
        "verified_solves": sum(bool(p.success) for p in points_all) + int(bool(best.success)),
    }


def free_cadence(cost: str, speed: float, *, refine_mesh: bool = True,
                 max_intervals: int = MAX_INTERVALS) -> dict[str, Any]:
    """The step the human walker (its own ratio) chooses at ``speed`` [m/s] when the duration is free.

    Returns
    -------
    dict
        ``cost, speed``, ``step_length`` [m], ``duration`` [s], ``cadence``
        [steps/min], the human relation's ``human_step_length`` and
        ``human_cadence`` at the same speed, ``converged``, ``verified``,
        ``reason`` and ``nodes`` (the mesh, refined as :mod:`biped.meshrefine`).
    """
    config = walker_config("human", cost, speed, free_duration=True)
    gait = StepProblem(config).solve(check=False)
    if refine_mesh:
        gait = refine_gait(lambda n, coarse: StepProblem(config.with_(nodes=n)).solve(warm_start=coarse, check=False),
                           gait, max_intervals)
    L = Params.human().leg_length
    return {"cost": cost, "speed": float(speed), "step_length": float(gait.step_length),
            "duration": float(gait.duration), "cadence": 60.0 / float(gait.duration),
            "human_step_length": float(human_step_length(speed, L)),
            "human_cadence": float(human_cadence(speed, L)),
            "converged": bool(gait.converged), "verified": bool(gait.success), "reason": gait.reason or "",
            "nodes": int(gait.nodes)}


def multispeed(cost: str, mass_rule: str, speeds: Sequence[float] = SPEEDS) -> list[dict[str, Any]]:
    """One ratio of the human walker for all ``speeds``, against each speed's own co-design.

    Each speed's own optimum is :func:`biped.ratiotable.optimum` on the
    shared NLP's mesh (no mesh refinement: the losses compare gaits of one
    mesh; every gait reported is verified or says why not); the shared NLP (:class:`biped.multispeed.MultiSpeedProblem`)
    is solved from each distinct own optimal ratio with the speeds' own
    optimal gaits as the warm start, and the cheapest converged run (a
    verified one if any) is kept.  (From the default guesses, or from own
    optima found by continuation from the slowest speed, the shared NLP
    ends in gaits up to twice as expensive.)

    Returns
    -------
    list of dict
        One row per speed: ``cost, mass_rule, speed, ratio_shared, where``
        (of the shared ratio), ``ratio_own``, ``cost_shared``, ``cost_own``,
        ``loss`` (``cost_shared / cost_own - 1``), ``converged`` (the shared
        NLP), ``verified`` (the gait at the shared ratio), ``success`` (the
        shared NLP converged and every gait at the shared ratio is verified)
        and ``starts`` (how many shared solves).
    """
    own = [optimum("human", cost, mass_rule, v, keep=True, refine_mesh=False) for v in speeds]
    problem = MultiSpeedProblem(walker_config("human", cost), [human_step_at(v) for v in speeds],
                                scaling=mass_rule)
    starts = sorted({round(o["ratio"], 6) for o in own})
    runs = [problem.solve(r0, warm=[o["gait"] for o in own]) for r0 in starts]

    def verified(run: tuple) -> bool:
        return bool(run[1]["success"]) and all(g.success for g in run[0])

    good = [run for run in runs if verified(run)] or [run for run in runs if run[1]["success"]] or runs
    gaits, stats = min(good, key=lambda run: run[1]["cost"])
    lo, hi = DEFAULT_RATIO_BOUNDS
    ratio = min(max(float(gaits[0].design["ratio"]), lo), hi)
    return [{"cost": cost, "mass_rule": mass_rule, "speed": float(v), "ratio_shared": ratio,
             "where": bound_status(ratio, (lo, hi)) or "interior", "ratio_own": float(o["ratio"]),
             "cost_shared": float(g.cost), "cost_own": float(o["cost_opt"]),
             "loss": float(g.cost / o["cost_opt"] - 1.0), "converged": bool(stats["success"]),
             "verified": bool(g.success), "success": verified((gaits, stats)), "starts": len(runs)}
            for v, o, g in zip(speeds, own, gaits)]


def gear_starts(bounds: Sequence[float] = DEFAULT_RATIO_BOUNDS,
                gears: Sequence[float] = (20.0, 50.0, 120.0)) -> list[tuple[float, float]]:
    """Multi-start designs ``(ratio, G)`` of :func:`gear_design`: three ratios spread over ``bounds`` x ``gears``.

    Examples
    --------
    >>> [(round(r, 2), g) for r, g in gear_starts()][:3]
    [(0.75, 20.0), (0.75, 50.0), (0.75, 120.0)]
    """
    return [(r, float(g)) for r in default_starts(bounds, 3) for g in gears]


#: The robot's constraints in :func:`gear_design`: the joint torque bound becomes the
#: motor's (``"motor_torque"``: ``|u_j| / G`` within ``torque_limit / 50``, the same
#: limit at RABBIT's gear of 50), so a lower gear also means less joint torque.
GEAR_CONSTRAINTS: tuple[str, ...] = tuple(c for c in walker_config("robot", "joule").constraints
                                          if c != "torque_bounds") + ("motor_torque",)


def gear_design(mass_rule: str, *, refine_mesh: bool = True,
                max_intervals: int = MAX_INTERVALS) -> list[dict[str, Any]]:
    """RABBIT under the Joule cost: nominal design, ratio designed, ratio and gear designed together.

    The robot of :data:`biped.ratiotable.WALKERS` at Kelly's step with
    :data:`GEAR_CONSTRAINTS`.  The ratio alone is multi-started as the
    chapter's rows (the nominal ratio and :func:`biped.codesign.default_starts`,
    ``G = 50``); ratio and gear together from the nominal design and
    :func:`gear_starts` (bounds: ratio 0.5 to 2, ``G`` in
    :data:`biped.params.GEAR_BOUNDS`).  The motor's ``k_t`` and ``R`` are
    placeholders (:meth:`biped.params.Motor.rabbit`): they scale the Joule
    cost by ``R / k_t²`` and leave the optimal design where it is.

    Returns
    -------
    list of dict
        Three rows (``design``: ``"nominal"``, ``"ratio"``, ``"ratio+gear"``)
        with ``mass_rule``, ``ratio``, ``where`` (of the ratio), ``gear``,
        ``gear_where``, ``joule`` (the Joule cost [J]), ``saving``
        (``1 - joule / nominal``),
        ``local_optima``, ``solves``, ``verified_solves``, ``verified`` (the
        row's gait), ``nodes`` (its mesh), ``u_max`` (its largest joint
        torque [N m]), ``u_limit`` (the joint torque the motors allow at its
        gear, ``torque_limit G / 50`` [N m]) and ``wall_time_s``.
    """
    config = walker_config("robot", "joule", constraints=GEAR_CONSTRAINTS)
    rows = []
    for design, gear in (("ratio", False), ("ratio+gear", True)):
        t0 = time.perf_counter()
        res = codesign(config, scaling=mass_rule, design_gear=gear, starts=gear_starts() if gear else None,
                       refine_mesh=refine_mesh, max_intervals=max_intervals)
        final = list({id(g): g for g in res.attempts}.values())
        if design == "ratio":
            rows.append({"design": "nominal", "mass_rule": mass_rule, "ratio": float(res.nominal_ratio),
                         "where": "nominal", "gear": 50.0, "gear_where": "nominal", "joule": float(res.cost_fixed),
                         "saving": 0.0, "local_optima": 1, "solves": 1,
                         "verified_solves": int(res.gait_fixed.success), "verified": bool(res.gait_fixed.success),
                         "nodes": int(res.gait_fixed.nodes), "u_max": float(np.abs(res.gait_fixed.u).max()),
                         "u_limit": float(config.torque_limit), "wall_time_s": math.nan})
            nominal = float(res.cost_fixed)
        rows.append({"design": design, "mass_rule": mass_rule, "ratio": float(res.ratio),
                     "where": res.bound or "interior", "gear": float(res.gear) if gear else 50.0,
                     "gear_where": (res.gear_bound or "interior") if gear else "fixed", "joule": float(res.cost),
                     "saving": 1.0 - float(res.cost) / nominal, "local_optima": len(res.local_optima),
                     "solves": len(final), "verified_solves": sum(bool(g.success) for g in final),
                     "verified": bool(res.gait.success), "nodes": int(res.nodes),
                     "u_max": float(np.abs(res.gait.u).max()),
                     "u_limit": float(config.torque_limit * (res.gear if gear else 50.0) / 50.0),
                     "wall_time_s": round(time.perf_counter() - t0, 1)})
    return rows


_TEXT = ("walker", "cost", "mass_rule", "where", "optima", "reason", "reasons", "reason_opt", "meshes", "design",
         "gear_where")
_FLAGS = ("verified", "nominal_verified", "verified_opt", "success")
_COUNTS = ("local_optima", "solves", "converged", "verified_solves", "starts", "nodes", "nodes_opt",
           "refined_solves")


def read_rows(path: Any) -> list[dict[str, Any]]:
    """Rows of a study CSV (:func:`biped.sensitivity.write_csv`), numbers and flags converted back.

    Raises
    ------
    ValueError
        Naming the file, if it cannot be read.
    """
    from .files import read_csv_rows

    raw = read_csv_rows(path, "study table")
    out = []
    for row in raw:
        conv: dict[str, Any] = {}
        for k, v in row.items():
            if k in _TEXT:
                conv[k] = v
            elif k in _FLAGS or v in ("True", "False"):
                conv[k] = v == "True"
            elif k in _COUNTS:
                conv[k] = int(v)
            else:
                conv[k] = float(v) if v != "" else math.nan
        out.append(conv)
    return out

