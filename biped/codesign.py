"""Co-design of the tibia/femur ratio: simultaneous (one NLP) and nested (a sweep).

The walker's legs keep their length ``L = l_t + l_f`` (0.8 m for
:meth:`biped.params.Params.default`); the design variable is the tibia/femur
length ratio ``r = l_t / l_f``, so ``l_f = L / (1 + r)`` and
``l_t = r L / (1 + r)``.  Masses, centres of mass and inertias follow one of
two **scaling rules** (:data:`SCALINGS`, :meth:`biped.params.Params.with_ratio`):

``"segment"``
    each segment keeps its own mass per unit length (the seed's eq. 22).  In
    :meth:`Params.default` the femur (17 kg/m) is about twice as dense as the
    tibia (8 kg/m), so a shorter femur makes a lighter leg;
``"leg"``
    the leg's mass is fixed and each segment keeps its relative density (the
    nominal walker at the nominal ratio); ``"leg_one_density"`` is the older
    rule that shares the leg's mass with one density.

**Simultaneous** co-design (:func:`codesign`) makes ``r`` a decision
variable of the step NLP of :mod:`biped.optimisation` (the physical
parameters become CasADi expressions of ``r``, through a
:func:`ratio_design`), with bounds.  The result says
whether the optimum is interior or sits on a bound: a bound-limited ratio
is the bound's answer, not the walker's.

**Nested** co-design (:func:`codesign_sweep`) solves the fixed-ratio problem
on a grid with :func:`biped.sweep.sweep` (warm-started, up and down), using a
:class:`FixedRatioSolver` that compiles the NLP once with the walker as an NLP
parameter.

Examples
--------
>>> check_ratio_bounds((0.5, 2.0))
(0.5, 2.0)
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from .costs import WORK_COSTS
from .gait import Gait
from .meshrefine import (MAX_INTERVALS, after_mesh, check_max_intervals, finer_mesh, inaccurate, mesh_history,
                         refine_gait, with_meshes)
from .optimisation import OptimisationError, StepConfig, StepProblem, preset
from .params import (GEAR_BOUNDS, MASS_RULES, PARAM_NAMES, RATIO_LIMITS, Motor, Params, check_gear_bounds,
                     check_ratio, check_ratio_bounds, clamp_ratio, lengths_from_ratio, ratio_param_vector)
from .steps import StepSpec
from .sweep import PointSolution, SweepResult, ratio_grid, refine_minimum, sweep

__all__ = [
    "Design",
    "nominal_gait",
    "ratio_design",
    "ratio_gear_design",
    "GEAR_BOUNDS",
    "best_of_attempts",
    "DEFAULT_RATIO_BOUNDS",
    "RATIO_LIMITS",
    "SCALINGS",
    "CodesignResult",
    "CodesignProblem",
    "FixedRatioSolver",
    "check_ratio_bounds",
    "default_starts",
    "distinct_optima",
    "same_optimum",
    "with_motor",
    "codesign",
    "codesign_sweep",
    "bound_status",
    "swing_leg_properties",
    "cost_by_joint",
    "gait_features",
]

#: Default bounds of the tibia/femur ratio.
DEFAULT_RATIO_BOUNDS: tuple[float, float] = (0.5, 2.0)
# RATIO_LIMITS (re-exported from biped.params, the same object): bounds must
# lie inside it, as every ratio Params.with_ratio accepts does.
#: Mass scaling rules (:meth:`biped.params.Params.with_ratio`'s ``mass_rule``).
SCALINGS: tuple[str, ...] = MASS_RULES

#: A ratio closer than this fraction of the bound range to a bound is "at the bound".
BOUND_TOL = 1e-3
#: A nominal cost below this [N² m² s] counts as zero (a passive motion meets every constraint).
ZERO_COST = 1e-8
#: Intervals of the torque-squared solve that starts a work-cost solve (:func:`_coarse_guess`).
COARSE_NODES = 10
#: Number of multi-start ratios :func:`codesign` adds by default (:func:`default_starts`).
DEFAULT_STARTS = 5
#: Two local optima are the same when their ratios differ by less than this fraction
#: of the bound range and their costs by less than this fraction of the cost.
SAME_OPTIMUM_TOL = 5e-3


def default_starts(bounds: Sequence[float], n: int = DEFAULT_STARTS) -> tuple[float, ...]:
    """``n`` start ratios spread over the bounds: the centres of ``n`` equal sub-intervals.

    Examples
    --------
    >>> [round(r, 2) for r in default_starts((0.5, 2.0))]
    [0.65, 0.95, 1.25, 1.55, 1.85]
    """
    lo, hi = check_ratio_bounds(bounds)
    return tuple(lo + (i + 0.5) * (hi - lo) / n for i in range(int(n)))


def distinct_optima(points: Sequence[tuple[float, float]], bounds: Sequence[float],
                    tol: float = SAME_OPTIMUM_TOL) -> tuple[tuple[float, float], ...]:
    """The distinct local optima among ``(ratio, cost)`` points, cheapest first.

    Points closer than ``tol`` (relative to the bound range in the ratio and
    to the cost) are one optimum, represented by its cheapest point.

    Examples
    --------
    >>> distinct_optima([(1.2, 5.0), (1.2001, 5.0001), (0.7, 6.0)], (0.5, 2.0))
    ((1.2, 5.0), (0.7, 6.0))
    """
    out: list[tuple[float, float]] = []
    for r, c in sorted(((float(r), float(c)) for r, c in points if math.isfinite(c)), key=lambda rc: rc[1]):
        if not any(same_optimum((r, c), kept, bounds, tol) for kept in out):
            out.append((r, c))
    return tuple(out)


def same_optimum(point: tuple[float, float], reference: tuple[float, float], bounds: Sequence[float],
                 tol: float = SAME_OPTIMUM_TOL) -> bool:
    """Whether two ``(ratio, cost)`` points are one local optimum: within ``tol`` of the bound range in
    the ratio and of the reference's cost (at least :data:`ZERO_COST`) in the cost."""
    (r, c), (r1, c1) = point, reference
    lo, hi = bounds
    return abs(r - r1) <= tol * (hi - lo) and abs(c - c1) <= tol * max(abs(c1), ZERO_COST)


# ===================================================================== design
@dataclass(frozen=True)
class Design:
    """Extra decision variables of the NLP that determine the physical parameters.

    Parameters
    ----------
    names : tuple of str
        One name per design variable.
    lower, upper, initial : tuple of float
        Bounds and default initial guess, one per variable.
    param_vector : callable
        ``param_vector(d) -> p``: maps a CasADi ``SX`` column ``d`` of the
        design variables (shape (n, 1)) to the parameter vector
        (order :data:`biped.params.PARAM_NAMES`).  It must also accept a
        numpy array and return numbers (used to report the walker).

    Examples
    --------
    >>> d = ratio_design(lower=0.5, upper=2.0)
    >>> d.names, d.initial
    (('ratio',), (1.0,))
    >>> d.params([1.25]).ratio
    1.25
    """

    names: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    initial: tuple[float, ...]
    param_vector: Callable[[Any], Any]

    def __post_init__(self) -> None:
        n = len(self.names)
        if n == 0:
            raise ValueError("a Design needs at least one variable")
        for name in ("lower", "upper", "initial"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"Design.{name} must have {n} entries (one per name), got {getattr(self, name)!r}")
        for nm, lo, hi, x0 in zip(self.names, self.lower, self.upper, self.initial):
            if not lo <= x0 <= hi:
                raise ValueError(f"design variable {nm!r}: need lower <= initial <= upper, got {lo}, {x0}, {hi}")

    @property
    def size(self) -> int:
        """Number of design variables."""
        return len(self.names)

    def vector(self, values: Any) -> np.ndarray:
        """Numeric parameter vector, shape (len(PARAM_NAMES),), for design values."""
        out = self.param_vector(np.asarray(values, dtype=float).reshape(self.size))
        return np.asarray(out, dtype=float).reshape(len(PARAM_NAMES))

    def params(self, values: Any) -> Params:
        """The walker for design values."""
        return Params.from_vector(self.vector(values))


