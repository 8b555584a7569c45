"""CDR decoding: the rosbags typestore, and fast paths for the fields the analysis reads.

The analysis needs a few fields of many messages (odometry pose, the steering joint, labelled
Float64MultiArrays, commands as Twist, TwistStamped or AckermannDriveStamped, /tf transforms).
Deserializing each message into a rosbags object dominates the
reading time, so each :class:`FieldDecoder` takes its fields straight from little-endian CDR
(XCDR1, read with :mod:`adp_tracker.core.plain_cdr`, the reader the controller's path decoding
shares) and falls back to the rosbags decoder for anything it cannot parse; both paths give
the same row (tested field by field in ``test/test_cdr.py``).

``ackermann_msgs`` is not in rosbags' Jazzy store: :func:`typestore` registers its two message
types from their ``.msg`` definitions (:data:`ACKERMANN_DEFINITIONS`, rosbags'
``get_types_from_msg``), so field bags with Ackermann commands decode (and tests can write them).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
import functools
from functools import cache
import math
import struct
from typing import TYPE_CHECKING, Any, ClassVar, Final, Generic, Protocol, TypeVar, cast

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.stores import ros2_jazzy as jazzy

from adp_tracker.core import interfaces as itf
from adp_tracker.core.plain_cdr import (
    CDR_LE,
    DECODE_ERRORS,
    align,
    joint_state_from_cdr,
    stamp_at,
    string_at,
)
from adp_tracker.ros import msgconv

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

__all__ = [
    'ACKERMANN', 'ACKERMANN_DEFINITIONS', 'ACKERMANN_STAMPED', 'ARRAY', 'CDR_LE', 'JOINT_STATE',
    'ODOMETRY', 'PATH', 'TF', 'TWIST', 'TWIST_STAMPED', 'DecodedRows', 'FieldDecoder',
    'RosbagsMessage', 'TransformRow',
    'ackermann_from_cdr', 'ackermann_from_msg', 'ackermann_stamped_from_cdr',
    'ackermann_stamped_from_msg', 'array_from_cdr', 'array_from_msg', 'joint_decoder',
    'joint_from_cdr', 'joint_from_msg', 'odom_from_cdr', 'odom_from_msg', 'steer_of',
    'tf_from_cdr', 'tf_from_msg', 'twist_from_cdr', 'twist_from_msg', 'twist_stamped_from_cdr',
    'twist_stamped_from_msg', 'typestore',
]

# Exceptions a fast path raises on bytes it cannot parse (then the rosbags decoder is used).
FAST_PATH_ERRORS: Final = DECODE_ERRORS

# rosbags' message classes of ROS 2 Jazzy (the typestore's own classes)
Twist = jazzy.geometry_msgs__msg__Twist
Odometry = jazzy.nav_msgs__msg__Odometry
PathMsg = jazzy.nav_msgs__msg__Path
JointState = jazzy.sensor_msgs__msg__JointState
Float64MultiArray = jazzy.std_msgs__msg__Float64MultiArray
TwistStamped = jazzy.geometry_msgs__msg__TwistStamped
TFMessage = jazzy.tf2_msgs__msg__TFMessage

ACKERMANN_DEFINITIONS: Final = {
    'ackermann_msgs/msg/AckermannDrive': (
        'float32 steering_angle\nfloat32 steering_angle_velocity\nfloat32 speed\n'
        'float32 acceleration\nfloat32 jerk\n'),
    'ackermann_msgs/msg/AckermannDriveStamped': 'std_msgs/Header header\nAckermannDrive drive\n',
}
"""``ackermann_msgs`` (ros-drivers/ackermann_msgs, as shipped for Jazzy) without comments."""

TransformRow = tuple[int, str, str, float, float, float]
"""One /tf transform: (stamp ns, parent frame, child frame, x m, y m, yaw rad)."""

MsgT = TypeVar('MsgT')
RowT = TypeVar('RowT')


class RosbagsMessage(Protocol):
    """A rosbags message object (``typestore().types[...]`` instance)."""

    __msgtype__: ClassVar[str]


@cache
def typestore() -> Typestore:
    """The ROS 2 Jazzy typestore of rosbags plus ``ackermann_msgs`` (built once, read-only)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for name, text in ACKERMANN_DEFINITIONS.items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


