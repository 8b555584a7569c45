"""The command governor between every controller and ``cmd_vel``, and odometry plausibility.

The limits are the one limits class, :class:`~adp_tracker.core.vehicle.ActuatorLimits` (the
controller model's ``model.limits.*``): the governor needs them finite with the speed range
around 0 (the robot can always stop) — :func:`check_governable`;
:meth:`~adp_tracker.core.vehicle.ActuatorLimits.check_within` refuses limits outside what the robot
declares (``robot.*``).

:class:`CommandGovernor` makes every command satisfy them, whatever the controller asked for:
a non-finite command becomes zero; the speed is clipped to its range and may grow in
magnitude by at most ``accel_max_m_s2``·T per period T (braking toward zero is never limited:
a stop is never delayed); the steering rate is clipped to |δ̇| ≤ δ̇max and so that δ + δ̇·T
stays within |δ|max (the rate limit wins when δ is already outside). Each command records which
limits clipped it (:data:`CLIP_NAMES`). Without limits (``None``: the literal ``paper_adp``
on request) only non-finite commands are replaced.

:class:`JumpCheck` flags odometry that moved farther (or turned more) since the last accepted
pose than the limits allow in the time between them; :class:`OdometryGate` applies it with the
time-order rules; :class:`FrameCheck` counts messages in another frame.
:data:`SAFETY_PARAMETERS` and :func:`safety_settings` are these settings as the controller
node's parameters. ROS-free.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import math
from types import MappingProxyType

from adp_tracker.core.angles import wrap_angle_exact
from adp_tracker.core.frozen import fast_init
from adp_tracker.core.interfaces import ODOM_FRAME
from adp_tracker.core.statuses import STATUS_CLIPPED, STATUS_ODOMETRY_JUMP
from adp_tracker.core.vehicle import DEFAULT_LIMITS, ActuatorLimits

__all__ = ['CLIP_NAMES', 'DEFAULT_COMMAND_LIMITS', 'LIMIT_PARAMETERS', 'ROBOT_PARAMETERS',
           'SAFETY_PARAMETERS', 'STATUS_CLIPPED', 'STATUS_ODOMETRY_JUMP', 'CommandGovernor',
           'FrameCheck', 'GovernedCommand', 'JumpCheck', 'OdometryGate', 'Pose2D',
           'SafetyParameter', 'check_governable', 'command_limits', 'limits_from_values',
           'safety_settings']

#: what can clip a command, in the order the governor applies them
CLIP_NAMES = ('non_finite', 'speed', 'accel', 'steer_rate', 'steer_angle')

#: (stamp [s], x [m], y [m], heading [rad]) of an odometry pose
Pose2D = tuple[float, float, float, float]


def _require(ok: bool, name: str, text: str, value: object) -> None:
    if not ok:
        raise ValueError(f'{name}: {text}, got {value!r}')


def _numbers(values: Mapping[str, object], names: Mapping[str, str]) -> dict[str, float]:
    """``values`` as floats; ValueError naming (by ``names[key]``) the first non-finite one."""
    out = {}
    for key, value in values.items():
        if isinstance(value, bool) or not isinstance(value, int | float) \
                or not math.isfinite(value):
            raise ValueError(f'{names[key]}: must be a finite number, got {value!r}')
        out[key] = float(value)
    return out


def _check_values(values: Mapping[str, float], names: Mapping[str, str]) -> None:
    """ValueError naming (by ``names[field]``) the first bad value of a set of limits."""
    lo, hi = values['speed_min_m_s'], values['speed_max_m_s']
    _require(lo <= 0.0, names['speed_min_m_s'], 'must be <= 0 (the robot must be able to stop)',
             lo)
    _require(hi >= 0.0, names['speed_max_m_s'], 'must be >= 0 (the robot must be able to stop)',
             hi)
    _require(lo < hi, names['speed_min_m_s'], f'must be below {names["speed_max_m_s"]} {hi}', lo)
    steer = values['steer_max_rad']
    _require(0.0 < steer < 0.5 * math.pi, names['steer_max_rad'], 'must be in (0, pi/2)', steer)
    for key in ('steer_rate_max_rad_s', 'accel_max_m_s2'):
        _require(values[key] > 0.0, names[key], 'must be > 0', values[key])


def check_governable(limits: ActuatorLimits,
                     names: Mapping[str, str] | None = None) -> ActuatorLimits:
    """``limits`` if the governor can hold commands within them, else ValueError.

    Every limit finite, the speed range around 0 (the robot can always stop), |δ|max in
    (0, π/2), the rates > 0; the message names the field by ``names`` (default: its name).
    """
    named = {key: (names or {}).get(key, key) for key in limits.as_dict()}
    _check_values(_numbers(limits.as_dict(), named), named)
    return limits


def command_limits(**values: float) -> ActuatorLimits:
    """The default robot's limits with ``values`` replaced, checked (:func:`check_governable`)."""
    fields = {**DEFAULT_COMMAND_LIMITS.as_dict(), **values}
    return limits_from_values(fields, {key: key for key in fields})


