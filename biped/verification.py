"""Is an optimised step a result?  Convergence, defects, mesh accuracy and a tracked replay.

IPOPT reporting convergence means the NLP's equations hold at its solution;
it does not mean the solution is a motion of the walker.  The NLP's
dynamics are a transcription on ``N`` intervals, and on a coarse mesh its
"solution" can be far from anything the real dynamics do with those torques.
:func:`verify` checks, in this order, and returns a :class:`Verdict`:

1. **convergence**: IPOPT's own success flag (``gait.converged``);
2. **defects**: the largest dynamics residual of the transcription at the
   solution (``gait.max_defect``) is within ``tolerances["defect"]``;
3. **mesh accuracy** (reason ``"inaccurate_mesh"``): the dynamics integrated
   over each interval from its optimised start node with the gait's inputs,
   *interpolated as the transcription assumed*
   (:meth:`biped.gait.Gait.interval_control`: a zero-order hold for multiple
   shooting, linear for trapezoidal, quadratic for Hermite–Simpson), end
   within ``tolerances["angle"] / N_LOCAL`` [rad] and ``tolerances["rate"] /
   N_LOCAL`` [rad/s] of the next node (:func:`interval_error`);
4. **whole-step consistency** (reason ``"not_trackable"``): the step replayed
   from ``x(0)`` under a small time-varying LQR tracking feedback
   ``u = u_ff(t) + K(t) (x_ref(t) - x(t))`` (:func:`tracking_replay`) stays
   within ``tolerances["angle"]`` and ``tolerances["rate"]`` of the nodes,
   and the feedback it needs is at most ``tolerances["feedback"]`` of the
   feedforward (RMS over the step and the joints): the planned torques alone
   nearly produce the planned motion.

The open-loop replay of the whole step (no feedback) is reported too, as
``Verdict.open_loop_stable`` and ``resim_error``, but it is not a test of the
solution: a walker whose step is open-loop unstable (kelly2017 amplifies a
state error about 6700-fold over one step, ``Verdict.open_loop_growth``)
turns any numerical error, even the 5e-4 rad/s per interval of an accurate
Hermite–Simpson mesh, into a fall.  Trajectory optimisers of unstable
systems are verified the same way: per-interval accuracy plus stabilised
replay (Tedrake, *Underactuated Robotics*, ch. "Trajectory optimization" and
"Linear quadratic regulators": time-varying LQR along the nominal).

Everything is cheap, so every solve (every sweep point) is verified:
classical RK4, compiled to C once (:func:`biped.cache.compiled`), on a fine
grid of at least ``ceil(h / H_VERIFY)`` steps per interval aligned with the
nodes (the kinks of a zero-order hold fall on step boundaries), with each
stage's input evaluated exactly (the quadratic Hermite–Simpson input is not
linearised).  The open-loop RK4 matches the adaptive reference
:func:`biped.gait.resimulate` (DOP853, tolerances 1e-10) to 5e-5 rad/s for
kelly2017; all checks together take about 3.8 ms of CPU for
Hermite–Simpson with N = 25 on the 2-core test machine (7.2 ms before the
linearisation for the feedback gains became one compiled function of the
compact model, measured side by side at load 6; ``bench/verify.py``).

Examples
--------
>>> from biped.optimisation import StepProblem, preset
>>> gait = StepProblem(preset("kelly2017", nodes=10)).solve()
>>> gait.converged, gait.success, gait.reason, gait.verdict.open_loop_stable
(True, True, None, False)
>>> bool(gait.verdict.feedback_fraction < 1e-3)  # accurate per interval, unstable open loop
True
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "Verdict", "Tracking", "TOLERANCES", "REASONS", "H_VERIFY", "N_LOCAL", "tolerances", "verify",
    "resimulation_error", "interval_error", "tracking_replay", "tvlqr_gains",
]

#: Why a gait is not a verified result (``Verdict.reason``; ``None`` when it
#: is).  ``"not_verified"`` is :attr:`biped.gait.Gait.reason` of a gait that
#: has no verdict at all.
REASONS: tuple[str, ...] = ("not_converged", "defect", "inaccurate_mesh", "not_trackable", "not_verified")

#: Largest integration step of the verifying re-simulation [s].
H_VERIFY = 0.005

#: The re-simulation restarted at every node must end each interval within the
#: angle and rate tolerances divided by this factor: one interval may use a
#: tenth of what the whole step is allowed.  This is where the mesh resolves
#: the walker's dynamics: kelly2017 HS-6 (0.0076 rad/s per interval) passes,
#: HS-4 (0.068) does not, nor a walker with a 10:1 tibia/femur ratio on 25
#: intervals (0.02 rad/s, whose 7 cm femur moves faster than the mesh).
N_LOCAL = 10.0

#: Tolerances of :func:`verify`, per transcription.  ``angle`` [rad] and
#: ``rate`` [rad/s]: the largest deviation of the tracked replay from the
#: optimised states at any node (and, divided by :data:`N_LOCAL`, of each
#: interval restarted at its node); ``feedback``: the largest RMS tracking
#: torque as a fraction of the RMS feedforward torque; ``defect``: the largest
#: transcription residual per interval, for at most 100 intervals (for more
#: intervals it shrinks as ``1/N``, see :func:`tolerances`).
#:
#: Why these numbers.  The step is judged by what the walker does with its
#: torques, so the tolerances are the same for every method and every ``N``:
#: the method and the mesh decide whether they are met, not how strict they
#: are.  The scale is the walker's own sensitivity: played open-loop, the
#: torques of an accurate kelly2017 gait (Hermite–Simpson, N = 50) end
#: 1-5 rad/s away from the planned state when one leg parameter (a mass, a
#: length, an inertia) is 1 % off, so 0.1 rad/s is below what a 0.1 % model
#: error does, 2 % of the step's largest rate (5.5 rad/s), and 0.02 rad
#: (1.1 degrees) moves the swing foot by about 1.5 cm at heel strike.  A defect
#: of ``1e-4`` per interval is IPOPT's own acceptance level
#: (``constr_viol_tol``); summed over ``N`` intervals it must stay a tenth of
#: the rate tolerance, hence the ``1/N`` above 100 intervals.
#:
#: The feedback fraction 0.01 is the torque error the mesh tolerance lets
#: through, and the model's own accuracy: scaling every torque of kelly2017
#: HS-25 by 1 + e puts 1.36 e rad/s at the end of an interval, so e = 1 % is
#: about the per-interval rate tolerance 0.01 rad/s; and a 1 % error in the
#: walker's parameters changes the torques a step needs by the same order.  The
#: feedback the tracked replay needs is 1.1-1.2 e (e = 0.5 %: 0.57 %, verified;
#: 1 %: 1.13 %, rejected; 3 %: 3.3 %, and a tracked error of 0.16 rad/s), while
#: correct gaits need 7.5e-6 (HS-25), 3.6e-4 (HS-10, whose open-loop replay
#: ends 0.59 rad/s away) and 0.35 % (HS-6, the coarsest Hermite–Simpson mesh
#: that passes).  The gains are Bryson's rule with the same numbers (see
#: :func:`tracking_replay`).
#:
#: What they mean for kelly2017 (measured, ``bench/verify.py``): the open-loop
#: deviation, the largest per-interval rate error (tolerance 0.01 rad/s), the
#: feedback fraction (tolerance 0.01) and the verdict.  Every verified gait's
#: tracked replay is within 0.013 rad/s; the open loop is informative only.
#:
#: ===================  ===  ================  ==========  ========  ====================
#: method               N    open loop         interval    feedback  verdict
#:                           [rad, rad/s]      [rad/s]
#: ===================  ===  ================  ==========  ========  ====================
#: hermite_simpson      4    1.1, 4.9          0.068       0.024     inaccurate_mesh
#: hermite_simpson      6    0.40, 3.0         0.0076      0.0035    verified, unstable
#: hermite_simpson      10   0.067, 0.59       4.9e-4      3.6e-4    verified, unstable
#: hermite_simpson      25   0.0019, 0.017     5.2e-6      7.5e-6    verified, stable
#: hermite_simpson      50   1.2e-4, 1.1e-3    1.8e-7      4.3e-7    verified, stable
#: trapezoidal          10   0.26, 2.2         0.034       0.013     inaccurate_mesh
#: trapezoidal          15   0.25, 2.2         0.013       0.0050    inaccurate_mesh
#: trapezoidal          25   0.15, 1.3         0.0036      0.0017    verified, unstable
#: trapezoidal          50   0.051, 0.46       5.6e-4      4.2e-4    verified, unstable
#: multiple_shooting    10   0.038, 0.34       0.0017      3.1e-4    verified, unstable
#: multiple_shooting    25   0.0018, 0.016     1.6e-5      9.2e-6    verified, stable
#: ===================  ===  ================  ==========  ========  ====================
#:
#: The step's cost still moves with the mesh (trapezoidal N = 25 costs 0.5 %
#: more than Hermite–Simpson N = 50): the verdict says the gait is a motion
#: of the walker with its torques, not that the mesh has converged the cost.
TOLERANCES: dict[str, dict[str, float]] = {
    method: {"angle": 0.02, "rate": 0.1, "defect": 1e-4, "feedback": 0.01}
    for method in ("multiple_shooting", "trapezoidal", "hermite_simpson")
}

# Above this many intervals the per-interval defect tolerance shrinks as 1/N.
_DEFECT_NODES = 100


def tolerances(method: str, nodes: int) -> dict[str, float]:
    """The tolerances :func:`verify` applies to a gait of ``method`` on ``nodes`` intervals.

    Parameters
    ----------
    method : str
        A key of :data:`TOLERANCES`.
    nodes : int
        Number of intervals ``N``.

    Returns
    -------
    dict
        ``{"angle": rad, "rate": rad/s, "defect": ..., "feedback": fraction}``.

    Examples
    --------
    >>> tolerances("hermite_simpson", 25)
    {'angle': 0.02, 'rate': 0.1, 'defect': 0.0001, 'feedback': 0.01}
    >>> tolerances("trapezoidal", 200)["defect"]
    5e-05
    """
    if method not in TOLERANCES:
        raise ValueError(f"method must be one of {tuple(TOLERANCES)}, got {method!r}")
    tol = dict(TOLERANCES[method])
    tol["defect"] = tol["defect"] * min(1.0, _DEFECT_NODES / max(int(nodes), 1))
    return tol


@dataclass(frozen=True)
class Verdict:
    """Whether an optimised step is a verified result, and if not, why.

    Attributes
    ----------
    success : bool
        Converged, defects within tolerance, every interval accurate and the
        tracked replay within tolerance with a small feedback.
    reason : str or None
        ``None`` on success, else the first failed check of :data:`REASONS`:
        ``"not_converged"``, ``"defect"``, ``"inaccurate_mesh"`` or
        ``"not_trackable"``.
    converged : bool
        IPOPT's success flag.
    resim_error : float
        Largest deviation of the open-loop re-simulation from the optimised
        states at any node, max-norm over the 10 entries [rad or rad/s]
        (``inf`` if the re-simulation diverged).  Informative only: see
        :attr:`open_loop_stable`.
    max_defect : float
        Largest transcription defect at the solution.
    tolerances : dict of str -> float
        Those of :func:`tolerances` (``angle``, ``rate``, ``defect``, ``feedback``).
    resim_angle_error, resim_rate_error : float
        The angle [rad] and rate [rad/s] parts of ``resim_error``.
    message : str
        One line saying what was checked and what failed.
    time_s : float
        Wall time of the verification [s].
    open_loop_stable : bool
        The open-loop replay stays within the angle and rate tolerances.
        ``False`` is not a failure: the walker amplifies any error.
    interval_angle_error, interval_rate_error : float
        :func:`interval_error` [rad, rad/s]: the mesh's own error.
    tracked_angle_error, tracked_rate_error : float
        Largest node deviation of the replay under tracking feedback [rad, rad/s].
    feedback_fraction : float
        RMS tracking torque over RMS feedforward torque.
    open_loop_growth, closed_loop_growth : float
        Spectral norms of the linearised step map without and with the
        feedback (how much a state error can grow over the step).
    """

    success: bool
    reason: str | None
    converged: bool
    resim_error: float
    max_defect: float
    tolerances: dict[str, float] = field(default_factory=dict)
    resim_angle_error: float = math.nan
    resim_rate_error: float = math.nan
    message: str = ""
    time_s: float = 0.0
    open_loop_stable: bool = False
    interval_angle_error: float = math.nan
    interval_rate_error: float = math.nan
    tracked_angle_error: float = math.nan
    tracked_rate_error: float = math.nan
    feedback_fraction: float = math.nan
    open_loop_growth: float = math.nan
    closed_loop_growth: float = math.nan

    _NUMBERS = ("resim_error", "resim_angle_error", "resim_rate_error", "max_defect", "interval_angle_error",
                "interval_rate_error", "tracked_angle_error", "tracked_rate_error", "feedback_fraction",
                "open_loop_growth", "closed_loop_growth")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (non-finite numbers as ``None``)."""
        out: dict[str, Any] = {"success": bool(self.success), "reason": self.reason,
                               "converged": bool(self.converged), "open_loop_stable": bool(self.open_loop_stable)}
        for name in self._NUMBERS:
            v = float(getattr(self, name))
            out[name] = v if math.isfinite(v) else None
        out.update(tolerances=dict(self.tolerances), message=self.message, time_s=float(self.time_s))
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Verdict":
        """Inverse of :meth:`to_dict` (``None`` numbers read back as ``inf``).

        Verdicts saved before the tracked replay existed read back with the
        new numbers ``nan`` and their reason as saved (then possibly
        ``"open_loop_unstable"``); :meth:`biped.gait.Gait.verified` recomputes.
        """
        def num(v: Any) -> float:
            return math.inf if v is None else float(v)

        numbers = {name: num(d[name]) for name in cls._NUMBERS if name in d}
        return cls(
            success=bool(d["success"]), reason=d.get("reason"), converged=bool(d["converged"]),
            tolerances={k: float(v) for k, v in dict(d.get("tolerances", {})).items()},
            message=str(d.get("message", "")), time_s=float(d.get("time_s", 0.0)),
            open_loop_stable=bool(d.get("open_loop_stable", d.get("success", False))),
            **{"resim_error": math.inf, "max_defect": math.inf, **numbers},
        )


