"""The seed's question for a human: the optimal tibia/femur ratio per cost, mass rule, speed and cadence.

:func:`human_ratio_table` runs one simultaneous co-design
(:func:`biped.codesign.codesign`, multi-start over the ratio bounds) of
Winter's walker (:meth:`biped.params.Params.human`, preset ``"human"``) for
every combination of

* a cost of :data:`TABLE_COSTS` (``torque_squared``, ``positive_work``,
  ``metabolic``; :mod:`biped.costs`),
* a mass rule (``"segment"``, ``"leg"``; :meth:`biped.params.Params.with_ratio`),
* a walking speed [m/s] and
* a cadence: ``"fixed"`` walks the human step at that speed
  (:func:`biped.steps.human_step`, Grieve 1968 / Kuo 2001, at the walker's
  leg length), ``"free"`` keeps only the speed and lets the optimiser choose
  the step length (``free_duration``),

and returns one row (a dict) per combination with the columns
:data:`RATIO_TABLE_COLUMNS`:

``cost``, ``mass_rule``, ``cadence``, ``speed``
    the case [-, -, -, m/s];
``step_length``, ``duration``, ``steps_per_minute``
    the optimal gait's step [m, s, 1/min] (the human step for ``"fixed"``);
``ratio``, ``where``
    the optimal ratio ``r* = l_t / l_f`` and ``"interior"``, ``"lower"`` or
    ``"upper"`` (a ratio on a bound is the bound's answer, not the walker's);
``human_ratio``
    the walker's own ratio (1.163, Winter);
``objective``, ``objective_human``, ``reduction``
    the NLP objective at ``r*`` and at the human ratio, and ``1 - J*/J(human)``
    (for the work costs the objective is the cost of transport plus the
    small torque-squared regulariser of :mod:`biped.costs`);
``cot_mechanical``, ``cot_metabolic``
    of the optimal gait (every solve reports every cost);
``local_optima``
    the distinct converged local optima ``((r, J), ...)``, cheapest first
    (the first is ``r*``): more than one means the problem is multimodal in
    ``r``;
``starts``, ``converged``, ``verified``
    co-design attempts made (after pruning, ``prune_starts``), how many
    IPOPT converged and how many were verified (:mod:`biped.verification`);
``success``, ``reason``
    the reported optimum and the human-ratio solve both verified, else the
    reason (:attr:`biped.codesign.CodesignResult.reason`);
``nodes``, ``meshes``
    the mesh [intervals] of every number of the row and the verified / solves
    on each mesh tried (:func:`mesh_text`; mesh refinement, on by default:
    :func:`biped.codesign.codesign`'s ``refine_mesh``);
``solve_time_s``
    wall time of the co-design attempts [s].

The optimum is the best of the local optima the multi-start found over the
ratio bounds (:func:`biped.codesign.default_starts`), i.e. global over the
interval as far as multi-start can tell; with ``starts=()`` it is local and
the table says so only through ``starts == 1``.  The combinations are
independent solves and go through an executor (:func:`biped.sweep.executor`).

This module is the one home of the co-design *row*: :func:`optimum` builds the
energetics chapter's row (:mod:`biped.humanstudy`, ``bench/energetics_book.py``)
for a walker of :data:`WALKERS` (Winter's human, or RABBIT under the ``joule``
cost), :func:`table_case` the table's row above from the same co-design
(:func:`_case`).
"""

from __future__ import annotations

import math
import time
from typing import Any, Sequence

from .codesign import DEFAULT_RATIO_BOUNDS, CodesignResult, FixedRatioSolver, codesign
from .codesign import nominal_gait as codesign_nominal_gait
from .energetics import gait_costs
from .gait import Gait
from .meshrefine import MAX_INTERVALS
from .optimisation import StepConfig, preset
from .params import Params
from .steps import StepSpec, human_step
from .sweep import executor

__all__ = ["TABLE_COSTS", "TABLE_MASS_RULES", "TABLE_SPEEDS", "CADENCES", "RATIO_TABLE_COLUMNS", "WALKERS",
           "human_step_at", "walker_config", "nominal_gait", "mesh_text", "optimum", "human_ratio_table",
           "table_case", "table_cases"]

