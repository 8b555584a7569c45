"""Test support for the in-process controller node: the reference, the loop, a fake simulator.

Re-exported by conftest (``from conftest import Probe``), which imports this module only when
one of these names is asked for: conftest itself stays importable without rclpy.
"""

import math

from conftest import spin_until
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
import rclpy
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, String

from adp_tracker.nodes.controller import ControllerNode
from adp_tracker.path import VineyardConfig, vineyard_path
from adp_tracker.ros.commands import COMMAND_TOPICS, build_command, command_class, stamp_ns
from adp_tracker.ros.msgconv import s_to_sec_nanosec, stamp_to_s, yaw_to_quaternion
from adp_tracker.ros.qos import LATCHED_QOS, RELIABLE_QOS
from sim_node.sim import SimNode

__all__ = ['Driver', 'Feeder', 'Probe', 'make_loop', 'path_msg']


def path_msg(arrays):
    msg = Path()
    msg.header.frame_id = 'odom'
    for t, x, y, yaw in zip(arrays['t_s'], arrays['x_m'], arrays['y_m'], arrays['yaw_rad'],
                            strict=True):
        pose = PoseStamped()
        pose.header.frame_id = 'odom'
        pose.header.stamp.sec, pose.header.stamp.nanosec = s_to_sec_nanosec(float(t))
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        _, _, pose.pose.orientation.z, pose.pose.orientation.w = yaw_to_quaternion(float(yaw))
        msg.poses.append(pose)
    return msg


class Probe:
    """Publishes the reference; records the controller's outputs."""

    def __init__(self, ros_context, executor, n_rows=None, t_start_s=0.0,
                 command_type='twist_stamped'):
        self.node = rclpy.create_node('probe', context=ros_context)
        executor.add_node(self.node)
        self.cmd, self.cross, self.status, self.weights = [], [], [], []
        n = self.node
        # the twists kept (c.linear.x is the speed), ackermann messages as they are; stamps
        self.stamps = []
        n.create_subscription(command_class(command_type), COMMAND_TOPICS[command_type],
                              self._on_cmd, RELIABLE_QOS)
        n.create_subscription(Float64, 'cross_track_error', lambda m: self.cross.append(m.data),
                              RELIABLE_QOS)
        n.create_subscription(String, 'controller_status', lambda m: self.status.append(m.data),
                              RELIABLE_QOS)
        n.create_subscription(Float64MultiArray, 'critic_weights',
                              lambda m: self.weights.append(list(m.data)), RELIABLE_QOS)
        self.path_pub = n.create_publisher(Path, 'reference_path', LATCHED_QOS)
        if n_rows is not None:
            self.path = vineyard_path(VineyardConfig(n_rows=n_rows, t_start_s=t_start_s))
            self.path_pub.publish(path_msg(self.path.to_arrays(0.05)))

    def _on_cmd(self, msg):
        if hasattr(msg, 'header'):
            self.stamps.append(stamp_ns(msg.header.stamp))
        self.cmd.append(getattr(msg, 'twist', msg))


class Feeder:
    """Publishes odometry and steering joint states to ``controller`` as a simulator would."""

    def __init__(self, probe, executor, controller):
        self.executor, self.controller = executor, controller
        self.odom_pub = probe.node.create_publisher(Odometry, 'odom', RELIABLE_QOS)
        self.joint_pub = probe.node.create_publisher(JointState, 'joint_states', RELIABLE_QOS)
        assert spin_until(executor, lambda: self.odom_pub.get_subscription_count() > 0
                          and self.joint_pub.get_subscription_count() > 0, 10.0)

    def send(self, t, x, y, yaw, steer=0.0, frame='odom', wait=True):
        """Steering then odometry stamped ``t``; with ``wait``, until the node has both."""
        received = dict(self.controller.received)
        joint = JointState(name=['steering_joint'], position=[steer])
        joint.header.stamp.sec, joint.header.stamp.nanosec = s_to_sec_nanosec(t)
        self.joint_pub.publish(joint)
        odom = Odometry()
        odom.header.stamp, odom.header.frame_id = joint.header.stamp, frame
        odom.pose.pose.position.x, odom.pose.pose.position.y = x, y
        _, _, odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = yaw_to_quaternion(yaw)
        self.odom_pub.publish(odom)
        if wait:
            assert spin_until(self.executor, lambda: all(
                self.controller.received[k] > received[k] for k in ('odom', 'joint_states')))


def make_loop(ros_context, executor, initial=(0.0, 0.0, math.pi / 2, 0.0), controller_params=(),
              before_sim=None, **sim_params):
    """Controller and lockstep sim on ``executor``; ``before_sim(controller)`` runs between."""
    sim_overrides = {
        'real_time_factor': 0.0, 'lockstep': True, 'slip_model': 'none',
        'noise_position_m': 0.0, 'noise_heading_rad': 0.0,
        'initial_x_m': initial[0], 'initial_y_m': initial[1],
        'initial_heading_rad': initial[2], 'initial_steer_rad': initial[3], **sim_params}
    controller = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('control_trigger', value='odometry'),
        *(Parameter(k, value=v) for k, v in dict(controller_params).items())])
    executor.add_node(controller)
    if before_sim is not None:
        before_sim(controller)
    sim = SimNode(context=ros_context, parameter_overrides=[
        Parameter(k, value=v) for k, v in sim_overrides.items()])
    executor.add_node(sim)
    return sim, controller


class Driver:
    """A test node: records odometry and /clock; in lockstep answers each odom with a command."""

    def __init__(self, ros_context, executor, command=(0.5, 0.0), answer=True,
                 command_type='twist_stamped'):
        self.node = executor_node = __import__('rclpy').create_node(
            'driver', context=ros_context)
        executor.add_node(executor_node)
        self.command = command
        self.answer = answer
        self.command_type = command_type
        self.steer_rad = 0.0  # what the driver commanded so far (for ackermann's angle)
        self.odom: list[Odometry] = []
        self.truth: list[Odometry] = []
        self.clock: list[float] = []
        self.pub = executor_node.create_publisher(
            command_class(command_type), COMMAND_TOPICS[command_type], RELIABLE_QOS)
        executor_node.create_subscription(Odometry, 'odom', self._on_odom, RELIABLE_QOS)
        executor_node.create_subscription(Odometry, 'ground_truth/odom', self.truth.append,
                                          RELIABLE_QOS)
        executor_node.create_subscription(
            Clock, '/clock', lambda m: self.clock.append(stamp_to_s(m.clock)), RELIABLE_QOS)

    def send(self, v, rate, stamp=None):
        self.pub.publish(build_command(self.command_type, v, rate, stamp=stamp,
                                       steer_rad=self.steer_rad, period_s=0.02))

    def _on_odom(self, msg):
        self.odom.append(msg)
        if self.answer:
            self.send(*self.command, stamp=msg.header.stamp)
            self.steer_rad += self.command[1] * 0.02
