"""Trajectory optimisation of one walking step with CasADi and IPOPT.

The problem: find states ``x(t) = (q, dq)`` and joint torques ``u(t)`` on
``[0, T]`` that minimise ``J = ∫ ½ ‖u‖² dt`` (the registered cost
``"effort"``) subject to the single-stance dynamics ``xdot = f(x, u; p)`` and
a chosen set of constraint *blocks* (:data:`CONSTRAINTS`), for a step of
length ``D`` and duration ``T`` (:class:`biped.steps.StepSpec`).

Transcriptions (:data:`METHODS`, :mod:`biped.transcription`), on ``N``
intervals of length ``h = T/N``:

``"multiple_shooting"``
    states at the nodes, one input per interval (zero-order hold); each
    interval is integrated by ``substeps`` steps of RK4 or RK3 (the seed's
    method) and the end must meet the next node (continuity defects).
``"trapezoidal"``
    states and inputs at the nodes, inputs linear in between;
    ``x_{k+1} - x_k = h/2 (f_k + f_{k+1})``.
``"hermite_simpson"``
    states and inputs at the nodes plus states and inputs at the interval
    midpoints (quadratic inputs), separated form: the midpoint state is the
    cubic Hermite interpolant ``x_m = (x_k + x_{k+1})/2 + h/8 (f_k - f_{k+1})``
    and ``x_{k+1} - x_k = h/6 (f_k + 4 f_m + f_{k+1})``.

Collocation writes the dynamics in inverse-dynamics form: the accelerations
``a`` at every node (and midpoint) are unknowns, ``f = (dq, a)``, and
``M(q) a + C(q, dq) = B u`` are constraints, evaluated by the closed-form
model of :mod:`biped.compact`; no inverse of ``M`` is needed.  Every
nonlinear row is one small CasADi Function of one node or one interval,
mapped over the grid; IPOPT's oracle functions (cost, constraints and their
derivatives) run in CasADi's SX virtual machine, simplified by
common-subexpression elimination and cached on disk for the configs with
``fast_solve`` (kelly2017, human), or compiled to C with ``compiled=True``
(:mod:`biped.nlpsolver`).

The NLP's vectors have named layouts (:class:`biped.layout.Layout`):
:attr:`StepProblem.layout` for the decision vector (``X``, ``U``, ``A``,
``Xm``, ``Um``, ``Am``, ``design``) and :attr:`StepProblem.parameters` for the
parameter vector (``walker``, ``step_length``, ``duration``, ``start_state``,
``end_state``), so one compiled :class:`StepProblem` solves many walkers and
steps without being rebuilt.  For co-design a :class:`biped.codesign.Design`
adds decision variables and returns the walker's parameters as an expression
of them.

Constraint blocks (generated from :data:`biped.blocks.REGISTRY`, where new
blocks, costs and variables are registered without editing this module; see
:mod:`biped.blocks` for that extension point):

{blocks}

Examples
--------
>>> problem = StepProblem(preset("kelly2017", nodes=10))
>>> gait = problem.solve()
>>> gait.converged, gait.status, gait.reason  # N = 10: verified, though unstable open-loop
(True, 'Solve_Succeeded', None)
>>> bool(abs(gait.cost_u2 - 2 * gait.cost) < 1e-9)
True
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from . import blocks as _blocks
from . import costs as _costs
from .dynamics import Model
from .gait import Gait
from .guesses import default_guess, guess_from_gait
from .kinematics import leg_swap_matrix
from .layout import Layout
from .nlpsolver import ipopt, solver_options
from .params import PARAM_NAMES, Params
from .problems import CONSTRAINTS, INTEGRATORS, METHODS, PRESETS, StepConfig, initial_posture, preset
from .steps import StepSpec
from .transcription import NLPBuilder, declare, parameter_layout, transcribe

if TYPE_CHECKING:
    from .codesign import Design

__doc__ = __doc__.replace("{blocks}", _blocks.constraint_docs())


def __getattr__(name: str) -> Any:
    """Deprecated aliases: ``Design`` and ``ratio_design`` live in :mod:`biped.codesign`."""
    if name in ("Design", "ratio_design"):
        from . import codesign

        return getattr(codesign, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = [
    "METHODS",
    "INTEGRATORS",
    "CONSTRAINTS",
    "PRESETS",
    "StepConfig",
    "StepProblem",
    "OptimisationError",
    "preset",
    "optimise",
    "initial_posture",
    "compare_methods",
]

_S = leg_swap_matrix()


# ====================================================================== error
class OptimisationError(RuntimeError):
    """IPOPT did not converge.

    Attributes
    ----------
    status : str
        IPOPT's return status.
    iterations : int
    violations : list of (str, float)
        The largest constraint violations at the returned point, by name.
    gait : Gait
        The (unconverged) result, for inspection.
    """

    def __init__(self, status: str, iterations: int, violations: list[tuple[str, float]], gait: Gait) -> None:
        self.status = status
        self.iterations = iterations
        self.violations = violations
        self.gait = gait
        worst = ", ".join(f"{n} ({v:.3g})" for n, v in violations[:5]) or "none"
        super().__init__(
            f"step optimisation ({gait.preset}, {gait.method}, N={gait.nodes}) failed: IPOPT status "
            f"{status!r} after {iterations} iterations; largest violated constraints: {worst}"
        )


# ==================================================================== problem
class StepProblem:
    """One step problem, transcribed and compiled once, solved many times.

    Parameters
    ----------
    config : StepConfig or str
        The configuration or a preset name.
    params : Params, optional
        The nominal walker (:meth:`Params.default`); ``solve(params=...)``
        or ``solve(ratio=...)`` change it without rebuilding.
    design : biped.codesign.Design, optional
        Extra decision variables that define the walker (co-design).  Then
        the walker is no longer an NLP parameter and ``params``/``ratio`` at
        solve time are rejected.
    solver_options : dict, optional
        Extra ``nlpsol`` options (``{"ipopt.print_level": 5}`` ...).
    compiled : bool
        Compile IPOPT's oracle functions to C (cached on disk; the first
        build of an NLP takes tens of seconds).  The default ``False``
        expands them to CasADi's SX virtual machine (simplified when the
        config has ``fast_solve``).
    expand : bool
        Deprecated, no effect (the NLP is compiled or expanded anyway).

    Attributes
    ----------
    config : StepConfig
    model : Model
        The nominal model (passive joint and actuation of the problem).
    layout : biped.layout.Layout
        Named blocks of the decision vector ``w``.
    parameters : biped.layout.Layout
        Named blocks of the NLP parameter vector ``P``.
    n_w, n_g : int
        Numbers of decision variables and constraints.
    constraint_names : list of str
        One name per constraint row, e.g. ``"periodic[dq3]"``.
    build_time_s : float
        Wall time of the transcription and ``nlpsol`` construction [s].
    signature : str
        What makes two problems the same NLP (method, N, integrator and
        sub-steps, blocks, costs, variables, actuated joints, design variable
        names); stored in ``gait.stats["signature"]`` and compared by
        :meth:`can_warm_start`.
    """

    def __init__(
        self,
        config: StepConfig | str,
        params: Params | None = None,
        design: Design | None = None,
        *,
        solver_options: dict[str, Any] | None = None,
        compiled: bool = False,
        expand: bool = False,
    ) -> None:
        t0 = time.perf_counter()
        self.config = preset(config) if isinstance(config, str) else config
        if not isinstance(self.config, StepConfig):
            raise ValueError(f"config must be a StepConfig or a preset name, got {config!r}")
        self.params = self.config.walker_params() if params is None else params
        self.design = design
        self.model = Model(self.params, passive=self.config.passive)
        self.compiled = bool(compiled)
        self._options = dict(solver_options or {})
        self.signature = self._signature()
        self._build()
        self._solvers: dict[bool, Any] = {}
        self._solver(False)
        self.build_time_s = time.perf_counter() - t0

    def _signature(self, design: bool = True) -> str:
        cfg = self.config
        parts = [
            "layout=3",  # row order of this module's version: duals of older gaits do not fit
            f"method={cfg.method}",
            f"N={cfg.nodes}",
            f"integrator={cfg.integrator}x{cfg.substeps}" if cfg.method == "multiple_shooting" else "",
            "constraints=" + ",".join(sorted(cfg.constraints)),  # rows follow the registry's order
            "costs=" + ",".join(cfg.costs) if cfg.costs != ("effort",) else "",
            "variables=" + ",".join(cfg.variables) if cfg.variables else "",
            "actuated=" + ",".join(str(i) for i in self.model.actuated),
            "design=" + ("" if self.design is None or not design else ",".join(self.design.names)),
            _costs.signature_part(cfg),
        ]
        return ";".join(part for part in parts if part)

    @property
    def fixed_signature(self) -> str:
        """The signature of the same problem with the walker as a parameter (no design variables)."""
        return self._signature(design=False)

    # ---------------------------------------------------------------- build
    def _build(self) -> None:
        import casadi as ca

        cfg = self.config
        builder = NLPBuilder(parameter_layout(len(PARAM_NAMES)))
        declare(builder, cfg, self.model.actuated)
        if self.design is not None:
            builder.w.add("design", self.design.size)
            builder.bound("design", self.design.lower, self.design.upper)
        builder.symbols()
        if self.design is None:
            p = builder.PV.walker
        else:  # the design's map, built in SX, called on the decision variables
            d = ca.SX.sym("d", self.design.size)
            p = ca.Function("design_p", [d], [self.design.param_vector(d)])(builder.W.design)
        transcribe(builder, cfg, self.model.actuated, p)
        g = ca.vertcat(*[r.expr for r in builder.rows]) if builder.rows else ca.MX(0, 1)
        self._nlp = {"x": builder.w_sym, "p": builder.P_sym, "f": builder.cost, "g": g}
        self.layout: Layout = builder.w
        self.parameters: Layout = builder.P
        self._lbg = np.concatenate([r.lower for r in builder.rows]) if builder.rows else np.zeros(0)
        self._ubg = np.concatenate([r.upper for r in builder.rows]) if builder.rows else np.zeros(0)
        self.constraint_names = [lab for r in builder.rows for lab in r.labels]
        self._defect_rows = np.flatnonzero(np.concatenate([[r.defect] * len(r.labels) for r in builder.rows]))
        self.n_w, self.n_g = builder.w.size, len(self.constraint_names)
        self._lbx, self._ubx = builder.variable_bounds()
        # reporting functions of (w, P)
        self._g_fn = ca.Function("g", [builder.w_sym, builder.P_sym], [g])
        self._p_fn = ca.Function("p_of_w", [builder.w_sym, builder.P_sym], [p])

    def _solver(self, warm: bool) -> Any:
        if warm not in self._solvers:
            name = f"step_{'warm' if warm else 'cold'}"
            self._solvers[warm] = ipopt(name, self._nlp, solver_options(self.config, warm, self._options),
                                        compiled=self.compiled, simplify=self.config.fast_solve)
        return self._solvers[warm]

    # ----------------------------------------------------------- numbers
    def _walker(self, params: Params | None, ratio: float | None, design_initial: Any) -> np.ndarray:
        if self.design is not None:
            if params is not None or ratio is not None:
                raise ValueError("this problem has design variables: the walker is decided by the optimiser, "
                                 "pass design_initial= instead of params= or ratio=")
            return self.design.vector(self.design.initial if design_initial is None else design_initial)
        if params is not None and ratio is not None:
            raise ValueError("pass either params= or ratio=, not both")
        if ratio is not None:
            return self.params.with_ratio(ratio, mass_rule=self.config.mass_rule,
                                          inertia_rule=self.config.inertia_rule).vector()
        return (self.params if params is None else params).vector()

    def parameter_vector(
        self,
        *,
        params: Params | None = None,
        ratio: float | None = None,
        step: StepSpec | None = None,
        design_initial: Sequence[float] | None = None,
    ) -> np.ndarray:
        """The NLP parameter vector (layout :attr:`parameters`).

        Raises
        ------
        ValueError
            For an unreachable step or a bad ratio.
        """
        pv = self._walker(params, ratio, design_initial)
        walker = Params.from_vector(pv)
        step = self.config.step if step is None else step
        step.check_reach(walker.leg_length)
        q0 = initial_posture(walker, step.step_length, self.config.knee_bend)
        P = self.parameters.zeros()
        for name, value in (("walker", pv), ("step_length", step.step_length), ("duration", step.duration),
                            ("start_state", np.concatenate([q0, np.zeros(5)])),
                            ("end_state", np.concatenate([_S @ q0, np.zeros(5)]))):
            self.parameters.fill(P, name, value)
        return P

    def initial_guess(self, P: np.ndarray, design_initial: Sequence[float] | None = None) -> np.ndarray:
        """The default cold start (:func:`biped.guesses.default_guess`) for parameters ``P``."""
        return self._complete_guess(default_guess(self, P, design_initial), P)

    def _complete_guess(self, w: np.ndarray, P: np.ndarray) -> np.ndarray:
        """The registered ``"guess"`` entries fill the blocks their variables declared."""
        for name in self.config.selected("guess"):
            _blocks.REGISTRY.get("guess", name).build(self, w, P)
        return w

    # ---------------------------------------------------------------- solve
    def can_warm_start(self, gait: Gait | None) -> bool:
        """Whether ``gait`` comes from this very NLP, so that its primal and dual values can be reused.

        True when its ``stats["signature"]`` equals :attr:`signature` and its
        vectors have this problem's sizes (another passive joint gives as
        many rows that mean other things: the signature tells them apart).
        """
        return (gait is not None and gait.w is not None and gait.lam_g is not None
                and gait.stats.get("signature") == self.signature
                and len(gait.w) == self.n_w and len(gait.lam_g) == self.n_g)

    def solve(
        self,
        *,
        params: Params | None = None,
        ratio: float | None = None,
        step: StepSpec | None = None,
        warm_start: Gait | None = None,
        design_initial: Sequence[float] | None = None,
        check: bool = True,
    ) -> Gait:
        """Solve the NLP.

        Parameters
        ----------
        params : Params, optional
            Walker for this solve (default: the problem's ``params``).
        ratio : float, optional
            Tibia/femur ratio: the walker is ``params.with_ratio(ratio)``
            with the config's mass and inertia rules.
        step : StepSpec, optional
            Step for this solve (default: the config's).
        warm_start : Gait, optional
            A previous solution.  If :meth:`can_warm_start` accepts it, its
            primal and dual values are reused with IPOPT's warm-start
            options; otherwise its states (and its torques, if the actuated
            joints are the same) are interpolated onto this grid as a primal
            initial guess.
        design_initial : sequence of float, optional
            Initial design values (co-design; default ``design.initial``).
        check : bool
            Raise :class:`OptimisationError` when IPOPT fails (default);
            with ``False`` the unconverged :class:`Gait` is returned.

        Returns
        -------
        Gait

        Raises
        ------
        ValueError
            For bad inputs (unreachable step, bad ratio...).
        OptimisationError
            If IPOPT does not succeed and ``check`` is true.
        """
        for name, value, kind in (("params", params, Params), ("step", step, StepSpec), ("warm_start", warm_start, Gait)):
            if value is not None and not isinstance(value, kind):
                raise TypeError(f"{name} must be a {kind.__name__} or None, got {type(value).__name__} {value!r}")
        P = self.parameter_vector(params=params, ratio=ratio, step=step, design_initial=design_initial)
        args: dict[str, Any] = {"p": P, "lbx": self._lbx, "ubx": self._ubx, "lbg": self._lbg, "ubg": self._ubg}
        warm = self.can_warm_start(warm_start)
        if warm:
            args.update(x0=warm_start.w, lam_x0=warm_start.lam_x, lam_g0=warm_start.lam_g)
        elif warm_start is None:
            args["x0"] = self.initial_guess(P, design_initial)
        else:
            args["x0"] = self._complete_guess(guess_from_gait(self, warm_start, P), P)
        solver = self._solver(warm)
        t0 = time.perf_counter()
        sol = solver(**args)
        wall = time.perf_counter() - t0
        gait = self._gait(sol, P, solver.stats(), wall, warm)
        from .verification import verify  # success = converged AND verified (GUIDE; issue 9)

        gait = replace(gait, verdict=verify(gait))
        if check and not gait.converged:
            raise OptimisationError(gait.status, gait.iterations, self.violations(gait.w, P), gait)
        return gait

    def violations(self, w: np.ndarray, P: np.ndarray, count: int = 10) -> list[tuple[str, float]]:
        """The largest constraint violations at ``w``, by constraint name, largest first.

        Parameters
        ----------
        w : ndarray, shape (n_w,)
        P : ndarray
            From :meth:`parameter_vector`.
        count : int
            How many to return (only rows violated by more than 1e-6).
        """
        w = np.asarray(w, dtype=float).ravel()
        g = np.asarray(self._g_fn(w, P)).ravel()
        viol = np.maximum(self._lbg - g, g - self._ubg)
        order = np.argsort(-viol)[:count]
        out = [(self.constraint_names[i], float(viol[i])) for i in order if viol[i] > 1e-6]
        bx = np.maximum(self._lbx - w, w - self._ubx)
        if np.max(bx, initial=0.0) > 1e-6:
            out.append(("variable bounds", float(np.max(bx))))
        return sorted(out, key=lambda item: -item[1])[:count]

    def _gait(self, sol: dict[str, Any], P: np.ndarray, stats: dict[str, Any], wall: float, warm: bool) -> Gait:
        lay, par = self.layout, self.parameters
        w, g = np.asarray(sol["x"]).ravel(), np.asarray(sol["g"]).ravel()
        viol = np.maximum(self._lbg - g, g - self._ubg)
        bx = np.maximum(self._lbx - w, w - self._ubx)
        cost = float(sol["f"])
        # a registered "variables" entry may have made these decision variables
        T, D = (float((lay.extract(w, n) if n in lay else par.extract(P, n))[0]) for n in ("duration", "step_length"))
        energetics = _costs.nlp_costs(self, w, P)
        return _make_gait(
            self,
            t=np.linspace(0.0, T, self.config.nodes + 1), x=lay.extract(w, "X"), u=lay.extract(w, "U"),
            u_mid=lay.extract(w, "Um") if "Um" in lay else None,
            p=np.asarray(self._p_fn(w, P), dtype=float).ravel(), cost=cost, stats=stats, wall=wall,
            max_defect=float(np.max(np.abs(g[self._defect_rows]), initial=0.0)),
            max_violation=float(max(np.max(viol, initial=0.0), np.max(bx, initial=0.0), 0.0)),
            step_length=D, duration=T,
            design={} if self.design is None else dict(zip(self.design.names,
                                                           map(float, np.atleast_1d(lay.extract(w, "design"))))),
            cost_u2=2.0 * energetics["costs"]["torque_squared"],
            extra={"warm_start": warm, "n_w": self.n_w, "n_g": self.n_g, "signature": self.signature,
                   "cost_name": self.config.cost, **energetics},
            w=w, lam_x=np.asarray(sol["lam_x"]).ravel(), lam_g=np.asarray(sol["lam_g"]).ravel(),
        )


def _make_gait(problem: StepProblem, *, cost: float, stats: dict[str, Any], wall: float,
               extra: dict[str, Any], cost_u2: float | None = None, **fields: Any) -> Gait:
    """The one place a :class:`Gait` is built from a solve (IPOPT's outcome and the problem's labels)."""
    return Gait(
        method=problem.config.method,
        passive=problem.model.passive,
        actuated=problem.model.actuated,
        cost=cost,
        cost_u2=2.0 * cost if cost_u2 is None else cost_u2,
        converged=bool(stats.get("success", False)),
        status=str(stats.get("return_status", "unknown")),
        iterations=int(stats.get("iter_count", -1)),
        solve_time_s=float(wall),
        preset=problem.config.name,
        constraints=problem.config.constraints,
        stats={**extra, "t_wall_total": float(stats.get("t_wall_total", wall)),
               "t_wall_eval": _eval_time(stats),
               # CPU times, when the solver records them (solver_options={"record_time": True})
               **({"t_proc_total": float(stats["t_proc_total"]), "t_proc_eval": _eval_time(stats, "t_proc_nlp_")}
                  if "t_proc_total" in stats else {})},
        **fields,
    )


def _eval_time(stats: dict[str, Any], prefix: str = "t_wall_nlp_") -> float:
    """Time IPOPT spent in the oracle functions (cost, constraints, derivatives) [s], wall or CPU by ``prefix``."""
    return float(sum(v for k, v in stats.items() if k.startswith(prefix)))


def optimise(
    config: StepConfig | str = "kelly2017",
    *,
    params: Params | None = None,
    ratio: float | None = None,
    design: Design | None = None,
    warm_start: Gait | None = None,
    check: bool = True,
    **changes: Any,
) -> Gait:
    """Build a :class:`StepProblem` and solve it once.

    Parameters
    ----------
    config : StepConfig or str
        Configuration or preset name.
    params, ratio : optional
        The walker (see :meth:`StepProblem.solve`).
    design : Design, optional
        Co-design variables.
    warm_start : Gait, optional
    check : bool
        Raise on failure.
    **changes
        Fields of :class:`StepConfig` to change (``method``, ``nodes``, ``step``...).

    Returns
    -------
    Gait
    """
    cfg = preset(config) if isinstance(config, str) else config
    if changes:
        cfg = cfg.with_(**changes)
    problem = StepProblem(cfg, params=params, design=design)
    return problem.solve(ratio=ratio, warm_start=warm_start, check=check)


def compare_methods(
    config: StepConfig | str,
    cases: Sequence[tuple[str, int]],
    *,
    warm_ratio: float | None = 1.05,
) -> list[dict[str, Any]]:
    """Solve one problem by several transcriptions and node counts; one row per case.

    For each ``(method, nodes)`` the problem is built, solved from the default
    cold start, re-simulated open-loop (:func:`biped.gait.resimulate`) and, if
    ``warm_ratio`` is given, solved again for the walker with that
    tibia/femur ratio starting from the cold solution (the situation of a
    slider or a sweep over ratios).

    Parameters
    ----------
    config : StepConfig or str
    cases : sequence of (str, int)
        Method and number of intervals.
    warm_ratio : float or None

    Returns
    -------
    list of dict
        Keys ``method, nodes, build_s, status, cost, cost_u2, iterations,
        wall_s, max_defect, resim_error`` (open-loop end-state error of the
        adaptive re-simulation), the verdict's ``verified, reason,
        open_loop_stable, interval_rate_error`` [rad/s] and
        ``feedback_fraction`` (:func:`biped.verification.verify`) and, with a
        warm start, ``warm_iterations, warm_wall_s, warm_status``.
    """
    from .gait import resimulate

    cfg = preset(config) if isinstance(config, str) else config
    rows: list[dict[str, Any]] = []
    for method, nodes in cases:
        problem = StepProblem(cfg.with_(method=method, nodes=nodes))
        gait = problem.solve(check=False)
        _, err = resimulate(gait)
        verdict = gait.verdict
        row: dict[str, Any] = {
            "method": method, "nodes": nodes, "build_s": problem.build_time_s, "status": gait.status,
            "cost": gait.cost, "cost_u2": gait.cost_u2, "iterations": gait.iterations,
            "wall_s": gait.solve_time_s, "max_defect": gait.max_defect, "resim_error": err,
            "verified": gait.success, "reason": gait.reason, "open_loop_stable": verdict.open_loop_stable,
            "interval_rate_error": verdict.interval_rate_error, "feedback_fraction": verdict.feedback_fraction,
        }
        if warm_ratio is not None:
            warm = problem.solve(ratio=warm_ratio, warm_start=gait, check=False)
            row.update(warm_iterations=warm.iterations, warm_wall_s=warm.solve_time_s, warm_status=warm.status)
        rows.append(row)
    return rows
