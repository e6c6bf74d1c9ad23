"""Step-problem configurations: :class:`StepConfig` and the named presets.

A :class:`StepConfig` is everything that defines one walking-step NLP except
the numbers passed at solve time (walker, step length and duration): the
transcription, the grid, the switched-on constraint blocks, costs and extra
variables (by name, from :data:`biped.blocks.REGISTRY`) and their limits.
:data:`PRESETS` names the configurations the chapters solve.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from . import costs as _costs  # registers the named objectives and free_duration (biped.costs)
from .blocks import CONSTRAINT_KINDS, REGISTRY
from .dynamics import joint_index
from .kinematics import relative_angles
from .params import INERTIA_RULES, MASS_RULES, Params
from .steps import StepSpec, danion_step

__all__ = ["METHODS", "INTEGRATORS", "CONSTRAINTS", "WALKERS", "PRESETS", "StepConfig", "preset",
           "initial_posture", "MULTIPLIER_STARTS"]

#: Transcriptions accepted by :class:`StepConfig`.
METHODS: tuple[str, ...] = ("multiple_shooting", "trapezoidal", "hermite_simpson")
#: Runge–Kutta schemes for multiple shooting.
INTEGRATORS: tuple[str, ...] = ("rk4", "rk3")
#: Initial constraint multipliers of a cold IPOPT solve (:attr:`StepConfig.multipliers`).
MULTIPLIER_STARTS: tuple[str, ...] = ("least_squares", "zero")
#: Built-in constraint blocks, in the order the chapter switches them on
#: (generated from :data:`biped.blocks.REGISTRY`; the module docs list them).
CONSTRAINTS: tuple[str, ...] = tuple(n for n in REGISTRY.names(*CONSTRAINT_KINDS) if n not in _costs.OWNED)
#: Nominal walkers a config may name (``StepConfig.walker``): the Params constructor of each.
WALKERS: dict[str, Any] = {"default": Params.default, "human": Params.human, "rabbit": Params.rabbit}

# ============================================================== configuration
@dataclass(frozen=True)
class StepConfig:
    """Everything that defines one step problem except the numbers passed at solve time.

    Parameters
    ----------
    name : str
        Label (the preset name).
    step : StepSpec
        Default step length and duration (overridable per solve).
    passive : str, int or None
        The unactuated joint (see :class:`biped.dynamics.Model`).
    method : {"multiple_shooting", "trapezoidal", "hermite_simpson"}
    nodes : int
        Number of intervals ``N`` (>= 2).
    integrator : {"rk4", "rk3"}
        Multiple shooting: the Runge–Kutta scheme.
    substeps : int
        Multiple shooting: integrator steps per interval.
    constraints : tuple of str
        Constraint blocks (:data:`CONSTRAINTS`, or any registered
        path/ends/bounds entry of :data:`biped.blocks.REGISTRY`).
    costs : tuple of str
        Registered running costs, summed (default ``("effort",)``: ½‖u‖²).
    variables : tuple of str
        Registered ``"variables"`` entries (extra decision blocks).
    torque_limit : float
        Bound on every input for ``torque_bounds`` [N m].
    rate_limit : float
        Bound on every absolute angular rate for ``rate_bounds`` [rad/s].
    angle_limit : float
        Bound on every absolute link angle for ``angle_bounds`` [rad].
    trunk_limit : float
        Bound on the absolute trunk angle for ``trunk`` [rad].
    hip_flexion, knee_flexion : (float, float)
        Ranges for ``joint_limits`` [rad] of :func:`biped.kinematics.hip_flexion`
        and :func:`biped.kinematics.knee_flexion`.
    knee_bend : float
        Knee flexion of the default initial posture and boundary states [rad].
    mass_rule, inertia_rule : str
        How ``ratio=`` rescales the legs (:meth:`biped.params.Params.with_ratio`).
    tol : float
        IPOPT's convergence tolerance.
    max_iter : int
        IPOPT's iteration limit.
    multipliers : {"least_squares", "zero"}
        IPOPT's initial constraint multipliers of a cold solve: its
        least-squares estimate (one more KKT factorisation) or zero.  The
        kelly2017 and human presets start from zero (measured a quarter
        faster for the same iterations and optimum); the seed presets keep
        the estimate (their feasibility problems end elsewhere without it).
    cost : str
        The named objective (:data:`biped.costs.COSTS`): ``"torque_squared"``
        (the registered ``costs``, ``("effort",)`` by default),
        ``"positive_work"``, ``"metabolic"`` or ``"joule"``.
    free_duration : bool
        The step duration a decision variable within ``duration_bounds``,
        the step length following as ``D = v T`` at the step's speed
        ``v = D0 / T0``; the objective is then taken per metre walked.
    duration_bounds : (float, float)
        Bounds of a free step duration [s].
    walker : str
        The nominal walker (:data:`WALKERS`): ``"default"`` (Kelly's),
        ``"human"`` (:meth:`Params.human`), ``"rabbit"``.
    fast_solve : bool
        The fastest measured NLP solver settings: IPOPT's KKT systems solved
        by MUMPS without its scaling and permutation
        (``mumps_scaling``/``mumps_permuting_scaling`` 0) and without the
        residual check of each solve (``fast_step_computation``), and the
        oracle functions simplified by common-subexpression elimination
        (:func:`biped.nlpsolver.simplified_oracle`).  The kelly2017 and
        human presets set it (HS-25 solves about a quarter faster, the same
        iterations and optimum on every variant the chapters solve); the
        seed presets do not (their long solves, e.g. 249 iterations for
        ``seed_periodic``, change their iteration counts under any change
        of rounding: 245 to 397 with these settings).
    """

    name: str = "custom"
    step: StepSpec = field(default_factory=lambda: StepSpec(0.5, 0.7))
    passive: str | int | None = "stance_ankle"
    method: str = "hermite_simpson"
    nodes: int = 25
    integrator: str = "rk4"
    substeps: int = 1
    constraints: tuple[str, ...] = ()
    costs: tuple[str, ...] = ("effort",)
    variables: tuple[str, ...] = ()
    torque_limit: float = 100.0
    rate_limit: float = 10.0
    angle_limit: float = math.pi / 2
    trunk_limit: float = math.radians(10.0)
    hip_flexion: tuple[float, float] = (0.0, math.radians(101.0))
    knee_flexion: tuple[float, float] = (0.0, math.radians(149.0))
    knee_bend: float = 0.3
    mass_rule: str = "segment"
    inertia_rule: str = "scaled"
    tol: float = 1e-6
    max_iter: int = 1000
    multipliers: str = "least_squares"
    cost: str = "torque_squared"
    free_duration: bool = False
    duration_bounds: tuple[float, float] = _costs.DURATION_BOUNDS
    walker: str = "default"
    fast_solve: bool = False

    def __post_init__(self) -> None:
        _costs.check_cost(self.cost)
        for flag in ("free_duration", "fast_solve"):
            if not isinstance(getattr(self, flag), (bool, np.bool_)):
                raise ValueError(f"{flag} must be True or False, got {getattr(self, flag)!r}")
        object.__setattr__(self, "duration_bounds", _costs.check_duration_bounds(self.duration_bounds))
        if self.walker not in WALKERS:
            raise ValueError(f"unknown walker {self.walker!r}; expected one of {tuple(WALKERS)}")
        if self.cost in _costs.WORK_COSTS and self.method == "multiple_shooting":
            raise ValueError(f"cost {self.cost!r} needs a collocation method (its slacks bound u*omega at the "
                             "quadrature points), got method 'multiple_shooting'")
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, got {self.integrator!r}")
        if isinstance(self.nodes, bool) or not isinstance(self.nodes, (int, np.integer)) or self.nodes < 2:
            raise ValueError(f"nodes (number of intervals) must be an integer >= 2, got {self.nodes!r}")
        if not isinstance(self.substeps, (int, np.integer)) or self.substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {self.substeps!r}")
        if not isinstance(self.step, StepSpec):
            raise ValueError(f"step must be a StepSpec, got {self.step!r}")
        for name, label, kinds in (("constraints", "constraint block", CONSTRAINT_KINDS),
                                   ("costs", "cost", ("cost",)), ("variables", "variable block", ("variables",))):
            # the live registry (extensions may have added entries), less the entries
            # switched on by `cost` and `free_duration` only (they need each other)
            known = tuple(n for n in REGISTRY.names(*kinds) if n not in _costs.OWNED)
            values = tuple(getattr(self, name))
            for c in values:
                if c not in known:
                    raise ValueError(f"unknown {label} {c!r}; expected names from {known}")
            object.__setattr__(self, name, values)
        if not self.costs:
            raise ValueError("costs must name at least one registered cost, got ()")
        if self.passive is not None:
            joint_index(self.passive)
        for name in ("torque_limit", "rate_limit", "angle_limit", "trunk_limit", "tol"):
            v = getattr(self, name)
            # bool is an int subclass: tol=True is a mistake, not 1.0
            if isinstance(v, bool) or not (isinstance(v, (int, float, np.integer, np.floating))
                                           and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite real number > 0, got {v!r}")
        if isinstance(self.max_iter, bool) or not isinstance(self.max_iter, (int, np.integer)) or self.max_iter < 1:
            raise ValueError(f"max_iter must be an integer >= 1, got {self.max_iter!r}")
        kb = self.knee_bend
        if isinstance(kb, bool) or not (isinstance(kb, (int, float, np.integer, np.floating))
                                        and 0 < kb < math.pi):
            raise ValueError(f"knee_bend must be a knee flexion in (0, pi) rad, got {kb!r}")
        if self.multipliers not in MULTIPLIER_STARTS:
            raise ValueError(f"multipliers must be one of {MULTIPLIER_STARTS}, got {self.multipliers!r}")
        if self.mass_rule not in MASS_RULES:
            raise ValueError(f"mass_rule must be one of {MASS_RULES}, got {self.mass_rule!r}")
        if self.inertia_rule not in INERTIA_RULES:
            raise ValueError(f"inertia_rule must be one of {INERTIA_RULES}, got {self.inertia_rule!r}")
        for name in ("hip_flexion", "knee_flexion"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ValueError(f"{name} must be a range (low, high) with low < high, got {(lo, hi)!r}")

    def with_(self, **changes: Any) -> "StepConfig":
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    def selected(self, *kinds: str) -> tuple[str, ...]:
        """Names of the registry entries of ``kinds`` switched on by this config.

        The fields ``constraints`` (path/ends/bounds), ``costs`` (cost; replaced
        by the objective's own entry when ``cost`` is not ``"torque_squared"``)
        and ``variables``, plus every entry registered under the name of
        ``cost`` or, when set, ``"free_duration"``.
        """
        own: tuple[str, ...] = ()
        for kind in kinds:
            if kind in CONSTRAINT_KINDS:
                own += self.constraints
            elif kind == "cost" and self.cost == "torque_squared":
                own += self.costs
            elif kind == "variables":
                own += self.variables
        named = (self.cost,) + (("free_duration",) if self.free_duration else ())
        extra = tuple(n for n in named for k in kinds if REGISTRY.get(k, n) is not None)
        return tuple(dict.fromkeys(own + extra))

    def walker_params(self) -> Params:
        """The nominal walker named by ``walker``."""
        return WALKERS[self.walker]()

    def has(self, block: str) -> bool:
        """Whether a constraint block is switched on."""
        return block in self.constraints


def _human_step(speed: float) -> StepSpec:
    """The human step at ``speed`` [m/s] for Winter's walker (:func:`biped.energetics.human_step_length`)."""
    from .energetics import human_step_length

    D = float(human_step_length(speed, Params.human().leg_length))
    return StepSpec(D, D / speed)


_SEED_B = ("foot_boundary", "hip_velocity_signs", "ground_clearance", "foot_forward")
_SEED_C = _SEED_B + ("joint_limits", "trunk")

#: Named problem configurations (use :func:`preset` to get one with changes):
#:
#: * ``kelly2017``: Kelly (SIAM Review 2017) and OptimTraj's ``fiveLinkBiped``:
#:   point foot (passive stance ankle), D = 0.5 m, T = 0.7 s, absolute angles
#:   within pi/2 and rates within 10 rad/s either way, torques within 100 N m,
#:   human knees, periodic.
#: * ``human``: kelly2017's blocks on Winter's anthropometric walker
#:   (:meth:`biped.params.Params.human`, 75 kg, 1.75 m) at the human step of
#:   1.12 m/s (D = 0.612 m, T = 0.546 s, Kuo 2001 / Grieve 1968); 50 intervals
#:   (on 25 its work optima exploit the quadrature) and torques within 300 N m.
#: * ``seed_a``: the seed's first try, full boundary states and nothing else.
#: * ``seed_b``: the seed's second try, only the swing-foot end points with the
#:   hip-velocity signs, ground clearance and the foot moving forward.
#: * ``seed_c``: the seed's final problem, ``seed_b`` plus Hyodo's joint limits
#:   and the trunk within 10 degrees.
#: * ``seed_periodic``: ``seed_c`` made a real gait, periodic through the
#:   heel-strike map.
#:
#: The seed presets keep the seed's passive stance hip and use Danion's step read
#: as a stride frequency (D = 0.609 m, T = 0.543 s, :func:`biped.steps.danion_step`);
#: they are solved by Hermite-Simpson collocation by default (the seed used
#: multiple shooting, ``method="multiple_shooting"``).
PRESETS: dict[str, StepConfig] = {
    "kelly2017": StepConfig(
        name="kelly2017",
        step=StepSpec(0.5, 0.7),
        passive="stance_ankle",
        constraints=(
            "foot_boundary", "foot_velocity_signs", "swing_foot_clearance", "knee_human",
            "angle_bounds", "rate_bounds", "torque_bounds", "periodic",
        ),
        multipliers="zero",
        fast_solve=True,
    ),
    "human": StepConfig(
        name="human",
        step=_human_step(1.12),
        passive="stance_ankle",
        walker="human",
        nodes=50,
        torque_limit=300.0,
        constraints=(
            "foot_boundary", "foot_velocity_signs", "swing_foot_clearance", "knee_human",
            "angle_bounds", "rate_bounds", "torque_bounds", "periodic",
        ),
        multipliers="zero",
        fast_solve=True,
    ),
    "seed_a": StepConfig(name="seed_a", step=danion_step(), passive="stance_hip",
                         constraints=("boundary_states",)),
    "seed_b": StepConfig(name="seed_b", step=danion_step(), passive="stance_hip",
                         constraints=_SEED_B),
    "seed_c": StepConfig(name="seed_c", step=danion_step(), passive="stance_hip",
                         constraints=_SEED_C),
    "seed_periodic": StepConfig(name="seed_periodic", step=danion_step(), passive="stance_hip",
                                constraints=_SEED_C + ("periodic",)),
}


def preset(name: str, **changes: Any) -> StepConfig:
    """A preset configuration, optionally with fields changed.

    Parameters
    ----------
    name : str
        A key of :data:`PRESETS`.
    **changes
        Fields of :class:`StepConfig` to replace (``method=``, ``nodes=``,
        ``passive=``, ``step=``...).

    Raises
    ------
    ValueError
        For an unknown preset name or a bad field value.
    """
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; expected one of {tuple(PRESETS)}")
    return PRESETS[name].with_(**changes) if changes else PRESETS[name]


def initial_posture(params: Params, step_length: float, knee_bend: float = 0.3, trunk: float = 0.0) -> np.ndarray:
    """A double-support posture at the start of a step: swing foot at ``(-D, 0)``.

    Both knees are bent by ``knee_bend`` the human way, the hip is midway
    between the feet and the trunk is at absolute angle ``trunk``.  The end
    posture of the step is its mirror image ``S q`` (swing foot at ``(D, 0)``).

    Parameters
    ----------
    params : Params
    step_length : float
        ``D`` [m].
    knee_bend : float
        Knee flexion of both legs [rad].
    trunk : float
        Absolute trunk angle [rad].

    Returns
    -------
    ndarray, shape (5,)
        Relative joint angles ``q`` [rad].

    Raises
    ------
    ValueError
        If the bent legs cannot reach feet ``D`` apart.
    """
    lt, lf = params.tibia.length, params.femur.length
    reach = math.sqrt(lt**2 + lf**2 + 2 * lt * lf * math.cos(knee_bend))
    StepSpec(step_length, 1.0).check_reach(reach)
    line = math.asin(step_length / (2 * reach))  # leg line from the vertical
    a = math.atan2(lf * math.sin(knee_bend), lt + lf * math.cos(knee_bend))  # tibia off the line
    b = knee_bend - a
    theta = np.array([line - a, line + b, trunk, -line + b, -line - a])
    return relative_angles(theta)
