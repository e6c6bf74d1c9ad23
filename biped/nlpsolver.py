"""The NLP solver (IPOPT through CasADi's ``nlpsol``) with its derivatives simplified or compiled, and cached.

IPOPT calls five oracle functions of the NLP: cost, constraints, cost
gradient, constraint Jacobian and Lagrangian Hessian.  Without compilation
(``compiled=False``) they run in CasADi's SX virtual machine, the MX graph
expanded to SX; with ``simplify=True`` every oracle function is rebuilt with
common-subexpression elimination (CasADi's ``cse``: kelly2017 HS-25's
Hessian 58,287 -> 33,569 instructions, its Jacobian 58,062 -> 36,010, about
half of IPOPT's evaluation time), serialized into the on-disk cache under
the NLP's key (:func:`simplified_oracle`), so later builds load them instead
of differentiating again.

With ``compiled=True`` :func:`ipopt` instead generates the C code of the
simplified derivative functions once (:class:`casadi.CodeGenerator`),
compiles it with ``gcc -O1 -shared`` (kelly2017 HS-25: 20-45 s on this
machine's 2 shared cores)
and keeps the library in the on-disk cache, keyed by a hash of the
serialized NLP graph (which contains every constant of it), the CasADi
version and the compiler flags.  Later builds, in this or any other
process, load the library and never differentiate again.  (C generated from
the MX graph itself, CasADi's ``generate_dependencies``, evaluated the
derivatives through its maps about 3x slower than the virtual machine.)  Without a C compiler (or with
``BIPED_NO_JIT=1``) the NLP is expanded to CasADi's SX virtual machine
instead, with a one-line notice: the same numbers, slower.
"""

from __future__ import annotations

import functools
import hashlib
import os
import subprocess
import tempfile
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .cache import cache_dir, compiler_available, read_entry, warn_cache, write_entry

if TYPE_CHECKING:
    from .problems import StepConfig

__all__ = ["ipopt", "nlp_key", "simplified_oracle", "solver_options", "FAST_SOLVE_OPTIONS", "WARM_MU_INIT", "FLAGS"]

#: IPOPT's barrier parameter at the start of a warm start.  Measured and not
#: taken: 1e-7 (tol/10) saves one iteration of kelly2017 HS-25 at ratio 1 -> 1.05
#: (3 instead of 4) but costs three at 1.25 (9 instead of 6); the adaptive
#: barrier update saves one at 1.05, 0.8 and 1.25 but moves two of the
#: co-design chapter's multi-start candidates to the other optimum at r = 2.
WARM_MU_INIT = 1e-5

#: IPOPT options of :attr:`StepConfig.fast_solve` (KKT solves without MUMPS's scaling and residual checks).
FAST_SOLVE_OPTIONS: dict[str, Any] = {
    "ipopt.mumps_scaling": 0,
    "ipopt.mumps_permuting_scaling": 0,
    "ipopt.fast_step_computation": "yes",
}


def solver_options(config: StepConfig, warm: bool, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """The ``nlpsol`` options of a cold (``warm=False``) or warm-started solve of ``config``; ``extra`` wins."""
    opts: dict[str, Any] = {
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "print_time": False,
        "calc_lam_p": False,  # nothing reads the parameters' multipliers; they cost a sweep of the graph
        "ipopt.tol": config.tol,
        "ipopt.max_iter": config.max_iter,
    }
    if config.fast_solve:
        opts.update(FAST_SOLVE_OPTIONS)
    if not warm and config.multipliers == "zero":
        # no least-squares multiplier estimate: one KKT factorisation less (StepConfig.multipliers)
        opts["ipopt.constr_mult_init_max"] = 0.0
    elif warm:
        opts.update({
            "ipopt.warm_start_init_point": "yes",
            "ipopt.mu_init": WARM_MU_INIT,
            "ipopt.warm_start_bound_push": 1e-8,
            "ipopt.warm_start_slack_bound_push": 1e-8,
            "ipopt.warm_start_mult_bound_push": 1e-8,
        })
    opts.update(extra or {})
    return opts


#: Compiler flags of the oracle library (-O1: most of -O2's speed for a fraction of its compile time).
FLAGS: tuple[str, ...] = ("-O1", "-shared", "-fPIC")


def nlp_key(nlp: dict[str, Any]) -> str:
    """Hash of the NLP graph, the CasADi version and :data:`FLAGS` (hex, 20 characters)."""
    import casadi as ca

    fn = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])
    h = hashlib.sha256(fn.serialize().encode())
    h.update(ca.__version__.encode())
    h.update(" ".join(FLAGS).encode())
    return h.hexdigest()[:20]


