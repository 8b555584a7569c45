"""The `sim` node: the kinematic simulator on ROS, owner of sim time (`/clock`).

Subscribes `cmd_vel` (Twist: linear.x = speed [m/s], angular.z = steering rate [rad/s]).
Publishes, once per odometry period: `/clock`, `joint_states` (steering angle),
`ground_truth/odom` (exact), `odom` (with the configured noise) and `slip_state`.

Pacing: ``real_time_factor`` 1.0 follows the wall clock, 2.0 runs twice as fast, 0.0 as fast
as possible. ``lockstep`` makes a run deterministic whatever the CPU load: after publishing the
state at t_k the simulator waits for a command, then integrates to t_k+1; without a command
within ``lockstep_timeout_s`` of wall time it publishes the state at t_k again (same stamp).
"""

from __future__ import annotations

import math
import time
from typing import Any

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
import numpy as np
from numpy.typing import NDArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from adp_tracker import interfaces as itf
from adp_tracker.msgconv import s_to_sec_nanosec, yaw_to_quaternion
from adp_tracker.rosutil import (
    RELIABLE_QOS,
    Param,
    declare_params,
    labelled_array,
    on_set_validator,
    spin_node,
)
from sim_node.model import (
    SIM_PARAMETER_DEFAULTS,
    SLIP_MODELS,
    DivergedError,
    Simulator,
    sim_config_from_params,
)

__all__ = ['SimNode', 'main', 'PARAMS']

INF = math.inf
D = SIM_PARAMETER_DEFAULTS
PARAMS = (
    Param('wheelbase_m', D['wheelbase_m'], 'distance between the axles L', 0.05, 20.0,
          unit='m'),
    Param('physics_dt_s', D['physics_dt_s'], 'RK4 integration step', 1e-5, 0.1, unit='s'),
    Param('odom_rate_hz', 50.0, 'rate of odometry, /clock and the control period in lockstep',
          1.0, 1000.0, unit='Hz'),
    Param('real_time_factor', 1.0, 'sim seconds per wall second; 0 = as fast as possible',
          0.0, 1000.0),
    Param('lockstep', False, 'advance one odometry period only after a command arrived'),
    Param('lockstep_timeout_s', 1.0, 'wall time to wait for a command before republishing',
          0.01, 60.0, unit='s'),
    Param('cmd_timeout_s', 0.5, 'sim time without commands after which the robot stops',
          0.0, 60.0, unit='s'),
    Param('duration_s', 0.0, 'sim time at which the simulation holds (0 = run forever)',
          0.0, INF, unit='s'),
    Param('initial_x_m', D['initial_x_m'], 'initial x', unit='m'),
    Param('initial_y_m', D['initial_y_m'], 'initial y', unit='m'),
    Param('initial_heading_rad', D['initial_heading_rad'], 'initial heading', unit='rad'),
    Param('initial_steer_rad', D['initial_steer_rad'], 'initial steering angle', unit='rad'),
    Param('steer_max_rad', D['steer_max_rad'], 'steering angle limit |δ| (.inf = none)',
          0.0, INF, unit='rad'),
    Param('steer_rate_max_rad_s', D['steer_rate_max_rad_s'],
          'steering rate limit |δ̇| (.inf = none)', 0.0, INF, unit='rad/s'),
    Param('speed_min_m_s', D['speed_min_m_s'], 'lowest speed (-.inf = none)', -INF, INF,
          unit='m/s'),
    Param('speed_max_m_s', D['speed_max_m_s'], 'highest speed (.inf = none)', -INF, INF,
          unit='m/s'),
    Param('slip_model', D['slip_model'], 'wheel slip model', choices=SLIP_MODELS),
    Param('slip_amplitude', D['slip_amplitude'], 'paper: D amplitude [m/s]; lateral: slip '
          'velocity, positive = to the right of the heading [m/s]; sideslip: rear slip angle, '
          'positive = lateral velocity to the left [rad]'),
    Param('slip_start_s', D['slip_start_s'], 'slip switches on at this sim time (T1)',
          0.0, INF, unit='s'),
    Param('slip_stop_s', D['slip_stop_s'], 'slip switches off at this sim time (T2, .inf = '
          'never)', 0.0, INF, unit='s'),
    Param('slip_ratio', D['slip_ratio'], 'sideslip: longitudinal slip ratio s, '
          'v_eff = (1-s)v', 0.0, 0.99),
    Param('paper_steer_rate_rad_s', D['paper_steer_rate_rad_s'],
          'paper: the D term on δ̇ (0 = off)', unit='rad/s'),
    Param('noise_position_m', D['noise_position_m'], 'odometry position noise σ', 0.0, 10.0,
          unit='m'),
    Param('noise_heading_rad', D['noise_heading_rad'], 'odometry heading noise σ', 0.0, 1.0,
          unit='rad'),
    Param('noise_seed', D['noise_seed'], 'seed of the odometry noise', 0, 2**31 - 1),
    Param('divergence_limit_m', D['divergence_limit_m'], 'a state farther than this from '
          'the origin counts as diverged: the run holds there', 1.0, INF, unit='m'),
    Param('publish_clock', True, 'publish /clock (the simulator owns sim time)'),
    Param('autostart', True, 'start at once (false: hold at t = 0 until start() is called)'),
    Param('odom_frame', itf.ODOM_FRAME, 'odometry frame id', read_only=True),
    Param('base_frame', itf.BASE_FRAME, 'robot base frame id', read_only=True),
)
_RESTART_PARAMS = ('physics_dt_s', 'odom_rate_hz', 'real_time_factor', 'lockstep',
                   'noise_seed')