#: the default robot (config/vineyard.yaml: :data:`adp_tracker.core.vehicle.DEFAULT_LIMITS`)
DEFAULT_COMMAND_LIMITS = DEFAULT_LIMITS


def limits_from_values(values: Mapping[str, object], names: Mapping[str, str]) -> ActuatorLimits:
    """Governable limits from ``values[names[field]]``; ValueError naming ``names[field]``."""
    picked = _numbers({key: values[name] for key, name in names.items()}, names)
    _check_values(picked, names)
    return ActuatorLimits(**picked)


@fast_init
@dataclass(frozen=True)
class GovernedCommand:
    """A command as published: speed [m/s], steering rate [rad/s], and what clipped it."""

    speed_m_s: float
    steer_rate_rad_s: float
    clipped: tuple[str, ...] = ()

    @property
    def limited(self) -> bool:
        """Whether the governor changed the command."""
        return bool(self.clipped)


class CommandGovernor:
    """Limits each command to governable limits (``None``: only non-finite ones replaced).

    ``counts`` holds, per name of :data:`CLIP_NAMES`, how many commands it clipped;
    ``n_commands`` / ``n_limited`` the commands governed and how many of them were changed.
    """

    def __init__(self, limits: ActuatorLimits | None = DEFAULT_COMMAND_LIMITS) -> None:
        self._limits = None if limits is None else check_governable(limits)
        self.last_speed_m_s = 0.0
        self.counts = dict.fromkeys(CLIP_NAMES, 0)
        self.n_commands = 0
        self.n_limited = 0

    @property
    def limits(self) -> ActuatorLimits | None:
        """The limits applied (None: unbounded)."""
        return self._limits

    def set_limits(self, limits: ActuatorLimits | None) -> None:
        """Apply ``limits`` from the next command on (the last speed is kept for the ramp)."""
        self._limits = None if limits is None else check_governable(limits)

    def reset(self) -> None:
        """Counters to zero and the last speed to 0 (the robot at rest)."""
        self.last_speed_m_s = 0.0
        self.counts = dict.fromkeys(CLIP_NAMES, 0)
        self.n_commands = self.n_limited = 0

    def stop(self) -> GovernedCommand:
        """The zero command (a safe stop: allowed by any limits, never delayed)."""
        self.last_speed_m_s = 0.0
        self.n_commands += 1
        return GovernedCommand(0.0, 0.0)

    def govern(self, speed_m_s: float, steer_rate_rad_s: float, steer_rad: float,
               period_s: float) -> GovernedCommand:
        """The command (v, δ̇) within the limits, for steering angle ``steer_rad`` [rad].

        ``period_s`` [s] is how long the command holds (the control period, > 0).
        """
        if not (math.isfinite(period_s) and period_s > 0.0):
            raise ValueError(f'period_s: must be finite and > 0, got {period_s!r}')
        clipped: list[str] = []
        v, rate = float(speed_m_s), float(steer_rate_rad_s)
        if not (math.isfinite(v) and math.isfinite(rate)):
            v, rate = 0.0, 0.0
            clipped.append('non_finite')
        limits = self._limits
        if limits is not None:
            v = self._clip(v, limits.speed_min_m_s, limits.speed_max_m_s, 'speed', clipped)
            ramped = limits.limit_speed_change(v, self.last_speed_m_s, period_s)
            v = self._clip(v, ramped, ramped, 'accel', clipped)
            rate = self._steer_rate(rate, steer_rad, period_s, limits, clipped)
        self.last_speed_m_s = v
        self.n_commands += 1
        self.n_limited += bool(clipped)
        for name in clipped:
            self.counts[name] += 1
        return GovernedCommand(v, rate, tuple(clipped))

    def _steer_rate(self, rate: float, steer_rad: float, period_s: float,
                    limits: ActuatorLimits, clipped: list[str]) -> float:
        rate_max, steer_max = limits.steer_rate_max_rad_s, limits.steer_max_rad
        if not math.isfinite(steer_rad):  # the angle is unknown: do not move the steering
            if rate != 0.0:
                clipped.append('steer_angle')
            return 0.0
        rate = self._clip(rate, -rate_max, rate_max, 'steer_rate', clipped)
        rate = self._clip(rate, (-steer_max - steer_rad) / period_s,
                          (steer_max - steer_rad) / period_s, 'steer_angle', clipped)
        if abs(rate) > rate_max:  # beyond the angle limit already: back, at the rate limit
            rate = math.copysign(rate_max, rate)
            if 'steer_rate' not in clipped:
                clipped.append('steer_rate')
        return rate

    @staticmethod
    def _clip(value: float, lo: float, hi: float, name: str, clipped: list[str]) -> float:
        out = lo if lo > value else value    # clamp(value, lo, hi), without the call
        out = hi if hi < out else out
        if out != value:
            clipped.append(name)
        return out


