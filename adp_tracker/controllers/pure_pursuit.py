"""``pure_pursuit`` (Coulter 1992) on the rear axle, with a steering servo (ROS-free).

Aim at the path point ``pure_pursuit.lookahead_m`` ahead of the rear-axle projection,
δ_des = atan(2·L·sin α / l_d). Exact on a circle once on it; it anticipates curvature changes
(cuts in before a turn, out after it) over about one look-ahead. Speed and servo: see
:mod:`adp_tracker.controllers.geometric`. With the observer's crab correction the angle α is
measured from the direction of the velocity over ground (heading − crab angle ψ_ff), and the
arc's curvature becomes tan δ = L·κ_arc/cos ψ_ff (the body crabs along the pursuit arc).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from adp_tracker.controllers.api import FloatArray
from adp_tracker.controllers.config import ControllerConfig
from adp_tracker.controllers.geometric import GeometricController
from adp_tracker.controllers.observed import CrabFeedForward

if TYPE_CHECKING:
    from adp_tracker.path import Projection, ReferenceSample

__all__ = ['PurePursuitController']


class PurePursuitController(GeometricController):
    """Pure pursuit on the rear axle with a steering servo (see module docstring)."""

    def __init__(self, config: ControllerConfig | None = None) -> None:
        config = config or ControllerConfig(controller='pure_pursuit')
        super().__init__(config)
        self._lookahead_m = config.pure_pursuit.lookahead_m
        self._lookahead_gain_s = config.pure_pursuit.lookahead_gain_s
        #: curvature of the last pursuit arc 2·sin α / l_d [1/m]
        self.arc_curvature_1_m = 0.0

    def _lookahead(self, ref: ReferenceSample) -> float:
        """Look-ahead distance l_d [m] this step."""
        return self._lookahead_m + self._lookahead_gain_s * abs(ref.speed_m_s)

    def _desired_steer(self, q: FloatArray, proj: Projection, ref: ReferenceSample,
                       crab: CrabFeedForward) -> float:
        path = self._tracked_path()
        ld = self._lookahead(ref)
        s_t = proj.s_m + ld
        if s_t <= path.length_m:
            tx, ty, _, _ = path.point_s(s_t)
        else:  # beyond the end: continue straight along the last heading
            ex, ey, eth, _ = path.point_s(path.length_m)
            extra = s_t - path.length_m
            tx = ex + extra * math.cos(eth)
            ty = ey + extra * math.sin(eth)
        x, y, th = float(q[0]), float(q[1]), float(q[2])
        dx, dy = tx - x, ty - y
        c, s = math.cos(th - crab.crab_rad), math.sin(th - crab.crab_rad)
        alpha = math.atan2(-s * dx + c * dy, c * dx + s * dy)
        dist = math.hypot(dx, dy)
        if dist < 1e-9:
            self.arc_curvature_1_m = 0.0
            return 0.0
        self.arc_curvature_1_m = 2.0 * math.sin(alpha) / dist
        if crab.crab_rad == 0.0:   # the textbook law
            return math.atan(2.0 * self._wheelbase_m * math.sin(alpha) / dist)
        return math.atan(self._wheelbase_m * self.arc_curvature_1_m / math.cos(crab.crab_rad))