@dataclass(frozen=True)
class Tracking:
    """The replay of a step under time-varying LQR tracking feedback (:func:`tracking_replay`).

    ``S = N * m`` integration steps of the fine grid (``m`` per interval).

    Attributes
    ----------
    angle_error, rate_error : float
        Largest deviation from the optimised nodes [rad, rad/s].
    feedback_fraction : float
        ``rms(u_fb) / rms(u_ff)`` over the steps and joints.
    u_fb : ndarray, shape (S, n_u)
        Feedback torque held over each integration step [N m].
    K : ndarray, shape (S, n_u, 10)
        The gains.
    A : ndarray, shape (S, 10, 10)
    B : ndarray, shape (S, 10, n_u)
        The RK4 step linearised along the reference (``B``: one input
        increment held over the step).
    open_loop_growth, closed_loop_growth : float
        ``||prod A||_2`` and ``||prod (A - B K)||_2`` over the step.
    """

    angle_error: float
    rate_error: float
    feedback_fraction: float
    u_fb: np.ndarray
    K: np.ndarray
    A: np.ndarray
    B: np.ndarray
    open_loop_growth: float
    closed_loop_growth: float


def _rk4(f: Any, x: Any, u0: Any, um: Any, u1: Any, p: Any, h: Any) -> Any:
    k1 = f(x, u0, p)
    k2 = f(x + h / 2 * k1, um, p)
    k3 = f(x + h / 2 * k2, um, p)
    k4 = f(x + h * k3, u1, p)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def _symbols(actuated: tuple[int, ...]) -> tuple[Any, ...]:
    import casadi as ca

    from .dynamics import Model
    from .params import PARAM_NAMES

    passive = [i for i in range(5) if i not in actuated]
    f = Model(passive=passive[0] if passive else None).casadi_dynamics()
    n_u = len(actuated)
    x = ca.SX.sym("x", 10)
    u0, um, u1 = (ca.SX.sym(n, n_u) for n in ("u0", "um", "u1"))
    return f, x, u0, um, u1, ca.SX.sym("p", len(PARAM_NAMES)), ca.SX.sym("h")


