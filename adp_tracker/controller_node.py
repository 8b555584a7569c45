"""The `controller` node: odometry + reference path in, (v, δ̇) commands out.

Subscribes `odom` (nav_msgs/Odometry), `joint_states` (the steering angle) and
`reference_path` (nav_msgs/Path, latched). Publishes `cmd_vel` (Twist: linear.x = speed,
angular.z = steering rate), `critic_weights`, `tracking_error` (labelled Float64MultiArray),
`cross_track_error` (Float64, positive = left of the path) and `controller_status` (String,
latched, published when it changes).

``control_trigger``: ``timer`` runs the control step at ``control_rate_hz`` on the node clock
(sim time with use_sim_time) using the latest odometry; ``odometry`` runs it once per odometry
stamp, as soon as the steering angle of the same stamp is in, which with the simulator's
lockstep mode makes a ROS run reproduce the batch runner exactly.

The controller configuration is one parameter per dotted setting of
:class:`~adp_tracker.controllers.ControllerConfig` (``critic.eta``, ``model.wheelbase_m``, ...;
nested mappings in a params file become these names), each with its unit, range and choices
in ``ros2 param describe``. The old flat names (``eta``, ``wheelbase_m``, ...) are accepted for
one release: a warning, and the value is applied to the dotted name. A bad value is refused
with the reason, at start-up and at runtime.
"""

from __future__ import annotations

from collections.abc import Mapping
import math
from typing import Any

from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry, Path
import numpy as np
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, String
from std_srvs.srv import SetBool, Trigger

from adp_tracker import interfaces as itf
from adp_tracker.controllers import (
    DEPRECATED_NAMES,
    PARAMETER_SPECS,
    SETTING_DEFAULTS,
    STATUS_NO_PATH,
    STATUS_STALE_ODOMETRY,
    ControllerConfig,
    ControlOutput,
    TrackingController,
    make_controller,
)
from adp_tracker.controllers.settings import SettingValue, coerce
from adp_tracker.msgconv import path_to_arrays, quaternion_to_yaw, stamp_to_s
from adp_tracker.path import PathError, ReferencePath, path_from_arrays
from adp_tracker.rosutil import (
    LATCHED_QOS,
    RELIABLE_QOS,
    Param,
    declare_params,
    labelled_array,
    on_set_validator,
    spin_node,
)

__all__ = ['CONTROLLER_PARAMS', 'DEPRECATED_PARAMS', 'NODE_PARAMS', 'TIME_JUMP_BACK_S',
           'TRIGGERS', 'ControllerNode', 'main']

TRIGGERS = ('timer', 'odometry')
#: odometry older than the last one by more than this [s] means time restarted
TIME_JUMP_BACK_S = 1.0
#: the controller configuration, one parameter per dotted setting (``critic.eta``, ...)
CONTROLLER_PARAMS = tuple(
    Param(spec.name, spec.default, spec.summary, spec.from_value, spec.to_value, spec.choices,
          unit=spec.unit)
    for spec in PARAMETER_SPECS.values())
#: the old flat names, accepted for one release: a value set is applied to the dotted name
DEPRECATED_PARAMS = tuple(
    Param(old, (), f'deprecated (accepted for one release): use {new}')
    for old, new in DEPRECATED_NAMES.items())
NODE_PARAMS = (
    Param('control_rate_hz', 50.0, 'control loop rate (timer trigger)', 1.0, 2000.0, unit='Hz'),
    Param('control_trigger', 'timer', 'timer: fixed rate on the node clock; odometry: once '
          'per odometry stamp (deterministic with the simulator in lockstep)', choices=TRIGGERS),
    Param('odom_timeout_s', 0.5, 'odometry older than this is stale: zero command', 0.001,
          60.0, unit='s'),
    Param('reference_speed_m_s', 0.5, 'speed profile for an unstamped reference path', 0.01,
          10.0, unit='m/s'),
)
_ALL_PARAMS = CONTROLLER_PARAMS + NODE_PARAMS + DEPRECATED_PARAMS


def _finite(values: object) -> bool:
    return bool(np.all(np.isfinite(np.asarray(values, dtype=float))))


