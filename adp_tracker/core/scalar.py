"""Scalar float helpers for the per-step code (ROS-free, no numpy).

The control step, the observers and the governor run on Python floats; CPython's ``min`` and
``max`` builtins cost ~0.3 µs a pair there (argument-tuple iteration), a comparison ~0.03 µs.
:func:`clamp` is ``min(max(value, lo), hi)`` in comparisons, the same result for every input
(NaN and signed zeros included), so the numbers stay bit-identical.
"""

from __future__ import annotations

__all__ = ['clamp']


def clamp(value: float, lo: float, hi: float) -> float:
    """``min(max(value, lo), hi)``, exactly (``hi`` when ``lo`` > ``hi``).

    As the builtins: ``max`` takes ``lo`` only when ``lo > value``, ``min`` takes ``hi`` only
    when ``hi <`` the result, so a NaN ``value`` stays NaN and NaN bounds are ignored.
    """
    if lo > value:
        value = lo
    return hi if hi < value else value
