"""The controller node's safety: governor, plausibility, staleness, frames, errors (issue 12).

Each test reproduces one case of the issue; all of them failed on the node before the command
governor (checked against a copy of the old module).
"""

from __future__ import annotations

import math
import os
import pathlib
import subprocess
import sys

from conftest import Feeder, Probe, make_loop, path_msg, spin_until
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_srvs.srv import SetBool, Trigger

from adp_tracker.nodes.controller import ControllerNode
from adp_tracker.path import VineyardConfig, vineyard_path
from adp_tracker.ros.msgconv import s_to_sec_nanosec

ROOT = pathlib.Path(__file__).resolve().parents[1]
#: the default robot (config/vineyard.yaml)
V_MAX, RATE_MAX = 1.0, 1.0


def within_limits(cmds, v_min=0.0, v_max=V_MAX, rate_max=RATE_MAX):
    return all(math.isfinite(c.linear.x) and math.isfinite(c.angular.z)
               and v_min <= c.linear.x <= v_max and abs(c.angular.z) <= rate_max for c in cmds)


def node(ros_context, executor, **params):
    controller = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter(k.replace('__', '.'), value=v) for k, v in params.items()])
    executor.add_node(controller)
    return controller


def test_paper_adp_publishes_within_the_limits_and_says_clipped(ros_context, executor):
    probe = Probe(ros_context, executor, n_rows=1)
    sim, controller = make_loop(ros_context, executor, initial=(-0.8, -1.2, 4 * math.pi / 9, 0.0),
                                controller_params={'controller': 'paper_adp'})
    assert spin_until(executor, lambda: sim.sim.t_s >= 6.0, timeout_s=60.0)
    assert spin_until(executor, lambda: len(probe.cmd) > 250 and 'clipped' in probe.status)
    assert within_limits(probe.cmd)
    assert controller.governor.n_limited > 0


def test_unbounded_commands_publish_the_literal_paper_adp_loudly(ros_context, executor, capfd):
    probe = Probe(ros_context, executor, n_rows=1)
    sim, controller = make_loop(ros_context, executor, initial=(-0.8, -1.2, 4 * math.pi / 9, 0.0),
                                controller_params={'controller': 'paper_adp',
                                                   'unbounded_commands': True})
    assert 'unbounded_commands is true' in capfd.readouterr().err
    assert spin_until(executor, lambda: sim.sim.t_s >= 6.0, timeout_s=60.0)
    assert all(math.isfinite(c.linear.x) and math.isfinite(c.angular.z) for c in probe.cmd)
    assert not within_limits(probe.cmd)  # the paper's commands, as they are
    result = controller.set_parameters([Parameter('unbounded_commands', value=False)])[0]
    assert not result.successful and 'cannot change while running' in result.reason


@pytest.mark.parametrize('name, value, reason', [
    ('model.limits.speed_min_m_s', -1000.0,
     'below what the robot declares (robot.speed_min_m_s = 0.0)'),
    ('model.limits.speed_max_m_s', math.inf, 'must be a finite number'),
    ('model.limits.steer_rate_max_rad_s', 347.0, 'above what the robot declares'),
    ('model.limits.accel_max_m_s2', 100.0, 'above what the robot declares'),
    ('robot.speed_max_m_s', 50.0, 'read-only'),
])
def test_absurd_limits_are_refused_at_runtime(ros_context, executor, name, value, reason):
    controller = node(ros_context, executor)
    result = controller.set_parameters([Parameter(name, value=value)])[0]
    assert not result.successful and reason in result.reason
    assert controller.governor.limits.speed_min_m_s == 0.0
    assert controller.governor.limits.speed_max_m_s == 1.0


def test_a_speed_range_without_zero_is_refused(ros_context, executor):
    # a robot declaring -10..5 m/s: -10..-5 m/s or 2..3 m/s would never stop
    controller = node(ros_context, executor, robot__speed_min_m_s=-10.0,
                      robot__speed_max_m_s=5.0, model__limits__speed_max_m_s=3.0)
    assert controller.set_parameters([Parameter('model.limits.speed_min_m_s',
                                                value=-10.0)])[0].successful
    result = controller.set_parameters([Parameter('model.limits.speed_max_m_s', value=-5.0)])[0]
    # refused by the declared range (0..inf), before the governor's own check
    assert not result.successful and 'out of range' in result.reason
    assert 'model.limits.speed_max_m_s' in result.reason
    assert controller.set_parameters([Parameter('model.limits.speed_min_m_s',
                                                value=0.0)])[0].successful
    result = controller.set_parameters([Parameter('model.limits.speed_min_m_s', value=2.0)])[0]
    assert not result.successful and 'out of range' in result.reason
    assert 'model.limits.speed_min_m_s' in result.reason
    assert controller.set_parameters([Parameter('model.limits.speed_max_m_s',
                                                value=2.0)])[0].successful
    assert controller.governor.limits.speed_max_m_s == 2.0


