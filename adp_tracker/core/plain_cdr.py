"""Reading little-endian plain CDR (XCDR1) bytes without a message object (ROS-free).

The one hand-written CDR reader: the bag analysis' fast field extraction
(:mod:`adp_tracker.bag.cdr`) and the controller's reference path
(:func:`adp_tracker.ros.messages.path_arrays_from_cdr`) both read through it. Offsets ``p`` are
relative to the payload after the 4-byte encapsulation header (where XCDR1 aligns from), so a
field at payload offset ``p`` is at ``data[4 + p]``. A reader raises one of
:data:`DECODE_ERRORS` on bytes of another layout; the callers then use a full decoder.
"""

from __future__ import annotations

import math
import struct
from typing import Final

import numpy as np
from numpy.typing import NDArray

__all__ = ['CDR_LE', 'DECODE_ERRORS', 'align', 'header_from_cdr', 'joint_state_from_cdr',
           'odometry_pose_from_cdr', 'path_from_cdr', 'stamp_at', 'string_at',
           'twist_stamped_from_cdr']

CDR_LE: Final = b'\x00\x01'
"""Encapsulation header of little-endian plain CDR, the only layout read here."""

DECODE_ERRORS: Final = (struct.error, ValueError, UnicodeDecodeError, IndexError)
"""What a reader raises on bytes it cannot parse."""

_U32 = struct.Struct('<I').unpack_from
_STAMP = struct.Struct('<iI').unpack_from
_SEVEN = struct.Struct('<7d').unpack_from
_SIX = struct.Struct('<6d').unpack_from


def align(p: int, n: int) -> int:
    """``p`` rounded up to a multiple of ``n`` (a power of two): the field's aligned offset."""
    return (p + n - 1) & -n


def string_at(d: bytes, p: int) -> tuple[int, str]:
    """Payload offset after the string at (aligned) ``p``, and the string."""
    p = align(p, 4)
    (n,) = _U32(d, 4 + p)
    if n == 0 or 4 + p + 4 + n > len(d):
        raise ValueError('bad string length')
    return p + 4 + n, d[8 + p:8 + p + n - 1].decode()


def stamp_at(d: bytes, p: int) -> tuple[int, int]:
    """Payload offset after the ``builtin_interfaces/Time`` at (aligned) ``p``, and it in ns."""
    p = align(p, 4)
    sec: int
    nsec: int
    sec, nsec = _STAMP(d, 4 + p)
    return p + 8, sec * 1_000_000_000 + nsec


def _pose_offsets(body: memoryview, p: int, count: int
                  ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Payload offsets of each pose (its stamp) and of its 7 doubles (position, orientation).

    After the first pose (which may start off the 8-byte grid) poses whose frame_ids have one
    length follow at one stride: checked with numpy; otherwise walked one at a time.
    """
    starts, dstarts = np.empty(count, np.int64), np.empty(count, np.int64)
    for i in range(count):
        (n_id,) = _U32(body, p + 8)
        starts[i], d = p, align(p + 12 + n_id, 8)
        dstarts[i], p = d, d + 56
        rest = count - i - 1
        if i == 0 and rest:
            (n_id,) = _U32(body, p + 8)
            stride = align(12 + n_id, 8) + 56
            if p + rest * stride <= len(body) and np.all(np.ndarray(
                    (rest,), '<u4', body, p + 8, (stride,)) == n_id):
                starts[1:] = p + stride * np.arange(rest, dtype=np.int64)
                dstarts[1:] = starts[1:] + align(12 + n_id, 8)
                return starts, dstarts
    if count and p > len(body):
        raise ValueError('poses run past the end of the message')
    return starts, dstarts


def path_from_cdr(data: bytes) -> tuple[str, dict[str, NDArray[np.float64]]]:
    """`nav_msgs/Path` → (header frame_id, arrays ``t_s, x_m, y_m, yaw_rad``).

    The values of :func:`adp_tracker.ros.msgconv.path_to_arrays` of the decoded message, read
    with numpy (no Python object per pose: for 100 000 poses those take seconds).
    """
    if data[:2] != CDR_LE:
        raise ValueError('not little-endian plain CDR')
    p, _ = stamp_at(data, 0)                        # header.stamp
    p, frame_id = string_at(data, p)                # header.frame_id
    p = align(p, 4)
    (count,) = _U32(data, 4 + p)
    body = memoryview(data)[4:]
    starts, dstarts = _pose_offsets(body, p + 4, count)
    words = np.frombuffer(body, '<u4', len(body) // 4)
    sec, nanosec = words[starts // 4].view('<i4').astype(np.int64), words[starts // 4 + 1]
    values = np.frombuffer(body, '<f8', len(body) // 8)[dstarts[:, None] // 8 + np.arange(7)]
    qx, qy, qz, qw = values[:, 3], values[:, 4], values[:, 5], values[:, 6]
    with np.errstate(all='ignore'):  # NaN/inf in a bad message: refused by the path check
        num, den = 2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz)
    # math.atan2 as msgconv.quaternion_to_yaw (numpy's arctan2 differs in the last bit)
    yaw = np.array([math.atan2(a, b) for a, b in zip(num.tolist(), den.tolist(), strict=True)])
    t_s = (sec * 1_000_000_000 + nanosec.astype(np.int64)) / 1e9
    return frame_id, {'t_s': t_s, 'x_m': values[:, 0].copy(), 'y_m': values[:, 1].copy(),
                      'yaw_rad': yaw}


def header_from_cdr(d: bytes) -> tuple[int, int, int, str]:
    """A message that starts with a `std_msgs/Header`: (offset after it, sec, nanosec, frame_id).

    ValueError on bytes that are not little-endian plain CDR.
    """
    if d[:2] != CDR_LE:
        raise ValueError('not little-endian plain CDR')
    sec: int
    nanosec: int
    sec, nanosec = _STAMP(d, 4)
    p, frame_id = string_at(d, 8)
    return p, sec, nanosec, frame_id


def odometry_pose_from_cdr(d: bytes) -> tuple[int, int, str, tuple[float, ...]]:
    """`nav_msgs/Odometry` → (stamp sec, nanosec, header frame_id, pose.pose's 7 doubles).

    The doubles: position x, y, z [m], orientation x, y, z, w.
    """
    p, sec, nanosec, frame_id = header_from_cdr(d)
    p, _ = string_at(d, p)                          # child_frame_id
    return sec, nanosec, frame_id, _SEVEN(d, 4 + align(p, 8))


def joint_state_from_cdr(d: bytes) -> tuple[int, int, list[str], tuple[float, ...]]:
    """`sensor_msgs/JointState` → (stamp sec, nanosec, names, positions [rad or m])."""
    p, sec, nanosec, _ = header_from_cdr(d)
    p = align(p, 4)
    (count,) = _U32(d, 4 + p)
    p += 4
    names = []
    for _ in range(count):
        p, name = string_at(d, p)
        names.append(name)
    p = align(p, 4)
    (n_pos,) = _U32(d, 4 + p)
    positions = struct.unpack_from(f'<{n_pos}d', d, 4 + align(p + 4, 8)) if n_pos else ()
    return sec, nanosec, names, positions


def twist_stamped_from_cdr(d: bytes) -> tuple[int, int, float, float]:
    """`geometry_msgs/TwistStamped` → (stamp sec, nanosec, linear.x, angular.z)."""
    p, sec, nanosec, _ = header_from_cdr(d)
    vx, _, _, _, _, wz = _SIX(d, 4 + align(p, 8))
    return sec, nanosec, vx, wz