def ratio_design(
    base: Params | None = None,
    *,
    lower: float = 0.25,
    upper: float = 4.0,
    initial: float = 1.0,
    mass_rule: str = "segment",
    inertia_rule: str = "scaled",
) -> Design:
    """The tibia/femur ratio ``r = l_t / l_f`` as the one design variable.

    The leg length is kept; masses, centres of mass and inertias follow
    :func:`biped.params.ratio_param_vector`.

    Parameters
    ----------
    base : Params, optional
        Nominal walker (:meth:`Params.default` when omitted).
    lower, upper, initial : float
        Bounds and initial value of the ratio.
    mass_rule, inertia_rule : str
        See :meth:`biped.params.Params.with_ratio`.
    """
    base = Params.default() if base is None else base
    for name, value in (("lower", lower), ("upper", upper), ("initial", initial)):
        try:
            check_ratio(value)
        except ValueError as exc:
            raise ValueError(f"ratio_design {name}: {exc}") from None
    if not lower < upper:
        raise ValueError(f"ratio_design needs lower < upper, got lower={lower!r}, upper={upper!r}")
    if not lower <= initial <= upper:
        raise ValueError(f"ratio_design initial={initial!r} is outside [{lower!r}, {upper!r}]")

    def param_vector(d: Any) -> Any:
        r = d[0]
        if isinstance(r, (np.floating, float, int)):
            r = float(r)
        return ratio_param_vector(base, r, mass_rule=mass_rule, inertia_rule=inertia_rule)

    return Design(("ratio",), (float(lower),), (float(upper),), (float(initial),), param_vector)


def ratio_gear_design(
    base: Params | None = None,
    *,
    lower: float = 0.25,
    upper: float = 4.0,
    initial: float = 1.0,
    gear_bounds: Sequence[float] = GEAR_BOUNDS,
    gear_initial: float | None = None,
    motor: Motor | None = None,
    mass_rule: str = "segment",
    inertia_rule: str = "scaled",
) -> Design:
    """The tibia/femur ratio and the motors' gear ratio ``G`` as design variables (names ``("ratio", "gear")``).

    The legs follow :func:`ratio_design`; every knee and hip motor (one
    motor type, one ``G`` for all four) puts its reflected rotor inertia
    ``J_k = J_h = G² J_m`` into the dynamics (``J_m`` of ``motor``), so the
    gear reaches the mass matrix, the impact map and the costs through the
    parameter vector: the ``joule`` cost ``Σ∫(u_j / (G k_t))² R dt`` reads
    ``G`` back from ``J_h`` (:meth:`biped.params.Motor.gear_squared`) and the
    ``"motor_torque"`` block bounds ``|u_j| / G`` (:mod:`biped.costs`).

    Parameters
    ----------
    base : Params, optional
        Nominal walker (:meth:`Params.default` when omitted); its own
        ``J_k``, ``J_h`` are replaced.
    lower, upper, initial : float
        Bounds and initial value of the ratio.
    gear_bounds : (float, float)
        Bounds of ``G`` (default :data:`biped.params.GEAR_BOUNDS`, 10 to 200
        around RABBIT's 50; :func:`biped.params.check_gear_bounds`).
    gear_initial : float, optional
        Initial ``G`` (default: the motor's, clipped to the bounds).
    motor : Motor, optional
        :meth:`Motor.rabbit` when omitted (``J_m = 3.32e-4 kg m²``).
    mass_rule, inertia_rule : str
        See :meth:`biped.params.Params.with_ratio`.

    Examples
    --------
    >>> d = ratio_gear_design(Params.rabbit(), lower=0.5, upper=2.0)
    >>> d.names, d.initial
    (('ratio', 'gear'), (1.0, 50.0))
    >>> round(d.params([1.0, 80.0]).J_k, 4)  # 80^2 x 3.32e-4 kg m^2
    2.1248
    """
    base = Params.default() if base is None else base
    motor = Motor.rabbit() if motor is None else motor
    g_lo, g_hi = check_gear_bounds(gear_bounds)
    g0 = float(min(max(motor.gear_ratio if gear_initial is None else float(gear_initial), g_lo), g_hi))
    if gear_initial is not None and not g_lo <= float(gear_initial) <= g_hi:
        raise ValueError(f"ratio_gear_design gear_initial={gear_initial!r} is outside [{g_lo!r}, {g_hi!r}]")
    legs = ratio_design(base, lower=lower, upper=upper, initial=initial, mass_rule=mass_rule,
                        inertia_rule=inertia_rule)

    def param_vector(d: Any) -> Any:
        r, G = d[0], d[1]
        if isinstance(r, (np.floating, float, int)):
            r, G = float(r), float(G)
        return ratio_param_vector(base, r, mass_rule=mass_rule, inertia_rule=inertia_rule,
                                  rotor_inertia=G**2 * motor.rotor_inertia)

    return Design(("ratio", "gear"), legs.lower + (g_lo,), legs.upper + (g_hi,), legs.initial + (g0,), param_vector)


# =================================================================== attempts
def best_of_attempts(
    solve: Callable[[Any], Gait], starts: Iterable[Any], *, stop_on_success: bool = True,
    ok: Callable[[Gait], bool] = lambda g: bool(g.converged),
) -> tuple[Gait, list[Gait]]:
    """Solve from several starts and keep the best: the one helper for "try again, keep the best".

    Parameters
    ----------
    solve : callable
        ``solve(start) -> Gait`` (never raising for an unconverged solve).
    starts : iterable
        Start values passed to ``solve`` in order.
    stop_on_success : bool
        Stop at the first good attempt (retries); ``False`` tries every start
        (multi-start) and keeps the good one of least cost.
    ok : callable
        What makes an attempt good: by default IPOPT converged (retries are
        for IPOPT failures; the verification verdict travels with the gait).

    Returns
    -------
    best : Gait
        The least-cost good attempt (the last one when stopping early); if
        none is good, the least-cost attempt.
        ``best.stats`` gains ``attempts`` and ``attempt_time_s``.
    tried : list of Gait
        Every attempt, in order.
    """
    tried: list[Gait] = []
    t0 = time.perf_counter()
    for start in starts:
        tried.append(solve(start))
        if stop_on_success and ok(tried[-1]):
            break
    if not tried:
        raise ValueError("best_of_attempts needs at least one start")
    good = [g for g in tried if ok(g)]

    def cost(g: Gait) -> float:
        return g.cost if math.isfinite(g.cost) else math.inf

    best = min(good, key=cost) if good else min(tried, key=cost)
    stats = {**best.stats, "attempts": len(tried), "attempt_time_s": time.perf_counter() - t0}
    return dataclasses.replace(best, stats=stats), tried


def _check_scaling(scaling: str) -> str:
    if scaling not in SCALINGS:
        raise ValueError(f"scaling must be one of {SCALINGS}, got {scaling!r}")
    return scaling


def _config(config: StepConfig | str, scaling: str, **changes: Any) -> StepConfig:
    cfg = preset(config) if isinstance(config, str) else config
    if not isinstance(cfg, StepConfig):
        raise ValueError(f"config must be a StepConfig or a preset name, got {config!r}")
    return cfg.with_(mass_rule=_check_scaling(scaling), **changes)


