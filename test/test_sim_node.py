"""The `sim` node in-process.

Odometry, /clock, /tf, lockstep, the command types, slip at runtime, timeouts, bad input,
parameter descriptions and unknown keys.
"""

import math

from conftest import Driver, spin_until
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.exceptions import InvalidParameterValueException
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from adp_tracker.ros.commands import COMMAND_TYPES
from adp_tracker.ros.msgconv import quaternion_to_yaw, stamp_to_s
from adp_tracker.ros.optional import optional_import
from adp_tracker.ros.qos import RELIABLE_QOS
from sim_node.model import SimConfig, Simulator
from sim_node.sim import PARAMS, SimNode

TF2 = optional_import('tf2_msgs.msg')

#: perfect odometry, and a drive that follows a speed step at once (the default one ramps at
#: 1 m/s²): these tests check the node's plumbing with command steps
PERFECT = [Parameter('noise_position_m', value=0.0), Parameter('noise_heading_rad', value=0.0),
           Parameter('accel_max_m_s2', value=50.0)]


def make_sim(ros_context, executor, **params):
    overrides = PERFECT + [Parameter(k, value=v) for k, v in params.items()]
    node = SimNode(context=ros_context, parameter_overrides=overrides)
    executor.add_node(node)
    return node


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
    assert last.header.frame_id == 'odom' and last.child_frame_id == 'base_link_truth'
    assert driver.odom[50].child_frame_id == 'base_link'
    assert sim.sim.t_s >= 1.0
    # twist covariance filled: exact planar rates, the unobserved axes unknown
    cov = np.array(driver.odom[50].twist.covariance).reshape(6, 6)
    assert np.all(np.diag(cov)[[0, 1, 5]] == 1e-12) and np.all(np.diag(cov)[2:5] == 1e6)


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


def test_slip_state_reports_the_active_segment_amplitude(ros_context, executor):
    profile = ('[{t0_s: 0.2, t1_s: 1.0, model: lateral, amplitude: 0.2, shape: ramp},'
               ' {t0_s: 1.0, t1_s: 2.0, model: lateral, amplitude: 0.1, shape: sine,'
               ' period_s: 0.4}]')
    sim = make_sim(ros_context, executor, real_time_factor=0.0, lockstep=True,
                   slip_profile=profile, initial_x_m=0.0, initial_y_m=0.0,
                   initial_heading_rad=0.0, initial_steer_rad=0.0, monitor_rate_hz=0.0)
    assert sim.sim.config.slip.label == 'profile'
    driver = Driver(ros_context, executor, command=(0.5, 0.0))
    slip_msgs = []
    driver.node.create_subscription(Float64MultiArray, 'slip_state', slip_msgs.append,
                                    RELIABLE_QOS)
    assert spin_until(executor, lambda: len(driver.truth) >= 76 and len(slip_msgs) >= 76,
                      timeout_s=30.0)
    labels = slip_msgs[0].layout.dim[0].label.split(',')
    assert labels[:5] == ['active', 'slip_vx_m_s', 'slip_vy_m_s', 'slip_yaw_rate_rad_s',
                          'slip_steer_rate_rad_s'] and labels[5:] == ['amplitude', 'segment']
    for truth, msg in zip(driver.truth[:76], slip_msgs[:76], strict=True):  # same order
        t = stamp_to_s(truth.header.stamp)
        values = dict(zip(labels, msg.data, strict=True))
        if t < 0.2 - 1e-9:
            want, segment = 0.0, -1.0
        elif t < 1.0 - 1e-9:
            want, segment = 0.2 * (t - 0.2) / 0.8, 0.0
        else:
            want, segment = 0.1 * math.sin(2.0 * math.pi * (t - 1.0) / 0.4), 1.0
        assert values['amplitude'] == pytest.approx(want, abs=1e-9), t
        assert values['segment'] == segment and values['active'] == float(segment >= 0)
        assert values['slip_vy_m_s'] == pytest.approx(-want, abs=1e-9)  # rolling at 0.5 m/s