#: Costs of the table (the ``joule`` cost is a robot's).
TABLE_COSTS: tuple[str, ...] = ("torque_squared", "positive_work", "metabolic")
#: Mass rules of the table.
TABLE_MASS_RULES: tuple[str, ...] = ("segment", "leg")
#: Walking speeds of the table [m/s]: slow, preferred and fast human walking.
TABLE_SPEEDS: tuple[float, ...] = (0.8, 1.1, 1.4)
#: ``"fixed"``: the human step at the speed; ``"free"``: the speed only (free cadence).
CADENCES: tuple[str, ...] = ("fixed", "free")
#: The columns of every row of :func:`human_ratio_table`, in order.
RATIO_TABLE_COLUMNS: tuple[str, ...] = (
    "cost", "mass_rule", "cadence", "speed", "step_length", "duration", "steps_per_minute", "ratio", "where",
    "human_ratio", "objective", "objective_human", "reduction", "cot_mechanical", "cot_metabolic",
    "local_optima", "starts", "converged", "verified", "success", "reason", "nodes", "meshes", "solve_time_s",
)
#: The two walkers: preset, costs, and configuration changes.
WALKERS: dict[str, dict[str, Any]] = {
    "human": {"preset": "human", "costs": TABLE_COSTS, "cost": "metabolic", "changes": {}},
    "robot": {"preset": "kelly2017", "costs": ("joule",), "cost": "joule",
              "changes": {"walker": "rabbit", "inertia_rule": "physical"}},
}


def human_step_at(speed: float) -> StepSpec:
    """The human step at ``speed`` [m/s] for Winter's walker: ``D = s(v)``, ``T = D / v``.

    (:func:`biped.steps.human_step` at Winter's leg length.)
    """
    return human_step(speed, leg_length=Params.human().leg_length)


def walker_config(walker: str, cost: str, speed: float | None = None, **changes: Any) -> StepConfig:
    """The step problem of a walker under a cost (``speed``: the human step at it; ``None``: the preset's).

    Raises
    ------
    ValueError
        For an unknown walker (or, from :func:`biped.optimisation.preset`, cost).
    """
    if walker not in WALKERS:
        raise ValueError(f"unknown walker {walker!r}; expected one of {tuple(WALKERS)}")
    spec = WALKERS[walker]
    fields = {**spec["changes"], "cost": cost, **changes}
    if speed is not None:
        fields["step"] = human_step_at(speed)
    return preset(spec["preset"], **fields)


def nominal_gait(solver: FixedRatioSolver, walker: str) -> Gait:
    """The walker's own-ratio optimum, continued from its preset's step (:func:`biped.codesign.nominal_gait`).

    Every start of the multi-start co-design is warm-started from this gait.
    """
    return codesign_nominal_gait(solver, preset(WALKERS[walker]["preset"]).step)


def mesh_text(meshes: Sequence[Sequence[int]]) -> str:
    """``"50: 5/6; 100: 2/2"``: verified / solves on each mesh of :attr:`biped.codesign.CodesignResult.meshes`."""
    return "; ".join(f"{m[0]}: {m[-1]}/{m[1]}" for m in meshes)


def _case(walker: str, cost: str, mass_rule: str, speed: float | None, *, cadence: str = "fixed",
          bounds: Sequence[float] = DEFAULT_RATIO_BOUNDS, starts: Sequence[float] | None = None,
          prune_starts: bool = False, refine_mesh: bool = True, max_intervals: int = MAX_INTERVALS,
          nodes: int | None = None) -> tuple[CodesignResult, float]:
    """The multi-start co-design behind a row, from the walker's nominal gait, and its wall time [s]."""
    if cadence not in CADENCES:
        raise ValueError(f"cadence must be one of {CADENCES}, got {cadence!r}")
    changes: dict[str, Any] = {"free_duration": cadence == "free"}
    if nodes is not None:
        changes["nodes"] = int(nodes)
    config = walker_config(walker, cost, speed, **changes)
    t0 = time.perf_counter()
    fixed = nominal_gait(FixedRatioSolver(config, mass_rule), walker)
    res = codesign(config, scaling=mass_rule, ratio_bounds=bounds, starts=starts, fixed=fixed,
                   prune_starts=prune_starts, refine_mesh=refine_mesh, max_intervals=max_intervals)
    return res, time.perf_counter() - t0


def _distinct(gaits: Sequence[Gait]) -> list[Gait]:
    """The distinct solves among the attempts (on a refined mesh starts may share one)."""
    return list({id(g): g for g in gaits}.values())


