"""The `controller` node in-process with the simulator: closed loop, missing path, bad input."""

import math
import pathlib

from conftest import Probe, make_loop, spin_until
from nav_msgs.msg import Odometry
import numpy as np
import pytest
import rclpy
from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from adp_tracker.controllers import ControllerConfig
from adp_tracker.nodes.controller import ControllerNode
from adp_tracker.ros.msgconv import s_to_sec_nanosec, yaw_to_quaternion
from adp_tracker.ros.qos import RELIABLE_QOS


def test_closed_loop_straight_row_converges(ros_context, executor):
    probe = Probe(ros_context, executor, n_rows=1)
    sim, controller = make_loop(ros_context, executor, initial=(0.3, 0.0, math.pi / 2, 0.0))
    assert spin_until(executor, lambda: controller.path is not None, 10.0)
    assert spin_until(executor, lambda: sim.sim.t_s >= 15.0, timeout_s=60.0)
    # 0.3 m to the right of a row along +y: cross-track starts at -0.3 and converges
    assert probe.cross[0] == pytest.approx(-0.3, abs=0.01)
    assert abs(probe.cross[-1]) < 0.02
    assert sim.sim.state[1] == pytest.approx(sim.sim.t_s * 0.5, abs=0.2)
    assert probe.status[-1] == 'tracking'
    assert probe.weights and all(np.all(np.isfinite(w)) for w in probe.weights)


def test_closed_loop_u_turn(ros_context, executor):
    probe = Probe(ros_context, executor, n_rows=2)
    # every step's cross-track error (the full rate of a study; the default is 10 Hz)
    sim, controller = make_loop(ros_context, executor, controller_params={'monitor_rate_hz': 0.0})
    assert spin_until(executor, lambda: controller.path is not None, 10.0)
    # row 1 ends at 20 s, the half circle (π·2.5 m) takes 15.7 s; stop 4 s into row 2
    assert spin_until(executor, lambda: sim.sim.t_s >= 40.0, timeout_s=120.0)
    turn = np.array(probe.cross[int(20 * 50):int(36 * 50)])
    assert turn.size > 700
    assert np.max(np.abs(turn)) < 0.10
    x, y = sim.sim.state[:2]
    # on row 2: x = 5 m, heading -y
    assert x == pytest.approx(5.0, abs=0.05)
    assert math.cos(sim.sim.state[2] + math.pi / 2) == pytest.approx(1.0, abs=0.01)
    assert y < 10.0


def test_no_path_commands_zero(ros_context, executor):
    probe = Probe(ros_context, executor)
    sim, controller = make_loop(ros_context, executor)
    assert spin_until(executor, lambda: len(probe.cmd) >= 5 and probe.status, timeout_s=20.0)
    assert all(c.linear.x == 0.0 and c.angular.z == 0.0 for c in probe.cmd)
    assert set(probe.status) == {'no_path'}
    assert sim.sim.state[1] == pytest.approx(0.0)


def test_nan_odometry_is_ignored_and_no_nan_published(ros_context, executor):
    probe = Probe(ros_context, executor, n_rows=1)
    controller = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('control_trigger', value='odometry')])
    executor.add_node(controller)
    odom_pub = probe.node.create_publisher(Odometry, 'odom', RELIABLE_QOS)
    joint_pub = probe.node.create_publisher(JointState, 'joint_states', RELIABLE_QOS)
    assert spin_until(executor, lambda: controller.path is not None and
                      odom_pub.get_subscription_count() > 0, 10.0)

    def send(t, x, y, yaw):
        joint = JointState(name=['steering_joint'], position=[0.0])
        joint.header.stamp.sec, joint.header.stamp.nanosec = s_to_sec_nanosec(t)
        joint_pub.publish(joint)
        odom = Odometry()
        odom.header.stamp = joint.header.stamp
        odom.pose.pose.position.x, odom.pose.pose.position.y = x, y
        _, _, odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = yaw_to_quaternion(yaw)
        odom_pub.publish(odom)

    send(0.02, 0.0, 0.0, math.pi / 2)
    assert spin_until(executor, lambda: len(probe.cmd) >= 1, 10.0)
    # the same state again (a lockstep republish) is not answered a second time
    send(0.02, 0.0, 0.0, math.pi / 2)
    send(0.04, math.nan, 0.0, math.pi / 2)
    send(0.06, 0.0, math.inf, math.pi / 2)
    send(0.08, 0.0, 0.01, math.pi / 2)
    assert spin_until(executor, lambda: len(probe.cmd) >= 2, 10.0)
    executor.spin_once(timeout_sec=0.1)
    # the two bad messages produced no step; the good ones did, with finite commands
    assert len(probe.cmd) == 2
    assert all(math.isfinite(c.linear.x) and math.isfinite(c.angular.z) for c in probe.cmd)
    assert probe.cmd[-1].linear.x > 0.0
    # odometry time jumping back (a restarted simulator) restarts the controller
    send(0.02, 0.0, 0.0, math.pi / 2)
    executor.spin_once(timeout_sec=0.1)
    assert len(probe.cmd) == 2  # 0.06 s back: out of order, ignored
    send(5.0, 0.0, 2.5, math.pi / 2)
    assert spin_until(executor, lambda: len(probe.cmd) >= 3, 10.0)
    send(1.0, 0.0, 0.5, math.pi / 2)
    assert spin_until(executor, lambda: len(probe.cmd) >= 4, 10.0)
    assert controller.loop.last_step_s == pytest.approx(1.0)


