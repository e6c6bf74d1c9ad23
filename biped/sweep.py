"""Nested co-design: solve the fixed-ratio problem over a grid of ratios.

The *nested* (or sequential) approach to co-design keeps the design outside
the trajectory optimisation: for each tibia/femur ratio ``r`` of a grid the
fixed-ratio step problem is solved, giving the curve ``J*(r)``, and the best
grid point (refined by a bounded scalar search) is the design.  It is slower
than the simultaneous approach of :mod:`biped.codesign` but it shows the whole
curve, and with it whether the optimum is interior and whether the problem
has several local optima.

Two things make the sweep robust and fast:

* **warm starts along the grid**: each point starts from the solution of its
  neighbour, which is already nearly right;
* **two branches**: a nonlinear programme can converge to different local
  optima at neighbouring ratios, depending on where it starts.  The grid is
  therefore swept *up* (increasing ratio) and *down*, and the lower cost is
  kept at every point; :attr:`SweepResult.branches_differ` marks the points
  where the two branches disagree.

The solver is anything that maps ``(ratio, warm)`` to a :class:`PointSolution`
(:class:`RatioSolver`); :mod:`biped.codesign` builds one from a step problem.

Batches of independent solves (here: the branches) run through a
``concurrent.futures``-style executor (:func:`executor`): in this process by
default, on a ``dask.distributed.LocalCluster`` of ``workers`` processes, or
on an existing Dask cluster given by its ``scheduler`` address
(``"tcp://HOST:PORT"``), which is how a user outgrows one machine.  A worker
builds its solver from a picklable zero-argument *factory* once and keeps it
for every later task (:func:`worker_solver`), so the compiled problem is
built, or loaded from the disk cache, once per worker and not per task.

**The co-design map** (:func:`sweep_map`) repeats the two-branch sweep at
several walking speeds, the step following the speed by one of
:data:`STEP_RULES`, and returns a :class:`MapResult` (cost and verdict of
every ratio x speed point); its ``2 x (number of speeds)`` branches are the
tasks of one executor (:func:`sweep_grid`), so a Dask cluster runs them in
parallel and gets the same numbers as this process.
"""

from __future__ import annotations

import json
import contextlib
import logging
import math
import pickle
from concurrent.futures import Executor, Future, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Protocol, Sequence

import numpy as np

__all__ = [
    "PointSolution",
    "RatioSolver",
    "SweepResult",
    "sweep",
    "executor",
    "InProcessExecutor",
    "worker_solver",
    "refine_minimum",
    "ratio_grid",
    "BRANCHES",
    "CSV_COLUMNS",
    "MapResult",
    "sweep_map",
    "sweep_grid",
    "map_step",
    "STEP_RULES",
    "SEED_STARTS",
    "SEED_RTOL",
    "SpeedSeed",
    "speed_seeds",
    "path_gaps",
    "PATH_NEIGHBOURS",
    "MAP_CSV_COLUMNS",
    "read_map_csv",
]

#: Sweep directions: increasing and decreasing ratio.
BRANCHES: tuple[str, ...] = ("up", "down")
#: Columns of :meth:`SweepResult.to_csv`.
CSV_COLUMNS: tuple[str, ...] = (
    "ratio", "cost", "branch", "success", "cost_up", "success_up",
    "cost_down", "success_down", "branches_differ", "reason",
)


@dataclass(frozen=True)
class PointSolution:
    """The fixed-ratio problem solved at one ratio.

    Attributes
    ----------
    ratio : float
        Tibia/femur length ratio ``l_t / l_f``.
    cost : float
        Optimal cost (``nan`` if the solver failed to return one).
    success : bool
        Whether the solver's result is a verified solution (for a step
        problem: converged and verified, :attr:`biped.gait.Gait.success`).
    warm : object
        What the next solve is warm-started from (typically the primal and
        dual solution); must be picklable for ``processes > 1``.
    data : object
        Anything else the caller wants to keep (e.g. the trajectory).
    converged : bool or None
        Whether the NLP solver converged (``None``: not reported).
    reason : str or None
        Why the point is not a success (:data:`biped.verification.REASONS`).
    """

    ratio: float
    cost: float
    success: bool
    warm: Any = field(default=None, repr=False, compare=False)
    data: Any = field(default=None, repr=False, compare=False)
    converged: bool | None = None
    reason: str | None = None

    @property
    def kept(self) -> bool:
        """Whether the sweep keeps this point: verified, or at least converged.

        A sweep compares the NLP's optima over the ratios; whether each is
        also verified (:mod:`biped.verification`) is in ``success``/``reason``
        and the CSV, and the CLI's exit code says whether every kept point is.
        """
        return bool(self.success) or bool(self.converged)


class RatioSolver(Protocol):
    """Solves the fixed-ratio problem: ``solver(ratio, warm) -> PointSolution``.

    ``warm`` is ``None`` for a cold start (the solver's own initial guess) or
    the :attr:`PointSolution.warm` of an earlier solve.
    """

    def __call__(self, ratio: float, warm: Any | None) -> PointSolution:  # pragma: no cover
        ...


def ratio_grid(lo: float, hi: float, n: int) -> np.ndarray:
    """``n`` equally spaced ratios from ``lo`` to ``hi`` (both included).

    Parameters
    ----------
    lo, hi : float
        Bounds of the tibia/femur ratio, ``0 < lo < hi``.
    n : int
        Number of points, >= 2.

    Returns
    -------
    ndarray, shape (n,)

    Examples
    --------
    >>> ratio_grid(0.5, 1.5, 5).tolist()
    [0.5, 0.75, 1.0, 1.25, 1.5]
    """
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 2:
        raise ValueError(f"a ratio grid needs an integer number of points >= 2, got {n!r}")
    lo, hi = float(lo), float(hi)
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo <= 0 or hi <= lo:
        raise ValueError(f"ratio grid bounds must satisfy 0 < lo < hi, got lo={lo!r}, hi={hi!r}")
    return np.linspace(lo, hi, int(n))


