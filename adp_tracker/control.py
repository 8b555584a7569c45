"""ADP tracking controllers (paper and robust formulations) and the controller factory.

ROS-free. Every controller implements :class:`adp_tracker.control_api.TrackingController`.

- ``paper_adp``: the paper's Eq. 25–29 literally: world-frame error e = q − q_d(t) (heading
  wrapped), g(e) = J(q) (Eq. 1), f = −q̇_d, Û = −½R⁻¹J(q)ᵀ∇φᵀŴ with no feed-forward, the
  Eq. 29 parameters, learning online every step; no actuator limits unless asked.
- ``robust_adp`` (default): path-frame errors [along-track, cross-track, heading relative to the
  (crab) reference heading, steering relative to the feed-forward], reference feed-forward
  (speed, steering rate), actuator limits, the critic warm-started from the discounted Riccati
  solution of the linearized error model and adapted by the paper's law every step, and an
  online slip estimate (a position/steering disturbance observer on the odometry) that sets
  the crab angle and speed the robot needs to stay on the line under slip.
- ``frozen_adp``: ``robust_adp`` with adaptation off (the ablation).
- ``pure_pursuit``, ``stanley``: the baselines of :mod:`adp_tracker.baselines`.

See docs/controller.md for every change from the paper and the measured numbers.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
import math
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.linalg

from adp_tracker.control_api import (
    STATUS_FINISHED,
    STATUS_NO_PATH,
    STATUS_SATURATED,
    STATUS_TRACKING,
    ActuatorLimits,
    ControlOutput,
    TrackingController,
)
from adp_tracker.critic import Critic, CriticConfig, weight_labels, weights_from_quadratic_form
from adp_tracker.path import tracking_errors, wrap_angle

if TYPE_CHECKING:
    from adp_tracker.path import ReferencePath

CONTROLLERS = ('robust_adp', 'paper_adp', 'frozen_adp', 'pure_pursuit', 'stanley')
ADP_CONTROLLERS = ('robust_adp', 'paper_adp', 'frozen_adp')
FILTER_INITS = ('default', 'paper', 'zero')
SLIP_COMPENSATIONS = ('observer', 'none')
BOUND_MODES = ('zero', 'constant', 'quadratic')

#: Eq. 29's Ŵ(0) = 19·[1,1,1,1,1,1,5,1,5] has 9 entries for 10 basis terms; the missing one is
#: taken as a 1 among the off-diagonal terms, giving 19·[1,1,1,1,1,1,1,5,1,5] (w_e3e3 = w_e4e4
#: = 95): the only reading with a positive definite V̂ whose large entries sit where the
#: paper's converged weights are large (w_e3e3 = 51.3, w_e4e4 = 93). See docs/controller.md.
PAPER_W0 = tuple(19.0 * np.array([1, 1, 1, 1, 1, 1, 1, 5, 1, 5], dtype=float))
PAPER_Q_DIAG = (1.0, 1.0, 1.0, 1.0)
PAPER_R_DIAG = (0.01, 0.01)
#: robust formulation defaults: errors [along m, cross m, heading rad, steering rad],
#: inputs [speed deviation m/s, steering-rate deviation rad/s]
ROBUST_Q_DIAG = (1.0, 20.0, 1.0, 0.1)
ROBUST_R_DIAG = (1.0, 0.5)
_PSI_MAX = 1.3  # largest crab angle the feed-forward asks for [rad] (~75 deg)


_wrap = wrap_angle


@dataclass(frozen=True)
class ControllerConfig:
    """Configuration of every controller; the field names are the controller node's parameters.

    Empty tuples / 'default' mean "the formulation's default" (paper: Eq. 29; robust: see
    ``ROBUST_Q_DIAG``/``ROBUST_R_DIAG`` and the Riccati warm start).
    """

    controller: str = 'robust_adp'
    wheelbase_m: float = 0.8
    # actuator limits (the default scenario); paper_adp ignores them unless paper_adp_limits
    steer_max_rad: float = 0.6
    steer_rate_max_rad_s: float = 1.0
    speed_min_m_s: float = 0.0
    speed_max_m_s: float = 1.0
    paper_adp_limits: bool = False
    # critic and adaptive law (Eq. 13–24, 29)
    q_diag: tuple[float, ...] = ()
    r_diag: tuple[float, ...] = ()
    gamma: float = 0.5
    attenuation: float = 0.0
    eta: float = 100.0
    xi: float = 50.0
    w0: tuple[float, ...] = ()
    filter_init: str = 'default'
    bound_mode: str = 'zero'
    bound_coeff: float = 0.0
    weight_norm_max: float = 1.0e4
    adaptation_enabled: bool = True
    adapt_when_saturated: bool = False
    require_positive_definite: bool = True
    adapt_error_norm_max: float = math.inf
    normalization: str = 'none'
    normalization_floor_m: float = 0.01
    # robust formulation
    design_speed_m_s: float = 0.5
    slip_compensation: str = 'observer'
    slip_observer_bandwidth_rad_s: float = 4.0
    steer_observer_bandwidth_rad_s: float = 5.0
    slip_max_m_s: float = 1.0
    policy_input_matrix: str = 'exact'
    turn_steer_margin: float = 0.85
    # end of path
    finish_tolerance_m: float = 0.1
    finish_timeout_s: float = 10.0
    # baselines
    lookahead_m: float = 0.8
    lookahead_gain_s: float = 0.0
    stanley_gain: float = 2.0
    stanley_softening_m_s: float = 0.1
    heading_gain: float = 1.0
    curvature_feedforward: bool = True
    steer_gain_1_s: float = 5.0
    speed_gain_1_s: float = 0.5

    def __post_init__(self) -> None:
        def choice(name: str, options: tuple[str, ...]) -> None:
            if getattr(self, name) not in options:
                raise ValueError(f'{name}: must be one of {list(options)}, '
                                 f'got {getattr(self, name)!r}')

        choice('controller', CONTROLLERS)
        choice('filter_init', FILTER_INITS)
        choice('bound_mode', BOUND_MODES)
        choice('slip_compensation', SLIP_COMPENSATIONS)
        choice('normalization', ('none', 'error_norm'))
        choice('policy_input_matrix', ('crab', 'exact'))
        positive = ('wheelbase_m', 'steer_max_rad', 'steer_rate_max_rad_s', 'weight_norm_max',
                    'design_speed_m_s', 'finish_tolerance_m', 'lookahead_m',
                    'normalization_floor_m', 'turn_steer_margin', 'adapt_error_norm_max')
        nonneg = ('gamma', 'attenuation', 'eta', 'xi', 'bound_coeff',
                  'slip_observer_bandwidth_rad_s', 'steer_observer_bandwidth_rad_s',
                  'slip_max_m_s', 'finish_timeout_s', 'lookahead_gain_s', 'stanley_gain',
                  'stanley_softening_m_s', 'heading_gain', 'steer_gain_1_s', 'speed_gain_1_s')
        for name in positive:
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or math.isnan(value) or value <= 0.0:
                raise ValueError(f'{name}: must be > 0, got {value!r}')
        for name in nonneg:
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0.0:
                raise ValueError(f'{name}: must be finite and >= 0, got {value!r}')
        for name in ('speed_min_m_s', 'speed_max_m_s'):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or math.isnan(value):
                raise ValueError(f'{name}: must be a number, got {value!r}')
        for name in ('paper_adp_limits', 'adaptation_enabled', 'adapt_when_saturated',
                     'curvature_feedforward', 'require_positive_definite'):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f'{name}: must be a bool, got {getattr(self, name)!r}')
        for name, size in (('q_diag', 4), ('r_diag', 2), ('w0', 10)):
            value = getattr(self, name)
            if len(value) not in (0, size):
                raise ValueError(f'{name}: needs {size} entries or none (= default), '
                                 f'got {len(value)}')
            if any(not isinstance(v, (int, float)) or not math.isfinite(v) for v in value):
                raise ValueError(f'{name}: entries must be finite numbers, got {value!r}')
        if not self.turn_steer_margin <= 1.0:
            raise ValueError(f'turn_steer_margin: must be in (0, 1], got {self.turn_steer_margin}')
        if any(v < 0.0 for v in self.q_diag):
            raise ValueError(f'q_diag: entries must be >= 0, got {self.q_diag}')
        if any(v <= 0.0 for v in self.r_diag):
            raise ValueError(f'r_diag: entries must be > 0, got {self.r_diag}')
        if self.w0 and np.linalg.norm(self.w0) > self.weight_norm_max:
            raise ValueError('w0: norm is above weight_norm_max')
        try:
            _ = self.limits
        except ValueError as exc:
            raise ValueError(f'actuator limits: {exc}') from exc

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> ControllerConfig:
        """Build from a flat dict (e.g. ROS parameters); unknown keys raise ValueError naming them.

        Sequences become tuples; ints are accepted for float fields.
        """
        known = {f.name: f for f in fields(cls)}
        unknown = sorted(set(values) - set(known))
        if unknown:
            raise ValueError(f'unknown controller parameter(s): {", ".join(unknown)}')
        kwargs: dict[str, Any] = {}
        for key, value in values.items():
            if isinstance(value, (list, tuple, np.ndarray)):
                value = tuple(float(v) for v in value)
            elif isinstance(value, int) and not isinstance(value, bool) and \
                    known[key].type in ('float', float):
                value = float(value)
            kwargs[key] = value
        return cls(**kwargs)

    @property
    def limits(self) -> ActuatorLimits:
        """The actuator limits as :class:`ActuatorLimits`."""
        return ActuatorLimits(self.steer_max_rad, self.steer_rate_max_rad_s,
                              self.speed_min_m_s, self.speed_max_m_s)


def make_controller(config: ControllerConfig) -> TrackingController:
    """The controller named by ``config.controller``."""
    if config.controller == 'paper_adp':
        return PaperAdpController(config)
    if config.controller in ('robust_adp', 'frozen_adp'):
        return RobustAdpController(config)
    from adp_tracker import baselines  # noqa: PLC0415 (only the baselines need it)
    return baselines.make_baseline(config)


def riccati_warm_start(config: ControllerConfig) -> np.ndarray:
    """Critic weights from the discounted LQR of the linearized path-frame error model.

    Straight path at ``design_speed_m_s``: ė_s = u₁, ė_c = v·e_ψ, ė_ψ = v/L·e_δ, ė_δ = u₂.
    Discount γ enters as A − γ/2·I; P maps to W by W_ii = P_ii, W_ij = 2P_ij.
    """
    a_mat, b_mat = linearized_error_model(config.design_speed_m_s, config.wheelbase_m)
    q = np.diag(config.q_diag or ROBUST_Q_DIAG)
    r = np.diag(config.r_diag or ROBUST_R_DIAG)
    p = scipy.linalg.solve_continuous_are(a_mat - 0.5 * config.gamma * np.eye(4), b_mat, q, r)
    return weights_from_quadratic_form(0.5 * (p + p.T))


def linearized_error_model(speed_m_s: float, wheelbase_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the path-frame error model linearized on a straight path at ``speed_m_s``."""
    a_mat = np.zeros((4, 4))
    a_mat[1, 2] = speed_m_s
    a_mat[2, 3] = speed_m_s / wheelbase_m
    b_mat = np.zeros((4, 2))
    b_mat[0, 0] = 1.0
    b_mat[3, 1] = 1.0
    return a_mat, b_mat