@functools.lru_cache(maxsize=None)
def _rk4_step(actuated: tuple[int, ...]) -> Any:
    """Compiled RK4 step ``(x, u0, um, u1, p, h) -> xf`` with the inputs at the stage times given exactly."""
    import casadi as ca

    from .cache import compiled

    f, x, u0, um, u1, p, h = _symbols(actuated)
    name = f"biped_verify_rk4_u{''.join(map(str, actuated))}"
    step = ca.Function(name, [x, u0, um, u1, p, h], [_rk4(f, x, u0, um, u1, p, h)],
                       ["x", "u0", "um", "u1", "p", "h"], ["xf"])
    return compiled(step, name)


@functools.lru_cache(maxsize=None)
def _tracking_step(actuated: tuple[int, ...]) -> Any:
    """Compiled RK4 step under feedback ``(x, u0, um, u1, K, xr, p, h) -> (xf, u_fb)``, u_fb = K (xr - x) held."""
    import casadi as ca

    from .cache import compiled

    f, x, u0, um, u1, p, h = _symbols(actuated)
    K = ca.SX.sym("K", len(actuated), 10)
    xr = ca.SX.sym("xr", 10)
    u_fb = K @ (xr - x)
    xf = _rk4(f, x, u0 + u_fb, um + u_fb, u1 + u_fb, p, h)
    name = f"biped_verify_track_u{''.join(map(str, actuated))}"
    step = ca.Function(name, [x, u0, um, u1, K, xr, p, h], [xf, u_fb],
                       ["x", "u0", "um", "u1", "K", "xr", "p", "h"], ["xf", "u_fb"])
    return compiled(step, name)