def bound_status(ratio: float, bounds: Sequence[float], tol: float = BOUND_TOL) -> str | None:
    """``"lower"`` or ``"upper"`` if ``ratio`` is on that bound, ``None`` if interior.

    Parameters
    ----------
    ratio : float
    bounds : (float, float)
    tol : float
        Fraction of ``hi - lo`` within which a ratio counts as on the bound.

    Examples
    --------
    >>> bound_status(1.9999, (0.5, 2.0)), bound_status(1.2, (0.5, 2.0))
    ('upper', None)
    """
    lo, hi = bounds
    eps = tol * (hi - lo)
    if ratio <= lo + eps:
        return "lower"
    if ratio >= hi - eps:
        return "upper"
    return None


def swing_leg_properties(params: Params) -> dict[str, float]:
    """The straight leg as a pendulum hanging from the hip.

    With the knee straight the leg is one rigid body swinging about the hip;
    its cost of swinging is set by its mass, the distance of its centre of
    mass below the hip and its moment of inertia about the hip.

    Parameters
    ----------
    params : Params

    Returns
    -------
    dict
        ``mass`` [kg]; ``com_below_hip`` [m]; ``inertia_hip`` (about the hip)
        [kg m^2]; ``pendulum_frequency`` ``sqrt(m g d / I_hip)`` [rad/s].

    Examples
    --------
    >>> props = swing_leg_properties(Params.default())
    >>> round(props["mass"], 3), round(props["com_below_hip"], 4)
    (10.0, 0.2798)
    """
    t, f = params.tibia, params.femur
    d_f = f.length - f.com  # femur centre of mass below the hip (com is measured from the knee)
    d_t = f.length + t.length - t.com  # tibia centre of mass below the hip (com from the foot)
    mass = t.mass + f.mass
    d = (f.mass * d_f + t.mass * d_t) / mass
    inertia = f.inertia + f.mass * d_f**2 + t.inertia + t.mass * d_t**2
    return {
        "mass": mass,
        "com_below_hip": d,
        "inertia_hip": inertia,
        "pendulum_frequency": math.sqrt(mass * params.g * d / inertia),
    }


def cost_by_joint(gait: Gait, samples: int = 2001) -> dict[str, float]:
    """Split ``∫ ½ Σu² dt`` by joint: ``∫ ½ τ_j² dt`` for each actuated joint.

    The torques are sampled from the gait's own interpolation
    (:meth:`biped.gait.Gait.torques`) and integrated by the trapezoidal rule,
    so the parts add up to the transcription's cost up to its quadrature
    error.

    Parameters
    ----------
    gait : Gait
    samples : int
        Number of time samples.

    Returns
    -------
    dict of joint name -> float [N² m² s]
    """
    from .kinematics import JOINTS

    t = np.linspace(0.0, gait.duration, int(samples))
    tau = gait.torques(t)
    return {JOINTS[j]: float(np.trapezoid(0.5 * tau[:, j] ** 2, t)) for j in gait.actuated}


def gait_features(gait: Gait) -> dict[str, float]:
    """A few numbers that describe how a gait uses the leg.

    Parameters
    ----------
    gait : Gait

    Returns
    -------
    dict
        ``swing_lift_J``: range of the swing leg's potential energy over the
        step (how much it is lifted) [J]; ``swing_knee_max_deg`` and
        ``stance_knee_max_deg``: largest knee flexion
        (:func:`biped.kinematics.knee_flexion`) [deg].
    """
    from .dynamics import Model
    from .kinematics import knee_flexion

    params = Params.from_vector(gait.p)
    model = Model(params, passive=gait.passive)
    G = model.coms(gait.x[:, :5])  # (N + 1, 5, 2): links in chain order, swing femur 3, swing tibia 4
    potential = params.g * (params.femur.mass * G[:, 3, 1] + params.tibia.mass * G[:, 4, 1])
    knees = np.array([knee_flexion(q) for q in gait.x[:, :5]], dtype=float)
    return {
        "swing_lift_J": float(np.ptp(potential)),
        "swing_knee_max_deg": float(np.degrees(np.max(knees[:, 1]))),
        "stance_knee_max_deg": float(np.degrees(np.max(knees[:, 0]))),
    }


def _primal(gait: Gait) -> Gait:
    """The gait without multipliers: a primal warm start from a *different* problem."""
    return dataclasses.replace(gait, lam_x=None, lam_g=None)


# ================================================================ fixed ratio
class FixedRatioSolver:
    """The fixed-ratio step problem, compiled once, solved for any ratio.

    The walker is an NLP parameter of one :class:`~biped.optimisation.StepProblem`,
    so a new ratio (or step) costs one IPOPT run, not a rebuild.  Calling the
    object implements the :class:`biped.sweep.RatioSolver` protocol.

    Parameters
    ----------
    config : StepConfig or str
        Step problem (preset name or configuration).
    scaling : {"segment", "leg"}
        Mass scaling rule.
    base : Params, optional
        Nominal walker (default: the config's ``walker``, :meth:`StepConfig.walker_params`).
    step : StepSpec, optional
        The step to walk (default: the configuration's).
    refine_mesh : bool
        Mesh refinement of every sweep point (calls, :mod:`biped.meshrefine`):
        a point rejected as ``"inaccurate_mesh"`` is solved again on 2N,
        4N... intervals (up to ``max_intervals``) from its coarse gait; the
        point reports the fine gait, and the sweep goes on warm-starting from
        the coarse one (its mesh).  :meth:`solve` itself never refines.
    max_intervals : int
        Finest mesh of the refinement.
    **changes
        Further :class:`~biped.optimisation.StepConfig` fields (``nodes``, ``method``...).
    """

    def __init__(
        self,
        config: StepConfig | str = "kelly2017",
        scaling: str = "segment",
        base: Params | None = None,
        step: StepSpec | None = None,
        *,
        refine_mesh: bool = False,
        max_intervals: int = MAX_INTERVALS,
        **changes: Any,
    ) -> None:
        self.config = _config(config, scaling, **changes)
        self.scaling = scaling
        self.base = self.config.walker_params() if base is None else base
        self.step = step
        self.refine_mesh = bool(refine_mesh)
        self.max_intervals = check_max_intervals(max_intervals)
        # The walker is an NLP parameter, so one compiled problem serves both rules.
        self.problem = _step_problem(self.config.with_(mass_rule="segment"), self.base)

    def params(self, ratio: float) -> Params:
        """The walker with tibia/femur ratio ``ratio`` under this solver's scaling rule."""
        return self.base.with_ratio(ratio, mass_rule=self.scaling, inertia_rule=self.config.inertia_rule)

    def solve(self, ratio: float, warm_start: Gait | None = None, *, step: StepSpec | None = None, check: bool = False) -> Gait:
        """Optimal step of the walker with tibia/femur ratio ``ratio``.

        A warm start is tried first as it is: a gait of this problem carries
        its multipliers, and IPOPT's warm-start mode from a neighbouring
        ratio's primal-dual solution takes a few iterations.  If that fails
        it is retried as a primal guess only, and then from the cold default
        guess; the best of the attempts is returned.  Without a warm start a
        work cost (``positive_work``, ``metabolic``) starts from the
        torque-squared optimum on :data:`COARSE_NODES` intervals
        (:func:`_coarse_guess`, a few hundredths of a second): from it IPOPT
        needs about a third fewer iterations than from the default guess.

        Parameters
        ----------
        ratio : float
            ``l_t / l_f`` (> 0).
        warm_start : Gait, optional
        step : StepSpec, optional
            Overrides the solver's step.
        check : bool
            Raise :class:`~biped.optimisation.OptimisationError` on failure.

        Returns
        -------
        Gait
            ``gait.stats["attempts"]`` counts the IPOPT runs and
            ``gait.stats["attempt_time_s"]`` their total wall time.
        """
        step = step if step is not None else self.step
        walker = self.params(ratio)
        cold: list[Gait | None] = [None]
        if warm_start is None and self.config.cost in WORK_COSTS:
            cold = [_coarse_guess(self.config, walker, step), None]
        starts: list[Gait | None] = cold if warm_start is None else [warm_start, _primal(warm_start), None]
        gait, _ = best_of_attempts(
            lambda start: self.problem.solve(params=walker, step=step, warm_start=start, check=False), starts)
        if check and not gait.converged:
            P = self.problem.parameter_vector(params=walker, step=step)
            raise OptimisationError(gait.status, gait.iterations, self.problem.violations(gait.w, P), gait)
        return gait

    def on_mesh(self, nodes: int) -> "FixedRatioSolver":
        """The same solver on ``nodes`` intervals (no refinement of its own)."""
        return FixedRatioSolver(self.config.with_(nodes=int(nodes)), self.scaling, self.base, self.step)

    def refined(self, ratio: float, gait: Gait) -> Gait:
        """``gait`` (a solve at ``ratio``) solved again on finer meshes while rejected for its mesh."""
        return refine_gait(lambda n, coarse: self.on_mesh(n).solve(ratio, coarse), gait, self.max_intervals)

    def __call__(self, ratio: float, warm: Any | None) -> PointSolution:
        coarse = self.solve(ratio, warm)
        gait = self.refined(ratio, coarse) if self.refine_mesh else coarse
        return PointSolution(float(ratio), float(gait.cost), bool(gait.success), warm=coarse, data=gait,
                             converged=bool(gait.converged), reason=gait.reason)


