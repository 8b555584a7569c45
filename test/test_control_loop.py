"""The control loop shared by the controller node, the batch runner and replay."""

from __future__ import annotations

from dataclasses import replace
import math
from pathlib import Path

import numpy as np
import pytest

from adp_tracker.controllers import ControllerConfig, make_controller
from adp_tracker.core.governor import JumpCheck, command_limits
from adp_tracker.core.loop import ControlLoop, output_problem
from adp_tracker.core.statuses import (
    STATUS_CLIPPED,
    STATUS_CONTROLLER_FAULT,
    STATUS_NO_PATH,
    STATUS_ODOMETRY_JUMP,
    STATUSES,
)
from adp_tracker.core.vehicle import ActuatorLimits
from adp_tracker.path import VineyardConfig, vineyard_path
from adp_tracker.runs.batch import control_loop, evaluate, run_scenario
from adp_tracker.runs.scenario import ScenarioError, load_scenario

CONFIG = Path(__file__).resolve().parents[1] / 'config'
BAD_PLUGINS = ('faulty_plugins:FourErrors', 'faulty_plugins:NanSpeed', 'faulty_plugins:Raises',
               'faulty_plugins:NotAnOutput', 'faulty_plugins:UnknownStatus')


DEFAULT_LIMITS = command_limits()


def _loop(name: str = 'robust_adp', limits: ActuatorLimits | None = DEFAULT_LIMITS,
          ) -> ControlLoop:
    config = ControllerConfig(controller=name)
    return ControlLoop(make_controller(config), limits, JumpCheck(), period_s=0.02,
                       wheelbase_m=0.8)


def _path() -> object:
    return vineyard_path(VineyardConfig(n_rows=1), wheelbase_m=0.8)


@pytest.mark.parametrize('name', BAD_PLUGINS)
def test_a_broken_plugin_gives_a_fault_and_a_zero_command(name):
    loop = _loop(name)
    assert loop.set_path(_path()) == ''
    statuses = []
    for k in range(100):
        t = 0.02 * k
        step = loop.step_measured(t, np.array([0.05, 0.01 * t, 1.5, 0.0]))
        assert step is not None
        assert math.isfinite(step.speed_m_s) and math.isfinite(step.steer_rate_rad_s)
        statuses.append(step.status)
        if step.status == STATUS_CONTROLLER_FAULT:
            assert (step.speed_m_s, step.steer_rate_rad_s) == (0.0, 0.0)
            assert step.held and 'commanding zero' in step.message
    assert STATUS_CONTROLLER_FAULT in statuses
    assert loop.health.faults >= 1


def test_a_broken_plugin_in_the_batch_runner_runs_to_the_end_with_warnings():
    scenario = load_scenario([CONFIG / 'vineyard.yaml'], {
        'controller.controller': 'faulty_plugins:FourErrors', 'duration_s': 2.0})
    run = run_scenario(scenario)
    assert run.t_s.size == scenario.n_steps + 1  # ran to the end, never raised
    assert np.all(run.cmd == 0.0)
    assert any('controller_fault' in w and 'errors: expected 7' in w for w in run.warnings)


def test_output_problem_names_what_is_wrong():
    loop = _loop('adp_tracker.controllers.example_plugin:HeadingPursuit')
    loop.set_path(_path())
    good = loop.controller.step(0.0, np.array([0.05, 0.0, 1.5, 0.0]), 0.02)
    assert output_problem(good, 0) == ''
    assert output_problem(replace(good, weights=np.zeros(2)), 3).startswith(
        'weights: expected 3 entries')
    assert output_problem(replace(good, steer_rate_rad_s=math.inf), 0).startswith('non-finite')
    assert output_problem(replace(good, errors=np.zeros((7, 2))), 0).startswith(
        'errors: expected 7')
    assert 'status None' in output_problem(replace(good, status=None), 0)
    assert output_problem(object(), 0).startswith('expected a ControlOutput')


