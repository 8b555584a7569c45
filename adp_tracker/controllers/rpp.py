"""``rpp``: regulated pure pursuit in the spirit of Nav2's controller (ROS-free).

Pure pursuit (:mod:`~adp_tracker.controllers.pure_pursuit`) with, as Nav2's
RegulatedPurePursuitController:

- an adaptive look-ahead l_d = clip(|v|·``rpp.lookahead_time_s``, ``rpp.min_lookahead_m``,
  ``rpp.max_lookahead_m``), v the speed commanded this step;
- a curvature-regulated speed: on a pursuit arc of radius r = 1/|2·sin α / l_d| below
  ``rpp.regulated_min_radius_m`` the speed is scaled by r / that radius, never below
  ``rpp.regulated_min_speed_m_s`` (nor above the schedule-keeping speed).

Nav2's obstacle (cost) regulation and in-place rotation have no counterpart on an Ackermann
robot in an empty field and are left out. The speed otherwise keeps the reference schedule
(v = v_d − k_v·e_along) like the other controllers, so the errors are comparable; the steering
servo and the optional crab correction (``geometric.slip_compensation``) are pure pursuit's.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from adp_tracker.controllers.config import ControllerConfig
from adp_tracker.controllers.pure_pursuit import PurePursuitController

if TYPE_CHECKING:
    from adp_tracker.path import ReferenceSample

__all__ = ['RegulatedPurePursuitController']


class RegulatedPurePursuitController(PurePursuitController):
    """Pure pursuit with an adaptive look-ahead and a curvature-regulated speed."""

    def __init__(self, config: ControllerConfig | None = None) -> None:
        config = config or ControllerConfig(controller='rpp')
        super().__init__(config)
        self._rpp = config.rpp

    def _lookahead(self, ref: ReferenceSample) -> float:
        rpp = self._rpp
        return min(max(abs(self._v_cmd) * rpp.lookahead_time_s, rpp.min_lookahead_m),
                   rpp.max_lookahead_m)

    def _regulated_speed(self, speed_m_s: float) -> float:
        """``speed_m_s`` scaled down on pursuit arcs tighter than the regulated radius [m/s]."""
        rpp = self._rpp
        radius_m = rpp.regulated_min_radius_m
        curvature = abs(self.arc_curvature_1_m)
        if radius_m <= 0.0 or curvature * radius_m <= 1.0:
            return speed_m_s
        regulated = speed_m_s / (curvature * radius_m)   # v · r / r_min
        return min(speed_m_s, max(regulated, rpp.regulated_min_speed_m_s))
