"""The `controller` node: odometry + reference path in, (v, δ̇) commands out.

In: `odom`, `joint_states` (steering angle), `reference_path` (latched). Out: the command of
``command_type`` (:mod:`adp_tracker.ros.commands`; TwistStamped on `cmd_vel` stamped with the
odometry stamp it answers by default), `critic_weights`, `critic_convergence` (controllers
with ``convergence()``), `tracking_error`, `cross_track_error` (positive = left of the path)
at ``monitor_rate_hz`` and only when subscribed, `controller_status` (latched, on change),
`/diagnostics` (:mod:`.controller_diagnostics`).

``control_trigger``: ``timer`` runs the control step at ``control_rate_hz`` on the node clock
(sim time with use_sim_time) using the latest odometry; ``odometry`` runs it once per odometry
stamp, as soon as the steering angle of the same stamp is in, which with the simulator's
lockstep mode makes a ROS run reproduce the batch runner exactly.

Parameters: :mod:`adp_tracker.nodes.controller_params` (dotted controller settings, the node's
own); unknown params-file keys are warned about. Services
(``~/reset_critic``, ``~/set_adaptation``): :mod:`adp_tracker.nodes.controller_services`.

The control step is :class:`adp_tracker.core.loop.ControlLoop` (the batch runner and replay run
the same): every command is finite and within ``model.limits.*`` and
``model.limits.accel_max_m_s2`` (inside the read-only ``robot.*``; status ``clipped`` when
limited) unless ``unbounded_commands`` (the literal ``paper_adp``); odometry jumps give
``odometry_jump``, a controller that raises or returns an unusable output
``controller_fault``, both with a zero command; odometry stale on the node clock or in wall
time gives ``stale_odometry`` and a zero command (the node's watch); odometry in another
frame than ``frame_id`` is warned once and counted. The reference path
(:mod:`.controller_paths`: VOLATILE and latched publishers, each path once; another frame
through TF or refused) is decoded and built in a worker thread (the old one tracked meanwhile;
the swap is atomic); one without usable stamps is timed from its arrival (the loop's).
"""

from __future__ import annotations

from collections.abc import Mapping
import math
import sys
import threading
import time
from typing import Any

from nav_msgs.msg import Odometry
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, String
from std_srvs.srv import SetBool, Trigger

from adp_tracker.controllers import (
    PARAMETER_SPECS,
    ControllerConfig,
    TrackingController,
    make_controller,
)
from adp_tracker.core import governor as gov
from adp_tracker.core import interfaces as itf
from adp_tracker.core.loop import TIME_JUMP_BACK_S, ControlLoop, LoopStep
from adp_tracker.core.loop_step import REFERENCE_S_LABEL
from adp_tracker.core.statuses import (
    STATUS_NO_PATH,
    STATUS_ODOMETRY_JUMP,
    STATUS_STALE_ODOMETRY,
)
from adp_tracker.nodes.controller_diagnostics import ControllerHealth, log_status
from adp_tracker.nodes.controller_params import (
    ALL_PARAMS,
    AT_START_ONLY,
    CONTROLLER_PARAMS,
    NODE_PARAMS,
    TRIGGERS,
    command_message_class,
    plugin_params,
)
from adp_tracker.nodes.controller_paths import PathIntake
from adp_tracker.nodes.controller_services import CriticServices
from adp_tracker.nodes.controller_startup import FirstOdometryWatch
from adp_tracker.path import ArrivalTiming, ReferencePath
from adp_tracker.ros.commands import COMMAND_TOPICS, build_command
from adp_tracker.ros.diagnostics import DiagnosticsPublisher, Status, status_name
from adp_tracker.ros.messages import labelled_array
from adp_tracker.ros.msgconv import stamp_to_s
from adp_tracker.ros.param_overrides import warn_unknown_parameters
from adp_tracker.ros.params import declare_params, on_set_validator
from adp_tracker.ros.qos import LATCHED_QOS, RELIABLE_QOS
from adp_tracker.ros.rate_gate import RateGate
from adp_tracker.ros.raw_messages import joint_state_fields, odometry_fields
from adp_tracker.ros.spin import spin_node
from adp_tracker.ros.workers import LatestWorker, ThrottledLog

__all__ = ['CONTROLLER_PARAMS', 'NODE_PARAMS', 'TIME_JUMP_BACK_S',
           'TRIGGERS', 'WATCHDOG_PERIOD_S', 'ControllerNode', 'main']