@dataclass(frozen=True)
class JumpCheck:
    """Odometry plausibility: how far the robot may get from the last accepted pose.

    Within Δt of the last accepted pose the robot may move ``speed_factor``·|v|max·Δt +
    ``tolerance_m`` [m] and turn ``speed_factor``·|v|max·tan(|δ|max)/L·Δt + ``tolerance_rad``
    [rad] (the factor covers slip, the tolerances the odometry noise).
    """

    tolerance_m: float = 0.3
    tolerance_rad: float = 0.3
    speed_factor: float = 2.0

    def __post_init__(self) -> None:
        for name in ('tolerance_m', 'tolerance_rad'):
            value = getattr(self, name)
            _require(math.isfinite(value) and value >= 0.0, name, 'must be finite and >= 0',
                     value)
        _require(math.isfinite(self.speed_factor) and self.speed_factor >= 1.0, 'speed_factor',
                 'must be finite and >= 1', self.speed_factor)

    def reason(self, last: Pose2D, pose: Pose2D, limits: ActuatorLimits | None,
               wheelbase_m: float) -> str:
        """Why ``pose`` cannot follow ``last`` under ``limits``; '' when it can (or no limits)."""
        if limits is None:
            return ''
        dt_s = pose[0] - last[0]
        dt_s = 0.0 if 0.0 > dt_s else dt_s       # max(dt, 0) without the builtin's cost
        speed = self.speed_factor * limits.max_abs_speed_m_s
        dist_m = math.hypot(pose[1] - last[1], pose[2] - last[2])
        allowed_m = speed * dt_s + self.tolerance_m
        if dist_m > allowed_m:
            return (f'odometry moved {dist_m:.3g} m in {dt_s:.3g} s (at most {allowed_m:.3g} m '
                    f'within the limits)')
        turn = abs(wrap_angle_exact(pose[3] - last[3]))
        allowed_rad = speed * math.tan(limits.steer_max_rad) / wheelbase_m * dt_s \
            + self.tolerance_rad
        if turn > allowed_rad:
            return (f'odometry turned {turn:.3g} rad in {dt_s:.3g} s (at most '
                    f'{allowed_rad:.3g} rad within the limits)')
        return ''


class OdometryGate:
    """Which odometry the controller may use: in time order and plausible.

    :meth:`offer` gives ``'accept'``, ``'restart'`` (time went back by more than
    ``time_jump_back_s``: a restarted simulator or bag; accepted as the new start),
    ``'out_of_order'`` (older than the last accepted one: ignored) or ``'jump'`` (rejected by
    the :class:`JumpCheck`; ``rejected`` says why until a pose is accepted again).
    """

    def __init__(self, check: JumpCheck | None = None, time_jump_back_s: float = 1.0) -> None:
        self.check = check or JumpCheck()
        self.time_jump_back_s = time_jump_back_s
        self.last: Pose2D | None = None
        self.rejected = ''
        self.n_rejected = 0

    def reset(self) -> None:
        """Forget the last accepted pose (the next one is accepted)."""
        self.last, self.rejected = None, ''

    def offer(self, pose: Pose2D, limits: ActuatorLimits | None, wheelbase_m: float) -> str:
        """The verdict on ``pose`` = (stamp [s], x [m], y [m], heading [rad]) (finite)."""
        last = self.last
        verdict = 'accept'
        if last is not None and pose[0] < last[0] - self.time_jump_back_s:
            verdict = 'restart'
        elif last is not None and pose[0] < last[0]:
            return 'out_of_order'
        elif last is not None:
            self.rejected = self.check.reason(last, pose, limits, wheelbase_m)
            if self.rejected:
                self.n_rejected += 1
                return 'jump'
        self.last, self.rejected = pose, ''
        return verdict


class FrameCheck:
    """Counts, per topic, the messages whose frame is not ``expected`` ('' = no check)."""

    def __init__(self, expected: str) -> None:
        self.expected = expected
        self.counts: dict[str, int] = {}
        self._seen: set[tuple[str, str]] = set()

    def first_wrong(self, topic: str, frame_id: str) -> bool:
        """Count a wrong frame; True the first time ``topic`` comes in ``frame_id`` (warn)."""
        if not self.expected or frame_id == self.expected:
            return False
        self.counts[topic] = self.counts.get(topic, 0) + 1
        new = (topic, frame_id) not in self._seen
        self._seen.add((topic, frame_id))
        return new