@dataclass(frozen=True)
class FieldDecoder(Generic[MsgT, RowT]):
    """The fields of one message type as a row, from CDR bytes (fast) or a message (slow)."""

    msgtype: str
    msgclass: type[MsgT] | None  # None: a class made at run time (no isinstance check)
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
        if self.msgclass is not None and not isinstance(msg, self.msgclass):
            raise TypeError(f'{self.msgtype}: decoded as {type(msg).__name__}')
        return self.from_msg(cast(MsgT, msg))

    def decode_rows(self, messages: Iterable[tuple[int, str, bytes]]) -> DecodedRows[RowT]:
        """The rows of ``(t, msgtype, cdr bytes)`` messages, as :meth:`decode` each.

        One loop for the hot path of ``read_run``; it stops at a message of another type
        (``DecodedRows.other_type``, no rows). ``DecodedRows.index`` gives each row's position
        in ``messages``.
        """
        fast, header, msgtype = self.from_cdr, CDR_LE, self.msgtype
        rows: list[tuple[int, RowT]] = []
        index: list[int] = []
        bad = 0
        for i, (t, other, data) in enumerate(messages):
            if other != msgtype:
                return DecodedRows([], 0, other)
            if fast is not None and data[:2] == header:
                try:
                    rows.append((t, fast(data)))
                    index.append(i)
                    continue
                except FAST_PATH_ERRORS:
                    pass
            try:
                rows.append((t, self.decode_slow(data)))
                index.append(i)
            except Exception:  # noqa: BLE001 - a corrupted message: skipped, counted
                bad += 1
        return DecodedRows(rows, bad, index=index)


@dataclass(frozen=True)
class DecodedRows(Generic[RowT]):
    """Rows ``[(t, row)]`` of a topic, the count of undecodable messages, a wrong type."""

    rows: list[tuple[int, RowT]]
    undecodable: int = 0
    other_type: str | None = None  # a message of another type was met: no rows
    index: list[int] = field(default_factory=list)  # position of each row's message


def odom_from_cdr(d: bytes) -> tuple[int, float, float, float]:
    """Odometry → (header stamp ns, x m, y m, yaw rad) from CDR bytes."""
    p, stamp_ns = stamp_at(d, 0)                    # header.stamp
    p, _ = string_at(d, p)                          # header.frame_id
    p, _ = string_at(d, p)                          # child_frame_id
    x, y, _, qx, qy, qz, qw = struct.unpack_from('<7d', d, 4 + align(p, 8))
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return stamp_ns, x, y, yaw


def odom_from_msg(m: Odometry) -> tuple[int, float, float, float]:
    """Odometry → (header stamp ns, x m, y m, yaw rad) from a rosbags message."""
    st = m.header.stamp
    return (int(st.sec) * 1_000_000_000 + int(st.nanosec), float(m.pose.pose.position.x),
            float(m.pose.pose.position.y), msgconv.quaternion_to_yaw(m.pose.pose.orientation))


def steer_of(names: Sequence[str], position: Sequence[float] | np.ndarray,
             joint: str = itf.STEERING_JOINT) -> float:
    """Position of ``joint`` [rad].

    The first position when the message names no joint; NaN when ``joint`` is not in it.
    """
    if joint in names:
        idx = list(names).index(joint)
    elif not names:
        idx = 0
    else:
        return math.nan
    return float(position[idx]) if len(position) > idx else math.nan


def joint_from_cdr(d: bytes, joint: str = itf.STEERING_JOINT) -> tuple[int, float]:
    """JointState → (header stamp ns, position of ``joint`` rad) from CDR bytes."""
    sec, nanosec, names, pos = joint_state_from_cdr(d)
    return sec * 1_000_000_000 + nanosec, steer_of(names, pos, joint)


def joint_from_msg(m: JointState, joint: str = itf.STEERING_JOINT) -> tuple[int, float]:
    """JointState → (header stamp ns, position of ``joint`` rad) from a rosbags message."""
    st = m.header.stamp
    return (int(st.sec) * 1_000_000_000 + int(st.nanosec),
            steer_of(list(m.name), m.position, joint))


def joint_decoder(joint: str) -> FieldDecoder[JointState, tuple[int, float]]:
    """A JointState decoder reading the position of the joint named ``joint``."""
    return FieldDecoder('sensor_msgs/msg/JointState', JointState,
                        functools.partial(joint_from_cdr, joint=joint),
                        functools.partial(joint_from_msg, joint=joint))


def array_from_cdr(d: bytes) -> tuple[str, np.ndarray]:
    """Float64MultiArray → (label of the first dimension, data) from CDR bytes."""
    (n_dim,) = struct.unpack_from('<I', d, 4)
    p, label = 4, ''
    for i in range(n_dim):
        p, text = string_at(d, p)
        label = text if i == 0 else label
        p = align(p, 4) + 8                        # size, stride
    p = align(p, 4) + 4                            # data_offset
    (count,) = struct.unpack_from('<I', d, 4 + p)
    if count == 0:                                  # no element: no alignment padding either
        return label, np.zeros(0)
    start = 4 + align(p + 4, 8)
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


