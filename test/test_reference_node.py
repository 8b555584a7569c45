"""Tests of the `reference` node: latched path, stamps, parameter changes, waypoint files."""

from __future__ import annotations

import math
from pathlib import Path as FilePath

from conftest import spin_until
import numpy as np
import pytest
from recorded_paths import recorded_sine, write_csv

pytest.importorskip('rclpy')

from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
import yaml  # noqa: E402

from adp_tracker.core import interfaces  # noqa: E402
from adp_tracker.nodes.reference import PARAMS, ReferenceNode, build_reference  # noqa: E402
from adp_tracker.path import (  # noqa: E402
    VineyardConfig,
    path_from_arrays,
    path_is_stamped,
    vineyard_path,
)
from adp_tracker.ros.msgconv import path_to_arrays, stamp_to_s  # noqa: E402
from adp_tracker.ros.qos import LATCHED_QOS, RELIABLE_QOS

CONFIG_DIR = FilePath(__file__).resolve().parents[1] / 'config'


class PathListener(Node):
    """A second node that subscribes (late) to the reference path."""

    def __init__(self, context) -> None:
        super().__init__('path_listener', context=context)
        self.msgs: list[Path] = []
        self.poses: list[PoseStamped] = []

    def listen_path(self) -> None:
        self.create_subscription(Path, interfaces.TOPIC_REFERENCE_PATH, self.msgs.append,
                                 LATCHED_QOS)

    def listen_pose(self) -> None:
        self.create_subscription(PoseStamped, interfaces.TOPIC_REFERENCE_POSE,
                                 self.poses.append, RELIABLE_QOS)


def make_node(executor, ros_context, **overrides) -> ReferenceNode:
    node = ReferenceNode(context=ros_context, parameter_overrides=[
        Parameter(name, value=value) for name, value in overrides.items()])
    executor.add_node(node)
    return node


def test_late_subscriber_gets_the_latched_stamped_path(executor, ros_context):
    node = make_node(executor, ros_context)
    for _ in range(20):  # the path is published well before anyone listens
        executor.spin_once(timeout_sec=0.01)
    listener = PathListener(ros_context)
    executor.add_node(listener)
    listener.listen_path()
    assert spin_until(executor, lambda: listener.msgs, timeout_s=10.0)
    msg = listener.msgs[-1]
    assert msg.header.frame_id == 'odom'
    assert all(p.header.frame_id == 'odom' for p in msg.poses)
    arrays = path_to_arrays(msg)
    expected = vineyard_path(VineyardConfig()).to_arrays(0.05)
    assert len(msg.poses) == len(expected['t_s'])
    assert path_is_stamped(arrays['t_s'])
    np.testing.assert_allclose(arrays['t_s'], expected['t_s'], atol=1e-9)
    np.testing.assert_allclose(arrays['x_m'], expected['x_m'], atol=1e-12)
    # the arrival stamps: end of row 1 (y = 10 m) at 20 s
    i = int(np.argmin(np.abs(arrays['y_m'] - 10.0) + np.abs(arrays['x_m'])))
    assert arrays['t_s'][i] == pytest.approx(20.0, abs=1e-9)
    # the controller's rebuild reproduces the node's path
    rebuilt = path_from_arrays(arrays)
    for t in np.linspace(0.0, node.path.t_end_s, 200):
        np.testing.assert_allclose(rebuilt.sample(t).q[:3], node.path.sample(t).q[:3],
                                   atol=1e-6)


def test_parameter_change_republishes(executor, ros_context):
    node = make_node(executor, ros_context)
    listener = PathListener(ros_context)
    executor.add_node(listener)
    listener.listen_path()
    assert spin_until(executor, lambda: listener.msgs, timeout_s=10.0)
    result = node.set_parameters([Parameter('n_rows', value=2),
                                  Parameter('t_start_s', value=5.0)])
    assert all(r.successful for r in result)
    assert node.path.length_m == pytest.approx(20.0 + math.pi * 2.5)
    assert spin_until(executor, lambda: len(listener.msgs) >= 2, timeout_s=10.0)
    arrays = path_to_arrays(listener.msgs[-1])
    assert arrays['t_s'][0] == pytest.approx(5.0)
    assert arrays['t_s'][-1] == pytest.approx(5.0 + (20.0 + math.pi * 2.5) / 0.5)