def _check_grid(values: Any, name: str, min_size: int, unit: str = "") -> np.ndarray:
    """``values`` as a strictly increasing 1-d array of at least ``min_size`` finite positive numbers."""
    a = np.asarray(values, dtype=float)
    if a.ndim != 1 or a.size < min_size:
        what = "value" if min_size == 1 else "values"
        raise ValueError(f"{name} must be a 1-d grid of at least {min_size} {what}, got shape {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(a <= 0):
        bad = a[~np.isfinite(a) | (a <= 0)][0]
        raise ValueError(f"{name} must be finite and > 0{unit}, got {bad!r}")
    if np.any(np.diff(a) <= 0):
        raise ValueError(f"{name} must be strictly increasing")
    return a


def _check_ratios(ratios: Any) -> np.ndarray:
    return _check_grid(ratios, "ratios", 2)


@dataclass(frozen=True)
class SweepResult:
    """Cost against ratio from an up and a down sweep.

    Attributes
    ----------
    ratios : ndarray, shape (n,)
        The grid, increasing.
    up, down : tuple of PointSolution, length n (or empty)
        Solutions of each branch, both ordered by increasing ratio.
    rtol : float
        Relative cost difference above which two branches count as different
        optima (:attr:`branches_differ`).
    """

    ratios: np.ndarray
    up: tuple[PointSolution, ...]
    down: tuple[PointSolution, ...]
    rtol: float = 1e-3

    # ---- per-branch arrays
    def _branch(self, name: str) -> tuple[PointSolution, ...]:
        return self.up if name == "up" else self.down

    def branch_cost(self, name: str) -> np.ndarray:
        """Cost of one branch, ``nan`` where it failed, shape (n,)."""
        sols = self._branch(name)
        if not sols:
            return np.full(self.ratios.shape, np.nan)
        return np.array([s.cost if s.kept else np.nan for s in sols], dtype=float)

    @property
    def cost_up(self) -> np.ndarray:
        """Cost of the up branch, shape (n,) (``nan`` where it failed)."""
        return self.branch_cost("up")

    @property
    def cost_down(self) -> np.ndarray:
        """Cost of the down branch, shape (n,) (``nan`` where it failed)."""
        return self.branch_cost("down")

    # ---- lower envelope
    @property
    def branch(self) -> np.ndarray:
        """Which branch is kept at each point (``"up"``, ``"down"`` or ``""`` if both failed)."""
        up, down = self.cost_up, self.cost_down
        out = np.where(np.isnan(down) | (up <= down), "up", "down")
        out = np.where(np.isnan(up) & ~np.isnan(down), "down", out)
        return np.where(np.isnan(up) & np.isnan(down), "", out).astype(str)

    @property
    def cost(self) -> np.ndarray:
        """Lower of the two branches' costs, shape (n,); ``nan`` where both failed."""
        return np.fmin(self.cost_up, self.cost_down)

    @property
    def success(self) -> np.ndarray:
        """Whether at least one branch has a kept solution (:attr:`PointSolution.kept`), shape (n,)."""
        return ~np.isnan(self.cost)

    @property
    def branches_differ(self) -> np.ndarray:
        """Points where both branches converged to costs differing by more than ``rtol``, shape (n,)."""
        up, down = self.cost_up, self.cost_down
        both = ~np.isnan(up) & ~np.isnan(down)
        scale = np.maximum(np.abs(np.where(both, np.fmin(up, down), 1.0)), 1e-12)
        return both & (np.abs(np.where(both, up - down, 0.0)) > self.rtol * scale)

    def solution(self, index: int) -> PointSolution:
        """The kept (lower-branch) solution at grid point ``index``."""
        name = self.branch[index]
        if not name:
            raise ValueError(f"no branch converged at ratio {self.ratios[index]:.4f}")
        return self._branch(str(name))[index]

    @property
    def best_index(self) -> int:
        """Index of the lowest converged cost."""
        if not np.any(self.success):
            raise ValueError("no point of the sweep converged")
        return int(np.nanargmin(self.cost))

    @property
    def best_ratio(self) -> float:
        """Grid ratio of the lowest cost."""
        return float(self.ratios[self.best_index])

    @property
    def best_cost(self) -> float:
        """Lowest converged cost on the grid."""
        return float(self.cost[self.best_index])

    @property
    def best_at_bound(self) -> bool:
        """Whether the grid minimum is the first or the last grid point."""
        return self.best_index in (0, len(self.ratios) - 1)

    def nearest(self, ratio: float) -> PointSolution:
        """Kept solution at the converged grid point nearest to ``ratio``."""
        ok = np.flatnonzero(self.success)
        if ok.size == 0:
            raise ValueError("no point of the sweep converged")
        return self.solution(int(ok[np.argmin(np.abs(self.ratios[ok] - ratio))]))

    # ---- export
    def rows(self) -> list[dict[str, Any]]:
        """One dict per grid point with the keys of :data:`CSV_COLUMNS`."""
        out = []
        up, down, cost = self.cost_up, self.cost_down, self.cost
        differ, branch = self.branches_differ, self.branch

        def num(v: float) -> float | None:
            return None if math.isnan(v) else float(v)

        for i, r in enumerate(self.ratios):
            out.append({
                "ratio": float(r),
                "cost": num(cost[i]),
                "branch": str(branch[i]),
                "success": self.verified(i),
                "cost_up": num(up[i]),
                "success_up": bool(self.up[i].success) if self.up else False,
                "cost_down": num(down[i]),
                "success_down": bool(self.down[i].success) if self.down else False,
                "branches_differ": bool(differ[i]),
                "reason": self._reason(i),
            })
        return out

    def verified(self, i: int) -> bool:
        """Whether the kept solution at grid point ``i`` is verified (not only converged)."""
        return bool(self.success[i]) and bool(self.solution(i).success)

    def _reason(self, i: int) -> str | None:
        """Why grid point ``i`` has no verified solution (``None`` if it has one)."""
        if self.verified(i):
            return None
        if self.success[i] and self.solution(i).reason:
            return self.solution(i).reason
        reasons = [b[i].reason for b in (self.up, self.down) if b and b[i].reason]
        return reasons[0] if reasons else "failed"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary: the rows and the grid minimum."""
        best: dict[str, Any] = {}
        if np.any(self.success):
            best = {"ratio": self.best_ratio, "cost": self.best_cost, "at_bound": self.best_at_bound}
        return {"points": self.rows(), "best": best, "rtol": self.rtol}

    def to_json(self, path: str | Path | None = None) -> str:
        """The summary as JSON text (also written to ``path`` if given)."""
        text = json.dumps(self.to_dict(), indent=1)
        if path is not None:
            from .files import atomic_write  # never half a file

            atomic_write(path, text + "\n")
        return text

    def to_csv(self, path: str | Path | None = None) -> str:
        """The rows as CSV text (empty fields for failed solves; also written to ``path``)."""
        from .files import csv_text  # never half a file

        return csv_text(CSV_COLUMNS, self.rows(), path)


def _run_branch(
    solver: RatioSolver,
    ratios: np.ndarray,
    name: str,
    warm_start: Any,
    tick: Callable[[], None],
    first: PointSolution | None = None,
) -> list[PointSolution]:
    """Solve along one branch, each point warm-started from the last converged one.

    ``first``, if given, is the branch's first point already solved (the
    speed continuation of :func:`sweep_grid`); the branch goes on from it.
    """
    order = range(len(ratios)) if name == "up" else range(len(ratios) - 1, -1, -1)
    warm = warm_start
    out: dict[int, PointSolution] = {}
    for i in order:
        sol = first if first is not None and not out else solver(float(ratios[i]), warm)
        out[i] = sol
        # A failed solve is a bad place to start the next one from: keep the last good one
        # (a converged but unverified one still is a good start).
        if sol.success or sol.converged:
            warm = sol.warm
        tick()
    return [out[i] for i in range(len(ratios))]


class InProcessExecutor(Executor):
    """A ``concurrent.futures.Executor`` that runs each task at once, in this process."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        """Run ``fn(*args, **kwargs)`` now; return a finished future with its result or error."""
        future: Future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - handed to the caller through the future
            future.set_exception(exc)
        return future


@contextlib.contextmanager
def executor(workers: int | None = None, scheduler: str | None = None) -> Iterator[Executor]:
    """The executor for a batch of independent solves.

    Parameters
    ----------
    workers : int, optional
        Start a ``dask.distributed.LocalCluster`` with this many worker
        processes (one thread each) for the duration of the block.
    scheduler : str, optional
        Address of an existing Dask scheduler, ``"tcp://HOST:PORT"``.

    Yields
    ------
    concurrent.futures.Executor
        :class:`InProcessExecutor` when neither is given.

    Raises
    ------
    ValueError
        For both given, a non-positive ``workers`` or a malformed address.
    """
    if workers is not None and scheduler is not None:
        raise ValueError("pass workers= (a local cluster) or scheduler= (an existing one), not both")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    if scheduler is not None and not (isinstance(scheduler, str) and "://" in scheduler):
        raise ValueError(f"scheduler must be an address like 'tcp://127.0.0.1:8786', got {scheduler!r}")
    if workers is None and scheduler is None:
        yield InProcessExecutor()
        return
    from dask.distributed import Client, LocalCluster

    with contextlib.ExitStack() as stack:
        if scheduler is None:
            cluster = stack.enter_context(LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                                       dashboard_address=None, silence_logs=logging.ERROR))
            client = stack.enter_context(Client(cluster))
        else:
            client = stack.enter_context(Client(scheduler, timeout=30))
        yield client.get_executor()


# Solvers built in this process (a Dask worker keeps them between tasks), by pickled factory.
_SOLVERS: dict[Any, tuple[Any, Any]] = {}


def worker_solver(factory: Callable[[], RatioSolver]) -> RatioSolver:
    """``factory()``, built once per process and factory and then reused.

    Factories are told apart by their pickle (equal factories sent to a Dask
    worker share one solver); one that cannot be pickled, which is fine in
    this process, by its identity (the factory is kept, so its id is not reused).
    """
    try:
        key: Any = pickle.dumps(factory)
    except (pickle.PicklingError, AttributeError, TypeError):
        key = ("id", id(factory))
    if key not in _SOLVERS:
        _SOLVERS[key] = (factory, factory())
    return _SOLVERS[key][1]


def _worker_branch(factory: Callable[[], RatioSolver], ratios: np.ndarray, name: str,
                   warm_start: Any, first: PointSolution | None = None) -> list[PointSolution]:
    return _run_branch(worker_solver(factory), ratios, name, warm_start, lambda: None, first)


def _worker_speed_chain(factories: Sequence[Callable[[], RatioSolver]], ratio: float, order: Sequence[int],
                        chained: bool) -> list[PointSolution]:
    """One ratio solved at the speeds ``order``: each from the last converged one (``chained``) or cold."""
    warm, out = None, []
    for j in order:
        sol = worker_solver(factories[j])(float(ratio), warm if chained else None)
        if chained and (sol.success or sol.converged):
            warm = sol.warm
        out.append(sol)
    return out


def _progress_bar(total: int, enabled: bool, desc: str) -> Any:
    from tqdm.auto import tqdm

    return tqdm(total=total, disable=not enabled, desc=desc, unit="solve", leave=True)


def _check_sweep(ratios: Any, branches: Iterable[str], processes: int | None, workers: int | None,
                 scheduler: str | None, rtol: Any) -> tuple[np.ndarray, list[str], int | None]:
    """Validated grid, branch names and worker count (``processes=2`` read as ``workers=2``)."""
    r = _check_ratios(ratios)
    names = list(branches)
    if not names or any(b not in BRANCHES for b in names) or len(set(names)) != len(names):
        raise ValueError(f"branches must be distinct values from {BRANCHES}, got {names!r}")
    if processes not in (None, 1, 2):
        raise ValueError(f"processes must be 1 or 2 (one per branch), got {processes!r}")
    if processes == 2 and workers is None and scheduler is None:
        workers = 2
    if not (isinstance(rtol, (int, float)) and math.isfinite(rtol) and rtol >= 0):
        raise ValueError(f"rtol must be a finite number >= 0, got {rtol!r}")
    return r, names, workers


def _local_solver(solver: RatioSolver | None, factory: Callable[[], RatioSolver] | None,
                     remote: bool) -> RatioSolver | None:
    """The in-process solver (``None`` on a cluster, where each worker builds its own from ``factory``)."""
    if remote:
        if factory is None:
            raise ValueError("a sweep on Dask workers needs a picklable factory")
        return None
    if solver is None:
        if factory is None:
            raise ValueError("sweep needs a solver or a factory")
        solver = factory()
    return solver


def _run_branches(pool: Executor, solver: RatioSolver | None, factory: Callable[[], RatioSolver] | None,
                  r: np.ndarray, names: list[str], warm_start: Any, bar: Any) -> dict[str, list[PointSolution]]:
    """Every branch through ``pool``: in this process point by point, on a cluster one task per branch."""
    if solver is not None:
        return {name: pool.submit(_run_branch, solver, r, name, warm_start, lambda: bar.update(1)).result()
                for name in names}
    futures = {pool.submit(_worker_branch, factory, r, name, warm_start): name for name in names}
    results = {}
    for future in as_completed(futures):
        results[futures[future]] = future.result()
        bar.update(len(r))
    return results


def sweep(
    solver: RatioSolver | None,
    ratios: Sequence[float] | np.ndarray,
    *,
    branches: Iterable[str] = BRANCHES,
    warm_start: Any = None,
    factory: Callable[[], RatioSolver] | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    processes: int | None = None,
    progress: bool = True,
    rtol: float = 1e-3,
) -> SweepResult:
    """Solve the fixed-ratio problem over a grid, warm-started, up and down.

    Parameters
    ----------
    solver : RatioSolver or None
        Solves one ratio in this process (default executor).
    ratios : array_like, shape (n,)
        Strictly increasing grid of tibia/femur ratios.
    branches : iterable of {"up", "down"}
        Which directions to sweep.  Each branch starts from ``warm_start`` at
        its first point (the lowest ratio for "up", the highest for "down").
    warm_start : object, optional
        Warm start of each branch's first point (``None``: cold start).
    factory : callable, optional
        Picklable zero-argument callable returning a :class:`RatioSolver`;
        needed with ``workers``/``scheduler`` (called once per worker), and
        used here when ``solver`` is None.
    workers : int, optional
        Run the branches on a local Dask cluster of this many processes.
    scheduler : str, optional
        Run the branches on an existing Dask cluster (``"tcp://HOST:PORT"``).
    processes : {1, 2}, optional
        Deprecated: ``processes=2`` is ``workers=2``.
    progress : bool
        Show a ``tqdm.auto`` progress bar (per point in this process, per
        branch on a cluster).
    rtol : float
        Relative cost difference for :attr:`SweepResult.branches_differ`.

    Returns
    -------
    SweepResult

    Examples
    --------
    A toy "solver" with two local optima ``a`` and ``b``: it stays on the
    branch it was warm-started from, and ``a`` ends at r = 1.5.  The up sweep
    follows ``a``, the down sweep follows ``b``; the lower one is kept.

    >>> def toy(r, warm):
    ...     branch = warm if warm is not None else ("a" if r < 1 else "b")
    ...     if branch == "a" and r > 1.5:
    ...         branch = "b"
    ...     cost = (r - 0.8) ** 2 if branch == "a" else (r - 1.2) ** 2 + 0.1
    ...     return PointSolution(r, cost, True, warm=branch)
    >>> res = sweep(toy, [0.5, 1.0, 1.5, 2.0], progress=False)
    >>> res.branch.tolist(), res.branches_differ.tolist()
    (['up', 'up', 'down', 'up'], [True, True, True, False])
    """
    r, names, workers = _check_sweep(ratios, branches, processes, workers, scheduler, rtol)
    solver = _local_solver(solver, factory, workers is not None or scheduler is not None)
    bar = _progress_bar(len(r) * len(names), progress, f"sweep {r[0]:.2f}..{r[-1]:.2f}")
    try:
        with executor(workers, scheduler) as pool:
            results = _run_branches(pool, solver, factory, r, names, warm_start, bar)
    finally:
        bar.close()
    return SweepResult(r, tuple(results.get("up", ())), tuple(results.get("down", ())), rtol=float(rtol))


def refine_minimum(
    solver: RatioSolver,
    result: SweepResult,
    *,
    xtol: float = 1e-4,
    maxiter: int = 30,
) -> PointSolution:
    """Refine the sweep's minimum by a bounded scalar search between its grid neighbours.

    Every trial ratio is warm-started from the kept solution at the nearest
    grid point, so the search stays on the lower branch.

    Parameters
    ----------
    solver : RatioSolver
    result : SweepResult
    xtol : float
        Tolerance on the ratio.
    maxiter : int
        Maximum number of solves.

    Returns
    -------
    PointSolution
        The best solve found (possibly the grid point itself).
    """
    from scipy.optimize import minimize_scalar

    i = result.best_index
    n = len(result.ratios)
    lo = result.ratios[max(i - 1, 0)]
    hi = result.ratios[min(i + 1, n - 1)]
    best = result.solution(i)
    tried: list[PointSolution] = [best]

    def f(x: float) -> float:
        sol = solver(float(x), result.nearest(x).warm)
        tried.append(sol)
        return sol.cost if sol.kept and math.isfinite(sol.cost) else math.inf

    minimize_scalar(f, bounds=(float(lo), float(hi)), method="bounded", options={"xatol": xtol, "maxiter": maxiter})
    good = [s for s in tried if s.kept and math.isfinite(s.cost)]
    return min(good, key=lambda s: s.cost)


# ======================================================== ratio x speed map
#: How the step follows the walking speed in :func:`sweep_map`: ``"human"``
#: lengthens the step and quickens the cadence together
#: (:func:`biped.steps.human_step`); ``"cadence"`` keeps the configuration's
#: step length and changes only the duration, ``T = D / v``.
STEP_RULES: tuple[str, ...] = ("human", "cadence")
#: Columns of :meth:`MapResult.to_csv`.
MAP_CSV_COLUMNS: tuple[str, ...] = ("speed", "step_length", "duration", *CSV_COLUMNS)


def map_step(speed: float, step_rule: str, step_length: float, leg_length: float) -> Any:
    """The walking step at ``speed`` [m/s] under ``step_rule`` (:data:`STEP_RULES`).

    Parameters
    ----------
    speed : float
        Walking speed [m/s], > 0.
    step_rule : {"human", "cadence"}
    step_length : float
        The configuration's step length [m] (kept by ``"cadence"``).
    leg_length : float
        The walker's leg length [m] (scales ``"human"``).

    Returns
    -------
    biped.steps.StepSpec

    Examples
    --------
    >>> s = map_step(0.625, "cadence", 0.5, 0.8)
    >>> round(s.step_length, 3), round(s.duration, 3)
    (0.5, 0.8)
    """
    from .steps import StepSpec, human_step

    if step_rule not in STEP_RULES:
        raise ValueError(f"step_rule must be one of {STEP_RULES}, got {step_rule!r}")
    if step_rule == "human":
        return human_step(speed, leg_length=leg_length)
    v = float(speed)
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"walking speed must be a finite number > 0 m/s, got {speed!r}")
    return StepSpec(step_length, step_length / v)


@dataclass(frozen=True)
class MapResult:
    """Optimal cost over a ratio x speed grid: one :class:`SweepResult` per speed.

    Attributes
    ----------
    ratios : ndarray, shape (n,)
        Tibia/femur ratios, increasing.
    speeds : ndarray, shape (m,)
        Walking speeds [m/s], increasing.
    sweeps : tuple of SweepResult, length m
        The up and down sweep over ``ratios`` at each speed.
    steps : tuple of (float, float), length m
        Step length [m] and duration [s] walked at each speed.
    seeds : tuple of dict, length m (or empty)
        The speed continuation of each row's first points
        (:func:`speed_seeds`): ``{"up": SpeedSeed, "down": SpeedSeed}`` per speed.
    """

    ratios: np.ndarray
    speeds: np.ndarray
    sweeps: tuple[SweepResult, ...]
    steps: tuple[tuple[float, float], ...]
    seeds: tuple[dict[str, SpeedSeed], ...] = ()

    def seed_rows(self) -> list[dict[str, Any]]:
        """One JSON-ready dict per speed and branch: :meth:`SpeedSeed.to_dict` with the speed and branch."""
        return [{"speed": float(v), "branch": name, **seed[name].to_dict()}
                for v, seed in zip(self.speeds, self.seeds) for name in BRANCHES]

    @property
    def cost(self) -> np.ndarray:
        """Lower-branch optimal cost, shape (m, n) (speed, ratio); ``nan`` where both branches failed."""
        return np.array([s.cost for s in self.sweeps], dtype=float)

    @property
    def verified(self) -> np.ndarray:
        """Whether the kept solution of each point is verified, shape (m, n) (bool)."""
        return np.array([[s.verified(i) for i in range(len(self.ratios))] for s in self.sweeps], dtype=bool)

    @property
    def best_ratio(self) -> np.ndarray:
        """Grid ratio of least cost at each speed, shape (m,) (``nan`` if no point converged)."""
        return np.array([s.best_ratio if np.any(s.success) else np.nan for s in self.sweeps])

    def solution(self, j: int, i: int) -> PointSolution:
        """The kept solution at speed ``j`` and ratio ``i``."""
        return self.sweeps[j].solution(i)

    def rows(self) -> list[dict[str, Any]]:
        """One dict per grid point (speed-major) with the keys of :data:`MAP_CSV_COLUMNS`."""
        out = []
        for v, (D, T), s in zip(self.speeds, self.steps, self.sweeps):
            out += [{"speed": float(v), "step_length": float(D), "duration": float(T), **row} for row in s.rows()]
        return out

    def to_csv(self, path: str | Path | None = None) -> str:
        """The rows as CSV text (empty fields for failed solves; also written to ``path``)."""
        from .files import csv_text  # never half a file

        return csv_text(MAP_CSV_COLUMNS, self.rows(), path)


def _check_speeds(speeds: Any) -> np.ndarray:
    return _check_grid(speeds, "speeds", 1, " m/s")


def sweep_grid(
    factories: Sequence[Callable[[], RatioSolver]],
    ratios: Sequence[float] | np.ndarray,
    *,
    executor: Executor,
    warm_start: Any = None,
    progress: bool = True,
    rtol: float = 1e-3,
    continuation: bool = False,
) -> list[SweepResult] | tuple[list[SweepResult], dict[tuple[int, str], SpeedSeed]]:
    """One two-branch sweep over ``ratios`` per solver factory, every branch one task of ``executor``.

    Parameters
    ----------
    factories : sequence of callable, length m
        Picklable zero-argument callables returning a :class:`RatioSolver`
        (e.g. one per walking speed); each is built once per process
        (:func:`worker_solver`).
    ratios : array_like, shape (n,)
        Strictly increasing grid.
    executor : concurrent.futures.Executor
        Where the ``2 m`` branch tasks run (:func:`biped.sweep.executor`).
    warm_start : object, optional
        Warm start of every branch's first point.
    progress : bool
        A tqdm bar, one tick per point as its branch finishes.
    rtol : float
        See :attr:`SweepResult.branches_differ`.
    continuation : bool
        Solve each branch's first point cold and continued along the
        factories from both ends (:func:`speed_seeds`; the factories must be
        ordered, e.g. by speed), sweep the branch from each distinct optimum
        found there and keep, point by point, the best verified solution.

    Returns
    -------
    list of SweepResult, length m
        With ``continuation``: ``(sweeps, seeds)``, ``seeds`` as :func:`speed_seeds` returns.

    Examples
    --------
    >>> from functools import partial
    >>> class Bowl:
    ...     def __init__(self, r0):
    ...         self.r0 = r0
    ...     def __call__(self, r, warm):
    ...         return PointSolution(r, (r - self.r0) ** 2, True, warm=r)
    >>> res = sweep_grid([partial(Bowl, 1.0), partial(Bowl, 1.5)], [0.5, 1.0, 1.5],
    ...                  executor=InProcessExecutor(), progress=False)
    >>> [s.best_ratio for s in res]
    [1.0, 1.5]
    """
    r = _check_ratios(ratios)
    bar = _progress_bar(len(r) * len(BRANCHES) * len(factories), progress, f"map {len(factories)} x {len(r)}")
    seeds: dict[tuple[int, str], SpeedSeed] = {}
    try:
        if continuation:
            if warm_start is not None:
                raise ValueError("continuation starts each row's first point itself: pass warm_start=None")
            seeds = speed_seeds(factories, r, executor=executor)
        # one branch per distinct first-point optimum (without continuation: one, from warm_start)
        starts = {(j, name): seeds[j, name].starts if seeds else ("cold",)
                  for j in range(len(factories)) for name in BRANCHES}
        futures = {executor.submit(_worker_branch, factories[j], r, name, warm_start,
                                   seeds[j, name].candidates[start] if seeds else None): (j, name, start)
                   for (j, name), names in starts.items() for start in names}
        bar.total = len(r) * len(futures)
        bar.refresh()
        results: dict[tuple[int, str, str], list[PointSolution]] = {}
        for future in as_completed(futures):
            results[futures[future]] = future.result()
            bar.update(len(r))
    finally:
        bar.close()

    def kept(j: int, name: str) -> tuple[PointSolution, ...]:  # in the order of starts: the same on any executor
        return _lowest([results[j, name, start] for start in starts[j, name]])

    out = [SweepResult(r, kept(j, "up"), kept(j, "down"), rtol=float(rtol)) for j in range(len(factories))]
    return (out, seeds) if continuation else out


def _preference(sol: PointSolution) -> tuple[int, float]:
    """Sort key of the solutions of one point: verified first, then converged, each by cost."""
    cost = sol.cost if math.isfinite(sol.cost) else math.inf
    return (0 if sol.success else 1 if sol.kept else 2, cost)


def _lowest(branches: list[list[PointSolution]]) -> tuple[PointSolution, ...]:
    """Point by point the preferred solution of several sweeps in one direction (:func:`_preference`)."""
    if len(branches) == 1:
        return tuple(branches[0])
    return tuple(min(point, key=_preference) for point in zip(*branches))


#: Where a row's first point came from in the speed continuation (:class:`SpeedSeed`).
SEED_STARTS: tuple[str, ...] = ("cold", "from_slower", "from_faster")


@dataclass(frozen=True)
class SpeedSeed:
    """The first point of one branch of one speed row, solved three ways (:func:`speed_seeds`).

    Attributes
    ----------
    ratio : float
        The branch's first ratio (the lowest for "up", the highest for "down").
    candidates : dict of str -> PointSolution
        By :data:`SEED_STARTS`: from the default initial guess, warm-started
        along the speeds from the slowest and from the fastest row (the
        slowest row has no ``"from_slower"``, the fastest no ``"from_faster"``:
        there they are the cold start).
    kept : PointSolution
        The best: the lowest cost among the verified candidates, else among
        the converged ones, else the cold start.
    start : str
        Which candidate is ``kept``.
    """

    ratio: float
    candidates: dict[str, PointSolution]
    kept: PointSolution
    start: str

    @property
    def starts(self) -> tuple[str, ...]:
        """The candidates that are distinct optima: ``start`` first, then every converged candidate
        whose cost differs from those before it by more than :data:`SEED_RTOL`.

        Each starts a sweep of the branch (a better first point does not make
        every later point better: the sweeps can follow different families).
        """
        out = [self.start]
        for k in SEED_STARTS:
            c = self.candidates.get(k)
            if c is None or k in out or not c.kept or not math.isfinite(c.cost):
                continue
            if all(abs(c.cost - self.candidates[o].cost) > SEED_RTOL * abs(c.cost) for o in out):
                out.append(k)
        return tuple(out)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the ratio, each candidate's cost and verdict, and which one is kept."""
        def num(v: float) -> float | None:
            return float(v) if math.isfinite(v) else None

        return {"ratio": float(self.ratio), "kept": self.start, "branch_starts": list(self.starts),
                **{f"cost_{k}": num(c.cost) if c.kept else None for k, c in self.candidates.items()},
                **{f"verified_{k}": bool(c.success) for k, c in self.candidates.items()}}