def test_bad_gain_is_refused_and_good_one_applied(ros_context, executor):
    controller = ControllerNode(context=ros_context)
    executor.add_node(controller)
    result = controller.set_parameters([Parameter('critic.q_diag', value=[1.0, 2.0, 3.0])])[0]
    assert not result.successful and 'critic.q_diag' in result.reason
    result = controller.set_parameters([Parameter('controller', value='no_such_controller')])[0]
    assert not result.successful
    assert controller.set_parameters([Parameter('critic.xi', value=10.0)])[0].successful
    assert controller.config.critic.xi == 10.0


def test_parameters_are_dotted_and_described(ros_context):
    controller = ControllerNode(context=ros_context)
    try:
        eta = controller.describe_parameter('critic.eta')
        assert eta.description.endswith('[1/s]')
        assert eta.floating_point_range[0].from_value == 0.0
        assert 'stanley' in controller.describe_parameter('controller').additional_constraints
        assert controller.get_parameter('model.limits.steer_max_rad').value == 0.6
        assert not controller.has_parameter('eta')   # no flat aliases
    finally:
        controller.destroy_node()


def test_old_flat_names_are_unknown_parameters(ros_context):
    controller = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('eta', value=20.0), Parameter('wheelbase_m', value=1.1)])
    try:
        # warned about and ignored like any misspelt key; the dotted names keep the defaults
        assert controller.unknown_parameters == ['eta', 'wheelbase_m']
        assert controller.config == ControllerConfig()
        assert not controller.has_parameter('eta') and not controller.has_parameter('xi')
    finally:
        controller.destroy_node()


@pytest.mark.parametrize('name, value, match', [
    ('critic.w0', [1.0, 2.0], r'critic\.w0'),
    ('model.limits.speed_min_m_s', 5.0, r'model\.limits\.speed_min_m_s'),
    ('stanley.softening_m_s', 'soft', r"^stanley\.softening_m_s: must be a number, got 'soft'$"),
])
def test_bad_value_at_start_up_is_refused_with_the_reason(ros_context, name, value, match):
    # ValueError from the node's check, or rclpy's ParameterException for a declared range
    with pytest.raises((ValueError, ParameterException), match=match):
        ControllerNode(context=ros_context, parameter_overrides=[Parameter(name, value=value)])


def test_freeze_service_stops_the_weights(ros_context, executor):
    probe = Probe(ros_context, executor, n_rows=1)
    sim, controller = make_loop(ros_context, executor, initial=(0.3, 0.0, math.pi / 2, 0.0))
    client = probe.node.create_client(SetBool, 'controller/set_adaptation')
    assert client.wait_for_service(timeout_sec=5.0)
    future = client.call_async(SetBool.Request(data=False))
    assert spin_until(executor, future.done, 10.0) and future.result().success
    assert spin_until(executor, lambda: len(probe.weights) >= 100, timeout_s=30.0)
    # frozen from the start: the critic keeps its warm start while the robot converges
    np.testing.assert_array_equal(probe.weights[5], probe.weights[-1])
    future = client.call_async(SetBool.Request(data=True))
    assert spin_until(executor, future.done, 10.0)
    n = len(probe.weights)
    assert spin_until(executor, lambda: len(probe.weights) >= n + 100, timeout_s=30.0)
    assert not np.array_equal(probe.weights[n], probe.weights[-1])


