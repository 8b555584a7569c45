"""The fields the nodes read from subscription bytes equal those of the deserialized message."""

from __future__ import annotations

import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from adp_tracker.ros import raw_messages
from adp_tracker.ros.commands import parse_command
from adp_tracker.ros.raw_messages import (
    command_from_data,
    joint_state_fields,
    odometry_fields,
    odometry_fields_of,
)
from sim_node.messages import odometry_message


def _same(a: object, b: object) -> bool:
    """Equal, NaN included, and a stamp compared by its fields."""
    if isinstance(a, Time):
        return isinstance(b, Time) and (a.sec, a.nanosec) == (b.sec, b.nanosec)
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    return a == b


def _odometries() -> list[Odometry]:
    rng = np.random.default_rng(7)
    out = []
    for k, frame in enumerate(['odom', '', 'robot1/odom', 'ödom_ω', 'x' * 37]):
        q = rng.normal(size=4) * 10.0 ** k
        msg = odometry_message(Time(sec=k * 1000, nanosec=123 * k + 1), frame, frame[:k],
                               q, tuple(rng.normal(size=4)), (1e-4, 1e-6))
        o = msg.pose.pose.orientation     # any quaternion (not only a planar one)
        o.x, o.y, o.z, o.w = rng.normal(size=4).tolist()
        out.append(msg)
    bad = odometry_message(Time(sec=1, nanosec=2), 'odom', 'base', np.array([math.nan, 0, 0, 0]),
                           (0.0, 0.0, 0.0, 0.0), (0.0, 0.0))
    return [*out, bad]


@pytest.mark.parametrize('msg', _odometries())
def test_odometry_fields_are_the_messages(msg):
    read = odometry_fields(serialize_message(msg))
    assert len(read) == 5
    assert all(_same(a, b) for a, b in zip(read, odometry_fields_of(msg), strict=True))


def test_odometry_fields_fall_back_to_rclpy(monkeypatch):
    msg = _odometries()[0]

    def refuse(data: bytes) -> None:
        raise ValueError('another layout')
    monkeypatch.setattr(raw_messages, 'odometry_pose_from_cdr', refuse)
    read = odometry_fields(serialize_message(msg))
    assert all(_same(a, b) for a, b in zip(read, odometry_fields_of(msg), strict=True))


@pytest.mark.parametrize(('names', 'positions'), [
    (['steering'], [0.25]), ([], []), (['a', 'steering', 'ccc'], [1.0, -2.5, math.inf]),
    (['steering', 'b'], [0.5]), (['only_names'], [])])
def test_joint_state_fields_are_the_messages(names, positions):
    msg = JointState(name=names, position=positions, velocity=[0.0] * len(positions))
    msg.header.stamp = Time(sec=12, nanosec=345)
    msg.header.frame_id = 'base_link'
    stamp, read_names, read_positions = joint_state_fields(serialize_message(msg))
    assert (stamp.sec, stamp.nanosec) == (12, 345)
    assert read_names == names
    assert list(read_positions) == list(msg.position)


@pytest.mark.parametrize('v', [0.5, -0.0, math.nan, 1e-300])
def test_a_command_read_in_place_is_parse_commands(v):
    stamped = TwistStamped()
    stamped.header.stamp = Time(sec=170, nanosec=999_999_999)
    stamped.header.frame_id = 'robot2/base_link'
    stamped.twist.linear.x, stamped.twist.angular.z = v, -0.75
    plain = Twist()
    plain.linear.x, plain.angular.z = v, 0.125
    for msg in (stamped, plain):
        got = command_from_data(serialize_message(msg), type(msg))
        want = parse_command(msg)
        assert repr(got) == repr(want)
