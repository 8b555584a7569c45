"""Controllers of one's own: ``controller: "module:Class"`` in the batch runner and the node."""

from __future__ import annotations

from pathlib import Path

import pytest

from adp_tracker.controllers import ControllerConfig, make_controller
from adp_tracker.runs.batch import evaluate
from adp_tracker.runs.scenario import ScenarioError, load_scenario

CONFIG = Path(__file__).resolve().parents[1] / 'config'
PLUGIN = 'adp_tracker.controllers.example_plugin:HeadingPursuit'


def test_a_plugin_runs_in_the_batch_runner():
    scenario = load_scenario([CONFIG / 'vineyard.yaml'], {
        'controller.controller': PLUGIN, 'duration_s': 30.0, 'sim.slip_amplitude': 0.0})
    result = evaluate(scenario)
    # it is the plugin that ran: no critic weights, and it tracks the first row (< 5 cm)
    assert result.run is not None and result.run.weights.size == 0
    window = result.metrics['windows'].get('tracking', result.metrics)
    assert window['errors']['cross_track']['rmse'] < 0.05
    assert not result.lost


@pytest.mark.parametrize('name, reason', [
    ('no_such_module_xyz:Thing', 'cannot import'),
    ('adp_tracker.controllers.example_plugin:Missing', 'has no class'),
    ('adp_tracker.core.angles:TWO_PI', 'has no class'),
    ('adp_tracker.core.vehicle:VehicleConfig', 'does not implement TrackingController'),
])
def test_a_plugin_that_cannot_be_used_is_refused_with_the_reason(name, reason):
    with pytest.raises(ValueError, match=reason):
        ControllerConfig(controller=name)
    with pytest.raises(ScenarioError, match=reason):
        load_scenario([CONFIG / 'vineyard.yaml'], {'controller.controller': name})


def test_make_controller_builds_the_plugin_with_the_config():
    config = ControllerConfig.from_mapping({'controller': PLUGIN, 'model.wheelbase_m': 1.1})
    controller = make_controller(config)
    assert type(controller).__name__ == 'HeadingPursuit'
    assert controller.config.model.wheelbase_m == 1.1


def test_a_plugin_runs_in_the_controller_node(executor, ros_context):
    from conftest import spin_until
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry
    from nav_msgs.msg import Path as PathMsg
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from adp_tracker.nodes.controller import ControllerNode
    from adp_tracker.nodes.reference import path_message
    from adp_tracker.path import VineyardConfig, vineyard_path
    from adp_tracker.ros.msgconv import yaw_to_quaternion
    from adp_tracker.ros.qos import LATCHED_QOS, RELIABLE_QOS

    # a drive that follows a speed jump (the default one ramps at 1 m/s²): the law's first
    # command is published as it is
    node = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('controller', value=PLUGIN), Parameter('control_trigger', value='odometry'),
        Parameter('robot.accel_max_m_s2', value=50.0),
        Parameter('model.limits.accel_max_m_s2', value=50.0)])
    executor.add_node(node)
    assert type(node.controller).__name__ == 'HeadingPursuit'
    probe = __import__('rclpy').create_node('probe', context=ros_context)
    executor.add_node(probe)
    commands: list = []
    probe.create_subscription(TwistStamped, 'cmd_vel', commands.append, RELIABLE_QOS)
    path_pub = probe.create_publisher(PathMsg, 'reference_path', LATCHED_QOS)
    odom_pub = probe.create_publisher(Odometry, 'odom', RELIABLE_QOS)
    joint_pub = probe.create_publisher(JointState, 'joint_states', RELIABLE_QOS)
    joint = JointState(name=['steering_joint'], position=[0.0])
    joint.header.stamp.sec = 1
    ref = vineyard_path(VineyardConfig(), wheelbase_m=0.8)
    path_pub.publish(path_message(ref, 0.05, probe.get_clock().now().to_msg()))
    assert spin_until(executor, lambda: node.path is not None, timeout_s=10.0)
    odom = Odometry()
    odom.header.frame_id = 'odom'
    odom.header.stamp.sec = 1
    odom.pose.pose.position.x = 0.05
    qx, qy, qz, qw = yaw_to_quaternion(1.5)
    odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = qz, qw
    assert spin_until(executor, lambda: (joint_pub.publish(joint), odom_pub.publish(odom),
                                         bool(commands))[2], timeout_s=10.0)
    # the plugin's law: at the reference speed, steering toward the row
    assert commands[-1].twist.linear.x == pytest.approx(0.5, abs=0.05)


def test_a_plugin_declares_settings_of_its_own_for_batch_and_scenario():
    base = {'controller.controller': PLUGIN, 'duration_s': 20.0, 'sim.slip_amplitude': 0.0}
    default = load_scenario([CONFIG / 'vineyard.yaml'], base)
    assert default.controller['plugin.heading_gain'] == 1.5
    tuned = load_scenario([CONFIG / 'vineyard.yaml'],
                          {**base, 'controller.plugin.heading_gain': 3})  # an int for a float
    config = tuned.controller_config()
    assert config.plugin.heading_gain == 3.0
    assert config.to_parameters()['plugin.heading_gain'] == 3.0
    # the setting reaches the law: another gain, another run
    runs = [evaluate(s).run for s in (default, tuned)]
    assert not (runs[0].cmd == runs[1].cmd).all()


@pytest.mark.parametrize('sets, reason', [
    ({'controller.plugin.heading_gain': -1.0}, 'controller.plugin.heading_gain: must be'),
    ({'controller.plugin.k': 1.0}, 'known here: plugin.cross_track_gain_1_m'),
])
def test_a_plugin_setting_is_validated_like_a_built_in_one(sets, reason):
    with pytest.raises(ScenarioError, match=reason):
        load_scenario([CONFIG / 'vineyard.yaml'], {'controller.controller': PLUGIN, **sets})


def test_plugin_settings_of_a_built_in_controller_are_refused():
    with pytest.raises(ValueError, match=r"plugin\.heading_gain \(plugin\.\* settings are"):
        ControllerConfig.from_mapping({'plugin.heading_gain': 2.0})
    with pytest.raises(ScenarioError, match='settings of a plugin controller'):
        load_scenario([CONFIG / 'vineyard.yaml'], {'controller.plugin.heading_gain': 2.0})


def test_the_node_declares_the_plugin_settings_as_parameters(ros_context):
    from rcl_interfaces.msg import ParameterType
    from rclpy.parameter import Parameter

    from adp_tracker.nodes.controller import ControllerNode

    node = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('controller', value=PLUGIN), Parameter('plugin.heading_gain', value=2)])
    try:
        assert node.config.plugin.heading_gain == 2.0
        descriptor = node.describe_parameter('plugin.heading_gain')
        assert descriptor.type == ParameterType.PARAMETER_DOUBLE
        assert 'heading gain' in descriptor.description
        assert descriptor.floating_point_range[0].from_value == 0.0
        # changed at runtime like a built-in gain: the controller restarts with it
        assert node.set_parameters([Parameter('plugin.heading_gain', value=2.5)])[0].successful
        assert node.controller.settings.heading_gain == 2.5
        refused = node.set_parameters([Parameter('plugin.heading_gain', value=-1.0)])[0]
        assert not refused.successful and 'plugin.heading_gain' in refused.reason
        switch = node.set_parameters([Parameter('controller', value='stanley')])[0]
        assert not switch.successful and 'restart' in switch.reason
    finally:
        node.destroy_node()