def _coarse_guess(config: StepConfig, walker: Params, step: StepSpec | None) -> Gait | None:
    """The torque-squared optimum of the same step on :data:`COARSE_NODES` intervals (a primal guess), or None."""
    coarse = config.with_(cost="torque_squared", free_duration=False, nodes=min(COARSE_NODES, config.nodes))
    try:
        gait = _step_problem(coarse, coarse.walker_params()).solve(params=walker, step=step, check=False)
    except ValueError:
        return None
    return _primal(gait) if gait.converged else None


def _ratio_solver(config: StepConfig | str, scaling: str, base: Params | None, step: StepSpec | None,
                  changes: dict[str, Any]) -> FixedRatioSolver:
    return FixedRatioSolver(config, scaling, base, step, **changes)


# Compiled problems are cached: building the NLP and IPOPT's interface takes seconds.
@functools.lru_cache(maxsize=8)
def _step_problem(config: StepConfig, base: Params) -> StepProblem:
    return StepProblem(config, params=base)


@functools.lru_cache(maxsize=8)
def _codesign_problem(config: StepConfig, base: Params, bounds: tuple[float, float], initial: float,
                      gear: tuple[float, float, float] | None = None) -> StepProblem:
    if gear is None:
        design = ratio_design(base, lower=bounds[0], upper=bounds[1], initial=initial, mass_rule=config.mass_rule,
                              inertia_rule=config.inertia_rule)
    else:
        design = ratio_gear_design(base, lower=bounds[0], upper=bounds[1], initial=initial, gear_bounds=gear[:2],
                                   gear_initial=gear[2], mass_rule=config.mass_rule,
                                   inertia_rule=config.inertia_rule)
    return StepProblem(config, params=base, design=design)


def with_motor(base: Params, gear: float, motor: Motor | None = None) -> Params:
    """``base`` with a motor of gear ratio ``gear`` at every knee and hip: ``J_k = J_h = G² J_m``.

    The nominal walker of a gear co-design (its rotors at the nominal ``G``).

    Examples
    --------
    >>> round(with_motor(Params.default(), 50.0).J_h, 4)
    0.83
    """
    J = (Motor.rabbit() if motor is None else motor).with_gear(float(gear)).reflected_inertia
    return base.replace(J_k=J, J_h=J)


# =============================================================== simultaneous
class CodesignProblem:
    """The step NLP with the tibia/femur ratio (and optionally the gear ratio) as decision variables.

    Parameters
    ----------
    config : StepConfig or str
    scaling : {"segment", "leg"}
    ratio_bounds : (float, float)
        Bounds of the ratio (:func:`check_ratio_bounds`).
    base : Params, optional
        Nominal walker; its leg length is kept.
    gear_bounds : (float, float), optional
        Make the motors' gear ratio ``G`` a second design variable within
        these bounds (:func:`ratio_gear_design`, RABBIT's motor); ``None``
        (default): the ratio alone.  Then :attr:`base` has the motors at the
        nominal ``G`` (:data:`biped.params.Motor.rabbit`'s 50, clipped to the
        bounds; :func:`with_motor`).
    **changes
        Further :class:`~biped.optimisation.StepConfig` fields.

    Attributes
    ----------
    nominal_gear : float or None
        The nominal ``G`` (``None`` without a gear variable).
    """

    def __init__(
        self,
        config: StepConfig | str = "kelly2017",
        scaling: str = "segment",
        ratio_bounds: Sequence[float] = DEFAULT_RATIO_BOUNDS,
        base: Params | None = None,
        gear_bounds: Sequence[float] | None = None,
        **changes: Any,
    ) -> None:
        self.config = _config(config, scaling, **changes)
        self.scaling = scaling
        self.ratio_bounds = check_ratio_bounds(ratio_bounds)
        base = self.config.walker_params() if base is None else base
        self.gear_bounds = None if gear_bounds is None else check_gear_bounds(gear_bounds)
        self.nominal_gear = None
        gear = None
        if self.gear_bounds is not None:
            lo, hi = self.gear_bounds
            self.nominal_gear = float(min(max(Motor.rabbit().gear_ratio, lo), hi))
            base = with_motor(base, self.nominal_gear)
            gear = (lo, hi, self.nominal_gear)
        self.base = base
        r0 = clamp_ratio(self.base.ratio, self.ratio_bounds)
        self.problem = _codesign_problem(self.config, self.base, self.ratio_bounds, r0, gear)
        self.design = self.problem.design

    def design_values(self, ratio: float | None = None, gear: float | None = None) -> list[float]:
        """Initial design values: ``[ratio]`` or ``[ratio, gear]``, clipped to the bounds (defaults nominal)."""
        r = clamp_ratio(self.base.ratio if ratio is None else ratio, self.ratio_bounds)
        if self.gear_bounds is None:
            return [r]
        lo, hi = self.gear_bounds
        return [r, float(min(max(self.nominal_gear if gear is None else float(gear), lo), hi))]

    def _lift(self, gait: Gait, init: list[float] | None) -> Gait | None:
        """A fixed-design optimum of the same NLP as a primal-dual point of this one, else ``None``.

        The co-design NLP is the fixed-ratio NLP (:attr:`StepProblem.fixed_signature`) with the
        design variables appended to ``w`` and no new rows: the gait's ``w`` and multipliers
        carry over, the design's bound multipliers start at zero.  IPOPT's warm-start mode then
        needs about half the iterations of a primal start (human walker, ``positive_work``).
        """
        sp, n_d = self.problem, self.design.size
        if (gait.w is None or gait.lam_g is None or gait.lam_x is None
                or gait.stats.get("signature") != sp.fixed_signature
                or len(gait.w) != sp.n_w - n_d or len(gait.lam_g) != sp.n_g):
            return None
        values = self.design_values(*(init or [Params.from_vector(gait.p).ratio]))
        return dataclasses.replace(
            gait, w=np.concatenate([gait.w, values]), lam_x=np.concatenate([gait.lam_x, np.zeros(n_d)]),
            design=dict(zip(self.design.names, values)), stats={**gait.stats, "signature": sp.signature})

    def solve(self, warm_start: Gait | None = None, initial_ratio: float | None = None, *,
              step: StepSpec | None = None, initial_gear: float | None = None) -> Gait:
        """Solve for trajectory and design together.

        Parameters
        ----------
        warm_start : Gait, optional
            Primal initial guess (e.g. the fixed-ratio optimum).
        initial_ratio : float, optional
            Initial value of the ratio (default: the warm start's ratio, or the
            nominal ratio clipped to the bounds).
        step : StepSpec, optional
        initial_gear : float, optional
            Initial gear ratio (gear design only; default: the warm start's
            design, else the nominal).

        Returns
        -------
        Gait
            ``gait.design["ratio"]`` (and ``gait.design["gear"]``) is the optimum.
        """
        if initial_ratio is None and warm_start is not None:
            initial_ratio = warm_start.design.get("ratio", Params.from_vector(warm_start.p).ratio)
        if initial_gear is None and warm_start is not None:
            initial_gear = warm_start.design.get("gear")
        init = None
        if initial_ratio is not None or initial_gear is not None:
            init = self.design_values(initial_ratio, initial_gear)
        warm = None
        if warm_start is not None:
            lifted = self._lift(warm_start, init)
            same_problem = lifted is not None or self.problem.can_warm_start(warm_start)
            # A co-design gait of this problem (or a fixed-design optimum of the same NLP, lifted) is reused
            # with its multipliers; anything else is a primal guess.
            warm = lifted if lifted is not None else warm_start if same_problem else _primal(warm_start)
            wanted = dict(zip(self.design.names, init)) if init is not None else None
            if wanted is not None and not (same_problem and wanted == warm.design):
                warm = dataclasses.replace(_primal(warm), design=wanted)
        # IPOPT's warm-start mode may fail from a primal-dual point: then retry from its primal part
        starts = [warm] + ([_primal(warm)] if warm is not None and warm.lam_g is not None else [])
        gait, _ = best_of_attempts(
            lambda start: self.problem.solve(warm_start=start, design_initial=init, step=step, check=False), starts)
        return gait


