"""The `sim` node in-process: odometry, /clock, lockstep, slip at runtime, timeouts, bad input."""

import math

from conftest import spin_until
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
import pytest
from rclpy.exceptions import InvalidParameterValueException
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_srvs.srv import SetBool

from adp_tracker.msgconv import quaternion_to_yaw, stamp_to_s
from adp_tracker.rosutil import RELIABLE_QOS
from sim_node.sim import SimNode

PERFECT = [Parameter('noise_position_m', value=0.0), Parameter('noise_heading_rad', value=0.0)]


def make_sim(ros_context, executor, **params):
    overrides = PERFECT + [Parameter(k, value=v) for k, v in params.items()]
    node = SimNode(context=ros_context, parameter_overrides=overrides)
    executor.add_node(node)
    return node


class Driver:
    """A test node: records odometry and /clock; in lockstep answers each odom with a command."""

    def __init__(self, ros_context, executor, command=(0.5, 0.0), answer=True):
        self.node = executor_node = __import__('rclpy').create_node(
            'driver', context=ros_context)
        executor.add_node(executor_node)
        self.command = command
        self.answer = answer
        self.odom: list[Odometry] = []
        self.truth: list[Odometry] = []
        self.clock: list[float] = []
        self.pub = executor_node.create_publisher(Twist, 'cmd_vel', RELIABLE_QOS)
        executor_node.create_subscription(Odometry, 'odom', self._on_odom, RELIABLE_QOS)
        executor_node.create_subscription(Odometry, 'ground_truth/odom', self.truth.append,
                                          RELIABLE_QOS)
        executor_node.create_subscription(
            Clock, '/clock', lambda m: self.clock.append(stamp_to_s(m.clock)), RELIABLE_QOS)

    def send(self, v, rate):
        msg = Twist()
        msg.linear.x, msg.angular.z = float(v), float(rate)
        self.pub.publish(msg)

    def _on_odom(self, msg):
        self.odom.append(msg)
        if self.answer:
            self.send(*self.command)


def test_lockstep_publishes_odometry_and_advances_clock(ros_context, executor):
    sim = make_sim(ros_context, executor, real_time_factor=0.0, lockstep=True,
                   slip_model='none', initial_x_m=0.0, initial_y_m=0.0,
                   initial_heading_rad=0.0, initial_steer_rad=0.0)
    driver = Driver(ros_context, executor, command=(0.5, 0.0))
    assert spin_until(executor, lambda: len(driver.truth) >= 51 and driver.clock
                      and max(driver.clock) >= 1.0 - 1e-9, timeout_s=20.0)
    stamps = [stamp_to_s(m.header.stamp) for m in driver.truth[:51]]
    # one message per odometry period, exactly 20 ms apart, and /clock moves with them
    assert stamps == pytest.approx([0.02 * k for k in range(51)], abs=1e-9)
    last = driver.truth[50]
    # 1 s at 0.5 m/s straight along +x (lockstep: every step got its command)
    assert last.pose.pose.position.x == pytest.approx(0.5, abs=1e-9)
    assert last.twist.twist.linear.x == pytest.approx(0.5)
    assert last.header.frame_id == 'odom' and last.child_frame_id == 'base_link'
    assert sim.sim.t_s >= 1.0


def test_runtime_slip_toggle_changes_drift(ros_context, executor):
    sim = make_sim(ros_context, executor, real_time_factor=0.0, lockstep=True,
                   slip_model='lateral', slip_amplitude=0.2, slip_start_s=1000.0,
                   slip_stop_s=math.inf,
                   initial_x_m=0.0, initial_y_m=0.0, initial_heading_rad=0.0,
                   initial_steer_rad=0.0)
    driver = Driver(ros_context, executor, command=(0.5, 0.0))
    assert spin_until(executor, lambda: sim.sim.t_s >= 1.0, timeout_s=20.0)
    y_before = sim.sim.state[1]
    assert y_before == pytest.approx(0.0, abs=1e-12)
    client = driver.node.create_client(SetBool, 'sim/set_slip')
    assert client.wait_for_service(timeout_sec=5.0)
    t_request = sim.sim.t_s
    future = client.call_async(SetBool.Request(data=True))
    assert spin_until(executor, future.done, timeout_s=10.0) and future.result().success
    t_on = sim.get_parameter('slip_start_s').value
    # slip starts when the service runs: between the request and the reply
    assert t_request <= t_on <= sim.sim.t_s
    y_on = sim.sim.state[1]
    t_reply = sim.sim.t_s
    assert spin_until(executor, lambda: sim.sim.t_s >= t_reply + 1.0, timeout_s=20.0)
    drift = sim.sim.state[1] - y_on
    # 0.2 m/s to the right of a robot heading +x: y decreases by 0.2 m per second
    assert drift == pytest.approx(-0.2 * (sim.sim.t_s - t_reply), abs=1e-9)
    future = client.call_async(SetBool.Request(data=False))
    assert spin_until(executor, future.done, timeout_s=10.0) and future.result().success
    t_off, y_off = sim.sim.t_s, sim.sim.state[1]
    assert spin_until(executor, lambda: sim.sim.t_s >= t_off + 0.5, timeout_s=20.0)
    assert sim.sim.state[1] == pytest.approx(y_off, abs=1e-12)