def _dynamics_jacobian(actuated: tuple[int, ...]) -> Any:
    """SX Function ``(x, u, p) -> (xdot, J)``, ``J`` = d qdd / d(x, u) (5 x (10 + n_u)), on the compact model.

    Only the feedback gains are designed on this linearisation (the replays
    that decide the verdict integrate the sympy model), so it may use the
    smallest expressions: the closed form of :mod:`biped.compact` (tested
    against the sympy model to 1e-10) and the implicit-function form of the
    derivative, ``M dqdd = B du - d(M a + C)/dx|_{a = qdd} dx``, one 5x5
    solve instead of the derivative of a symbolic solve (2,400 instructions
    instead of 12,400).  The upper half of the state Jacobian,
    ``d qdot / dx = [0 I 0]``, is not computed.
    """
    import casadi as ca

    from .compact import compact_functions
    from .params import PARAM_NAMES

    fns = compact_functions(PARAM_NAMES)
    x, u, p, a = ca.SX.sym("x", 10), ca.SX.sym("u", len(actuated)), ca.SX.sym("p", len(PARAM_NAMES)), ca.SX.sym("a", 5)
    q, dq = x[:5], x[5:]
    B = ca.DM(np.eye(5)[:, list(actuated)])
    M = fns.mass_matrix(q, p)
    qdd = ca.solve(M, B @ u - fns.bias(q, dq, p))
    d_res = ca.substitute(ca.jacobian(fns.inverse_dynamics(q, dq, a, p), x), a, qdd)
    return ca.Function("dynamics_jacobian", [x, u, p], [ca.vertcat(dq, qdd), ca.solve(M, ca.horzcat(-d_res, B))])