#: Candidates of a :class:`SpeedSeed` within this relative cost of the lowest are the same optimum
#: (IPOPT's tolerance): the first of :data:`SEED_STARTS` among them is kept, so "cold" unless a
#: continuation is really lower.
SEED_RTOL = 1e-7


def _best_seed(candidates: dict[str, PointSolution]) -> str:
    """The candidate to keep: lowest verified cost, else lowest converged cost, else "cold"."""
    for ok in (lambda c: bool(c.success), lambda c: c.kept):
        good = [k for k in SEED_STARTS if k in candidates and ok(candidates[k]) and math.isfinite(candidates[k].cost)]
        if good:
            low = min(candidates[k].cost for k in good)
            return next(k for k in good if candidates[k].cost <= low + SEED_RTOL * abs(low))
    return "cold"


def speed_seeds(factories: Sequence[Callable[[], RatioSolver]], ratios: np.ndarray, *,
                executor: Executor) -> dict[tuple[int, str], SpeedSeed]:
    """Speed continuation of each row's first points: the map's warm-start path made explicit.

    A row's ratio sweep starts at its first ratio with nothing to
    warm-start from, and from the default guess the step problem can land
    in a costlier family of gaits (kelly2017 at 0.90 m/s).  So the two end
    ratios are solved along the speeds first: cold at every speed, and
    chained from the slowest speed up and from the fastest down (each from
    the previous speed's solution at the same ratio).  At each speed every
    distinct optimum of the three (:attr:`SpeedSeed.starts`) starts a sweep
    of the branch, and :func:`sweep_grid` keeps, point by point, the best
    verified of those sweeps, so the map is never worse than the cold
    start's.  Six tasks of ``executor``.

    Parameters
    ----------
    factories : sequence of callable, length m
        Solver factories ordered by speed (neighbours are neighbouring speeds).
    ratios : ndarray, shape (n,)
    executor : concurrent.futures.Executor

    Returns
    -------
    dict
        ``(speed index, branch) -> SpeedSeed``, ``branch`` in :data:`BRANCHES`.
    """
    m = len(factories)
    plans = {"cold": (range(m), False), "from_slower": (range(m), True), "from_faster": (range(m - 1, -1, -1), True)}
    futures = {executor.submit(_worker_speed_chain, list(factories), float(ratios[i]), list(order), chained):
               (name, start, list(order))
               for name, i in (("up", 0), ("down", len(ratios) - 1)) for start, (order, chained) in plans.items()}
    found: dict[tuple[int, str], dict[str, PointSolution]] = {}
    for future in as_completed(futures):
        name, start, order = futures[future]
        for j, sol in zip(order, future.result()):
            found.setdefault((j, name), {})[start] = sol
    seeds = {}
    for (j, name), cands in found.items():
        # the chain's first speed is a cold start too: not a candidate of its own there
        cands = {k: c for k, c in cands.items()
                 if not ((k == "from_slower" and j == 0) or (k == "from_faster" and j == m - 1))}
        start = _best_seed(cands)
        seeds[j, name] = SpeedSeed(float(ratios[0 if name == "up" else -1]), cands, cands[start], start)
    return seeds


