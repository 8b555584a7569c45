"""Kinematic Ackermann robot with wheel slip and actuator dynamics (the paper's Eq. 1-4), ROS-free.

The robot's state q = [x, y, θ, δ]: rear-axle reference point [m], heading [rad, continuous,
not wrapped], front steering angle [rad]; this is what :attr:`Simulator.state`, the odometry
and ``joint_states`` report. Input u = [v, δ̇]: speed [m/s], steering rate [rad/s]. Ideal model
(Eq. 1): ẋ = v cos θ, ẏ = v sin θ, θ̇ = v tan δ / L, δ̇ = u₂. Slip enters as an additive
disturbance K(X)D with K = I (Eq. 2), switched on by a window H(t − T₁) − H(t − T₂) or a time
profile (sim_node.slip).

Actuators (SimConfig ``steer_lag_s``, ``steer_gain``, ``speed_lag_s``; 0, 1, 0 = ideal): the
commanded rate drives a steering setpoint δ_set that the wheel follows with time constant
τ_δ, δ̇ = (g·δ_set − δ)/τ_δ (ideal: δ̇ = g·u₂), and the wheel speed follows the command with
time constant τ_v. δ_set and the wheel speed are internal states (sim_node.integrator), not
part of q; the robot starts at rest (wheel speed 0) with δ_set = δ(0)/g.

Integration: classic fixed-step RK4 at ``physics_dt_s`` (default 1 ms) with the command held
constant (zero-order hold) over each call of :meth:`Simulator.advance`, so the physics step is
independent of the control and publish rates. The slip segment is chosen at each step's start
and its amplitude evaluated at each RK4 stage time.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
import math
from types import MappingProxyType
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from adp_tracker.settings import FieldSpec, check_value, coerce
from adp_tracker.vehicle import ActuatorLimits
from sim_node import integrator
from sim_node.odometry_noise import NOISE_MODELS, OdometryNoise, OdometryNoiseConfig
from sim_node.slip import (
    SLIP_MODELS,
    SLIP_SHAPES,
    SlipConfig,
    SlipSegment,
    disturbance,
    parse_slip_profile,
)

__all__ = ['SLIP_MODELS', 'SLIP_SHAPES', 'NOISE_MODELS', 'PAPER_INITIAL_STATE',
           'SIM_PARAMETER_DEFAULTS', 'SIM_PARAMETER_RANGES', 'StateLike', 'SlipConfig',
           'SlipSegment', 'SimConfig', 'DivergedError', 'Simulator', 'input_matrix',
           'parse_slip_profile', 'slip_rates', 'state_derivative', 'sim_config_from_params']

#: a state q = [x, y, θ, δ] as an array or a sequence of floats
StateLike = Sequence[float] | NDArray[np.float64]

#: the paper's initial posture q(0) = [-0.8, -1.2, 4π/9, 0]
PAPER_INITIAL_STATE = (-0.8, -1.2, 4.0 * math.pi / 9.0, 0.0)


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
    #: steering actuator time constant τ_δ [s] (0 = ideal: the wheel turns at the command)
    steer_lag_s: float = 0.0
    #: actual steering response / commanded [1] (1 = ideal)
    steer_gain: float = 1.0
    #: speed response time constant τ_v [s] (0 = ideal: the wheel speed is the command)
    speed_lag_s: float = 0.0
    _noise: OdometryNoiseConfig = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # every parameter within SIM_PARAMETER_RANGES (the sim node declares the same ranges)
        if len(self.initial_state) != 4:
            raise ValueError(f'initial_state: needs 4 values, got {self.initial_state}')
        for name, value in _parameter_values(self).items():
            check_value(_FIELD_NAMES.get(name, name), value, SIM_PARAMETER_DEFAULTS[name],
                        SIM_PARAMETER_RANGES[name])
        # OdometryNoiseConfig validates the model and the drift σ (built once: measure() reads it)
        object.__setattr__(self, '_noise', OdometryNoiseConfig(
            model=self.noise_model, position_m=self.noise_position_m,
            heading_rad=self.noise_heading_rad,
            drift_position_m_per_sqrt_m=self.drift_position_m_per_sqrt_m,
            drift_heading_rad_per_sqrt_m=self.drift_heading_rad_per_sqrt_m))
        for name in ('steer_lag_s', 'speed_lag_s'):
            tau = getattr(self, name)
            if 0.0 < tau < self.physics_dt_s:
                raise ValueError(f'{name}: {tau} s is shorter than physics_dt_s '
                                 f'{self.physics_dt_s} s (RK4 needs τ >= the step; 0 = ideal)')

    @property
    def actuator_summary(self) -> str:
        """'ideal', or the steering lag and gain and the speed lag (for logs)."""
        if (self.steer_lag_s, self.steer_gain, self.speed_lag_s) == (0.0, 1.0, 0.0):
            return 'ideal'
        return (f'steering lag {self.steer_lag_s:g} s gain {self.steer_gain:g}, speed lag '
                f'{self.speed_lag_s:g} s')

    @property
    def odometry_noise(self) -> OdometryNoiseConfig:
        """The odometry error model (sim_node.odometry_noise) of this configuration."""
        return self._noise


def input_matrix(q: np.ndarray, wheelbase_m: float) -> np.ndarray:
    """J(q) of Eq. 1 (4×2): q̇ = J(q)·[v, δ̇]."""
    theta, delta = q[2], q[3]
    return np.array([
        [math.cos(theta), 0.0],
        [math.sin(theta), 0.0],
        [math.tan(delta) / wheelbase_m, 0.0],
        [0.0, 1.0],
    ])


def slip_rates(slip: SlipConfig, t_s: float, q: StateLike, speed_m_s: float,
               wheelbase_m: float) -> tuple[float, float, float, float]:
    """The disturbance K·D at time ``t_s`` [s] and wheel speed v: (ẋ, ẏ, θ̇, δ̇) terms.

    Zero while no slip segment is active. (Before slip profiles the second argument was a
    bool ``active``; a bool is refused.)
    """
    if isinstance(t_s, bool):
        raise TypeError('slip_rates: t_s is the time [s] (the slip window is the config\'s)')
    i = slip.segment_index(t_s)
    if i < 0:
        return 0.0, 0.0, 0.0, 0.0
    seg = slip.segments[i]
    return disturbance(seg.model, seg.amplitude_at(t_s), slip, q[2], q[3], speed_m_s,
                       wheelbase_m)


def state_derivative(q: StateLike, speed_m_s: float, steer_rate_rad_s: float,
                     wheelbase_m: float, slip: SlipConfig,
                     t_s: float) -> tuple[float, float, float, float]:
    """q̇ = J(q)u + K·D (Eq. 2) with ideal actuators, slip as at time ``t_s`` [s]."""
    theta, delta = q[2], q[3]
    sx, sy, st, sd = slip_rates(slip, t_s, q, speed_m_s, wheelbase_m)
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
    'accel_max_m_s2': 50.0,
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
    'steer_lag_s': 0.0,
    'steer_gain': 1.0,
    'speed_lag_s': 0.0,
    'slip_ref_speed_m_s': 0.1,
    'slip_profile': '',
}


def _within(lo: float, hi: float, *, finite: bool = True, above: bool = False) -> FieldSpec:
    """The values of a number: ``lo`` .. ``hi`` (``above``: > ``lo``; ``finite``: no ±inf)."""
    return FieldSpec('', min_value=lo, max_value=hi, min_exclusive=above, finite=finite)


INF = math.inf
#: the values each simulator parameter takes (the names of SIM_PARAMETER_DEFAULTS): SimConfig
#: and :func:`sim_config_from_params` check them, the `sim` node declares them
#: (sim_node.params), a scenario's ``sim:`` and ``vehicle:`` sections are held to them.
#: ActuatorLimits, SlipConfig and OdometryNoiseConfig add the rules between values (a
#: steering limit below π/2, slip_stop_s after slip_start_s, ...).
SIM_PARAMETER_RANGES: Mapping[str, FieldSpec] = MappingProxyType({
    'wheelbase_m': _within(0.05, 20.0),
    'physics_dt_s': _within(1e-5, 0.1),
    'initial_x_m': _within(-1e6, 1e6),
    'initial_y_m': _within(-1e6, 1e6),
    'initial_heading_rad': _within(-1e3, 1e3),
    'initial_steer_rad': _within(-0.5 * math.pi, 0.5 * math.pi),
    'steer_max_rad': _within(0.0, INF, finite=False, above=True),        # .inf = none
    'steer_rate_max_rad_s': _within(0.0, INF, finite=False, above=True),
    'speed_min_m_s': _within(-INF, INF, finite=False),
    'speed_max_m_s': _within(-INF, INF, finite=False),
    'accel_max_m_s2': _within(0.0, INF, finite=False, above=True),
    'slip_model': FieldSpec('', choices=SLIP_MODELS),
    'slip_amplitude': _within(-10.0, 10.0),
    'slip_start_s': _within(0.0, INF),
    'slip_stop_s': _within(0.0, INF, finite=False),                      # .inf = never
    'slip_ratio': _within(0.0, 0.99),
    'paper_steer_rate_rad_s': _within(-10.0, 10.0),
    'noise_model': FieldSpec('', choices=NOISE_MODELS),
    'noise_position_m': _within(0.0, 10.0),
    'noise_heading_rad': _within(0.0, 1.0),
    'drift_position_m_per_sqrt_m': _within(0.0, 1.0),
    'drift_heading_rad_per_sqrt_m': _within(0.0, 1.0),
    'noise_seed': _within(0, 2**31 - 1),
    'divergence_limit_m': _within(1.0, INF, finite=False),
    'steer_lag_s': _within(0.0, 100.0),
    'steer_gain': _within(0.05, 5.0),
    'speed_lag_s': _within(0.0, 100.0),
    'slip_ref_speed_m_s': _within(0.0, 10.0),
    'slip_profile': FieldSpec(''),                     # its segments: sim_node.slip checks them
})


#: a parameter's name in SimConfig's errors where the field is not named as the parameter
_FIELD_NAMES = {key: f'initial_state[{i}]' for i, key in enumerate(
    ('initial_x_m', 'initial_y_m', 'initial_heading_rad', 'initial_steer_rad'))}


def _parameter_values(cfg: SimConfig) -> dict[str, object]:
    """The parameters ``cfg`` holds (SIM_PARAMETER_DEFAULTS' names, without slip_profile)."""
    x, y, heading, steer = cfg.initial_state
    limits, slip = cfg.limits, cfg.slip
    return {
        'wheelbase_m': cfg.wheelbase_m, 'physics_dt_s': cfg.physics_dt_s,
        'initial_x_m': x, 'initial_y_m': y, 'initial_heading_rad': heading,
        'initial_steer_rad': steer, 'steer_max_rad': limits.steer_max_rad,
        'steer_rate_max_rad_s': limits.steer_rate_max_rad_s,
        'speed_min_m_s': limits.speed_min_m_s, 'speed_max_m_s': limits.speed_max_m_s,
        'accel_max_m_s2': limits.accel_max_m_s2,
        'slip_model': slip.model, 'slip_amplitude': slip.amplitude,
        'slip_start_s': slip.start_s, 'slip_stop_s': slip.stop_s,
        'slip_ratio': slip.slip_ratio, 'paper_steer_rate_rad_s': slip.paper_steer_rate_rad_s,
        'noise_model': cfg.noise_model, 'noise_position_m': cfg.noise_position_m,
        'noise_heading_rad': cfg.noise_heading_rad,
        'drift_position_m_per_sqrt_m': cfg.drift_position_m_per_sqrt_m,
        'drift_heading_rad_per_sqrt_m': cfg.drift_heading_rad_per_sqrt_m,
        'noise_seed': cfg.noise_seed, 'divergence_limit_m': cfg.divergence_limit_m,
        'steer_lag_s': cfg.steer_lag_s, 'steer_gain': cfg.steer_gain,
        'speed_lag_s': cfg.speed_lag_s, 'slip_ref_speed_m_s': slip.ref_speed_m_s,
    }


def sim_config_from_params(values: Mapping[str, object]) -> SimConfig:
    """SimConfig from flat parameter values named as SIM_PARAMETER_DEFAULTS (ValueError if bad).

    Each value is converted (:func:`adp_tracker.settings.coerce`: an int for a float, '.inf')
    and checked against SIM_PARAMETER_RANGES first, so the error names the parameter.
    ``slip_profile`` may be the node's YAML string or a list of segment mappings (a scenario).
    """
    given = {name: values[name] if name == 'slip_profile' else coerce(name, values[name], default)
             for name, default in SIM_PARAMETER_DEFAULTS.items()}
    for name, value in given.items():
        if name != 'slip_profile':
            check_value(name, value, SIM_PARAMETER_DEFAULTS[name], SIM_PARAMETER_RANGES[name])

    def num(name: str) -> float:
        return float(cast(float, given[name]))

    limits = ActuatorLimits(
        steer_max_rad=num('steer_max_rad'), steer_rate_max_rad_s=num('steer_rate_max_rad_s'),
        speed_min_m_s=num('speed_min_m_s'), speed_max_m_s=num('speed_max_m_s'),
        accel_max_m_s2=num('accel_max_m_s2'))
    slip = SlipConfig(
        model=str(given['slip_model']), amplitude=num('slip_amplitude'),
        start_s=num('slip_start_s'), stop_s=num('slip_stop_s'),
        paper_steer_rate_rad_s=num('paper_steer_rate_rad_s'), slip_ratio=num('slip_ratio'),
        ref_speed_m_s=num('slip_ref_speed_m_s'), profile=_profile(given['slip_profile']))
    return SimConfig(
        wheelbase_m=num('wheelbase_m'), physics_dt_s=num('physics_dt_s'),
        limits=limits, slip=slip,
        initial_state=(num('initial_x_m'), num('initial_y_m'), num('initial_heading_rad'),
                       num('initial_steer_rad')),
        noise_position_m=num('noise_position_m'), noise_heading_rad=num('noise_heading_rad'),
        noise_seed=cast(int, given['noise_seed']),
        divergence_limit_m=num('divergence_limit_m'),
        noise_model=str(given['noise_model']),
        drift_position_m_per_sqrt_m=num('drift_position_m_per_sqrt_m'),
        drift_heading_rad_per_sqrt_m=num('drift_heading_rad_per_sqrt_m'),
        steer_lag_s=num('steer_lag_s'), steer_gain=num('steer_gain'),
        speed_lag_s=num('speed_lag_s'))


def _profile(value: object) -> tuple[SlipSegment, ...]:
    if isinstance(value, str):
        return parse_slip_profile(value)
    if isinstance(value, Sequence):
        return parse_slip_profile(cast(Sequence[Mapping[str, Any]], value))
    raise ValueError(f'slip_profile: expected a YAML string or a list of segments, '
                     f'got {value!r}')


class DivergedError(ValueError):
    """A step left a non-finite state or one beyond ``divergence_limit_m``; it was undone."""


class Simulator:
    """The simulated robot: RK4 state, sim time, actuator limits, seeded odometry noise.

    The same object serves the ``sim`` node and the ROS-free batch runner, so both produce
    identical trajectories for identical commands. ``fast`` False makes every step take the
    generic integrator (sim_node.integrator; for checks: the result is the same).
    """

    def __init__(self, config: SimConfig, *, fast: bool = True) -> None:
        self._config = config
        self._fast = fast
        self._noise = OdometryNoise(config.noise_seed)
        self._t_s = 0.0
        self._t_origin_s = 0.0  # time = origin + steps·dt: no drift from summing steps
        self._steps = 0
        self._x = self._initial()
        self._last_command = (0.0, 0.0)

    def _initial(self) -> list[float]:
        """X(0) = [q(0), δ_set = δ(0)/g, wheel speed 0] (at rest)."""
        q0 = self._config.initial_state
        return [*q0, q0[3] / self._config.steer_gain, 0.0]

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
        """True state q = [x, y, θ, δ] (a copy)."""
        return np.array(self._x[:4])

    @property
    def actuator_state(self) -> tuple[float, float]:
        """(steering setpoint δ_set [rad, commanded units], wheel speed [m/s])."""
        return self._x[4], self._x[5]

    @property
    def last_command(self) -> tuple[float, float]:
        """The (v, δ̇) commanded in the last advance, after the actuator limits."""
        return self._last_command

    def reset(self, t_s: float | None = None) -> None:
        """Back to the initial state, at rest; sim time stays (or is set to ``t_s``)."""
        self._x = self._initial()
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
        if config.steer_lag_s == 0.0 or self._config.steer_lag_s == 0.0:
            # an ideal steering's setpoint is where the wheel is (under the new gain)
            self._x[4] = self._x[3] / config.steer_gain
        self._config = config

    def advance(self, speed_m_s: float, steer_rate_rad_s: float, duration_s: float) -> None:
        """Hold (v, δ̇) for ``duration_s`` and integrate with RK4 at the physics step.

        The command is clipped to the actuator limits (the speed also to the acceleration
        limit from the last command); the steering angle saturates at |δ| ≤ steer_max_rad.
        ``duration_s`` is rounded to whole physics steps (at least one).
        Non-finite commands raise ValueError, and a step whose result is not finite or farther
        than ``divergence_limit_m`` from the origin raises DivergedError; both leave the
        state and time untouched.
        """
        if not (math.isfinite(speed_m_s) and math.isfinite(steer_rate_rad_s)):
            raise ValueError(f'non-finite command v={speed_m_s}, steer_rate={steer_rate_rad_s}')
        cfg = self._config
        if not (math.isfinite(duration_s) and duration_s > 0.0):
            raise ValueError(f'duration_s: must be finite and > 0, got {duration_s}')
        v, rate, _ = cfg.limits.clip_command(speed_m_s, steer_rate_rad_s, self._x[3])
        if cfg.limits.accel_max_m_s2 != math.inf:
            v = cfg.limits.limit_speed_change(v, self._last_command[0], duration_s)
        n_steps = max(1, int(round(duration_s / cfg.physics_dt_s)))
        try:
            new = integrator.integrate(self._x, v, rate, cfg, self._t_origin_s, self._steps,
                                       n_steps, self._fast)
        except (ValueError, OverflowError, ZeroDivisionError):  # math.tan(inf) and the like
            new = [math.nan] * 6
        limit = cfg.divergence_limit_m
        if not (abs(new[0]) <= limit and abs(new[1]) <= limit
                and all(map(math.isfinite, new[2:]))):
            # the loop blew up (e.g. gains of 1e3 at a long control period): keep the last
            # sane state and time, and say so
            raise DivergedError(f'the state diverged in the step from t = {self._t_s:.4f} s '
                                f'(command v = {v:.3g} m/s, steering rate = {rate:.3g} rad/s)')
        self._x = new
        self._last_command = (v, rate)
        self._steps += n_steps
        self._t_s = self._t_origin_s + self._steps * cfg.physics_dt_s

    def _wheel_speed(self) -> float:
        return self._x[5] if self._config.speed_lag_s > 0.0 else self._last_command[0]

    def rates(self) -> tuple[float, float, float, float]:
        """q̇ at the current state and time with the last command (for odometry twist)."""
        v, rate = self._last_command
        return integrator.rates(self._x, v, rate, self._config, self._t_s)

    @property
    def slip_active(self) -> bool:
        """Whether a slip segment acts now (``slip_now()[0]`` without the rates)."""
        return self._config.slip.active(self._t_s)

    def slip_now(self) -> tuple[bool, float, float, float, float]:
        """(active, ẋ, ẏ, θ̇, δ̇) slip contributions at the current state and time."""
        cfg = self._config
        return (cfg.slip.active(self._t_s), *slip_rates(
            cfg.slip, self._t_s, self._x, self._wheel_speed(), cfg.wheelbase_m))

    def slip_segment_now(self) -> tuple[int, float]:
        """(index in ``config.slip.segments`` of the active segment or −1, its amplitude now).

        The amplitude is the shape's a(t) [m/s or rad], before the lateral model's
        wheel-speed scaling; 0 while no segment is active.
        """
        slip = self._config.slip
        i = slip.segment_index(self._t_s)
        return i, (slip.segments[i].amplitude_at(self._t_s) if i >= 0 else 0.0)

    def measure(self) -> np.ndarray:
        """Odometry measurement [x, y, θ, δ]: the state plus the seeded odometry error.

        ``noise_model`` white: Gaussian noise per sample; drift: a distance-driven random walk
        that keeps the odometry continuous (sim_node.odometry_noise). Noise is drawn only where
        its σ is non-zero, so perfect odometry consumes no random numbers and the noise stream
        depends only on the seed and the call count.
        """
        return self._noise.measure(np.array(self._x[:4]), self._config.odometry_noise)

    def odometry_variances(self) -> tuple[float, float]:
        """(var x = var y [m²], var θ [rad²]) of the last measurement's error."""
        return self._noise.variances(self._config.odometry_noise)