@functools.lru_cache(maxsize=None)
def _rk4_linearised(actuated: tuple[int, ...]) -> Any:
    """Compiled ``(x, u0, um, u1, p, h) -> (A, B)``: the RK4 step linearised at ``x`` and its inputs.

    The chain rule through the four stages (:func:`_dynamics_jacobian`),
    with one input increment held over the step (the feedback is a
    zero-order hold on the fine grid); 14,000 instructions, a 2-second
    ``gcc -O2``.
    """
    import casadi as ca

    from .cache import compiled
    from .params import PARAM_NAMES

    jac, n_u = _dynamics_jacobian(actuated), len(actuated)
    x, h, p = ca.SX.sym("x", 10), ca.SX.sym("h"), ca.SX.sym("p", len(PARAM_NAMES))
    u0, um, u1 = (ca.SX.sym(n, n_u) for n in ("u0", "um", "u1"))
    E = ca.DM(np.eye(10 + n_u)[:10])
    k, dk, total = ca.SX.zeros(10), ca.SX.zeros(10, 10 + n_u), ca.SX.zeros(10, 10 + n_u)
    for weight, frac, u in ((1.0, 0.0, u0), (2.0, 0.5, um), (2.0, 0.5, um), (1.0, 1.0, u1)):
        ds = E + frac * h * dk  # d stage / d(x, u)
        k, J = jac(x + frac * h * k, u, p)
        # d xdot / d(x, u) = [[0, I, 0], J] applied to [ds; 0 I]
        dk = ca.vertcat(ds[5:, :], J[:, :10] @ ds + ca.horzcat(ca.SX.zeros(5, 10), J[:, 10:]))
        total = total + weight * dk
    step = E + h / 6 * total
    name = f"biped_verify_lin_u{''.join(map(str, actuated))}"
    fn = ca.Function(name, [x, u0, um, u1, p, h], [step[:, :10], step[:, 10:]],
                     ["x", "u0", "um", "u1", "p", "h"], ["A", "B"])
    return compiled(fn, name)


@functools.lru_cache(maxsize=64)
def _mapped(kind: str, actuated: tuple[int, ...], steps: int, copies: int = 1) -> Any:
    if kind == "chain":  # mapaccum feeds xf of step j as x of step j + 1; inputs and h mapped, p shared
        fn = _rk4_step(actuated).mapaccum("verify", steps, [0], [0], {})
        return fn if copies == 1 else fn.map(copies)
    if kind == "track":
        return _tracking_step(actuated).mapaccum("track", steps, [0], [0], {})
    return _rk4_linearised(actuated).map(steps)


@functools.lru_cache(maxsize=None)
def _riccati_step(n: int, n_u: int) -> Any:
    """Compiled ``(P, A, B, q, r, h) -> (P_prev, K)``: one step of the discrete Riccati recursion."""
    import casadi as ca

    from .cache import compiled

    P, A, B = ca.SX.sym("P", n, n), ca.SX.sym("A", n, n), ca.SX.sym("B", n, n_u)
    q, r, h = ca.SX.sym("q", n), ca.SX.sym("r", n_u), ca.SX.sym("h")
    BtP = B.T @ P
    K = ca.solve(ca.diag(r) * h + BtP @ B, BtP @ A)
    P_prev = ca.diag(q) * h + A.T @ P @ (A - B @ K)
    fn = ca.Function(f"biped_verify_riccati_{n}_{n_u}", [P, A, B, q, r, h], [(P_prev + P_prev.T) / 2, K],
                     ["P", "A", "B", "q", "r", "h"], ["P_prev", "K"])
    return compiled(fn, fn.name())


@functools.lru_cache(maxsize=64)
def _riccati(n: int, n_u: int, steps: int) -> Any:
    return _riccati_step(n, n_u).mapaccum("riccati", steps, [0], [0], {})