class _AdpBase:
    """Shared plumbing: path, progress hint, critic, end-of-path handling."""

    def __init__(self, config: ControllerConfig, critic: Critic) -> None:
        self.config = config
        self.critic = critic
        self.weight_labels: tuple[str, ...] = weight_labels(4)
        self._path: ReferencePath | None = None
        self._s_hint: float | None = None
        self._adapting = config.adaptation_enabled and config.controller != 'frozen_adp'
        #: number of steps whose command was clipped by the actuator limits
        self.n_saturated = 0
        self.n_steps = 0

    # --- protocol -----------------------------------------------------------
    def set_path(self, path: ReferencePath) -> None:
        """Track ``path`` from now on (progress search restarts at its beginning)."""
        self._path = path
        self._s_hint = None

    def set_adaptation(self, enabled: bool) -> None:
        """Freeze (False) or resume (True) online learning of the critic."""
        self._adapting = bool(enabled)

    @property
    def adapting(self) -> bool:
        """Whether the critic learns at each step."""
        return self._adapting

    @property
    def n_weight_resets(self) -> int:
        """Safety resets of the critic weights so far (non-finite or norm > weight_norm_max)."""
        return self.critic.n_resets

    @property
    def n_rejected_updates(self) -> int:
        """Critic updates skipped because V̂ would not be positive definite (robust only)."""
        return self.critic.n_rejected

    @property
    def last_reset_reason(self) -> str:
        """Why the weights were last reset ('' if never)."""
        return self.critic.last_reset_reason

    @property
    def weights(self) -> np.ndarray:
        """Current critic weights (a copy)."""
        return self.critic.weights.copy()

    def _base_reset(self) -> None:
        self.critic.reset()
        self._s_hint = None
        self.n_saturated = 0
        self.n_steps = 0

    # --- helpers --------------------------------------------------------------
    @staticmethod
    def _check_q(q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (4,):
            raise ValueError(f'q: need 4 finite values [x, y, theta, delta], got {q!r}')
        x, y, th, de = q.tolist()
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th)
                and math.isfinite(de)):
            raise ValueError(f'q: need 4 finite values [x, y, theta, delta], got {q!r}')
        return q

    def _no_path(self) -> ControlOutput:
        return ControlOutput(0.0, 0.0, STATUS_NO_PATH, np.full(7, np.nan),
                             weights=self.critic.weights.copy())

    @staticmethod
    def _errors(q: np.ndarray, ref: Any, proj: Any) -> np.ndarray:
        return tracking_errors(q, ref, proj)

    def _finished(self, t_s: float, proj: Any) -> bool:
        path = self._path
        if t_s < path.t_end_s:
            return False
        return (proj.s_m >= path.length_m - self.config.finish_tolerance_m
                or t_s >= path.t_end_s + self.config.finish_timeout_s)

    def _output(self, v: float, rate: float, errors: np.ndarray, saturated: bool,
                finished: bool) -> ControlOutput:
        if finished:
            status = STATUS_FINISHED
        elif saturated:
            status = STATUS_SATURATED
        else:
            status = STATUS_TRACKING
        return ControlOutput(v, rate, status, errors, saturated,
                             self.critic.weights.copy())