def sweep_map(
    config: Any,
    ratios: Sequence[float] | np.ndarray,
    speeds: Sequence[float] | np.ndarray,
    *,
    scaling: str = "leg",
    step_rule: str = "human",
    executor: Executor | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    rtol: float = 1e-3,
    continuation: bool = True,
    **changes: Any,
) -> MapResult:
    """The co-design map: the fixed-ratio optimum over ratio x walking speed.

    At each speed the ratio grid is swept up and down, warm-started along
    the sweep as in :func:`sweep`, and the lower branch is kept; every point
    keeps its verdict (:meth:`SweepResult.verified`, ``reason``).  Each
    branch's first point is solved cold and continued along the speeds from
    both ends (:func:`speed_seeds`); the branch is swept from every distinct
    optimum found there and the best verified solution of each point kept
    (``continuation=False``: one sweep per branch, from a cold start).  The branches are independent tasks of
    one executor, so a Dask cluster runs them in parallel; a worker builds
    each speed's solver once (the compiled NLP is shared: the walker and
    the step are NLP parameters).

    Parameters
    ----------
    config : StepConfig or str
        Step problem (preset name or configuration).
    ratios : array_like, shape (n,)
        Strictly increasing tibia/femur ratios.
    speeds : array_like, shape (m,)
        Strictly increasing walking speeds [m/s].
    scaling : {"segment", "leg"}
        Mass rule (:class:`biped.codesign.FixedRatioSolver`).
    step_rule : {"human", "cadence"}
        How the step follows the speed (:data:`STEP_RULES`, :func:`map_step`).
    executor : concurrent.futures.Executor, optional
        Run the branches here (the caller owns it); default: the executor of
        ``workers``/``scheduler`` (:func:`executor`), in this process when
        neither is given.
    workers, scheduler
        As for :func:`executor` (only without ``executor``).
    progress : bool
    rtol : float
    continuation : bool
        Start each row from the speed continuation of its first points.
    **changes
        Further :class:`~biped.optimisation.StepConfig` fields
        (``inertia_rule``, ``nodes``...).

    Returns
    -------
    MapResult
    """
    import functools

    from .codesign import FixedRatioSolver  # here: biped.codesign imports this module
    from .optimisation import StepConfig, preset

    r, v = _check_ratios(ratios), _check_speeds(speeds)
    cfg = preset(config) if isinstance(config, str) else config
    if not isinstance(cfg, StepConfig):
        raise ValueError(f"config must be a StepConfig or a preset name, got {config!r}")
    cfg = cfg.with_(**changes) if changes else cfg
    leg = cfg.walker_params().leg_length
    steps = [map_step(float(s), step_rule, cfg.step.step_length, leg) for s in v]
    factories = [functools.partial(FixedRatioSolver, cfg, scaling, None, step) for step in steps]
    if executor is not None and (workers is not None or scheduler is not None):
        raise ValueError("pass executor= or workers=/scheduler=, not both")
    with contextlib.ExitStack() as stack:
        pool = executor if executor is not None else stack.enter_context(_open_executor(workers, scheduler))
        found = sweep_grid(factories, r, executor=pool, progress=progress, rtol=rtol, continuation=continuation)
    sweeps, seeds = found if continuation else (found, {})
    by_speed = tuple({name: seeds[j, name] for name in BRANCHES} for j in range(len(v))) if seeds else ()
    return MapResult(r, v, tuple(sweeps), tuple((s.step_length, s.duration) for s in steps), by_speed)