class SimNode(Node):
    """Kinematic Ackermann simulator publishing odometry and sim time."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('sim', **kwargs)
        if self.get_parameter('use_sim_time').value:
            raise ValueError('use_sim_time: the simulator owns /clock; run it with '
                             'use_sim_time:=false')
        self._values = declare_params(self, PARAMS)
        self.sim = Simulator(sim_config_from_params(self._values))
        self.add_on_set_parameters_callback(
            on_set_validator(self, PARAMS, self._validate))
        self._period_s = 1.0 / self._values['odom_rate_hz']
        steps = self._period_s / self._values['physics_dt_s']
        if steps < 1.0 - 1e-9 or abs(steps - round(steps)) > 1e-6:
            raise ValueError(f'physics_dt_s: {self._values["physics_dt_s"]} s must divide the '
                             f'odometry period 1/odom_rate_hz = {self._period_s:.6g} s')
        self._command = (0.0, 0.0)
        self._last_cmd_sim_s = 0.0
        self._waiting_for_command = False
        self._published_once = False
        self._started = self._values['autostart']
        self._measurement: tuple[float, NDArray[np.float64]] | None = None  # (t, odometry)
        self.finished = False
        #: non-finite commands ignored so far
        self.ignored_commands = 0
        #: sim time at which the state diverged (None while it has not)
        self.diverged_at_s: float | None = None
        #: distinct states published so far (a lockstep republish does not count)
        self.published_steps = 0
        self._measurement_t = math.nan
        self._last_publish_wall = time.monotonic()
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)

        self.clock_pub = self.create_publisher(ClockMsg, itf.TOPIC_CLOCK, RELIABLE_QOS)
        self.joint_pub = self.create_publisher(JointState, itf.TOPIC_JOINT_STATES, RELIABLE_QOS)
        self.truth_pub = self.create_publisher(Odometry, itf.TOPIC_GROUND_TRUTH, RELIABLE_QOS)
        self.odom_pub = self.create_publisher(Odometry, itf.TOPIC_ODOM, RELIABLE_QOS)
        self.slip_pub = self.create_publisher(type(labelled_array((), ())),
                                              itf.TOPIC_SLIP_STATE, RELIABLE_QOS)
        self.create_subscription(Twist, itf.TOPIC_CMD_VEL, self._on_cmd, RELIABLE_QOS)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(Trigger, '~/start', self._on_start)
        self.create_service(SetBool, '~/set_slip', self._on_set_slip)
        self.add_post_set_parameters_callback(self._after_set)

        rtf = self._values['real_time_factor']
        self._lockstep = self._values['lockstep']
        if rtf > 0.0:
            self._timer = self.create_timer(self._period_s / rtf, self._on_tick,
                                            clock=self._steady)
        elif self._lockstep:
            # as fast as possible: commands drive the steps; this timer only kicks off the
            # run and republishes after a lockstep timeout
            self._timer = self.create_timer(0.01, self._on_watchdog, clock=self._steady)
        else:
            self._timer = self.create_timer(0.0, self._on_tick, clock=self._steady)
        self.get_logger().info(
            f'sim: {self._values["odom_rate_hz"]:.0f} Hz odometry, RK4 at '
            f'{1e3 * self._values["physics_dt_s"]:g} ms, real_time_factor {rtf:g}, '
            f'lockstep {self._lockstep}, slip {self.sim.config.slip.model}')

    # -- parameters -------------------------------------------------------------------------
    def _validate(self, values: dict[str, Any]) -> None:
        for name in _RESTART_PARAMS:
            if values[name] != self._values[name]:
                raise ValueError(f'{name}: cannot change while running (restart the node)')
        sim_config_from_params(values)

    def _after_set(self, changes: list) -> None:
        for change in changes:
            if change.name in self._values:
                self._values[change.name] = change.value
        self.sim.set_config(sim_config_from_params(self._values))

    # -- callbacks --------------------------------------------------------------------------
    def _on_cmd(self, msg: Twist) -> None:
        v, rate = msg.linear.x, msg.angular.z
        if not (math.isfinite(v) and math.isfinite(rate)):
            self.ignored_commands += 1
            self.get_logger().warning(
                f'ignoring non-finite cmd_vel (v={v}, steering rate={rate})',
                throttle_duration_sec=1.0)
            return
        self._command = (v, rate)
        self._last_cmd_sim_s = self.sim.t_s
        if self._lockstep and self._waiting_for_command:
            self._waiting_for_command = False
            if self._values['real_time_factor'] == 0.0:
                self._step_and_publish()

    def start(self) -> None:
        """Start a simulator created with autostart false (the demo does once all are up)."""
        self._started = True

    def _on_tick(self) -> None:
        if not self._started:
            return
        if not self._published_once:
            self._publish()
            return
        if self._lockstep and self._waiting_for_command:
            self._check_lockstep_timeout()
            return
        self._step_and_publish()

    def _on_watchdog(self) -> None:
        if not self._started:
            return
        if not self._published_once:
            if self.odom_pub.get_subscription_count() and self.count_publishers(
                    itf.TOPIC_CMD_VEL):
                self._publish()
            return
        if self._waiting_for_command:
            self._check_lockstep_timeout()

    def _check_lockstep_timeout(self) -> None:
        if time.monotonic() - self._last_publish_wall > self._values['lockstep_timeout_s']:
            self.get_logger().warning(
                f'lockstep: no cmd_vel for t = {self.sim.t_s:.3f} s within '
                f'{self._values["lockstep_timeout_s"]} s; publishing the state again',
                throttle_duration_sec=5.0)
            self._publish()

    def _step_and_publish(self) -> None:
        if self.finished:
            return
        duration = self._values['duration_s']
        if duration > 0.0 and self.sim.t_s >= duration - 0.5 * self._period_s:
            self._finish(f'duration_s {duration} reached: holding')
            return
        v, rate = self._command
        timeout = self._values['cmd_timeout_s']
        if not self._lockstep and timeout > 0.0 and self.sim.t_s - self._last_cmd_sim_s > timeout:
            if v != 0.0 or rate != 0.0:
                self.get_logger().warning(
                    f'no cmd_vel for {timeout} s of sim time: stopping the robot',
                    throttle_duration_sec=5.0)
            v, rate = 0.0, 0.0
            self._command = (0.0, 0.0)
        try:
            self.sim.advance(v, rate, self._period_s)
        except DivergedError as exc:
            self.diverged_at_s = self.sim.t_s
            self._finish(f'{exc}: holding the last finite state', error=True)
            return
        self._publish()

    def _finish(self, why: str, error: bool = False) -> None:
        """Hold from now on; a free-running timer stops (it would spin a core for nothing)."""
        if self.finished:
            return
        self.finished = True
        (self.get_logger().error if error else self.get_logger().info)(why)
        if not self._lockstep and self._values['real_time_factor'] == 0.0:
            self._timer.cancel()

    def _on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        already = self._started
        self.start()
        response.success = True
        response.message = 'already running' if already else 'started'
        return response

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.sim.reset()
        self._command = (0.0, 0.0)
        self._measurement = None
        response.success = True
        response.message = f'state reset to {list(self.sim.config.initial_state)}'
        self.get_logger().info(response.message)
        return response

    def _on_set_slip(self, request: SetBool.Request,
                     response: SetBool.Response) -> SetBool.Response:
        """Start (data=True: from now, no end) or stop (data=False: now) the slip."""
        now = self.sim.t_s
        if request.data:
            model = self._values['slip_model']
            changes = [Parameter('slip_model', value='lateral' if model == 'none' else model),
                       Parameter('slip_start_s', value=now), Parameter('slip_stop_s', value=INF)]
        else:
            changes = [Parameter('slip_start_s', value=min(self._values['slip_start_s'], now)),
                       Parameter('slip_stop_s', value=now)]
        result = self.set_parameters_atomically(changes)
        response.success = result.successful
        response.message = (f'slip {self._values["slip_model"]} '
                            f'{"on" if request.data else "off"} at t = {now:.3f} s'
                            if result.successful else result.reason)
        self.get_logger().info(response.message)
        return response

    # -- publishing -------------------------------------------------------------------------
    def _stamp(self) -> Time:
        sec, nanosec = s_to_sec_nanosec(self.sim.t_s)
        return Time(sec=sec, nanosec=nanosec)

    def _publish(self) -> None:
        stamp = self._stamp()
        if self._values['publish_clock']:
            self.clock_pub.publish(ClockMsg(clock=stamp))
        q = self.sim.state
        rates = self.sim.rates()
        joint = JointState()
        joint.header.stamp = stamp
        joint.name = [itf.STEERING_JOINT]
        joint.position = [float(q[3])]
        joint.velocity = [float(rates[3])]
        self.joint_pub.publish(joint)
        self.truth_pub.publish(self._odometry(stamp, q, rates, 0.0, 0.0))
        cfg = self.sim.config
        if self._measurement is None or self._measurement[0] != self.sim.t_s:
            # one noise draw per state: a lockstep republish sends the same measurement
            self._measurement = (self.sim.t_s, self.sim.measure())
        self.odom_pub.publish(self._odometry(stamp, self._measurement[1], rates,
                                             cfg.noise_position_m, cfg.noise_heading_rad))
        active, *slip = self.sim.slip_now()
        self.slip_pub.publish(labelled_array(itf.SLIP_STATE_LABELS, (float(active), *slip)))
        if not self._published_once or self._measurement_t != self.sim.t_s:
            self.published_steps += 1
            self._measurement_t = self.sim.t_s
        self._published_once = True
        self._last_publish_wall = time.monotonic()
        self._waiting_for_command = self._lockstep

    def _odometry(self, stamp: Time, q: NDArray[np.float64],
                  rates: tuple[float, float, float, float],
                  sigma_pos: float, sigma_yaw: float) -> Odometry:
        msg = Odometry()
        msg.header.stamp = stamp
        msg.header.frame_id = self._values['odom_frame']
        msg.child_frame_id = self._values['base_frame']
        msg.pose.pose.position.x = float(q[0])
        msg.pose.pose.position.y = float(q[1])
        qx, qy, qz, qw = yaw_to_quaternion(float(q[2]))
        msg.pose.pose.orientation.x, msg.pose.pose.orientation.y = qx, qy
        msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = qz, qw
        var_pos, var_yaw = max(sigma_pos**2, 1e-12), max(sigma_yaw**2, 1e-12)
        cov = [0.0] * 36
        cov[0], cov[7], cov[14], cov[21], cov[28], cov[35] = var_pos, var_pos, 1e6, 1e6, 1e6, \
            var_yaw
        msg.pose.covariance = cov
        # twist in the body frame (child_frame_id): forward, lateral (slip) and yaw rate
        c, s = math.cos(q[2]), math.sin(q[2])
        msg.twist.twist.linear.x = c * rates[0] + s * rates[1]
        msg.twist.twist.linear.y = -s * rates[0] + c * rates[1]
        msg.twist.twist.angular.z = rates[2]
        return msg


def main(args: list[str] | None = None) -> None:
    """`ros2 run adp_tracker sim`."""
    spin_node(SimNode, args)


if __name__ == '__main__':
    main()
