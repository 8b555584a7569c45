"""`reference` node: publishes the reference path (nav_msgs/Path, latched) in the odom frame.

The path is the vineyard serpentine of the parameters, or the waypoints of ``waypoints_file``
(CSV ``x_m,y_m[,yaw_rad][,t_s]`` or YAML) when set. Every pose is stamped with its arrival
time ``t_start_s + t`` so the message defines q_d(t); the Path's own stamp is the node clock
when it was built. Parameter changes rebuild and republish; a change that gives a bad path is
refused and the last good path stays published. Optionally publishes the current reference
pose on ``reference_pose``. ``frame_prefix`` (a fleet's ``robot1/``) puts the path in
``robot1/odom``, the frame the robot's simulator and controller use.
"""

from __future__ import annotations

from dataclasses import fields
import math
from typing import Any

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.timer import Timer

from adp_tracker.core import interfaces
from adp_tracker.core.vehicle import VehicleConfig
from adp_tracker.path import (
    PathError,
    ReferencePath,
    VineyardConfig,
    check_feasible,
)
from adp_tracker.path.feasibility import infeasible_warning
from adp_tracker.path.source import reference_from_settings
from adp_tracker.ros.msgconv import ns_to_s, s_to_sec_nanosec, yaw_to_quaternion
from adp_tracker.ros.param_overrides import warn_unknown_parameters
from adp_tracker.ros.params import Param, declare_params, on_set_validator
from adp_tracker.ros.qos import LATCHED_QOS, RELIABLE_QOS
from adp_tracker.ros.spin import spin_node

__all__ = ['PARAMS', 'ReferenceNode', 'build_reference', 'main', 'path_message']

_DEFAULT = VineyardConfig()
#: the default robot: wheelbase and the steering limit of the feasibility check
_VEHICLE = VehicleConfig()
#: |start_x_m|, |start_y_m| at most this (the simulator's divergence limit, sim_node.config)
POSITION_LIMIT_M = 1.0e6

PARAMS: tuple[Param, ...] = (
    Param('n_rows', _DEFAULT.n_rows, 'number of vineyard rows', 1, 1000),
    Param('row_length_m', _DEFAULT.row_length_m, 'length of each row', 0.01, 10000.0, unit='m'),
    Param('row_spacing_m', _DEFAULT.row_spacing_m, 'distance between rows', 0.01, 1000.0,
          unit='m'),
    Param('turn_diameter_m', _DEFAULT.turn_diameter_m,
          'U-turn diameter (<= row spacing; smaller = straight connector)', 0.01, 1000.0,
          unit='m'),
    Param('start_x_m', _DEFAULT.start_x_m, 'x of the first pose (odom)', -POSITION_LIMIT_M,
          POSITION_LIMIT_M, unit='m'),
    Param('start_y_m', _DEFAULT.start_y_m, 'y of the first pose (odom)', -POSITION_LIMIT_M,
          POSITION_LIMIT_M, unit='m'),
    Param('start_heading_rad', _DEFAULT.start_heading_rad, 'heading of the first row',
          -2.0 * math.pi, 2.0 * math.pi, unit='rad'),
    Param('first_turn', _DEFAULT.first_turn, 'side of the first U-turn (then alternating)',
          choices=('right', 'left')),
    Param('speed_m_s', _DEFAULT.speed_m_s, 'reference speed on rows (and of unstamped '
          'waypoints)', 0.001, 10.0, unit='m/s'),
    Param('turn_speed_m_s', _DEFAULT.turn_speed_m_s, 'reference speed in the U-turns',
          0.001, 10.0, unit='m/s'),
    Param('accel_m_s2', _DEFAULT.accel_m_s2, 'acceleration of the row/turn speed ramps',
          0.001, 100.0, unit='m/s^2'),
    Param('t_start_s', _DEFAULT.t_start_s, 'reference time of the first pose (ROS time)', 0.0,
          1.0e9, unit='s'),
    Param('wheelbase_m', _VEHICLE.wheelbase_m, 'wheelbase L (steering reference atan(L*kappa))',
          0.01, 100.0, unit='m'),
    Param('spacing_m', 0.05, 'spacing of the published poses', 0.001, 1.0, unit='m'),
    Param('steer_max_rad', _VEHICLE.limits.steer_max_rad,
          'steering limit for the feasibility warning', 0.001, 1.57, unit='rad'),
    Param('waypoints_file', '', 'CSV (x_m,y_m[,yaw_rad][,t_s]) or YAML waypoints; empty = '
          'vineyard'),
    Param('bag', '', 'rosbag2 bag whose (last) nav_msgs/Path is the reference; wins over '
          'waypoints_file; empty = none'),
    Param('bag_topic', '', 'the Path topic in the bag (empty: the only Path topic there is)'),
    Param('waypoints_noise_m', 0.0, "the unstamped waypoints' (or bag path's) position noise "
          'sigma: > 0 fits a smoothing spline within it (a recorded drive); 0 = interpolate',
          0.0, 1.0, unit='m'),
    Param('publish_reference_pose', False, 'also publish the current reference pose'),
    Param('reference_pose_rate_hz', 10.0, 'rate of the reference pose', 0.1, 1000.0, unit='Hz'),
    Param('frame_prefix', '', "prepended to the path's frame odom (a fleet's robot1/: "
          "robot1/odom, as the simulator's frame_prefix; '' = none)", read_only=True),
)

_VINEYARD_FIELDS = tuple(f.name for f in fields(VineyardConfig))