_open_executor = executor  # sweep_map's parameter ``executor`` shadows the function


def _worker_resolve(factory: Callable[[], RatioSolver], ratios: np.ndarray, warms: Sequence[Any]
                    ) -> list[PointSolution | None]:
    solver = worker_solver(factory)
    return [None if w is None else solver(float(r), w) for r, w in zip(ratios, warms)]


#: The neighbours :func:`path_gaps` re-solves a map point from: one speed slower and faster (same
#: ratio), one ratio lower and higher (same speed).
PATH_NEIGHBOURS: dict[str, tuple[int, int]] = {"slower": (-1, 0), "faster": (1, 0), "lower": (0, -1), "higher": (0, 1)}


def path_gaps(res: MapResult, config: Any, *, scaling: str = "leg", step_rule: str = "human",
              executor: Executor | None = None, **changes: Any) -> dict[str, np.ndarray]:
    """How much lower each point of a map gets when re-solved from its neighbours' kept solutions.

    Every point is solved again, warm-started from the kept solution of each
    neighbour of :data:`PATH_NEIGHBOURS` (the speed neighbours at the same
    ratio, the ratio neighbours at the same speed).  If the map were
    independent of the warm-start path, no such re-solve would be lower.

    Parameters
    ----------
    res : MapResult
        From :func:`sweep_map` with the same ``config``, ``scaling``,
        ``step_rule`` and ``changes``.
    config, scaling, step_rule, **changes
        As for :func:`sweep_map`.
    executor : concurrent.futures.Executor, optional
        Where the tasks run, one per speed and neighbour (default: this process).

    Returns
    -------
    dict of str -> ndarray, shape (m, n)
        Per neighbour, ``(J_map - J_re) / J_map`` with ``J_re`` the verified
        re-solve: > 0 where that path finds a lower optimum (``nan`` where
        there is no such neighbour or the map or the re-solve is unverified).
    """
    import functools

    from .codesign import FixedRatioSolver
    from .optimisation import preset

    cfg = preset(config) if isinstance(config, str) else config
    cfg = cfg.with_(**changes) if changes else cfg
    leg = cfg.walker_params().leg_length
    m, n = len(res.speeds), len(res.ratios)
    factories = [functools.partial(FixedRatioSolver, cfg, scaling, None,
                                   map_step(float(v), step_rule, cfg.step.step_length, leg)) for v in res.speeds]
    pool = executor if executor is not None else InProcessExecutor()

    def warm(j: int, i: int) -> Any:
        return res.solution(j, i).warm if 0 <= j < m and 0 <= i < n and res.sweeps[j].success[i] else None

    futures = {pool.submit(_worker_resolve, factories[j], res.ratios,
                           [warm(j + dj, i + di) for i in range(n)]): (kind, j)
               for kind, (dj, di) in PATH_NEIGHBOURS.items() for j in range(m) if 0 <= j + dj < m}
    again = {kind: np.full((m, n), np.nan) for kind in PATH_NEIGHBOURS}
    for future in as_completed(futures):
        kind, j = futures[future]
        for i, sol in enumerate(future.result()):
            if sol is not None and sol.success and math.isfinite(sol.cost):
                again[kind][j, i] = sol.cost
    cost = np.where(res.verified, res.cost, np.nan)
    with np.errstate(invalid="ignore"):
        return {kind: (cost - c) / cost for kind, c in again.items()}