def test_infinite_limits_are_refused_at_start_up_unless_unbounded(ros_context):
    with pytest.raises(ValueError, match=r'model\.limits\.speed_max_m_s: must be a finite'):
        ControllerNode(context=ros_context, parameter_overrides=[
            Parameter('model.limits.speed_max_m_s', value=math.inf)])
    controller = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('model.limits.speed_max_m_s', value=math.inf),
        Parameter('unbounded_commands', value=True)])
    try:
        assert controller.governor.limits is None
    finally:
        controller.destroy_node()


def test_odometry_jump_is_rejected_with_a_stop_then_tracking_resumes(ros_context, executor):
    probe = Probe(ros_context, executor, n_rows=1)
    controller = node(ros_context, executor, control_trigger='odometry')
    assert spin_until(executor, lambda: controller.path is not None, 10.0)
    feeder = Feeder(probe, executor, controller)
    t = 0.0

    def run(seconds, dx_m):
        nonlocal t
        start = len(probe.cmd)
        for _ in range(int(round(seconds * 50))):
            t += 0.02
            feeder.send(t, dx_m, 0.5 * t, math.pi / 2)  # on the row, on schedule
            assert spin_until(executor, lambda: controller.commands_published ==
                              len(probe.cmd))
        return probe.cmd[start:]

    before = run(1.0, 0.0)
    # driving: from rest at the default drive's 1 m/s² (0.25 m/s after 0.25 s); the odometry
    # here runs at 0.5 m/s whatever the command, which the slip observer reads as slip
    assert all(c.linear.x > 0.25 for c in before[20:])
    during = run(2.0, 50.0)  # the odometry says +50 m for 2 s
    assert len(during) == 100
    assert all(c.linear.x == 0.0 and c.angular.z == 0.0 for c in during)
    assert spin_until(executor, lambda: probe.status[-1:] == ['odometry_jump'])
    assert controller.gate.n_rejected == 100
    after = run(1.0, 0.0)
    assert all(c.linear.x > 0.2 for c in after[20:])
    # driving again (the restart from the stop ramps at 1 m/s²: clipped, held 2 s)
    assert spin_until(executor, lambda: probe.status[-1:] in (['tracking'], ['saturated'],
                                                             ['clipped']))


def big_path_msg(n_poses, t0_s):
    """An unstamped sine-like row of ``n_poses`` poses 5 cm apart (5 km for 100 000)."""
    s = np.arange(n_poses) * 0.05
    x, y = 0.5 * np.sin(s / 20.0), s
    yaw = np.arctan2(np.gradient(y), np.gradient(x))
    arrays = {'t_s': np.zeros(n_poses), 'x_m': x, 'y_m': y, 'yaw_rad': yaw}
    return path_msg(arrays)


def test_a_100k_pose_path_is_built_while_the_old_one_is_tracked(ros_context, executor):
    probe = Probe(ros_context, executor, n_rows=1)
    controller = node(ros_context, executor, control_trigger='odometry')
    assert spin_until(executor, lambda: controller.path is not None, 10.0)
    old = controller.path
    feeder = Feeder(probe, executor, controller)
    big = big_path_msg(100_000, 0.0)
    t = 0.0

    def step():
        nonlocal t
        t += 0.02
        feeder.send(t, 0.0, 0.5 * t, math.pi / 2)
        assert spin_until(executor, lambda: controller.commands_published == len(probe.cmd))

    for _ in range(10):
        step()
    probe.path_pub.publish(big)
    assert spin_until(executor, lambda: controller.received['reference_path'] == 2, 30.0)
    answered_while_building = 0
    while not controller.path_worker.idle:
        step()
        answered_while_building += controller.path is old
    # the control loop answered odometry while the 100 000 poses were decoded and built
    assert answered_while_building >= 3
    # driving (from rest at the default drive's 1 m/s²: 0.02 m/s per step)
    assert probe.cmd[-answered_while_building].linear.x > 0.0
    assert controller.path is not old and controller.path.length_m == pytest.approx(
        5000.0, rel=0.01)


