"""Corners rounded for the steering the robot has under the slip it is in (ROS-free).

:func:`~adp_tracker.path.feasible.feasible_path` rounds the path's corners beyond the
steering limit with a share ``approach.corner_steer_margin`` of it. Under a lateral slip d
the robot crabs: its forward speed is v_x = sqrt(V² − d²) for the path speed V, and a curve
of curvature κ needs tan δ = L·κ·V / v_x, the factor f = V / v_x more than without slip
(:mod:`~adp_tracker.controllers.turn_margin`). A corner rounded for no slip then takes all of
the steering, and the feedback has none left: on a square under 0.2 m/s of slip toward the
corners' inside at 0.5 m/s (f = 1.09) the robot left the rounded curve by 11 cm on the exit
(30 cm from the corner's legs, 20 without the slip).

:class:`CornerRounding` keeps the roundings of one given path and, with
``approach.corners_for_slip``, switches to the one whose curves need the margin's steering
under the slip the controller's observer estimates now: tan(m·δmax) = tan(m₀·δmax) / f,
m in steps of :data:`MARGIN_STEP` below m₀, changed once the estimate asks for a margin a
whole step away (a slip estimate's noise changes nothing; a few roundings per path, each
computed once, when first needed). It switches only where the two roundings coincide (the
robot's projection on both within :data:`SAME_POINT_M`), so never in the middle of a corner.
Only for the laws that follow the rounded curve by its error (``robust_adp``,
``frozen_adp``): the geometric laws cut the curve by their look-ahead and mpc plans within
the limits: on the same squares a wider rounding cost them up to 4 cm (mpc) to 63 cm.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from adp_tracker.path.feasible import feasible_path

if TYPE_CHECKING:
    from adp_tracker.controllers.approach import ApproachSettings
    from adp_tracker.core.vehicle import ActuatorLimits
    from adp_tracker.path import Projection, ReferencePath

__all__ = ['MARGIN_STEP', 'SAME_POINT_M', 'CornerRounding', 'slip_margin']

#: the roundings' margins are multiples of this below the configured one
MARGIN_STEP = 0.02
#: the robot's projections on two roundings this close are the same point [m]
SAME_POINT_M = 1.0e-3
#: the slip never lowers the margin below this share of the configured one
_MARGIN_FLOOR_SHARE = 0.5
#: steering beyond this is taken as this (feasible_path's own cap) [rad]
_STEER_CAP_RAD = 1.2
#: roundings kept per path
_CACHE_SIZE = 8


def slip_margin(base_margin: float, steer_max_rad: float, speed_m_s: float,
                slip_left_m_s: float) -> float:
    """The steering share m whose curves need ``base_margin``'s steering under the slip.

    tan(m·δmax) = tan(m₀·δmax)·v_x / V with v_x = sqrt(V² − d²) (at least V / 2), at least
    half of m₀; m₀ without slip or speed.
    """
    d = abs(slip_left_m_s)
    if not (speed_m_s > 0.0 and math.isfinite(d) and d > 0.0):
        return base_margin
    limit = min(steer_max_rad, _STEER_CAP_RAD)
    vx = math.sqrt(max(speed_m_s * speed_m_s - d * d, 0.25 * speed_m_s * speed_m_s))
    raw = math.atan(math.tan(base_margin * limit) * vx / speed_m_s) / limit
    return max(raw, _MARGIN_FLOOR_SHARE * base_margin)


class CornerRounding:
    """The roundings of one given path and which of them the controller tracks.

    ``margin``: the steering share of the tracked rounding; ``has_corners``: the given path
    has corners to round (else it is tracked as given); ``n_switches``: switches so far.
    """

    def __init__(self, settings: ApproachSettings, limits: ActuatorLimits, *,
                 for_slip: bool = True) -> None:
        self._base = settings.corner_steer_margin
        self._for_slip = settings.corners_for_slip and for_slip
        self._steer_max = limits.steer_max_rad
        self._rate_max = limits.steer_rate_max_rad_s
        self._given: ReferencePath | None = None
        self._cache: dict[float, ReferencePath] = {}
        self.margin = self._base
        self.has_corners = False
        self.n_switches = 0

    @property
    def follows_slip(self) -> bool:
        """Whether the tracked rounding changes with the slip estimate."""
        return self._for_slip and self.has_corners

    def set_path(self, path: ReferencePath) -> ReferencePath:
        """A new given path: returns the rounding at the configured margin (or the path)."""
        self._given = path
        self._cache = {}
        self.margin = self._base
        self.n_switches = 0
        rounded = self._rounded(self._base)
        self.has_corners = rounded is not path
        return rounded

    def _rounded(self, margin: float) -> ReferencePath:
        path = self._given
        if path is None:
            raise RuntimeError('CornerRounding: no path set')
        rounded = self._cache.get(margin)
        if rounded is None:
            try:
                rounded = feasible_path(path, self._steer_max, self._rate_max, margin)
            except (ValueError, ArithmeticError):   # a geometry it cannot round: as given
                rounded = path
            if len(self._cache) >= _CACHE_SIZE:
                self._cache.pop(next(iter(self._cache)))
            self._cache[margin] = rounded
        return rounded

    def follow_slip(self, proj: Projection, x_m: float, y_m: float, theta_rad: float,
                    speed_m_s: float, slip_left_m_s: float
                    ) -> tuple[ReferencePath, Projection] | None:
        """The rounding to track from now on and the robot's projection on it, or None.

        ``proj``: the robot at (x, y, θ)'s projection on the rounding tracked now;
        ``speed_m_s``: the schedule's path speed now (no change while it is 0);
        ``slip_left_m_s``: the lateral slip estimate [m/s].
        """
        if not self.follows_slip or not speed_m_s > 0.0:
            return None
        raw = slip_margin(self._base, self._steer_max, speed_m_s, slip_left_m_s)
        if abs(raw - self.margin) < MARGIN_STEP:     # hysteresis: a step away at least
            return None
        wanted = max(self._base - MARGIN_STEP * round((self._base - raw) / MARGIN_STEP),
                     _MARGIN_FLOOR_SHARE * self._base)
        if wanted == self.margin:
            return None
        candidate = self._rounded(wanted)
        # the robot's projection on the rounding it would track: the same point, or wait
        new = candidate.project(x_m, y_m, theta_rad, proj.s_m)
        if math.hypot(new.x_m - proj.x_m, new.y_m - proj.y_m) > SAME_POINT_M:
            return None
        self.margin = wanted
        self.n_switches += 1
        return candidate, new