#: period of the wall-clock check for odometry that stopped arriving [s]
WATCHDOG_PERIOD_S = 0.05


class ControllerNode(CriticServices, PathIntake, Node):
    """Runs a :class:`TrackingController` (critic ADP by default) against the reference.

    ``loop`` (:class:`~adp_tracker.core.loop.ControlLoop`) is the odometry gate, the controller,
    the governor and the step counts; the node converts messages, keeps time and publishes.
    ``frames`` counts the messages in another frame; ``received`` the messages per topic,
    ``commands_published`` the commands; ``path_worker`` builds the reference.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('controller', **kwargs)
        self._values = declare_params(self, ALL_PARAMS)
        #: a plugin controller's own settings (``plugin.*``), declared like the built-in ones
        self._plugin_params = plugin_params(str(self._values['controller']))
        self._values.update(declare_params(self, self._plugin_params))
        self._params = ALL_PARAMS + self._plugin_params
        #: params-file / override keys the node does not declare (warned about, ignored)
        self.unknown_parameters = warn_unknown_parameters(
            self, (p.name for p in self._params), kwargs)
        self.config = self._make_config(self._values)
        limits, check = gov.safety_settings(self._values)
        self.loop = ControlLoop(make_controller(self.config), limits, check,
                                period_s=1.0 / self._values['control_rate_hz'],
                                wheelbase_m=self.config.model.wheelbase_m,
                                time_jump_back_s=TIME_JUMP_BACK_S,
                                timing=self._timing(self._values))
        self._lock = threading.RLock()  # the controller and its path: steps vs path swaps
        self._log = ThrottledLog(self.get_logger())
        self._odom_wall: float | None = None  # wall time of the last finite odometry
        self._steer: dict[float, float] = {}  # stamp -> δ (the last few)
        self._steer_latest: tuple[float, float] | None = None
        self._pending_odom: tuple[float, np.ndarray, Any] | None = None  # (t, pose, stamp)
        self._odom_stamp: Any = None  # header stamp of the odometry being answered
        self._last_status = ''
        self._last_publish_wall = -math.inf
        #: the monitoring topics' decimation (monitor_rate_hz) on the step's time
        self._monitor, self._step_t = RateGate(self._values['monitor_rate_hz']), 0.0
        self.received = dict.fromkeys((itf.TOPIC_ODOM, itf.TOPIC_JOINT_STATES,
                                       itf.TOPIC_REFERENCE_PATH), 0)  # messages per topic
        self.commands_published = 0
        self.frames = gov.FrameCheck(self.odom_frame)
        self._start = FirstOdometryWatch(self.get_logger(), self._log)
        self.path_worker: LatestWorker[bytes] = LatestWorker(
            self._build_path, lambda exc: self.get_logger().error(
                f'reference path refused, keeping the last one: {exc}'), 'reference_path')
        self.add_on_set_parameters_callback(
            on_set_validator(self, self._params, self._validate))
        self.add_post_set_parameters_callback(self._after_set)

        pub, sub = self.create_publisher, self.create_subscription
        self.command_type: str = self._values['command_type']
        #: the topic commands are published on
        self.cmd_topic = COMMAND_TOPICS[self.command_type]
        self.cmd_pub = pub(command_message_class(self.command_type), self.cmd_topic,
                           RELIABLE_QOS)
        self._cmd_msg = command_message_class(self.command_type)()   # filled in again
        self.convergence_pub = pub(Float64MultiArray, itf.TOPIC_CRITIC_CONVERGENCE,
                                   RELIABLE_QOS)
        self.weights_pub = pub(Float64MultiArray, itf.TOPIC_CRITIC_WEIGHTS, RELIABLE_QOS)
        self.error_pub = pub(Float64MultiArray, itf.TOPIC_TRACKING_ERROR, RELIABLE_QOS)
        self.cross_pub = pub(Float64, itf.TOPIC_CROSS_TRACK_ERROR, RELIABLE_QOS)
        # status changes only: latched, so a late subscriber gets the current one
        self.status_pub = pub(String, itf.TOPIC_CONTROLLER_STATUS, LATCHED_QOS)
        sub(Odometry, itf.TOPIC_ODOM, self._on_odom, RELIABLE_QOS, raw=True)  # (raw_messages)
        sub(JointState, itf.TOPIC_JOINT_STATES, self._on_joint, RELIABLE_QOS, raw=True)
        # serialized: decoded and built in the worker, never on the control loop's thread
        self._setup_paths()
        self.create_service(Trigger, '~/reset_critic', self._on_reset)
        self.create_service(SetBool, '~/set_adaptation', self._on_set_adaptation)
        self._timer = self.create_timer(1.0 / self._values['control_rate_hz'], self._on_timer) \
            if self._values['control_trigger'] == 'timer' else None
        self._watchdog = self.create_timer(WATCHDOG_PERIOD_S, self._on_watchdog,
                                           clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.health = ControllerHealth(self.loop.health)
        self.diagnostics = DiagnosticsPublisher(self, self._diagnostics,
                                                self._values['diagnostics_period_s'])
        if self.governor.limits is None:
            self.get_logger().error('unbounded_commands is true: commands are published WITHOUT '
                                    'limits (only non-finite ones become zero). Never on a robot.')
        self.get_logger().info(
            f'controller {self.config.controller} ({self._values["control_trigger"]} trigger, '
            f'{self._values["control_rate_hz"]:g} Hz, {self.command_type} on '
            f'{self.cmd_topic}, limits {self.governor.limits}); waiting for '
            f'{itf.TOPIC_REFERENCE_PATH}')

    @property
    def controller(self) -> TrackingController:
        """The controller the loop runs."""
        return self.loop.controller

    @property
    def governor(self) -> gov.CommandGovernor:
        """The loop's command governor (its counts)."""
        return self.loop.governor

    @property
    def gate(self) -> gov.OdometryGate:
        """The loop's odometry gate (the last accepted pose, the rejected ones)."""
        return self.loop.gate

    @property
    def path(self) -> ReferencePath | None:
        """The reference path being tracked (None before the first)."""
        path: ReferencePath | None = self.loop.path
        return path

    def destroy_node(self) -> None:
        """Stop the path worker, then destroy the node."""
        self.path_worker.stop()
        self.diagnostics.destroy()
        super().destroy_node()

    # -- parameters -------------------------------------------------------------------------
    @staticmethod
    def _timing(values: Mapping[str, Any]) -> ArrivalTiming:
        return ArrivalTiming(values['arrival_accel_m_s2'], values['arrival_lateral_accel_m_s2'],
                             values['catch_up_ratio'], values['catch_up_lag_m'],
                             values['follow_lead_m'])

    def _make_config(self, values: Mapping[str, object]) -> ControllerConfig:
        names = [*PARAMETER_SPECS, *(p.name for p in self._plugin_params)]
        return ControllerConfig.from_mapping({name: values[name] for name in names})

    def _validate(self, values: dict[str, Any]) -> None:
        for name in AT_START_ONLY:
            if values[name] != self._values[name]:
                raise ValueError(f'{name}: cannot change while running (restart the node)')
        if values['controller'] != self._values['controller'] and (
                self._plugin_params or plugin_params(str(values['controller']))):
            raise ValueError('controller: a plugin declares parameters of its own: switching '
                             'to or from one needs a restart of the node')
        self._make_config(values)
        self._timing(values)
        gov.safety_settings(values)

    def _after_set(self, changes: list[Parameter]) -> None:
        for change in changes:
            if change.name in self._values:
                self._values[change.name] = change.value if change.value is not None else ()
        config = self._make_config(self._values)
        with self._lock:
            limits, self.loop.gate.check = gov.safety_settings(self._values)
            self.loop.governor.set_limits(limits)
            self.loop.wheelbase_m = config.model.wheelbase_m
            self.loop.timing = self._timing(self._values)
            self.frames.expected = self.odom_frame
            if config != self.config:
                self.config = config
                if problem := self.loop.set_controller(make_controller(config)):
                    self._log('error', 'set_path', problem)
                self.get_logger().info(f'gains updated: controller {config.controller} '
                                       'restarted from its warm start')
        if self.path is not None and any(c.name == 'reference_speed_m_s' for c in changes):
            self.get_logger().info('reference_speed_m_s applies to the next unstamped path')

    # -- inputs -----------------------------------------------------------------------------
    def _check_frame(self, topic: str, frame_id: str) -> None:
        if self.frames.first_wrong(topic, frame_id):
            self.get_logger().warning(
                f'{topic} in frame {frame_id!r}, expected {self.frames.expected!r}: used as if '
                'it were (warned once per frame; counted)')

    def _on_joint(self, data: bytes) -> None:
        self.received[itf.TOPIC_JOINT_STATES] += 1
        stamp, names, positions = joint_state_fields(data)
        try:
            delta = positions[names.index(itf.STEERING_JOINT)]
        except (ValueError, IndexError):
            return
        if not math.isfinite(delta):
            self._log('warning', 'joint', 'ignoring non-finite steering angle')
            return
        t = stamp_to_s(stamp)
        with self._lock:
            self._steer_latest = (t, delta)
            self._steer[t] = delta
            if len(self._steer) > 20:
                for key in sorted(self._steer)[:-10]:
                    del self._steer[key]
            if self._pending_odom is not None and self._pending_odom[0] in self._steer:
                (t_odom, pose, self._odom_stamp), self._pending_odom = self._pending_odom, None
                self._control(t_odom, pose)

    def _on_odom(self, data: bytes) -> None:
        self.received[itf.TOPIC_ODOM] += 1
        stamp, frame_id, x, y, theta = odometry_fields(data)
        if not all(map(math.isfinite, (x, y, theta))):
            self._log('warning', 'odom', 'ignoring odometry with NaN/inf')
            return
        xy_theta, t = np.array([x, y, theta]), stamp_to_s(stamp)
        with self._lock:
            self._check_frame(itf.TOPIC_ODOM, frame_id)
            self._odom_wall = time.monotonic()
            last_t = self.gate.last[0] if self.gate.last is not None else math.nan
            verdict = self.loop.offer(t, *xy_theta.tolist())
            if verdict == 'out_of_order':
                self._log('warning', 'order', f'ignoring out-of-order odometry (stamp {t:.3f} '
                          f's < {last_t:.3f} s)')
                return
            if verdict != 'jump' or self._values['control_trigger'] == 'odometry':
                self._odom_stamp = stamp  # what the next command answers
            if verdict == 'jump':
                if self._values['control_trigger'] == 'odometry':
                    self._hold(STATUS_ODOMETRY_JUMP, f'{self.gate.rejected}: rejected')
                return
            if verdict == 'restart':
                # time went back (a restarted simulator or bag): start over from the warm start
                self._log('warning', 'restart', f'odometry time jumped back from {last_t:.3f} '
                          f's to {t:.3f} s: restarting the controller')
                self._pending_odom, self._steer_latest = None, None
                self._steer.clear()
            if self._values['control_trigger'] != 'odometry':
                return
            if t in self._steer:
                self._control(t, xy_theta)
            else:
                self._pending_odom = (t, xy_theta, stamp)

    # -- control ----------------------------------------------------------------------------
    def _wall_stale(self) -> bool:
        """Odometry came once but not for ``odom_timeout_wall_s`` of wall time."""
        return (self._odom_wall is not None and
                time.monotonic() - self._odom_wall > self._values['odom_timeout_wall_s'])

    def _on_watchdog(self) -> None:
        """Steady clock: a zero command while odometry has stopped and nothing else publishes."""
        if self._wall_stale() and time.monotonic() - self._last_publish_wall >= WATCHDOG_PERIOD_S:
            with self._lock:
                self._hold(STATUS_STALE_ODOMETRY, f'no odometry for '
                           f'{self._values["odom_timeout_wall_s"]:g} s of wall time (is the '
                           'simulator or driver alive?): commanding zero')

    def _on_timer(self) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        with self._lock:
            if self.gate.rejected:
                self._hold(STATUS_ODOMETRY_JUMP, f'{self.gate.rejected}: rejected')
            elif (odom := self.gate.last) is None or self._steer_latest is None or \
                    self._wall_stale() or now - odom[0] > self._values['odom_timeout_s']:
                self._hold(STATUS_STALE_ODOMETRY if self.path is not None else STATUS_NO_PATH,
                           'no fresh odometry/steering: commanding zero',
                           quiet=self._start.quiet(
                               odom is None or self.received[itf.TOPIC_JOINT_STATES] == 0,
                               self._values['first_odom_timeout_s']))
            else:
                self._control(odom[0], np.array(odom[1:]), now)

    def _control(self, t: float, xy_theta: np.ndarray, now: float | None = None) -> None:
        """One control step for the odometry at stamp ``t``; publishes everything.

        ``now`` is the node clock's time of a timer step (None: one step per odometry stamp).
        """
        delta = self._steer.get(t, self._steer_latest[1] if self._steer_latest else 0.0)
        q = np.array([xy_theta[0], xy_theta[1], xy_theta[2], delta])
        # a repeated stamp (a lockstep republish) was answered already: a second answer
        # would be taken by the simulator as the command for the next step
        if (step := self.loop.step(t, q, clock_s=now)) is not None:
            self._step_t = t if now is None else now
            self._publish(step, delta)

    def _hold(self, status: str, why: str, quiet: bool = False) -> None:
        self._publish(self.loop.hold(status, why),
                      self._steer_latest[1] if self._steer_latest else 0.0, quiet)

    def _publish(self, step: LoopStep, steer_rad: float, quiet: bool = False) -> None:
        """The command (stamped with the odometry it answers), errors, weights and status."""
        self.cmd_pub.publish(build_command(
            self.command_type, step.speed_m_s, step.steer_rate_rad_s, stamp=self._odom_stamp,
            frame_id=self._values['frame_prefix'] + itf.BASE_FRAME, steer_rad=steer_rad,
            period_s=self.loop.period_s, msg=self._cmd_msg))
        self._last_publish_wall = time.monotonic()
        self.commands_published += 1
        quiet = quiet or (step.status == STATUS_NO_PATH and self._start.starting(
            self._values['first_odom_timeout_s']))
        if step.held and not quiet:
            self._log('warning', step.status, step.message)
        elif step.message:
            self._log('info', 'clipped', step.message)
        if step.weight_reset:
            self._log('warning', 'weights', step.weight_reset)
        if step.output is not None and self._monitor.due(self._step_t):
            self._publish_monitoring(step.output, step.reference_s_m)
        self._publish_status(step.status)

    def _publish_monitoring(self, out: Any, reference_s_m: float = math.nan) -> None:
        """Convergence, weights and errors: each only when someone subscribes to it.

        In path following ``tracking_error`` also carries the reference point the step
        tracked (``reference_s_m`` [m] along the path): what the analysis measures against.
        """
        convergence = getattr(self.controller, 'convergence', None)
        if callable(convergence) and self.convergence_pub.get_subscription_count():
            labels, values = convergence()
            self.convergence_pub.publish(labelled_array(labels, values))
        if out.weights is not None and self.weights_pub.get_subscription_count() \
                and np.isfinite(np.asarray(out.weights, dtype=float)).all():
            self.weights_pub.publish(labelled_array(self.controller.weight_labels,
                                                    out.weights.tolist()))
        errors = np.asarray(out.errors, dtype=float)
        if np.isfinite(errors[:6]).all():
            if self.error_pub.get_subscription_count():
                labels, values = list(itf.TRACKING_ERROR_LABELS), errors.tolist()
                if math.isfinite(reference_s_m):
                    labels.append(REFERENCE_S_LABEL)
                    values.append(float(reference_s_m))
                self.error_pub.publish(labelled_array(labels, values))
            if self.cross_pub.get_subscription_count():
                self.cross_pub.publish(Float64(data=float(errors[4])))

    def _publish_status(self, status: str) -> None:
        """Publish the status when it changes (the topic is latched)."""
        if status == self._last_status:
            return
        log_status(self.get_logger(), status, self._last_status, self.controller)
        self._last_status = status
        self.status_pub.publish(String(data=status))

    def _diagnostics(self) -> list[Status]:
        with self._lock:
            return [self.health.status(
                status_name(self, 'controller'), self._last_status or STATUS_NO_PATH,
                self.controller, {
                    'controller': self.config.controller, 'command_type': self.command_type,
                    'command_topic': self.cmd_topic,
                    'control_trigger': self._values['control_trigger'],
                    'control_rate_hz': self._values['control_rate_hz'],
                    'odom_frame': self.odom_frame,
                    'commands_published': self.commands_published,
                    'odometry_received': self.received[itf.TOPIC_ODOM],
                    'odometry_jumps_rejected': self.gate.n_rejected,
                    'odometry_rejected_why': self.gate.rejected,
                    'wrong_frame_messages': sum(self.frames.counts.values()),
                    'has_path': self.path is not None,
                    **{f'paths_{key}': n for key, n in self.path_counts.items()}})]


def main(args: list[str] | None = None) -> None:
    """`ros2 run adp_tracker controller` (threads switch every 0.5 ms: see the path worker)."""
    sys.setswitchinterval(5e-4)
    spin_node(ControllerNode, args)


if __name__ == '__main__':
    main()