def test_refused_change_keeps_the_last_path(executor, ros_context):
    node = make_node(executor, ros_context, n_rows=3)
    before = node.path
    msg_before = node.path_msg
    result = node.set_parameters([Parameter('turn_diameter_m', value=7.0)])
    assert not result[0].successful
    assert 'omega' in result[0].reason
    assert node.path is before and node.path_msg is msg_before
    assert node.get_parameter('turn_diameter_m').value == 5.0
    result = node.set_parameters([Parameter('waypoints_file', value='/nonexistent.csv')])
    assert not result[0].successful and 'not found' in result[0].reason
    assert node.path is before
    result = node.set_parameters([Parameter('t_start_s', value=-1.0)])
    assert not result[0].successful and 't_start_s' in result[0].reason
    result = node.set_parameters([Parameter('first_turn', value='up')])
    assert not result[0].successful
    assert node.path is before


def test_waypoints_file(executor, ros_context, tmp_path):
    csv = tmp_path / 'w.csv'
    csv.write_text('x_m,y_m,t_s\n0.0,0.0,0.0\n0.0,0.1,1.0\n0.0,0.2,2.0\n0.0,0.3,3.0\n')
    node = make_node(executor, ros_context, waypoints_file=str(csv), t_start_s=10.0)
    assert node.path.stamped
    assert node.path.t_start_s == pytest.approx(10.0)
    assert node.path.t_end_s == pytest.approx(13.0)
    arrays = path_to_arrays(node.path_msg)
    assert arrays['t_s'][0] == pytest.approx(10.0)
    assert arrays['yaw_rad'][1] == pytest.approx(math.pi / 2)
    example = make_node(executor, ros_context,
                        waypoints_file=str(CONFIG_DIR / 'waypoints_example.csv'))
    assert not example.path.stamped
    assert example.path.length_m > 5.0


def test_a_recorded_drive_with_its_noise_declared(executor, ros_context, tmp_path):
    # 2 cm of noise every 5 cm: refused as a cusp when interpolated, smoothed with the noise
    csv = write_csv(tmp_path / 'drive.csv', recorded_sine(0.02))
    with pytest.raises(ValueError, match='cusps'):
        ReferenceNode(context=ros_context,
                      parameter_overrides=[Parameter('waypoints_file', value=str(csv))])
    node = make_node(executor, ros_context, waypoints_file=str(csv), waypoints_noise_m=0.02)
    kappa = [abs(node.path.point_s(float(s))[3]) for s in np.linspace(0.0, node.path.length_m,
                                                                        500)]
    assert max(kappa) < 1.2
    result = node.set_parameters([Parameter('waypoints_noise_m', value=-0.1)])
    assert not result[0].successful
    assert node.get_parameter('waypoints_noise_m').value == 0.02


def test_bad_startup_parameters_raise(ros_context):
    with pytest.raises(ValueError, match='turn_diameter_m'):
        ReferenceNode(context=ros_context,
                      parameter_overrides=[Parameter('turn_diameter_m', value=9.0)])


def test_reference_pose_follows_the_clock(executor, ros_context):
    node = make_node(executor, ros_context, publish_reference_pose=True,
                     reference_pose_rate_hz=50.0)
    listener = PathListener(ros_context)
    executor.add_node(listener)
    listener.listen_pose()
    assert spin_until(executor, lambda: len(listener.poses) >= 2, timeout_s=10.0)
    # the node clock is wall time, long after the schedule: the reference rests at the end
    pose = listener.poses[-1]
    end = node.path.sample(node.path.t_end_s)
    assert pose.pose.position.x == pytest.approx(end.q[0], abs=1e-9)
    assert pose.pose.position.y == pytest.approx(end.q[1], abs=1e-9)
    assert stamp_to_s(pose.header.stamp) > 0.0


def test_yaml_defaults_match_the_declared_parameters():
    data = yaml.safe_load((CONFIG_DIR / 'reference.yaml').read_text())
    values = data['reference']['ros__parameters']
    assert set(values) == {p.name for p in PARAMS}
    for p in PARAMS:
        assert type(values[p.name]) is type(p.default), p.name
        assert values[p.name] == pytest.approx(p.default), p.name
    assert build_reference(values).length_m == pytest.approx(50.0 + 4 * math.pi * 2.5)


def test_vehicle_defaults_come_from_the_one_vehicle_description():
    from adp_tracker.core.vehicle import VehicleConfig

    defaults = {p.name: p.default for p in PARAMS}
    vehicle = VehicleConfig()
    assert defaults['wheelbase_m'] == vehicle.wheelbase_m
    assert defaults['steer_max_rad'] == vehicle.limits.steer_max_rad