@dataclass(frozen=True)
class CodesignResult:
    """Outcome of a simultaneous co-design, compared with the nominal walker.

    Attributes
    ----------
    preset : str
    scaling : str
        Mass scaling rule.
    ratio_bounds : (float, float)
    success : bool
        Both the co-design and the fixed-ratio solve converged *and* were
        verified (:attr:`biped.gait.Gait.success`).
    ratio : float
        Optimal tibia/femur ratio ``l_t / l_f``.
    bound : {"lower", "upper"} or None
        Which bound the ratio sits on (``None``: interior optimum).
    tibia_length, femur_length : float
        Optimal segment lengths [m].
    cost, cost_u2 : float
        ``∫ ½ Σu² dt`` and ``∫ Σu² dt`` of the co-designed walker [N² m² s].
    nominal_ratio : float
    cost_fixed, cost_fixed_u2 : float
        The same costs at the nominal ratio, same constraints.
    reduction : float
        ``1 - cost / cost_fixed`` (fraction; negative if the nominal ratio
        lies outside the bounds and beats them).  ``nan`` when the nominal
        cost is zero (below :data:`ZERO_COST` N² m² s): then no ratio can
        improve on it and the optimal ratio is not determined by the problem.
    gait, gait_fixed : Gait
    solve_time_s : float
        Wall time of the co-design IPOPT run(s) [s].
    candidates : tuple of (start, ratio, cost, success)
        One entry per start (the nominal ratio first, then ``starts``): the
        local optimum each start reached.
    inertia : str
        Inertia rule (:data:`biped.params.INERTIA_RULES`).
    local_optima : tuple of (ratio, cost)
        The distinct converged local optima the starts reached, cheapest
        first (:func:`distinct_optima`); the first is the reported optimum.
    gear : float or None
        Optimal gear ratio ``G*`` of the motors (gear co-design,
        ``codesign(..., design_gear=True)``); ``None`` otherwise.
    gear_bounds : (float, float) or None
    gear_bound : {"lower", "upper"} or None
        Which gear bound ``G*`` sits on.
    nominal_gear : float or None
        ``G`` of the nominal walker (RABBIT's 50).
    local_optima_gear : tuple of float
        ``G`` of each local optimum (same order as :attr:`local_optima`).
    converged_attempts : int
        How many of the :attr:`candidates` IPOPT converged (verified or not).
    nodes : int
        The mesh [intervals] of :attr:`gait` and :attr:`gait_fixed` (the one
        their verdicts are for; finer than the problem's with ``refine_mesh=True``).
    meshes : tuple of (int, int, int, int)
        ``(N, solves, converged, verified)`` per mesh tried, coarsest first:
        the co-design solves on that mesh (on a refined mesh one per distinct
        coarse optimum), how many IPOPT converged and how many were verified
        (one entry without refinement; :mod:`biped.meshrefine`).
    attempts : tuple of Gait
        The co-design gait of each start on the final mesh (same order as
        :attr:`candidates`; starts that reached one coarse optimum share its
        fine solve).
    """

    preset: str
    scaling: str
    ratio_bounds: tuple[float, float]
    success: bool
    ratio: float
    bound: str | None
    tibia_length: float
    femur_length: float
    cost: float
    cost_u2: float
    nominal_ratio: float
    cost_fixed: float
    cost_fixed_u2: float
    reduction: float
    gait: Gait = dataclasses.field(repr=False)
    gait_fixed: Gait = dataclasses.field(repr=False)
    solve_time_s: float = 0.0
    candidates: tuple[tuple[float, float, float, bool], ...] = ()
    inertia: str = "scaled"
    local_optima: tuple[tuple[float, float], ...] = ()
    gear: float | None = None
    gear_bounds: tuple[float, float] | None = None
    gear_bound: str | None = None
    nominal_gear: float | None = None
    local_optima_gear: tuple[float, ...] = ()
    converged_attempts: int = 0
    nodes: int = 0
    meshes: tuple[tuple[int, int, int, int], ...] = ()
    attempts: tuple[Gait, ...] = dataclasses.field(default=(), repr=False)

    @property
    def at_bound(self) -> bool:
        """Whether the optimal ratio is on a bound (then it is the bound's answer)."""
        return self.bound is not None

    def summary(self) -> dict[str, Any]:
        """JSON-ready dict (the output of ``biped codesign --json``)."""
        return {
            "preset": self.preset,
            "scaling": self.scaling,
            "mass_rule": self.scaling,
            "inertia": self.inertia,
            "ratio_bounds": list(self.ratio_bounds),
            "success": bool(self.success),
            "reason": self.reason,
            "status": self.gait.status,
            "ratio": float(self.ratio),
            "at_bound": self.at_bound,
            "bound": self.bound,
            "femur_length": float(self.femur_length),
            "tibia_length": float(self.tibia_length),
            "cost": float(self.cost),
            "cost_u2": float(self.cost_u2),
            "nominal_ratio": float(self.nominal_ratio),
            "cost_fixed": float(self.cost_fixed),
            "cost_fixed_u2": float(self.cost_fixed_u2),
            "reduction": None if math.isnan(self.reduction) else float(self.reduction),
            "iterations": int(self.gait.iterations),
            "solve_time_s": float(self.solve_time_s),
            "starts": [{"start": a, "ratio": b, "cost": c, "success": d} for a, b, c, d in self.candidates],
            "converged_attempts": self.converged_attempts,
            "local_optima": [{"ratio": r, "cost": c, **({} if self.gear is None else {"gear": g})}
                             for (r, c), g in zip(self.local_optima, self.local_optima_gear or
                                                  (None,) * len(self.local_optima))],
            "gear": self.gear,
            "gear_bounds": None if self.gear_bounds is None else list(self.gear_bounds),
            "gear_at_bound": self.gear_bound is not None,
            "gear_bound": self.gear_bound,
            "nominal_gear": self.nominal_gear,
            "nodes": self.nodes,
            "meshes": [{"nodes": n, "solves": k, "converged": c, "verified": v} for n, k, c, v in self.meshes],
        }

    @property
    def reason(self) -> str | None:
        """``None`` on success, else ``"<reason>"`` of the co-design gait or ``"fixed: <reason>"``."""
        if self.success:
            return None
        return self.gait.reason if not self.gait.success else f"fixed: {self.gait_fixed.reason}"

    def describe(self) -> str:
        """One line for the book: ratio, where it is, lengths, cost and reduction.

        Only a verified result is called an optimum; otherwise the line says
        what was found and why it is not verified.
        """
        if not self.success:
            which = "co-design" if not self.gait.success else "nominal-ratio solve"
            why = (self.gait if not self.gait.success else self.gait_fixed).reason
            return (f"{self.scaling:7s} NOT VERIFIED ({which}: {why}): r = {self.ratio:.3f}, cost {self.cost:.2f} "
                    f"vs {self.cost_fixed:.2f} at r = {self.nominal_ratio:.2f}; not an optimum")
        where = "interior optimum" if self.bound is None else f"on the {self.bound} bound {self.ratio_bounds[self.bound == 'upper']:.2f}"
        if math.isnan(self.reduction):
            change = "zero cost: the ratio is not determined by this problem"
        elif self.reduction >= 0:
            change = f"{100 * self.reduction:.1f} % lower"
        else:
            lo, hi = self.ratio_bounds
            # Outside the bounds the nominal walker may beat every allowed ratio;
            # inside them the co-design merely found a worse local optimum.
            cause = ("the nominal ratio is outside the bounds" if not lo <= self.nominal_ratio <= hi
                     else "a worse local optimum")
            change = f"{-100 * self.reduction:.1f} % higher: {cause}"
        return (f"{self.scaling:7s} r* = {self.ratio:.3f} ({where}); l_t = {self.tibia_length:.3f} m, "
                f"l_f = {self.femur_length:.3f} m; cost {self.cost:.2f} vs {self.cost_fixed:.2f} at r = "
                f"{self.nominal_ratio:.2f} ({change})")


