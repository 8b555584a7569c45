"""core.scalar.clamp: the same float as min(max(v, lo), hi) for every input, bit for bit."""

from __future__ import annotations

import itertools
import math

from adp_tracker.core.scalar import clamp


def _bits(value: float) -> tuple[bool, float, bool]:
    """What tells two floats apart: NaN-ness, the value, and the sign (of a zero too)."""
    return math.isnan(value), 0.0 if math.isnan(value) else value, math.copysign(1.0, value) < 0


VALUES = (-math.inf, -2.5, -1.0, -0.0, 0.0, 1e-300, 0.5, 1.0, 3.0, math.inf, math.nan)


def test_clamp_is_min_of_max_for_every_value_and_bound():
    # ordered, equal, crossed (lo > hi) and NaN bounds, signed zeros, infinities
    for value, lo, hi in itertools.product(VALUES, repeat=3):
        assert _bits(clamp(value, lo, hi)) == _bits(min(max(value, lo), hi)), (value, lo, hi)


def test_clamp_limits_to_the_bounds():
    assert clamp(2.0, -1.0, 1.0) == 1.0
    assert clamp(-2.0, -1.0, 1.0) == -1.0
    assert clamp(0.25, -1.0, 1.0) == 0.25
    assert math.isnan(clamp(math.nan, -1.0, 1.0))
