"""Pose arrays from one frame into another by a planar transform (ROS-free)."""

from __future__ import annotations

from collections.abc import Mapping
import math

import numpy as np
from numpy.typing import NDArray

__all__ = ['transform_arrays']


def transform_arrays(arrays: Mapping[str, NDArray[np.float64]], x_m: float, y_m: float,
                     yaw_rad: float) -> dict[str, NDArray[np.float64]]:
    """``arrays`` (``x_m``, ``y_m``, ``yaw_rad``, other keys as they are) in the target frame.

    (``x_m``, ``y_m``, ``yaw_rad``) is the source frame's pose in the target frame (what a
    TF lookup of target ← source gives): p_target = R(yaw)·p_source + (x, y).
    """
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    out = dict(arrays)
    x, y = np.asarray(arrays['x_m'], dtype=float), np.asarray(arrays['y_m'], dtype=float)
    out['x_m'] = c * x - s * y + x_m
    out['y_m'] = s * x + c * y + y_m
    if arrays.get('yaw_rad') is not None:
        out['yaw_rad'] = np.asarray(arrays['yaw_rad'], dtype=float) + yaw_rad
    return out
