"""The `controller` node's parameters: the controller configuration and the node's own.

One parameter per dotted setting of :class:`~adp_tracker.controllers.ControllerConfig`
(``critic.eta``, ...) with unit, range and choices, and the node's own (trigger, rate, command
type, safety limits of :mod:`adp_tracker.core.governor`, diagnostics period).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Final

from adp_tracker.controllers import PARAMETER_SPECS, plugin_parameter_specs
from adp_tracker.core import governor as gov
from adp_tracker.core.settings import FieldSpec
from adp_tracker.path.arrival import TRACKING_MODES
from adp_tracker.ros.commands import COMMAND_TYPES, command_class
from adp_tracker.ros.optional import OptionalModuleError
from adp_tracker.ros.params import Param
from adp_tracker.ros.rate_gate import MONITOR_RATE_DESCRIPTION

__all__ = ['ALL_PARAMS', 'AT_START_ONLY', 'CONTROLLER_PARAMS', 'NODE_PARAMS', 'TRIGGERS',
           'command_message_class', 'plugin_params']

TRIGGERS: Final = ('timer', 'odometry')
#: the loop's modes and 'auto' (path following for paths without usable stamps)
TRACKING_MODE_CHOICES: Final = ('auto', *TRACKING_MODES)
#: the controller configuration, one parameter per dotted setting (``critic.eta``, ...)
#: (``controller`` also takes a plugin ``package.module:ClassName``; ControllerConfig refuses
#: an unusable one with the reason)
#: the range a setting's spec leaves open but the governor holds it to (a robot that can stop:
#: lowest speed <= 0 <= highest speed, core.governor), shown by `ros2 param describe`
_STOPPABLE: Final = {'model.limits.speed_min_m_s': (None, 0.0),
                     'model.limits.speed_max_m_s': (0.0, None)}


def _setting_param(name: str, default: object, spec: FieldSpec) -> Param:
    if name not in _STOPPABLE:
        return Param.from_spec(name, default, spec)  # type: ignore[arg-type]  # its value
    lo, hi = _STOPPABLE[name]
    stoppable = replace(spec, min_value=spec.min_value if lo is None else lo,
                        max_value=spec.max_value if hi is None else hi,
                        description=f'{spec.description}; the range holds 0: the robot must '
                                    'be able to stop')
    return Param.from_spec(name, default, stoppable)  # type: ignore[arg-type]  # its value


CONTROLLER_PARAMS = tuple(_setting_param(spec.name, spec.default, spec.field_spec)
                          for spec in PARAMETER_SPECS.values())


def plugin_params(controller: str) -> tuple[Param, ...]:
    """The ``plugin.*`` parameters of the controller named ``controller`` (() for a built-in).

    ValueError with the reason for a plugin that cannot be used.
    """
    return tuple(Param.from_spec(spec.name, spec.default, spec.field_spec)
                 for spec in plugin_parameter_specs(controller).values())

NODE_PARAMS = (
    Param('control_rate_hz', 50.0, 'control loop rate (timer trigger)', 1.0, 2000.0, unit='Hz'),
    Param('control_trigger', 'timer', 'timer: fixed rate on the node clock; odometry: once '
          'per odometry stamp (deterministic with the simulator in lockstep)',
          choices=TRIGGERS),
    Param('command_type', 'twist_stamped', 'command message: twist_stamped (TwistStamped on '
          'cmd_vel, stamp = the odometry stamp answered), twist (Twist on cmd_vel, angular.z = '
          'steering RATE, non-standard), ackermann (AckermannDriveStamped on ackermann_cmd)',
          choices=COMMAND_TYPES, read_only=True),
    Param('odom_timeout_s', 0.5, 'odometry older than this on the node clock is stale: '
          'zero command', 0.001, 60.0, unit='s'),
    Param('reference_speed_m_s', 0.5, 'speed of a reference path without usable stamps (all '
          'zero or all equal), timed from its arrival', 0.01, 10.0, unit='m/s'),
    Param('arrival_accel_m_s2', 0.25, 'acceleration of the speed profile of a path timed from '
          'its arrival (start, curves, the stop at its end)', 0.01, 10.0, unit='m/s^2'),
    Param('arrival_lateral_accel_m_s2', 0.5, 'a path timed from its arrival is at most '
          'sqrt(this / |curvature|) fast in curves', 0.01, 10.0, unit='m/s^2'),
    Param('catch_up_ratio', 1.2, 'behind a schedule by more than catch_up_lag_m, the speed '
          'command is capped at this times the path speed (until the next path)', 1.0, 10.0),
    Param('tracking_mode', 'auto', 'time: the reference runs on the clock (q_d(t)); path: '
          'path following, the reference waits for the robot (at most follow_lead_m ahead); '
          'auto: path for paths without usable stamps, time for stamped ones (next path)',
          choices=TRACKING_MODE_CHOICES),
    Param('follow_lead_m', 0.25, 'path following: how far the reference may run ahead of the '
          "robot's projection before it waits", 0.0, 10.0, unit='m'),
    Param('catch_up_lag_m', 2.0, 'how far behind a path schedule the robot has to be for the '
          'catch-up cap (catch_up_ratio) to apply', 0.0, 1000.0, unit='m'),
    Param('diagnostics_period_s', 1.0, 'wall time between /diagnostics arrays (0 = none)',
          0.0, 60.0, unit='s', read_only=True),
    Param('monitor_rate_hz', 10.0, 'critic_weights, critic_convergence, tracking_error, '
          'cross_track_error: ' + MONITOR_RATE_DESCRIPTION, 0.0, 2000.0, unit='Hz',
          read_only=True),
    Param('frame_prefix', '', "prepended to frame_id and to the commands' base_link (a "
          "fleet's robot1/: the odometry in robot1/odom, as the simulator's frame_prefix; '' "
          '= none)', read_only=True),
    Param('first_odom_timeout_s', 5.0, 'wall time from the start that the first odometry and '
          'steering angle may take before their absence is a warning (until then: an info, '
          'and a zero command)', 0.0, 600.0, unit='s'),
) + tuple(Param(p.name, p.default, p.description, p.min_value, p.max_value,
                read_only=p.read_only, unit=p.unit, min_exclusive=p.min_exclusive)
          for p in gov.SAFETY_PARAMETERS)
ALL_PARAMS = CONTROLLER_PARAMS + NODE_PARAMS
#: parameters that cannot change while the node runs
AT_START_ONLY: Final = ('control_trigger', 'control_rate_hz', 'unbounded_commands')


def command_message_class(command_type: str) -> type:
    """The message class of ``command_type``; ValueError (the reason) when it is missing."""
    try:
        return command_class(command_type)
    except OptionalModuleError as exc:  # ackermann without ackermann_msgs
        raise ValueError(f'command_type: {exc}') from exc
