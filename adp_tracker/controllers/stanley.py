"""``stanley`` (Thrun et al. 2006) on the front axle, with a steering servo (ROS-free).

The reference q_d is the rear axle, so the front axle tracks the reference vehicle's
front-axle path c(s) = p(s) + L·t(s), whose tangent is θ_d + δ_d:
δ_des = δ_d − k_ψ·wrap(θ − θ_d) − atan(k·e_f / (k_soft + v)), e_f the signed distance of the
front axle to c (positive left). With ``stanley.curvature_feedforward=false`` it is the
textbook form on the rear path seen from the front axle (no δ_d; the rear axle then runs
~R − sqrt(R² − L²) = 0.13 m inside the 2.5 m turns). Speed and servo: see
:mod:`adp_tracker.controllers.geometric`. With the observer's crab correction (crab angle
ψ_ff): ψ is measured from θ_d + ψ_ff, the front axle's target is L·sin ψ_ff to the side
(where it is when the rear axle is on the path at the crab angle) and δ_d becomes
atan(tan δ_d / cos ψ_ff).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from adp_tracker.controllers.api import FloatArray
from adp_tracker.controllers.config import ControllerConfig
from adp_tracker.controllers.geometric import GeometricController
from adp_tracker.controllers.observed import CrabFeedForward
from adp_tracker.core.angles import wrap_angle

if TYPE_CHECKING:
    from adp_tracker.path import Projection, ReferencePath, ReferenceSample

__all__ = ['StanleyController']


class StanleyController(GeometricController):
    """Stanley on the front axle with curvature feed-forward and a steering servo."""

    def __init__(self, config: ControllerConfig | None = None) -> None:
        config = config or ControllerConfig(controller='stanley')
        super().__init__(config)
        self._settings = config.stanley
        self._s_hint_front: float | None = None

    def set_path(self, path: ReferencePath) -> None:
        """Track ``path`` from now on (both progress searches restart)."""
        super().set_path(path)
        self._s_hint_front = None

    def _reset_state(self) -> None:
        super()._reset_state()
        self._s_hint_front = None

    def _front_path_point(self, path: ReferencePath, s: float
                          ) -> tuple[float, float, float, float, float]:
        """Reference front axle at arc length s: c = p + L·t, its tangent angle, θ_d, δ_d."""
        wb = self._wheelbase_m
        if s <= path.length_m:
            px, py, th, k = path.point_s(max(s, 0.0))
            dd = math.atan(wb * k)
        else:  # beyond the end: continue straight along the last heading
            px, py, th, _ = path.point_s(path.length_m)
            px += (s - path.length_m) * math.cos(th)
            py += (s - path.length_m) * math.sin(th)
            dd = 0.0
        return px + wb * math.cos(th), py + wb * math.sin(th), th + dd, th, dd

    def _desired_steer(self, q: FloatArray, proj: Projection, ref: ReferenceSample,
                       crab: CrabFeedForward) -> float:
        settings, path = self._settings, self._tracked_path()
        x, y, th = float(q[0]), float(q[1]), float(q[2])
        wb = self._wheelbase_m
        fx, fy = x + wb * math.cos(th), y + wb * math.sin(th)
        s = self._s_hint_front if self._s_hint_front is not None else proj.s_m
        if settings.curvature_feedforward:
            # project the front axle on the reference vehicle's front-axle path (Gauss-Newton;
            # |dc/ds| = 1/cos(δ_d) ≥ 1, a few steps from the last solution suffice)
            for _ in range(3):
                cx, cy, tang, _, dd = self._front_path_point(path, s)
                ds = ((fx - cx) * math.cos(tang) + (fy - cy) * math.sin(tang)) * math.cos(dd)
                s = max(0.0, min(s + ds, proj.s_m + 2.0 * wb + 1.0))
                if abs(ds) < 1e-6:
                    break
            cx, cy, tang, th_d, dd = self._front_path_point(path, s)
            e_f = -math.sin(tang) * (fx - cx) + math.cos(tang) * (fy - cy)
            psi = wrap_angle(th - th_d)
            ff = dd
        else:  # classic: the rear path seen from the front axle, no feed-forward
            front = path.project(fx, fy, th, s)
            s, e_f, psi, ff = front.s_m, front.cross_track_m, front.heading_error_rad, 0.0
        self._s_hint_front = s
        if self.observer is not None:   # the crab correction
            psi_c = crab.crab_rad
            e_f -= wb * math.sin(psi_c)
            psi = wrap_angle(psi - psi_c)
            ff = math.atan(math.tan(ff) / math.cos(psi_c))
        v = max(self._v_cmd, 0.0)
        return ff - settings.heading_gain * psi - math.atan(
            settings.cross_track_gain_1_s * e_f / (settings.softening_m_s + v))
