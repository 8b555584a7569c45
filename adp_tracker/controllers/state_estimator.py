"""The state the control laws use: the odometry filtered for its noise (ROS-free).

:class:`PoseEstimator` is a kinematic observer of the pose [x, y, θ] predicted with the command
actually applied, with the disturbances of the slip observer as states so that slip biases
nothing: a body-frame velocity slip (forward, left) [m/s] and a yaw-rate slip as a curvature
offset c [1/m] (θ̇ = v_x·(tan δ / L + c)). Its gains are the steady-state Kalman gains of
each channel (a double integrator: the measured quantity and its rate bias), from the noise
levels of ``estimator.*``:

- measurement: white odometry noise σ [m, rad] per sample at the control period T, a spectral
  density r = σ²·T;
- process: the white velocity error the kinematic model makes (``speed_noise_m_s_per_sqrt_s``
  along the heading, ``lateral_speed_noise_m_s_per_sqrt_s`` across it, default 0: a rolling
  wheel does not move sideways, what does is the lateral slip state;
  ``yaw_rate_noise_rad_s_per_sqrt_s``: q₁ = value²) and how fast the slip wanders (a random
  walk, ``slip_change_m_s_per_sqrt_s``, ``yaw_slip_change_rad_s_per_sqrt_s``: q₂ = value²).
  The position is corrected along and across the predicted heading with the gains of each.

Continuous steady-state Kalman filter of ẋ = b + w₁, ḃ = w₂, y = x + v:
k₂ = √(q₂/r), k₁ = √(q₁/r + 2·√(q₂/r)) (with q₁ = 0 a Butterworth pair of bandwidth
(q₂/r)^¼). The steering angle (an encoder, not the odometry) passes through. Zero noise (a
perfect odometry) or ``estimator.enabled: false`` passes the measurement through unchanged;
a position innovation larger than :data:`JUMP_M` (a reset of the odometry) restarts on the
measurement. See docs/controller.md, "Commands a drive can follow".
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from adp_tracker.controllers.api import FloatArray
from adp_tracker.core.angles import wrap_angle_exact
from adp_tracker.core.scalar import clamp
from adp_tracker.core.settings import CheckedSection, setting

__all__ = ['DETECT_RATIO', 'JUMP_M', 'EstimatorSettings', 'PoseEstimator', 'kalman_gains']

#: a larger position innovation is a jump of the odometry, not noise [m]
JUMP_M = 0.5
#: the yaw slip is learnt only above this forward speed [m/s] (a standing robot shows none)
_YAW_MIN_SPEED_M_S = 0.05
#: an innovation mean this many times its variance under the noise alone is a slip change
DETECT_RATIO = 9.0
#: a step longer than this is a gap: restart on the measurement [s]
_MAX_STEP_S = 1.0


@dataclass(frozen=True)
class EstimatorSettings(CheckedSection):
    """The pose estimator: the odometry's noise and how well the kinematic model predicts."""

    enabled: bool = setting(
        True, 'filter the odometry for its noise before the control law (every controller but '
        'paper_adp)')
    position_noise_m: float = setting(
        0.01, 'odometry position noise σ per sample (white; 0 = perfect: no filtering)', 'm',
        min_value=0.0, max_value=10.0)
    heading_noise_rad: float = setting(
        math.radians(0.2), 'odometry heading noise σ per sample (white; 0 = perfect)', 'rad',
        min_value=0.0, max_value=1.0)
    speed_noise_m_s_per_sqrt_s: float = setting(
        0.005, 'white velocity error of the kinematic prediction along the heading (drive, '
        'wheel radius)', 'm/s/sqrt(s)', min_value=0.0, max_value=10.0)
    lateral_speed_noise_m_s_per_sqrt_s: float = setting(
        0.0, 'white velocity error of the kinematic prediction across the heading (0: rolling '
        'wheels move only along it; the lateral slip is a state of its own)', 'm/s/sqrt(s)',
        min_value=0.0, max_value=10.0)
    slip_change_m_s_per_sqrt_s: float = setting(
        0.02, 'how fast the velocity slip wanders (random walk: σ of its change over 1 s)',
        'm/s/sqrt(s)', min_value=0.0, max_value=10.0, min_exclusive=True)
    yaw_rate_noise_rad_s_per_sqrt_s: float = setting(
        0.005, 'white yaw-rate error of the kinematic prediction', 'rad/s/sqrt(s)',
        min_value=0.0, max_value=10.0)
    yaw_slip_change_rad_s_per_sqrt_s: float = setting(
        0.02, 'how fast the yaw-rate slip wanders (random walk)', 'rad/s/sqrt(s)',
        min_value=0.0, max_value=10.0, min_exclusive=True)
    innovation_window_s: float = setting(
        0.5, 'time constant of the innovation mean that detects a slip change', 's',
        min_value=0.0, max_value=100.0, min_exclusive=True)
    adaptive_scale_max: float = setting(
        100.0, 'a detected slip change raises the slip random walk q₂ by up to this factor '
        '(1 = a fixed-gain filter)', '-', min_value=1.0, max_value=1e6)