def _deprecated_value(old: str, value: object) -> tuple[str, SettingValue]:
    """(dotted name, value as its type) of the old flat parameter ``old`` set to ``value``."""
    new = DEPRECATED_NAMES[old]
    return new, coerce(f'{new} (given as {old})', value, SETTING_DEFAULTS[new])


def _as_parameter(name: str, value: SettingValue) -> Parameter:
    return Parameter(name, value=list(value) if isinstance(value, tuple) else value)


class ControllerNode(Node):
    """Runs a :class:`TrackingController` (critic ADP by default) against the reference."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('controller', **kwargs)
        self._values = declare_params(self, _ALL_PARAMS)
        self._apply_deprecated_at_start()
        self.config = self._make_config(self._values)
        self.controller: TrackingController = make_controller(self.config)
        self.path: ReferencePath | None = None
        self._odom: tuple[float, np.ndarray] | None = None  # (stamp, [x, y, θ])
        self._steer: dict[float, float] = {}  # stamp -> δ (the last few)
        self._steer_latest: tuple[float, float] | None = None
        self._pending_odom: tuple[float, np.ndarray] | None = None
        self._last_step_t: float | None = None
        self._last_output: ControlOutput | None = None
        self._last_status = ''
        self._weight_resets = 0
        self.add_pre_set_parameters_callback(self._mirror_deprecated)
        self.add_on_set_parameters_callback(
            on_set_validator(self, _ALL_PARAMS, self._validate))
        self.add_post_set_parameters_callback(self._after_set)

        self.cmd_pub = self.create_publisher(Twist, itf.TOPIC_CMD_VEL, RELIABLE_QOS)
        self.weights_pub = self.create_publisher(Float64MultiArray, itf.TOPIC_CRITIC_WEIGHTS,
                                                 RELIABLE_QOS)
        self.error_pub = self.create_publisher(Float64MultiArray, itf.TOPIC_TRACKING_ERROR,
                                               RELIABLE_QOS)
        self.cross_pub = self.create_publisher(Float64, itf.TOPIC_CROSS_TRACK_ERROR,
                                               RELIABLE_QOS)
        # status changes only: latched, so a late subscriber gets the current one
        self.status_pub = self.create_publisher(String, itf.TOPIC_CONTROLLER_STATUS,
                                                LATCHED_QOS)
        self.create_subscription(Odometry, itf.TOPIC_ODOM, self._on_odom, RELIABLE_QOS)
        self.create_subscription(JointState, itf.TOPIC_JOINT_STATES, self._on_joint,
                                 RELIABLE_QOS)
        self.create_subscription(Path, itf.TOPIC_REFERENCE_PATH, self._on_path, LATCHED_QOS)
        self.create_service(Trigger, '~/reset_critic', self._on_reset)
        self.create_service(SetBool, '~/set_adaptation', self._on_set_adaptation)
        self._timer = None
        if self._values['control_trigger'] == 'timer':
            self._timer = self.create_timer(1.0 / self._values['control_rate_hz'],
                                            self._on_timer)
        self.get_logger().info(
            f'controller {self.config.controller} ({self._values["control_trigger"]} trigger, '
            f'{self._values["control_rate_hz"]:g} Hz); waiting for {itf.TOPIC_REFERENCE_PATH}')

    # -- parameters -------------------------------------------------------------------------
    @staticmethod
    def _make_config(values: Mapping[str, object]) -> ControllerConfig:
        return ControllerConfig.from_mapping({name: values[name] for name in PARAMETER_SPECS})

    def _warn_deprecated(self, old: str) -> None:
        self.get_logger().warning(
            f'parameter {old!r} is deprecated (accepted for one release): its value is '
            f'applied to {DEPRECATED_NAMES[old]!r}, use that name')

    def _apply_deprecated_at_start(self) -> None:
        """Old flat names given at start-up: their values set on the dotted parameters."""
        mirrored = []
        for old in DEPRECATED_NAMES:
            if self._values[old] == ():
                continue
            self._warn_deprecated(old)
            new, value = _deprecated_value(old, self._values[old])
            mirrored.append(_as_parameter(new, value))
            self._values[new] = value
        for result, param in zip(self.set_parameters(mirrored), mirrored, strict=True):
            if not result.successful:
                raise ValueError(f'{param.name}: {result.reason}')

    def _mirror_deprecated(self, changes: list[Parameter]) -> list[Parameter]:
        """Pre-set callback: an old flat name being set also sets its dotted name."""
        out = list(changes)
        for change in changes:
            if change.name in DEPRECATED_NAMES and change.value is not None:
                self._warn_deprecated(change.name)
                try:
                    new, value = _deprecated_value(change.name, change.value)
                except ValueError:
                    continue  # refused with the reason by _validate
                out.append(_as_parameter(new, value))
        return out

    def _validate(self, values: dict[str, Any]) -> None:
        for name in ('control_trigger', 'control_rate_hz'):
            if values[name] != self._values[name]:
                raise ValueError(f'{name}: cannot change while running (restart the node)')
        for old in DEPRECATED_NAMES:
            if values[old] != () and values[old] != self._values[old]:
                _deprecated_value(old, values[old])
        self._make_config(values)

    def _after_set(self, changes: list[Parameter]) -> None:
        for change in changes:
            if change.name in self._values:
                self._values[change.name] = change.value if change.value is not None else ()
        config = self._make_config(self._values)
        if config != self.config:
            self.config = config
            self.controller = make_controller(config)
            self._weight_resets = 0
            if self.path is not None:
                self.controller.set_path(self.path)
            self.get_logger().info(
                f'gains updated: controller {config.controller} restarted from its warm start')
        if self.path is not None and any(c.name == 'reference_speed_m_s' for c in changes):
            self.get_logger().info('reference_speed_m_s applies to the next unstamped path')

    # -- inputs -----------------------------------------------------------------------------
    def _on_path(self, msg: Path) -> None:
        try:
            path = path_from_arrays(path_to_arrays(msg),
                                    wheelbase_m=self.config.model.wheelbase_m,
                                    speed_m_s=self._values['reference_speed_m_s'])
        except PathError as exc:
            self.get_logger().error(f'reference path refused, keeping the last one: {exc}')
            return
        self.path = path
        self.controller.set_path(path)
        self.get_logger().info(
            f'reference: {path.length_m:.2f} m, t = {path.t_start_s:.2f} .. '
            f'{path.t_end_s:.2f} s ({len(msg.poses)} poses)')

    def _on_joint(self, msg: JointState) -> None:
        try:
            delta = msg.position[list(msg.name).index(itf.STEERING_JOINT)]
        except (ValueError, IndexError):
            return
        if not math.isfinite(delta):
            self.get_logger().warning('ignoring non-finite steering angle',
                                      throttle_duration_sec=1.0)
            return
        t = stamp_to_s(msg.header.stamp)
        self._steer_latest = (t, delta)
        self._steer[t] = delta
        if len(self._steer) > 20:
            for key in sorted(self._steer)[:-10]:
                del self._steer[key]
        if self._pending_odom is not None and self._pending_odom[0] in self._steer:
            pending, self._pending_odom = self._pending_odom, None
            self._control(*pending)

    def _on_odom(self, msg: Odometry) -> None:
        pose = msg.pose.pose
        xy_theta = np.array([pose.position.x, pose.position.y,
                             quaternion_to_yaw(pose.orientation)])
        if not _finite(xy_theta):
            self.get_logger().warning('ignoring odometry with NaN/inf',
                                      throttle_duration_sec=1.0)
            return
        t = stamp_to_s(msg.header.stamp)
        if self._odom is not None and t < self._odom[0] - TIME_JUMP_BACK_S:
            # time went back (a restarted simulator or bag): start over from the warm start
            self.get_logger().warning(
                f'odometry time jumped back from {self._odom[0]:.3f} s to {t:.3f} s: '
                f'restarting the controller')
            self._restart()
        elif self._odom is not None and t < self._odom[0]:
            self.get_logger().warning(
                f'ignoring out-of-order odometry (stamp {t:.3f} s < {self._odom[0]:.3f} s)',
                throttle_duration_sec=1.0)
            return
        self._odom = (t, xy_theta)
        if self._values['control_trigger'] != 'odometry':
            return
        if t in self._steer:
            self._control(t, xy_theta)
        else:
            self._pending_odom = (t, xy_theta)

    def _restart(self) -> None:
        """Forget odometry, steering and step history; the controller back to its start."""
        self._odom, self._pending_odom, self._steer_latest = None, None, None
        self._steer.clear()
        self._last_step_t, self._last_output = None, None
        self.controller.reset()
        if self.path is not None:
            self.controller.set_path(self.path)

    # -- control ----------------------------------------------------------------------------
    def _on_timer(self) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        if self._odom is None or self._steer_latest is None or \
                now - self._odom[0] > self._values['odom_timeout_s']:
            self._hold(STATUS_STALE_ODOMETRY if self.path is not None else STATUS_NO_PATH,
                       'no fresh odometry/steering: commanding zero')
            return
        self._control(self._odom[0], self._odom[1], now)

    def _control(self, t: float, xy_theta: np.ndarray, now: float | None = None) -> None:
        """One control step for the odometry at stamp ``t``; publishes everything."""
        if self.path is None:
            self._hold(STATUS_NO_PATH, f'no {itf.TOPIC_REFERENCE_PATH} yet: commanding zero')
            return
        clock_t = t if now is None else now
        if self._last_step_t is not None and clock_t <= self._last_step_t:
            # the same odometry again (a lockstep republish): it was answered already, and a
            # second answer would be taken by the simulator as the command for the next step
            return
        dt = (1.0 / self._values['control_rate_hz'] if self._last_step_t is None
              else clock_t - self._last_step_t)
        delta = self._steer.get(t, self._steer_latest[1] if self._steer_latest else 0.0)
        q = np.array([xy_theta[0], xy_theta[1], xy_theta[2], delta])
        try:
            out = self.controller.step(t, q, dt)
        except ValueError as exc:
            self._hold(STATUS_STALE_ODOMETRY, f'control step refused its input: {exc}')
            return
        if not (math.isfinite(out.speed_m_s) and math.isfinite(out.steer_rate_rad_s)):
            self.get_logger().error('controller produced a non-finite command: resetting it')
            self.controller.reset()
            self._hold(out.status, 'non-finite command replaced by zero')
            return
        self._last_step_t = clock_t
        self._last_output = out
        resets = self.controller.n_weight_resets
        if resets > self._weight_resets:
            self._weight_resets = resets
            self.get_logger().warning(
                f'critic weights reset to the warm start ({resets} so far): '
                f'{self.controller.last_reset_reason}')
        self._publish(out)

    def _hold(self, status: str, why: str) -> None:
        self.get_logger().warning(why, throttle_duration_sec=2.0)
        self.cmd_pub.publish(Twist())
        # the slip observer must not read the zero as slip
        self.controller.command_applied(0.0, 0.0)
        self._publish_status(status)

    def _publish(self, out: ControlOutput) -> None:
        cmd = Twist()
        cmd.linear.x = float(out.speed_m_s)
        cmd.angular.z = float(out.steer_rate_rad_s)
        self.cmd_pub.publish(cmd)
        if out.weights is not None and _finite(out.weights):
            self.weights_pub.publish(labelled_array(self.controller.weight_labels,
                                                    out.weights.tolist()))
        errors = np.asarray(out.errors, dtype=float)
        if _finite(errors[:6]):
            self.error_pub.publish(labelled_array(itf.TRACKING_ERROR_LABELS, errors.tolist()))
            self.cross_pub.publish(Float64(data=float(errors[4])))
        self._publish_status(out.status)

    def _publish_status(self, status: str) -> None:
        """Publish the status when it changes (the topic is latched)."""
        if status == self._last_status:
            return
        # saturation comes and goes every few steps: log it at debug level only
        quiet = {status, self._last_status} <= {'tracking', 'saturated'}
        (self.get_logger().debug if quiet else self.get_logger().info)(f'status: {status}')
        self._last_status = status
        self.status_pub.publish(String(data=status))

    # -- services ---------------------------------------------------------------------------
    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        self.controller.reset()
        response.success = True
        response.message = f'{self.config.controller}: critic reset to its warm start'
        self.get_logger().info(response.message)
        return response

    def _on_set_adaptation(self, request: SetBool.Request, response: SetBool.Response
                           ) -> SetBool.Response:
        self.controller.set_adaptation(bool(request.data))
        response.success = True
        response.message = 'adaptation ' + ('resumed' if request.data else 'frozen')
        self.get_logger().info(response.message)
        return response


def main(args: list[str] | None = None) -> None:
    """`ros2 run adp_tracker controller`."""
    spin_node(ControllerNode, args)


if __name__ == '__main__':
    main()
