"""The three drive-command messages: build and parse `twist`, `twist_stamped`, `ackermann`.

The robot's input is U = [v, δ̇] (speed [m/s], steering rate [rad/s], the paper's Eq. 1).

- ``twist``: `geometry_msgs/Twist` on ``cmd_vel``: ``linear.x`` = v, ``angular.z`` = δ̇.
  NON-STANDARD: for teleop, Nav2 or twist_mux ``angular.z`` is a yaw rate; here it is the
  steering *rate*. No stamp.
- ``twist_stamped``: `geometry_msgs/TwistStamped` on ``cmd_vel``, the same fields, and
  ``header.stamp`` = the stamp of the odometry the command answers (the simulator in lockstep
  matches them), ``header.frame_id`` = the base frame.
- ``ackermann``: `ackermann_msgs/AckermannDriveStamped` on ``ackermann_cmd`` (standard
  semantics): ``speed`` = v, ``steering_angle`` = the angle to reach, ``steering_angle_velocity``
  = how fast to move towards it [rad/s] (0 = as fast as the actuator allows). A rate command
  δ̇ over the control period T is sent as the angle δ + δ̇·T at |δ̇|; the receiver turns it back
  into a rate with :meth:`DriveCommand.steer_rate`. Its fields are float32 (~7 significant
  digits): a run commanded by it equals a `twist` run to ~1e-7, not to the last bit.

Parsing is duck-typed (attributes only), so it reads rclpy messages and messages deserialized
from a bag alike; building imports the message classes on first use (`ackermann_msgs` is not on
PyPI: :class:`adp_tracker.ros.optional.OptionalModuleError` when it is missing).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Final, Protocol, cast

from adp_tracker.ros.msgconv import StampLike
from adp_tracker.ros.optional import require

__all__ = ['COMMAND_MSG_TYPES', 'COMMAND_TOPICS', 'COMMAND_TYPES', 'AckermannLike',
           'DriveCommand', 'StampedLike', 'TwistLike', 'build_command', 'command_class',
           'parse_command', 'stamp_ns']

COMMAND_TYPES: Final = ('twist', 'twist_stamped', 'ackermann')
#: the default topic of each command type
COMMAND_TOPICS: Final[dict[str, str]] = {
    'twist': 'cmd_vel', 'twist_stamped': 'cmd_vel', 'ackermann': 'ackermann_cmd'}
#: the ROS message type of each command type (as rosbag2 spells it)
COMMAND_MSG_TYPES: Final[dict[str, str]] = {
    'twist': 'geometry_msgs/msg/Twist',
    'twist_stamped': 'geometry_msgs/msg/TwistStamped',
    'ackermann': 'ackermann_msgs/msg/AckermannDriveStamped',
}


# the attributes read (messages are untyped to mypy: these name what the code relies on)


class _Vector3Like(Protocol):
    x: float
    y: float
    z: float


class TwistLike(Protocol):
    """`geometry_msgs/Twist`: linear and angular velocity."""

    linear: _Vector3Like
    angular: _Vector3Like


class _HeaderLike(Protocol):
    stamp: StampLike


class StampedLike(Protocol):
    """`geometry_msgs/TwistStamped`: a header and a twist."""

    header: _HeaderLike
    twist: TwistLike


class _DriveLike(Protocol):
    speed: float
    steering_angle: float
    steering_angle_velocity: float


class AckermannLike(Protocol):
    """`ackermann_msgs/AckermannDriveStamped`: a header and the drive."""

    header: _HeaderLike
    drive: _DriveLike


def stamp_ns(stamp: StampLike) -> int:
    """A `builtin_interfaces/Time` as integer nanoseconds (exact, for matching stamps)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


