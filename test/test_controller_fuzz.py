"""Fuzz the controller node in process: random odometry, steering, paths and parameters.

A seeded generator (reproducible; no extra dependency) drives the node over ROS topics for
more than 10 000 control steps per run, with NaN, ±inf, huge, backward and jumping values, and
parameter changes (valid and not). Every command it publishes must be finite and within the
limits in force (speed range, steering rate, and in the timer run the acceleration limit over
one control period); no callback may raise; at the end the node still tracks a good input.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import random

from conftest import path_msg, spin_until
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry, Path
import pytest
import rclpy
from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from adp_tracker.nodes.controller import ControllerNode
from adp_tracker.path import VineyardConfig, vineyard_path
from adp_tracker.ros.msgconv import s_to_sec_nanosec
from adp_tracker.ros.qos import LATCHED_QOS, RELIABLE_QOS

#: control steps (odometry + steering, and a clock tick in the timer run) per run
N_STEPS = int(__import__('os').environ.get('FUZZ_STEPS', 10_000))
RATE_HZ = 50.0
PERIOD_S = 1.0 / RATE_HZ
SPECIAL = (math.nan, math.inf, -math.inf, 1e308, -1e308, 1e300, -0.0, 5e-324, 1e-300)
#: what the robot declares in these runs (wide, so that many limit changes are accepted)
ROBOT = {'robot.speed_min_m_s': -2.0, 'robot.speed_max_m_s': 2.0, 'robot.steer_max_rad': 1.2,
         'robot.steer_rate_max_rad_s': 3.0, 'robot.accel_max_m_s2': 100.0}
LIMIT_NAMES = ('model.limits.speed_min_m_s', 'model.limits.speed_max_m_s',
               'model.limits.steer_rate_max_rad_s', 'model.limits.accel_max_m_s2')


def weird(rng: random.Random, value: float, p: float = 0.03) -> float:
    return rng.choice(SPECIAL) if rng.random() < p else value


def stamp(msg, t: float) -> None:
    """Stamp ``msg`` (a Time holds integers: NaN becomes the largest stamp)."""
    t = min(max(t, -2.0e9), 2.0e9) if not math.isnan(t) else 2.0e9
    msg.header.stamp.sec, msg.header.stamp.nanosec = s_to_sec_nanosec(t)


def parameter_change(rng: random.Random, t: float) -> Parameter:
    """A random parameter change, often refused."""
    choices = [
        ('model.limits.speed_min_m_s', lambda: rng.uniform(-2.5, 0.5)),
        ('model.limits.speed_max_m_s', lambda: rng.uniform(-0.5, 2.5)),
        ('speed_max_m_s', lambda: rng.uniform(-0.5, 2.5)),  # an old flat name: undeclared
        ('model.limits.steer_max_rad', lambda: rng.uniform(0.0, 1.6)),
        ('model.limits.steer_rate_max_rad_s', lambda: rng.uniform(-0.5, 4.0)),
        ('steer_rate_max_rad_s', lambda: rng.uniform(-0.5, 4.0)),
        ('model.limits.accel_max_m_s2', lambda: rng.choice((rng.uniform(0.05, 5.0),
                                                         rng.uniform(5.0, 120.0), -1.0))),
        ('odometry_jump.tolerance_m', lambda: rng.uniform(-1.0, 5.0)),
        ('odometry_jump.speed_factor', lambda: rng.uniform(0.0, 5.0)),
        ('controller', lambda: rng.choice(('robust_adp', 'paper_adp', 'frozen_adp',
                                           'pure_pursuit', 'stanley', 'bogus'))),
        ('critic.xi', lambda: rng.choice((1e308, 50.0, 0.0, -1.0))),
        ('critic.eta', lambda: rng.choice((1e308, 100.0, 0.0))),
        ('model.wheelbase_m', lambda: rng.uniform(-1.0, 5.0)),
        ('reference_speed_m_s', lambda: rng.uniform(-1.0, 20.0)),
        ('frame_id', lambda: rng.choice(('odom', '', 'map'))),
        ('control_trigger', lambda: 'odometry'),
        ('unbounded_commands', lambda: True),
        ('robot.speed_max_m_s', lambda: 100.0),
    ]
    name, value = rng.choice(choices)
    raw = value()
    if isinstance(raw, float):
        raw = weird(rng, raw, 0.1)
    return Parameter(name, value=raw)


def random_path(rng: random.Random, t: float) -> Path:
    """A reference path: a real one, or something more or less broken."""
    kind = rng.random()
    if kind < 0.4:
        arrays = vineyard_path(VineyardConfig(n_rows=rng.choice((1, 2)),
                                              t_start_s=t - rng.uniform(0, 5))).to_arrays(0.1)
        msg = path_msg(arrays)
    else:
        msg = Path()
        n = rng.choice((0, 1, 2, 3, 10, 40))
        x = y = 0.0
        for i in range(n):
            pose = PoseStamped()
            x += weird(rng, rng.uniform(-1.0, 1.0), 0.05)
            y += weird(rng, rng.uniform(0.0, 1.0), 0.05)
            pose.pose.position.x, pose.pose.position.y = x, y
            pose.pose.orientation.w = weird(rng, 1.0, 0.05)
            if kind < 0.7:
                stamp(pose, t + weird(rng, i * rng.uniform(-0.5, 2.0), 0.05))
            pose.header.frame_id = 'odom'
            msg.poses.append(pose)
    msg.header.frame_id = rng.choice(('odom', 'odom', 'map', ''))
    return msg


class Probe:
    """Only what the fuzz needs (each callback costs a spin): commands in, inputs out."""

    def __init__(self, ros_context, executor):
        self.node = node = rclpy.create_node('fuzz_probe', context=ros_context)
        executor.add_node(node)
        self.cmd: list = []
        node.create_subscription(TwistStamped, 'cmd_vel', lambda m: self.cmd.append(m.twist),
                                 RELIABLE_QOS)
        self.path_pub = node.create_publisher(Path, 'reference_path', LATCHED_QOS)
        self.odom_pub = node.create_publisher(Odometry, 'odom', RELIABLE_QOS)
        self.joint_pub = node.create_publisher(JointState, 'joint_states', RELIABLE_QOS)
        self.clock_pub = node.create_publisher(Clock, '/clock', 10)


@dataclass
class Run:
    """The fuzzed node, its limits as set so far, and the commands checked."""

    controller: ControllerNode
    probe: Probe
    timer: bool
    limits: dict[str, float] = field(default_factory=lambda: {
        'model.limits.speed_min_m_s': 0.0, 'model.limits.speed_max_m_s': 1.0,
        'model.limits.steer_rate_max_rad_s': 1.0, 'model.limits.accel_max_m_s2': 50.0})
    checked: int = 0
    counts: dict[str, int] = field(default_factory=dict)

    def count(self, what: str) -> None:
        self.counts[what] = self.counts.get(what, 0) + 1

    def check_new_commands(self) -> None:
        lim = self.limits
        for cmd in self.probe.cmd[self.checked:]:
            v, rate = cmd.linear.x, cmd.angular.z
            assert math.isfinite(v) and math.isfinite(rate), (v, rate)
            held = (v, rate, self.checked, lim, self.controller.governor.limits)
            assert lim['model.limits.speed_min_m_s'] <= v <= lim['model.limits.speed_max_m_s'], \
                held
            assert abs(rate) <= lim['model.limits.steer_rate_max_rad_s'], held
            if self.timer:  # one command per control period of 1/RATE_HZ
                prev = self.probe.cmd[self.checked - 1].linear.x if self.checked else 0.0
                step = lim['model.limits.accel_max_m_s2'] * PERIOD_S * (1 + 1e-9)
                assert min(prev, 0.0) - step <= v <= max(prev, 0.0) + step, (prev, v)
            self.checked += 1

    def send(self, executor, joint: JointState, odom: Odometry, clock_t: float) -> None:
        """Steering, odometry (and the clock tick in the timer run); until all is handled."""
        node, probe = self.controller, self.probe
        before, published = dict(node.received), node.commands_published
        probe.joint_pub.publish(joint)
        probe.odom_pub.publish(odom)
        if self.timer:
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = s_to_sec_nanosec(clock_t)
            probe.clock_pub.publish(clock)
        # liveness waits: generous, so a loaded machine (two suites in CI) does not fail them
        assert spin_until(executor, lambda: node.received['odom'] > before['odom']
                          and node.received['joint_states'] > before['joint_states']
                          and (not self.timer or node.commands_published > published),
                          timeout_s=30.0)
        self.drain(executor)

    def drain(self, executor) -> None:
        """Receive every command published so far and check it against the limits in force.

        Called before a limit changes too: a command still on its way was governed by the old
        limits. Waits for the count published now (a later one is checked next time).
        """
        target = self.controller.commands_published
        assert spin_until(executor, lambda: len(self.probe.cmd) >= target, timeout_s=30.0)
        self.check_new_commands()

    def set_parameter(self, param: Parameter, executor) -> None:
        self.drain(executor)
        try:
            ok = self.controller.set_parameters([param])[0].successful
        except ParameterException:  # rclpy refuses a wrong type or an undeclared name
            ok = False
        self.count('parameter accepted' if ok else 'parameter refused')
        if ok and param.name in self.limits:
            self.limits[param.name] = float(param.value)


@pytest.mark.parametrize('trigger, seed', [('timer', 1), ('odometry', 2)])
def test_fuzzed_inputs_never_give_a_bad_command(ros_context, executor, trigger, seed):
    rng = random.Random(seed)
    probe = Probe(ros_context, executor)
    probe.path_pub.publish(path_msg(vineyard_path(VineyardConfig(n_rows=1)).to_arrays(0.05)))
    timer = trigger == 'timer'
    controller = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('control_trigger', value=trigger), Parameter('use_sim_time', value=timer),
        Parameter('control_rate_hz', value=RATE_HZ),
        Parameter('odom_timeout_wall_s', value=60.0),  # the wall clock is not fuzzed here
        *(Parameter(k, value=v) for k, v in ROBOT.items())])
    executor.add_node(controller)
    run = Run(controller, probe, timer)
    assert spin_until(executor, lambda: controller.path is not None
                      and probe.odom_pub.get_subscription_count() > 0
                      and probe.joint_pub.get_subscription_count() > 0
                      and (not timer or probe.clock_pub.get_subscription_count() > 0), 10.0)
    clock_t, odom_t = 1.0, 1.0
    x, y, theta, steer = 0.0, 0.0, math.pi / 2, 0.0
    steps = 0
    while steps < N_STEPS:
        event = rng.random()
        if event < 0.03:
            probe.path_pub.publish(random_path(rng, odom_t))
            # every message counts in path_counts (identical ones once in received)
            n = controller.path_counts['received']
            assert spin_until(executor, lambda n=n: controller.path_counts['received'] > n)
            run.count('path')
            continue
        if event < 0.08:
            run.set_parameter(parameter_change(rng, odom_t), executor)
            continue
        steps += 1
        # the robot follows its last command (roughly), the odometry says so, mostly
        v, rate = (probe.cmd[-1].linear.x, probe.cmd[-1].angular.z) if probe.cmd else (0, 0)
        theta += PERIOD_S * v * math.tan(steer) / 0.8
        x, y = x + PERIOD_S * v * math.cos(theta), y + PERIOD_S * v * math.sin(theta)
        steer = min(max(steer + PERIOD_S * rate, -0.6), 0.6)
        clock_t += PERIOD_S
        odom_t = clock_t
        kind = rng.random()
        if kind < 0.02:
            odom_t -= rng.choice((0.01, 0.5, 3.0, 100.0))  # back in time
        elif kind < 0.03:
            odom_t += rng.choice((0.5, 1e6))               # ahead
        odom = Odometry()
        stamp(odom, odom_t)
        odom.header.frame_id = rng.choice(('odom',) * 20 + ('map',))
        jump = 50.0 if rng.random() < 0.02 else 0.0
        odom.pose.pose.position.x = weird(rng, x + jump + rng.gauss(0.0, 0.01))
        odom.pose.pose.position.y = weird(rng, y + rng.gauss(0.0, 0.01))
        q = odom.pose.pose.orientation
        q.z, q.w = weird(rng, math.sin(0.5 * theta)), weird(rng, math.cos(0.5 * theta))
        joint = JointState(name=rng.choice((['steering_joint'],) * 30 + (['other'], [])))
        joint.position = [weird(rng, steer)] if joint.name else []
        joint.header.stamp = odom.header.stamp
        run.send(executor, joint, odom, clock_t)
    # still alive and tracking: a good path, limits and odometry give a moving command
    for name, value in (('controller', 'robust_adp'), ('model.limits.speed_min_m_s', 0.0),
                        ('model.limits.speed_max_m_s', 1.0), ('model.limits.accel_max_m_s2', 50.0),
                        ('frame_id', 'odom')):
        run.set_parameter(Parameter(name, value=value), executor)
    probe.path_pub.publish(path_msg(vineyard_path(VineyardConfig(
        n_rows=1, t_start_s=odom_t)).to_arrays(0.05)))
    assert spin_until(executor, lambda: controller.path is not None
                      and controller.path.t_start_s == pytest.approx(odom_t)
                      and controller.path_worker.idle, 10.0)
    start_t = odom_t
    for k in range(60):
        # the first one 2 s back: a restart, accepted wherever the fuzz left the robot
        clock_t = odom_t = odom_t + PERIOD_S
        odom = Odometry()
        stamp(odom, start_t - 2.0 if k == 0 else odom_t)
        odom.header.frame_id = 'odom'
        odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = math.sin(math.pi / 4), \
            math.cos(math.pi / 4)
        joint = JointState(name=['steering_joint'], position=[0.0])
        joint.header.stamp = odom.header.stamp
        run.send(executor, joint, odom, clock_t)
    assert probe.cmd[-1].linear.x > 0.1
    print(f'{trigger}: {steps} steps, {run.checked} commands checked, {run.counts}, '
          f'governor {controller.governor.counts}, rejected odometry '
          f'{controller.gate.n_rejected}, wrong frames {controller.frames.counts}')
