"""A controller of one's own, loaded as ``controller: "plugin_controller:HeadingPursuit"``.

The example of docs/plugins.md, kept runnable: every test that loads a plugin uses it. It
steers the front wheels toward the path heading corrected by the cross-track error (a
proportional law on the rear axle) at the reference speed, within the robot's limits.
"""

from __future__ import annotations

import math

import numpy as np

from adp_tracker.angles import wrap_angle
from adp_tracker.controllers import ControllerConfig, ControlOutput
from adp_tracker.path import ReferencePath, tracking_errors


class HeadingPursuit:
    """δ_des = atan(L·κ) − k_ψ·ψ − atan(k_e·e / v); δ̇ = k_δ·(δ_des − δ); v = v_d."""

    weight_labels: tuple[str, ...] = ()        # no critic
    n_weight_resets = 0
    last_reset_reason = ''

    def __init__(self, config: ControllerConfig) -> None:
        self.model = config.model              # wheelbase and actuator limits of the robot
        self.path: ReferencePath | None = None
        self._hint: float | None = None

    def set_path(self, path: ReferencePath) -> None:
        self.path, self._hint = path, None

    def reset(self) -> None:
        self._hint = None

    def set_adaptation(self, enabled: bool) -> None:
        """No critic: nothing to freeze."""

    def command_applied(self, speed_m_s: float, steer_rate_rad_s: float) -> None:
        """No estimator integrates the command."""

    def step(self, t_s: float, q: np.ndarray, dt_s: float) -> ControlOutput:
        if self.path is None:
            return ControlOutput(0.0, 0.0, 'no_path', np.full(7, np.nan))
        ref = self.path.sample(t_s)
        proj = self.path.project(q[0], q[1], q[2], self._hint)
        self._hint = proj.s_m
        errors = tracking_errors(q, ref, proj)
        if t_s > self.path.t_end_s and proj.s_m >= self.path.length_m - 0.1:
            return ControlOutput(0.0, 0.0, 'finished', errors)
        limits, wheelbase = self.model.limits, self.model.wheelbase_m
        speed = max(ref.speed_m_s, 0.05)
        psi = wrap_angle(float(q[2]) - proj.heading_rad)
        delta_des = (math.atan(wheelbase * proj.curvature_1_m) - 1.5 * psi
                     - math.atan(1.0 * proj.cross_track_m / speed))
        delta_des = min(max(delta_des, -limits.steer_max_rad), limits.steer_max_rad)
        v, rate, clipped = limits.clip_command(speed, 5.0 * (delta_des - float(q[3])),
                                               float(q[3]), dt_s)
        return ControlOutput(v, rate, 'saturated' if clipped else 'tracking', errors, clipped)
