"""Online slip estimate of the robust formulation: a disturbance observer on the odometry.

ROS-free. Body-frame velocity slip (forward, left) [m/s] and a steering-rate disturbance
[rad/s]: the position is predicted with the last applied command plus the slip estimate and
corrected with the odometry innovation (2nd-order observer of bandwidth ω: gains 2ω, ω²);
the steering channel δ̇ = u₂ + d_δ likewise.
"""

from __future__ import annotations

import math

from adp_tracker.controllers.config import RobustSettings

__all__ = ['SlipObserver']

#: bound of the steering-rate disturbance without a steering-rate limit [rad/s]
_STEER_SLIP_MAX_UNLIMITED_RAD_S = 10.0


class SlipObserver:
    """Velocity and steering-rate slip from the odometry and the applied command.

    Read ``slip_forward_m_s``, ``slip_left_m_s`` (body frame) and ``slip_steer_rate_rad_s``.
    """

    def __init__(self, settings: RobustSettings, steer_rate_max_rad_s: float) -> None:
        self._bandwidth_rad_s = settings.slip_observer_bandwidth_rad_s
        self._steer_bandwidth_rad_s = settings.steer_observer_bandwidth_rad_s
        self._slip_max_m_s = settings.slip_max_m_s
        self._steer_slip_max_rad_s = (2.0 * steer_rate_max_rad_s
                                      if math.isfinite(steer_rate_max_rad_s)
                                      else _STEER_SLIP_MAX_UNLIMITED_RAD_S)
        self.reset()

    def reset(self) -> None:
        """Estimates to zero; the next update re-initializes on the measurement."""
        self._initialized = False
        self._x_m = self._y_m = 0.0          # observer position [m]
        self._steer_rad = 0.0                # observer steering angle [rad]
        self.slip_forward_m_s = 0.0
        self.slip_left_m_s = 0.0
        self.slip_steer_rate_rad_s = 0.0
        self.last_speed_m_s = 0.0            # the command applied since the last update
        self.last_steer_rate_rad_s = 0.0
        self._last_theta_rad = 0.0

    def command_applied(self, speed_m_s: float, steer_rate_rad_s: float) -> None:
        """The command in force until the next update (non-finite values are ignored)."""
        if math.isfinite(speed_m_s) and math.isfinite(steer_rate_rad_s):
            self.last_speed_m_s = float(speed_m_s)
            self.last_steer_rate_rad_s = float(steer_rate_rad_s)

    def update(self, x_m: float, y_m: float, theta_rad: float, steer_rad: float,
               dt_s: float) -> None:
        """Predict over ``dt_s`` with the last command and correct with the measured pose."""
        if not self._initialized or dt_s <= 0.0 or dt_s > 1.0:
            self._x_m, self._y_m, self._steer_rad = x_m, y_m, steer_rad
            self._last_theta_rad = theta_rad
            self._initialized = True
            return
        th = self._last_theta_rad
        c, s = math.cos(th), math.sin(th)
        vf = self.last_speed_m_s + self.slip_forward_m_s
        vl = self.slip_left_m_s
        self._x_m += dt_s * (vf * c - vl * s)
        self._y_m += dt_s * (vf * s + vl * c)
        rx, ry = x_m - self._x_m, y_m - self._y_m
        w = self._bandwidth_rad_s
        k1 = min(2.0 * w * dt_s, 1.0)
        k2 = w * w * dt_s
        self._x_m += k1 * rx
        self._y_m += k1 * ry
        c, s = math.cos(theta_rad), math.sin(theta_rad)
        lim = self._slip_max_m_s
        self.slip_forward_m_s = min(max(self.slip_forward_m_s + k2 * (c * rx + s * ry), -lim),
                                    lim)
        self.slip_left_m_s = min(max(self.slip_left_m_s + k2 * (-s * rx + c * ry), -lim), lim)
        # steering channel: δ̇ = u₂ + d_δ
        ws = self._steer_bandwidth_rad_s
        self._steer_rad += dt_s * (self.last_steer_rate_rad_s + self.slip_steer_rate_rad_s)
        rd = steer_rad - self._steer_rad
        self._steer_rad += min(2.0 * ws * dt_s, 1.0) * rd
        lim_rate = self._steer_slip_max_rad_s
        self.slip_steer_rate_rad_s = min(max(self.slip_steer_rate_rad_s + ws * ws * dt_s * rd,
                                             -lim_rate), lim_rate)
        self._last_theta_rad = theta_rad
