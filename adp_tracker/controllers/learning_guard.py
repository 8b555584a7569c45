"""The learning guard: a learned critic is kept only while the data say it is no worse.

ROS-free. Whatever law learns (``learning.mode`` model or measured), the guard judges the
learned weights Ŵ against the warm start Ŵ₀ on what actually happened: the interval Bellman
equation of the closed loop over the last ``interval_s`` T, with the OBSERVED errors at both
ends and the realized stage cost between them,

    r(W) = Wᵀ(e^{−γT} φ(e(t)) − φ(e(t−T)))/T + (1/T) ∫ e^{−γ(τ−t+T)} (eᵀQe + uᵀRu) dτ

(normalized by (‖e(t−T)‖² + ‖e(t)‖²)/2 + floor², as the measured law). Over a window of
``window_s`` of learnable time it accumulates the sufficient statistics Σaaᵀ, Σab, Σb² (times
the period: a time integral, the same at every control rate), so the window's mean squared
residual of ANY weights is one quadratic form, evaluated at the window's end for both Ŵ and
Ŵ₀. Then:

- enough excitation (RMS ‖e‖ above ``min_error_m`` for ``min_excited_share`` of the window):
  if Ŵ's residual exceeds Ŵ₀'s by more than ``tolerance`` (relative) the weights go back to
  the last checkpoint that passed (the warm start at first; ``n_reverts``) and learning is
  held for ``hold_s``; otherwise Ŵ becomes the checkpoint (``n_verified``) and learning goes on;
- too little excitation (odometry noise dominates the residual of both): the update cannot be
  verified, so learning is held until a window can (``n_unverified``); the weights stay.

So learning changes the controller only where the measured data back the change. Every
quantity is defined in time (seconds), none per control step.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from adp_tracker.controllers.api import FloatArray
from adp_tracker.controllers.critic import Critic
from adp_tracker.core.settings import CheckedSection, setting

__all__ = ['CRITERIA', 'GUARD_LABELS', 'LearningGuard', 'LearningGuardSettings', 'guard_settings']

#: labels the guard adds to the ``critic_convergence`` topic
GUARD_LABELS = ('guard_verified', 'guard_reverts', 'guard_unverified', 'guard_holding',
                'guard_ratio')
#: 'cost': realized Q/R cost, learned vs checkpoint windows; 'residual': measured Bellman residual
CRITERIA = ('cost', 'residual')
_DT_TOLERANCE = 0.01      # a period this much (relative) off the interval's restarts it
_EVAL_S = 0.1             # the residual is sampled this often (a Riemann sum in time) [s]
_BATCH = 64               # regressor rows summed into Σaaᵀ, Σab in one product


@dataclass(frozen=True)
class LearningGuardSettings(CheckedSection):
    """The learning guard of ``robust_adp`` (``learning_guard.*``; docs/controller.md)."""

    enabled: bool = setting(True, 'judge learned weights against the warm start on what '
                            'happened; hold or revert learning that is worse')
    criterion: str = setting(
        'residual', 'the verdict: realized stage cost of a learning window against the next '
        'window on the checkpoint (cost) or the measured Bellman residual (residual)',
        choices=CRITERIA)
    interval_s: float = setting(1.0, 'interval T of the measured Bellman residual', 's',
                                min_value=0.0, min_exclusive=True, finite=True)
    window_s: float = setting(10.0, 'learnable time of one compared window', 's',
                              min_value=0.0, min_exclusive=True, finite=True)
    tolerance: float = setting(0.05, "relative excess of the learned weights' cost (residual) "
                               "over the checkpoint's (warm start's) that reverts them", '-',
                               min_value=0.0, finite=True)
    hold_s: float = setting(20.0, 'learning held after a revert', 's', min_value=0.0,
                            finite=True)
    min_error_m: float = setting(0.03, 'an interval is excited when its RMS ‖e‖ is above '
                                 'this (odometry noise dominates below it)', 'm', min_value=0.0,
                                 finite=True)
    min_excited_share: float = setting(
        0.5, 'share of a window that must be excited for a verdict', '-', min_value=0.0,
        max_value=1.0, min_exclusive=True)
    floor_m: float = setting(0.1, 'floor of the error normalization', 'm', min_value=0.0,
                             min_exclusive=True, finite=True)


def guard_settings(config: object) -> LearningGuardSettings:
    """The ``learning_guard`` section of a controller configuration (defaults if none)."""
    settings = getattr(config, 'learning_guard', None)
    return settings if isinstance(settings, LearningGuardSettings) else LearningGuardSettings()


class LearningGuard:
    """Judges a :class:`Critic`'s learned weights against its warm start (module docstring).

    Call :meth:`sample` every learnable period (errors, applied input deviation, period),
    :meth:`interrupt` on a period that is not learnable; learn only while :attr:`allows`.
    """

    def __init__(self, settings: LearningGuardSettings, critic: Critic) -> None:
        self.settings = settings
        self.critic = critic
        k = critic.config.n_weights
        self._k = k
        self._gamma = critic.config.gamma
        self._floor_sq = settings.floor_m ** 2
        self._min_error_sq = settings.min_error_m ** 2
        self._s_aa = np.zeros((k, k))
        self._s_ab = np.zeros(k)
        self._rows = np.zeros((_BATCH, k))     # √Δt·a of the samples not yet summed
        self._row_b = np.zeros(_BATCH)         # √Δt·b
        self._n_rows = 0
        self._dt_s = 0.0
        self._n = 0
        self._phi = np.zeros((1, k))
        self._nrm = np.zeros(1)
        self._cost = np.zeros(1)
        self._disc = np.zeros(1)
        self._end_disc = 1.0
        self._every = self._countdown = 1
        self.reset()

    def reset(self) -> None:
        """Forget the window, the checkpoint and the counters (a controller reset)."""
        self._clear_window()
        self._head = 0
        self._filled = 0
        self._hold_left_s = 0.0
        self._unverified = False
        self._probing = False              # cost: a window on the checkpoint is running
        self._t_phase_s = 0.0
        self._cost_s = 0.0                 # ∫ stage cost over the running window
        self._learn_cost = math.nan        # mean stage cost of the last learning window
        self._learned = self.critic.weights.copy()
        self.checkpoint = self.critic.warm_start
        self.n_verified = 0
        self.n_reverts = 0
        self.n_unverified = 0
        self.residual_ratio = math.nan

    def rebase(self, shift: FloatArray) -> None:
        """The critic's warm start moved by ``shift`` (k,): the checkpoint moves with it."""
        self.checkpoint = self.checkpoint + shift
        self._learned = self._learned + shift

    @property
    def allows(self) -> bool:
        """Learning may update the weights now."""
        return not self.settings.enabled or (self._hold_left_s <= 0.0 and not self._unverified
                                             and not self._probing)

    def interrupt(self) -> None:
        """The current period is not learnable: the Bellman interval starts afresh."""
        self._filled = 0

    def _resize(self, dt_s: float) -> None:
        n = max(1, int(round(self.settings.interval_s / dt_s)))
        self._n, self._dt_s = n, dt_s
        t_int = n * dt_s
        self._disc = np.exp(-self._gamma * dt_s * np.arange(n)) * (dt_s / t_int)
        self._end_disc = math.exp(-self._gamma * t_int)
        self._phi = np.zeros((n + 1, self._k))
        self._nrm = np.zeros(n + 1)
        self._cost = np.zeros(2 * (n + 1))    # written twice: a contiguous window at any head
        self._filled = 0
        self._head = 0
        self._every = max(1, int(round(_EVAL_S / dt_s)))
        self._countdown = 1

    def sample(self, e: FloatArray, u: FloatArray, dt_s: float,
               cost: float | None = None) -> None:
        """Errors ``e`` now and the input deviation ``u`` applied over the next ``dt_s`` [s].

        ``cost``: the critic's ``target(e, u)`` where the caller has it already (the law's B).
        """
        if not self.settings.enabled or not (dt_s > 0.0 and math.isfinite(dt_s)):
            return
        self._hold_left_s -= dt_s
        if self.settings.criterion == 'cost':
            self._sample_cost(e, u, dt_s, cost)
            return
        if abs(dt_s - self._dt_s) > _DT_TOLERANCE * dt_s:
            self._resize(dt_s)
        n, size = self._n, self._n + 1
        head = self._head                  # the ring's oldest entry (once full)
        slot = (head + self._filled) % size
        critic = self.critic
        critic.phi(e, out=self._phi[slot])
        self._nrm[slot] = float(np.dot(e, e))
        self._cost[slot] = self._cost[slot + size] = (critic.target(e, u) if cost is None
                                                      else cost)
        if self._filled < n:
            self._filled += 1
            return
        self._head = (head + 1) % size     # slide by one period
        self._countdown -= 1
        if self._countdown > 0:
            return                         # the residual is sampled every _EVAL_S
        self._countdown = self._every
        # a whole interval: [head … slot]; the costs of the n periods from head
        start_nrm, end_nrm = self._nrm[head], self._nrm[slot]
        mean_sq = 0.5 * (start_nrm + end_nrm)
        scale = 1.0 / (mean_sq + self._floor_sq)
        a = (self._end_disc * self._phi[slot] - self._phi[head]) * (scale / (n * self._dt_s))
        b = float(self._disc @ self._cost[head:head + n]) * scale
        dt_s *= self._every                # the time this sample stands for
        root_dt = math.sqrt(dt_s)
        j = self._n_rows
        np.multiply(a, root_dt, out=self._rows[j])
        self._row_b[j] = b * root_dt
        self._n_rows = j + 1
        if j + 1 == _BATCH:
            self._flush()
        self._s_bb += b * b * dt_s
        self._t_window_s += dt_s
        if mean_sq >= self._min_error_sq:
            self._t_excited_s += dt_s
        if self._t_window_s >= self.settings.window_s:
            self._verdict()

    def _sample_cost(self, e: FloatArray, u: FloatArray, dt_s: float,
                     cost: float | None = None) -> None:
        """Criterion 'cost': learning windows and checkpoint windows in turn."""
        if self._hold_left_s > 0.0:
            return                         # held on the checkpoint after a revert
        self._cost_s += (self.critic.target(e, u) if cost is None else cost) * dt_s
        self._t_phase_s += dt_s
        if self._t_phase_s < self.settings.window_s:
            return
        critic = self.critic
        mean_cost = self._cost_s / self._t_phase_s
        self._cost_s = self._t_phase_s = 0.0
        if not self._probing:              # a learning window ended: now the checkpoint's
            self._learn_cost = mean_cost
            self._learned = critic.weights.copy()
            critic.set_weights(self.checkpoint)
            self._probing = True
            return
        self._probing = False
        self.residual_ratio = self._learn_cost / mean_cost if mean_cost > 0.0 else math.nan
        if self._learn_cost > (1.0 + self.settings.tolerance) * mean_cost:
            self.n_reverts += 1            # stay on the checkpoint, learning held
            self._hold_left_s = self.settings.hold_s
        else:
            self.checkpoint = self._learned
            critic.set_weights(self._learned)
            self.n_verified += 1

    def _flush(self) -> None:
        rows = self._rows[:self._n_rows]
        self._s_aa += rows.T @ rows
        self._s_ab += rows.T @ self._row_b[:self._n_rows]
        self._n_rows = 0

    def mean_square_residual(self, w: FloatArray) -> float:
        """The current window's time-mean squared residual of weights ``w`` (k,)."""
        self._flush()
        t = self._t_window_s
        if t <= 0.0:
            return math.nan
        return float(w @ self._s_aa @ w + 2.0 * (w @ self._s_ab) + self._s_bb) / t

    def _verdict(self) -> None:
        settings = self.settings
        critic = self.critic
        if self._t_excited_s >= settings.min_excited_share * self._t_window_s:
            r_learned = self.mean_square_residual(critic.weights)
            r_warm = self.mean_square_residual(critic.warm_start)
            self.residual_ratio = r_learned / r_warm if r_warm > 0.0 else math.nan
            self._unverified = False
            if r_learned > (1.0 + settings.tolerance) * r_warm:
                critic.set_weights(self.checkpoint)
                self.n_reverts += 1
                self._hold_left_s = settings.hold_s
            else:
                self.checkpoint = critic.weights.copy()
                self.n_verified += 1
        else:
            self._unverified = True
            self.n_unverified += 1
        self._clear_window()

    def _clear_window(self) -> None:
        """Start a new compared window: its sums and times at zero."""
        self._s_aa.fill(0.0)
        self._s_ab.fill(0.0)
        self._s_bb = 0.0
        self._n_rows = 0
        self._t_window_s = 0.0
        self._t_excited_s = 0.0

    def convergence(self) -> tuple[float, ...]:
        """Values of :data:`GUARD_LABELS`.

        Verified windows, reverts, unverified windows, holding (1/0), the last verdict's
        ratio learned / checkpoint (cost) or learned / warm start (residual).
        """
        return (float(self.n_verified), float(self.n_reverts), float(self.n_unverified),
                0.0 if self.allows else 1.0, self.residual_ratio)
