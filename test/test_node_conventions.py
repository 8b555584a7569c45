"""Issue 15, controller and recorder: command types, diagnostics, params files, unknown keys.

Each command type through the controller → sim loop, the controller's and recorder's
/diagnostics, critic_convergence, every config/*.yaml against the declared parameters.
"""

from __future__ import annotations

import math
import pathlib

from conftest import Probe, make_loop, spin_until
from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
from rclpy.parameter import Parameter
import yaml

from adp_tracker.controllers.learning import CONVERGENCE_LABELS
from adp_tracker.core import interfaces as itf
from adp_tracker.nodes.controller import ControllerNode
from adp_tracker.nodes.recorder import RecorderNode
from adp_tracker.nodes.reference import ReferenceNode
from adp_tracker.ros.commands import COMMAND_TOPICS, COMMAND_TYPES
from adp_tracker.ros.diagnostics import ERROR, OK, WARN
from adp_tracker.ros.optional import optional_import
from adp_tracker.ros.qos import RELIABLE_QOS
from sim_node.sim import SimNode

ROOT = pathlib.Path(__file__).resolve().parents[1]
HAVE_ACKERMANN = optional_import('ackermann_msgs.msg') is not None
NODES = {'controller': ControllerNode, 'sim': SimNode, 'recorder': RecorderNode,
         'reference': ReferenceNode}


def run_loop(ros_context, executor, command_type, t_end_s=4.0):
    """Controller → sim in lockstep with ``command_type``; the states and the command stamps."""
    probe = Probe(ros_context, executor, n_rows=1, command_type=command_type)

    def path_received(controller):
        # the sim starts once the controller has the path: otherwise the steps answered
        # with zero before it arrives shift the run by a load-dependent time
        assert spin_until(executor, lambda: controller.path is not None, 10.0)

    sim, controller = make_loop(ros_context, executor, initial=(0.3, 0.0, math.pi / 2, 0.0),
                                controller_params={'command_type': command_type},
                                before_sim=path_received, command_type=command_type)
    states = []

    def advanced():
        if not states or states[-1][0] != sim.sim.t_s:
            states.append((sim.sim.t_s, *map(float, sim.sim.state)))
        return sim.sim.t_s >= t_end_s
    assert spin_until(executor, advanced, 60.0)
    return sim, controller, np.array(states), probe.stamps


@pytest.mark.parametrize('command_type', COMMAND_TYPES)
def test_each_command_type_round_trips_through_the_loop(ros_context, executor, command_type):
    if command_type == 'ackermann' and not HAVE_ACKERMANN:
        pytest.skip('ackermann_msgs is not installed')
    sim, controller, states, stamps = run_loop(ros_context, executor, command_type)
    assert controller.cmd_topic == sim.cmd_topic == COMMAND_TOPICS[command_type]
    assert controller.command_type == sim.command_type == command_type
    # every command answered the state it was computed from: none stale, none timed out
    assert sim.stale_commands == 0 and sim.lockstep_timeouts == 0
    assert sim.published_steps >= 200 and sim.commands_received >= sim.published_steps - 1
    if command_type != 'twist':
        # stamped: each command carries the stamp of an odometry the sim published
        period_ns = 20_000_000
        assert len(stamps) >= 190 and all(s % period_ns == 0 for s in stamps)
        # one answer per state, in order: 0, 20 ms, 40 ms, ...
        assert stamps[:50] == [i * period_ns for i in range(50)]
    # and it tracks: the row is along +y from 0.3 m to the right, cross-track converges
    assert abs(states[-1, 1]) < 0.1


def test_twist_stamped_and_twist_drive_the_same_run(ros_context, executor):
    runs = {}
    for command_type in ('twist', 'twist_stamped'):
        sim, controller, states, _ = run_loop(ros_context, executor, command_type, 3.0)
        runs[command_type] = states
        for node in (sim, controller):
            executor.remove_node(node)
            node.destroy_node()
        for node in list(executor.get_nodes()):
            executor.remove_node(node)
            node.destroy_node()
    # the states are polled between spins, so a loaded machine may skip a step in one run:
    # compare the states at the sim times both runs saw (both start with the path in hand)
    twist = {row[0]: row for row in runs['twist']}
    stamped = {row[0]: row for row in runs['twist_stamped']}
    common = sorted(set(twist) & set(stamped))
    assert len(common) >= 100
    np.testing.assert_array_equal([twist[t] for t in common], [stamped[t] for t in common])


def diagnostics_of(ros_context, executor, name):
    """The next /diagnostics status named ``name``."""
    import rclpy
    node = rclpy.create_node('diag_listener', context=ros_context)
    executor.add_node(node)
    got = []
    node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: got.extend(
        s for s in m.status if s.name == name), 10)
    assert spin_until(executor, lambda: bool(got), 10.0)
    status = got[-1]
    return status.level[0], status.message, {kv.key: kv.value for kv in status.values}


