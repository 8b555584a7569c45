"""What pure pursuit and Stanley share: the schedule-keeping speed and the steering servo.

ROS-free. Both compute a desired steering angle δ_des from the path geometry and, because the
input is the steering RATE, servo the steering to it: δ̇ = k_δ·(δ_des − δ), clipped by the
actuator limits. Speed follows the reference time schedule: v = v_d(t) − k_v·(along-track
error), so they keep the same schedule as the ADP controllers (the errors are comparable).
Neither has an integral or slip model: under a constant lateral slip both settle with a
steady offset (see docs/reference.md for the measured numbers). With
``geometric.slip_compensation='observer'`` they use the slip observer's crab correction
(:mod:`~adp_tracker.controllers.observed`): the speed and the law's heading reference follow
the crab feed-forward; the default ``'none'`` is the textbook form, unchanged.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

from adp_tracker.controllers.api import FloatArray
from adp_tracker.controllers.config import ControllerConfig
from adp_tracker.controllers.observed import CrabFeedForward, ObservedController

if TYPE_CHECKING:
    from adp_tracker.path import Projection, ReferencePath, ReferenceSample

__all__ = ['GeometricController']


class GeometricController(ObservedController):
    """A geometric law (:meth:`_desired_steer`) with the speed schedule and steering servo."""

    finish_latches: ClassVar[bool] = True

    def __init__(self, config: ControllerConfig) -> None:
        super().__init__(config, config.geometric.slip_compensation)
        self._steer_gain_1_s = config.geometric.steer_gain_1_s
        self._speed_gain_1_s = config.geometric.speed_gain_1_s
        self._v_cmd = 0.0   # the speed commanded last (Stanley's softening uses it)

    def _reset_state(self) -> None:
        super()._reset_state()
        self._v_cmd = 0.0

    def _on_finished(self) -> None:
        super()._on_finished()
        self._v_cmd = 0.0

    def _tracked_path(self) -> ReferencePath:
        path = self._path
        if path is None:   # _command runs only with a path
            raise RuntimeError('no path')
        return path

    def _command(self, t_s: float, q: FloatArray, dt_s: float, ref: ReferenceSample,
                 proj: Projection, errors: FloatArray) -> tuple[float, float, bool]:
        """Speed v = v_d − k_v·e_along within the limits; δ̇ = k_δ·(δ_des − δ) clipped.

        With the observer v_d is the crab feed-forward's speed (never below its turn floor).
        """
        lim = self._limits
        crab, v_des = self._schedule_speed(ref.speed_m_s, proj.curvature_1_m,
                                           proj.s_m - ref.s_m, self._speed_gain_1_s)
        v_des = min(max(v_des, lim.speed_min_m_s), lim.speed_max_m_s)
        self._v_cmd = v_des
        d_des = self._desired_steer(q, proj, ref, crab)
        d_des = min(max(d_des, -lim.steer_max_rad), lim.steer_max_rad)
        # the law's regulation, never below what the turn under slip needs
        v_des = max(self._regulated_speed(v_des), crab.speed_floor_m_s)
        v_des = min(max(v_des, lim.speed_min_m_s), lim.speed_max_m_s)
        delta = float(q[3])
        rate = self._steer_gain_1_s * (d_des - delta)
        v, rate, saturated = lim.clip_command(v_des, rate, delta, dt_s)
        self._applied(v, rate)
        return v, rate, saturated

    def _desired_steer(self, q: FloatArray, proj: Projection, ref: ReferenceSample,
                       crab: CrabFeedForward) -> float:
        """δ_des [rad] of the geometric law for state ``q`` (``crab``: the feed-forward)."""
        raise NotImplementedError

    def _regulated_speed(self, speed_m_s: float) -> float:
        """The speed after the law's regulation (none here) [m/s]."""
        return speed_m_s
