"""The `sim` node: the kinematic simulator on ROS, owner of sim time (`/clock`).

Subscribes the command of ``command_type`` (adp_tracker.ros.commands: `twist` — Twist on
`cmd_vel`, linear.x = speed [m/s], angular.z = steering RATE [rad/s], non-standard;
`twist_stamped` — TwistStamped on `cmd_vel`; `ackermann` — AckermannDriveStamped on
`ackermann_cmd`). Publishes, once per odometry period: `/clock`, `joint_states` (steering
angle), `/tf` (odom → base_link from the odometry, odom → base_link_truth from the ground
truth, both stamped like the odometry), `ground_truth/odom` (exact), `odom` (with the
configured odometry error) and `slip_state`; and `/diagnostics` about once a second.

Pacing: ``real_time_factor`` 1.0 follows the wall clock, 2.0 runs twice as fast, 0.0 as fast
as possible. ``lockstep`` makes a run deterministic whatever the CPU load: after publishing the
state at t_k the simulator waits for a command, then integrates to t_k+1; without a command
within ``lockstep_timeout_s`` of wall time it publishes the state at t_k again (same stamp).
A stamped command (twist_stamped, ackermann) in lockstep counts only if its stamp is t_k: one
answering an older state is ignored (``stale_commands``).

A fleet (sim_node.clock_follow): ``clock_mode`` follow steps this robot to another simulator's
`/clock` (one sim time for every robot; lockstep across robots with the owner's
``clock_followers``). ``frame_prefix`` puts every frame name behind a prefix (robot1/odom →
robot1/base_link on the shared /tf); the topics are relative, so a namespace moves them. The
messages and diagnostics: sim_node.sim_output.

The ground truth's frame: the simulator's world frame coincides with `odom` at the start (the
odometry error starts at zero), so odom → base_link_truth shows in RViz/Foxglove where the
robot really is next to where its odometry thinks it is (base_link).
"""

from __future__ import annotations

import math
import time
from typing import Any

from nav_msgs.msg import Odometry
import numpy as np
from numpy.typing import NDArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from adp_tracker.core import interfaces as itf
from adp_tracker.ros.commands import COMMAND_TOPICS, DriveCommand, command_class
from adp_tracker.ros.diagnostics import DiagnosticsPublisher
from adp_tracker.ros.messages import labelled_array
from adp_tracker.ros.optional import OptionalModuleError, optional_import
from adp_tracker.ros.param_overrides import warn_unknown_parameters
from adp_tracker.ros.params import declare_params, on_set_validator
from adp_tracker.ros.qos import RELIABLE_QOS
from adp_tracker.ros.rate_gate import RateGate
from adp_tracker.ros.raw_messages import command_from_data
from adp_tracker.ros.spin import spin_node
from sim_node.clock_follow import ClockFleet
from sim_node.model import (
    DivergedError,
    Simulator,
    physics_step_problem,
    sim_config_from_params,
)
from sim_node.params import PARAMS
from sim_node.sim_output import SimOutput

__all__ = ['SimNode', 'main', 'PARAMS']

INF = math.inf
_RESTART_PARAMS = ('physics_dt_s', 'odom_rate_hz', 'real_time_factor', 'lockstep',
                   'noise_seed')
#: tf2_ros' broadcaster QoS for /tf
TF_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)
_STOP = DriveCommand(0.0)