def codesign(
    config: StepConfig | str = "kelly2017",
    *,
    ratio_bounds: Sequence[float] = DEFAULT_RATIO_BOUNDS,
    scaling: str = "segment",
    base: Params | None = None,
    step: StepSpec | None = None,
    fixed: Gait | None = None,
    problem: CodesignProblem | None = None,
    starts: Sequence[Any] | None = None,
    design_gear: bool = False,
    gear_bounds: Sequence[float] = GEAR_BOUNDS,
    prune_starts: bool = False,
    refine_mesh: bool = False,
    max_intervals: int = MAX_INTERVALS,
    **changes: Any,
) -> CodesignResult:
    """Simultaneous co-design of the tibia/femur ratio (and the gear ratio), compared with the nominal walker.

    The fixed-ratio problem is solved at the nominal ratio (or ``fixed`` is
    used); the co-design NLP starts from that solution and from each of
    ``starts``, and the best verified result is kept.

    Parameters
    ----------
    config : StepConfig or str
        The step problem (preset name or configuration).
    ratio_bounds : (float, float)
        Bounds of the ratio ``l_t / l_f``.
    scaling : {"segment", "leg"}
        Mass scaling rule.
    base : Params, optional
        Nominal walker (default: the config's ``walker``).
    step : StepSpec, optional
    fixed : Gait, optional
        An already solved nominal gait of the same problem, checked
        (walker, ``stats["signature"]``, constraints, step).
    problem : CodesignProblem, optional
        A compiled co-design problem to reuse.
    starts : sequence, optional
        Further initial designs (multi-start): ratios, or ``(ratio, gear)``
        pairs with a gear variable; each start's fixed-ratio optimum is the
        co-design's initial guess.  Default (``None``): :func:`default_starts`
        over the ratio bounds (nominal gear), so the result is the best
        local optimum over the ratio interval (all in
        :attr:`CodesignResult.local_optima`); ``()``: the nominal design only
        (a local optimum).
    design_gear : bool
        The motors' gear ratio ``G`` a design variable too
        (:func:`ratio_gear_design`, :attr:`CodesignResult.gear`); the nominal
        walker then has RABBIT's motors at ``G = 50`` (:func:`with_motor`).
        ``G`` matters to the ``joule`` cost and the ``"motor_torque"`` block.
    gear_bounds : (float, float)
        Bounds of ``G`` (default :data:`biped.params.GEAR_BOUNDS`).
    prune_starts : bool
        Skip a start lying between an earlier start and the optimum it
        reached (same basin, presumably); fewer solves, still multi-start.
    refine_mesh : bool
        Mesh refinement (:mod:`biped.meshrefine`): while the nominal solve or
        any co-design solve is rejected as ``"inaccurate_mesh"``, solve the
        whole co-design again on twice the intervals, each solve warm-started
        from its coarse gait interpolated onto the fine mesh (the fixed-ratio
        problem at the coarse optimum's ratio first, then the co-design from
        it: the design is re-optimised, not only re-checked; starts that
        reached one coarse optimum share its fine solve), and the nominal
        start once more from the fine nominal gait (the nominal start keeps
        the better of the two).  Every number of
        the result is then on one mesh, :attr:`CodesignResult.nodes`.
    max_intervals : int
        Finest mesh the refinement may use (default :data:`biped.meshrefine.MAX_INTERVALS`).
    **changes
        Further :class:`~biped.optimisation.StepConfig` fields.

    Returns
    -------
    CodesignResult

    Raises
    ------
    ValueError
        For bad bounds or starts, an unknown scaling rule or preset, or a
        ``fixed`` gait of another problem (naming the mismatch).
    """
    bounds = check_ratio_bounds(ratio_bounds)
    problem = _problem_for(config, bounds, scaling, base, problem, design_gear, gear_bounds, changes)
    check_max_intervals(max_intervals)
    base = problem.base
    if fixed is None:
        home = (preset(config) if isinstance(config, str) else config).step
        fixed = nominal_gait(FixedRatioSolver(problem.config, scaling, base, step), home)
    else:
        _check_fixed(fixed, problem, base, step)
    designs = [problem.design_values()] + _start_designs(problem, default_starts(bounds) if starts is None else starts)
    t0 = time.perf_counter()
    gait, tried = _multistart(problem, fixed, designs, step, prune_starts)
    meshes = [_mesh_counts(problem, [g for _, g in tried])]
    if refine_mesh:
        problem, fixed, gait, tried, meshes = _refine(problem, fixed, gait, tried, step, max_intervals, meshes)
    return _result(problem, base, bounds, gait, fixed, time.perf_counter() - t0, tried, tuple(meshes))


def _mesh_counts(problem: CodesignProblem, gaits: Sequence[Gait]) -> tuple[int, int, int, int]:
    return (problem.config.nodes, len(gaits), sum(bool(g.converged) for g in gaits),
            sum(bool(g.success) for g in gaits))


def _cheapest(gaits: Sequence[Gait]) -> Gait:
    """The least-cost verified gait, else the least-cost converged one, else the least-cost one."""
    pool = [g for g in gaits if g.success] or [g for g in gaits if g.converged] or list(gaits)
    return min(pool, key=lambda g: g.cost if math.isfinite(g.cost) else math.inf)


