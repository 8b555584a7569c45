"""Seeded odometry error of the simulator (ROS-free): white per-sample noise or a drift.

Two models, chosen by ``noise_model``:

- ``white``: every measurement is the true pose plus independent Gaussian noise of σ
  ``position_m`` [m] on x and y and ``heading_rad`` [rad] on θ (per sample). The pose jumps
  by the noise from one sample to the next, so the `odom` frame is not continuous.
- ``drift``: the dead-reckoning error of wheel odometry, a random walk driven by the ground
  distance travelled (REP-105: `odom` is continuous and drifts). Between two measurements
  the robot moves by Δp (Δs = |Δp|); the odometry adds that displacement rotated by its
  current heading error φ plus a position error ~ N(0, σ_p²·Δs) per axis, and φ takes a step
  ~ N(0, σ_θ²·Δs):

      o_k = o_{k-1} + R(φ_{k-1})·Δp_k + N(0, σ_p²·Δs_k·I),   φ_k = φ_{k-1} + N(0, σ_θ²·Δs_k)

  with σ_p = ``drift_position_m_per_sqrt_m`` [m/√m] and σ_θ = ``drift_heading_rad_per_sqrt_m``
  [rad/√m]; the measurement is [o_k, θ_k + φ_k, δ_k]. A heading error thus grows the position
  error as the robot drives on, like a real odometry. The drift starts at zero at the first
  measurement (and after :meth:`OdometryNoise.restart`). The steering angle is exact in both.

Random numbers are drawn only where a σ is non-zero (one normal pair for the position, one
normal for the heading, in that order, per measurement), so the stream depends only on the
seed, the σ that are set and the call count; ``white`` draws exactly what the simulator drew
before the drift model existed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import NDArray

__all__ = ['NOISE_MODELS', 'OdometryNoise', 'OdometryNoiseConfig']

NOISE_MODELS = ('white', 'drift')


@dataclass(frozen=True)
class OdometryNoiseConfig:
    """Which odometry error and how large (the σ of the model not chosen are unused)."""

    model: str = 'white'
    position_m: float = 0.0
    heading_rad: float = 0.0
    drift_position_m_per_sqrt_m: float = 0.0
    drift_heading_rad_per_sqrt_m: float = 0.0

    def __post_init__(self) -> None:
        if self.model not in NOISE_MODELS:
            raise ValueError(f'noise_model: {self.model!r} is not one of {list(NOISE_MODELS)}')
        for name in ('drift_position_m_per_sqrt_m', 'drift_heading_rad_per_sqrt_m'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'{name}: must be finite and >= 0, got {value}')

    @property
    def position_sigma(self) -> float:
        """σ of the position error of the chosen model (white: [m], drift: [m/√m])."""
        return self.position_m if self.model == 'white' else self.drift_position_m_per_sqrt_m

    @property
    def heading_sigma(self) -> float:
        """σ of the heading error of the chosen model (white: [rad], drift: [rad/√m])."""
        return self.heading_rad if self.model == 'white' else self.drift_heading_rad_per_sqrt_m


class OdometryNoise:
    """The seeded error stream and, for ``drift``, the accumulated odometry pose."""

    def __init__(self, seed: int) -> None:
        self._rng = np.random.default_rng(seed)
        self._odom_xy: NDArray[np.float64] | None = None  # o_k (None: start at the next call)
        self._true_xy = np.zeros(2)  # the true position at the last measurement
        self._heading_error_rad = 0.0
        self._distance_m = 0.0

    @property
    def distance_m(self) -> float:
        """Ground distance travelled since the drift started [m] (0 for ``white``)."""
        return self._distance_m

    def restart(self) -> None:
        """Drift back to zero from the next measurement on; the random stream goes on."""
        self._odom_xy = None
        self._heading_error_rad = 0.0
        self._distance_m = 0.0

    def measure(self, q: Sequence[float] | NDArray[np.float64],
                config: OdometryNoiseConfig) -> NDArray[np.float64]:
        """The odometry [x, y, θ, δ] for the true state ``q`` (a new array)."""
        sigma_p, sigma_h = config.position_sigma, config.heading_sigma
        if config.model == 'white' and sigma_p > 0.0 and sigma_h > 0.0:
            # one call for the three draws (~2 µs less a step): the same stream, and normal()'s
            # own floats, loc + σ·z with loc = 0
            zx, zy, zh = self._rng.standard_normal(3).tolist()
            x, y, th, de = q
            return np.array((x + (0.0 + sigma_p * zx), y + (0.0 + sigma_p * zy),
                             th + (0.0 + sigma_h * zh), de), dtype=float)
        out = np.array(q, dtype=float)
        if config.model == 'white':
            if sigma_p > 0.0:
                out[:2] += self._rng.normal(0.0, sigma_p, size=2)
            if sigma_h > 0.0:
                out[2] += self._rng.normal(0.0, sigma_h)
            return out
        true_xy = out[:2].copy()
        if self._odom_xy is None:
            self._odom_xy, self._true_xy = true_xy.copy(), true_xy
        step = true_xy - self._true_xy
        ds = math.hypot(step[0], step[1])
        c, s = math.cos(self._heading_error_rad), math.sin(self._heading_error_rad)
        odom = self._odom_xy + np.array([c * step[0] - s * step[1], s * step[0] + c * step[1]])
        if sigma_p > 0.0:
            odom = odom + self._rng.normal(0.0, sigma_p * math.sqrt(ds), size=2)
        if sigma_h > 0.0:
            self._heading_error_rad += self._rng.normal(0.0, sigma_h * math.sqrt(ds))
        self._odom_xy, self._true_xy = odom, true_xy
        self._distance_m += ds
        out[:2] = odom
        out[2] += self._heading_error_rad
        return out

    def variances(self, config: OdometryNoiseConfig) -> tuple[float, float]:
        """(var x = var y [m²], var θ [rad²]) of the current measurement error.

        ``white``: σ². ``drift`` after a distance s: σ_θ²·s for θ and σ_p²·s + σ_θ²·s³/3 for
        the position (the second term: the heading error integrated along a straight line).
        """
        sigma_p, sigma_h = config.position_sigma, config.heading_sigma
        if config.model == 'white':
            return sigma_p**2, sigma_h**2
        s = self._distance_m
        return sigma_p**2 * s + sigma_h**2 * s**3 / 3.0, sigma_h**2 * s
