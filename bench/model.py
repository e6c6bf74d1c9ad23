"""Benchmark of the model: derivation, cached start-up and one call of M and C.

Run: ``.venv/bin/python bench/model.py``.  Prints a table.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import timeit

import numpy as np

STARTUP = (
    "import time; t = time.perf_counter(); import biped; m = biped.Model(); "
    "m.mass_matrix([0.1] * 5); print(time.perf_counter() - t)"
)


def startup_seconds(cache: str) -> float:
    env = {**os.environ, "BIPED_CACHE_DIR": cache}
    out = subprocess.run([sys.executable, "-c", STARTUP], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout)


def per_call_us(fn, number: int = 5000) -> float:
    return min(timeit.repeat(fn, number=number, repeat=5)) / number * 1e6


def main() -> None:
    with tempfile.TemporaryDirectory() as cache:
        cold = startup_seconds(cache)
        warm = min(startup_seconds(cache) for _ in range(3))
    import biped
    from biped.dynamics import derive

    rng = np.random.default_rng(0)
    q, dq = rng.normal(size=5), rng.normal(size=5)
    m = biped.Model()
    fn = biped.symbolic_functions()
    Qs, DQs = rng.normal(size=(5, 1000)), rng.normal(size=(5, 1000))
    M_map, C_map = fn.mass_matrix.map(1000), fn.bias.map(1000)
    rows = [
        ("first import + derivation + model (empty cache)", f"{cold:.2f} s"),
        ("  of which the sympy derivation", f"{derive().seconds:.2f} s (as recorded when cached)"),
        ("import biped + Model() + one M (cached)", f"{warm:.3f} s"),
        ("mass_matrix, numpy", f"{per_call_us(lambda: m.mass_matrix(q)):.1f} µs"),
        ("bias, numpy", f"{per_call_us(lambda: m.bias(q, dq)):.1f} µs"),
        ("mass_matrix, CasADi Function (from Python)", f"{per_call_us(lambda: fn.mass_matrix(q, m.p)):.1f} µs"),
        ("bias, CasADi Function (from Python)", f"{per_call_us(lambda: fn.bias(q, dq, m.p)):.1f} µs"),
        ("mass_matrix, CasADi, per evaluation in a map of 1000", f"{per_call_us(lambda: M_map(Qs, m.p), 50) / 1000:.2f} µs"),
        ("bias, CasADi, per evaluation in a map of 1000", f"{per_call_us(lambda: C_map(Qs, DQs, m.p), 50) / 1000:.2f} µs"),
    ]
    width = max(len(r[0]) for r in rows)
    print(f"{'quantity':<{width}}  value")
    print("-" * (width + 24))
    for name, value in rows:
        print(f"{name:<{width}}  {value}")


if __name__ == "__main__":
    main()
