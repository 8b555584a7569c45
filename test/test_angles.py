"""adp_tracker.core.angles: the three wraps agree on the angle and differ only where they say."""

from __future__ import annotations

from fractions import Fraction
import math
import random

import numpy as np
import pytest

from adp_tracker.core.angles import TWO_PI, wrap_angle, wrap_angle_exact, wrap_difference


def pairs(n: int = 20000) -> list[tuple[float, float]]:
    """Unwrapped headings: near each other (tracking) or anywhere within ±20 rad."""
    rng = random.Random(3)
    out = []
    for _ in range(n):
        a = rng.uniform(-20.0, 20.0)
        out.append((a, a + rng.gauss(0.0, 0.1) if rng.random() < 0.7 else rng.uniform(-20, 20)))
    return out


def test_wrap_difference_is_the_wrap_of_the_difference_rounded_its_own_way():
    values = [(wrap_difference(a, b), wrap_angle(a - b)) for a, b in pairs()]
    assert all(-math.pi < d <= math.pi for d, _ in values)
    assert max(abs(d - w) for d, w in values) < 1e-13
    # a different rounding, not the same function: it differs in the last bits sometimes
    assert any(d != w for d, w in values)
    assert wrap_difference(0.0, math.pi) == math.pi and wrap_difference(math.pi, 0.0) == math.pi


def test_wrap_angle_exact_keeps_small_differences_and_has_no_rounding():
    for small in (1e-17, -1e-15, 3e-300, 0.0):
        assert wrap_angle_exact(small) == small
    assert wrap_angle(1e-15) == 0.0   # what it is for: wrap_angle rounds this away
    for a in np.random.default_rng(5).uniform(-50.0, 50.0, 2000).tolist():
        r = wrap_angle_exact(a)
        assert -math.pi <= r <= math.pi
        assert r == pytest.approx(wrap_angle(a), abs=1e-13) or abs(r) == pytest.approx(math.pi)
        # exactly a − n·2π (of the float 2π), in rational arithmetic
        n = round((a - r) / TWO_PI)
        assert Fraction(a) - Fraction(r) == n * Fraction(TWO_PI)
    assert wrap_angle_exact(-math.pi) == -math.pi and wrap_angle(-math.pi) == math.pi