@functools.lru_cache(maxsize=None)
def _notice(message: str) -> None:
    warnings.warn(message, RuntimeWarning, stacklevel=3)


_ORACLE_NAMES = {"grad_f": "nlp_grad_f", "jac_g": "nlp_jac_g", "hess_lag": "nlp_hess_l"}


def _build_library(nlp: dict[str, Any], lib: Path, cc: str) -> None:
    import casadi as ca

    fns = simplified_oracle(nlp)
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator("oracle.c")
        for key in _ORACLE_NAMES:
            gen.add(fns[key])
        gen.generate(tmp + os.sep)
        out = Path(tmp) / "oracle.so"
        subprocess.run([cc, *FLAGS, "-o", str(out), str(Path(tmp) / "oracle.c")],
                       check=True, capture_output=True, timeout=600)
        write_entry(lib, out.read_bytes())


def _custom_solver(name: str, nlp_fn: Any, custom: dict[str, Any], options: dict[str, Any]) -> Any:
    """IPOPT on the SX NLP ``nlp_fn: (x, p) -> (f, g)`` with the given derivative functions.

    The cost and constraints stay SX expressions even with compiled
    derivatives: ``nlpsol`` differentiates them once for its own
    bookkeeping, which an external function does not allow.
    """
    import casadi as ca

    x, p = nlp_fn.sx_in()
    f, g = nlp_fn(x, p)
    return ca.nlpsol(name, "ipopt", {"x": x, "p": p, "f": f, "g": g}, {**options, **custom})


def _library_solver(name: str, nlp: dict[str, Any], lib: Path, options: dict[str, Any]) -> Any:
    """IPOPT with the derivatives from the compiled library ``lib``."""
    import casadi as ca

    custom = {key: ca.external(fn, str(lib)) for key, fn in _ORACLE_NAMES.items()}
    return _custom_solver(name, simplified_oracle(nlp)["nlp"], custom, options)


_ORACLE_FORMAT = b"biped-oracle-2\n"
_ORACLE_PARTS = ("nlp", "grad_f", "jac_g", "hess_lag")


def _derivatives(nlp: dict[str, Any]) -> dict[str, Any]:
    """The NLP expanded to SX and IPOPT's oracle functions of it, each simplified by ``cse``."""
    import casadi as ca

    F = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]]).expand()
    x, p = F.sx_in()
    f, g = F(x, p)
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", g.numel())
    H = ca.triu(ca.hessian(lam_f * f + ca.dot(lam_g, g), x)[0])
    cse = {"cse": True}
    return {
        "nlp": ca.Function("nlp", [x, p], [f, g], ["x", "p"], ["f", "g"], cse),
        "grad_f": ca.Function("nlp_grad_f", [x, p], [f, ca.gradient(f, x)], ["x", "p"], ["f", "grad"], cse),
        "jac_g": ca.Function("nlp_jac_g", [x, p], [g, ca.jacobian(g, x)], ["x", "p"], ["g", "jac"], cse),
        "hess_lag": ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [H], ["x", "p", "lam_f", "lam_g"], ["hess"],
                                cse),
    }


def simplified_oracle(nlp: dict[str, Any]) -> dict[str, Any]:
    """IPOPT's oracle functions of ``nlp``, expanded to SX and simplified (``cse``), from the cache if there.

    Returns
    -------
    dict
        ``"nlp"``: ``(x, p) -> (f, g)``; ``"grad_f"``, ``"jac_g"``,
        ``"hess_lag"``: the custom derivative functions ``nlpsol`` accepts
        under these option names (the Hessian's upper triangle).
    """
    return _oracle(nlp_key(nlp), nlp)