def test_slip_profile_and_actuator_parameters_at_runtime(ros_context, executor):
    sim = make_sim(ros_context, executor, real_time_factor=20.0)
    bad = '[{t0_s: 1, t1_s: 2, model: lateral, amplitude: 0.1, shape: sine}]'
    result = sim.set_parameters([Parameter('slip_profile', value=bad)])[0]
    assert not result.successful and 'slip_profile[0].period_s' in result.reason
    result = sim.set_parameters([Parameter('steer_lag_s', value=0.0005)])[0]
    assert not result.successful and 'physics_dt_s' in result.reason
    good = '[{t0_s: 1, t1_s: 2, model: lateral, amplitude: 0.1, shape: ramp}]'
    assert sim.set_parameters([Parameter('slip_profile', value=good),
                               Parameter('steer_lag_s', value=0.1),
                               Parameter('steer_gain', value=0.8),
                               Parameter('speed_lag_s', value=0.3)])[0].successful
    cfg = sim.sim.config
    assert cfg.slip.segments[0].shape == 'ramp' and cfg.actuator_summary == (
        'steering lag 0.1 s gain 0.8, speed lag 0.3 s')
    # set_slip switches the shorthand: with a profile in force it says so instead
    client = rclpy_client(sim, SetBool, 'sim/set_slip')
    future = client.call_async(SetBool.Request(data=True))
    assert spin_until(executor, future.done, timeout_s=10.0)
    assert not future.result().success and 'slip_profile' in future.result().message


def rclpy_client(node, srv, name):
    client = node.create_client(srv, name)
    assert client.wait_for_service(timeout_sec=5.0)
    return client


def test_bad_startup_parameter_is_refused(ros_context):
    with pytest.raises(InvalidParameterValueException):
        SimNode(context=ros_context, parameter_overrides=[Parameter('wheelbase_m', value=-1.0)])
    with pytest.raises(ValueError, match='slip_model'):
        SimNode(context=ros_context, parameter_overrides=[Parameter('slip_model', value='mud')])
    with pytest.raises(ValueError, match=r'slip_profile\[0\]\.t1_s'):
        SimNode(context=ros_context, parameter_overrides=[Parameter(
            'slip_profile', value='[{t0_s: 1, t1_s: 0.5, model: lateral, amplitude: 0.1}]')])
    with pytest.raises(ValueError, match=r'physics_dt_s: 0\.001 s must divide .*1/odom_rate_hz'
                       r'.*e\.g\. physics_dt_s 0\.000980392157 s \(34 steps'):
        SimNode(context=ros_context, parameter_overrides=[Parameter('odom_rate_hz', value=30.0)])


def test_lockstep_republishes_an_unanswered_state_without_advancing(ros_context, executor):
    sim = make_sim(ros_context, executor, real_time_factor=0.0, lockstep=True,
                   lockstep_timeout_s=0.1, slip_model='none', initial_x_m=0.0,
                   initial_y_m=0.0, initial_heading_rad=0.0, initial_steer_rad=0.0)
    driver = Driver(ros_context, executor, answer=False)  # records odom, answers nothing
    deliveries = []

    def answer_all_but_the_first(msg):
        deliveries.append(msg)
        if len(deliveries) > 1:  # the controller "misses" the first state
            driver.send(0.5, 0.0, stamp=msg.header.stamp)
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


def lockstep_sim(ros_context, executor, **params):
    return make_sim(ros_context, executor, real_time_factor=0.0, lockstep=True,
                    slip_model='none', initial_x_m=0.0, initial_y_m=0.0,
                    initial_heading_rad=0.0, initial_steer_rad=0.0, **params)


