"""The nbval sanitizer hides what varies run to run, and no physics number.

``tests/nbval_sanitize.cfg`` is applied by ``make test`` (stage nbval) to the
stored and the fresh outputs of every notebook before they are compared.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from nbval.plugin import get_sanitize_patterns

CFG = Path(__file__).with_name("nbval_sanitize.cfg")


def sanitize(text: str) -> str:
    for regex, replace in get_sanitize_patterns(CFG.read_text(encoding="utf8")):
        text = re.sub(regex, replace, text)
    return text


def test_every_pattern_compiles():
    patterns = get_sanitize_patterns(CFG.read_text(encoding="utf8"))
    assert len(patterns) >= 8
    for regex, _ in patterns:
        re.compile(regex)


@pytest.mark.parametrize(
    ("run1", "run2"),
    [
        ("wall time: 12.3 ms per step", "wall time: 9.1 ms per step"),
        ("Wall time, 1 s of motion, rk4: 0.41 ms", "Wall time, 1 s of motion, rk4: 0.52 ms"),
        ("CPU times: user 1.2 s, sys: 3 ms, total: 1.2 s", "CPU times: user 2 s, sys: 1 ms, total: 2 s"),
        ("Wall time: 3.2 s", "Wall time: 2.9 s"),
        ("12.3 ms ± 1.2 ms per loop (mean ± std. dev. of 7 runs, 100 loops each)",
         "9.8 ms ± 0.4 ms per loop (mean ± std. dev. of 7 runs, 100 loops each)"),
        ("<Figure at 0x7f3a2b4c5d60>", "<Figure at 0x7f11aa22bb33>"),
        ("100%|##########| 50/50 [00:01<00:00, 40.1it/s]", "100%|##########| 50/50 [00:02<00:00, 25.0it/s]"),
        ('"model_id": "0123456789abcdef0123456789abcdef"', '"model_id": "fedcba9876543210fedcba9876543210"'),
        ('<img id="_anim_img7c6f1e0d2b3a49c8a1e2f3d4c5b6a7e8">', '<img id="_anim_img00112233445566778899aabbccddeeff">'),
        ("Total seconds in IPOPT                               = 0.123",
         "Total seconds in IPOPT                               = 0.456"),
    ],
)
def test_run_to_run_noise_is_hidden(run1, run2):
    assert sanitize(run1) == sanitize(run2)


@pytest.mark.parametrize(
    ("run1", "run2"),
    [
        ("step duration T = 0.5435 s", "step duration T = 0.5436 s"),
        ("heel strike at t = 0.341 s", "heel strike at t = 0.342 s"),
        ("cost 6534.0 N²m²s", "cost 6534.1 N²m²s"),
        ("RK4 h = 0.02 s: error 1.89e-04", "RK4 h = 0.02 s: error 1.90e-04"),
        ("IPOPT: Solve_Succeeded after 19 iterations", "IPOPT: Solve_Succeeded after 20 iterations"),
        ("M[0, 0] = 33.5424", "M[0, 0] = 33.5425"),
    ],
)
def test_physics_numbers_are_compared(run1, run2):
    assert sanitize(run1) != sanitize(run2)