def _critic_config(config: ControllerConfig, q_default: tuple[float, ...],
                   r_default: tuple[float, ...], **extra: Any) -> CriticConfig:
    """The critic's configuration from the controller's, with the formulation's Q, R defaults."""
    return CriticConfig(
        gamma=config.gamma, attenuation=config.attenuation or None, eta=config.eta,
        xi=config.xi, q_diag=config.q_diag or q_default, r_diag=config.r_diag or r_default,
        bound_mode=config.bound_mode, bound_coeff=config.bound_coeff,
        weight_norm_max=config.weight_norm_max, normalization=config.normalization,
        normalization_floor_m=config.normalization_floor_m, **extra)


class PaperAdpController(_AdpBase):
    """The paper's formulation (Eq. 25–29): world-frame errors, g = J(q), f = −q̇_d."""

    def __init__(self, config: ControllerConfig) -> None:
        cfg = _critic_config(config, PAPER_Q_DIAG, PAPER_R_DIAG)
        w0 = np.array(config.w0 or PAPER_W0)
        if config.filter_init in ('default', 'paper'):
            e0, o0 = np.eye(10), np.ones(10)   # Eq. 29
        else:
            e0, o0 = None, None
        super().__init__(config, Critic(cfg, w0, e0, o0))
        self._limits = config.limits if config.paper_adp_limits else ActuatorLimits()
        self._g = np.zeros((4, 2))
        self._g[3, 1] = 1.0
        self._e = np.zeros(4)

    def reset(self) -> None:
        """Weights, filters and progress back to their initial values."""
        self._base_reset()

    def step(self, t_s: float, q: np.ndarray, dt_s: float) -> ControlOutput:
        """Eq. 28 command for state ``q`` at time ``t_s``; one adaptive-law step of ``dt_s``."""
        q = self._check_q(q)
        if self._path is None:
            return self._no_path()
        path = self._path
        ref = path.sample(t_s)
        proj = path.project(q[0], q[1], q[2], self._s_hint)
        self._s_hint = proj.s_m
        errors = self._errors(q, ref, proj)
        self.n_steps += 1
        if self._finished(t_s, proj):
            return self._output(0.0, 0.0, errors, False, True)
        e = self._e
        e[:] = errors[:4]
        g = self._g
        theta, delta = q[2], q[3]
        g[0, 0] = math.cos(theta)
        g[1, 0] = math.sin(theta)
        g[2, 0] = math.tan(delta) / self.config.wheelbase_m
        u = self.critic.control(e, g)
        v_cmd, rate_cmd = float(u[0]), float(u[1])
        if not (math.isfinite(v_cmd) and math.isfinite(rate_cmd)):
            v_cmd, rate_cmd = 0.0, 0.0
        v, rate, saturated = self._limits.clip_command(v_cmd, rate_cmd, delta, dt_s)
        if saturated:
            self.n_saturated += 1
        if self._adapting and dt_s > 0.0:
            u[0], u[1] = v, rate
            e_dot = g @ u - ref.q_dot      # f + g u with f = −q̇_d (Eq. 27)
            self.critic.update(e, e_dot, u, dt_s)
        return self._output(v, rate, errors, saturated, False)


