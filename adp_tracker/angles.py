"""Angle helpers shared by the whole package (ROS-free): the one ``wrap_angle``."""

from __future__ import annotations

import math
from typing import overload

import numpy as np
from numpy.typing import NDArray

__all__ = ['TWO_PI', 'wrap_angle']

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