@pytest.mark.parametrize('command_type', COMMAND_TYPES)
def test_each_command_type_drives_the_sim_alike(ros_context, executor, command_type):
    if command_type == 'ackermann' and optional_import('ackermann_msgs.msg') is None:
        pytest.skip('ackermann_msgs is not installed')
    sim = lockstep_sim(ros_context, executor, command_type=command_type, duration_s=1.0)
    driver = Driver(ros_context, executor, command=(0.5, 0.2), command_type=command_type)
    assert spin_until(executor, lambda: sim.finished, timeout_s=20.0)
    expected = Simulator(SimConfig(initial_state=(0.0, 0.0, 0.0, 0.0)))
    for _ in range(50):
        expected.advance(0.5, 0.2, 0.02)
    # 1 s at 0.5 m/s, steering at 0.2 rad/s: the same trajectory whatever carried the command
    # (AckermannDrive's fields are float32: the angle asked for is rounded to ~1e-8 rad)
    assert sim.sim.t_s == pytest.approx(1.0)
    tolerance = 1e-7 if command_type == 'ackermann' else 1e-9
    assert sim.sim.state == pytest.approx(expected.state, abs=tolerance)
    assert sim.stale_commands == 0 and sim.published_steps == 51
    assert driver.odom


@pytest.mark.parametrize('command_type', ['twist_stamped', 'ackermann'])
def test_lockstep_ignores_a_command_answering_another_state(ros_context, executor,
                                                            command_type):
    if command_type == 'ackermann' and optional_import('ackermann_msgs.msg') is None:
        pytest.skip('ackermann_msgs is not installed')
    from builtin_interfaces.msg import Time
    sim = lockstep_sim(ros_context, executor, command_type=command_type, duration_s=0.4)
    driver = Driver(ros_context, executor, answer=False, command_type=command_type)
    previous = []

    def answer_late_then_right(msg):
        if previous:  # a late answer to the previous state (would drive 0.9 m/s)
            driver.send(0.9, 0.0, stamp=previous[-1])
        later = Time(sec=msg.header.stamp.sec + 5, nanosec=msg.header.stamp.nanosec)
        driver.send(0.8, 0.0, stamp=later)  # an answer to a state not published yet
        driver.send(0.5, 0.0, stamp=msg.header.stamp)
        previous.append(msg.header.stamp)
    driver.node.create_subscription(Odometry, 'odom', answer_late_then_right, RELIABLE_QOS)
    assert spin_until(executor, lambda: sim.finished, timeout_s=20.0)
    # only the commands stamped with the state they answer moved the robot
    assert sim.sim.state[0] == pytest.approx(0.5 * 0.4, abs=1e-9)
    assert sim.stale_commands >= 2 * 20 - 1


@pytest.mark.skipif(TF2 is None, reason='tf2_msgs is not installed')
def test_tf_is_stamped_like_the_odometry(ros_context, executor):
    sim = lockstep_sim(ros_context, executor, lockstep_timeout_s=0.05, duration_s=0.5,
                       noise_model='drift', drift_position_m_per_sqrt_m=0.01,
                       drift_heading_rad_per_sqrt_m=0.01)
    driver = Driver(ros_context, executor, command=(0.5, 0.3))
    tf: list = []
    driver.node.create_subscription(TF2.TFMessage, '/tf', tf.append, RELIABLE_QOS)
    assert spin_until(executor, lambda: sim.finished and len(tf) >= 26, timeout_s=20.0)
    odom = {stamp_to_s(m.header.stamp): m for m in driver.odom}
    truth = {stamp_to_s(m.header.stamp): m for m in driver.truth}
    # one TFMessage per odometry stamp (a lockstep republish sends none: tf2 would warn)
    assert sorted(stamp_to_s(m.transforms[0].header.stamp) for m in tf) == sorted(odom)
    for msg in tf:
        base, gt = msg.transforms
        t = stamp_to_s(base.header.stamp)
        assert stamp_to_s(gt.header.stamp) == t
        assert (base.header.frame_id, base.child_frame_id) == ('odom', 'base_link')
        assert (gt.header.frame_id, gt.child_frame_id) == ('odom', 'base_link_truth')
        for transform, source in ((base, odom[t]), (gt, truth[t])):
            assert transform.transform.translation.x == source.pose.pose.position.x
            assert transform.transform.translation.y == source.pose.pose.position.y
            assert transform.transform.rotation == source.pose.pose.orientation
    # the drift keeps odom apart from the truth, and its covariance grows with the distance
    assert odom[0.5].pose.pose.position != truth[0.5].pose.pose.position
    assert odom[0.5].pose.covariance[0] > odom[0.1].pose.covariance[0] > 0.0


