"""The interface every tracking controller implements (ROS-free).

The controller node and the batch runner drive any controller through this protocol, so
the ADP formulations and the baselines are interchangeable by name.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    from adp_tracker.path import ReferencePath

STATUS_TRACKING = 'tracking'
STATUS_NO_PATH = 'no_path'
STATUS_STALE_ODOMETRY = 'stale_odometry'
STATUS_SATURATED = 'saturated'
STATUS_FINISHED = 'finished'


@dataclass(frozen=True)
class ActuatorLimits:
    """Actuator limits of the vehicle; ``inf`` means unlimited (the paper's preset)."""

    steer_max_rad: float = math.inf
    steer_rate_max_rad_s: float = math.inf
    speed_min_m_s: float = -math.inf
    speed_max_m_s: float = math.inf

    def __post_init__(self) -> None:
        for name in ('steer_max_rad', 'steer_rate_max_rad_s'):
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
                and self.speed_min_m_s == -math.inf and self.speed_max_m_s == math.inf)

    def clip_command(self, speed_m_s: float, steer_rate_rad_s: float, steer_rad: float,
                     dt_s: float = 0.0) -> tuple[float, float, bool]:
        """Clip (v, δ̇) to the limits; with ``dt_s`` > 0 also keep δ + δ̇·dt within |δ|max.

        Returns the clipped speed [m/s], steering rate [rad/s] and whether anything was clipped.
        """
        v = min(max(speed_m_s, self.speed_min_m_s), self.speed_max_m_s)
        rate = min(max(steer_rate_rad_s, -self.steer_rate_max_rad_s), self.steer_rate_max_rad_s)
        if dt_s > 0.0 and self.steer_max_rad != math.inf:
            rate = min(max(rate, (-self.steer_max_rad - steer_rad) / dt_s),
                       (self.steer_max_rad - steer_rad) / dt_s)
        return v, rate, (v != speed_m_s or rate != steer_rate_rad_s)


@dataclass(frozen=True)
class ControlOutput:
    """One control step's result.

    ``errors`` follows ``adp_tracker.interfaces.TRACKING_ERROR_LABELS``: world-frame e_x, e_y
    [m], e_theta, e_delta [rad], then path-frame cross_track (positive = robot left of the
    path), along_track (positive = ahead of the reference) [m] and heading error [rad].
    ``weights`` is the critic weight vector (None for controllers without a critic).
    """

    speed_m_s: float
    steer_rate_rad_s: float
    status: str
    errors: np.ndarray
    saturated: bool = False
    weights: np.ndarray | None = None


class TrackingController(Protocol):
    """A path-tracking controller: state in, (v, δ̇) out, one call per control period."""

    #: names of the entries of ``ControlOutput.weights`` (empty without a critic)
    weight_labels: tuple[str, ...]

    def set_path(self, path: ReferencePath) -> None:
        """Track ``path`` from now on (progress search restarts at its beginning)."""

    def reset(self) -> None:
        """Back to the initial state (critic weights to their warm start, estimators cleared)."""

    def set_adaptation(self, enabled: bool) -> None:
        """Freeze (False) or resume (True) online learning; a no-op without a critic."""

    def step(self, t_s: float, q: np.ndarray, dt_s: float) -> ControlOutput:
        """Command for state ``q`` = [x, y, θ, δ] measured at time ``t_s`` [s].

        ``dt_s`` is the time since the previous step (the control period) [s].
        """