def test_command_timeout_stops_the_robot(ros_context, executor):
    sim = make_sim(ros_context, executor, real_time_factor=20.0, cmd_timeout_s=0.5,
                   slip_model='none')
    driver = Driver(ros_context, executor, answer=False)
    assert spin_until(executor, lambda: driver.pub.get_subscription_count() > 0, 10.0)
    driver.send(0.5, 0.0)
    assert spin_until(executor, lambda: sim.sim.last_command[0] == 0.5, timeout_s=10.0)
    t_cmd = sim.sim.t_s
    # no more commands: within the timeout (plus a period) the robot has stopped
    assert spin_until(executor, lambda: sim.sim.last_command == (0.0, 0.0), timeout_s=10.0)
    assert 0.5 <= sim.sim.t_s - t_cmd <= 0.5 + 0.1
    x = sim.sim.state[0]
    assert spin_until(executor, lambda: sim.sim.t_s >= t_cmd + 1.5, timeout_s=10.0)
    assert sim.sim.state[0] == x


def test_nan_command_is_ignored(ros_context, executor):
    sim = make_sim(ros_context, executor, real_time_factor=20.0, slip_model='none')
    driver = Driver(ros_context, executor, answer=False)
    assert spin_until(executor, lambda: driver.pub.get_subscription_count() > 0, 10.0)
    driver.send(0.3, 0.1)
    assert spin_until(executor, lambda: sim.sim.last_command == (0.3, 0.1), timeout_s=10.0)
    driver.send(math.nan, 0.0)
    driver.send(0.0, math.inf)
    # both reached the node and were refused
    assert spin_until(executor, lambda: sim.ignored_commands == 2, timeout_s=10.0)
    t0 = sim.sim.t_s
    assert spin_until(executor, lambda: sim.sim.t_s > t0 + 0.2, timeout_s=10.0)
    assert sim.sim.last_command == (0.3, 0.1)
    assert all(math.isfinite(v) for v in sim.sim.state)
    assert driver.odom and all(math.isfinite(m.pose.pose.position.x) for m in driver.odom)
    assert math.isfinite(quaternion_to_yaw(driver.odom[-1].pose.pose.orientation))


def test_out_of_range_parameter_is_refused(ros_context, executor):
    sim = make_sim(ros_context, executor, real_time_factor=20.0)
    result = sim.set_parameters([Parameter('slip_ratio', value=2.0)])[0]
    assert not result.successful
    result = sim.set_parameters([Parameter('slip_model', value='mud')])[0]
    assert not result.successful and 'slip_model' in result.reason
    result = sim.set_parameters([Parameter('slip_start_s', value=200.0)])[0]
    assert not result.successful and 'stop_s' in result.reason
    assert sim.get_parameter('slip_model').value == 'lateral'
    # a good change goes through to the running simulator
    assert sim.set_parameters([Parameter('slip_amplitude', value=0.3)])[0].successful
    assert sim.sim.config.slip.amplitude == 0.3


def test_bad_startup_parameter_is_refused(ros_context):
    with pytest.raises(InvalidParameterValueException):
        SimNode(context=ros_context, parameter_overrides=[Parameter('wheelbase_m', value=-1.0)])
    with pytest.raises(ValueError, match='slip_model'):
        SimNode(context=ros_context, parameter_overrides=[Parameter('slip_model', value='mud')])


def test_lockstep_republishes_an_unanswered_state_without_advancing(ros_context, executor):
    sim = make_sim(ros_context, executor, real_time_factor=0.0, lockstep=True,
                   lockstep_timeout_s=0.1, slip_model='none', initial_x_m=0.0,
                   initial_y_m=0.0, initial_heading_rad=0.0, initial_steer_rad=0.0)
    driver = Driver(ros_context, executor, answer=False)  # records odom, answers nothing
    deliveries = []

    def answer_all_but_the_first(msg):
        deliveries.append(msg)
        if len(deliveries) > 1:  # the controller "misses" the first state
            driver.send(0.5, 0.0)
    driver.node.create_subscription(Odometry, 'odom', answer_all_but_the_first, RELIABLE_QOS)
    assert spin_until(executor, lambda: len(driver.odom) >= 12, timeout_s=20.0)
    stamps = [stamp_to_s(m.header.stamp) for m in driver.odom[:12]]
    # t = 0 twice (the timeout republish, same stamp and same measurement), then one step per
    # command, 20 ms apart: the unanswered state was not integrated
    assert stamps == pytest.approx([0.0, 0.0] + [0.02 * k for k in range(1, 11)], abs=1e-9)
    assert driver.odom[0].pose.pose == driver.odom[1].pose.pose
    assert driver.odom[11].pose.pose.position.x == pytest.approx(0.5 * 0.2, abs=1e-9)
    assert sim.published_steps >= 11


def test_reset_and_start_services(ros_context, executor):
    from std_srvs.srv import Trigger
    sim = make_sim(ros_context, executor, real_time_factor=50.0, autostart=False,
                   slip_model='none', initial_x_m=1.0, initial_y_m=2.0,
                   initial_heading_rad=0.0, initial_steer_rad=0.0, cmd_timeout_s=0.0)
    driver = Driver(ros_context, executor, answer=False)
    start = driver.node.create_client(Trigger, 'sim/start')
    reset = driver.node.create_client(Trigger, 'sim/reset')
    assert start.wait_for_service(timeout_sec=5.0) and reset.wait_for_service(timeout_sec=5.0)
    executor.spin_once(timeout_sec=0.05)
    assert sim.sim.t_s == 0.0 and not driver.truth  # held at t = 0 until started
    future = start.call_async(Trigger.Request())
    assert spin_until(executor, future.done, 10.0) and future.result().success
    driver.send(0.5, 0.0)
    assert spin_until(executor, lambda: sim.sim.state[0] > 1.2, timeout_s=10.0)
    future = reset.call_async(Trigger.Request())
    assert spin_until(executor, future.done, 10.0) and future.result().success
    assert sim.sim.state[:2] == pytest.approx([1.0, 2.0], abs=0.02)