def _call(fn: Any, *args: Any) -> list[np.ndarray]:
    """Evaluate a CasADi Function on numpy arrays through its buffer (no DM conversion: 2 ms per 20 000 numbers).

    Inputs narrower than the Function's (``p`` of a mapped Function) are
    repeated; every input and output must be dense.  Returns each output as
    an array of the Function's shape.
    """
    buf, run = fn.buffer()
    keep = []
    for i, a in enumerate(args):
        rows, cols = fn.size_in(i)
        a = np.asarray(a, dtype=float).reshape(rows, -1)
        if a.shape[1] != cols:
            a = np.tile(a, (1, cols // a.shape[1]))
        keep.append(np.ravel(a, order="F").copy())
        buf.set_arg(i, memoryview(keep[-1]))
    outs = [np.empty(fn.size_out(i)[0] * fn.size_out(i)[1]) for i in range(fn.n_out())]
    for i, out in enumerate(outs):
        buf.set_res(i, memoryview(out))
    run()
    if buf.ret() != 0:
        raise RuntimeError(f"{fn.name()} failed (return code {buf.ret()})")
    return [out.reshape(fn.size_out(i), order="F") for i, out in enumerate(outs)]


@dataclass(frozen=True)
class _Grid:
    """The fine integration grid of a gait: ``m`` RK4 steps per interval, ``S = N m`` in all."""

    m: int
    u0: np.ndarray  # (S, n_u) inputs at the start, middle and end of each step [N m]
    um: np.ndarray
    u1: np.ndarray
    h: np.ndarray  # (S,) step lengths [s]


def _grid(gait: Any, h_max: float) -> _Grid:
    N = gait.nodes
    h = np.diff(gait.t)
    m = max(1, int(math.ceil(float(np.max(h)) / h_max - 1e-9)))
    s = np.linspace(0.0, 1.0, 2 * m + 1)  # step ends and midpoints, as fractions of an interval
    k = np.repeat(np.arange(N), len(s))
    U = gait.interval_control(k, np.tile(s, N)).reshape(N, len(s), -1)
    n_u = U.shape[-1]
    return _Grid(m=m, u0=U[:, 0:-1:2].reshape(N * m, n_u), um=U[:, 1::2].reshape(N * m, n_u),
                 u1=U[:, 2::2].reshape(N * m, n_u), h=np.repeat(h / m, m))


def _node_errors(X: np.ndarray, gait: Any, m: int) -> tuple[float, float]:
    """Largest angle and rate deviation of the states after each interval, ``X`` shape (S, 10), from the nodes."""
    err = np.abs(X[m - 1::m] - gait.x[1:])
    if not np.all(np.isfinite(err)):
        return math.inf, math.inf
    return float(np.max(err[:, :5])), float(np.max(err[:, 5:]))


def resimulation_error(gait: Any, h_max: float = H_VERIFY) -> tuple[float, float]:
    """Largest angle and rate deviation of the open-loop re-simulation from the gait's nodes.

    Parameters
    ----------
    gait : biped.gait.Gait
    h_max : float
        Largest RK4 step [s].

    Returns
    -------
    angle_error : float
        ``max_k max_i |q_sim(t_k) - q_k|`` [rad] (``inf`` if the run diverged).
    rate_error : float
        The same for the rates [rad/s].
    """
    return _open_loop(gait, _grid(gait, h_max))


def _open_loop(gait: Any, g: _Grid) -> tuple[float, float]:
    """:func:`resimulation_error` on the grid ``g``."""
    chain = _mapped("chain", tuple(gait.actuated), len(g.h))
    X = _call(chain, gait.x[0], g.u0.T, g.um.T, g.u1.T, gait.p, g.h)[0].T
    return _node_errors(X, gait, g.m)


def _restarted(gait: Any, g: _Grid) -> np.ndarray:
    """States after every step of the re-simulation restarted at every node, shape (S, 10)."""
    N = gait.nodes
    chain = _mapped("chain", tuple(gait.actuated), g.m, N)
    return _call(chain, gait.x[:-1].T, g.u0.T, g.um.T, g.u1.T, gait.p, g.h)[0].T


def interval_error(gait: Any, h_max: float = H_VERIFY) -> tuple[float, float]:
    """Largest deviation of a re-simulation restarted at every node: the mesh's own error.

    Each interval is integrated from its optimised start node with the gait's
    inputs (as in :func:`resimulation_error`) and compared with its end
    node.  Unlike the open-loop run, errors are not carried from interval to
    interval, so an unstable walker does not amplify them.

    Returns
    -------
    angle_error, rate_error : float
        ``max_k |x_sim(t_{k+1}; x_k) - x_{k+1}|`` over angles [rad] and rates [rad/s].
    """
    g = _grid(gait, h_max)
    return _node_errors(_restarted(gait, g), gait, g.m)


def _linearised(gait: Any, g: _Grid, X_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The RK4 step linearised at each ``(X_ref[j], inputs of step j)``: ``A`` (S, 10, 10), ``B`` (S, 10, n_u)."""
    S, n_u = g.u0.shape
    A, B = _call(_mapped("linearised", tuple(gait.actuated), S), X_ref.T, g.u0.T, g.um.T, g.u1.T, gait.p, g.h)
    return A.reshape(10, S, 10).transpose(1, 0, 2), B.reshape(10, S, n_u).transpose(1, 0, 2)


def tvlqr_gains(A: np.ndarray, B: np.ndarray, q: np.ndarray, r: np.ndarray, h: np.ndarray,
                P_final: np.ndarray) -> np.ndarray:
    """Time-varying LQR gains by the discrete Riccati recursion, backwards over the steps.

    Minimises ``x_S' P_final x_S + sum_j h_j (x_j' diag(q) x_j + u_j' diag(r) u_j)``
    for ``x_{j+1} = A_j x_j + B_j u_j``; the feedback is ``u_j = -K_j x_j``.
    Each step ``K_j = (h_j R + B_j' P B_j)^-1 B_j' P A_j``,
    ``P <- h_j Q + A_j' P (A_j - B_j K_j)`` runs in compiled code.

    Parameters
    ----------
    A : ndarray, shape (S, n, n)
    B : ndarray, shape (S, n, n_u)
    q : ndarray, shape (n,)
        Diagonal state weight per second.
    r : ndarray, shape (n_u,)
        Diagonal input weight per second (> 0).
    h : ndarray, shape (S,)
        Step lengths [s].
    P_final : ndarray, shape (n, n)

    Returns
    -------
    K : ndarray, shape (S, n_u, n)

    Examples
    --------
    >>> A, B = np.array([[[1.0, 0.1], [0.0, 1.0]]] * 50), np.array([[[0.0], [0.1]]] * 50)
    >>> K = tvlqr_gains(A, B, np.ones(2), np.ones(1), np.full(50, 0.1), np.eye(2))
    >>> bool(max(abs(np.linalg.eigvals(A[0] - B[0] @ K[0]))) < 1)  # the double integrator, stabilised
    True
    """
    S, n, n_u = B.shape
    rev = slice(None, None, -1)
    _, K = _call(_riccati(n, n_u, S), P_final, A[rev].transpose(1, 0, 2).reshape(n, S * n),
                 B[rev].transpose(1, 0, 2).reshape(n, S * n_u), q, r, h[rev])
    return K.reshape(n_u, S, n).transpose(1, 0, 2)[rev]


def _growth(A: np.ndarray) -> float:
    """``||A[S-1] ... A[1] A[0]||_2``, multiplied pairwise (later @ earlier) in batches."""
    M = A
    while len(M) > 1:
        if len(M) % 2:
            M = np.concatenate([M, np.eye(M.shape[1])[None]])
        M = M[1::2] @ M[0::2]
    return float(np.linalg.norm(M[0], 2)) if np.all(np.isfinite(M)) else math.inf


def tracking_replay(gait: Any, feedback: float | None = None, h_max: float = H_VERIFY) -> Tracking:
    """Replay the whole step from ``x(0)`` under time-varying LQR tracking feedback.

    The reference ``x_ref`` on the fine grid is the re-simulation restarted at
    every node (so it is the optimised node at each node, and a motion of the
    model with the planned inputs inside each interval).  The RK4 step is
    linearised along it (the chain rule through the four stages, one
    compiled function on the compact model, :func:`_rk4_linearised`) and
    the gains come from :func:`tvlqr_gains` with Bryson's rule:
    ``Q = diag(1 / angle_tol², 1 / rate_tol²)``, ``R = diag(1 / (f u_rms,j)²)``
    with ``f = tolerances["feedback"]`` and ``u_rms,j`` the RMS feedforward
    torque of joint ``j``, and ``P_final = Q T`` (``T`` the step's duration):
    a deviation of one tolerance costs as much as a feedback of the allowed
    fraction.  The replay applies ``u = u_ff(t) + K_j (x_ref,j - x_j)``, the
    feedback held over each integration step.

    Parameters
    ----------
    gait : biped.gait.Gait
    feedback : float, optional
        ``f`` (default ``tolerances(...)["feedback"]``).
    h_max : float
        Largest RK4 step [s].

    Returns
    -------
    Tracking
    """
    g = _grid(gait, h_max)
    return _tracking(gait, g, _restarted(gait, g), feedback)


def _tracking(gait: Any, g: _Grid, after: np.ndarray, feedback: float | None) -> Tracking:
    """:func:`tracking_replay` given the grid and the restarted run (``after``, shape (S, 10))."""
    N, m, (S, n_u) = gait.nodes, g.m, g.u0.shape
    actuated = tuple(gait.actuated)
    X_ref = np.concatenate([gait.x[:-1, None, :], after.reshape(N, m, 10)[:, :-1]], axis=1).reshape(S, 10)
    if not np.all(np.isfinite(X_ref)):
        nan = np.full((S, n_u), np.nan)
        return Tracking(math.inf, math.inf, math.inf, nan, np.full((S, n_u, 10), np.nan),
                        np.full((S, 10, 10), np.nan), np.full((S, 10, n_u), np.nan), math.inf, math.inf)
    A, B = _linearised(gait, g, X_ref)
    tol = tolerances(gait.method, N)
    f = tol["feedback"] if feedback is None else float(feedback)
    rms = np.sqrt(np.mean(g.u0 ** 2, axis=0))
    rms = np.where(rms > 0, rms, max(float(np.sqrt(np.mean(g.u0 ** 2))), 1e-9))
    q = np.array([1 / tol["angle"] ** 2] * 5 + [1 / tol["rate"] ** 2] * 5)
    K = tvlqr_gains(A, B, q, 1 / (f * rms) ** 2, g.h, np.diag(q) * float(np.sum(g.h)))
    track = _mapped("track", actuated, S)
    X, u_fb = _call(track, gait.x[0], g.u0.T, g.um.T, g.u1.T, K.transpose(1, 0, 2).reshape(n_u, S * 10),
                    X_ref.T, gait.p, g.h)
    X, u_fb = X.T, u_fb.T
    angle, rate = _node_errors(X, gait, m)
    fraction = float(np.sqrt(np.mean(u_fb ** 2) / np.mean(g.u0 ** 2)))
    return Tracking(angle_error=angle, rate_error=rate, feedback_fraction=fraction if math.isfinite(fraction)
                    else math.inf, u_fb=u_fb, K=K, A=A, B=B, open_loop_growth=_growth(A),
                    closed_loop_growth=_growth(A - B @ K))


def _judge(gait: Any, tol: dict[str, float], mesh: tuple[float, float], track: Tracking | None,
           open_loop: tuple[float, float]) -> tuple[str | None, str]:
    """The first failed check and a one-line message."""
    where = f"{gait.method}, N = {gait.nodes}"
    angle, rate = open_loop
    stable = "stable" if angle <= tol["angle"] and rate <= tol["rate"] else \
        f"unstable: {angle:.2g} rad / {rate:.2g} rad/s"
    if not gait.converged:
        return "not_converged", f"IPOPT did not converge ({gait.status}); not a result"
    defect = float(gait.max_defect)
    if not defect <= tol["defect"]:
        return "defect", f"largest transcription defect {defect:.2g} exceeds {tol['defect']:.2g} ({where})"
    if not (mesh[0] <= tol["angle"] / N_LOCAL and mesh[1] <= tol["rate"] / N_LOCAL):
        return "inaccurate_mesh", (f"restarted at every node the re-simulation deviates by {mesh[0]:.2g} rad / "
                                   f"{mesh[1]:.2g} rad/s per interval (tolerances {tol['angle'] / N_LOCAL:g} / "
                                   f"{tol['rate'] / N_LOCAL:g}): the mesh is too coarse ({where}); "
                                   "use more intervals")
    assert track is not None
    tracked = (f"tracked replay within {track.angle_error:.1g} rad / {track.rate_error:.1g} rad/s with "
               f"feedback {100 * track.feedback_fraction:.2g} % of the feedforward")
    if not (track.angle_error <= tol["angle"] and track.rate_error <= tol["rate"]
            and track.feedback_fraction <= tol["feedback"]):
        return "not_trackable", (f"{tracked} (tolerances {tol['angle']:g} rad / {tol['rate']:g} rad/s, "
                                 f"{100 * tol['feedback']:g} %): the torques do not produce the motion ({where})")
    return None, (f"verified: converged, defect {defect:.1g}, per interval {mesh[1]:.1g} rad/s, {tracked}; "
                  f"open loop {stable} ({where})")


def verify(gait: Any, tol: dict[str, float] | None = None) -> Verdict:
    """Check an optimised step: converged, defects, mesh accuracy and tracked replay within :func:`tolerances`.

    Parameters
    ----------
    gait : biped.gait.Gait
        Its ``converged``, ``max_defect``, nodes and inputs are used.
    tol : dict, optional
        Tolerances to apply instead of :func:`tolerances` (the same keys; a
        stricter ``feedback`` shows what the fraction decides).

    Returns
    -------
    Verdict
        Also when the open-loop replay diverges (``open_loop_stable=False``),
        which is not a failure.
    """
    t0 = time.perf_counter()
    tol = {**tolerances(gait.method, gait.nodes), **(tol or {})}
    g = _grid(gait, H_VERIFY)  # one grid for every replay
    angle, rate = _open_loop(gait, g)
    mesh, track = (math.nan, math.nan), None
    if gait.converged and float(gait.max_defect) <= tol["defect"]:
        after = _restarted(gait, g)  # the mesh check and the tracking reference
        mesh = _node_errors(after, gait, g.m)
        track = _tracking(gait, g, after, tol["feedback"])
    reason, message = _judge(gait, tol, mesh, track, (angle, rate))
    numbers = {} if track is None else dict(
        tracked_angle_error=track.angle_error, tracked_rate_error=track.rate_error,
        feedback_fraction=track.feedback_fraction, open_loop_growth=track.open_loop_growth,
        closed_loop_growth=track.closed_loop_growth)
    return Verdict(
        success=reason is None, reason=reason, converged=bool(gait.converged), resim_error=max(angle, rate),
        max_defect=float(gait.max_defect), tolerances=tol, resim_angle_error=angle, resim_rate_error=rate,
        message=message, time_s=time.perf_counter() - t0,
        open_loop_stable=bool(angle <= tol["angle"] and rate <= tol["rate"]),
        interval_angle_error=mesh[0], interval_rate_error=mesh[1], **numbers,
    )