def _oracle(key: str, nlp: dict[str, Any]) -> dict[str, Any]:
    cached = _MEMO.get(key)
    if cached is None:
        cached = _MEMO[key] = _load_or_build(key, nlp)
        while len(_MEMO) > 4:  # the cold and the warm solver of a few problems
            _MEMO.pop(next(iter(_MEMO)))
    return cached


_MEMO: dict[str, dict[str, Any]] = {}


def _load_or_build(key: str, nlp: dict[str, Any]) -> dict[str, Any]:
    import json
    import zlib

    import casadi as ca

    entry = cache_dir() / f"derivation-oracle-{key}.bin"
    data = read_entry(entry)
    if data is not None:
        try:
            if data.startswith(_ORACLE_FORMAT):
                parts = json.loads(zlib.decompress(data[len(_ORACLE_FORMAT):]))
                if isinstance(parts, dict) and set(parts) == set(_ORACLE_PARTS):
                    return {n: ca.Function.deserialize(parts[n]) for n in _ORACLE_PARTS}
        except (zlib.error, ValueError, TypeError, RuntimeError):
            pass
        warn_cache(f"cache entry {entry} cannot be read as an NLP oracle; rebuilding it")
    fns = _derivatives(nlp)
    text = json.dumps({n: fns[n].serialize() for n in _ORACLE_PARTS})
    write_entry(entry, _ORACLE_FORMAT + zlib.compress(text.encode(), 1))
    return fns


def _vm_solver(name: str, nlp: dict[str, Any], options: dict[str, Any], expand: bool, simplify: bool) -> Any:
    """IPOPT with its oracle in CasADi's virtual machine: SX (``expand``), simplified (``simplify``), or MX."""
    import casadi as ca

    if not (expand and simplify):
        return ca.nlpsol(name, "ipopt", nlp, {**options, "expand": expand})
    fns = simplified_oracle(nlp)
    return _custom_solver(name, fns["nlp"], {k: fns[k] for k in _ORACLE_NAMES}, options)


def ipopt(name: str, nlp: dict[str, Any], options: dict[str, Any], *, compiled: bool = True,
          expand: bool = True, simplify: bool = False) -> Any:
    """An IPOPT ``nlpsol`` for ``nlp`` (``{"x", "p", "f", "g"}``), compiled and cached when possible.

    Parameters
    ----------
    name : str
    nlp : dict
        CasADi MX or SX expressions.
    options : dict
        ``nlpsol`` options (IPOPT options as ``"ipopt.<name>"``).
    compiled : bool
        Use (and if needed build) the compiled library of the simplified
        oracle functions.
    expand : bool
        Without the library: expand the MX graph to SX (default; measured
        faster for every transcription) or leave it in MX.
    simplify : bool
        With ``expand``: the oracle functions simplified by
        :func:`simplified_oracle` (about half the evaluation time; the
        first build of an NLP takes about a second longer, later builds
        load them from the cache).  Other rounding, so iterates differ in
        the last digits from the plain expansion.

    Returns
    -------
    casadi.Function
    """
    import casadi as ca

    cc = compiler_available() if compiled else None
    if cc is None:
        if compiled:
            _notice("no C compiler found ($CC, gcc, cc): the NLP runs in CasADi's virtual machine")
        return _vm_solver(name, nlp, options, expand, simplify)
    lib = cache_dir() / "compiled" / f"oracle-{nlp_key(nlp)}.so"
    try:
        if read_entry(lib) is None:
            _build_library(nlp, lib, cc)
        return _library_solver(name, nlp, lib, options)
    except (OSError, subprocess.SubprocessError, RuntimeError) as exc:
        _notice(f"compiling the NLP failed ({type(exc).__name__}: {str(exc)[:80]}); "
                "using CasADi's virtual machine")
        return _vm_solver(name, nlp, options, expand, simplify)
