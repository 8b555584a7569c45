"""Duck-typed conversions between ROS messages and numpy (ROS-free).

These read attributes only, so they accept rclpy messages and the messages rosbags
deserializes alike; the offline analysis uses them without rclpy installed.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def yaw_to_quaternion(yaw_rad: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation by ``yaw_rad`` about z."""
    half = 0.5 * yaw_rad
    return 0.0, 0.0, math.sin(half), math.cos(half)


def quaternion_to_yaw(q: Any) -> float:
    """Yaw in rad (-π, π] of a quaternion message (attributes x, y, z, w)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def ns_to_s(t_ns: int) -> float:
    """Integer nanoseconds to seconds, correctly rounded.

    Every ns → s conversion (header stamps, bag log times) goes through here, so the same
    instant always becomes the same float.
    """
    return int(t_ns) / 1e9


def stamp_to_s(stamp: Any) -> float:
    """`builtin_interfaces/Time` to seconds (see :func:`ns_to_s`)."""
    return ns_to_s(int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec))


def s_to_sec_nanosec(t_s: float) -> tuple[int, int]:
    """Seconds to (sec, nanosec), rounded to the nearest nanosecond."""
    total_ns = int(round(t_s * 1e9))
    return total_ns // 1_000_000_000, total_ns % 1_000_000_000


def labels_of(msg: Any) -> tuple[str, ...]:
    """Labels of a Float64MultiArray written by :func:`adp_tracker.rosutil.labelled_array`."""
    if not msg.layout.dim:
        return ()
    return tuple(label for label in msg.layout.dim[0].label.split(',') if label)


def path_to_arrays(msg: Any) -> dict[str, np.ndarray]:
    """`nav_msgs/Path` to arrays ``t_s, x_m, y_m, yaw_rad``.

    ``t_s`` holds the poses' header stamps as they are; a path counts as time-parameterized
    when any stamp is non-zero (see :func:`path_is_stamped`).
    """
    n = len(msg.poses)
    out = {key: np.empty(n) for key in ('t_s', 'x_m', 'y_m', 'yaw_rad')}
    for i, pose_stamped in enumerate(msg.poses):
        stamp = pose_stamped.header.stamp
        out['t_s'][i] = stamp_to_s(stamp)
        out['x_m'][i] = pose_stamped.pose.position.x
        out['y_m'][i] = pose_stamped.pose.position.y
        out['yaw_rad'][i] = quaternion_to_yaw(pose_stamped.pose.orientation)
    return out


def path_is_stamped(t_s: np.ndarray) -> bool:
    """True when the poses carry stamps (any non-zero), i.e. the path defines q_d(t)."""
    return bool(np.any(np.asarray(t_s) != 0.0))