@dataclass(frozen=True)
class DriveCommand:
    """One received command, whichever message carried it.

    ``steering_angle_rad`` is None for the twist types (``steer_rate_rad_s`` is the rate);
    ``stamp_ns`` is None for the unstamped `twist`.
    """

    speed_m_s: float
    steer_rate_rad_s: float = 0.0
    steering_angle_rad: float | None = None
    steering_angle_velocity_rad_s: float = 0.0
    stamp_ns: int | None = None

    def is_finite(self) -> bool:
        """True when every number the command carries is finite."""
        angle = 0.0 if self.steering_angle_rad is None else self.steering_angle_rad
        return all(map(math.isfinite, (self.speed_m_s, self.steer_rate_rad_s, angle,
                                       self.steering_angle_velocity_rad_s)))

    def steer_rate(self, steer_rad: float, period_s: float) -> float:
        """δ̇ [rad/s] to hold for ``period_s`` [s] from the steering angle ``steer_rad`` [rad].

        A rate command gives its rate; an angle command the rate that reaches the angle at the
        end of the period, no faster than its ``steering_angle_velocity`` (when > 0).
        """
        if self.steering_angle_rad is None:
            return self.steer_rate_rad_s
        rate = (self.steering_angle_rad - steer_rad) / period_s
        limit = abs(self.steering_angle_velocity_rad_s)
        return min(max(rate, -limit), limit) if limit > 0.0 else rate


def command_class(command_type: str) -> type:
    """The message class of ``command_type`` (ValueError if unknown, OptionalModuleError)."""
    if command_type not in COMMAND_MSG_TYPES:
        raise ValueError(f'command_type: {command_type!r} is not one of {list(COMMAND_TYPES)}')
    package, kind, name = COMMAND_MSG_TYPES[command_type].split('/')
    cls: type = getattr(require(f'{package}.{kind}', f'command_type {command_type}'), name)
    return cls


def build_command(command_type: str, speed_m_s: float, steer_rate_rad_s: float, *,
                  stamp: StampLike | None = None, frame_id: str = 'base_link',
                  steer_rad: float = 0.0, period_s: float = 0.02,
                  msg: object | None = None) -> object:
    """The message of ``command_type`` for the input (v [m/s], δ̇ [rad/s]).

    ``stamp``: the odometry stamp answered (stamped types; zero when None). ``steer_rad`` [rad]
    and ``period_s`` [s] (the current steering angle and the control period) turn the rate
    into the angle an `ackermann` command asks for. ``msg``: a message of the type to fill
    in again (a publisher's own: publish serializes it at once; None: a new one).
    """
    out: Any = command_class(command_type)() if msg is None else msg
    if command_type == 'twist':
        _fill_twist(out, speed_m_s, steer_rate_rad_s)
        return out
    sec, nanosec = (0, 0) if stamp is None else (int(stamp.sec), int(stamp.nanosec))
    out.header.stamp.sec, out.header.stamp.nanosec = sec, nanosec
    out.header.frame_id = frame_id
    if command_type == 'twist_stamped':
        _fill_twist(out.twist, speed_m_s, steer_rate_rad_s)
    else:
        out.drive.speed = float(speed_m_s)
        out.drive.steering_angle = float(steer_rad + steer_rate_rad_s * period_s)
        out.drive.steering_angle_velocity = float(abs(steer_rate_rad_s))
    return out


def _fill_twist(twist: TwistLike, speed_m_s: float, steer_rate_rad_s: float) -> None:
    twist.linear.x = float(speed_m_s)
    twist.angular.z = float(steer_rate_rad_s)


def parse_command(msg: TwistLike | StampedLike | AckermannLike) -> DriveCommand:
    """The :class:`DriveCommand` a command message carries (any of the three types)."""
    # dispatch on the field that tells the types apart (hasattr: ~20 µs a message less than
    # isinstance against runtime-checkable protocols)
    if hasattr(msg, 'drive'):
        stamped = cast(AckermannLike, msg)
        drive = stamped.drive
        return DriveCommand(speed_m_s=float(drive.speed),
                            steering_angle_rad=float(drive.steering_angle),
                            steering_angle_velocity_rad_s=float(drive.steering_angle_velocity),
                            stamp_ns=stamp_ns(stamped.header.stamp))
    if hasattr(msg, 'twist'):
        twist_stamped = cast(StampedLike, msg)
        twist = twist_stamped.twist
        return DriveCommand(speed_m_s=float(twist.linear.x),
                            steer_rate_rad_s=float(twist.angular.z),
                            stamp_ns=stamp_ns(twist_stamped.header.stamp))
    return DriveCommand(speed_m_s=float(msg.linear.x), steer_rate_rad_s=float(msg.angular.z))