def kalman_gains(noise_sigma: float, period_s: float, rate_noise: float,
                 bias_change: float) -> tuple[float, float]:
    """(k₁ [1/s], k₂ [1/s²]) of the steady-state Kalman filter of one channel (module doc).

    ``noise_sigma`` the measurement σ per sample at ``period_s``; ``rate_noise`` and
    ``bias_change`` the square roots of q₁, q₂. ``noise_sigma`` 0: (inf, inf).
    """
    r = noise_sigma * noise_sigma * period_s
    if r <= 0.0:
        return math.inf, math.inf
    k2 = bias_change / math.sqrt(r)
    return math.sqrt(rate_noise * rate_noise / r + 2.0 * k2), k2


class PoseEstimator:
    """The filtered pose [x, y, θ, δ] from the odometry and the applied command.

    :meth:`update` takes the measurement and the step; :meth:`command_applied` the command in
    force until the next one. ``slip_forward_m_s``, ``slip_left_m_s`` (body frame) and
    ``slip_curvature_1_m`` are its disturbance states.
    """

    def __init__(self, settings: EstimatorSettings, wheelbase_m: float, *,
                 slip_max_m_s: float = 1.0, steer_max_rad: float = math.inf,
                 jump_m: float = JUMP_M) -> None:
        self.settings = settings
        self._wheelbase_m = wheelbase_m
        self._slip_max_m_s = slip_max_m_s
        self._curvature_max_1_m = math.tan(min(steer_max_rad, 1.2)) / wheelbase_m
        self._jump_m = jump_m
        self._passthrough = not settings.enabled or (
            settings.position_noise_m == 0.0 and settings.heading_noise_rad == 0.0)
        self._gains_key = (math.nan, math.nan, math.nan)
        self._gains = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._q = np.zeros(4)
        self.reset()

    @property
    def detecting_slip_change(self) -> bool:
        """True while the position innovation says the slip changes (its random walk raised)."""
        return self.scale_position > 1.0

    @property
    def passthrough(self) -> bool:
        """True when the measurement is used unfiltered (disabled or perfect odometry)."""
        return self._passthrough

    def reset(self) -> None:
        """Forget the state: the next update starts on its measurement."""
        self._initialized = False
        self._x_m = self._y_m = self._theta_rad = 0.0
        self.slip_forward_m_s = self.slip_left_m_s = self.slip_curvature_1_m = 0.0
        self.last_speed_m_s = 0.0
        self._last_steer_rad = 0.0
        self._mean_x_m = self._mean_y_m = self._mean_theta_rad = 0.0   # innovation means
        #: the factor the slip random walks are raised by now (position, heading)
        self.scale_position = self.scale_heading = 1.0

    def command_applied(self, speed_m_s: float, steer_rate_rad_s: float) -> None:
        """The speed [m/s] in force until the next update (non-finite values are ignored)."""
        if math.isfinite(speed_m_s) and math.isfinite(steer_rate_rad_s):
            self.last_speed_m_s = float(speed_m_s)

    def _gains_for(self, dt_s: float) -> tuple[float, float, float, float, float, float]:
        """Per-step gains: position along / across the heading, heading (k₁·dt, k₂·dt each)."""
        key = (dt_s, self.scale_position, self.scale_heading)
        if key != self._gains_key:
            st = self.settings
            root_p, root_h = math.sqrt(key[1]), math.sqrt(key[2])
            k1p, k2p = kalman_gains(st.position_noise_m, dt_s,
                                    st.speed_noise_m_s_per_sqrt_s * root_p,
                                    st.slip_change_m_s_per_sqrt_s * root_p)
            k1l, k2l = kalman_gains(st.position_noise_m, dt_s,
                                    st.lateral_speed_noise_m_s_per_sqrt_s * root_p,
                                    st.slip_change_m_s_per_sqrt_s * root_p)
            k1h, k2h = kalman_gains(st.heading_noise_rad, dt_s,
                                    st.yaw_rate_noise_rad_s_per_sqrt_s * root_h,
                                    st.yaw_slip_change_rad_s_per_sqrt_s * root_h)
            # discrete: the share of the innovation taken per step at most 1, the bias gain
            # at most what settles it in one step
            top = 1.0 / dt_s
            self._gains = (clamp(k1p * dt_s, -math.inf, 1.0), clamp(k2p * dt_s, -math.inf, top),
                           clamp(k1l * dt_s, -math.inf, 1.0), clamp(k2l * dt_s, -math.inf, top),
                           clamp(k1h * dt_s, -math.inf, 1.0), clamp(k2h * dt_s, -math.inf, top))
            self._gains_key = key
        return self._gains

    def _adapt(self, rx: float, ry: float, r_th: float, dt_s: float) -> None:
        """Raise the slip random walks while the innovation mean is beyond the noise's.

        The mean m (time constant ``innovation_window_s``) of white innovations of σ has a
        variance σ²·a/(2 − a), a = dt/τ; the ratio ρ = m²/var (per axis) is about 1 under the
        noise alone, and a slip change the model does not know drives it up: q₂ is scaled by
        clip(ρ / :data:`DETECT_RATIO`, 1, ``adaptive_scale_max``).
        """
        st = self.settings
        if st.adaptive_scale_max <= 1.0:
            return
        a = dt_s / st.innovation_window_s
        a = 1.0 if 1.0 < a else a      # min(a, 1) without the builtin's cost
        self._mean_x_m += a * (rx - self._mean_x_m)
        self._mean_y_m += a * (ry - self._mean_y_m)
        self._mean_theta_rad += a * (r_th - self._mean_theta_rad)
        share = a / (2.0 - a)
        var_p = st.position_noise_m * st.position_noise_m * share
        var_h = st.heading_noise_rad * st.heading_noise_rad * share
        top = st.adaptive_scale_max
        if var_p > 0.0:
            rho = 0.5 * (self._mean_x_m ** 2 + self._mean_y_m ** 2) / var_p
            self.scale_position = clamp(rho / DETECT_RATIO, 1.0, top)
        if var_h > 0.0:
            rho = self._mean_theta_rad ** 2 / var_h
            self.scale_heading = clamp(rho / DETECT_RATIO, 1.0, top)

    def _restart(self, q: FloatArray) -> FloatArray:
        self._x_m, self._y_m, self._theta_rad = float(q[0]), float(q[1]), float(q[2])
        self._last_steer_rad = float(q[3])
        self._initialized = True
        return q

    def update(self, q: FloatArray, dt_s: float) -> FloatArray:
        """The filtered [x, y, θ, δ] for the measurement ``q`` after ``dt_s`` [s].

        The returned array is reused by the next call (copy it to keep it).
        """
        if self._passthrough:
            return q
        if not self._initialized or not 0.0 < dt_s <= _MAX_STEP_S:
            return self._restart(q)
        th = self._theta_rad
        c, s = math.cos(th), math.sin(th)
        vf = self.last_speed_m_s + self.slip_forward_m_s
        vl = self.slip_left_m_s
        x = self._x_m + dt_s * (vf * c - vl * s)
        y = self._y_m + dt_s * (vf * s + vl * c)
        rx, ry = float(q[0]) - x, float(q[1]) - y
        if rx * rx + ry * ry > self._jump_m * self._jump_m:
            return self._restart(q)
        theta = th + dt_s * vf * (math.tan(self._last_steer_rad) / self._wheelbase_m
                                  + self.slip_curvature_1_m)
        r_th = wrap_angle_exact(float(q[2]) - theta)
        self._adapt(rx, ry, r_th, dt_s)
        k1p, k2p, k1l, k2l, k1h, k2h = self._gains_for(dt_s)
        # the innovation along and across the predicted heading, each with its own gains
        r_fwd, r_left = c * rx + s * ry, -s * rx + c * ry
        d_fwd, d_left = k1p * r_fwd, k1l * r_left
        self._x_m = x + c * d_fwd - s * d_left
        self._y_m = y + s * d_fwd + c * d_left
        lim = self._slip_max_m_s
        self.slip_forward_m_s = clamp(self.slip_forward_m_s + k2p * r_fwd, -lim, lim)
        self.slip_left_m_s = clamp(self.slip_left_m_s + k2l * r_left, -lim, lim)
        self._theta_rad = wrap_angle_exact(theta + k1h * r_th)
        if abs(vf) > _YAW_MIN_SPEED_M_S:
            lim = self._curvature_max_1_m
            self.slip_curvature_1_m = clamp(self.slip_curvature_1_m + k2h * r_th / vf, -lim, lim)
        self._last_steer_rad = float(q[3])
        out = self._q
        theta_meas = float(q[2])   # the heading on the measurement's branch of the angle
        out[0], out[1], out[3] = self._x_m, self._y_m, q[3]
        out[2] = theta_meas + wrap_angle_exact(self._theta_rad - theta_meas)
        return out
