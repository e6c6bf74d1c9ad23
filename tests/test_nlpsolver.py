"""The NLP solver's oracles (biped.nlpsolver): the simplified oracle equals the plain one; damaged cache entries are rebuilt.

The cached library of the step NLP takes minutes to compile, so these tests
use a two-variable NLP through the same :func:`biped.nlpsolver.ipopt` path
(generation, gcc, the SHA-256-checked cache entry, loading); each run is a
fresh process against a temporary ``$BIPED_CACHE_DIR``, because a library
damaged while this process has it mapped could kill it (SIGBUS).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from biped.cache import compiler_available

needs_compiler = pytest.mark.skipif(compiler_available() is None, reason="no C compiler: the NLP is not compiled")

# Rosenbrock with a parameter and one constraint: x* = (1, 1), f* = 0
_SOLVE = """
import json, warnings
import casadi as ca
from biped.nlpsolver import ipopt
warnings.simplefilter("always")
x, p = ca.MX.sym("x", 2), ca.MX.sym("p")
nlp = {"x": x, "p": p, "f": (1 - x[0]) ** 2 + p * (x[1] - x[0] ** 2) ** 2, "g": x[0] + x[1]}
solver = ipopt("tiny", nlp, {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"}, compiled=True)
sol = solver(x0=[-1.2, 1.0], p=100.0, lbg=-10.0, ubg=10.0)
print(json.dumps({"f": float(sol["f"]), "x": sol["x"].full().ravel().tolist(), "ok": solver.stats()["success"]}))
"""


def _solve(root: Path) -> tuple[dict, str]:
    env = {**os.environ, "BIPED_CACHE_DIR": str(root), "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    proc = subprocess.run([sys.executable, "-c", _SOLVE], env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1]), proc.stderr


def _damage(lib: Path, how: str) -> None:
    data = bytearray(lib.read_bytes())
    if how == "truncated":
        lib.write_bytes(bytes(data[: len(data) // 3]))
    else:  # same size, 64 bytes inverted: only the digest can tell
        mid = len(data) // 2
        data[mid:mid + 64] = bytes(b ^ 0xFF for b in data[mid:mid + 64])
        lib.write_bytes(bytes(data))


@needs_compiler
@pytest.mark.parametrize("how", ["truncated", "overwritten"])
def test_damaged_compiled_nlp_is_detected_and_rebuilt(tmp_path, how):
    first, err = _solve(tmp_path)
    assert first["ok"] and first["x"] == pytest.approx([1.0, 1.0], abs=1e-6), first
    assert "virtual machine" not in err, err  # the compiled path was taken, not the fallback
    (lib,) = (tmp_path / "compiled").glob("oracle-*.so")
    good = lib.read_bytes()
    _damage(lib, how)
    hurt, err = _solve(tmp_path)
    assert hurt == first  # the same optimum from the rebuilt library
    warnings = [line for line in err.splitlines() if "CacheWarning" in line]
    assert len(warnings) == 1 and lib.name in warnings[0] and "rebuilding" in warnings[0], err
    assert lib.read_bytes() == good  # rebuilt: the same library (a deterministic compile) ...
    again, err = _solve(tmp_path)
    assert again == first and "CacheWarning" not in err  # ... and its record matches again


# ------------------------------------------------------- simplified oracle
def _step_nlp():
    from biped.optimisation import StepProblem, preset

    problem = StepProblem(preset("kelly2017", nodes=4, fast_solve=False))
    return problem, problem._nlp


def test_simplified_oracle_equals_casadis_own_derivatives(tmp_path, monkeypatch):
    import casadi as ca
    import numpy as np

    from biped import nlpsolver

    monkeypatch.setenv("BIPED_CACHE_DIR", str(tmp_path))
    problem, nlp = _step_nlp()
    fns = nlpsolver.simplified_oracle(nlp)
    plain = ca.nlpsol("plain", "ipopt", nlp, {"expand": True, "ipopt.print_level": 0, "print_time": False})
    rng = np.random.default_rng(3)
    P = problem.parameter_vector()
    for _ in range(3):
        w = problem.initial_guess(P) + 0.1 * rng.standard_normal(problem.n_w)
        lam = rng.standard_normal(problem.n_g)
        f, g = fns["nlp"](w, P)
        assert float(f) == pytest.approx(float(plain.get_function("nlp_f")(w, P)), rel=1e-12)
        np.testing.assert_allclose(np.asarray(g).ravel(), np.asarray(plain.get_function("nlp_g")(w, P)).ravel(),
                                   rtol=1e-12, atol=1e-12)
        J = fns["jac_g"](w, P)[1].sparse().toarray()
        J0 = plain.get_function("nlp_jac_g")(w, P)[1].sparse().toarray()
        np.testing.assert_allclose(J, J0, rtol=1e-10, atol=1e-10)
        H = fns["hess_lag"](w, P, 0.7, lam).sparse().toarray()
        H0 = np.triu(plain.get_function("nlp_hess_l")(w, P, 0.7, lam).sparse().toarray())
        np.testing.assert_allclose(np.triu(H + H.T - np.diag(np.diag(H))), np.triu(H0 + H0.T - np.diag(np.diag(H0))),
                                   rtol=1e-9, atol=1e-9)
    assert fns["hess_lag"].n_instructions() < plain.get_function("nlp_hess_l").n_instructions()


def test_damaged_oracle_entry_is_rebuilt_with_one_warning(tmp_path, monkeypatch):
    import warnings

    from biped import nlpsolver
    from biped.cache import CacheWarning

    monkeypatch.setenv("BIPED_CACHE_DIR", str(tmp_path))
    _, nlp = _step_nlp()
    nlpsolver._MEMO.clear()
    first = nlpsolver.simplified_oracle(nlp)
    (entry,) = tmp_path.glob("derivation-oracle-*.bin")
    good = entry.read_bytes()
    entry.write_bytes(good[: len(good) // 2])
    nlpsolver._MEMO.clear()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        again = nlpsolver.simplified_oracle(nlp)
    assert [str(w.message) for w in caught if issubclass(w.category, CacheWarning)] and entry.name in str(caught[0].message)
    assert entry.read_bytes() == good  # rebuilt, deterministically
    assert again["hess_lag"].n_instructions() == first["hess_lag"].n_instructions()
    nlpsolver._MEMO.clear()
    with warnings.catch_warnings():
        warnings.simplefilter("error", CacheWarning)
        nlpsolver.simplified_oracle(nlp)  # the rebuilt entry reads without a warning
    # an intact entry of another format (an older version wrote it) is rebuilt too
    from biped.cache import write_entry

    write_entry(entry, b"biped-oracle-1\nnot this version's")
    nlpsolver._MEMO.clear()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        nlpsolver.simplified_oracle(nlp)
    assert any("cannot be read as an NLP oracle" in str(w.message) for w in caught)
    assert entry.read_bytes() == good