@pytest.mark.skipif(TF2 is not None, reason='tf2_msgs is installed')
def test_without_tf2_msgs_the_sim_runs_without_tf(ros_context, executor):
    sim = lockstep_sim(ros_context, executor, duration_s=0.2)
    Driver(ros_context, executor)
    assert sim.tf_pub is None
    assert spin_until(executor, lambda: sim.finished, timeout_s=20.0)


@pytest.mark.skipif(optional_import('ackermann_msgs.msg') is not None,
                    reason='ackermann_msgs is installed')
def test_ackermann_without_ackermann_msgs_is_refused(ros_context):
    with pytest.raises(ValueError, match='command_type.*ackermann_msgs'):
        SimNode(context=ros_context,
                parameter_overrides=[Parameter('command_type', value='ackermann')])


def test_unknown_parameters_are_reported(ros_context, tmp_path):
    params = tmp_path / 'sim.yaml'
    params.write_text('/**:\n  ros__parameters:\n    wild_key: 1\n'
                      'sim:\n  ros__parameters:\n    slip_amplitude: 0.3\n    slip_amplitud: 0.3\n'
                      '    nested:\n      key: 2\n'
                      '/other:\n  ros__parameters:\n    gamma: 0.5\n')
    sim = SimNode(context=ros_context, cli_args=[
        '--ros-args', '--params-file', str(params), '-p', 'sim:typo_p:=1',
        '-p', 'controller:not_mine:=2', '-p', 'use_sim_time:=false'],
        parameter_overrides=[Parameter('noise_sed', value=3)])
    try:
        assert sim.unknown_parameters == ['nested.key', 'noise_sed', 'slip_amplitud',
                                          'typo_p', 'wild_key']
        assert sim.get_parameter('slip_amplitude').value == 0.3  # known keys still apply
        assert not sim.has_parameter('slip_amplitud')
    finally:
        sim.destroy_node()


def test_every_parameter_is_described():
    for param in PARAMS:
        desc = param.descriptor()
        assert len(param.description) > 10, param.name
        if isinstance(param.default, bool):
            continue
        if isinstance(param.default, int | float):
            assert param.unit or param.name == 'noise_seed' or param.name.startswith('start_'), \
                param.name
            assert param.min_value is not None and param.max_value is not None, param.name
            assert desc.floating_point_range or desc.integer_range, param.name
        elif isinstance(param.default, str):
            # a free-form string is validated by the simulator (slip_profile: its segments)
            assert param.choices or param.read_only or param.name == 'slip_profile', param.name
            if param.choices:
                assert desc.additional_constraints.startswith('one of: '), param.name


class NamespacedDriver:
    """Answers each odometry of the robot in ``namespace`` with (v, δ̇), stamped with it."""

    def __init__(self, ros_context, executor, namespace, command=(0.5, 0.0)):
        from geometry_msgs.msg import TwistStamped
        import rclpy
        self.node = rclpy.create_node('driver', namespace=namespace, context=ros_context)
        executor.add_node(self.node)
        self.odom: list[Odometry] = []
        self.command = command
        self.pub = self.node.create_publisher(TwistStamped, 'cmd_vel', RELIABLE_QOS)
        self.node.create_subscription(Odometry, 'odom', self._on_odom, RELIABLE_QOS)

    def _on_odom(self, msg):
        from geometry_msgs.msg import TwistStamped
        self.odom.append(msg)
        cmd = TwistStamped()
        cmd.header.stamp = msg.header.stamp
        cmd.twist.linear.x, cmd.twist.angular.z = self.command
        self.pub.publish(cmd)


def fleet_sim(ros_context, executor, robot, **params):
    overrides = PERFECT + [Parameter(k, value=v) for k, v in {
        'slip_model': 'none', 'initial_x_m': 0.0, 'initial_y_m': 0.0,
        'initial_heading_rad': 0.0, 'initial_steer_rad': 0.0, 'lockstep': True,
        'frame_prefix': f'{robot}/', 'start_min_subscribers': 1, **params}.items()]
    node = SimNode(context=ros_context, namespace=robot, parameter_overrides=overrides)
    executor.add_node(node)
    return node


