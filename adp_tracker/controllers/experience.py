"""Simulated experience of the design model for the critic's law (ROS-free).

The paper's law fits Ŵ to the Hamiltonian residual at the one error the robot has, so only the
directions the closed loop excites are learned: near a good warm start that is odometry noise
and the turns, and from a poor start (0.5 × or 0.2 × the Riccati critic) the law drifts in
the directions it sees instead of correcting the others. Model-based reinforcement learning
(Kamalapurkar, Walters, Dixon, *Model-based reinforcement learning for approximate optimal
regulation*, Automatica 64, 2016) evaluates the same residual at extrapolated errors as well,
with the model the law already uses. Here the model is the controller's linearized path-frame
error model at the design point (``linearized_error_model``: the path's speed, the crab of
``robust.design_for_crab``) and the points are the n unit errors and the n(n−1)/2 sums of two,
which excite every basis term. For the policy Û(e) = −½R⁻¹Bᵀ∇V̂ of the current weights the
samples

    a_k = −γφ(e_k) + ∇φ(e_k)(A e_k + B Û(e_k)),   b_k = e_kᵀQe_k + Û(e_k)ᵀRÛ(e_k)

make one square linear system a·W = −b whose solution is that policy's value on the model (for
a quadratic basis and a linear model exactly: the Lyapunov equation of the closed loop). The
weights move toward it at ``learning.experience_rate_1_s``, Ŵ ← Ŵ + (1 − e^{−κT})(W_π − Ŵ)
every ``learning.experience_interval_s`` T: policy evaluation and improvement in one relaxed
step (Kleinman's iteration), whose fixed point is the Riccati solution of the design model.
The law's own data term acts on top. Units and defaults: docs/controller.md.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import lapack

from adp_tracker.controllers.api import FloatArray
from adp_tracker.controllers.critic import basis_pairs, quadratic_form_from_weights

__all__ = ['ModelExperience', 'experience_points']

#: models whose parts :class:`ModelExperience` keeps (one per crab the design visited)
_PREPARED_MAX = 256


def experience_points(n_states: int) -> FloatArray:
    """The extrapolation errors (n(n+1)/2, n): unit errors, then the sums of two of them.

    Their quadratic bases are linearly independent, so the samples determine every weight.
    """
    eye = np.eye(n_states)
    sums = [eye[i] + eye[j] for i in range(n_states) for j in range(i + 1, n_states)]
    return np.vstack([eye, *sums]) if sums else eye


class ModelExperience:
    """The value of the critic's policy on a linear model, from samples at fixed errors.

    ``q_diag`` (n,), ``r_diag`` (m,): the stage cost; ``gamma_1_s``: the discount rate [1/s].
    :meth:`policy_value` answers W_π for weights ``w`` on the model (A, B); :meth:`relax`
    moves weights toward it over a time [s]. In a control loop: :meth:`due` once per period
    of learnable time, and when it says so :meth:`relax_due` (``rate_1_s`` [1/s] every
    ``interval_s`` [s]).
    """

    def __init__(self, q_diag: tuple[float, ...], r_diag: tuple[float, ...],
                 gamma_1_s: float, rate_1_s: float = 0.5, interval_s: float = 0.1) -> None:
        self.rate_1_s, self.interval_s = rate_1_s, interval_s
        self._due_s = 0.0                  # learnable time since the last step [s]
        n = len(q_diag)
        self._points = experience_points(n)
        self._i, self._j = basis_pairs(n)
        self._r_inv_half = 0.5 / np.asarray(r_diag, dtype=float)
        self._r = np.asarray(r_diag, dtype=float)
        self._gamma = gamma_1_s
        p = self._points
        self._phi = p[:, self._i] * p[:, self._j]          # φ(e_k), (N, k)
        self._cost_q = (p * p) @ np.asarray(q_diag, dtype=float)   # e_kᵀQe_k, (N,)
        k = self._phi.shape[1]
        # ∇V̂ at the points for each unit weight l (∇V̂ = 2P e), (k, N, n): model-free
        hessians = np.stack([2.0 * quadratic_form_from_weights(unit, n) for unit in np.eye(k)])
        self._grads = np.einsum('nj,ljk->lnk', p, hessians)
        #: the parts of models seen before, by the models' identity (which they hold)
        self._prepared: dict[tuple[int, int], tuple[FloatArray, ...]] = {}
        self._model_a: FloatArray | None = None      # the (A, B) the parts below are for
        self._model_b: FloatArray | None = None
        self._a_model = np.zeros((k, k))
        self._u_basis = np.zeros((k, k * len(r_diag)))
        self._a_basis = np.zeros((k, k * k))

    def _prepare(self, a_mat: FloatArray, b_mat: FloatArray) -> None:
        """The samples' parts that depend on the model only (kept per (A, B) objects).

        Û(e_k) and so a_k are linear in the weights: Û = Σ_l w_l·U_l, a = a_A + Σ_l w_l·A_l.
        """
        if a_mat is self._model_a and b_mat is self._model_b:
            return
        key = (id(a_mat), id(b_mat))
        kept = self._prepared.get(key)
        if kept is not None and kept[0] is a_mat and kept[1] is b_mat:
            self._model_a, self._model_b, self._a_model, self._u_basis, self._a_basis = kept
            return
        p, i, j = self._points, self._i, self._j
        k = self._phi.shape[1]

        def rates_basis(e_dot: FloatArray) -> FloatArray:       # ∇φ(e_k)·ė_k, (N, k)
            return e_dot[:, i] * p[:, j] + p[:, i] * e_dot[:, j]

        self._a_model = rates_basis(p @ a_mat.T) - self._gamma * self._phi
        # U_l: the policy at the points for the unit weight l, (k, N, m)
        u_basis = -(self._grads @ b_mat) * self._r_inv_half     # (k, N, m)
        e_dot = u_basis @ b_mat.T                               # (k, N, n): all l at once
        a_basis = e_dot[:, :, i] * p[:, j] + p[:, i] * e_dot[:, :, j]   # rates_basis per l
        # flattened for one product with w each: (k, N·m), (k, N·k)
        self._u_basis = u_basis.reshape(k, -1)
        self._a_basis = a_basis.reshape(k, -1)
        self._model_a, self._model_b = a_mat, b_mat
        if len(self._prepared) >= _PREPARED_MAX:
            self._prepared.clear()
        self._prepared[key] = (a_mat, b_mat, self._a_model, self._u_basis, self._a_basis)

    def policy_value(self, w: FloatArray, a_mat: FloatArray, b_mat: FloatArray
                     ) -> FloatArray | None:
        """W_π of the policy of ``w`` (k,) on ė = A e + B u; None where it has none (singular).

        (A, B) are taken as unchanged while they are the same objects (do not modify them).
        """
        self._prepare(a_mat, b_mat)
        shape = self._a_model.shape
        u = (w @ self._u_basis).reshape(shape[0], -1)            # Û(e_k), (N, m)
        a = self._a_model + (w @ self._a_basis).reshape(shape)
        b = self._cost_q + (u * u) @ self._r
        _, _, w_pi, info = lapack.dgesv(a, -b)        # LU (LAPACK), a few µs on 10×10
        return w_pi if info == 0 and math.isfinite(float(w_pi @ w_pi)) else None

    def relax(self, w: FloatArray, a_mat: FloatArray, b_mat: FloatArray, rate_1_s: float,
              span_s: float) -> FloatArray | None:
        """``w`` moved toward its policy's value over ``span_s`` [s] at ``rate_1_s`` [1/s].

        Exactly (1 − e^{−rate·span}) of the way, so the step means the same at every control
        rate. None where the policy has no value on the model.
        """
        w_pi = self.policy_value(w, a_mat, b_mat)
        if w_pi is None:
            return None
        return w + (1.0 - math.exp(-rate_1_s * span_s)) * (w_pi - w)

    def restart(self) -> None:
        """The interval from zero (a reset of the controller)."""
        self._due_s = 0.0

    def due(self, dt_s: float) -> bool:
        """``dt_s`` [s] more of learnable time; True once ``interval_s`` has passed."""
        self._due_s += dt_s
        return self._due_s >= self.interval_s

    def relax_due(self, w: FloatArray, a_mat: FloatArray, b_mat: FloatArray
                  ) -> FloatArray | None:
        """:meth:`relax` over the time since the last step, which restarts the interval."""
        span_s, self._due_s = self._due_s, 0.0
        return self.relax(w, a_mat, b_mat, self.rate_1_s, span_s)