def test_stale_odometry_commands_zero_with_a_warning(ros_context, executor):
    # wall clock here: the reference starts now
    now_s = rclpy.clock.Clock().now().nanoseconds / 1e9
    probe = Probe(ros_context, executor, n_rows=1, t_start_s=now_s)
    controller = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('odom_timeout_s', value=0.2), Parameter('control_rate_hz', value=50.0)])
    executor.add_node(controller)
    odom_pub = probe.node.create_publisher(Odometry, 'odom', RELIABLE_QOS)
    joint_pub = probe.node.create_publisher(JointState, 'joint_states', RELIABLE_QOS)
    assert spin_until(executor, lambda: controller.path is not None and
                      odom_pub.get_subscription_count() > 0, 10.0)
    stamp = controller.get_clock().now().to_msg()
    joint = JointState(name=['steering_joint'], position=[0.0])
    joint.header.stamp = stamp
    joint_pub.publish(joint)
    odom = Odometry()
    odom.header.stamp = stamp
    odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = yaw_to_quaternion(math.pi / 2)[2:]
    odom_pub.publish(odom)
    # fresh odometry: the controller tracks (the robot sits at the path start, 0.5 m/s ahead;
    # from rest the default drive's 1 m/s² ramps the speed: 'clipped')
    assert spin_until(executor, lambda: any(c.linear.x > 0.0 for c in probe.cmd)
                      and probe.status[-1:] in (['tracking'], ['saturated'], ['clipped']), 5.0)
    # then nothing more arrives: after 0.2 s of node-clock time the command is zero
    assert spin_until(executor, lambda: probe.status[-1:] == ['stale_odometry'], 5.0)
    n = len(probe.cmd)
    assert spin_until(executor, lambda: len(probe.cmd) >= n + 3, 5.0)
    assert all(c.linear.x == 0.0 and c.angular.z == 0.0 for c in probe.cmd[n:])


def test_reset_critic_service_restores_the_warm_start(ros_context, executor):
    from std_srvs.srv import Trigger
    probe = Probe(ros_context, executor, n_rows=1)
    # the learning guard off: it would hold (or revert) learning on this unexcited straight
    # row, and the service is what is tested here
    sim, controller = make_loop(ros_context, executor, initial=(0.3, 0.0, math.pi / 2, 0.0),
                                controller_params={'learning_guard.enabled': False})
    assert spin_until(executor, lambda: len(probe.weights) >= 200, timeout_s=30.0)
    warm = np.array(probe.weights[0])
    assert not np.allclose(controller.controller.weights, warm)  # learning moved them
    client = probe.node.create_client(Trigger, 'controller/reset_critic')
    assert client.wait_for_service(timeout_sec=5.0)
    future = client.call_async(Trigger.Request())
    assert spin_until(executor, future.done, 10.0) and future.result().success
    np.testing.assert_allclose(controller.controller.weights, warm, rtol=1e-6)


def test_nested_params_file_gives_the_dotted_parameters(ros_context, tmp_path):
    shipped = pathlib.Path(__file__).resolve().parents[1] / 'config' / 'controller.yaml'
    controller = ControllerNode(context=ros_context, cli_args=[
        '--ros-args', '--params-file', str(shipped), '-p', 'use_sim_time:=false'])
    try:
        assert controller.get_parameter('critic.eta').value == 100.0
        assert controller.get_parameter('model.limits.steer_max_rad').value == 0.6
        assert controller.config == ControllerConfig()   # the file holds the defaults
    finally:
        controller.destroy_node()
    old = tmp_path / 'old.yaml'   # the old flat names are unknown keys: warned, ignored
    old.write_text('controller:\n  ros__parameters:\n    eta: 30.0\n    steer_max_rad: 0.5\n')
    controller = ControllerNode(context=ros_context,
                                cli_args=['--ros-args', '--params-file', str(old)])
    try:
        assert controller.unknown_parameters == ['eta', 'steer_max_rad']
        assert controller.config == ControllerConfig()
    finally:
        controller.destroy_node()


def test_a_normal_start_waits_for_odometry_without_a_warning(ros_context, executor, capfd):
    # started before its simulator, as every launch may: zero commands, an info, no warning
    controller = ControllerNode(context=ros_context)
    executor.add_node(controller)
    assert spin_until(executor, lambda: controller.commands_published >= 20, timeout_s=10.0)
    out = capfd.readouterr().err
    assert 'waiting for the first odom and joint_states' in out
    assert '[WARN]' not in out, out
    # really missing after first_odom_timeout_s: a warning saying so
    assert controller.set_parameters([Parameter('first_odom_timeout_s', value=0.1)])[0] \
        .successful
    seen = []

    def warned() -> bool:
        seen.append(capfd.readouterr().err)
        return 'no odom or joint_states' in ''.join(seen)
    assert spin_until(executor, warned, timeout_s=10.0)
    assert '[WARN]' in ''.join(seen) and 'after the start' in ''.join(seen)
