"""Duck-typed conversions between ROS messages and numpy (ROS-free).

These read attributes only, so they accept rclpy messages and the messages rosbags
deserializes alike; the offline analysis uses them without rclpy installed. The protocols
below name the attributes read.
"""

from __future__ import annotations

from collections.abc import Sequence
import math
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

__all__ = ['PathLike', 'QuaternionLike', 'StampLike', 'ns_to_s', 'path_to_arrays',
           'quaternion_to_yaw', 's_to_sec_nanosec', 'stamp_to_s', 'yaw_of_quaternion',
           'yaw_to_quaternion']


class QuaternionLike(Protocol):
    """`geometry_msgs/Quaternion`: x, y, z, w."""

    x: float
    y: float
    z: float
    w: float


class StampLike(Protocol):
    """`builtin_interfaces/Time`: sec [s], nanosec [ns]."""

    sec: int
    nanosec: int


class _PointLike(Protocol):
    x: float
    y: float


# nested messages are read-only properties: a protocol then matches them covariantly


class _PoseLike(Protocol):
    """`geometry_msgs/Pose`: position and orientation."""

    @property
    def position(self) -> _PointLike: ...
    @property
    def orientation(self) -> QuaternionLike: ...


class _HeaderLike(Protocol):
    """`std_msgs/Header`: the stamp (the frame is not read)."""

    @property
    def stamp(self) -> StampLike: ...


class _StampedLike(Protocol):
    """Any message with a `std_msgs/Header`."""

    @property
    def header(self) -> _HeaderLike: ...


class _PoseStampedLike(_StampedLike, Protocol):
    """`geometry_msgs/PoseStamped`: the header's stamp and the pose."""

    @property
    def pose(self) -> _PoseLike: ...


class PathLike(Protocol):
    """`nav_msgs/Path`: the stamped poses (the header is not read)."""

    @property
    def poses(self) -> Sequence[_PoseStampedLike]: ...


def yaw_to_quaternion(yaw_rad: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation by ``yaw_rad`` about z."""
    half = 0.5 * yaw_rad
    return 0.0, 0.0, math.sin(half), math.cos(half)


def quaternion_to_yaw(q: QuaternionLike) -> float:
    """Yaw in rad (-π, π] of a quaternion message (attributes x, y, z, w)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def yaw_of_quaternion(x: float, y: float, z: float, w: float) -> float:
    """:func:`quaternion_to_yaw` of the quaternion (x, y, z, w) given as numbers."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def ns_to_s(t_ns: int) -> float:
    """Integer nanoseconds to seconds, correctly rounded.

    Every ns → s conversion (header stamps, bag log times) goes through here, so the same
    instant always becomes the same float.
    """
    return int(t_ns) / 1e9


def stamp_to_s(stamp: StampLike) -> float:
    """`builtin_interfaces/Time` to seconds (see :func:`ns_to_s`)."""
    return ns_to_s(int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec))


def s_to_sec_nanosec(t_s: float) -> tuple[int, int]:
    """Seconds to (sec, nanosec), rounded to the nearest nanosecond."""
    total_ns = int(round(t_s * 1e9))
    return total_ns // 1_000_000_000, total_ns % 1_000_000_000


def path_to_arrays(msg: PathLike) -> dict[str, NDArray[np.float64]]:
    """`nav_msgs/Path` to arrays ``t_s, x_m, y_m, yaw_rad``.

    ``t_s`` holds the poses' header stamps as they are; a path counts as time-parameterized
    when any stamp is non-zero (see :func:`adp_tracker.path.path_is_stamped`).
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