def optimum(walker: str, cost: str, mass_rule: str, speed: float | None = None, *,
            bounds: Sequence[float] = DEFAULT_RATIO_BOUNDS, starts: Sequence[float] | None = None,
            keep: bool = False, refine_mesh: bool = True, max_intervals: int = MAX_INTERVALS,
            nodes: int | None = None) -> dict[str, Any]:
    """The co-designed ratio of one walker, cost, mass rule and speed, multi-started over the bounds.

    The energetics chapter's row (``book/_data/energetics_optima.csv``).

    Parameters
    ----------
    walker : {"human", "robot"}
    cost : str
        A cost of the walker (:data:`WALKERS`).
    mass_rule : {"segment", "leg"}
    speed : float, optional
        Walking speed [m/s] with the human step there (``None``: the preset's step).
    bounds : (float, float)
        Bounds of the ratio.
    starts : sequence of float, optional
        Start ratios besides the nominal one (default :func:`biped.codesign.default_starts`).
    keep : bool
        Also return the optimal gait (key ``gait``) and the nominal one (``gait_nominal``).
    refine_mesh, max_intervals
        Mesh refinement of the co-design (:func:`biped.codesign.codesign`,
        :mod:`biped.meshrefine`; on by default: every number of the row is
        on the first mesh where none of its solves fails the mesh check).
    nodes : int, optional
        Intervals to start from (default: the walker's preset, 50 for the
        human and 25 for the robot).

    Returns
    -------
    dict
        ``walker, cost, mass_rule, speed, step_length`` [m], ``duration`` [s],
        ``nominal_ratio``, ``ratio`` (best converged), ``where``
        (``interior``/``lower``/``upper``), ``cost_opt`` and ``cost_nominal``
        (the objective, in the cost's units, at the optimum and at the
        walker's own ratio), ``loss_nominal`` (``cost_nominal / cost_opt - 1``),
        ``local_optima`` (count) and ``optima`` (``"r:J; ..."``, cheapest
        first), ``cot_metabolic`` of the optimal gait, the verdict of the
        optimum (``verified``, ``reason``) and of the nominal gait
        (``nominal_verified``), ``nodes`` (the mesh of the row), the
        co-design solves on that mesh (``solves``, ``converged``,
        ``verified_solves``; on a refined mesh the nominal start afresh and
        one per distinct coarse optimum: :attr:`biped.codesign.CodesignResult.meshes`),
        ``reasons`` (of the starts' final gaits), ``starts``, ``meshes``
        (:func:`mesh_text`) and ``wall_time_s``.
    """
    res, wall = _case(walker, cost, mass_rule, speed, bounds=bounds, starts=starts, refine_mesh=refine_mesh,
                      max_intervals=max_intervals, nodes=nodes)
    final = _distinct(res.attempts)
    _, solves, converged, verified = res.meshes[-1]  # every solve on the row's mesh (refined: the fresh nominal too)
    row = {
        "walker": walker, "cost": cost, "mass_rule": mass_rule,
        "speed": float(res.gait.step_length / res.gait.duration),
        "step_length": float(res.gait.step_length), "duration": float(res.gait.duration),
        "nominal_ratio": float(res.nominal_ratio), "ratio": float(res.ratio), "where": res.bound or "interior",
        "cost_opt": float(res.cost), "cost_nominal": float(res.cost_fixed),
        "loss_nominal": float(res.cost_fixed / res.cost - 1.0) if res.cost > 0 else math.nan,
        "local_optima": len(res.local_optima),
        "optima": "; ".join(f"{r:.3f}:{c:.5g}" for r, c in res.local_optima),
        "cot_metabolic": float(gait_costs(res.gait)["cot_metabolic"]),
        "verified": bool(res.gait.success), "reason": res.gait.reason or "",
        "nominal_verified": bool(res.gait_fixed.success), "nodes": int(res.nodes),
        "solves": solves, "converged": converged, "verified_solves": verified,
        "reasons": "; ".join(sorted({g.reason for g in final if not g.success and g.reason})),
        "starts": len(res.attempts), "meshes": mesh_text(res.meshes), "wall_time_s": round(wall, 1),
    }
    if keep:
        row.update(gait=res.gait, gait_nominal=res.gait_fixed)
    return row