def build_reference(values: dict[str, Any]) -> ReferencePath:
    """The ReferencePath the parameters describe; PathError/ValueError if they are bad."""
    path = reference_from_settings(values, float(values['wheelbase_m']))
    # the message must be buildable too (spacing)
    if path.length_m / float(values['spacing_m']) > 2_000_000:
        raise PathError('spacing_m: too many poses for the path length')
    if path.t_start_s < 0.0 or path.t_end_s >= 2.0 ** 31:
        raise PathError(f'pose stamps {path.t_start_s:.3f} .. {path.t_end_s:.3f} s do not fit a '
                        'ROS time (0 .. 2^31 s)')
    return path


def _validate(values: dict[str, Any]) -> None:
    """Refuse (ValueError) parameter values that do not give a path."""
    build_reference(values)


def path_message(path: ReferencePath, spacing_m: float, stamp: Time,
                 frame_id: str = interfaces.ODOM_FRAME) -> Path:
    """nav_msgs/Path of ``path`` in ``frame_id``, every pose stamped by its arrival time."""
    arrays = path.to_arrays(spacing_m)
    msg = Path()
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp
    poses = []
    for t, x, y, yaw in zip(arrays['t_s'], arrays['x_m'], arrays['y_m'], arrays['yaw_rad'],
                            strict=True):
        pose = PoseStamped()
        pose.header.frame_id = frame_id
        pose.header.stamp.sec, pose.header.stamp.nanosec = s_to_sec_nanosec(float(t))
        pose.pose.position.x = float(x)
        pose.pose.position.y = float(y)
        q = yaw_to_quaternion(float(yaw))
        pose.pose.orientation.x, pose.pose.orientation.y = q[0], q[1]
        pose.pose.orientation.z, pose.pose.orientation.w = q[2], q[3]
        poses.append(pose)
    msg.poses = poses
    return msg


class ReferenceNode(Node):
    """Publishes the reference path on ``reference_path`` (latched); see the module docstring."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('reference', **kwargs)
        #: params-file / override keys the node does not declare (warned about, ignored)
        self.unknown_parameters = warn_unknown_parameters(self, (p.name for p in PARAMS), kwargs)
        self._values = declare_params(self, PARAMS)
        self.path: ReferencePath = build_reference(self._values)
        self.path_msg: Path | None = None
        self._path_pub = self.create_publisher(Path, interfaces.TOPIC_REFERENCE_PATH,
                                               LATCHED_QOS)
        self._pose_pub: Publisher | None = None
        self._pose_timer: Timer | None = None
        self.add_on_set_parameters_callback(on_set_validator(self, PARAMS, _validate))
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self._publish_path()
        self._configure_pose_timer()

    @property
    def frame_id(self) -> str:
        """The path's frame: odom behind ``frame_prefix``."""
        return str(self._values['frame_prefix']) + interfaces.ODOM_FRAME

    def _current_values(self) -> dict[str, Any]:
        return {p.name: self.get_parameter(p.name).value for p in PARAMS}

    def _on_parameters_set(self, _params: list[Parameter]) -> None:
        values = self._current_values()
        try:
            path = build_reference(values)
        except ValueError as exc:  # validated already; keep the last good path if not
            self.get_logger().error(f'rebuilding the path failed, keeping the last one: {exc}')
            return
        self._values = values
        self.path = path
        self._publish_path()
        self._configure_pose_timer()

    def _publish_path(self) -> None:
        for warning in self.path.warnings:
            self.get_logger().warning(f'path: {warning}')
        for warning in check_feasible(self.path, self._values['steer_max_rad']):
            self.get_logger().warning(f'path not feasible with the steering limit: {warning}')
        first = infeasible_warning(self.path, self._values['steer_max_rad'])
        if first:
            self.get_logger().warning(first)
        self.path_msg = path_message(self.path, self._values['spacing_m'],
                                     self.get_clock().now().to_msg(), self.frame_id)
        self._path_pub.publish(self.path_msg)
        self.get_logger().info(
            f'published {len(self.path_msg.poses)} poses: {self.path.length_m:.2f} m, '
            f't = {self.path.t_start_s:.2f} .. {self.path.t_end_s:.2f} s')

    def _configure_pose_timer(self) -> None:
        if self._pose_timer is not None:
            self.destroy_timer(self._pose_timer)
            self._pose_timer = None
        if not self._values['publish_reference_pose']:
            return
        if self._pose_pub is None:
            self._pose_pub = self.create_publisher(PoseStamped, interfaces.TOPIC_REFERENCE_POSE,
                                                   RELIABLE_QOS)
        self._pose_timer = self.create_timer(1.0 / self._values['reference_pose_rate_hz'],
                                             self._publish_pose)

    def _publish_pose(self) -> None:
        if self._pose_pub is None:
            return
        now = self.get_clock().now()
        ref = self.path.sample(ns_to_s(now.nanoseconds))
        msg = PoseStamped()
        msg.header.frame_id = self.frame_id
        msg.header.stamp = now.to_msg()
        msg.pose.position.x = float(ref.q[0])
        msg.pose.position.y = float(ref.q[1])
        q = yaw_to_quaternion(float(ref.q[2]))
        msg.pose.orientation.x, msg.pose.orientation.y = q[0], q[1]
        msg.pose.orientation.z, msg.pose.orientation.w = q[2], q[3]
        self._pose_pub.publish(msg)


def main(args: list[str] | None = None) -> None:
    """Entry point of the `reference` node."""
    spin_node(lambda: ReferenceNode(), args)


if __name__ == '__main__':
    main()