def _same_optimum(a: Gait, b: Gait, bounds: tuple[float, float]) -> bool:
    """Whether two converged co-design gaits are one local optimum (:func:`same_optimum`)."""
    ra, rb = (clamp_ratio(g.design["ratio"], bounds) for g in (a, b))
    return a.converged and b.converged and same_optimum((ra, a.cost), (rb, b.cost), bounds)


def _refine(problem: CodesignProblem, fixed: Gait, best: Gait, tried: list[tuple[float, Gait]],
            step: StepSpec | None, max_intervals: int, meshes: list[tuple[int, int, int, int]]):
    """The co-design solved again on 2N, 4N... while a solve is rejected for its mesh (``codesign(refine_mesh=True)``).

    Returns the fine problem, nominal gait, best gait, attempts (same starts)
    and the per-mesh counts.
    """
    while inaccurate([fixed] + [g for _, g in tried]):
        nodes = finer_mesh(problem.config.nodes, max_intervals)
        if nodes is None:
            break
        problem = CodesignProblem(problem.config.with_(nodes=nodes), problem.scaling, problem.ratio_bounds,
                                  problem.base, gear_bounds=problem.gear_bounds)
        solver = FixedRatioSolver(problem.config, problem.scaling, problem.base, step)
        fixed = after_mesh(fixed, solver.solve(problem.base.ratio, fixed))
        # the nominal start again, from the fine nominal gait: refining only the coarse optima can keep a
        # coarse gait family that the fine mesh prices above the nominal walker's own optimum
        fresh = problem.solve(fixed, problem.design_values()[0], step=step)
        fresh = with_meshes(fresh, mesh_history(fresh))
        done: list[tuple[Gait, Gait]] = []  # (coarse optimum, its fine solve)
        fine_tried = []
        for r0, coarse in tried:
            fine = next((f for c, f in done if _same_optimum(c, coarse, problem.ratio_bounds)), None)
            if fine is None:
                # the fixed-ratio problem at the coarse optimum first: a primal guess interpolated straight
                # into the co-design NLP ends far away (1000 iterations, human walker)
                r = clamp_ratio(coarse.design["ratio"], problem.ratio_bounds) if coarse.converged else r0
                start = solver.solve(r, coarse if coarse.converged else fixed)
                fine = after_mesh(coarse, problem.solve(start, r, step=step, initial_gear=coarse.design.get("gear")))
                done.append((coarse, fine))
            fine_tried.append((r0, fine))
        fine_tried[0] = (fine_tried[0][0], _cheapest([fresh, fine_tried[0][1]]))
        tried = fine_tried
        solves = [fresh] + [f for _, f in done]
        meshes.append(_mesh_counts(problem, solves))
        best = _cheapest(solves)
    return problem, fixed, best, tried, meshes


def nominal_gait(solver: FixedRatioSolver, home: StepSpec | None = None) -> Gait:
    """The nominal walker's optimum: the better converged of a cold start and a continuation from ``home``.

    The fixed-ratio problem has several local optima in the gait.  From the
    default guess a step other than the one the guess was made for can end
    in a much worse one (Winter's walker at 0.8 m/s: 321 against 232 N² m² s
    of torque squared at its own ratio), so for a step other than ``home``
    (the preset's) the step is also solved from the optimum at ``home``
    (continuation in the step) and the cheaper converged gait is kept.

    Parameters
    ----------
    solver : FixedRatioSolver
        The fixed-ratio problem at the step of interest.
    home : StepSpec, optional
        The step the default guess was made for (``None``: no continuation).

    Returns
    -------
    biped.gait.Gait
        At the nominal ratio ``solver.base.ratio``.
    """
    r0 = solver.base.ratio
    tried = [solver.solve(r0)]
    step = solver.config.step if solver.step is None else solver.step
    if home is not None and (step.step_length, step.duration) != (home.step_length, home.duration):
        tried.append(solver.solve(r0, solver.solve(r0, step=home)))
    good = [g for g in tried if g.converged]
    return min(good, key=lambda g: g.cost) if good else tried[0]


def _multistart(problem: CodesignProblem, fixed: Gait, designs: list[list[float]], step: StepSpec | None,
                prune: bool = False) -> tuple[Gait, list[tuple[float, Gait]]]:
    """The co-design solved from each start design; the best verified gait and each (start ratio, attempt).

    With ``prune`` a start whose ratio lies between an earlier attempt's start
    and the optimum it reached is skipped (taken to be in that basin), and the
    remaining starts are taken farthest from every such span first.
    """
    fixed_solver = FixedRatioSolver(problem.config, problem.scaling, problem.base, step) if len(designs) > 1 else None
    spans: list[tuple[float, float]] = []
    tried: list[tuple[float, Gait]] = []

    def gap(i: int) -> float:
        r = designs[i][0]
        return min((0.0 if lo <= r <= hi else min(abs(r - lo), abs(r - hi)) for lo, hi in spans), default=math.inf)

    def order() -> Iterable[int]:
        pending = list(range(len(designs)))
        while pending:
            i = pending.pop(0) if not prune or not spans else max(pending, key=gap)
            if i in pending:
                pending.remove(i)
            if prune and spans and gap(i) == 0.0:
                continue
            yield i

    def attempt(i: int) -> Gait:
        # the nominal start is the fixed-ratio optimum itself; others are solved at their ratio first
        start = fixed if i == 0 else fixed_solver.solve(designs[i][0], fixed)
        gear = designs[i][1] if len(designs[i]) > 1 else None
        gait = problem.solve(start, designs[i][0], step=step, initial_gear=gear)
        if gait.converged:
            r0, r1 = designs[i][0], clamp_ratio(gait.design["ratio"], problem.ratio_bounds)
            spans.append((min(r0, r1), max(r0, r1)))
        tried.append((designs[i][0], gait))
        return gait

    best, _ = best_of_attempts(attempt, order(), stop_on_success=False, ok=lambda g: bool(g.success))
    return best, tried


def _problem_for(config: StepConfig | str, bounds: tuple[float, float], scaling: str, base: Params | None,
                 problem: CodesignProblem | None, design_gear: bool, gear_bounds: Sequence[float],
                 changes: dict[str, Any]) -> CodesignProblem:
    """The co-design problem of :func:`codesign`: the given one (checked) or a new one."""
    _check_scaling(scaling)
    if problem is None:
        if base is None:
            base = _config(config, scaling, **changes).walker_params()
        return CodesignProblem(config, scaling, bounds, base, gear_bounds=gear_bounds if design_gear else None,
                               **changes)
    if problem.scaling != scaling or problem.ratio_bounds != bounds:
        raise ValueError("the given CodesignProblem has other scaling or bounds")
    if design_gear and problem.gear_bounds is None:
        raise ValueError("design_gear=True needs a CodesignProblem with gear_bounds (a gear variable)")
    return problem


def _start_designs(problem: CodesignProblem, starts: Iterable[Any]) -> list[list[float]]:
    """Validated start designs (ratio, or ratio and gear) of :func:`codesign`'s multi-start."""
    out = []
    for start in starts:
        pair = np.atleast_1d(np.asarray(start, dtype=float))
        if pair.size not in (1, 2) or (pair.size == 2 and problem.gear_bounds is None):
            raise ValueError(f"start {start!r}: give a ratio" + (" or a (ratio, gear) pair"
                                                                  if problem.gear_bounds else ""))
        r0 = float(pair[0])
        if not problem.ratio_bounds[0] <= r0 <= problem.ratio_bounds[1]:
            raise ValueError(f"start ratio {r0!r} is outside the ratio bounds {problem.ratio_bounds}")
        if pair.size == 2 and not problem.gear_bounds[0] <= pair[1] <= problem.gear_bounds[1]:
            raise ValueError(f"start gear {float(pair[1])!r} is outside the gear bounds {problem.gear_bounds}")
        out.append(problem.design_values(r0, float(pair[1]) if pair.size == 2 else None))
    return out


