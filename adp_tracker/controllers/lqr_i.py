"""``lqr_i``: LQR steering with integral action on the cross-track error (ROS-free).

The textbook law on the linearized path-frame kinematics at speed v, state
x = [∫e_c dt, e_c, e_ψ, e_δ] (cross-track integral [m·s], cross-track [m], heading error
[rad], steering − feed-forward [rad]) and input u = δ̇ − δ̇_ff [rad/s]::

    ż = e_c,  ė_c = v·e_ψ,  ė_ψ = v/L·e_δ,  ė_δ = u,   u = −K(v)·x

K(v) solves the continuous Riccati equation with Q = ``lqr_i.q_diag``,
R = ``lqr_i.r_steer_rate`` on a grid of speeds (``lqr_i.schedule_step_m_s``, 2·step, … up to
the speed limit) and is interpolated at the commanded speed, clamped to the grid
(speed-scheduled gains). Anti-windup: the integral runs only while |e_c| <
``lqr_i.integral_window_m`` and the last steering rate was not clipped, and is clamped to
±``lqr_i.integral_max_m_s``. Feed-forward δ_ff = atan(L·κ), δ̇_ff = δ̇_d, or with
``lqr_i.slip_compensation='observer'`` the slip observer's crab feed-forward (then e_ψ is
measured from the crab heading). Speed: v = v_d − k_v·e_along within the limits.

Lag-aware design (``lqr_i.steer_lag_s`` τ > 0): the steering actuator is a first-order lag
behind the integrated rate command u_c (the wheel's rate r = (δ_set − δ)/τ, ṙ = (u_c − r)/τ),
so the state gains the wheel's steering-rate error x₅ = r − δ̇_ff and the model reads
ė_δ = x₅, ẋ₅ = (u − x₅)/τ with u = u_c − δ̇_ff (Q₅ = 0: the rate is no performance variable).
r is not measured: it is predicted from the rate commands actually applied (the exact
discretization of the lag over each period, r ← a·r + (1 − a)·u_c, a = exp(−T/τ)), an
actuator-state estimate in the spirit of a Smith predictor. A design on the ideal steering
(τ = 0, the default) against a lagging actuator loses its lower gain margin, which the rate
limit's saturation uses up.

Low-gain schedule (``lqr_i.low_gain_demand_max`` m > 0, default 4): the linear law on a chain
of integrators is only locally stable once the rate limit saturates it; far from the path
(a start 0.8 m off at 0.8 m/s) it falls into a growing steering oscillation. Each step then
uses the highest-gain design of a family with Q scaled down whose Lyapunov level set holds
the state and keeps |K·x| ≤ m·δ̇_max on it (``controllers/lqr_design.py``); the state it
judges is the deviation from the equilibrium the integral holds (e_ψ + K₀/K₂·z for the
heading, z itself left out), so a held slip is not "far". Near the path it is the nominal
design. See docs/comparison.md, "Why lqr_i was lost in the realistic case".
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from adp_tracker.controllers.api import FloatArray
from adp_tracker.controllers.config import ControllerConfig
from adp_tracker.controllers.lqr_design import LowGainSchedule, lqr_design
from adp_tracker.controllers.observed import ObservedController
from adp_tracker.core.angles import wrap_angle

if TYPE_CHECKING:
    from adp_tracker.path import Projection, ReferencePath, ReferenceSample

__all__ = ['LqrIController', 'lqr_gain']

#: top of the gain schedule without a speed limit [m/s]
_UNLIMITED_SCHEDULE_TOP_M_S = 5.0


def lqr_gain(speed_m_s: float, wheelbase_m: float, q_diag: tuple[float, ...],
             r_steer_rate: float, steer_lag_s: float = 0.0) -> FloatArray:
    """K of the continuous LQR of the integral-augmented model at v.

    Shape (4,) for an ideal steering (``steer_lag_s`` 0), (5,) with the steering actuator's
    lag τ [s] (the wheel's steering-rate error as the fifth state, see the module docstring).
    """
    return lqr_design(speed_m_s, wheelbase_m, q_diag, r_steer_rate, steer_lag_s)[0]


class LqrIController(ObservedController):
    """Speed-scheduled LQR with integral action and anti-windup (see the module docstring).

    ``integral_m_s`` is the cross-track integral [m·s]; ``schedule_m_s`` the speeds of the
    gain table and ``gains`` its rows; ``steer_rate_rad_s`` the wheel's predicted steering
    rate [rad/s] (0 without a modelled steering lag).
    """

    def __init__(self, config: ControllerConfig | None = None) -> None:
        config = config or ControllerConfig(controller='lqr_i')
        settings = config.lqr_i
        super().__init__(config, settings.slip_compensation)
        self._settings = settings
        top = config.model.limits.speed_max_m_s
        top = top if math.isfinite(top) and top > 0.0 else _UNLIMITED_SCHEDULE_TOP_M_S
        step = settings.schedule_step_m_s
        n = max(2, math.ceil(top / step - 1e-9))
        self.schedule_m_s = step * np.arange(1, n + 1, dtype=float)
        self._lag_s = settings.steer_lag_s
        self.gains = np.array([lqr_gain(float(v), config.model.wheelbase_m, settings.q_diag,
                                        settings.r_steer_rate, self._lag_s)
                               for v in self.schedule_m_s])
        rate_max = config.model.limits.steer_rate_max_rad_s
        self.low_gain = (LowGainSchedule(self.schedule_m_s, config.model.wheelbase_m,
                                         settings.q_diag, settings.r_steer_rate, self._lag_s,
                                         rate_max)
                         if self._lag_s > 0.0 and 0.0 < rate_max < math.inf else None)
        self.integral_m_s = 0.0
        self.steer_rate_rad_s = 0.0
        self._rate_sent = 0.0     # the steering rate applied over the last period [rad/s]
        self._last_saturated = False
        self._x = np.zeros(self.gains.shape[1])
        self._xt = np.zeros(self.gains.shape[1])

    def set_path(self, path: ReferencePath) -> None:
        """Track ``path`` from now on (the integral restarts at zero)."""
        super().set_path(path)
        self.integral_m_s = 0.0
        self._last_saturated = False

    def _reset_state(self) -> None:
        super()._reset_state()
        self.integral_m_s = 0.0
        self._last_saturated = False
        self.steer_rate_rad_s = self._rate_sent = 0.0

    def command_applied(self, speed_m_s: float, steer_rate_rad_s: float) -> None:
        """The command actually sent: the steering-rate prediction integrates it."""
        super().command_applied(speed_m_s, steer_rate_rad_s)
        if math.isfinite(steer_rate_rad_s):
            self._rate_sent = steer_rate_rad_s

    def _observe(self, q: FloatArray, dt_s: float) -> None:
        super()._observe(q, dt_s)
        if self._lag_s > 0.0 and dt_s > 0.0:   # the lag over the period just ended
            a = math.exp(-dt_s / self._lag_s)
            self.steer_rate_rad_s = a * self.steer_rate_rad_s + (1.0 - a) * self._rate_sent

    def _on_finished(self) -> None:
        super()._on_finished()
        self._rate_sent = 0.0

    def gain(self, speed_m_s: float) -> FloatArray:
        """K at ``speed_m_s``, interpolated in the schedule (clamped to its ends)."""
        v = self.schedule_m_s
        pos = min(max((abs(speed_m_s) - float(v[0])) / (float(v[1]) - float(v[0])), 0.0),
                  len(v) - 1.0)
        k = min(int(pos), len(v) - 2)
        frac = pos - k
        return np.asarray((1.0 - frac) * self.gains[k] + frac * self.gains[k + 1], dtype=float)

    def _command(self, t_s: float, q: FloatArray, dt_s: float, ref: ReferenceSample,
                 proj: Projection, errors: FloatArray) -> tuple[float, float, bool]:
        settings, lim = self._settings, self._limits
        crab, v_des = self._schedule_speed(ref.speed_m_s, proj.curvature_1_m,
                                           proj.s_m - ref.s_m, settings.speed_gain_1_s,
                                           float(ref.q_dot[3]))
        v_des = min(max(v_des, lim.speed_min_m_s), lim.speed_max_m_s)
        e_c = proj.cross_track_m
        if (dt_s > 0.0 and not self._last_saturated
                and abs(e_c) < settings.integral_window_m):
            cap = settings.integral_max_m_s
            self.integral_m_s = min(max(self.integral_m_s + e_c * dt_s, -cap), cap)
        delta = float(q[3])
        x = self._x
        x[0] = self.integral_m_s
        x[1] = e_c
        x[2] = wrap_angle(wrap_angle(float(q[2]) - proj.heading_rad) - crab.crab_rad)
        x[3] = delta - crab.steer_rad
        if len(x) == 5:
            x[4] = self.steer_rate_rad_s - crab.steer_rate_rad_s
        k = self.gain(v_des)
        if self.low_gain is not None:
            # the deviation from the equilibrium the integral holds (the heading offset
            # K₀·z/K₂ that balances a slip) decides the design; K·x̃ = K·x at ε = 1
            xt = self._xt
            xt[:] = x
            xt[2] += k[0] / k[2] * x[0]
            xt[0] = 0.0
            k, x = self.low_gain.gain(v_des, xt), xt
        rate_des = crab.steer_rate_rad_s - float(np.dot(k, x))
        if not math.isfinite(rate_des):
            rate_des = 0.0
        v, rate, saturated = lim.clip_command(v_des, rate_des, delta, dt_s)
        self._last_saturated = rate != rate_des   # the steering (not the speed) was clipped
        self._applied(v, rate)
        self._rate_sent = rate
        return v, rate, saturated
