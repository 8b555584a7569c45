"""Angle helpers shared by the whole package (ROS-free): one wrap per meaning.

- :func:`wrap_angle`: an angle into (-π, π], floats or arrays: the default;
- :func:`wrap_difference`: a heading error wrap(a − b), rounded as the tracking errors always
  were (π − a + b), so that every recorded heading error stays bit-identical;
- :func:`wrap_angle_exact`: into [-π, π] without any rounding (IEEE remainder), for a small
  difference of two headings that is integrated or compared, which it returns unchanged.
"""

from __future__ import annotations

import math
from typing import overload

import numpy as np
from numpy.typing import NDArray

__all__ = ['TWO_PI', 'wrap_angle', 'wrap_angle_exact', 'wrap_difference']

TWO_PI = 2.0 * math.pi


@overload
def wrap_angle(a: float) -> float: ...


@overload
def wrap_angle(a: NDArray[np.float64]) -> NDArray[np.float64]: ...


def wrap_angle(a: float | NDArray[np.float64]) -> float | NDArray[np.float64]:
    """Angle(s) [rad] wrapped into (-π, π]; a float in gives a float, an array an array."""
    if isinstance(a, float | int):
        return math.pi - math.fmod(math.fmod(math.pi - a, TWO_PI) + TWO_PI, TWO_PI)
    arr = np.asarray(a, dtype=float)
    return math.pi - np.mod(math.pi - arr, TWO_PI)


def wrap_difference(a_rad: float, b_rad: float) -> float:
    """wrap(a − b) into (-π, π] [rad], evaluated as π − a + b (a − b is never formed).

    The same angle as ``wrap_angle(a_rad - b_rad)`` but rounded differently (they differ in
    the last bits for a few per cent of pairs, by up to ~1e-14 rad): the heading errors of
    :func:`~adp_tracker.path.tracking_errors` and of the projection have always been
    computed this way, and keeping it keeps every recorded run's errors and every
    controller that reads them bit-identical. Use it for those heading errors only.
    """
    return math.pi - math.fmod(math.fmod(math.pi - a_rad + b_rad, TWO_PI) + TWO_PI, TWO_PI)


def wrap_angle_exact(a: float) -> float:
    """Angle ``a`` [rad] wrapped into [-π, π] exactly: a − n·2π, no rounding (IEEE remainder).

    For a small difference of two headings that is integrated or compared (the slip
    observer's yaw innovation, the odometry's turn in one period): it comes back unchanged,
    where :func:`wrap_angle`'s π − a and + 2π round it to a multiple of ~9e-16 rad (1e-15
    becomes 0). At an odd multiple of π, n is rounded to even: -π stays -π.
    """
    return math.remainder(a, TWO_PI)