class RobustAdpController(_AdpBase):
    """Path-frame ADP with feed-forward, limits, Riccati warm start and slip compensation."""

    def __init__(self, config: ControllerConfig) -> None:
        cfg = _critic_config(config, ROBUST_Q_DIAG, ROBUST_R_DIAG,
                             require_positive_definite=config.require_positive_definite)
        w0 = np.array(config.w0) if config.w0 else riccati_warm_start(config)
        if config.filter_init == 'paper':
            e0, o0 = np.eye(10), np.ones(10)
        else:
            e0, o0 = None, None
        super().__init__(config, Critic(cfg, w0, e0, o0))
        self._limits = config.limits
        self._g = np.zeros((4, 2))
        self._g[3, 1] = 1.0
        self._e = np.zeros(4)
        self._e_dot = np.zeros(4)
        self._u = np.zeros(2)
        self._reset_observer()

    # --- state ------------------------------------------------------------------
    def reset(self) -> None:
        """Weights, filters, slip estimate and progress back to their initial values."""
        self._base_reset()
        self._reset_observer()

    def _reset_observer(self) -> None:
        self._obs_init = False
        self._px = self._py = 0.0          # observer position [m]
        self._steer_hat = 0.0              # observer steering angle [rad]
        #: slip estimate in the body frame: forward, left [m/s]; steering-rate disturbance
        self.slip_forward_m_s = 0.0
        self.slip_left_m_s = 0.0
        self.slip_steer_rate_rad_s = 0.0
        self._last_v = 0.0
        self._last_rate = 0.0
        self._last_theta = 0.0

    def command_applied(self, speed_m_s: float, steer_rate_rad_s: float) -> None:
        """Tell the slip observer the command actually sent when it is not the last output.

        E.g. the node publishes zero on stale odometry; without this the observer would read
        the difference as slip. Non-finite values are ignored.
        """
        if math.isfinite(speed_m_s) and math.isfinite(steer_rate_rad_s):
            self._last_v, self._last_rate = float(speed_m_s), float(steer_rate_rad_s)

    # --- slip observer ------------------------------------------------------------
    def _observe(self, q: np.ndarray, dt_s: float) -> None:
        """Disturbance observer: body-frame velocity slip and steering-rate slip.

        Predicts the position with the last applied command plus the slip estimate, corrects
        with the odometry innovation (2nd-order observer, bandwidth ω: gains 2ω, ω²).
        """
        cfg = self.config
        x, y, theta, delta = q.tolist()
        if not self._obs_init or dt_s <= 0.0 or dt_s > 1.0:
            self._px, self._py, self._steer_hat = x, y, delta
            self._last_theta = theta
            self._obs_init = True
            return
        th = self._last_theta
        c, s = math.cos(th), math.sin(th)
        vf = self._last_v + self.slip_forward_m_s
        vl = self.slip_left_m_s
        self._px += dt_s * (vf * c - vl * s)
        self._py += dt_s * (vf * s + vl * c)
        rx, ry = x - self._px, y - self._py
        w = cfg.slip_observer_bandwidth_rad_s
        k1 = min(2.0 * w * dt_s, 1.0)
        k2 = w * w * dt_s
        self._px += k1 * rx
        self._py += k1 * ry
        c, s = math.cos(theta), math.sin(theta)
        lim = cfg.slip_max_m_s
        self.slip_forward_m_s = min(max(self.slip_forward_m_s + k2 * (c * rx + s * ry), -lim),
                                    lim)
        self.slip_left_m_s = min(max(self.slip_left_m_s + k2 * (-s * rx + c * ry), -lim), lim)
        # steering channel: δ̇ = u₂ + d_δ
        ws = cfg.steer_observer_bandwidth_rad_s
        self._steer_hat += dt_s * (self._last_rate + self.slip_steer_rate_rad_s)
        rd = delta - self._steer_hat
        self._steer_hat += min(2.0 * ws * dt_s, 1.0) * rd
        lim_rate = 2.0 * cfg.steer_rate_max_rad_s if math.isfinite(
            cfg.steer_rate_max_rad_s) else 10.0
        self.slip_steer_rate_rad_s = min(max(self.slip_steer_rate_rad_s + ws * ws * dt_s * rd,
                                             -lim_rate), lim_rate)
        self._last_theta = theta

    # --- control --------------------------------------------------------------------
    def step(self, t_s: float, q: np.ndarray, dt_s: float) -> ControlOutput:
        """Command for state ``q`` at ``t_s``; one adaptive-law step of ``dt_s``."""
        q = self._check_q(q)
        if self._path is None:
            return self._no_path()
        cfg = self.config
        path = self._path
        ref = path.sample(t_s)
        x, y, theta, delta = q.tolist()
        proj = path.project(x, y, theta, self._s_hint)
        self._s_hint = proj.s_m
        errors = self._errors(q, ref, proj)
        self.n_steps += 1
        if cfg.slip_compensation == 'observer':
            self._observe(q, dt_s)
        if self._finished(t_s, proj):
            self._last_v = self._last_rate = 0.0
            return self._output(0.0, 0.0, errors, False, True)
        wheelbase = cfg.wheelbase_m
        v_d = ref.speed_m_s
        kappa = proj.curvature_1_m
        d_fwd, d_left = self.slip_forward_m_s, self.slip_left_m_s
        # crab feed-forward: body velocity (vx, d_left) of magnitude v_d along the path
        vx_ff = math.sqrt(max(v_d * v_d - d_left * d_left, 0.04 * v_d * v_d))
        vx_floor = -math.inf
        if v_d > 0.0 and kappa != 0.0 and d_left != 0.0:
            # in a turn the yaw rate κ·|v_path| needs vx·tan(δ)/L with |δ| ≤ margin·δmax:
            # vx ≥ |κ·d| / sqrt(tan²(δm)/L² − κ²); faster than the schedule if need be
            tan_m = math.tan(min(cfg.turn_steer_margin * cfg.steer_max_rad, 1.5)) / wheelbase
            den = tan_m * tan_m - kappa * kappa
            if den > 0.0:
                vx_floor = abs(kappa * d_left) / math.sqrt(den)
                vx_ff = max(vx_ff, vx_floor)
        v_path = math.sqrt(vx_ff * vx_ff + d_left * d_left) if v_d > 0.0 else 0.0
        psi_ff = -math.atan2(d_left, vx_ff) if v_d > 0.0 else 0.0
        psi_ff = min(max(psi_ff, -_PSI_MAX), _PSI_MAX)
        v_ff = vx_ff - d_fwd if v_d > 0.0 else 0.0
        delta_ff = (math.atan(wheelbase * kappa * v_path / vx_ff) if v_d > 0.0
                    else ref.q.item(3))
        rate_ff = ref.q_dot.item(3) - self.slip_steer_rate_rad_s
        # path-frame errors
        hp = proj.heading_rad
        ch, sh = math.cos(hp), math.sin(hp)
        dx, dy = x - proj.x_m, y - proj.y_m
        psi = _wrap(theta - hp)
        e = self._e
        e[0] = proj.s_m + ch * dx + sh * dy - ref.s_m
        e[1] = -sh * dx + ch * dy
        e[2] = _wrap(psi - psi_ff)
        e[3] = delta - delta_ff
        denom = max(1.0 - kappa * e[1], 0.1)
        cp, sp = math.cos(psi), math.sin(psi)
        tan_d = math.tan(delta)
        g = self._g
        if cfg.policy_input_matrix == 'crab':
            ce, se = math.cos(e[2]), math.sin(e[2])
            g[0, 0] = ce / denom
            g[1, 0] = se
            g[2, 0] = tan_d / wheelbase - kappa * ce / denom
        else:
            g[0, 0] = cp / denom
            g[1, 0] = sp
            g[2, 0] = tan_d / wheelbase - kappa * cp / denom
        du = self.critic.control(e, g)
        v_cmd = v_ff + float(du[0])
        rate_cmd = rate_ff + float(du[1])
        if not (math.isfinite(v_cmd) and math.isfinite(rate_cmd)):
            v_cmd, rate_cmd = v_ff, rate_ff
        v_cmd = max(v_cmd, vx_floor - d_fwd)   # never too slow to make the turn under slip
        v, rate, saturated = self._limits.clip_command(v_cmd, rate_cmd, delta, dt_s)
        if saturated:
            self.n_saturated += 1
        self._last_v, self._last_rate = v, rate
        if (self._adapting and dt_s > 0.0 and (cfg.adapt_when_saturated or not saturated)
                and float(np.dot(e, e)) <= cfg.adapt_error_norm_max ** 2):
            u = self._u
            u[0] = v - v_ff
            u[1] = rate - rate_ff
            vx = v + d_fwd
            s_dot = (vx * cp - d_left * sp) / denom
            e_dot = self._e_dot
            e_dot[0] = s_dot - v_d
            e_dot[1] = vx * sp + d_left * cp
            e_dot[2] = vx * tan_d / wheelbase - kappa * s_dot
            e_dot[3] = u[1]
            self.critic.update(e, e_dot, u, dt_s)
        return self._output(v, rate, errors, saturated, False)