def test_controller_diagnostics_carry_rate_saturation_and_critic_health(ros_context, executor):
    # two rows (~60 s of schedule): the lockstep sim runs on while the diagnostics come in
    # (up to 1 s of wall time), and one row's 20 s were sometimes finished by then
    probe = Probe(ros_context, executor, n_rows=2)
    sim, controller = make_loop(ros_context, executor, initial=(0.3, 0.0, math.pi / 2, 0.0))
    conv = []
    probe.node.create_subscription(type(__import__('std_msgs.msg').msg.Float64MultiArray()),
                                   itf.TOPIC_CRITIC_CONVERGENCE, conv.append, RELIABLE_QOS)
    # the reported status is held 2 s (core/status_hold.py): the approach shows until ~4 s
    assert spin_until(executor, lambda: sim.sim.t_s >= 6.0, 60.0)
    level, message, values = diagnostics_of(ros_context, executor, 'controller: controller')
    assert level == OK and message in ('tracking', 'saturated', 'clipped')
    assert values['command_type'] == 'twist_stamped' and values['command_topic'] == 'cmd_vel'
    assert 100 < int(values['control_steps']) <= controller.health.steps
    # odometry trigger at the sim's 50 Hz stamps: 50 steps per second of node clock
    assert float(values['rate_achieved_hz']) == pytest.approx(50.0, rel=1e-6)
    assert 0.0 <= float(values['saturated_percent']) <= 100.0
    assert 0.0 <= float(values['clipped_percent']) <= 100.0
    assert values['critic'] == 'true'
    assert int(values['critic_weight_resets']) == controller.controller.n_weight_resets
    assert int(values['critic_rejected_updates']) == controller.controller.n_rejected_updates
    # critic_convergence: labelled, one per step of the robust critic
    assert conv and conv[-1].layout.dim[0].label == ','.join(CONVERGENCE_LABELS)
    assert len(conv[-1].data) == len(CONVERGENCE_LABELS)


def test_controller_diagnostics_level_follows_the_status(ros_context, executor):
    controller = ControllerNode(context=ros_context)
    executor.add_node(controller)
    for status, level in (('odometry_jump', ERROR), ('blocked', ERROR),
                          ('stale_odometry', WARN), ('tracking', OK)):
        controller._last_status = status
        (report,) = controller._diagnostics()
        assert (report.level, report.message) == (level, status)


def test_recorder_diagnostics_carry_written_dropped_bytes(ros_context, executor, tmp_path):
    import rclpy
    from std_msgs.msg import String
    recorder = RecorderNode(context=ros_context, parameter_overrides=[
        Parameter('bag_path', value=str(tmp_path / 'bag')),
        Parameter('topics', value=['controller_status', 'odom'])])
    executor.add_node(recorder)
    node = rclpy.create_node('talker', context=ros_context)
    executor.add_node(node)
    pub = node.create_publisher(String, 'controller_status', RELIABLE_QOS)
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0, 10.0)
    for text in ('a', 'bb', 'ccc'):
        pub.publish(String(data=text))
    assert spin_until(executor, lambda: recorder.message_count == 3, 10.0)
    level, _, values = diagnostics_of(ros_context, executor, 'recorder: recorder')
    assert level == OK
    assert values['messages_written'] == '3' and values['messages_dropped'] == '0'
    assert values['/controller_status messages'] == '3' and values['/odom messages'] == '0'
    # CDR String as received: 4 encapsulation + 4 length + text + NUL
    assert int(values['bytes_written']) == sum(recorder.bytes_written.values()) == \
        sum(8 + len(t) + 1 for t in ('a', 'bb', 'ccc'))


@pytest.mark.parametrize('name', sorted(NODES))
def test_every_params_file_names_only_declared_parameters(ros_context, name):
    path = ROOT / 'config' / f'{name}.yaml'
    keys = yaml.safe_load(path.read_text())[name]['ros__parameters']
    flat = {}

    def walk(prefix, mapping):
        for key, value in mapping.items():
            if isinstance(value, dict):
                walk(f'{prefix}{key}.', value)
            else:
                flat[f'{prefix}{key}'] = value
    walk('', keys)
    kwargs = {'cli_args': ['--ros-args', '--params-file', str(path),
                           '-p', 'use_sim_time:=false']}
    if name == 'recorder':
        kwargs['cli_args'] += ['-p', f'bag_path:={ROOT / "build" / "never_created"}']
    node = NODES[name](context=ros_context, **kwargs) if name != 'recorder' else None
    try:
        if node is not None:
            declared = set(node._parameters)
            assert set(flat) <= declared, set(flat) - declared
            if hasattr(node, 'unknown_parameters'):
                assert node.unknown_parameters == []
    finally:
        if node is not None:
            node.destroy_node()
    if name == 'recorder':
        from adp_tracker.nodes.recorder import PARAMS
        assert set(flat) <= {p.name for p in PARAMS} | {'use_sim_time'}


@pytest.mark.parametrize('name', ['controller', 'recorder'])
def test_an_unknown_params_file_key_is_warned_about(ros_context, tmp_path, capfd, name):
    params = tmp_path / 'params.yaml'
    params.write_text(f'{name}:\n  ros__parameters:\n    contrl_rate_hz: 20.0\n'
                      f'    critic:\n      etta: 3.0\n')
    extra = ['-p', f'bag_path:={tmp_path / "bag"}'] if name == 'recorder' else []
    node = NODES[name](context=ros_context,
                       cli_args=['--ros-args', '--params-file', str(params), *extra])
    try:
        assert node.unknown_parameters == ['contrl_rate_hz', 'critic.etta']
    finally:
        node.destroy_node()
    err = capfd.readouterr().err
    assert 'ignoring unknown parameter(s) contrl_rate_hz, critic.etta' in err
