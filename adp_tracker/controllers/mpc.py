"""``mpc``: linear time-varying model predictive control with OSQP (ROS-free).

Every control period: predict the path-frame error state x = [e_s, e_c, ψ, δ] (along-track,
cross-track [m], heading relative to the path tangent, steering [rad]) over
``mpc.horizon_s`` in steps of ``mpc.step_s`` with the Ackermann kinematics and the slip
observer's estimate as a known disturbance (body-frame d_fwd, d_left [m/s], steering-rate
d_δ [rad/s]; ``mpc.slip_compensation='none'`` sets them to 0)::

    ṡ = ((v + d_fwd)·cos ψ − d_left·sin ψ) / (1 − κ(s)·e_c),   ė_s = ṡ − v_d(t)
    ė_c = (v + d_fwd)·sin ψ + d_left·cos ψ
    ψ̇ = (v + d_fwd)·tan δ / L − κ(s)·ṡ,                       δ̇ = u_δ + d_δ

linearize it along the previous plan shifted to now (the first time: the crab feed-forward),
and solve one sparse QP (:mod:`~adp_tracker.controllers.mpc_qp`): tracking the crab
feed-forward (cross-track 0, heading = crab angle, steering and inputs = feed-forward) with
the speed, steering angle and steering rate limits as hard constraints. The first input is
applied (clipped to the limits, as every controller's command is).

A solver failure or timeout (``mpc.solver_time_limit_s``, ``mpc.solver_max_iterations``)
never raises: the command is the previous plan's input for this time (stop once it is used
up), the output status is :data:`STATUS_SOLVER_FALLBACK` and ``n_solver_failures`` counts it.
"""

from __future__ import annotations

from dataclasses import replace
import math
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from adp_tracker.controllers.api import (
    STATUS_SATURATED,
    STATUS_TRACKING,
    ControlOutput,
    FloatArray,
)
from adp_tracker.controllers.config import ControllerConfig
from adp_tracker.controllers.mpc_qp import N_INPUTS, N_STATES, LtvQp, QpResult
from adp_tracker.controllers.observed import ObservedController
from adp_tracker.core.angles import wrap_angle
from adp_tracker.core.statuses import STATUS_SOLVER_FALLBACK

if TYPE_CHECKING:
    from adp_tracker.path import Projection, ReferencePath, ReferenceSample

__all__ = ['STATUS_SOLVER_FALLBACK', 'MpcController']

_DENOM_MIN = 0.1        # floor of 1 − κ·e_c, as robust_adp
#: the nominal speed of the linearization is at least this share of the feed-forward speed
_NOMINAL_SPEED_SHARE = 0.5


