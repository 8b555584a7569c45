"""Kinematic Ackermann robot with wheel slip (the paper's Eq. 1-4), ROS-free.

State q = [x, y, θ, δ]: rear-axle reference point [m], heading [rad, continuous, not wrapped],
front steering angle [rad]. Input u = [v, δ̇]: speed [m/s], steering rate [rad/s]. Ideal model
(Eq. 1): ẋ = v cos θ, ẏ = v sin θ, θ̇ = v tan δ / L, δ̇ = u₂. Slip enters as an additive
disturbance K(X)D with K = I (Eq. 2), switched on by a window H(t − T₁) − H(t − T₂).

Integration: classic fixed-step RK4 at ``physics_dt_s`` (default 1 ms) with the command held
constant (zero-order hold) over each call of :meth:`Simulator.advance`, so the physics step is
independent of the control and publish rates. Slip is evaluated at each RK4 stage time.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
import math

import numpy as np
from numpy.typing import NDArray

from adp_tracker.vehicle import ActuatorLimits
from sim_node.odometry_noise import NOISE_MODELS, OdometryNoise, OdometryNoiseConfig

__all__ = ['SLIP_MODELS', 'NOISE_MODELS', 'PAPER_INITIAL_STATE', 'SIM_PARAMETER_DEFAULTS',
           'StateLike', 'SlipConfig', 'SimConfig', 'DivergedError', 'Simulator', 'input_matrix',
           'slip_rates', 'state_derivative', 'sim_config_from_params']

#: a state q = [x, y, θ, δ] as an array or a sequence of floats
StateLike = Sequence[float] | NDArray[np.float64]

SLIP_MODELS = ('none', 'paper', 'lateral', 'sideslip')
#: the paper's initial posture q(0) = [-0.8, -1.2, 4π/9, 0]
PAPER_INITIAL_STATE = (-0.8, -1.2, 4.0 * math.pi / 9.0, 0.0)


@dataclass(frozen=True)
class SlipConfig:
    """Which slip acts, how strongly, and when (active for ``start_s`` ≤ t < ``stop_s``).

    - ``paper``: the simulation section's D exactly as written, amplitude a:
      ẋ += a sin θ, ẏ += a cos θ, θ̇ += a tan δ / L, and δ̇ += ``paper_steer_rate_rad_s``
      (the [0, 0, 0, H(t−20) − H(t−140)] term; 0 switches it off). Note [sin θ, cos θ] is not
      perpendicular to the heading (docs/paper.md, section 7).
    - ``lateral``: pure lateral slip velocity a [m/s] to the right of the heading (Eq. 3's
      direction a·[sin θ, −cos θ]); negative a drifts left.
    - ``sideslip``: physical slip of the rear axle: slip angle β = a [rad] (lateral velocity
      v_e·tan β, positive = to the left) and longitudinal slip ratio s (effective speed
      v_e = (1 − s)·v); yaw rate v_e (tan δ − tan β) / L keeps the front wheels rolling.
    """

    model: str = 'none'
    amplitude: float = 0.0
    start_s: float = 20.0
    stop_s: float = math.inf
    paper_steer_rate_rad_s: float = 1.0
    slip_ratio: float = 0.0

    def __post_init__(self) -> None:
        if self.model not in SLIP_MODELS:
            raise ValueError(f'slip_model: {self.model!r} is not one of {list(SLIP_MODELS)}')
        for name, param in (('amplitude', 'slip_amplitude'), ('start_s', 'slip_start_s'),
                            ('paper_steer_rate_rad_s', 'paper_steer_rate_rad_s'),
                            ('slip_ratio', 'slip_ratio')):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f'{param}: must be finite, got {getattr(self, name)}')
        if math.isnan(self.stop_s) or self.stop_s < self.start_s:
            raise ValueError(f'slip_stop_s: {self.stop_s} is before start_s {self.start_s}')
        if not 0.0 <= self.slip_ratio < 1.0:
            raise ValueError(f'slip_ratio: must be in [0, 1), got {self.slip_ratio}')
        if self.model == 'sideslip' and abs(self.amplitude) >= 0.5 * math.pi:
            raise ValueError(f'slip_amplitude: slip angle must be < pi/2, got {self.amplitude}')

    def active(self, t_s: float) -> bool:
        """H(t − T₁) − H(t − T₂) for this slip (False for model 'none')."""
        return self.model != 'none' and self.start_s <= t_s < self.stop_s


@dataclass(frozen=True)
class SimConfig:
    """Vehicle, integrator, slip and odometry noise of one simulated robot."""

    wheelbase_m: float = 0.8
    physics_dt_s: float = 0.001
    limits: ActuatorLimits = field(default_factory=ActuatorLimits)
    slip: SlipConfig = field(default_factory=SlipConfig)
    initial_state: tuple[float, float, float, float] = PAPER_INITIAL_STATE
    noise_position_m: float = 0.0
    noise_heading_rad: float = 0.0
    noise_seed: int = 0
    divergence_limit_m: float = 1.0e6
    noise_model: str = 'white'
    drift_position_m_per_sqrt_m: float = 0.0
    drift_heading_rad_per_sqrt_m: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.noise_seed, bool) or not isinstance(self.noise_seed, int) \
                or self.noise_seed < 0:
            raise ValueError(f'noise_seed: must be an integer >= 0, got {self.noise_seed!r}')
        if not self.divergence_limit_m > 0.0:
            raise ValueError(f'divergence_limit_m: must be > 0, got {self.divergence_limit_m}')
        if not (math.isfinite(self.wheelbase_m) and self.wheelbase_m > 0.0):
            raise ValueError(f'wheelbase_m: must be > 0, got {self.wheelbase_m}')
        if not (math.isfinite(self.physics_dt_s) and 0.0 < self.physics_dt_s <= 0.1):
            raise ValueError(f'physics_dt_s: must be in (0, 0.1] s, got {self.physics_dt_s}')
        if len(self.initial_state) != 4 or not all(map(math.isfinite, self.initial_state)):
            raise ValueError(f'initial_state: needs 4 finite values, got {self.initial_state}')
        for name in ('noise_position_m', 'noise_heading_rad'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'{name}: must be >= 0, got {value}')
        _ = self.odometry_noise  # OdometryNoiseConfig validates the model and the drift σ

    @property
    def odometry_noise(self) -> OdometryNoiseConfig:
        """The odometry error model (sim_node.odometry_noise) of this configuration."""
        return OdometryNoiseConfig(
            model=self.noise_model, position_m=self.noise_position_m,
            heading_rad=self.noise_heading_rad,
            drift_position_m_per_sqrt_m=self.drift_position_m_per_sqrt_m,
            drift_heading_rad_per_sqrt_m=self.drift_heading_rad_per_sqrt_m)


def input_matrix(q: np.ndarray, wheelbase_m: float) -> np.ndarray:
    """J(q) of Eq. 1 (4×2): q̇ = J(q)·[v, δ̇]."""
    theta, delta = q[2], q[3]
    return np.array([
        [math.cos(theta), 0.0],
        [math.sin(theta), 0.0],
        [math.tan(delta) / wheelbase_m, 0.0],
        [0.0, 1.0],
    ])


def slip_rates(slip: SlipConfig, active: bool, q: StateLike, speed_m_s: float,
               wheelbase_m: float) -> tuple[float, float, float, float]:
    """The disturbance K·D added to q̇ while ``active``: (ẋ, ẏ, θ̇, δ̇) contributions."""
    if not active:
        return 0.0, 0.0, 0.0, 0.0
    theta, delta = q[2], q[3]
    a = slip.amplitude
    if slip.model == 'paper':
        return (a * math.sin(theta), a * math.cos(theta), a * math.tan(delta) / wheelbase_m,
                slip.paper_steer_rate_rad_s)
    if slip.model == 'lateral':
        return a * math.sin(theta), -a * math.cos(theta), 0.0, 0.0
    # sideslip: the difference between the slipping and the ideal rolling motion
    v_eff = (1.0 - slip.slip_ratio) * speed_m_s
    tan_beta = math.tan(a)
    c, s = math.cos(theta), math.sin(theta)
    dx = (v_eff - speed_m_s) * c - v_eff * tan_beta * s
    dy = (v_eff - speed_m_s) * s + v_eff * tan_beta * c
    dtheta = ((v_eff - speed_m_s) * math.tan(delta) - v_eff * tan_beta) / wheelbase_m
    return dx, dy, dtheta, 0.0


def state_derivative(q: StateLike, speed_m_s: float, steer_rate_rad_s: float,
                     wheelbase_m: float, slip: SlipConfig,
                     slip_active: bool) -> tuple[float, float, float, float]:
    """q̇ = J(q)u + K·D (Eq. 2), with the slip term on while ``slip_active``."""
    theta, delta = q[2], q[3]
    sx, sy, st, sd = slip_rates(slip, slip_active, q, speed_m_s, wheelbase_m)
    return (speed_m_s * math.cos(theta) + sx,
            speed_m_s * math.sin(theta) + sy,
            speed_m_s * math.tan(delta) / wheelbase_m + st,
            steer_rate_rad_s + sd)


#: the simulator's parameters (the `sim` node's and a scenario's ``sim:`` section) with the
#: default scenario's values (vineyard.yaml: a field robot with limits, noise and slip)
SIM_PARAMETER_DEFAULTS: dict[str, float | int | str] = {
    'wheelbase_m': 0.8,
    'physics_dt_s': 0.001,
    'initial_x_m': PAPER_INITIAL_STATE[0],
    'initial_y_m': PAPER_INITIAL_STATE[1],
    'initial_heading_rad': PAPER_INITIAL_STATE[2],
    'initial_steer_rad': PAPER_INITIAL_STATE[3],
    'steer_max_rad': 0.6,
    'steer_rate_max_rad_s': 1.0,
    'speed_min_m_s': 0.0,
    'speed_max_m_s': 1.0,
    'slip_model': 'lateral',
    'slip_amplitude': 0.2,
    'slip_start_s': 20.0,
    'slip_stop_s': 140.0,
    'slip_ratio': 0.0,
    'paper_steer_rate_rad_s': 1.0,
    'noise_model': 'white',
    'noise_position_m': 0.01,
    'noise_heading_rad': math.radians(0.2),
    'drift_position_m_per_sqrt_m': 0.002,
    'drift_heading_rad_per_sqrt_m': 0.0005,
    'noise_seed': 0,
    'divergence_limit_m': 1.0e6,
}


def _number(values: Mapping[str, float | int | str], name: str) -> float:
    value = values[name]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f'{name}: must be a number, got {value!r}')
    return float(value)


def sim_config_from_params(values: Mapping[str, float | int | str]) -> SimConfig:
    """SimConfig from flat parameter values named as SIM_PARAMETER_DEFAULTS (ValueError if bad)."""
    def num(name: str) -> float:
        return _number(values, name)

    limits = ActuatorLimits(
        steer_max_rad=num('steer_max_rad'), steer_rate_max_rad_s=num('steer_rate_max_rad_s'),
        speed_min_m_s=num('speed_min_m_s'), speed_max_m_s=num('speed_max_m_s'))
    slip = SlipConfig(
        model=str(values['slip_model']), amplitude=num('slip_amplitude'),
        start_s=num('slip_start_s'), stop_s=num('slip_stop_s'),
        paper_steer_rate_rad_s=num('paper_steer_rate_rad_s'), slip_ratio=num('slip_ratio'))
    return SimConfig(
        wheelbase_m=num('wheelbase_m'), physics_dt_s=num('physics_dt_s'),
        limits=limits, slip=slip,
        initial_state=(num('initial_x_m'), num('initial_y_m'), num('initial_heading_rad'),
                       num('initial_steer_rad')),
        noise_position_m=num('noise_position_m'), noise_heading_rad=num('noise_heading_rad'),
        noise_seed=int(num('noise_seed')), divergence_limit_m=num('divergence_limit_m'),
        noise_model=str(values['noise_model']),
        drift_position_m_per_sqrt_m=num('drift_position_m_per_sqrt_m'),
        drift_heading_rad_per_sqrt_m=num('drift_heading_rad_per_sqrt_m'))


class DivergedError(ValueError):
    """A step left a non-finite state or one beyond ``divergence_limit_m``; it was undone."""


class Simulator:
    """The simulated robot: RK4 state, sim time, actuator limits, seeded odometry noise.

    The same object serves the ``sim`` node and the ROS-free batch runner, so both produce
    identical trajectories for identical commands.
    """

    def __init__(self, config: SimConfig) -> None:
        self._config = config
        self._noise = OdometryNoise(config.noise_seed)
        self._t_s = 0.0
        self._t_origin_s = 0.0  # time = origin + steps·dt: no drift from summing steps
        self._steps = 0
        self._q = list(config.initial_state)
        self._last_command = (0.0, 0.0)

    @property
    def config(self) -> SimConfig:
        """The configuration in force."""
        return self._config

    @property
    def t_s(self) -> float:
        """Sim time [s]."""
        return self._t_s

    @property
    def state(self) -> np.ndarray:
        """True state [x, y, θ, δ] (a copy)."""
        return np.array(self._q)

    @property
    def last_command(self) -> tuple[float, float]:
        """The (v, δ̇) applied in the last advance, after the actuator limits."""
        return self._last_command

    def reset(self, t_s: float | None = None) -> None:
        """Back to the initial state; sim time stays (or is set to ``t_s``)."""
        self._q = list(self._config.initial_state)
        self._last_command = (0.0, 0.0)
        self._noise.restart()
        if t_s is not None:
            self._t_s = self._t_origin_s = float(t_s)
            self._steps = 0

    def set_slip(self, slip: SlipConfig) -> None:
        """Replace the slip model at runtime (takes effect from the next physics step)."""
        self._config = replace(self._config, slip=slip)

    def set_config(self, config: SimConfig) -> None:
        """Replace the whole configuration; state, time and the noise stream are kept."""
        if config.physics_dt_s != self._config.physics_dt_s:
            self._t_origin_s, self._steps = self._t_s, 0
        self._config = config

    def advance(self, speed_m_s: float, steer_rate_rad_s: float, duration_s: float) -> None:
        """Hold (v, δ̇) for ``duration_s`` and integrate with RK4 at the physics step.

        The command is clipped to the actuator limits; the steering angle saturates at
        |δ| ≤ steer_max_rad. ``duration_s`` is rounded to whole physics steps (at least one).
        Non-finite commands raise ValueError, and a step whose result is not finite or farther
        than ``divergence_limit_m`` from the origin raises DivergedError; both leave the
        state and time untouched.
        """
        if not (math.isfinite(speed_m_s) and math.isfinite(steer_rate_rad_s)):
            raise ValueError(f'non-finite command v={speed_m_s}, steer_rate={steer_rate_rad_s}')
        cfg = self._config
        limits = cfg.limits
        if not (math.isfinite(duration_s) and duration_s > 0.0):
            raise ValueError(f'duration_s: must be finite and > 0, got {duration_s}')
        v, rate, _ = limits.clip_command(speed_m_s, steer_rate_rad_s, self._q[3])
        dt = cfg.physics_dt_s
        n_steps = max(1, int(round(duration_s / dt)))
        wheelbase, slip = cfg.wheelbase_m, cfg.slip
        steer_max = limits.steer_max_rad
        x, y, th, de = self._q
        origin, first = self._t_origin_s, self._steps
        half = 0.5 * dt
        try:
            for k in range(n_steps):
                on = slip.active(origin + (first + k) * dt)
                k1 = state_derivative((x, y, th, de), v, rate, wheelbase, slip, on)
                k2 = state_derivative((x + half * k1[0], y + half * k1[1], th + half * k1[2],
                                       de + half * k1[3]), v, rate, wheelbase, slip, on)
                k3 = state_derivative((x + half * k2[0], y + half * k2[1], th + half * k2[2],
                                       de + half * k2[3]), v, rate, wheelbase, slip, on)
                k4 = state_derivative((x + dt * k3[0], y + dt * k3[1], th + dt * k3[2],
                                       de + dt * k3[3]), v, rate, wheelbase, slip, on)
                sixth = dt / 6.0
                x += sixth * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
                y += sixth * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
                th += sixth * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
                de += sixth * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
                if de > steer_max:
                    de = steer_max
                elif de < -steer_max:
                    de = -steer_max
        except (ValueError, OverflowError):  # math.tan(inf) and the like
            x = math.nan
        limit = cfg.divergence_limit_m
        if not (abs(x) <= limit and abs(y) <= limit and math.isfinite(th)
                and math.isfinite(de)):
            # the loop blew up (e.g. gains of 1e3 at a long control period): keep the last
            # sane state and time, and say so
            raise DivergedError(f'the state diverged in the step from t = {self._t_s:.4f} s '
                                f'(command v = {v:.3g} m/s, steering rate = {rate:.3g} rad/s)')
        self._q = [x, y, th, de]
        self._last_command = (v, rate)
        self._steps += n_steps
        self._t_s = origin + self._steps * dt

    def rates(self) -> tuple[float, float, float, float]:
        """q̇ at the current state and time with the last command (for odometry twist)."""
        v, rate = self._last_command
        cfg = self._config
        return state_derivative(self._q, v, rate, cfg.wheelbase_m, cfg.slip,
                                cfg.slip.active(self._t_s))

    def slip_now(self) -> tuple[bool, float, float, float, float]:
        """(active, ẋ, ẏ, θ̇, δ̇) slip contributions at the current state and time."""
        cfg = self._config
        active = cfg.slip.active(self._t_s)
        return (active, *slip_rates(cfg.slip, active, self._q, self._last_command[0],
                                    cfg.wheelbase_m))

    def measure(self) -> np.ndarray:
        """Odometry measurement [x, y, θ, δ]: the state plus the seeded odometry error.

        ``noise_model`` white: Gaussian noise per sample; drift: a distance-driven random walk
        that keeps the odometry continuous (sim_node.odometry_noise). Noise is drawn only where
        its σ is non-zero, so perfect odometry consumes no random numbers and the noise stream
        depends only on the seed and the call count.
        """
        return self._noise.measure(np.array(self._q), self._config.odometry_noise)

    def odometry_variances(self) -> tuple[float, float]:
        """(var x = var y [m²], var θ [rad²]) of the last measurement's error."""
        return self._noise.variances(self._config.odometry_noise)
