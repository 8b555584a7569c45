"""CDR decoding: the rosbags typestore, and fast paths for the fields the analysis reads.

The analysis needs a few fields of many messages (odometry pose, the steering joint, labelled
Float64MultiArrays, Twist). Deserializing each message into a rosbags object dominates the
reading time, so each :class:`FieldDecoder` takes its fields straight from little-endian CDR
(XCDR1: the alignment of a field is relative to the payload after the 4-byte encapsulation
header) and falls back to the rosbags decoder for anything it cannot parse; both paths give
the same row (tested field by field in ``test/test_bag.py``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from functools import cache
import math
import struct
from typing import TYPE_CHECKING, ClassVar, Final, Generic, Protocol, TypeVar

import numpy as np
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.stores import ros2_jazzy as jazzy

from adp_tracker import interfaces as itf
from adp_tracker import msgconv

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

__all__ = [
    'ARRAY', 'CDR_LE', 'JOINT_STATE', 'ODOMETRY', 'PATH', 'TWIST', 'DecodedRows', 'FieldDecoder',
    'RosbagsMessage',
    'array_from_cdr', 'array_from_msg', 'joint_from_cdr', 'joint_from_msg', 'odom_from_cdr',
    'odom_from_msg', 'steer_of', 'twist_from_cdr', 'twist_from_msg', 'typestore',
]

CDR_LE: Final = b'\x00\x01'
"""Encapsulation header of little-endian plain CDR, the only layout the fast paths read."""

# Exceptions a fast path raises on bytes it cannot parse (then the rosbags decoder is used).
FAST_PATH_ERRORS: Final = (struct.error, ValueError, UnicodeDecodeError, IndexError)

# rosbags' message classes of ROS 2 Jazzy (the typestore's own classes)
Twist = jazzy.geometry_msgs__msg__Twist
Odometry = jazzy.nav_msgs__msg__Odometry
PathMsg = jazzy.nav_msgs__msg__Path
JointState = jazzy.sensor_msgs__msg__JointState
Float64MultiArray = jazzy.std_msgs__msg__Float64MultiArray

MsgT = TypeVar('MsgT')
RowT = TypeVar('RowT')


class RosbagsMessage(Protocol):
    """A rosbags message object (``typestore().types[...]`` instance)."""

    __msgtype__: ClassVar[str]


@cache
def typestore() -> Typestore:
    """The ROS 2 Jazzy typestore of rosbags (message classes, CDR (de)serialization)."""
    return get_typestore(Stores.ROS2_JAZZY)


@dataclass(frozen=True)
class FieldDecoder(Generic[MsgT, RowT]):
    """The fields of one message type as a row, from CDR bytes (fast) or a message (slow)."""

    msgtype: str
    msgclass: type[MsgT]
    from_cdr: Callable[[bytes], RowT] | None  # None: always through rosbags
    from_msg: Callable[[MsgT], RowT]

    def decode(self, data: bytes) -> RowT:
        """The row of one serialized message; raises (rosbags' errors) when undecodable."""
        if self.from_cdr is not None and data[:2] == CDR_LE:
            try:
                return self.from_cdr(data)
            except FAST_PATH_ERRORS:
                pass
        return self.decode_slow(data)

    def decode_slow(self, data: bytes) -> RowT:
        """The row of one serialized message through the rosbags decoder."""
        msg = typestore().deserialize_cdr(data, self.msgtype)
        if not isinstance(msg, self.msgclass):
            raise TypeError(f'{self.msgtype}: decoded as {type(msg).__name__}')
        return self.from_msg(msg)

    def decode_rows(self, messages: Iterable[tuple[int, str, bytes]]) -> DecodedRows[RowT]:
        """The rows of ``(t, msgtype, cdr bytes)`` messages, as :meth:`decode` each.

        One loop for the hot path of ``read_run``; it stops at a message of another type
        (``DecodedRows.other_type``, no rows).
        """
        fast, header, msgtype = self.from_cdr, CDR_LE, self.msgtype
        rows: list[tuple[int, RowT]] = []
        bad = 0
        for t, other, data in messages:
            if other != msgtype:
                return DecodedRows([], 0, other)
            if fast is not None and data[:2] == header:
                try:
                    rows.append((t, fast(data)))
                    continue
                except FAST_PATH_ERRORS:
                    pass
            try:
                rows.append((t, self.decode_slow(data)))
            except Exception:  # noqa: BLE001 - a corrupted message: skipped, counted
                bad += 1
        return DecodedRows(rows, bad)


@dataclass(frozen=True)
class DecodedRows(Generic[RowT]):
    """Rows ``[(t, row)]`` of a topic, the count of undecodable messages, a wrong type."""

    rows: list[tuple[int, RowT]]
    undecodable: int = 0
    other_type: str | None = None  # a message of another type was met: no rows


def _align(p: int, n: int) -> int:
    return (p + n - 1) & -n


def _string_at(d: bytes, p: int) -> tuple[int, str]:
    """Payload offset after the string at (aligned) ``p``, and the string."""
    p = _align(p, 4)
    (n,) = struct.unpack_from('<I', d, 4 + p)
    if n == 0 or 4 + p + 4 + n > len(d):
        raise ValueError('bad string length')
    return p + 4 + n, d[8 + p:8 + p + n - 1].decode()


def odom_from_cdr(d: bytes) -> tuple[int, float, float, float]:
    """Odometry → (header stamp ns, x m, y m, yaw rad) from CDR bytes."""
    sec: int
    nsec: int
    sec, nsec = struct.unpack_from('<iI', d, 4)     # header.stamp
    p, _ = _string_at(d, 8)                         # header.frame_id
    p, _ = _string_at(d, p)                         # child_frame_id
    x, y, _, qx, qy, qz, qw = struct.unpack_from('<7d', d, 4 + _align(p, 8))
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return sec * 1_000_000_000 + nsec, x, y, yaw


def odom_from_msg(m: Odometry) -> tuple[int, float, float, float]:
    """Odometry → (header stamp ns, x m, y m, yaw rad) from a rosbags message."""
    st = m.header.stamp
    return (int(st.sec) * 1_000_000_000 + int(st.nanosec), float(m.pose.pose.position.x),
            float(m.pose.pose.position.y), msgconv.quaternion_to_yaw(m.pose.pose.orientation))


def steer_of(names: Sequence[str], position: Sequence[float] | np.ndarray) -> float:
    """Position of the steering joint [rad] (the first joint if unnamed; NaN if absent)."""
    idx = names.index(itf.STEERING_JOINT) if itf.STEERING_JOINT in names else 0
    return float(position[idx]) if len(position) > idx else math.nan


def joint_from_cdr(d: bytes) -> tuple[int, float]:
    """JointState → (header stamp ns, steering angle rad) from CDR bytes."""
    sec: int
    nsec: int
    sec, nsec = struct.unpack_from('<iI', d, 4)
    p, _ = _string_at(d, 8)
    p = _align(p, 4)
    (count,) = struct.unpack_from('<I', d, 4 + p)
    p += 4
    names = []
    for _ in range(count):
        p, name = _string_at(d, p)
        names.append(name)
    p = _align(p, 4)
    (n_pos,) = struct.unpack_from('<I', d, 4 + p)
    pos = struct.unpack_from(f'<{n_pos}d', d, 4 + _align(p + 4, 8)) if n_pos else ()
    return sec * 1_000_000_000 + nsec, steer_of(names, pos)


def joint_from_msg(m: JointState) -> tuple[int, float]:
    """JointState → (header stamp ns, steering angle rad) from a rosbags message."""
    st = m.header.stamp
    return int(st.sec) * 1_000_000_000 + int(st.nanosec), steer_of(list(m.name), m.position)


def array_from_cdr(d: bytes) -> tuple[str, np.ndarray]:
    """Float64MultiArray → (label of the first dimension, data) from CDR bytes."""
    (n_dim,) = struct.unpack_from('<I', d, 4)
    p, label = 4, ''
    for i in range(n_dim):
        p, text = _string_at(d, p)
        label = text if i == 0 else label
        p = _align(p, 4) + 8                        # size, stride
    p = _align(p, 4) + 4                            # data_offset
    (count,) = struct.unpack_from('<I', d, 4 + p)
    if count == 0:                                  # no element: no alignment padding either
        return label, np.zeros(0)
    start = 4 + _align(p + 4, 8)
    if start + 8 * count > len(d):
        raise ValueError('bad data length')
    return label, np.frombuffer(d, '<f8', count, start).astype(float)


def array_from_msg(m: Float64MultiArray) -> tuple[str, np.ndarray]:
    """Float64MultiArray → (label of the first dimension, data) from a rosbags message."""
    return (m.layout.dim[0].label if m.layout.dim else '', np.asarray(m.data, dtype=float))


def twist_from_cdr(d: bytes) -> tuple[float, float]:
    """Twist → (linear.x, angular.z) from CDR bytes."""
    vx, _, _, _, _, wz = struct.unpack_from('<6d', d, 4)
    return vx, wz


def twist_from_msg(m: Twist) -> tuple[float, float]:
    """Twist → (linear.x, angular.z) from a rosbags message."""
    return float(m.linear.x), float(m.angular.z)


ODOMETRY: Final = FieldDecoder('nav_msgs/msg/Odometry', Odometry, odom_from_cdr, odom_from_msg)
JOINT_STATE: Final = FieldDecoder('sensor_msgs/msg/JointState', JointState, joint_from_cdr,
                                  joint_from_msg)
ARRAY: Final = FieldDecoder('std_msgs/msg/Float64MultiArray', Float64MultiArray,
                            array_from_cdr, array_from_msg)
TWIST: Final = FieldDecoder('geometry_msgs/msg/Twist', Twist, twist_from_cdr, twist_from_msg)
PATH: Final = FieldDecoder('nav_msgs/msg/Path', PathMsg, None, lambda m: m)
"""The reference path as a rosbags message (read once per run: no fast path)."""
