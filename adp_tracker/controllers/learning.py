"""Measured-residual learning of the robust critic: the Bellman residual from what happened.

ROS-free. The paper's law (Eq. 16–24) fits Ŵ to the Hamiltonian residual built from the
*nominal model's* error rate ė = f + g u; with a Riccati warm start that residual is already
~0, so it has nothing to learn from slip, actuator lags or a wrong wheelbase. Here the residual
is the integral (interval) Bellman equation over the last ``window_s`` of closed-loop
behaviour, with the OBSERVED errors at both ends:

    V(e(t−T)) = ∫_{t−T}^{t} e^{−γ(τ−t+T)} r(e, u) dτ + e^{−γT} V(e(t))

so with V̂ = Ŵᵀφ the sample is A·Ŵ + B = 0 with

    A = (e^{−γT} φ(e(t)) − φ(e(t−T))) / T        (→ −γφ + ∇φ·ė as T → 0: Eq. 16)
    B = (1/T) ∫ e^{−γ(τ−t+T)} (eᵀQe + uᵀRu) dτ   (→ eᵀQe + uᵀRu: Eq. 17)

both divided by (‖e(t−T)‖² + ‖e(t)‖²)/2 + ``floor_m``² (same least-squares solution, learning
speed independent of the error size). The memory E, O is the paper's filter (Eq. 19–20) with a
slow forgetting rate 1/``memory_s`` (the paper's η = 100 1/s keeps 10 ms, half a control
period), plus a prior ``prior_weight``·‖Ŵ − Ŵ₀‖² that keeps unexcited directions at the warm
start; Ŵ takes one backward-Euler step of Ŵ̇ = −ξ(EŴ + O) per control period through
:meth:`Critic.step_weights` (positive-definite guard, weight bound and reset as before).

:class:`MeasuredLearner` does it and keeps the convergence bookkeeping (``convergence()``);
:func:`convergence_summary` computes the settling of a recorded weight history.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
import math

import numpy as np

from adp_tracker.controllers.api import FloatArray
from adp_tracker.controllers.critic import Critic
from adp_tracker.controllers.learning_guard import GUARD_LABELS
from adp_tracker.core.settings import CheckedSection, setting

__all__ = ['CONVERGENCE_LABELS', 'LEARNER_LABELS', 'LEARNING_MODES', 'LearningSettings',
           'MeasuredLearner', 'convergence_summary', 'learning_settings']

#: 'measured': the residual from the observed error increment; 'model': the paper's law with
#: the nominal model's ė (the formulation before issue 10)
LEARNING_MODES = ('measured', 'model')
#: labels of :meth:`MeasuredLearner.convergence`
LEARNER_LABELS = ('dw_norm_window', 'dw_rel_window', 'residual_rms', 'n_accepted',
                  'n_rejected', 'n_resets', 'n_breaks')
#: labels of ``robust_adp``'s convergence (the ``critic_convergence`` topic): the learner's
#: and the learning guard's (:mod:`~adp_tracker.controllers.learning_guard`)
CONVERGENCE_LABELS = LEARNER_LABELS + GUARD_LABELS
_DT_TOLERANCE = 0.01      # a control period this much (relative) off the window's restarts it
_SNAPSHOT_S = 0.5         # weights are recorded this often for ‖ΔW‖ over the window [s]


@dataclass(frozen=True)
class LearningSettings(CheckedSection):
    """How ``robust_adp`` learns (``learning.*``); ``frozen_adp`` and ``paper_adp`` ignore it."""

    mode: str = setting(
        'model', "robust: the residual from the observed error increment over window_s "
        "(measured) or from the nominal model's ė (model, the paper's Eq. 16)",
        choices=LEARNING_MODES)
    window_s: float = setting(0.2, 'interval of the measured Bellman residual', 's',
                              min_value=0.0, min_exclusive=True, finite=True)
    smoothing_s: float = setting(
        0.4, 'span of the centred moving average of the measured errors (odometry noise; '
        'the law runs this half span late)', 's', min_value=0.0, finite=True)
    memory_s: float = setting(20.0, 'time constant of the regressor memory E, O (1/η)', 's',
                              min_value=0.0, min_exclusive=True, finite=True)
    gain: float = setting(1.0, 'learning gain ξ of the weight step (normalized units)', '1/s',
                          min_value=0.0, finite=True)
    prior_weight: float = setting(
        10.0, 'weight of the warm start as a prior ‖Ŵ − Ŵ₀‖² (normalized units)', '-',
        min_value=0.0, finite=True)
    floor_m: float = setting(0.1, 'floor of the error normalization', 'm', min_value=0.0,
                             min_exclusive=True, finite=True)
    min_error_m: float = setting(
        0.03, 'learn only from windows whose RMS error norm ‖e‖ is above this (odometry noise '
        'dominates the measured increment below it)', 'm', min_value=0.0, finite=True)
    curvature_jump_1_m: float = setting(
        0.05, 'a step of the path curvature larger than this restarts the window (the '
        'feed-forward jumps there, the errors with it)', '1/m', min_value=0.0,
        min_exclusive=True)
    convergence_window_s: float = setting(
        10.0, 'window of the convergence figures (‖ΔW‖, residual RMS)', 's', min_value=0.0,
        min_exclusive=True, finite=True)
    experience_rate_1_s: float = setting(
        0.5, 'rate at which the weights move toward the value of their own policy on the '
        'design model (simulated experience, policy iteration; 0 = off)', '1/s',
        min_value=0.0, max_value=100.0)
    experience_interval_s: float = setting(
        0.1, 'period of that step (its share 1 - exp(-rate*interval) is rate-free)', 's',
        min_value=0.0, min_exclusive=True, max_value=10.0)


def learning_settings(config: object) -> LearningSettings:
    """The ``learning`` section of a controller configuration (its defaults if it has none)."""
    settings = getattr(config, 'learning', None)
    return settings if isinstance(settings, LearningSettings) else LearningSettings()


class MeasuredLearner:
    """The measured-residual law for one :class:`Critic` (see the module docstring).

    Call :meth:`sample` once per control period with the errors, the applied input deviation
    and the period; :meth:`interrupt` when a period is not learnable (saturated, approach,
    outside the adaptation set, a jump of the reference curvature): the next window starts
    afresh. Counters: ``n_accepted`` (weight steps taken), ``n_breaks`` (windows restarted);
    the critic counts rejected updates and resets.
    """

    def __init__(self, settings: LearningSettings, critic: Critic) -> None:
        self.settings = settings
        self.critic = critic
        k = critic.config.n_weights
        self._gamma = critic.config.gamma
        self._prior = settings.prior_weight
        self._eta = 1.0 / settings.memory_s
        self._floor_sq = settings.floor_m ** 2
        self._min_error_sq = settings.min_error_m ** 2
        self._k = k
        self._e_mem = np.zeros((k, k))
        self._o_mem = np.zeros(k)
        self._lhs = np.zeros((k, k))
        self._n_win = 0
        self._dt_s = 0.0
        self._discount = np.zeros(0)
        self._end_discount = 1.0
        self._phi = np.zeros((0, k))
        self._nrm = np.zeros(0)
        self._cost = np.zeros(0)
        self._filled = 0
        self._raw_e = np.zeros((1, critic.config.n_states))
        self._raw_u = np.zeros((1, len(critic.config.r_diag)))
        self._raw_filled = 0
        self._n_resets_seen = 0
        self._last_step = -1
        self._last_curvature = math.nan
        self._clock_s = 0.0
        self._next_snapshot_s = 0.0
        n_snap = int(round(settings.convergence_window_s / _SNAPSHOT_S)) + 1
        self._snapshots: deque[FloatArray] = deque(maxlen=n_snap)
        self._res_sq = 0.0
        self.n_accepted = 0
        self.n_breaks = 0
        self.reset()

    def reset(self) -> None:
        """Forget the memory and the window (the critic's weights are the caller's)."""
        self._e_mem.fill(0.0)
        self._o_mem.fill(0.0)
        self._filled = 0
        self._raw_filled = 0
        self._n_resets_seen = self.critic.n_resets
        self._last_step = -1
        self._last_curvature = math.nan
        self._clock_s = 0.0
        self._next_snapshot_s = 0.0
        self._snapshots.clear()
        self._res_sq = 0.0
        self.n_accepted = 0
        self.n_breaks = 0

    def forget(self) -> None:
        """Clear the regressor memory E, O (the weights were set back, e.g. by the guard)."""
        self._e_mem.fill(0.0)
        self._o_mem.fill(0.0)
        self.interrupt()

    def interrupt(self) -> None:
        """The current period is not learnable: the next window starts afresh."""
        if self._filled or self._raw_filled:
            self.n_breaks += 1
        self._filled = 0
        self._raw_filled = 0

    def _resize(self, dt_s: float) -> None:
        n = max(1, int(round(self.settings.window_s / dt_s)))
        self._n_win, self._dt_s = n, dt_s
        self._discount = np.exp(-self._gamma * dt_s * np.arange(n)) * (dt_s / (n * dt_s))
        self._end_discount = math.exp(-self._gamma * n * dt_s)
        self._phi = np.zeros((n + 1, self._k))
        self._nrm = np.zeros(n + 1)
        self._cost = np.zeros(n)
        self._filled = 0
        m = 2 * int(round(0.5 * self.settings.smoothing_s / dt_s)) + 1
        n_e, n_u = self._raw_e.shape[1], self._raw_u.shape[1]
        self._raw_e = np.zeros((m, n_e))
        self._raw_u = np.zeros((m, n_u))
        self._raw_filled = 0

    def sample(self, e: FloatArray, u: FloatArray, dt_s: float, step: int = -1,
               curvature_1_m: float = 0.0) -> bool:
        """Errors ``e`` now, input deviation ``u`` applied over the next ``dt_s`` [s].

        ``step`` (the controller's step count, optional) restarts the window when periods
        were skipped (not learnable) and resets the memory when it went back (a controller
        reset); ``curvature_1_m`` of the path here restarts it at a curvature step.
        Records the sample; once a whole window is recorded, one weight step. Returns True if
        the critic's weights were reset.
        """
        if step >= 0:
            if step < self._last_step:
                self.reset()
            elif step != self._last_step + 1:
                self.interrupt()
            self._last_step = step
        if abs(curvature_1_m - self._last_curvature) > self.settings.curvature_jump_1_m:
            self.interrupt()
        self._last_curvature = curvature_1_m
        if not (dt_s > 0.0 and math.isfinite(dt_s)):
            self.interrupt()
            return False
        if abs(dt_s - self._dt_s) > _DT_TOLERANCE * dt_s:
            self._resize(dt_s)
        critic = self.critic
        reset = critic.check_weights()          # every period, not only on a weight step
        if critic.n_resets != self._n_resets_seen:   # the weights went back to the warm start
            self._n_resets_seen = critic.n_resets
            self._e_mem.fill(0.0)
            self._o_mem.fill(0.0)
        # centred moving average over the smoothing span: the sample of m // 2 periods ago
        raw_e, raw_u = self._raw_e, self._raw_u
        j = self._raw_filled
        raw_e[j] = e
        raw_u[j] = u
        if j == raw_e.shape[0] - 1:
            reset = self._record(raw_e.mean(axis=0), raw_u[j // 2], dt_s) or reset
            raw_e[:-1] = raw_e[1:]
            raw_u[:-1] = raw_u[1:]
            j -= 1
        self._raw_filled = j + 1
        self._bookkeeping(dt_s)
        return reset

    def _record(self, e: FloatArray, u: FloatArray, dt_s: float) -> bool:
        """The window part: (smoothed) errors ``e`` and input ``u`` of one period."""
        critic = self.critic
        n = self._n_win
        phi, nrm, cost = self._phi, self._nrm, self._cost
        i = self._filled
        critic.phi(e, out=phi[i])
        nrm[i] = float(np.dot(e, e))
        reset = False
        if i == n:                      # a whole window: one step, then slide by one period
            reset = self._step(dt_s)
            phi[:-1] = phi[1:]
            nrm[:-1] = nrm[1:]
            cost[:-1] = cost[1:]
            i = n - 1
        self._filled = i + 1
        cost[i] = critic.target(e, u)   # the cost of the period that starts now
        return reset

    def _step(self, dt_s: float) -> bool:
        n = self._n_win
        if 0.5 * (self._nrm[0] + self._nrm[n]) < self._min_error_sq:
            return False                # below the noise: nothing to learn from
        scale = 1.0 / (0.5 * (self._nrm[0] + self._nrm[n]) + self._floor_sq)
        a = (self._end_discount * self._phi[n] - self._phi[0]) * (scale / (n * self._dt_s))
        b = float(self._discount @ self._cost) * scale
        critic = self.critic
        residual = float(critic.weights @ a) + b
        alpha = min(dt_s / self.settings.convergence_window_s, 1.0)
        self._res_sq += alpha * (residual * residual - self._res_sq)
        decay = math.exp(-self._eta * dt_s)
        gain = (1.0 - decay) / self._eta
        self._e_mem *= decay
        self._e_mem += np.multiply.outer(gain * a, a)
        self._o_mem *= decay
        self._o_mem += (gain * b) * a
        lhs = self._lhs
        np.copyto(lhs, self._e_mem)
        o_vec = self._o_mem
        if self._prior > 0.0:
            lhs.flat[::self._k + 1] += self._prior
            o_vec = o_vec - self._prior * critic.warm_start
        rejected = critic.n_rejected
        reset = critic.step_weights(lhs, o_vec, dt_s, self.settings.gain)
        if not reset and critic.n_rejected == rejected:
            self.n_accepted += 1
        return reset

    def _bookkeeping(self, dt_s: float) -> None:
        self._clock_s += dt_s
        if self._clock_s >= self._next_snapshot_s:
            self._snapshots.append(self.critic.weights.copy())
            self._next_snapshot_s += _SNAPSHOT_S

    def convergence(self) -> tuple[tuple[str, ...], tuple[float, ...]]:
        """(labels, values) of :data:`LEARNER_LABELS`.

        ‖ΔW‖ over the convergence window, the same relative to ‖Ŵ₀‖, the residual RMS
        (normalized units), updates accepted, rejected (positive-definite guard), weight
        resets, windows restarted.
        """
        dw = (float(np.linalg.norm(self._snapshots[-1] - self._snapshots[0]))
              if self._snapshots else 0.0)
        w0 = float(np.linalg.norm(self.critic.warm_start))
        return LEARNER_LABELS, (
            dw, dw / w0 if w0 > 0.0 else math.nan, math.sqrt(self._res_sq),
            float(self.n_accepted), float(self.critic.n_rejected),
            float(self.critic.n_resets), float(self.n_breaks))


def convergence_summary(weights_t_s: Sequence[float] | FloatArray,
                        weights: Sequence[Sequence[float]] | FloatArray,
                        settle_window_s: float = 60.0) -> dict[str, float]:
    """Settling of a recorded weight history (RunData.weights_t_s (K,), weights (K, k)).

    ``relative_change``: ‖W(end) − W(0)‖/‖W(0)‖; ``total_change``: ‖W(end) − W(0)‖;
    ``last_window_change``: ‖W(end) − W(end − settle_window_s)‖; ``settled_share``: the last
    divided by the total (< 0.05: settled; nan without any change); ``path_length``: Σ‖ΔW‖.
    Empty input gives nan everywhere.
    """
    t = np.asarray(weights_t_s, dtype=float)
    w = np.asarray(weights, dtype=float)
    nan = math.nan
    keys = ('relative_change', 'total_change', 'last_window_change', 'settled_share',
            'path_length')
    if t.ndim != 1 or w.ndim != 2 or t.shape[0] != w.shape[0] or t.shape[0] < 2:
        return dict.fromkeys(keys, nan)
    total = float(np.linalg.norm(w[-1] - w[0]))
    w0 = float(np.linalg.norm(w[0]))
    idx = int(np.searchsorted(t, t[-1] - settle_window_s, side='left'))
    last = float(np.linalg.norm(w[-1] - w[min(idx, t.shape[0] - 1)]))
    return {'relative_change': total / w0 if w0 > 0.0 else nan, 'total_change': total,
            'last_window_change': last, 'settled_share': last / total if total > 0.0 else nan,
            'path_length': float(np.sum(np.linalg.norm(np.diff(w, axis=0), axis=1)))}