def test_two_robots_in_lockstep_share_one_clock(ros_context, executor):
    owner = fleet_sim(ros_context, executor, 'robot1', real_time_factor=0.0,
                      clock_followers=1, lockstep_timeout_s=5.0)
    one = NamespacedDriver(ros_context, executor, 'robot1')
    # the owner holds at t = 0 until its follower is up
    assert not spin_until(executor, lambda: one.odom, timeout_s=1.0)
    follower = fleet_sim(ros_context, executor, 'robot2', clock_mode='follow')
    two = NamespacedDriver(ros_context, executor, 'robot2', command=(0.25, 0.0))
    assert spin_until(executor, lambda: len(one.odom) > 50 and len(two.odom) > 50,
                      timeout_s=30.0)
    # one /clock publisher; every state of both robots on the one grid, none skipped
    assert one.node.count_publishers('/clock') == 1 and follower.clock_pub is None
    stamps = [[stamp_to_s(m.header.stamp) for m in d.odom[:51]] for d in (one, two)]
    assert stamps[0] == pytest.approx([0.02 * k for k in range(51)], abs=1e-9)
    assert stamps[1] == pytest.approx(stamps[0], abs=1e-9)
    # each robot answered on every step: 1 s at 0.5 and 0.25 m/s, exactly
    assert one.odom[50].pose.pose.position.x == pytest.approx(0.5, abs=1e-9)
    assert two.odom[50].pose.pose.position.x == pytest.approx(0.25, abs=1e-9)
    assert follower.clock_catch_ups == 0 and owner.lockstep_timeouts == 0
    assert {m.header.frame_id for m in two.odom} == {'robot2/odom'}
    assert two.odom[0].child_frame_id == 'robot2/base_link'
    status = follower._diagnostics()[0]
    assert status.name == 'robot2/sim: simulator' and status.values['clock_mode'] == 'follow'


def test_a_follower_steps_to_the_clock_it_hears(ros_context, executor):
    import rclpy
    from rosgraph_msgs.msg import Clock
    follower = fleet_sim(ros_context, executor, 'robot2', clock_mode='follow', lockstep=False,
                         start_min_subscribers=0, cmd_timeout_s=0.0)
    probe = rclpy.create_node('clock_source', context=ros_context)
    executor.add_node(probe)
    clock = probe.create_publisher(Clock, '/clock', RELIABLE_QOS)
    odom: list[Odometry] = []
    probe.create_subscription(Odometry, 'robot2/odom', odom.append, RELIABLE_QOS)
    assert spin_until(executor, lambda: probe.count_subscribers('/clock') >= 1
                      and probe.count_publishers('robot2/odom') >= 1, timeout_s=10.0)
    # joins at the clock's time (3.0 s), then one state per odometry period up to each clock
    for t_ns in (3_000_000_000, 3_020_000_000, 3_100_000_000):
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
        clock.publish(msg)
        assert spin_until(executor, lambda t=t_ns: odom and abs(
            stamp_to_s(odom[-1].header.stamp) - t * 1e-9) < 1e-6, timeout_s=10.0)
    assert [round(stamp_to_s(m.header.stamp), 6) for m in odom] == pytest.approx(
        [3.0, 3.02, 3.04, 3.06, 3.08, 3.1])
    assert follower.clock_pub is None and follower.clock_jumps == 0


def test_a_second_clock_owner_is_reported(ros_context, executor, capfd):
    # two simulators that both own /clock (the two robots): each says so, once
    sims = [fleet_sim(ros_context, executor, robot, diagnostics_period_s=0.05,
                      start_min_subscribers=0) for robot in ('robot1', 'robot2')]
    assert spin_until(executor, lambda: all(s._second_clock_warned for s in sims),
                      timeout_s=10.0)
    assert capfd.readouterr().err.count('another node publishes /clock too') == 2
