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

from collections.abc import Sequence
from dataclasses import replace
import math

import numpy as np
from numpy.typing import NDArray

from sim_node import integrator
from sim_node.config import (
    PAPER_INITIAL_STATE,
    SIM_PARAMETER_DEFAULTS,
    SIM_PARAMETER_RANGES,
    SimConfig,
    physics_step_problem,
    sim_config_from_params,
)
from sim_node.odometry_noise import NOISE_MODELS, OdometryNoise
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
           'parse_slip_profile', 'physics_step_problem', 'slip_rates', 'state_derivative',
           'sim_config_from_params']

#: a state q = [x, y, θ, δ] as an array or a sequence of floats
StateLike = Sequence[float] | NDArray[np.float64]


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

    def state_list(self) -> list[float]:
        """True state q = [x, y, θ, δ] as a new list of floats (:attr:`state` without numpy)."""
        return self._x[:4]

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
        n_steps = int(round(duration_s / cfg.physics_dt_s))
        n_steps = 1 if 1 > n_steps else n_steps    # max(1, n) without the builtin's cost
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
        return self._noise.measure(self._x[:4], self._config.odometry_noise)

    def odometry_variances(self) -> tuple[float, float]:
        """(var x = var y [m²], var θ [rad²]) of the last measurement's error."""
        return self._noise.variances(self._config.odometry_noise)