def twist_stamped_from_cdr(d: bytes) -> tuple[int, float, float]:
    """TwistStamped → (header stamp ns, linear.x, angular.z) from CDR bytes."""
    p, stamp_ns = stamp_at(d, 0)
    p, _ = string_at(d, p)
    vx, _, _, _, _, wz = struct.unpack_from('<6d', d, 4 + align(p, 8))
    return stamp_ns, vx, wz


def twist_stamped_from_msg(m: TwistStamped) -> tuple[int, float, float]:
    """TwistStamped → (header stamp ns, linear.x, angular.z) from a rosbags message."""
    st = m.header.stamp
    return (int(st.sec) * 1_000_000_000 + int(st.nanosec), float(m.twist.linear.x),
            float(m.twist.angular.z))


def ackermann_from_cdr(d: bytes, p: int = 0) -> tuple[float, float, float]:
    """AckermannDrive at payload offset ``p`` → (speed, steering_angle, its velocity).

    Units m/s, rad, rad/s; the fields are float32 in the message.
    """
    angle, angle_rate, speed, _, _ = struct.unpack_from('<5f', d, 4 + align(p, 4))
    return speed, angle, angle_rate


def ackermann_from_msg(m: Any) -> tuple[float, float, float]:
    """AckermannDrive → (speed, steering_angle, steering_angle_velocity) from a message."""
    return float(m.speed), float(m.steering_angle), float(m.steering_angle_velocity)


def ackermann_stamped_from_cdr(d: bytes) -> tuple[int, float, float, float]:
    """AckermannDriveStamped → (stamp ns, speed, steering_angle, steering_angle_velocity)."""
    p, stamp_ns = stamp_at(d, 0)
    p, _ = string_at(d, p)
    return (stamp_ns, *ackermann_from_cdr(d, p))


def ackermann_stamped_from_msg(m: Any) -> tuple[int, float, float, float]:
    """AckermannDriveStamped → (stamp ns, speed, steering_angle, steering_angle_velocity)."""
    st = m.header.stamp
    return (int(st.sec) * 1_000_000_000 + int(st.nanosec), *ackermann_from_msg(m.drive))


def tf_from_cdr(d: bytes) -> list[TransformRow]:
    """TFMessage → its transforms as :data:`TransformRow` (planar: yaw of the rotation)."""
    (count,) = struct.unpack_from('<I', d, 4)
    p = 4
    out: list[TransformRow] = []
    for _ in range(count):
        p, stamp_ns = stamp_at(d, p)
        p, parent = string_at(d, p)
        p, child = string_at(d, p)
        p = align(p, 8)
        x, y, _, qx, qy, qz, qw = struct.unpack_from('<7d', d, 4 + p)
        p += 56
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        out.append((stamp_ns, parent.lstrip('/'), child.lstrip('/'), x, y, yaw))
    return out


def tf_from_msg(m: TFMessage) -> list[TransformRow]:
    """TFMessage → its transforms as :data:`TransformRow` from a rosbags message."""
    out: list[TransformRow] = []
    for tr in m.transforms:
        st = tr.header.stamp
        out.append((int(st.sec) * 1_000_000_000 + int(st.nanosec),
                    tr.header.frame_id.lstrip('/'), tr.child_frame_id.lstrip('/'),
                    float(tr.transform.translation.x), float(tr.transform.translation.y),
                    msgconv.quaternion_to_yaw(tr.transform.rotation)))
    return out


ODOMETRY: Final = FieldDecoder('nav_msgs/msg/Odometry', Odometry, odom_from_cdr, odom_from_msg)
JOINT_STATE: Final = FieldDecoder('sensor_msgs/msg/JointState', JointState, joint_from_cdr,
                                  joint_from_msg)
ARRAY: Final = FieldDecoder('std_msgs/msg/Float64MultiArray', Float64MultiArray,
                            array_from_cdr, array_from_msg)
TWIST: Final = FieldDecoder('geometry_msgs/msg/Twist', Twist, twist_from_cdr, twist_from_msg)
PATH: Final = FieldDecoder('nav_msgs/msg/Path', PathMsg, None, lambda m: m)
"""The reference path as a rosbags message (read once per run: no fast path)."""
TWIST_STAMPED: Final = FieldDecoder('geometry_msgs/msg/TwistStamped', TwistStamped,
                                    twist_stamped_from_cdr, twist_stamped_from_msg)
ACKERMANN: Final = FieldDecoder('ackermann_msgs/msg/AckermannDrive', None, ackermann_from_cdr,
                                ackermann_from_msg)
ACKERMANN_STAMPED: Final = FieldDecoder('ackermann_msgs/msg/AckermannDriveStamped', None,
                                        ackermann_stamped_from_cdr, ackermann_stamped_from_msg)
TF: Final = FieldDecoder('tf2_msgs/msg/TFMessage', TFMessage, tf_from_cdr, tf_from_msg)