def test_dead_simulator_gives_stale_odometry_and_a_zero_command(ros_context, executor):
    probe = Probe(ros_context, executor, n_rows=1, t_start_s=1.0)
    controller = node(ros_context, executor, use_sim_time=True, odom_timeout_wall_s=0.2)
    clock_pub = probe.node.create_publisher(Clock, '/clock', 10)
    assert spin_until(executor, lambda: controller.path is not None
                      and clock_pub.get_subscription_count() > 0, 10.0)
    feeder = Feeder(probe, executor, controller)
    for k in range(50):  # a simulator at 50 Hz: clock, then the state at that time
        t = 1.0 + 0.02 * k
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = s_to_sec_nanosec(t)
        clock_pub.publish(clock)
        feeder.send(t, 0.0, 0.5 * (t - 1.0), math.pi / 2)
    assert spin_until(executor, lambda: probe.cmd and probe.cmd[-1].linear.x > 0.3, 5.0)
    # the simulator dies: no clock, no odometry; the node clock stops with it
    n = len(probe.cmd)
    assert spin_until(executor, lambda: probe.status[-1:] == ['stale_odometry']
                      and len(probe.cmd) > n, 5.0)
    assert probe.cmd[-1].linear.x == 0.0 and probe.cmd[-1].angular.z == 0.0


def test_wrong_frames_are_warned_once_and_counted(ros_context, executor, capfd):
    probe = Probe(ros_context, executor)
    controller = node(ros_context, executor, control_trigger='odometry')
    feeder = Feeder(probe, executor, controller)
    arrays = vineyard_path(VineyardConfig(n_rows=1)).to_arrays(0.05)
    msg = path_msg(arrays)
    msg.header.frame_id = 'map'
    probe.path_pub.publish(msg)
    # no tf2_ros here: refused (never used as if it were in odom), logged once, counted
    assert spin_until(executor, lambda: controller.path_counts['refused'] == 1, 10.0)
    for k in range(5):
        feeder.send(0.02 * (k + 1), 0.0, 0.01 * k, math.pi / 2, frame='base_link')
    assert controller.path is None
    assert controller.frames.counts == {'reference_path': 1, 'odom': 5}
    assert spin_until(executor, lambda: 'path_frame_unavailable' in probe.status, 5.0)
    err = capfd.readouterr().err
    assert err.count("reference path in frame 'map'") == 1
    assert err.count("odom in frame 'base_link'") == 1


def run_controller(*ros_args):
    env = {**os.environ, 'PYTHONPATH': str(ROOT)}
    return subprocess.run(
        [sys.executable, '-c', 'from adp_tracker.nodes.controller import main; main()',
         '--ros-args', *ros_args], capture_output=True, text=True, timeout=60, env=env,
        cwd=ROOT)


@pytest.mark.parametrize('content, expected', [
    (None, 'no such file'),
    ('controller:\n  ros__parameters:\n    critic: [1, {\n', "Couldn't parse params file"),
    ('controller:\n  ros__parameters:\n    model:\n      limits:\n        speed_max_m_s: .inf\n',
     'model.limits.speed_max_m_s: must be a finite number'),
])
def test_a_bad_params_file_is_one_line_and_exit_2(tmp_path, content, expected):
    path = tmp_path / 'params.yaml'
    if content is not None:
        path.write_text(content)
    result = run_controller('--params-file', str(path))
    assert result.returncode == 2
    assert 'Traceback' not in result.stderr
    lines = [line for line in result.stderr.splitlines() if line.startswith('error:')]
    assert len(lines) == 1 and expected in lines[0], result.stderr
    assert '/project/src' not in lines[0]  # no C source locations


def test_critic_reset_warnings_are_throttled(ros_context, executor, capfd):
    probe = Probe(ros_context, executor, n_rows=1)
    controller = node(ros_context, executor, control_trigger='odometry',
                      controller='paper_adp', critic__xi=1e308)
    assert spin_until(executor, lambda: controller.path is not None, 10.0)
    feeder = Feeder(probe, executor, controller)
    for k in range(100):
        feeder.send(0.02 * (k + 1), 0.3, 0.01 * k, math.pi / 2)
    assert spin_until(executor, lambda: controller.commands_published == len(probe.cmd) == 100)
    assert controller.controller.n_weight_resets >= 50  # a reset every other step or so
    warnings = capfd.readouterr().err.count('critic weights reset')
    assert 1 <= warnings <= 2
    assert within_limits(probe.cmd)


@pytest.mark.parametrize('controller_name', ['pure_pursuit', 'stanley'])
def test_critic_services_say_they_do_nothing_without_a_critic(ros_context, executor,
                                                              controller_name):
    probe = Probe(ros_context, executor)
    node(ros_context, executor, controller=controller_name)
    for srv, name, request in ((Trigger, 'reset_critic', Trigger.Request()),
                               (SetBool, 'set_adaptation', SetBool.Request(data=False))):
        client = probe.node.create_client(srv, f'controller/{name}')
        assert client.wait_for_service(timeout_sec=5.0)
        future = client.call_async(request)
        assert spin_until(executor, future.done, 10.0)
        response = future.result()
        assert not response.success
        assert response.message == f'{controller_name} has no critic: {name} does nothing'
