"""The Hermite–Simpson step NLP in stage-wise (optimal-control) form, for a structure-exploiting NLP solver.

:class:`biped.optimisation.StepProblem` orders its decision vector by block
(all node states, then all inputs, ...), which suits IPOPT with a general
sparse solver.  Fatrop (shipped with CasADi as the ``"fatrop"`` nlpsol
plugin) factorises the KKT system by a Riccati recursion over *stages*; it
needs the NLP as

.. math::

    \\min \\sum_k \\ell_k(x_k, u_k) \\quad\\text{s.t.}\\quad
    x_{k+1} = F_k(x_k, u_k),\\; g_k(x_k, u_k) \\in [l_k, u_k],\\; k = 0 \\dots N,

with the variables ordered ``x_0, u_0, x_1, u_1, ..., x_N, u_N`` and, per
stage, the gap-closing rows ``x_{k+1} - F_k(x_k, u_k)`` followed by the
stage's own rows.  This module builds the same step problem in that form
from the same pieces (:mod:`biped.compact` dynamics, the
:data:`biped.blocks.REGISTRY` constraint blocks and cost):

* state of stage ``k`` (``nx = 25``): the node state ``X_k`` (10: relative
  angles and rates), the node accelerations ``A_k`` (5) and a constant copy
  ``Z`` of the first state ``X_0`` (10);
* controls of stage ``k < N`` (``nu = 2 n_u + 20``): the node inputs ``U_k``,
  the midpoint state, inputs and accelerations ``Xm_k``, ``Um_k``, ``Am_k``
  and the next node's accelerations ``An_k`` (= ``A_{k+1}``); the last stage
  has only ``U_N``;
* gap closing: Simpson's quadrature solved for the next node,
  ``dq_{k+1} = dq_k + h/6 (a_k + 4 a_m + a_{k+1})`` and
  ``q_{k+1} = q_k + h/6 (dq_k + 4 dq_m + dq_{k+1})`` with ``a_{k+1} = An_k``
  (the next acceleration is a control of stage ``k`` and becomes a state of
  stage ``k+1``, so the map depends on stage ``k`` only), ``A_{k+1} = An_k``,
  ``Z_{k+1} = Z_k``;
* stage rows: the inverse dynamics at the node and the midpoint, the cubic
  Hermite midpoint rows (``X_{k+1}`` replaced by its gap-closing expression),
  the switched-on path blocks at the node (and midpoint); stage 0 adds
  ``Z_0 = X_0``; the last stage carries the boundary blocks (periodicity
  through the heel-strike map, foot end point ...) on ``(Z_N, X_N)``: the
  constant copy turns the coupling of the first and last state into a
  terminal constraint.

The feasible set and the objective are those of the StepProblem (the rows
are nonsingular linear combinations of its rows plus the copies), so both
have the same optimum.  :class:`StageLayout` maps the stage-ordered vector
to and from :attr:`StepProblem.layout`.  Supported: Hermite–Simpson, a fixed
step duration, the torque-squared objective, no co-design variables (what
issue 10's solve targets measure); anything else raises ``ValueError``.

What it measured (``bench/fatrop.py``; kelly2017 HS-25, 2-core machine):
fatrop converges from the default guess to the StepProblem's optimum
(verified), but in 20 iterations instead of IPOPT's 15 and about 3x slower
cold, 3-4x slower warm, far from issue 10's 25 ms / 10 ms.  Its stage-wise
factorisation asks for primal regularisation in 19 of 20 iterations (1 of
14 for N = 10) where IPOPT's inertia test on the very same NLP asks for
none, and the residual of its linear solves before iterative refinement
grows with the horizon
(median 2e-6 for N = 10, 3e-4 for N = 25, 3e4 for N = 50, where the solve
did not return within 120 s).  These residuals come with the periodicity
block, a full-state terminal constraint (10 rows on ``X_N`` and the copy
``Z`` of ``X_0``) that the Riccati recursion propagates back through the
walker's open-loop unstable dynamics (amplification about 6700 over a
step): with the same path blocks and the foot end-point rows only (2
terminal rows) they stay below 1e-8 for N = 25 and 50, with no boundary
block at 1e-12; with the copy carrying ``X_N`` instead (the periodicity rows
on the first stage, 10 copy rows at the last) the HS-25 solve did not
return within 120 s.  The BLASFEO library shipped with CasADi 3.8.2 is built
without AVX kernels (generic C); with BLASFEO 0.1.4.2 built for
``X64_INTEL_HASWELL`` in a private copy of the casadi package, fatrop's
search direction took 2.7 instead of 6.7 ms per iteration and the cold
solve about 100 ms, still twice IPOPT's; its function evaluation alone
(about 30 ms, 12 ms with ``jit``) exceeds the 25 ms target.

Examples
--------
>>> from biped.optimisation import preset
>>> sp = StagewiseProblem(preset("kelly2017", nodes=10), solver="ipopt")
>>> gait = sp.solve()
>>> gait.converged, gait.success, sp.dims["nx"][0], sp.dims["nu"][0]
(True, True, 25, 28)
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from biped.blocks import CONSTRAINT_KINDS, REGISTRY, EndContext, NodeContext
from biped.compact import compact_functions
from biped.layout import Layout
from biped.params import PARAM_NAMES

__all__ = ["StageLayout", "StagewiseProblem", "SOLVERS", "FATROP_OPTIONS", "FATROP_FLAGS", "WARM_OPTIONS",
           "stage_nlp"]

#: NLP solvers of :class:`StagewiseProblem`.
SOLVERS: tuple[str, ...] = ("fatrop", "ipopt")


# ================================================================== layout
class StageLayout:
    """Named fields of the stage-ordered decision vector ``x_0, u_0, ..., x_N, u_N``.

    Parameters
    ----------
    N : int
        Number of intervals (stages ``0 .. N``).
    n_u : int
        Number of inputs (actuated joints).
    compressed : bool
        Compressed Hermite–Simpson: no midpoint-state field ``Xm`` (the
        midpoint state is the Hermite interpolant of the stage's variables).

    Attributes
    ----------
    state, control, last_control : biped.layout.Layout
        Fields of one stage's state (``X``, ``A``, ``Z``), of the controls of
        stages ``0 .. N-1`` (``U``, ``Xm``, ``Um``, ``Am``, ``An``) and of the
        last stage (``U``).
    nx, nu : list of int, length N + 1
        State and control sizes per stage.
    size : int
    """

    def __init__(self, N: int, n_u: int, compressed: bool = False) -> None:
        self.N, self.n_u, self.compressed = int(N), int(n_u), bool(compressed)
        self.state, self.control, self.last_control = Layout(), Layout(), Layout()
        for name, rows in (("X", 10), ("A", 5), ("Z", 10)):
            self.state.add(name, rows)
        for name, rows in (("U", n_u), ("Xm", 10), ("Um", n_u), ("Am", 5), ("An", 5)):
            if not (compressed and name == "Xm"):
                self.control.add(name, rows)
        self.last_control.add("U", n_u)
        self.nx = [self.state.size] * (N + 1)
        self.nu = [self.control.size] * N + [self.last_control.size]
        self._start = np.concatenate([[0], np.cumsum(np.add(self.nx, self.nu))])
        self.size = int(self._start[-1])

    def index(self, name: str, k: int) -> np.ndarray:
        """Indices of field ``name`` of stage ``k`` (a state field, else a control field)."""
        if name in self.state:
            b, start = self.state[name], self._start[k]
        else:
            lay = self.last_control if k == self.N else self.control
            b, start = lay[name], self._start[k] + self.nx[k]
        return np.arange(start + b.start, start + b.stop)

    def stages(self, name: str) -> list[int]:
        """The stages that hold field ``name``."""
        if name in self.state or name == "U":
            return list(range(self.N + 1))
        return list(range(self.N))

    def gather(self, name: str) -> np.ndarray:
        """Indices of ``name`` over its stages, shape (stages, rows)."""
        return np.stack([self.index(name, k) for k in self.stages(name)])

    def _pairs(self) -> list[tuple[np.ndarray, str, np.ndarray, bool]]:
        """(stage indices, step block, node indices into that block, primary) for every field."""
        N, out = self.N, []
        nodes, mids = np.arange(N + 1), np.arange(N)
        for name, block, at, primary in (("X", "X", nodes, True), ("A", "A", nodes, True),
                                         ("Z", "X", np.zeros(N + 1, int), False), ("U", "U", nodes, True),
                                         ("Xm", "Xm", mids, True), ("Um", "Um", mids, True),
                                         ("Am", "Am", mids, True), ("An", "A", mids + 1, False)):
            if name in self.state or name in self.control:
                out.append((self.gather(name), block, at, primary))
        return out

    def from_step(self, w: np.ndarray, step_layout: Layout) -> np.ndarray:
        """The stage-ordered vector of a StepProblem vector ``w`` (copies filled in).

        Parameters
        ----------
        w : ndarray, shape (step_layout.size,)
        step_layout : biped.layout.Layout
            :attr:`StepProblem.layout`.

        Returns
        -------
        ndarray, shape (size,)
        """
        v = np.zeros(self.size)
        for idx, block, at, _ in self._pairs():
            v[idx] = step_layout.extract(w, block)[at]
        return v

    def to_step(self, v: np.ndarray, step_layout: Layout) -> np.ndarray:
        """The StepProblem vector of a stage-ordered vector (the copies ``Z``, ``An`` are not read).

        With ``compressed`` the block ``Xm`` is left zero (it is an expression
        of the stage variables: :func:`stage_nlp`'s ``midpoints``).
        """
        w = step_layout.zeros()
        for idx, block, at, primary in self._pairs():
            if primary:
                values = step_layout.extract(w, block).reshape(-1, idx.shape[1])
                values[at] = np.asarray(v, float)[idx]
                step_layout.fill(w, block, values)
        return w


# ====================================================== small SX Functions
def _node_functions(config: Any, actuated: tuple[int, ...]) -> tuple[Any, Any, list]:
    """``node(x, a, u, p) -> (M a + C - B u, L)`` and ``path(x, a, u, p) -> rows`` with the row groups."""
    import casadi as ca

    fns = compact_functions(PARAM_NAMES)
    x, a, u, p = ca.SX.sym("x", 10), ca.SX.sym("a", 5), ca.SX.sym("u", len(actuated)), ca.SX.sym("p", len(PARAM_NAMES))
    ctx = NodeContext(config, x, a, u, p, {}, actuated, fns)
    L = sum(REGISTRY.get("cost", name).build(ctx) for name in config.selected("cost"))
    B = ca.DM(np.eye(5)[:, list(actuated)])
    res = fns.inverse_dynamics(x[:5], x[5:], a, p) - B @ u
    node = ca.Function("stage_node", [x, a, u, p], [res, L])
    groups, exprs, offset = [], [], 0
    for name in config.selected(*CONSTRAINT_KINDS):
        entry = REGISTRY.get("path", name)
        for rows in (entry.build(ctx) if entry is not None else []):
            e = ca.vec(ca.SX(rows.expr))
            groups.append((offset, e.numel(), rows))
            exprs.append(e)
            offset += e.numel()
    path = ca.Function("stage_path", [x, a, u, p], [ca.vertcat(*exprs) if exprs else ca.SX(0, 1)])
    return node, path, groups


def _gap_function(compressed: bool) -> Any:
    """``gap(X, A, An, Xm, Am, h) -> (X_next, hermite_midpoint_rows)`` of one interval (linear).

    Compressed: ``gap(X, A, An, Am, h) -> (X_next, Xm)``, the midpoint state the
    cubic Hermite interpolant ``(X + X_next)/2 + h/8 (f - f_next)``.
    """
    import casadi as ca

    if compressed:
        X, A, An, Am, h = (ca.SX.sym(n, r) for n, r in (("X", 10), ("A", 5), ("An", 5), ("Am", 5), ("h", 1)))
        q, dq = X[:5], X[5:]
        dq1 = dq + h / 6 * (A + 4 * Am + An)
        dqm = (dq + dq1) / 2 + h / 8 * (A - An)
        q1 = q + h / 6 * (dq + 4 * dqm + dq1)
        Xm = ca.vertcat((q + q1) / 2 + h / 8 * (dq - dq1), dqm)
        return ca.Function("stage_gap", [X, A, An, Am, h], [ca.vertcat(q1, dq1), Xm])

    X, A, An, Xm, Am, h = (ca.SX.sym(n, r) for n, r in (("X", 10), ("A", 5), ("An", 5), ("Xm", 10),
                                                          ("Am", 5), ("h", 1)))
    q, dq, dqm = X[:5], X[5:], Xm[5:]
    dq1 = dq + h / 6 * (A + 4 * Am + An)
    q1 = q + h / 6 * (dq + 4 * dqm + dq1)
    X1 = ca.vertcat(q1, dq1)
    mid = Xm - (X + X1) / 2 - h / 8 * (ca.vertcat(dq, A) - ca.vertcat(dq1, An))
    return ca.Function("stage_gap", [X, A, An, Xm, Am, h], [X1, mid])


def _ends_function(config: Any) -> tuple[Any, list]:
    """``ends(x0, xN, p, D, start, end) -> rows`` of every switched-on boundary block, with the row groups."""
    import casadi as ca

    x0, xN, p = ca.SX.sym("x0", 10), ca.SX.sym("xN", 10), ca.SX.sym("p", len(PARAM_NAMES))
    D, xa, xb = ca.SX.sym("D"), ca.SX.sym("xa", 10), ca.SX.sym("xb", 10)
    ctx = EndContext(config, x0, xN, p, D, xa, xb, compact_functions(PARAM_NAMES))
    groups = [r for entry in REGISTRY.entries("ends") if entry.name in config.selected(*CONSTRAINT_KINDS)
              for r in entry.build(ctx)]
    out = ca.vertcat(*[ca.vec(ca.SX(r.expr)) for r in groups]) if groups else ca.SX(0, 1)
    return ca.Function("stage_ends", [x0, xN, p, D, xa, xb], [out]), groups


class _BoundRecorder:
    """Collects what the registered ``"bounds"`` entries ask of an :class:`biped.transcription.NLPBuilder`."""

    state_blocks = ["X"]
    input_blocks = ["U", "Um"]

    def __init__(self) -> None:
        self.bounds: dict[str, list[tuple[Any, Any]]] = {}

    def bound(self, name: str, lower: Any, upper: Any) -> None:
        self.bounds.setdefault(name, []).append((lower, upper))

    def box(self, name: str, rows: int) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = np.full(rows, -np.inf), np.full(rows, np.inf)
        for a, b in self.bounds.get(name, []):
            lo = np.maximum(lo, np.broadcast_to(np.asarray(a, float), (rows,)))
            hi = np.minimum(hi, np.broadcast_to(np.asarray(b, float), (rows,)))
        return lo, hi


# ============================================================= the NLP
#: Largest number of intervals fatrop is run on (HS-50 did not return within 120 s).
FATROP_MAX_NODES = 25


def _check(config: Any, design: Any = None) -> None:
    unsupported = [what for what, bad in (
        (f"method {config.method!r} (only 'hermite_simpson')", config.method != "hermite_simpson"),
        ("a free step duration", config.free_duration),
        (f"cost {config.cost!r} (only 'torque_squared')", config.cost != "torque_squared"),
        (f"extra variables {config.variables!r}", bool(config.variables)),
        ("co-design variables", design is not None)) if bad]
    if unsupported:
        raise ValueError("the stage-wise NLP does not support " + ", ".join(unsupported))


@dataclass
class _Stage:
    """The rows of one stage: expressions, bounds and labels."""

    exprs: list
    lower: list
    upper: list
    labels: list

    def add(self, expr: Any, lower: Any, upper: Any, labels: list[str]) -> None:
        n = len(labels)
        self.exprs.append(expr)
        self.lower += list(np.broadcast_to(np.asarray(lower, float), (n,)))
        self.upper += list(np.broadcast_to(np.asarray(upper, float), (n,)))
        self.labels += labels


def _tag(labels: Any, where: str) -> list[str]:
    return [lab[:-1] + f", {where}]" if lab.endswith("]") else f"{lab}[{where}]" for lab in labels]


def _path_rows(stage: _Stage, out: Any, groups: list, col: int, where: str, node: int | None, N: int) -> None:
    """The path groups of column ``col`` of ``out`` (node ``node``, or a midpoint when None)."""
    for offset, n, rows in groups:
        if node is None and not rows.midpoints:
            continue
        if node is not None and rows.nodes == "inner" and node in (0, N):
            continue
        stage.add(out[offset:offset + n, col], rows.lower, rows.upper, _tag(rows.labels, where))


def stage_nlp(config: Any, actuated: tuple[int, ...], parameters: Layout, *,
              compressed: bool = False) -> dict[str, Any]:
    """The stage-wise Hermite–Simpson NLP of one walking step.

    Parameters
    ----------
    config : biped.problems.StepConfig
        Hermite–Simpson, fixed duration, torque-squared cost.
    actuated : tuple of int
        The actuated joints.
    parameters : biped.layout.Layout
        The NLP parameter vector's layout (:attr:`StepProblem.parameters`).
    compressed : bool
        Separated form (default, the StepProblem's: midpoint states are
        variables, with the Hermite midpoint rows) or compressed form (the
        midpoint state is the Hermite interpolant: 10 variables and 10 rows
        fewer per stage; same optimum, other iterates).

    Returns
    -------
    dict
        ``nlp`` (``x``, ``p``, ``f``, ``g`` as CasADi MX), ``layout``
        (:class:`StageLayout`), ``lbg``, ``ubg``, ``lbx``, ``ubx`` (ndarrays),
        ``labels`` (one per row), ``dims`` (fatrop's ``N``, ``nx``, ``nu``,
        ``ng``: rows per stage besides the gap closing) and ``midpoints``, a
        Function ``(w, P) -> Xm`` (10, N) of the midpoint states.
    """
    import casadi as ca

    _check(config)
    N, lay = config.nodes, StageLayout(config.nodes, len(actuated), compressed)
    w, P = ca.MX.sym("w", lay.size), ca.MX.sym("P", parameters.size)
    PV = parameters.views(P)
    p, h = PV["walker"], PV["duration"] / N

    def field(name: str) -> Any:  # (rows, stages)
        idx = lay.gather(name)
        return ca.reshape(w[idx.ravel().tolist()], idx.shape[1], idx.shape[0])

    v = {name: field(name) for name in ("X", "A", "Z", "U", "Um", "Am", "An")}
    X, A, Am, An = v["X"], v["A"], v["Am"], v["An"]
    gap = _gap_function(compressed).map("gaps", "serial", N, [4 if compressed else 5], [])
    if compressed:
        v["X1"], v["Xm"] = gap(X[:, :N], A[:, :N], An, Am, h)
    else:
        v["Xm"] = field("Xm")
        v["X1"], v["mid"] = gap(X[:, :N], A[:, :N], An, v["Xm"], Am, h)
    node, path, groups = _node_functions(config, tuple(actuated))
    v["res"], L = node.map("nodes", "serial", N + 1, [3], [])(X, A, v["U"], p)
    v["res_m"], L_m = node.map("mids", "serial", N, [3], [])(v["Xm"], Am, v["Um"], p)
    if groups:
        v["path"] = path.map("path", "serial", N + 1, [3], [])(X, A, v["U"], p)
        v["path_m"] = path.map("path_mid", "serial", N, [3], [])(v["Xm"], Am, v["Um"], p)
    ends, end_groups = _ends_function(config)
    v["ends"] = ends(v["Z"][:, N], X[:, N], p, PV["step_length"], PV["start_state"], PV["end_state"])
    rows = _stage_rows(v, groups, end_groups, lay)
    weights = ca.DM(np.r_[1.0, np.full(N - 1, 2.0), 1.0])
    f = h / 6 * (L @ weights + 4 * ca.sum2(L_m))
    lbx, ubx = _variable_bounds(config, lay)
    return {"nlp": {"x": w, "p": P, "f": f, "g": ca.vertcat(*rows["g"])}, "layout": lay, "labels": rows["labels"],
            "lbg": np.array(rows["lbg"]), "ubg": np.array(rows["ubg"]), "lbx": lbx, "ubx": ubx,
            "dims": {"N": N, "nx": lay.nx, "nu": lay.nu, "ng": rows["ng"]},
            "midpoints": ca.Function("midpoints", [w, P], [v["Xm"]])}


def _stage_rows(v: dict[str, Any], groups: list, end_groups: list, lay: StageLayout) -> dict[str, list]:
    """The rows stage by stage: gap closing (``nx[k+1]`` rows, identity on ``x_{k+1}``), then the stage's own."""
    import casadi as ca

    N = lay.N
    joints = [f"tau{i + 1}" for i in range(5)]
    states = [f"q{i + 1}" for i in range(5)] + [f"dq{i + 1}" for i in range(5)]
    gap_labels = [f"gap[{s}]" for s in states + [f"a{i + 1}" for i in range(5)] + [f"z{i + 1}" for i in range(10)]]
    out: dict[str, list] = {"g": [], "lbg": [], "ubg": [], "labels": [], "ng": []}
    X, A, Z = v["X"], v["A"], v["Z"]
    for k in range(N + 1):
        if k < N:  # x_{k+1} - F(x_k, u_k)
            out["g"].append(ca.vertcat(X[:, k + 1] - v["X1"][:, k], A[:, k + 1] - v["An"][:, k],
                                       Z[:, k + 1] - Z[:, k]))
            out["lbg"] += [0.0] * lay.nx[k + 1]
            out["ubg"] += [0.0] * lay.nx[k + 1]
            out["labels"] += _tag(gap_labels, f"k={k}")
        st = _Stage([], [], [], [])
        st.add(v["res"][:, k], 0, 0, _tag([f"inverse_dynamics[{j}]" for j in joints], f"k={k}"))
        if k < N:
            st.add(v["res_m"][:, k], 0, 0, _tag([f"inverse_dynamics_mid[{j}]" for j in joints], f"k={k}"))
            if "mid" in v:
                st.add(v["mid"][:, k], 0, 0, _tag([f"hermite_midpoint[{s}]" for s in states], f"k={k}"))
        if groups:
            _path_rows(st, v["path"], groups, k, f"k={k}", k, N)
            if k < N:
                _path_rows(st, v["path_m"], groups, k, f"mid k={k}", None, N)
        if k == 0:
            st.add(Z[:, 0] - X[:, 0], 0, 0, [f"copy[z{i + 1}]" for i in range(10)])
        if k == N and end_groups:  # the boundary blocks on (Z_N = X_0, X_N): a terminal constraint
            bounds = [np.broadcast_to(np.asarray(b, float), (len(r.labels),)) for r in end_groups
                      for b in (r.lower, r.upper)]
            st.add(v["ends"], np.concatenate(bounds[0::2]), np.concatenate(bounds[1::2]),
                   [lab for r in end_groups for lab in r.labels])
        out["g"] += st.exprs
        out["lbg"] += st.lower
        out["ubg"] += st.upper
        out["labels"] += st.labels
        out["ng"].append(len(st.labels))
    return out


def _variable_bounds(config: Any, lay: StageLayout) -> tuple[np.ndarray, np.ndarray]:
    """Box bounds of the registered ``"bounds"`` blocks on the node states and the inputs."""
    rec = _BoundRecorder()
    for entry in REGISTRY.entries("bounds"):
        if entry.name in config.selected(*CONSTRAINT_KINDS):
            entry.build(rec, config)
    unknown = set(rec.bounds) - {"X", "U", "Um"}
    if unknown:
        raise ValueError(f"the stage-wise NLP cannot bound the blocks {sorted(unknown)}")
    lbx, ubx = np.full(lay.size, -np.inf), np.full(lay.size, np.inf)
    for name, rows in (("X", 10), ("U", lay.n_u), ("Um", lay.n_u)):
        lo, hi = rec.box(name, rows)
        idx = lay.gather(name)
        lbx[idx], ubx[idx] = lo, hi
    return lbx, ubx


# ============================================================= the problem
#: Fatrop's options of a cold solve.  ``linsol_lu_fact_tol``: fatrop decides the
#: rank of each stage's constraint Jacobian by an LU with this pivot tolerance;
#: its default 1e-5 is above entries of this NLP's Jacobian (h^2/36 = 2e-5 for
#: N = 25), a wrong rank makes the stage Hessians look indefinite, and the
#: regularised steps took 83 iterations instead of 20 (measured, kelly2017 HS-25).
FATROP_OPTIONS: dict[str, Any] = {"print_level": 0, "linsol_lu_fact_tol": 1e-9}
#: Fatrop's return flags (``stats["fatrop"]["return_flag"]``), reported as the gait's status.
FATROP_FLAGS: tuple[str, ...] = ("Success", "MaxIterExceeded", "StopAtAcceptablePoint", "LocalInfeasibility",
                                 "LineSearchFailed", "ErrorInStepComputation", "Unknown")
#: Extra options of a warm (primal-only) re-solve, per solver.
WARM_OPTIONS: dict[str, dict[str, Any]] = {
    "fatrop": {"fatrop.mu_init": 1e-5, "fatrop.bound_push": 1e-8},
    "ipopt": {"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-5, "ipopt.warm_start_bound_push": 1e-8,
              "ipopt.warm_start_slack_bound_push": 1e-8, "ipopt.warm_start_mult_bound_push": 1e-8},
}


class StagewiseProblem:
    """The step problem in stage-wise form, solved by fatrop or IPOPT; results as :class:`biped.gait.Gait`.

    Parameters
    ----------
    config : StepConfig or str
        Hermite–Simpson, fixed duration, torque-squared cost (else ``ValueError``).
    params : Params, optional
        The nominal walker (default the config's).
    solver : {"fatrop", "ipopt"}
    compressed : bool
        The compressed Hermite–Simpson form (:func:`stage_nlp`).
    solver_options : dict, optional
        Extra ``nlpsol`` options (``{"fatrop.print_level": 5}``, ``{"ipopt.print_level": 5}``).

    Attributes
    ----------
    reference : biped.optimisation.StepProblem
        The block-ordered problem: its parameter vector, default guess,
        constraint rows and reporting make the :class:`Gait`.
    layout : StageLayout
    dims : dict
        ``N``, ``nx``, ``nu``, ``ng`` (fatrop's stage sizes).
    n_w, n_g : int
    """

    def __init__(self, config: Any, params: Any = None, *, solver: str = "fatrop", compressed: bool = False,
                 solver_options: dict[str, Any] | None = None) -> None:
        from biped.optimisation import StepProblem
        from biped.problems import preset

        if solver not in SOLVERS:
            raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
        from biped.problems import StepConfig

        self.config = preset(config) if isinstance(config, str) else config
        if not isinstance(self.config, StepConfig):
            raise ValueError(f"config must be a StepConfig or a preset name, got {config!r}")
        _check(self.config)
        if solver == "fatrop" and self.config.nodes > FATROP_MAX_NODES:
            # measured: fatrop's HS-50 solve did not return within 120 s (see the module docstring)
            raise ValueError(f"fatrop is limited to {FATROP_MAX_NODES} intervals here (its linear solves diverge "
                             f"with the periodicity block), got nodes={self.config.nodes}; use solver='ipopt'")
        self.solver = solver
        self.reference = StepProblem(self.config, params)
        built = stage_nlp(self.config, self.reference.model.actuated, self.reference.parameters,
                          compressed=compressed)
        self._nlp, self.layout, self.dims = built["nlp"], built["layout"], built["dims"]
        self._midpoints = built["midpoints"]
        self.constraint_names = built["labels"]
        self._bounds = {k: built[k] for k in ("lbx", "ubx", "lbg", "ubg")}
        self.n_w, self.n_g = self.layout.size, len(self.constraint_names)
        self._options = dict(solver_options or {})
        self._solvers: dict[bool, Any] = {}

    def _solver(self, warm: bool) -> Any:
        import casadi as ca

        if warm not in self._solvers:
            cfg = self.config
            if self.solver == "fatrop":
                opts: dict[str, Any] = {"structure_detection": "manual", **self.dims,
                                        **{f"fatrop.{k}": v for k, v in FATROP_OPTIONS.items()},
                                        "fatrop.tol": cfg.tol, "fatrop.max_iter": cfg.max_iter}
            else:
                opts = {"ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": cfg.tol,
                        "ipopt.max_iter": cfg.max_iter, "calc_lam_p": False}
                if not warm and cfg.multipliers == "zero":
                    opts["ipopt.constr_mult_init_max"] = 0.0
            opts.update({"expand": True, "print_time": False, **(WARM_OPTIONS[self.solver] if warm else {}),
                         **self._options})
            fatrop = {k[7:]: opts.pop(k) for k in list(opts) if k.startswith("fatrop.")}
            if fatrop:
                opts["fatrop"] = fatrop
            self._solvers[warm] = ca.nlpsol(f"stagewise_{self.solver}_{'warm' if warm else 'cold'}",
                                            self.solver, self._nlp, opts)
        return self._solvers[warm]

    def initial_guess(self, P: np.ndarray) -> np.ndarray:
        """The StepProblem's default cold start in stage order, shape (n_w,)."""
        return self.layout.from_step(self.reference.initial_guess(P), self.reference.layout)

    def solve(self, *, params: Any = None, ratio: float | None = None, warm_start: Any = None,
              check: bool = True) -> Any:
        """Solve from the default guess, or warm from a gait of this problem; the gait is verified.

        Parameters
        ----------
        params, ratio : optional
            The walker (see :meth:`biped.optimisation.StepProblem.solve`).
        warm_start : Gait, optional
            A gait returned by this problem's :meth:`solve`: its stage-ordered
            primal point (and, for IPOPT, multipliers) start the solve with
            :data:`WARM_OPTIONS`.  Fatrop's interface takes no multipliers.
        check : bool
            Raise :class:`biped.optimisation.OptimisationError` when the NLP
            solver does not converge.

        Returns
        -------
        Gait
            With ``stats["stagewise"]`` holding the stage-ordered ``w``, ``lam_x``, ``lam_g``.
        """
        from biped.optimisation import OptimisationError

        P = self.reference.parameter_vector(params=params, ratio=ratio)
        stage = None if warm_start is None else warm_start.stats.get("stagewise")
        if warm_start is not None and (stage is None or len(stage["w"]) != self.n_w):
            raise ValueError("warm_start must be a gait solved by this StagewiseProblem")
        args = {"p": P, **self._bounds, "x0": self.initial_guess(P) if stage is None else stage["w"]}
        if stage is not None and self.solver == "ipopt":
            args.update(lam_x0=stage["lam_x"], lam_g0=stage["lam_g"])
        solver = self._solver(stage is not None)
        t0 = time.perf_counter()
        sol = solver(**args)
        wall = time.perf_counter() - t0
        gait = self._gait(sol, P, solver.stats(), wall, stage is not None)
        if check and not gait.converged:
            err = OptimisationError(gait.status, gait.iterations, self.reference.violations(gait.w, P), gait)
            err.args = (str(err).replace("IPOPT status", f"{self.solver} status"),)  # the message names IPOPT
            raise err
        return gait

    def _gait(self, sol: dict[str, Any], P: np.ndarray, stats: dict[str, Any], wall: float, warm: bool) -> Any:
        """The StepProblem's Gait of the stage-wise solution (its rows, its verification)."""
        from biped.verification import verify

        ref, v = self.reference, np.asarray(sol["x"]).ravel()
        w = self.layout.to_step(v, ref.layout)
        if self.layout.compressed:
            ref.layout.fill(w, "Xm", np.asarray(self._midpoints(v, P)).T)
        if "fatrop" in stats:
            flag = int(stats["fatrop"]["return_flag"])
            stats = {**stats, "return_status": FATROP_FLAGS[flag] if 0 <= flag < len(FATROP_FLAGS) else str(flag)}
        # no block-ordered multipliers: the gait must not warm-start a StepProblem
        step_sol = {"x": w, "g": ref._g_fn(w, P), "f": sol["f"], "lam_x": np.zeros(0), "lam_g": np.zeros(0)}
        gait = ref._gait(step_sol, P, stats, wall, warm)
        extra = {"solver": self.solver, "stagewise": {"w": v, "lam_x": np.asarray(sol["lam_x"]).ravel(),
                                                      "lam_g": np.asarray(sol["lam_g"]).ravel()}}
        gait = replace(gait, stats={**gait.stats, **extra})
        return replace(gait, verdict=verify(gait))