class SimNode(ClockFleet, SimOutput, Node):
    """Kinematic Ackermann simulator publishing odometry, /tf, sim time and diagnostics."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('sim', **kwargs)
        if self.get_parameter('use_sim_time').value:
            raise ValueError('use_sim_time: the simulator owns /clock (or follows one with '
                             'clock_mode follow, on its own); run it with use_sim_time:=false')
        #: params-file / override keys the node does not declare (warned about, ignored)
        self.unknown_parameters = warn_unknown_parameters(self, (p.name for p in PARAMS), kwargs)
        self._values = declare_params(self, PARAMS)
        self.sim = Simulator(sim_config_from_params(self._values))
        self.add_on_set_parameters_callback(
            on_set_validator(self, PARAMS, self._validate))
        self._period_s = 1.0 / self._values['odom_rate_hz']
        if problem := physics_step_problem(self._values['physics_dt_s'], self._period_s,
                                           'the odometry period 1/odom_rate_hz'):
            raise ValueError(problem)
        self.command_type: str = self._values['command_type']
        #: the topic commands are read from
        self.cmd_topic = COMMAND_TOPICS[self.command_type]
        try:
            cmd_class = command_class(self.command_type)
        except OptionalModuleError as exc:  # ackermann without ackermann_msgs
            raise ValueError(f'command_type: {exc}') from exc
        self._command = _STOP
        self._last_cmd_sim_s = 0.0
        self._waiting_for_command = False
        self._published_once = False
        self._started = self._values['autostart']
        self._matched = False
        self._measurement: tuple[float, NDArray[np.float64]] | None = None  # (t, odometry)
        self._state_stamp_ns = -1  # stamp of the last published state
        self.finished = False
        #: non-finite commands ignored so far
        self.ignored_commands = 0
        #: stamped commands ignored in lockstep because they answer another state
        self.stale_commands = 0
        #: commands received (all, including ignored ones)
        self.commands_received = 0
        #: timer ticks spent waiting for a lockstep command, and republishes after a timeout
        self.lockstep_waits = 0
        self.lockstep_timeouts = 0
        #: sim time at which the state diverged (None while it has not)
        self.diverged_at_s: float | None = None
        #: distinct states published so far (a lockstep republish does not count)
        self.published_steps = 0
        self._measurement_t = math.nan
        self._last_publish_wall = time.monotonic()
        # wall time, sim time, lockstep timeouts and running at the last diagnostics
        self._window: tuple[float, float, int, bool] = (time.monotonic(), 0.0, 0, False)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)

        #: /clock (None when following another simulator's: exactly one publisher then)
        self.clock_pub = (self.create_publisher(ClockMsg, itf.TOPIC_CLOCK, RELIABLE_QOS)
                          if self._values['clock_mode'] == 'publish' else None)
        self.joint_pub = self.create_publisher(JointState, itf.TOPIC_JOINT_STATES, RELIABLE_QOS)
        self.truth_pub = self.create_publisher(Odometry, itf.TOPIC_GROUND_TRUTH, RELIABLE_QOS)
        self.odom_pub = self.create_publisher(Odometry, itf.TOPIC_ODOM, RELIABLE_QOS)
        self.slip_pub = self.create_publisher(type(labelled_array((), ())),
                                              itf.TOPIC_SLIP_STATE, RELIABLE_QOS)
        self.tf_pub = self._tf_publisher()
        #: slip_state's decimation (monitor_rate_hz) and the (active, segment) last published
        self._slip_gate, self._slip_key = RateGate(self._values['monitor_rate_hz']), None
        #: the messages filled in again each state (ground truth: True, odometry: False)
        self._odom_msgs = {True: Odometry(), False: Odometry()}
        #: per message as _odom_msgs: (pose variances, their 6×6 covariance, read-only)
        self._pose_covariance = {}
        self._joint_msg = JointState()
        # serialized: a TwistStamped read in place (adp_tracker.ros.raw_messages)
        self._cmd_class = cmd_class
        self.create_subscription(cmd_class, self.cmd_topic, self._on_cmd, RELIABLE_QOS,
                                 raw=True)
        self._lockstep = self._values['lockstep']
        self._setup_clock()
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(Trigger, '~/start', self._on_start)
        self.create_service(SetBool, '~/set_slip', self._on_set_slip)
        self.add_post_set_parameters_callback(self._after_set)
        self.diagnostics = DiagnosticsPublisher(
            self, self._diagnostics, self._values['diagnostics_period_s'], stamp=self._stamp)

        rtf = self._values['real_time_factor']
        self._timer = None
        if self.follows_clock:
            pass  # the owner's /clock steps this robot
        elif rtf > 0.0:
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
            f'lockstep {self._lockstep}, clock {self._clock_text()}, slip '
            f'{self.sim.config.slip.label}, actuators '
            f'{self.sim.config.actuator_summary}, commands '
            f'{self.command_type} on {self.cmd_topic}, odometry noise '
            f'{self.sim.config.noise_model}, /tf {"on" if self.tf_pub else "off"} '
            f'({self.frame("odom_frame")} → {self.frame("base_frame")})')

    def _clock_text(self) -> str:
        if self.follows_clock:
            return 'following /clock'
        followers = self._values['clock_followers']
        own = 'owns /clock' if self._owns_clock() else 'publishes no /clock'
        return f'{own}, {followers} follower(s)' if followers else own

    def _tf_publisher(self) -> Publisher | None:
        if not self._values['publish_tf']:
            return None
        tf2_msgs = optional_import('tf2_msgs.msg')
        if tf2_msgs is None:
            self.get_logger().warning('publish_tf: tf2_msgs is not installed, so there is no '
                                      '/tf (install ros-jazzy-tf2-msgs, or set publish_tf '
                                      'false to silence this)')
            return None
        self._tf_message = tf2_msgs.TFMessage
        return self.create_publisher(self._tf_message, '/tf', TF_QOS)

    # -- parameters -------------------------------------------------------------------------
    def _validate(self, values: dict[str, Any]) -> None:
        for name in _RESTART_PARAMS:
            if values[name] != self._values[name]:
                raise ValueError(f'{name}: cannot change while running (restart the node)')
        sim_config_from_params(values)

    def _after_set(self, changes: list[Parameter]) -> None:
        for change in changes:
            if change.name in self._values:
                self._values[change.name] = change.value
        self.sim.set_config(sim_config_from_params(self._values))

    # -- callbacks --------------------------------------------------------------------------
    def _on_cmd(self, data: bytes) -> None:
        self.commands_received += 1
        cmd = command_from_data(data, self._cmd_class)
        if not cmd.is_finite():
            self.ignored_commands += 1
            self.get_logger().warning(f'ignoring a non-finite {self.cmd_topic} command {cmd}',
                                      throttle_duration_sec=1.0)
            return
        if self._lockstep and cmd.stamp_ns is not None and cmd.stamp_ns != self._state_stamp_ns:
            self.stale_commands += 1
            if cmd.stamp_ns > self._state_stamp_ns:
                self.get_logger().warning(
                    f'lockstep: ignoring a command stamped {cmd.stamp_ns * 1e-9:.3f} s, after '
                    f'the state at t = {self.sim.t_s:.3f} s (does the controller stamp with '
                    'the odometry stamp?)', throttle_duration_sec=5.0)
            return
        self._command = cmd
        self._last_cmd_sim_s = self.sim.t_s
        if self._lockstep and self._waiting_for_command:
            self._waiting_for_command = False
            if self.follows_clock:
                self._follower_command()
            else:
                self._maybe_step()

    def start(self) -> None:
        """Start a simulator created with autostart false (the demo does once all are up)."""
        self._started = True

    def _ready(self) -> bool:
        """Started, and (when asked to) the subscribers and a commander are there."""
        if not self._started:
            return False
        if not self._matched:
            need = self._values['start_min_subscribers']
            if self._lockstep and self._values['real_time_factor'] == 0.0:
                need = max(need, 1)  # as fast as possible: a state nobody hears is lost
            self._matched = (need == 0 or (
                self.odom_pub.get_subscription_count() >= need
                and self.count_publishers(self.cmd_topic) >= 1)) and self._followers_up()
            if self._matched:
                self._check_one_clock()
        return self._matched

    def _on_tick(self) -> None:
        if not self._held():
            self._step_and_publish()

    def _on_watchdog(self) -> None:
        self._held()  # as fast as possible in lockstep: the commands step the simulation

    def _held(self) -> bool:
        """Not started, or the first state just published, or waiting for a lockstep command."""
        if not self._ready():
            return True
        if not self._published_once:
            self._publish()
            return True
        if self._lockstep and (self._waiting_for_command or self.followers_pending()):
            self.lockstep_waits += 1
            self._check_lockstep_timeout()
            return True
        return False

    def _check_lockstep_timeout(self) -> None:
        if time.monotonic() - self._last_publish_wall > self._values['lockstep_timeout_s']:
            self.get_logger().warning(
                f'lockstep: no {self.cmd_topic} for t = {self.sim.t_s:.3f} s within '
                f'{self._values["lockstep_timeout_s"]} s; publishing the state again',
                throttle_duration_sec=5.0)
            self.lockstep_timeouts += 1
            if self.followers_pending():
                self.get_logger().warning(
                    f'lockstep: {self._values["clock_followers"] - len(self.ready_from)} '
                    f'clock follower(s) have not answered t = {self.sim.t_s:.3f} s',
                    throttle_duration_sec=5.0)
            self._publish()

    def _step_and_publish(self) -> None:
        if self._advance():
            self._publish()

    def _advance(self) -> bool:
        """One odometry period with the command in force; False when finished (holding)."""
        if self.finished:
            return False
        duration = self._values['duration_s']
        if duration > 0.0 and self.sim.t_s >= duration - 0.5 * self._period_s:
            self._finish(f'duration_s {duration} reached: holding')
            return False
        cmd = self._command
        timeout = self._values['cmd_timeout_s']
        if not self._lockstep and timeout > 0.0 and self.sim.t_s - self._last_cmd_sim_s > timeout:
            if cmd != _STOP:
                self.get_logger().warning(
                    f'no {self.cmd_topic} for {timeout} s of sim time: stopping the robot',
                    throttle_duration_sec=5.0)
            cmd = self._command = _STOP
        try:
            self.sim.advance(cmd.speed_m_s, cmd.steer_rate(float(self.sim.state[3]),
                                                           self._period_s), self._period_s)
        except DivergedError as exc:
            self.diverged_at_s = self.sim.t_s
            self._finish(f'{exc}: holding the last finite state', error=True)
            return False
        return True

    def _finish(self, why: str, error: bool = False) -> None:
        """Hold from now on; a free-running timer stops (it would spin a core for nothing)."""
        if self.finished:
            return
        self.finished = True
        (self.get_logger().error if error else self.get_logger().info)(why)
        if self._timer is not None and not self._lockstep \
                and self._values['real_time_factor'] == 0.0:
            self._timer.cancel()
        self.diagnostics.publish()

    def _on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        already = self._started
        self.start()
        response.success = True
        response.message = 'already running' if already else 'started'
        return response

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.sim.reset()
        self._command = _STOP
        self._measurement = None
        response.success = True
        response.message = f'state reset to {list(self.sim.config.initial_state)}'
        self.get_logger().info(response.message)
        return response

    def _on_set_slip(self, request: SetBool.Request,
                     response: SetBool.Response) -> SetBool.Response:
        """Start (data=True: from now, no end) or stop (data=False: now) the slip.

        It switches the shorthand slip_* parameters: refused while a slip_profile is set.
        """
        now = self.sim.t_s
        if self._values['slip_profile'].strip():
            response.success = False
            response.message = ('set_slip switches the shorthand slip_* parameters, but '
                                'slip_profile is set: set slip_profile to \'\' first, or edit it')
            self.get_logger().warning(response.message)
            return response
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


def main(args: list[str] | None = None) -> None:
    """`ros2 run adp_tracker sim`."""
    spin_node(SimNode, args)


if __name__ == '__main__':
    main()