def test_a_broken_plugin_in_the_node_gives_a_fault_and_zero_commands(executor, ros_context):
    """On the landed main a plugin returning 4 errors crashed the node (IndexError)."""
    from conftest import spin_until
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry
    from nav_msgs.msg import Path as PathMsg
    import rclpy
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from adp_tracker.nodes.controller import ControllerNode
    from adp_tracker.nodes.reference import path_message
    from adp_tracker.ros.msgconv import yaw_to_quaternion
    from adp_tracker.ros.qos import LATCHED_QOS, RELIABLE_QOS

    node = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('controller', value='faulty_plugins:FourErrors'),
        Parameter('control_trigger', value='odometry')])
    executor.add_node(node)
    probe = rclpy.create_node('probe', context=ros_context)
    executor.add_node(probe)
    commands: list = []
    statuses: list = []
    probe.create_subscription(TwistStamped, 'cmd_vel', commands.append, RELIABLE_QOS)
    probe.create_subscription(String, 'controller_status', lambda m: statuses.append(m.data),
                              LATCHED_QOS)
    path_pub = probe.create_publisher(PathMsg, 'reference_path', LATCHED_QOS)
    odom_pub = probe.create_publisher(Odometry, 'odom', RELIABLE_QOS)
    joint_pub = probe.create_publisher(JointState, 'joint_states', RELIABLE_QOS)
    path_pub.publish(path_message(_path(), 0.05, probe.get_clock().now().to_msg()))
    assert spin_until(executor, lambda: node.path is not None, timeout_s=10.0)
    for k in range(1, 6):
        stamp = k * 0.02
        joint = JointState(name=['steering_joint'], position=[0.0])
        odom = Odometry()
        odom.header.frame_id = 'odom'
        for msg in (joint, odom):
            msg.header.stamp.sec, msg.header.stamp.nanosec = 0, int(stamp * 1e9)
        odom.pose.pose.position.x = 0.05
        _, _, qz, qw = yaw_to_quaternion(1.5)
        odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = qz, qw
        joint_pub.publish(joint)
        odom_pub.publish(odom)
        assert spin_until(executor, lambda k=k: len(commands) >= k, timeout_s=10.0)
    assert all(c.twist.linear.x == 0.0 and c.twist.angular.z == 0.0 for c in commands)
    assert spin_until(executor, lambda: STATUS_CONTROLLER_FAULT in statuses, timeout_s=5.0)
    assert node.loop.health.faults >= 5


def test_every_status_is_defined_in_one_place():
    from adp_tracker import controllers
    from adp_tracker.controllers.mpc import STATUS_SOLVER_FALLBACK
    assert controllers.STATUSES is STATUSES
    for status in (STATUS_SOLVER_FALLBACK, STATUS_CLIPPED, STATUS_ODOMETRY_JUMP,
                   STATUS_CONTROLLER_FAULT, STATUS_NO_PATH):
        assert status in STATUSES


def test_no_path_is_a_zero_command_and_the_controller_is_told():
    loop = _loop()
    step = loop.step(0.0, np.array([0.0, 0.0, 0.0, 0.0]))
    assert step is not None and step.status == STATUS_NO_PATH and step.held
    assert loop.controller.observer.last_speed_m_s == 0.0


def test_a_repeated_stamp_gets_no_second_command():
    loop = _loop()
    loop.set_path(_path())
    q = np.array([0.05, 0.0, 1.5, 0.0])
    assert loop.step(1.0, q) is not None
    assert loop.step(1.0, q) is None


def test_an_odometry_jump_is_held_and_time_back_restarts():
    loop = _loop()
    loop.set_path(_path())
    assert loop.step_measured(0.0, np.array([0.05, 0.0, 1.5, 0.0])).status != STATUS_ODOMETRY_JUMP
    jumped = loop.step_measured(0.02, np.array([5.0, 0.0, 1.5, 0.0]))
    assert jumped.status == STATUS_ODOMETRY_JUMP and jumped.held
    restarted = loop.step_measured(-5.0, np.array([0.05, 0.0, 1.5, 0.0]))
    assert restarted is not None and not restarted.held


def test_the_governor_acts_in_the_loop_and_the_controller_hears_the_governed_command():
    # a speed limit tighter than the controller's model: the governor clips (an acceleration
    # limit that lets the first step reach it)
    loop = _loop(limits=command_limits(speed_max_m_s=0.1, accel_max_m_s2=50.0))
    loop.set_path(_path())
    step = loop.step_measured(0.0, np.array([0.05, 0.0, 1.5, 0.0]))
    assert step.status == STATUS_CLIPPED and step.speed_m_s == pytest.approx(0.1)
    assert loop.controller.observer.last_speed_m_s == pytest.approx(0.1)


def test_the_paper_scenario_is_refused_by_batch_without_unbounded_commands():
    with pytest.raises(ScenarioError, match='unbounded_commands: true publishes unlimited'):
        control_loop(load_scenario([CONFIG / 'paper.yaml'], {'unbounded_commands': False}))
    result = evaluate(load_scenario([CONFIG / 'paper.yaml'], {'duration_s': 0.05}))
    assert result.run is not None and result.run.t_s.size >= 2


def test_batch_main_refuses_the_limitless_scenario_with_exit_2(capsys, tmp_path):
    from adp_tracker.runs.batch_cli import main
    code = main(['--scenario', str(CONFIG / 'paper.yaml'), '--set', 'unbounded_commands=false',
                 '--set', 'duration_s=0.05', '--out', str(tmp_path)])
    assert code == 2
    assert 'unbounded_commands: true' in capsys.readouterr().err


def test_tracking_mode_is_a_scenario_key_every_runner_reads():
    follow = load_scenario([CONFIG / 'vineyard.yaml'], {'tracking_mode': 'path'})
    assert control_loop(follow).mode == 'path'
    # the published reference is stamped: auto keeps it on the clock, as the node does
    assert control_loop(load_scenario([CONFIG / 'vineyard.yaml'])).mode == 'time'
    with pytest.raises(ScenarioError, match='tracking_mode'):
        load_scenario([CONFIG / 'vineyard.yaml'], {'tracking_mode': 'clock'})
