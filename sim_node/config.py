"""The simulator's configuration: :class:`SimConfig`, every parameter's default and range.

:data:`SIM_PARAMETER_DEFAULTS` (the default scenario's values) and :data:`SIM_PARAMETER_RANGES`
are the one statement of the simulator's parameters: :class:`SimConfig` and
:func:`sim_config_from_params` check them, the `sim` node declares them (sim_node.params), a
scenario's ``sim:`` and ``vehicle:`` sections are held to them. ROS-free.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
import math
from types import MappingProxyType
from typing import Any, cast

from adp_tracker.core.settings import FieldSpec, check_value, coerce
from adp_tracker.core.vehicle import ActuatorLimits
from sim_node.odometry_noise import NOISE_MODELS, OdometryNoiseConfig
from sim_node.slip import (
    SLIP_MODELS,
    SlipConfig,
    SlipSegment,
    parse_slip_profile,
)

__all__ = ['INF', 'PAPER_INITIAL_STATE', 'SIM_PARAMETER_DEFAULTS', 'SIM_PARAMETER_RANGES',
           'SimConfig', 'physics_step_problem', 'sim_config_from_params']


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
    'accel_max_m_s2': 1.0,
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
    'speed_min_m_s': _within(-INF, 0.0, finite=False),   # a robot that can stop: v = 0
    'speed_max_m_s': _within(0.0, INF, finite=False),    # lies in its speed range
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


def physics_step_problem(physics_dt_s: float, period_s: float, period_name: str) -> str:
    """Why the RK4 step ``physics_dt_s`` [s] does not fit the period [s], or ''.

    The simulator advances whole physics steps, so the step must divide the period (30 Hz
    and the default 1 ms do not). The reason names the largest step that does, at most the
    one given.
    """
    steps = period_s / physics_dt_s
    if steps >= 1.0 - 1e-9 and abs(steps - round(steps)) <= 1e-6:
        return ''
    n = max(1, math.ceil(steps - 1e-6))
    return (f'physics_dt_s: {physics_dt_s:g} s must divide {period_name} = {period_s:.6g} s; '
            f'e.g. physics_dt_s {period_s / n:.9g} s ({n} steps a period)')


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

    Each value is converted (:func:`adp_tracker.core.settings.coerce`: an int for a float, '.inf')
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