def table_case(cost: str, mass_rule: str, cadence: str, speed: float, *,
               ratio_bounds: Sequence[float] = DEFAULT_RATIO_BOUNDS, starts: Sequence[float] | None = None,
               prune_starts: bool = True, nodes: int | None = None, refine_mesh: bool = True,
               max_intervals: int = MAX_INTERVALS) -> dict[str, Any]:
    """One row of :func:`human_ratio_table` (columns :data:`RATIO_TABLE_COLUMNS`).

    Raises
    ------
    ValueError
        For an unknown cost, mass rule or cadence, or a bad speed (naming it).
    """
    if cadence not in CADENCES:
        raise ValueError(f"cadence must be one of {CADENCES}, got {cadence!r}")
    step = human_step_at(speed)
    res, wall = _case("human", cost, mass_rule, speed, cadence=cadence, bounds=ratio_bounds, starts=starts,
                      prune_starts=prune_starts, refine_mesh=refine_mesh, max_intervals=max_intervals, nodes=nodes)
    g = res.gait
    costs = g.stats.get("costs", {})
    return {
        "cost": cost, "mass_rule": mass_rule, "cadence": cadence, "speed": float(step.speed),
        "step_length": float(g.step_length), "duration": float(g.duration),
        "steps_per_minute": 60.0 / float(g.duration), "ratio": float(res.ratio),
        "where": res.bound or "interior", "human_ratio": float(res.nominal_ratio),
        "objective": float(res.cost), "objective_human": float(res.cost_fixed),
        "reduction": None if math.isnan(res.reduction) else float(res.reduction),
        "cot_mechanical": float(costs.get("cot_mechanical", math.nan)),
        "cot_metabolic": float(costs.get("cot_metabolic", math.nan)),
        "local_optima": tuple((float(r), float(c)) for r, c in res.local_optima),
        "starts": len(res.candidates), "converged": res.converged_attempts,
        "verified": sum(ok for _, _, _, ok in res.candidates), "success": bool(res.success), "reason": res.reason,
        "nodes": int(res.nodes), "meshes": mesh_text(res.meshes), "solve_time_s": wall,
    }


def table_cases(costs: Sequence[str], mass_rules: Sequence[str], cadences: Sequence[str],
                speeds: Sequence[float]) -> list[tuple[str, str, str, float]]:
    """The cases ``(cost, mass_rule, cadence, speed)`` of :func:`human_ratio_table`, in its row order."""
    for c in cadences:
        if c not in CADENCES:
            raise ValueError(f"cadence must be one of {CADENCES}, got {c!r}")
    return [(cost, rule, cad, float(v)) for cost in costs for rule in mass_rules for cad in cadences for v in speeds]


def human_ratio_table(costs: Sequence[str] = TABLE_COSTS, mass_rules: Sequence[str] = TABLE_MASS_RULES,
                      speeds: Sequence[float] = TABLE_SPEEDS, cadences: Sequence[str] = CADENCES, *,
                      ratio_bounds: Sequence[float] = DEFAULT_RATIO_BOUNDS, starts: Sequence[float] | None = None,
                      prune_starts: bool = True, nodes: int | None = None, refine_mesh: bool = True,
                      max_intervals: int = MAX_INTERVALS, workers: int | None = None,
                      scheduler: str | None = None) -> list[dict[str, Any]]:
    """The optimal ratio of Winter's walker for every cost x mass rule x cadence x speed.

    Parameters
    ----------
    costs, mass_rules, speeds, cadences : sequences
        The cases (defaults :data:`TABLE_COSTS`, :data:`TABLE_MASS_RULES`,
        :data:`TABLE_SPEEDS` [m/s], :data:`CADENCES`).
    ratio_bounds : (float, float)
        Bounds of the ratio (default 0.5 to 2.0).
    starts, prune_starts
        Multi-start of :func:`biped.codesign.codesign` (default: five starts
        spread over the bounds besides the human ratio, pruned).
    nodes : int, optional
        Intervals (default: the ``human`` preset's 50).
    refine_mesh, max_intervals
        Mesh refinement of each case (:func:`biped.codesign.codesign`).
    workers, scheduler
        Run the cases on a Dask cluster (:func:`biped.sweep.executor`);
        default in this process.

    Returns
    -------
    list of dict
        One row per case, columns :data:`RATIO_TABLE_COLUMNS` (module
        docstring), in the order cost, mass rule, cadence, speed.
    """
    cases = table_cases(costs, mass_rules, cadences, speeds)
    options = {"ratio_bounds": tuple(ratio_bounds), "starts": starts, "prune_starts": prune_starts, "nodes": nodes,
               "refine_mesh": refine_mesh, "max_intervals": max_intervals}
    with executor(workers, scheduler) as pool:
        futures = [pool.submit(table_case, *case, **options) for case in cases]
        return [f.result() for f in futures]
