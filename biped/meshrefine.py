"""Mesh refinement: a solve rejected for its mesh is solved again on twice the intervals.

:func:`biped.verification.verify` rejects a converged gait as
``"inaccurate_mesh"`` when the dynamics integrated over one interval from
its start node end farther from the next node than a tenth of the
tolerances: the transcription's ``N`` intervals do not resolve the motion.
That is a property of the mesh, not of the design, and the remedy of
direct-collocation tools (GPOPS-II, pycollo: solve, estimate the mesh error,
refine, solve again from the coarse solution) applies.  The policy here is
the simplest honest one:

* a gait whose verdict is ``"inaccurate_mesh"`` on ``N`` intervals is solved
  again on ``2 N``, warm-started from the coarse gait interpolated onto the
  fine mesh (:meth:`biped.optimisation.StepProblem.solve` interpolates a gait
  of another mesh as a primal guess);
* this repeats while the verdict is ``"inaccurate_mesh"`` and ``2 N`` does
  not exceed ``max_intervals`` (default :data:`MAX_INTERVALS`); a gait still
  rejected there keeps its verdict (it is reported as not verified);
* other verdicts (``not_converged``, ``defect``, ``not_trackable``) are not
  mesh errors and are not refined;
* the gait carries the meshes it was solved on
  (``gait.stats["meshes"]``: ``((N, verdict), ...)``, ``verdict`` the
  reason or ``"verified"``) and ``gait.nodes`` is the mesh of its verdict.

Uniform refinement (every interval halved) rather than GPOPS's per-interval
error-driven refinement keeps one mesh per solve and the step problem's
public constructor; it costs at most a few more solves here.  A design
optimum is re-*optimised* on the fine mesh (:func:`biped.codesign.codesign`,
``refine_mesh=True``), not only re-checked; a sweep point is refined by
:class:`biped.codesign.FixedRatioSolver` (``refine_mesh=True``).

Examples
--------
>>> finer_mesh(25, 200), finer_mesh(100, 200), finer_mesh(128, 200)
(50, 200, None)
>>> check_max_intervals(100, 50)
100
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Iterable

__all__ = ["MAX_INTERVALS", "MESH_REASON", "check_max_intervals", "finer_mesh", "inaccurate", "mesh_label",
           "mesh_history", "with_meshes", "after_mesh", "refine_gait"]

#: Default largest mesh [intervals] the refinement goes to (25 -> 50 -> 100 -> 200).
MAX_INTERVALS = 200
#: The verdict that triggers a refinement (:data:`biped.verification.REASONS`).
MESH_REASON = "inaccurate_mesh"


def check_max_intervals(max_intervals: Any, nodes: int | None = None) -> int:
    """``max_intervals`` as an int, or ValueError naming it (an integer >= 2, and >= ``nodes`` if given)."""
    if isinstance(max_intervals, bool) or not isinstance(max_intervals, int) or max_intervals < 2:
        raise ValueError(f"max_intervals must be an integer >= 2, got {max_intervals!r}")
    if nodes is not None and max_intervals < nodes:
        raise ValueError(f"max_intervals ({max_intervals}) is below the problem's {nodes} intervals")
    return int(max_intervals)


def finer_mesh(nodes: int, max_intervals: int = MAX_INTERVALS) -> int | None:
    """The next mesh, ``2 * nodes`` intervals, or ``None`` beyond ``max_intervals``."""
    return 2 * int(nodes) if 2 * int(nodes) <= max_intervals else None


def inaccurate(gaits: Iterable[Any]) -> bool:
    """Whether any of ``gaits`` was rejected for its mesh (verdict :data:`MESH_REASON`)."""
    return any(g.reason == MESH_REASON for g in gaits)


def mesh_label(gait: Any) -> str:
    """``"verified"`` or the gait's reason (the second entry of ``stats["meshes"]``)."""
    return "verified" if gait.success else str(gait.reason)


def with_meshes(gait: Any, meshes: Iterable[tuple[int, str]]) -> Any:
    """``gait`` with ``stats["meshes"]`` set to ``meshes`` (``((N, verdict), ...)``, coarsest first)."""
    return dataclasses.replace(gait, stats={**gait.stats, "meshes": tuple((int(n), str(v)) for n, v in meshes)})


def mesh_history(gait: Any) -> list[tuple[int, str]]:
    """The meshes ``gait`` was solved on (``stats["meshes"]``), or its own mesh if it has none recorded."""
    return list(gait.stats.get("meshes") or ()) or [(gait.nodes, mesh_label(gait))]


def after_mesh(coarse: Any, fine: Any) -> Any:
    """``fine`` (solved from ``coarse`` on a finer mesh) with the meshes of ``coarse`` and its own."""
    return with_meshes(fine, [*mesh_history(coarse), (fine.nodes, mesh_label(fine))])


def refine_gait(solve_on: Callable[[int, Any], Any], gait: Any, max_intervals: int = MAX_INTERVALS) -> Any:
    """Solve again on ``2 N``, ``4 N``... intervals while ``gait`` is rejected for its mesh.

    Parameters
    ----------
    solve_on : callable
        ``solve_on(nodes, coarse) -> Gait``: the same problem on ``nodes``
        intervals, warm-started from the gait ``coarse`` of the mesh before.
    gait : Gait
        The solve on its own mesh (``gait.nodes`` intervals).
    max_intervals : int
        Largest mesh tried.

    Returns
    -------
    Gait
        The gait on the first mesh where it is not rejected for the mesh (or
        on the last mesh tried), with ``stats["meshes"]`` (module docstring).
        A gait that needed no refinement is returned with its one mesh.
    """
    gait = with_meshes(gait, mesh_history(gait))
    while gait.reason == MESH_REASON:
        nodes = finer_mesh(gait.nodes, max_intervals)
        if nodes is None:
            break
        gait = after_mesh(gait, solve_on(nodes, gait))
    return gait