def _result(problem: CodesignProblem, base: Params, bounds: tuple[float, float], gait: Gait, fixed: Gait,
            wall: float, tried: list[tuple[float, Gait]],
            meshes: tuple[tuple[int, int, int, int], ...] = ()) -> CodesignResult:
    """The :class:`CodesignResult` of a co-design optimum ``gait`` against the nominal ``fixed``."""
    # IPOPT relaxes bounds by ~1e-8 (bound_relax_factor); report the design inside them.
    r = clamp_ratio(gait.design["ratio"], bounds)
    l_t, l_f = lengths_from_ratio(base.leg_length, r)
    gb = problem.gear_bounds
    gear = None if gb is None else float(min(max(gait.design["gear"], gb[0]), gb[1]))
    # converged (not only verified) candidates: an open-loop unstable optimum is still an optimum of the NLP
    converged = [(clamp_ratio(g.design["ratio"], bounds), float(g.cost), g.design.get("gear")) for _, g in tried
                 if g.converged]
    optima = distinct_optima([(rr, c) for rr, c, _ in converged], bounds)
    return CodesignResult(
        preset=problem.config.name, scaling=problem.scaling, ratio_bounds=bounds,
        success=bool(gait.success and fixed.success), ratio=r, bound=bound_status(r, bounds),
        tibia_length=float(l_t), femur_length=float(l_f), cost=float(gait.cost), cost_u2=float(gait.cost_u2),
        nominal_ratio=float(base.ratio), cost_fixed=float(fixed.cost), cost_fixed_u2=float(fixed.cost_u2),
        reduction=float(1.0 - gait.cost / fixed.cost) if fixed.cost > ZERO_COST else math.nan,
        gait=gait, gait_fixed=fixed, solve_time_s=wall,
        candidates=tuple((r0, clamp_ratio(g.design["ratio"], bounds), float(g.cost), bool(g.success))
                         for r0, g in tried),
        inertia=problem.config.inertia_rule, local_optima=optima,
        gear=gear, gear_bounds=gb, gear_bound=None if gb is None else bound_status(gear, gb),
        nominal_gear=problem.nominal_gear,
        local_optima_gear=() if gb is None else tuple(next(gg for rr, c, gg in converged if (rr, c) == o)
                                                      for o in optima),
        converged_attempts=len(converged), nodes=int(problem.config.nodes), meshes=meshes,
        attempts=tuple(g for _, g in tried),
    )


def _check_fixed(fixed: Gait, problem: CodesignProblem, base: Params, step: StepSpec | None) -> None:
    """Raise ValueError unless ``fixed`` solves the nominal-ratio problem of ``problem``.

    Its walker must be the nominal one under the same scaling rule, and its
    NLP (method, N, constraint blocks, actuated joints; ``stats["signature"]``)
    and step must be those of the co-design problem without the design variable.
    """
    cfg = problem.config
    expected = base.with_ratio(base.ratio, mass_rule=problem.scaling, inertia_rule=cfg.inertia_rule).vector()
    p = np.asarray(fixed.p, dtype=float).ravel()
    if p.shape != expected.shape or not np.allclose(p, expected, rtol=1e-9, atol=1e-12):
        worst = int(np.argmax(np.abs(p - expected))) if p.shape == expected.shape else None
        detail = "" if worst is None else f" ({PARAM_NAMES[worst]} = {p[worst]:.6g}, expected {expected[worst]:.6g})"
        raise ValueError(f"fixed gait's walker is not the nominal walker at r = {base.ratio:.4g} under the "
                         f"{problem.scaling!r} scaling rule{detail}")
    sig = fixed.stats.get("signature")
    expected_sig = problem.problem.fixed_signature
    if sig is not None and sig != expected_sig:
        raise ValueError(f"fixed gait solves another problem: signature {sig!r}, expected {expected_sig!r}")
    if tuple(sorted(fixed.constraints)) != tuple(sorted(cfg.constraints)):
        raise ValueError(f"fixed gait's constraints {tuple(fixed.constraints)} differ from the problem's "
                         f"{tuple(cfg.constraints)}")
    if fixed.method != cfg.method or fixed.nodes != cfg.nodes:
        raise ValueError(f"fixed gait is {fixed.method} with N = {fixed.nodes}, the problem "
                         f"{cfg.method} with N = {cfg.nodes}")
    want = cfg.step if step is None else step
    # with a free duration only the speed D / T is the problem's; the step length is chosen
    names = ("speed",) if cfg.free_duration else ("step_length", "duration")
    for name in names:
        got = float(fixed.step_length / fixed.duration) if name == "speed" else float(getattr(fixed, name))
        exp = float(getattr(want, name))
        if not math.isclose(got, exp, rel_tol=1e-7, abs_tol=1e-12):
            raise ValueError(f"fixed gait's {name} {got!r} differs from the problem's {exp!r}")


# ===================================================================== nested
def codesign_sweep(
    config: StepConfig | str = "kelly2017",
    *,
    ratios: Sequence[float] | None = None,
    ratio_bounds: Sequence[float] = DEFAULT_RATIO_BOUNDS,
    points: int = 25,
    scaling: str = "segment",
    base: Params | None = None,
    step: StepSpec | None = None,
    solver: FixedRatioSolver | None = None,
    warm_start: Gait | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    processes: int | None = None,
    progress: bool = True,
    refine: bool = False,
    **changes: Any,
) -> tuple[SweepResult, PointSolution | None]:
    """Nested co-design: the fixed-ratio optimum over a grid of ratios (up and down).

    Parameters
    ----------
    config : StepConfig or str
    ratios : array_like, optional
        The grid; default ``points`` equally spaced ratios over ``ratio_bounds``.
    ratio_bounds : (float, float)
    points : int
    scaling : {"segment", "leg"}
    base : Params, optional
    step : StepSpec, optional
    solver : FixedRatioSolver, optional
        A compiled fixed-ratio problem to reuse (in this process).
    warm_start : Gait, optional
        Warm start of each branch's first point.
    workers : int, optional
        Run the up and down branches on a local Dask cluster of this many
        processes (:func:`biped.sweep.executor`).
    scheduler : str, optional
        Run them on an existing Dask cluster (``"tcp://HOST:PORT"``).
    processes : {1, 2}, optional
        Deprecated: ``processes=2`` is ``workers=2``.
    progress : bool
        tqdm progress bar.
    refine : bool
        Refine the grid minimum by a bounded scalar search
        (:func:`biped.sweep.refine_minimum`).

    Returns
    -------
    result : SweepResult
    refined : PointSolution or None
        The refined minimum (``refine=True``).
    """
    _check_scaling(scaling)
    if ratios is None:
        lo, hi = check_ratio_bounds(ratio_bounds)
        ratios = ratio_grid(lo, hi, points)
    else:
        r = np.asarray(ratios, dtype=float)
        if r.size:
            check_ratio_bounds((float(np.min(r)), float(np.max(r))))
    if solver is None:
        solver = FixedRatioSolver(config, scaling, base, step, **changes)
    # what a Dask worker calls once to build (or load from the cache) its own solver
    factory = functools.partial(_ratio_solver, solver.config, scaling, solver.base, solver.step,
                                {"refine_mesh": solver.refine_mesh, "max_intervals": solver.max_intervals})
    result = sweep(solver, ratios, warm_start=warm_start, factory=factory, workers=workers, scheduler=scheduler,
                   processes=processes, progress=progress)
    refined = refine_minimum(solver, result) if refine else None
    return result, refined
