"""The few fields the nodes read every step, straight from a subscription's bytes.

rclpy turns a received message into a Python object field by field (here an Odometry took
~28 µs, a TwistStamped ~12 µs, a JointState ~8 µs; ~45 µs a lockstep step), while the nodes
read a few fields of each: :mod:`adp_tracker.core.plain_cdr` reads those in place in ~1 µs.
Bytes of another layout (not little-endian plain CDR) are deserialized by rclpy as before, so
either way the values are the message's own.
"""

from __future__ import annotations

from collections.abc import Sequence

from builtin_interfaces.msg import Time
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from adp_tracker.core.plain_cdr import (
    DECODE_ERRORS,
    joint_state_from_cdr,
    odometry_pose_from_cdr,
    twist_stamped_from_cdr,
)
from adp_tracker.ros.commands import DriveCommand, parse_command
from adp_tracker.ros.msgconv import quaternion_to_yaw, yaw_of_quaternion

__all__ = ['OdometryFields', 'command_from_data', 'joint_state_fields', 'odometry_fields',
           'odometry_fields_of']

#: header.stamp, header.frame_id, x [m], y [m], yaw [rad]
OdometryFields = tuple[Time, str, float, float, float]


def odometry_fields(data: bytes) -> OdometryFields:
    """:data:`OdometryFields` of a serialized `nav_msgs/Odometry`."""
    try:
        sec, nanosec, frame_id, (x, y, _, qx, qy, qz, qw) = odometry_pose_from_cdr(data)
    except DECODE_ERRORS:
        return odometry_fields_of(deserialize_message(data, Odometry))
    return Time(sec=sec, nanosec=nanosec), frame_id, x, y, yaw_of_quaternion(qx, qy, qz, qw)


def odometry_fields_of(msg: Odometry) -> OdometryFields:
    """:data:`OdometryFields` of an Odometry message."""
    pose = msg.pose.pose
    return (msg.header.stamp, msg.header.frame_id, pose.position.x, pose.position.y,
            quaternion_to_yaw(pose.orientation))


def joint_state_fields(data: bytes) -> tuple[Time, list[str], Sequence[float]]:
    """(header.stamp, name, position) of a serialized `sensor_msgs/JointState`."""
    try:
        sec, nanosec, names, positions = joint_state_from_cdr(data)
    except DECODE_ERRORS:
        msg = deserialize_message(data, JointState)
        return msg.header.stamp, list(msg.name), msg.position
    return Time(sec=sec, nanosec=nanosec), names, positions


def command_from_data(data: bytes, message_class: type) -> DriveCommand:
    """The :class:`DriveCommand` a serialized command of ``message_class`` carries.

    As :func:`~adp_tracker.ros.commands.parse_command` of the message: a TwistStamped is read
    in place, the other types are deserialized.
    """
    if message_class is TwistStamped:
        try:
            sec, nanosec, vx, wz = twist_stamped_from_cdr(data)
        except DECODE_ERRORS:
            pass
        else:
            return DriveCommand(speed_m_s=vx, steer_rate_rad_s=wz,
                                stamp_ns=sec * 1_000_000_000 + nanosec)
    return parse_command(deserialize_message(data, message_class))
