"""Online slip estimate of the robust formulation: a disturbance observer on the odometry.

ROS-free. Three channels, each a 2nd-order observer (bandwidth ω: gains 2ω, ω²) on a
measured quantity, predicted with the last applied command plus the estimate:

- velocity slip (forward, left) [m/s] from the position: held constant in the body frame
  (``frame='body'``: slip that turns with the robot, the lateral and sideslip kinds) or in
  the world frame (``frame='world'``: a drift that keeps its direction, e.g. down a slope);
  read in the body frame either way (``slip_forward_m_s``, ``slip_left_m_s``);
- yaw slip from the heading: θ̇ = v_x·(tan δ / L + c) with a curvature offset c [1/m]
  (``slip_curvature_1_m``), the yaw a rolling robot's sideslip adds in proportion to its
  speed (slip angle β: c = −tan β / L); learnt only while |v_x| > 5 cm/s (a standing
  robot shows none) and only when the wheelbase is given;
- steering-rate slip δ̇ = u₂ + d_δ [rad/s] from the steering angle.

The position and yaw channels run at ``slip_observer_bandwidth_rad_s`` ω₀, or faster where the
odometry's declared noise allows (``odometry``: the estimator's noise model, issue 24): a slip
that changes as fast as the robot turns (config/paper.yaml's D) needs an observer well above
the heading loop's bandwidth, and only the odometry's noise is a reason to stay slow. At the
control period T the bandwidth is ω = max(ω₀, min(ω_K, ``slip_observer_bandwidth_max_rad_s``,
1/(2T))) with ω_K the steady-state Kalman bandwidth of the slip channels (the estimator's,
:func:`~adp_tracker.controllers.state_estimator.kalman_gains`: (q²/(σ²T))^¼ for the noise σ
per sample and the slip random walk q, the lower of position and heading), and 1/(2T) where
the position gain 2ωT reaches 1. The default noise (1 cm, 0.2° at 50 Hz: ω_K = 3.8 rad/s)
keeps ω₀; a perfect odometry (σ = 0) runs at the top bandwidth.

A position jump larger than ``jump_m`` (odometry reset, relocalization) re-initializes the
predictions on the measurement and keeps the estimates.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from adp_tracker.controllers.state_estimator import kalman_gains
from adp_tracker.core.angles import wrap_angle_exact
from adp_tracker.core.scalar import clamp

if TYPE_CHECKING:
    from adp_tracker.controllers.config import RobustSettings
    from adp_tracker.controllers.state_estimator import EstimatorSettings

__all__ = ['OBSERVER_FRAMES', 'SlipObserver']

#: where the velocity slip is held constant
OBSERVER_FRAMES = ('body', 'world')
#: bound of the steering-rate disturbance without a steering-rate limit [rad/s]
_STEER_SLIP_MAX_UNLIMITED_RAD_S = 10.0
#: the yaw slip is learnt only above this forward speed over ground [m/s]
_YAW_MIN_SPEED_M_S = 0.05
#: a larger position innovation is a jump of the odometry, not slip [m]
JUMP_M = 0.5


class SlipObserver:
    """Velocity, yaw and steering-rate slip from the odometry and the applied command.

    Read ``slip_forward_m_s``, ``slip_left_m_s`` (body frame), ``slip_curvature_1_m`` and
    ``slip_steer_rate_rad_s``. ``wheelbase_m`` None switches the yaw channel off (c = 0);
    ``steer_max_rad`` bounds |c| by tan(δmax)/L. ``odometry``: the odometry's noise model
    (the estimator's settings; None: always ``slip_observer_bandwidth_rad_s``);
    ``bandwidth_rad_s`` is the position channel's bandwidth at the last step.
    """

    def __init__(self, settings: RobustSettings, steer_rate_max_rad_s: float, *,
                 wheelbase_m: float | None = None, steer_max_rad: float = math.inf,
                 frame: str = 'body', jump_m: float = JUMP_M,
                 odometry: EstimatorSettings | None = None) -> None:
        if frame not in OBSERVER_FRAMES:
            raise ValueError(f'frame: must be one of {list(OBSERVER_FRAMES)}, got {frame!r}')
        self._bandwidth_min_rad_s = settings.slip_observer_bandwidth_rad_s
        self._bandwidth_max_rad_s = settings.slip_observer_bandwidth_max_rad_s
        self._odometry = odometry
        self._bandwidth_dt_s = math.nan          # the step the bandwidth was derived for
        self.bandwidth_rad_s = self._bandwidth_min_rad_s
        self._steer_bandwidth_rad_s = settings.steer_observer_bandwidth_rad_s
        self._slip_max_m_s = settings.slip_max_m_s
        self._steer_slip_max_rad_s = (2.0 * steer_rate_max_rad_s
                                      if math.isfinite(steer_rate_max_rad_s)
                                      else _STEER_SLIP_MAX_UNLIMITED_RAD_S)
        self._wheelbase_m = wheelbase_m
        self._curvature_max_1_m = 0.0 if wheelbase_m is None else (
            math.tan(min(steer_max_rad, 1.2)) / wheelbase_m)
        self._world = frame == 'world'
        self._jump_m = jump_m
        self.reset()

    def bandwidth_for(self, dt_s: float) -> float:
        """Bandwidth [rad/s] of the position and yaw channels at the step ``dt_s`` [s]."""
        low, odometry = self._bandwidth_min_rad_s, self._odometry
        if odometry is None or not dt_s > 0.0:
            return low
        k2_pos = kalman_gains(odometry.position_noise_m, dt_s, 0.0,
                              odometry.slip_change_m_s_per_sqrt_s)[1]
        k2_yaw = kalman_gains(odometry.heading_noise_rad, dt_s, 0.0,
                              odometry.yaw_slip_change_rad_s_per_sqrt_s)[1]
        allowed = min(math.sqrt(min(k2_pos, k2_yaw)), self._bandwidth_max_rad_s, 0.5 / dt_s)
        return max(low, allowed)

    def reset(self) -> None:
        """Estimates to zero; the next update re-initializes on the measurement."""
        self._initialized = False
        self._x_m = self._y_m = 0.0          # observer position [m]
        self._theta_rad = 0.0                # observer heading [rad]
        self._steer_rad = 0.0                # observer steering angle [rad]
        self._wx_m_s = self._wy_m_s = 0.0    # world-frame slip (frame 'world') [m/s]
        self.slip_forward_m_s = 0.0
        self.slip_left_m_s = 0.0
        self.slip_curvature_1_m = 0.0
        self.slip_steer_rate_rad_s = 0.0
        self.last_speed_m_s = 0.0            # the command applied since the last update
        self.last_steer_rate_rad_s = 0.0
        self._last_theta_rad = 0.0
        self._last_steer_rad = 0.0

    def adopt_velocity_slip(self, forward_m_s: float, left_m_s: float) -> None:
        """Take (forward, left) [m/s], body frame at the last heading, as the velocity slip.

        For an estimate known to be better now (a slip change another observer detected);
        bounded by ``slip_max_m_s``, ignored when not finite.
        """
        if not (math.isfinite(forward_m_s) and math.isfinite(left_m_s)):
            return
        lim = self._slip_max_m_s
        fwd, left = clamp(forward_m_s, -lim, lim), clamp(left_m_s, -lim, lim)
        self.slip_forward_m_s, self.slip_left_m_s = fwd, left
        if self._world:
            c, s = math.cos(self._last_theta_rad), math.sin(self._last_theta_rad)
            self._wx_m_s, self._wy_m_s = c * fwd - s * left, s * fwd + c * left

    def command_applied(self, speed_m_s: float, steer_rate_rad_s: float) -> None:
        """The command in force until the next update (non-finite values are ignored)."""
        if math.isfinite(speed_m_s) and math.isfinite(steer_rate_rad_s):
            self.last_speed_m_s = float(speed_m_s)
            self.last_steer_rate_rad_s = float(steer_rate_rad_s)

    def _restart(self, x_m: float, y_m: float, theta_rad: float, steer_rad: float) -> None:
        self._x_m, self._y_m, self._steer_rad = x_m, y_m, steer_rad
        self._theta_rad = self._last_theta_rad = theta_rad
        self._last_steer_rad = steer_rad
        self._initialized = True

    def update(self, x_m: float, y_m: float, theta_rad: float, steer_rad: float,
               dt_s: float) -> None:
        """Predict over ``dt_s`` with the last command and correct with the measured pose."""
        if not self._initialized or dt_s <= 0.0 or dt_s > 1.0:
            self._restart(x_m, y_m, theta_rad, steer_rad)
            return
        th = self._last_theta_rad
        c, s = math.cos(th), math.sin(th)
        vf = self.last_speed_m_s + self.slip_forward_m_s
        vl = self.slip_left_m_s
        self._x_m += dt_s * (vf * c - vl * s)
        self._y_m += dt_s * (vf * s + vl * c)
        rx, ry = x_m - self._x_m, y_m - self._y_m
        if rx * rx + ry * ry > self._jump_m * self._jump_m:
            self._restart(x_m, y_m, theta_rad, steer_rad)
            return
        if dt_s != self._bandwidth_dt_s:   # the bandwidth is set by the step: cache it
            self._bandwidth_dt_s = dt_s
            self.bandwidth_rad_s = self.bandwidth_for(dt_s)
        w = self.bandwidth_rad_s
        k1 = 2.0 * w * dt_s
        k1 = 1.0 if 1.0 < k1 else k1   # min(k1, 1) without the builtin's cost
        k2 = w * w * dt_s
        self._x_m += k1 * rx
        self._y_m += k1 * ry
        c, s = math.cos(theta_rad), math.sin(theta_rad)
        lim = self._slip_max_m_s
        if self._world:
            self._wx_m_s = clamp(self._wx_m_s + k2 * rx, -lim, lim)
            self._wy_m_s = clamp(self._wy_m_s + k2 * ry, -lim, lim)
            self.slip_forward_m_s = c * self._wx_m_s + s * self._wy_m_s
            self.slip_left_m_s = -s * self._wx_m_s + c * self._wy_m_s
        else:
            self.slip_forward_m_s = clamp(self.slip_forward_m_s + k2 * (c * rx + s * ry),
                                          -lim, lim)
            self.slip_left_m_s = clamp(self.slip_left_m_s + k2 * (-s * rx + c * ry), -lim, lim)
        wheelbase = self._wheelbase_m
        if wheelbase is not None:   # yaw: θ̇ = v_x·(tan δ / L + c), c learnt while rolling
            self._theta_rad += dt_s * vf * (math.tan(self._last_steer_rad) / wheelbase
                                            + self.slip_curvature_1_m)
            r = wrap_angle_exact(theta_rad - self._theta_rad)
            self._theta_rad += k1 * r
            if abs(vf) > _YAW_MIN_SPEED_M_S:
                lim = self._curvature_max_1_m
                self.slip_curvature_1_m = clamp(self.slip_curvature_1_m + k2 * r / vf, -lim, lim)
        self._last_theta_rad = theta_rad
        self._last_steer_rad = steer_rad
        # steering: δ̇ = u₂ + d_δ
        ws = self._steer_bandwidth_rad_s
        self._steer_rad += dt_s * (self.last_steer_rate_rad_s + self.slip_steer_rate_rad_s)
        rd = steer_rad - self._steer_rad
        k1_steer = 2.0 * ws * dt_s
        self._steer_rad += (1.0 if 1.0 < k1_steer else k1_steer) * rd
        lim_rate = self._steer_slip_max_rad_s
        self.slip_steer_rate_rad_s = clamp(self.slip_steer_rate_rad_s + ws * ws * dt_s * rd,
                                           -lim_rate, lim_rate)