@dataclass(frozen=True)
class SafetyParameter:
    """A setting of the governor or the odometry check as a node parameter (ROS-free)."""

    name: str
    default: bool | float | str
    description: str
    min_value: float | None = None
    max_value: float | None = None
    unit: str = ''
    read_only: bool = False
    #: the value must lie strictly above ``min_value`` (a limit that must be > 0)
    min_exclusive: bool = False


#: the governor's limits: field of :class:`ActuatorLimits` → the controller node's parameter
LIMIT_PARAMETERS: Mapping[str, str] = MappingProxyType({
    'speed_min_m_s': 'model.limits.speed_min_m_s', 'speed_max_m_s': 'model.limits.speed_max_m_s',
    'steer_max_rad': 'model.limits.steer_max_rad',
    'steer_rate_max_rad_s': 'model.limits.steer_rate_max_rad_s',
    'accel_max_m_s2': 'model.limits.accel_max_m_s2'})
#: what the robot declares: field → read-only parameter
ROBOT_PARAMETERS: Mapping[str, str] = MappingProxyType(
    {key: f'robot.{key}' for key in LIMIT_PARAMETERS})
_ROBOT_TEXT = (('speed_min_m_s', 'lowest speed', 'm/s', -100.0, 0.0, False),
               ('speed_max_m_s', 'highest speed', 'm/s', 0.0, 100.0, False),
               ('steer_max_rad', 'steering angle limit |δ|', 'rad', 0.0, 1.57, True),
               ('steer_rate_max_rad_s', 'steering rate limit |δ̇|', 'rad/s', 0.0, 100.0, True),
               ('accel_max_m_s2', 'acceleration limit', 'm/s^2', 0.0, 1000.0, True))
_JUMP = JumpCheck()
#: the node parameters of the governor and the odometry check (the limits themselves are the
#: controller model's ``model.limits.*``)
SAFETY_PARAMETERS = (
    SafetyParameter('odom_timeout_wall_s', 1.0, 'no odometry for this long in wall time is '
                    'stale too (a dead simulator stops the sim clock): zero command', 0.01,
                    60.0, 's'),
    SafetyParameter('frame_id', ODOM_FRAME, 'frame of the odometry and the reference path; others '
                    "are warned about once and counted ('' = no check)"),
    SafetyParameter('unbounded_commands', False, 'publish the commands without the limits '
                    '(only non-finite ones become zero): the literal paper_adp, NEVER on a '
                    'robot; start-up only'),
    SafetyParameter('odometry_jump.tolerance_m', _JUMP.tolerance_m, 'odometry farther from '
                    'the last accepted pose than the limits allow, by more than this, is '
                    'rejected (odometry_jump)', 0.0, 1e3, 'm'),
    SafetyParameter('odometry_jump.tolerance_rad', _JUMP.tolerance_rad,
                    'the same for the heading', 0.0, 2.0 * math.pi, 'rad'),
    SafetyParameter('odometry_jump.speed_factor', _JUMP.speed_factor,
                    'the limits allow this times the top speed (slip)', 1.0, 100.0, '-'),
) + tuple(
    SafetyParameter(ROBOT_PARAMETERS[key], getattr(DEFAULT_COMMAND_LIMITS, key),
                    f'{text} the robot declares (read-only; {LIMIT_PARAMETERS[key]} must lie '
                    'within)', lo, hi, unit, read_only=True, min_exclusive=exclusive)
    for key, text, unit, lo, hi, exclusive in _ROBOT_TEXT)


def safety_settings(values: Mapping[str, object]) -> tuple[ActuatorLimits | None, JumpCheck]:
    """The governor's limits (None: ``unbounded_commands``) and the odometry check.

    ``values`` are the node's parameter values; ValueError naming the parameter and the reason.
    """
    names = {name: f'odometry_jump.{name}' for name in ('tolerance_m', 'tolerance_rad',
                                                         'speed_factor')}
    try:
        check = JumpCheck(**_numbers({key: values[name] for key, name in names.items()}, names))
    except ValueError as exc:
        if str(exc).startswith('odometry_jump.'):
            raise

        raise ValueError(f'odometry_jump.{exc}') from None
    if values['unbounded_commands']:
        return None, check
    try:
        limits = limits_from_values(values, LIMIT_PARAMETERS)
    except ValueError as exc:
        raise ValueError(f'{exc} (the command governor needs finite limits around 0; '
                         'unbounded_commands: true publishes unlimited commands)') from None
    limits.check_within(limits_from_values(values, ROBOT_PARAMETERS), LIMIT_PARAMETERS,
                        ROBOT_PARAMETERS)
    return limits, check
