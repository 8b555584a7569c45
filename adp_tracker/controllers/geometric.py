"""What pure pursuit and Stanley share: the schedule-keeping speed and the steering servo.

ROS-free. Both compute a desired steering angle δ_des from the path geometry and, because the
input is the steering RATE, servo the steering to it: δ̇ = k_δ·(δ_des − δ), clipped by the
actuator limits. Speed follows the reference time schedule: v = v_d(t) − k_v·(along-track
error), so they keep the same schedule as the ADP controllers (the errors are comparable).
Neither has an integral or slip model: under a constant lateral slip both settle with a
steady offset (see docs/reference.md for the measured numbers).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

from adp_tracker.controllers.api import FloatArray
from adp_tracker.controllers.base import ControllerBase
from adp_tracker.controllers.config import ControllerConfig

if TYPE_CHECKING:
    from adp_tracker.path import Projection, ReferencePath, ReferenceSample

__all__ = ['GeometricController']


class GeometricController(ControllerBase):
    """A geometric law (:meth:`_desired_steer`) with the speed schedule and steering servo."""

    finish_latches: ClassVar[bool] = True

    def __init__(self, config: ControllerConfig) -> None:
        super().__init__(config)
        self._limits = config.model.limits
        self._wheelbase_m = config.model.wheelbase_m
        self._steer_gain_1_s = config.geometric.steer_gain_1_s
        self._speed_gain_1_s = config.geometric.speed_gain_1_s
        self._v_cmd = 0.0   # the speed commanded last (Stanley's softening uses it)

    def _reset_state(self) -> None:
        self._v_cmd = 0.0

    def _on_finished(self) -> None:
        self._v_cmd = 0.0

    def _tracked_path(self) -> ReferencePath:
        path = self._path
        if path is None:   # _command runs only with a path
            raise RuntimeError('no path')
        return path

    def _command(self, t_s: float, q: FloatArray, dt_s: float, ref: ReferenceSample,
                 proj: Projection, errors: FloatArray) -> tuple[float, float, bool]:
        """Speed v = v_d − k_v·e_along within the limits; δ̇ = k_δ·(δ_des − δ) clipped."""
        lim = self._limits
        v_des = ref.speed_m_s - self._speed_gain_1_s * (proj.s_m - ref.s_m)
        v_des = min(max(v_des, lim.speed_min_m_s), lim.speed_max_m_s)
        self._v_cmd = v_des
        d_des = self._desired_steer(q, proj, ref)
        d_des = min(max(d_des, -lim.steer_max_rad), lim.steer_max_rad)
        delta = float(q[3])
        rate = self._steer_gain_1_s * (d_des - delta)
        return lim.clip_command(v_des, rate, delta, dt_s)

    def _desired_steer(self, q: FloatArray, proj: Projection, ref: ReferenceSample) -> float:
        """δ_des [rad] of the geometric law for state ``q``."""
        raise NotImplementedError
