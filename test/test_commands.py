"""The command messages: round trips, ackermann's angle semantics, duck-typed parsing.

Each type builds and parses back; bag messages parse alike; a missing optional package is a
clear error.
"""

import math
from types import SimpleNamespace

import pytest

from adp_tracker.ros.commands import (
    COMMAND_MSG_TYPES,
    COMMAND_TOPICS,
    COMMAND_TYPES,
    DriveCommand,
    build_command,
    command_class,
    parse_command,
)
from adp_tracker.ros.optional import OptionalModuleError, optional_import

HAVE_ACKERMANN = optional_import('ackermann_msgs.msg') is not None
needs_ros = pytest.mark.skipif(optional_import('geometry_msgs.msg') is None,
                               reason='geometry_msgs is not installed')


def available(command_type):
    return command_type != 'ackermann' or HAVE_ACKERMANN


@needs_ros
@pytest.mark.parametrize('command_type', COMMAND_TYPES)
def test_each_command_type_round_trips(command_type):
    if not available(command_type):
        pytest.skip('ackermann_msgs is not installed')
    from builtin_interfaces.msg import Time
    stamp = Time(sec=12, nanosec=340_000_000)
    for v, rate, steer in ((0.5, 0.3, 0.1), (0.0, -1.0, -0.4), (1.2, 0.0, 0.25)):
        msg = build_command(command_type, v, rate, stamp=stamp, steer_rad=steer, period_s=0.02)
        assert type(msg) is command_class(command_type)
        assert f'{type(msg).__module__.split(".")[0]}/msg/{type(msg).__name__}' == \
            COMMAND_MSG_TYPES[command_type]
        cmd = parse_command(msg)
        assert cmd.speed_m_s == v
        assert cmd.steer_rate(steer, 0.02) == pytest.approx(rate, abs=1e-12)
        if command_type == 'twist':
            assert cmd.stamp_ns is None and msg.angular.z == rate  # the non-standard field
        else:
            assert cmd.stamp_ns == 12_340_000_000
            assert msg.header.frame_id == 'base_link'
        if command_type == 'ackermann':
            assert msg.drive.steering_angle == pytest.approx(steer + rate * 0.02)
            assert msg.drive.steering_angle_velocity == abs(rate)


@needs_ros
@pytest.mark.parametrize('command_type', COMMAND_TYPES)
def test_a_message_filled_in_again_is_a_new_ones(command_type):
    if not available(command_type):
        pytest.skip('ackermann_msgs is not installed')
    from builtin_interfaces.msg import Time
    from rclpy.serialization import deserialize_message, serialize_message
    kept = command_class(command_type)()
    for stamp, frame, v, rate in ((Time(sec=3, nanosec=4), 'a', 0.5, 0.3),
                                  (None, 'robot2/base_link', -0.1, 0.0),
                                  (Time(sec=9, nanosec=0), '', 0.0, -2.0)):
        args = dict(stamp=stamp, frame_id=frame, steer_rad=0.2, period_s=0.05)
        fresh = build_command(command_type, v, rate, **args)
        again = build_command(command_type, v, rate, msg=kept, **args)
        assert again is kept
        # field by field, and as what goes on the wire (deserialized: the serialized bytes
        # hold alignment padding the CDR writer leaves uninitialized, which differed once)
        assert again == fresh
        assert deserialize_message(serialize_message(again), type(fresh)) == fresh


def test_ackermann_angle_semantics():
    # reach the angle at the end of the period, no faster than steering_angle_velocity,
    # and 0 = as fast as the actuator allows (the simulator's limits then clip)
    cmd = DriveCommand(0.5, steering_angle_rad=0.3, steering_angle_velocity_rad_s=0.5)
    assert cmd.steer_rate(0.0, 0.1) == 0.5         # 3 rad/s needed, 0.5 allowed
    assert cmd.steer_rate(0.28, 0.1) == pytest.approx(0.2)
    assert cmd.steer_rate(0.3, 0.1) == 0.0          # there: hold
    assert cmd.steer_rate(0.5, 0.1) == -0.5
    fast = DriveCommand(0.5, steering_angle_rad=0.3)
    assert fast.steer_rate(0.0, 0.1) == pytest.approx(3.0)
    assert DriveCommand(0.5, steer_rate_rad_s=-0.2).steer_rate(1.0, 0.1) == -0.2
    assert not DriveCommand(math.nan).is_finite()
    assert not DriveCommand(0.0, steering_angle_rad=math.inf).is_finite()
    assert DriveCommand(0.0, steering_angle_rad=0.1).is_finite()


def test_parse_reads_bag_messages_duck_typed():
    vec = SimpleNamespace
    stamp = SimpleNamespace(sec=1, nanosec=5)
    header = SimpleNamespace(stamp=stamp, frame_id='base_link')
    twist = SimpleNamespace(linear=vec(x=0.4, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=0.2))
    assert parse_command(twist) == DriveCommand(0.4, 0.2)
    assert parse_command(SimpleNamespace(header=header, twist=twist)) == DriveCommand(
        0.4, 0.2, stamp_ns=1_000_000_005)
    drive = SimpleNamespace(speed=0.4, steering_angle=0.1, steering_angle_velocity=0.3)
    assert parse_command(SimpleNamespace(header=header, drive=drive)) == DriveCommand(
        0.4, steering_angle_rad=0.1, steering_angle_velocity_rad_s=0.3, stamp_ns=1_000_000_005)


def test_topics_and_unknown_type():
    assert set(COMMAND_TOPICS) == set(COMMAND_MSG_TYPES) == set(COMMAND_TYPES)
    assert COMMAND_TOPICS['twist'] == COMMAND_TOPICS['twist_stamped'] == 'cmd_vel'
    with pytest.raises(ValueError, match='command_type'):
        command_class('joystick')


@pytest.mark.skipif(HAVE_ACKERMANN, reason='ackermann_msgs is installed')
def test_missing_ackermann_msgs_is_a_clear_error():
    with pytest.raises(OptionalModuleError, match='ackermann_msgs'):
        command_class('ackermann')
