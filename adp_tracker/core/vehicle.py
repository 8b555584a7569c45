"""The vehicle both the simulator and the controllers are configured from (ROS-free).

:class:`ActuatorLimits` (speed, steering angle, steering rate, acceleration) and
:class:`VehicleConfig` (wheelbase + limits) are the one description of an Ackermann robot: a
scenario's ``vehicle:`` section builds one, the simulator and the controller's internal model
are both made from it, and the command governor (:mod:`adp_tracker.core.governor`) holds every
published command within the controller model's (finite ones, the speed range around 0).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
import math

__all__ = ['ActuatorLimits', 'VehicleConfig']


@dataclass(frozen=True)
class ActuatorLimits:
    """Actuator limits of the vehicle; ``inf`` means unlimited (the paper's preset).

    Steering angle |δ| [rad], steering rate |δ̇| [rad/s], the speed range [m/s] and the
    largest speed-up |v| may gain per second [m/s²] (braking toward zero is never limited).
    """

    steer_max_rad: float = math.inf
    steer_rate_max_rad_s: float = math.inf
    speed_min_m_s: float = -math.inf
    speed_max_m_s: float = math.inf
    accel_max_m_s2: float = math.inf

    def __post_init__(self) -> None:
        for name in ('steer_max_rad', 'steer_rate_max_rad_s', 'accel_max_m_s2'):
            value = getattr(self, name)
            if math.isnan(value) or value <= 0.0:
                raise ValueError(f'{name}: must be > 0 (inf for no limit), got {value}')
        if math.isnan(self.speed_min_m_s) or math.isnan(self.speed_max_m_s):
            raise ValueError('speed_min_m_s/speed_max_m_s: NaN is not allowed')
        if self.speed_min_m_s > self.speed_max_m_s:
            raise ValueError(
                f'speed_min_m_s: {self.speed_min_m_s} is above speed_max_m_s {self.speed_max_m_s}')
        if self.steer_max_rad != math.inf and self.steer_max_rad >= 0.5 * math.pi:
            raise ValueError(f'steer_max_rad: must be < pi/2, got {self.steer_max_rad}')

    @property
    def unlimited(self) -> bool:
        """True when no limit is set."""
        return (self.steer_max_rad == math.inf and self.steer_rate_max_rad_s == math.inf
                and self.speed_min_m_s == -math.inf and self.speed_max_m_s == math.inf
                and self.accel_max_m_s2 == math.inf)

    @property
    def max_abs_speed_m_s(self) -> float:
        """The largest speed magnitude allowed [m/s]."""
        low, high = -self.speed_min_m_s, self.speed_max_m_s
        return high if high > low else low     # max(low, high), without the builtin's cost

    def as_dict(self) -> dict[str, float]:
        """Field name → value."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def check_within(self, envelope: ActuatorLimits, names: Mapping[str, str] | None = None,
                     envelope_names: Mapping[str, str] | None = None) -> None:
        """ValueError unless every limit is within ``envelope`` (what the robot declares).

        ``names`` / ``envelope_names`` map field names to the names used in the message.
        """
        theirs = envelope.as_dict()
        for key, value in self.as_dict().items():
            bound = theirs[key]
            outside = value < bound if key == 'speed_min_m_s' else value > bound
            if outside:
                name = (names or {}).get(key, key)
                other = (envelope_names or {}).get(key, key)
                side = 'below' if key == 'speed_min_m_s' else 'above'
                raise ValueError(f'{name}: {value} is {side} what the robot declares '
                                 f'({other} = {bound})')

    def limit_speed_change(self, speed_m_s: float, last_speed_m_s: float,
                           period_s: float) -> float:
        """``speed_m_s`` [m/s] with |v| grown from ``last_speed_m_s`` by at most the limit.

        At most ``accel_max_m_s2``·``period_s``; braking toward zero is never limited.
        """
        step = self.accel_max_m_s2 * period_s
        # min(last, 0) and max(last, 0) in comparisons (as the builtins: the first unless ...)
        below = 0.0 if 0.0 < last_speed_m_s else last_speed_m_s
        above = 0.0 if 0.0 > last_speed_m_s else last_speed_m_s
        lo, hi = below - step, above + step    # clamp(speed, lo, hi) inline: every step
        v = lo if lo > speed_m_s else speed_m_s
        return hi if hi < v else v

    def clip_command(self, speed_m_s: float, steer_rate_rad_s: float, steer_rad: float,
                     dt_s: float = 0.0) -> tuple[float, float, bool]:
        """Clip (v, δ̇) to the limits; with ``dt_s`` > 0 also keep δ + δ̇·dt within |δ|max.

        Returns the clipped speed [m/s], steering rate [rad/s] and whether anything was clipped.
        """
        # clamp() inline (the same comparisons): the simulator and the controllers call this
        # every step
        lo, hi = self.speed_min_m_s, self.speed_max_m_s
        v = lo if lo > speed_m_s else speed_m_s
        v = hi if hi < v else v
        hi = self.steer_rate_max_rad_s
        lo = -hi
        rate = lo if lo > steer_rate_rad_s else steer_rate_rad_s
        rate = hi if hi < rate else rate
        steer_max = self.steer_max_rad
        if dt_s > 0.0 and steer_max != math.inf:
            lo, hi = (-steer_max - steer_rad) / dt_s, (steer_max - steer_rad) / dt_s
            rate = lo if lo > rate else rate
            rate = hi if hi < rate else rate
        return v, rate, (v != speed_m_s or rate != steer_rate_rad_s)


#: the default robot (config/vineyard.yaml): 0.8 m wheelbase, |δ| ≤ 0.6 rad, |δ̇| ≤ 1 rad/s,
#: 0 ≤ v ≤ 1 m/s, and a field robot's drive: |v| grows by at most 1 m/s² (0.02 m/s per 20 ms
#: step; 0 → 1 m/s in 1 s), which the governor enforces on every command
DEFAULT_LIMITS = ActuatorLimits(steer_max_rad=0.6, steer_rate_max_rad_s=1.0,
                                speed_min_m_s=0.0, speed_max_m_s=1.0, accel_max_m_s2=1.0)


@dataclass(frozen=True)
class VehicleConfig:
    """An Ackermann robot: wheelbase L [m] and actuator limits."""

    wheelbase_m: float = 0.8
    limits: ActuatorLimits = field(default_factory=lambda: DEFAULT_LIMITS)

    def __post_init__(self) -> None:
        if (not isinstance(self.wheelbase_m, float | int) or not math.isfinite(self.wheelbase_m)
                or self.wheelbase_m <= 0.0):
            raise ValueError(f'wheelbase_m: must be finite and > 0, got {self.wheelbase_m!r}')
        if not isinstance(self.limits, ActuatorLimits):
            raise ValueError(f'limits: must be an ActuatorLimits, got {self.limits!r}')

    @property
    def min_turn_radius_m(self) -> float:
        """Smallest turning radius L / tan(δmax) [m] (0 when the steering is unlimited)."""
        if self.limits.steer_max_rad == math.inf:
            return 0.0
        return self.wheelbase_m / math.tan(self.limits.steer_max_rad)