class MpcController(ObservedController):
    """LTV-MPC on the path-frame kinematics with slip (see the module docstring).

    ``qp`` replaces the solver (tests). Attributes: ``n_solver_failures``,
    ``last_solver_status`` (OSQP's status of the last solve), ``last_iterations``,
    ``plan_u`` (the last plan's inputs, (N, 2): speed [m/s], steering rate [rad/s]) and
    ``plan_t_s`` (its start time, None before the first solve).
    """

    finish_latches: ClassVar[bool] = True

    def __init__(self, config: ControllerConfig | None = None, qp: LtvQp | None = None) -> None:
        config = config or ControllerConfig(controller='mpc')
        settings = config.mpc
        super().__init__(config, settings.slip_compensation)
        self.n_horizon = int(round(settings.horizon_s / settings.step_s))
        self.step_s = settings.step_s
        self._qp = qp or LtvQp(self.n_horizon, settings.q_diag, settings.r_diag,
                               settings.terminal_weight, int(settings.solver_max_iterations),
                               settings.solver_time_limit_s)
        self.plan_u = np.zeros((self.n_horizon, N_INPUTS))
        self.plan_t_s: float | None = None
        self.n_solver_failures = 0
        self.last_solver_status = ''
        self.last_iterations = 0
        self._fallback = False
        #: the speed last sent [m/s] (None before the first): the drive's speed-up funnel
        self._last_speed_m_s: float | None = None
        n = self.n_horizon
        self._x_bar = np.zeros((n + 1, N_STATES))
        self._x_ref = np.zeros((n + 1, N_STATES))
        self._u_ref = np.zeros((n, N_INPUTS))
        self._kappa = np.zeros(n)

    def set_path(self, path: ReferencePath) -> None:
        """Track ``path`` from now on (the plan is dropped)."""
        super().set_path(path)
        self.plan_t_s = None

    def _reset_state(self) -> None:
        super()._reset_state()
        self.plan_t_s = None
        self._last_speed_m_s = None
        self.n_solver_failures = 0
        self.last_solver_status = ''

    def step(self, t_s: float, q: FloatArray, dt_s: float) -> ControlOutput:
        """As :meth:`ControllerBase.step`; status ``solver_fallback`` when the QP failed."""
        self._fallback = False
        out = super().step(t_s, q, dt_s)
        if self._fallback and out.status in (STATUS_TRACKING, STATUS_SATURATED):
            return replace(out, status=STATUS_SOLVER_FALLBACK)
        return out

    # --- the step ---------------------------------------------------------------------
    def _command(self, t_s: float, q: FloatArray, dt_s: float, ref: ReferenceSample,
                 proj: Projection, errors: FloatArray) -> tuple[float, float, bool]:
        path = self._path
        if path is None:   # _command runs only with a path
            raise RuntimeError('no path')
        n, h = self.n_horizon, self.step_s
        refs = [ref] + [path.sample(t_s + k * h) for k in range(1, n + 1)]
        s_ref = np.array([r.s_m for r in refs])
        v_ref = np.diff(s_ref) / h
        x, y, theta, delta = q.tolist()
        hp = proj.heading_rad
        ch, sh = math.cos(hp), math.sin(hp)
        dx, dy = x - proj.x_m, y - proj.y_m
        x0 = (proj.s_m + ch * dx + sh * dy - ref.s_m, -sh * dx + ch * dy,
              wrap_angle(theta - hp), delta)
        u_bar = self._nominal_inputs(t_s)
        self._rollout(path, x0, u_bar, s_ref, v_ref, [float(r.q_dot[3]) for r in refs])
        u_nom = self._u_ref.copy() if u_bar is None else u_bar
        result = self._solve(u_nom, dt_s)
        if result.ok:
            u = u_nom + result.du
            self.plan_u, self.plan_t_s = u, t_s
            v_cmd, rate_cmd = float(u[0, 0]), float(u[0, 1])
        else:
            self.n_solver_failures += 1
            self._fallback = True
            v_cmd, rate_cmd = self._plan_command(t_s)
        v, rate, saturated = self._limits.clip_command(v_cmd, rate_cmd, delta, dt_s)
        self._applied(v, rate)
        self._last_speed_m_s = v
        return v, rate, saturated

    def command_applied(self, speed_m_s: float, steer_rate_rad_s: float) -> None:
        """The command actually sent (the governor's): where the speed funnel starts."""
        super().command_applied(speed_m_s, steer_rate_rad_s)
        if math.isfinite(speed_m_s):
            self._last_speed_m_s = float(speed_m_s)

    def _nominal_inputs(self, t_s: float) -> FloatArray | None:
        """The previous plan's inputs at t + k·h (linear in time, held at its end)."""
        if self.plan_t_s is None:
            return None
        knots = np.arange(self.n_horizon, dtype=float)
        at = (t_s - self.plan_t_s) / self.step_s + knots
        plan = self.plan_u
        return np.column_stack([np.interp(at, knots, plan[:, 0]),
                                np.interp(at, knots, plan[:, 1])])

    def _plan_command(self, t_s: float) -> tuple[float, float]:
        """The previous plan's input for ``t_s``; stop (0, 0) without one or past its end."""
        if self.plan_t_s is None:
            return 0.0, 0.0
        k = int(math.floor((t_s - self.plan_t_s) / self.step_s + 1e-9))
        if not 0 <= k < self.n_horizon:
            return 0.0, 0.0
        return float(self.plan_u[k, 0]), float(self.plan_u[k, 1])

    def _rollout(self, path: ReferencePath, x0: tuple[float, float, float, float],
                 u_bar: FloatArray | None, s_ref: FloatArray, v_ref: FloatArray,
                 rates: list[float]) -> None:
        """Nominal states, curvatures and the feed-forward references over the horizon.

        ``u_bar`` None: the nominal inputs are the feed-forward (stored in ``_u_ref``).
        """
        h, wb = self.step_s, self._wheelbase_m
        d_fwd, d_left, d_rate = self.slip_forward_m_s, self.slip_left_m_s, \
            self.slip_steer_rate_rad_s
        x_bar, x_ref, u_ref = self._x_bar, self._x_ref, self._u_ref
        e_s, e_c, psi, delta = x0
        x_bar[0] = x0
        n = self.n_horizon
        for k in range(n + 1):
            s = min(max(float(s_ref[k]) + e_s, 0.0), path.length_m)
            kappa = path.point_s(s)[3]
            ff = self._feed_forward(float(v_ref[min(k, n - 1)]), kappa, rates[k])
            x_ref[k, 2], x_ref[k, 3] = ff.crab_rad, ff.steer_rad
            if k == n:
                break
            self._kappa[k] = kappa
            u_ref[k] = ff.speed_m_s, ff.steer_rate_rad_s
            if u_bar is None:
                v, rate = ff.speed_m_s, ff.steer_rate_rad_s
            else:   # never linearize about a standstill the schedule does not ask for
                v = max(float(u_bar[k, 0]), _NOMINAL_SPEED_SHARE * ff.speed_m_s)
                rate = float(u_bar[k, 1])
                u_bar[k, 0] = v
            vx = v + d_fwd
            cp, sp = math.cos(psi), math.sin(psi)
            s_dot = (vx * cp - d_left * sp) / max(1.0 - kappa * e_c, _DENOM_MIN)
            e_s += h * (s_dot - float(v_ref[k]))
            e_c += h * (vx * sp + d_left * cp)
            psi += h * (vx * math.tan(delta) / wb - kappa * s_dot)
            delta += h * (rate + d_rate)
            x_bar[k + 1] = e_s, e_c, psi, delta

    def _solve(self, u_nom: FloatArray, dt_s: float = 0.0) -> QpResult:
        """Linearize along the nominal trajectory (inputs ``u_nom``) and solve the QP.

        The drive's acceleration limit as a funnel on the planned speeds: input k (applied
        from dt_s + k·h [s] on) at most a·(dt_s + k·h) faster than the speed last sent, in
        |v| (braking toward zero is never limited, as in the governor).
        """
        a_blocks, b_blocks = self._jacobians(u_nom)
        lim, n, h = self._limits, self.n_horizon, self.step_s
        v_lo = np.full(n, lim.speed_min_m_s)
        v_hi = np.full(n, lim.speed_max_m_s)
        v_last = self._last_speed_m_s
        if v_last is not None and math.isfinite(lim.accel_max_m_s2):
            reach = lim.accel_max_m_s2 * (max(dt_s, 0.0) + h * np.arange(n))
            v_hi = np.minimum(v_hi, np.maximum(v_last, 0.0) + reach)
            v_lo = np.maximum(v_lo, np.minimum(v_last, 0.0) - reach)
            v_hi = np.maximum(v_hi, v_lo)
        u_lo = np.column_stack([v_lo, np.full(n, -lim.steer_rate_max_rad_s)]) - u_nom
        u_hi = np.column_stack([v_hi, np.full(n, lim.steer_rate_max_rad_s)]) - u_nom
        # steering bounds, widened where a start beyond the limit cannot be undone sooner
        steer_hi = np.full(n, lim.steer_max_rad)
        if math.isfinite(lim.steer_rate_max_rad_s):
            back = np.arange(1, n + 1) * (h * lim.steer_rate_max_rad_s)
            delta_0 = float(self._x_bar[0, 3])
            steer_lo = np.minimum(-steer_hi, delta_0 + back)
            steer_hi = np.maximum(steer_hi, delta_0 - back)
        else:
            steer_lo = -steer_hi
        x_bar = self._x_bar[1:]
        x_err = x_bar - self._x_ref[1:]
        x_err[:, 2] = wrap_angle(x_err[:, 2])
        result = self._qp.solve(a_blocks, b_blocks, x_err, u_nom - self._u_ref, (u_lo, u_hi),
                                (steer_lo - x_bar[:, 3], steer_hi - x_bar[:, 3]))
        self.last_solver_status, self.last_iterations = result.status, result.iterations
        return result

    def _jacobians(self, u_nom: FloatArray) -> tuple[FloatArray, FloatArray]:
        """A_k = I + h·∂f/∂x and B_k = h·∂f/∂u at the nominal (x̄_k, ū_k), k = 0 … N−1."""
        n, h, wb = self.n_horizon, self.step_s, self._wheelbase_m
        x = self._x_bar[:n]
        e_c, psi, delta = x[:, 1], x[:, 2], x[:, 3]
        kappa = self._kappa
        vx = u_nom[:, 0] + self.slip_forward_m_s
        d_left = self.slip_left_m_s
        cp, sp = np.cos(psi), np.sin(psi)
        denom = np.maximum(1.0 - kappa * e_c, _DENOM_MIN)
        along = vx * cp - d_left * sp                    # ṡ·denom
        s_dot_c = np.where(1.0 - kappa * e_c > _DENOM_MIN, along * kappa / denom ** 2, 0.0)
        s_dot_psi = (-vx * sp - d_left * cp) / denom
        a = np.zeros((n, N_STATES, N_STATES))
        a[:, 0, 1] = s_dot_c
        a[:, 0, 2] = s_dot_psi
        a[:, 1, 2] = along
        a[:, 2, 1] = -kappa * s_dot_c
        a[:, 2, 2] = -kappa * s_dot_psi
        a[:, 2, 3] = vx / (wb * np.cos(delta) ** 2)
        a *= h
        a[:, np.arange(N_STATES), np.arange(N_STATES)] += 1.0
        b = np.zeros((n, N_STATES, N_INPUTS))
        b[:, 0, 0] = h * cp / denom
        b[:, 1, 0] = h * sp
        b[:, 2, 0] = h * (np.tan(delta) / wb - kappa * cp / denom)
        b[:, 3, 1] = h
        return a, b
