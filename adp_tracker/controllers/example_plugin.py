"""The example controller of one's own (docs/plugins.md), shipped and tested with the package.

    ros2 run adp_tracker batch --set \
        controller.controller=adp_tracker.controllers.example_plugin:HeadingPursuit \
        --set controller.plugin.heading_gain=2.0

:class:`HeadingPursuit` is a proportional heading-and-cross-track law on the rear axle at the
reference speed. It subclasses :class:`~adp_tracker.controllers.base.ControllerBase`, so it
writes only the law (``_command``): the projection on the path, the errors, the no-path and
end-of-path handling, the approach manoeuvre and the blocked-robot watch are the base's, as
for every built-in controller. Its gains are its ``Settings`` (``plugin.*``): validated,
declared as the controller node's parameters, settable in a scenario.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import TYPE_CHECKING, ClassVar

from adp_tracker.controllers.base import ControllerBase
from adp_tracker.controllers.plugins import PluginSettings
from adp_tracker.core.angles import wrap_angle
from adp_tracker.core.settings import setting

if TYPE_CHECKING:
    from adp_tracker.controllers.api import FloatArray
    from adp_tracker.controllers.config import ControllerConfig
    from adp_tracker.path import Projection, ReferenceSample

__all__ = ['HeadingPursuit', 'HeadingPursuitSettings']

#: the speed below which the cross-track term is not divided by the speed [m/s]
_MIN_SPEED_M_S = 0.05


@dataclass(frozen=True)
class HeadingPursuitSettings(PluginSettings):
    """The gains of :class:`HeadingPursuit` (``plugin.*``)."""

    heading_gain: float = setting(1.5, 'heading gain k_ψ of δ_des', '-', min_value=0.0,
                                  finite=True)
    cross_track_gain_1_m: float = setting(1.0, 'cross-track gain k_e of atan(k_e·e/v)', '1/m',
                                          min_value=0.0, finite=True)
    steer_gain_1_s: float = setting(5.0, 'steering-angle loop gain k_δ: δ̇ = k_δ·(δ_des − δ)',
                                    '1/s', min_value=0.0, min_exclusive=True, finite=True)


class HeadingPursuit(ControllerBase):
    """δ_des = atan(L·κ) − k_ψ·ψ − atan(k_e·e / v); δ̇ = k_δ·(δ_des − δ); v = v_d."""

    Settings: ClassVar[type[HeadingPursuitSettings]] = HeadingPursuitSettings
    #: once finished, stay so until a new path (as the geometric baselines)
    finish_latches: ClassVar[bool] = True

    def __init__(self, config: ControllerConfig) -> None:
        super().__init__(config)
        settings = config.plugin
        assert isinstance(settings, HeadingPursuitSettings)  # ControllerConfig ensures it
        self.settings = settings

    def _command(self, t_s: float, q: FloatArray, dt_s: float, ref: ReferenceSample,
                 proj: Projection, errors: FloatArray) -> tuple[float, float, bool]:
        """The law within the model's limits: (v [m/s], δ̇ [rad/s], clipped)."""
        model, gains = self.config.model, self.settings
        limits = model.limits
        speed = max(ref.speed_m_s, _MIN_SPEED_M_S)
        psi = wrap_angle(float(q[2]) - proj.heading_rad)
        delta_des = (math.atan(model.wheelbase_m * proj.curvature_1_m)
                     - gains.heading_gain * psi
                     - math.atan(gains.cross_track_gain_1_m * proj.cross_track_m / speed))
        delta_des = min(max(delta_des, -limits.steer_max_rad), limits.steer_max_rad)
        rate = gains.steer_gain_1_s * (delta_des - float(q[3]))
        return limits.clip_command(speed, rate, float(q[3]), dt_s)