def read_map_csv(path: str | Path) -> dict[str, np.ndarray]:
    """The grid of a CSV written by :meth:`MapResult.to_csv`, as arrays.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    dict of str -> ndarray
        ``ratios`` (n,), ``speeds`` (m,) [m/s], ``step_length`` (m,) [m],
        ``duration`` (m,) [s]; ``cost`` (m, n) (``nan`` where nothing
        converged), ``verified`` and ``branches_differ`` (m, n) bool,
        ``reason`` (m, n) str (``""`` where verified).

    Raises
    ------
    ValueError
        Naming the file, if it cannot be read or is not a full speed x ratio grid.
    """
    from .files import read_csv_rows

    rows = read_csv_rows(path, "map")
    try:
        speeds = sorted({float(r["speed"]) for r in rows})
        ratios = sorted({float(r["ratio"]) for r in rows})
        m, n = len(speeds), len(ratios)
        if len(rows) != m * n or not rows:
            raise ValueError(f"{len(rows)} rows are not a full grid of {m} speeds x {n} ratios")
        grid = [rows[j * n:(j + 1) * n] for j in range(m)]
        out = {"ratios": np.array(ratios), "speeds": np.array(speeds),
               "step_length": np.array([float(g[0]["step_length"]) for g in grid]),
               "duration": np.array([float(g[0]["duration"]) for g in grid]),
               "cost": np.array([[float(r["cost"] or "nan") for r in g] for g in grid]),
               "verified": np.array([[r["success"] == "True" for r in g] for g in grid]),
               "branches_differ": np.array([[r["branches_differ"] == "True" for r in g] for g in grid]),
               "reason": np.array([[r["reason"] for r in g] for g in grid])}
        if not np.allclose([[float(r["ratio"]) for r in g] for g in grid], ratios):
            raise ValueError("rows are not ordered speed-major with increasing ratios")
    except (KeyError, ValueError) as exc:
        raise ValueError(f"{str(path)!r} is not a map written by MapResult.to_csv: {exc}") from None
    return out
