"""Critic of the ADP / H-infinity tracker: quadratic basis, value, policies, adaptive law.

Paper Eq. 13–24 and Eq. 30, ROS-free.  The critic approximates the value of the discounted
zero-sum game by V̂(e) = Ŵᵀφ(e) with φ(e) = all quadratic monomials e_i·e_j, i ≤ j, in the
order of Eq. 30 (e1², e1e2, e1e3, e1e4, e2², e2e3, e2e4, e3², e3e4, e4² for n = 4).

The adaptive law (Zhao, Na & Gao 2022, Eq. 16–24)

    A = −γφ + ∇φ(e)·(f + g u)          B = γ_z²(e) + eᵀQe + uᵀRu
    Ė = −ηE + AAᵀ                       Ȯ = −ηO + AB
    N = EŴ + O                          Ŵ̇ = −ξN

is stiff (η = 100 1/s, ξ·|E| large), so it is discretized over one control period Δt with A, B
held constant: E and O by their exact exponential solution, Ŵ by one backward-Euler step
(I + ξΔt·E⁺)Ŵ⁺ = Ŵ − ξΔt·O⁺, which is unconditionally stable (E⁺ is positive semidefinite).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import lapack

from adp_tracker.controllers.api import FloatArray

__all__ = ['BOUND_MODES', 'NORMALIZATIONS', 'Critic', 'CriticConfig', 'basis_pairs',
           'basis_size', 'quadratic_basis', 'quadratic_basis_jacobian',
           'quadratic_form_from_weights', 'weight_labels', 'weights_from_quadratic_form']

#: the uncertainty-bound term γ_z²(e) of Eq. 17: 0, a constant, or coeff·‖e‖²
BOUND_MODES = ('zero', 'constant', 'quadratic')
NORMALIZATIONS = ('none', 'error_norm')

IndexArray = NDArray[np.intp]


def basis_size(n_states: int) -> int:
    """Number of quadratic monomials e_i·e_j, i ≤ j, of ``n_states`` errors."""
    return n_states * (n_states + 1) // 2


def basis_pairs(n_states: int) -> tuple[IndexArray, IndexArray]:
    """Index arrays (i, j), i ≤ j, of the basis terms in Eq. 30 order (row-major triangle)."""
    i_idx, j_idx = np.triu_indices(n_states)
    return i_idx.astype(np.intp), j_idx.astype(np.intp)


def weight_labels(n_states: int, prefix: str = 'e') -> tuple[str, ...]:
    """Labels 'w_e1e1', 'w_e1e2', … of the weights (1-based error indices)."""
    i_idx, j_idx = basis_pairs(n_states)
    return tuple(f'w_{prefix}{i + 1}{prefix}{j + 1}' for i, j in zip(i_idx, j_idx, strict=True))


def quadratic_basis(e: FloatArray) -> FloatArray:
    """φ(e): (k,) quadratic monomials of the error vector ``e`` (n,), Eq. 30 order."""
    e = np.asarray(e, dtype=float)
    i_idx, j_idx = basis_pairs(e.shape[0])
    return e[i_idx] * e[j_idx]


def quadratic_basis_jacobian(e: FloatArray) -> FloatArray:
    """∇φ(e): (k, n) Jacobian, row r = ∂(e_i e_j)/∂e."""
    e = np.asarray(e, dtype=float)
    n = e.shape[0]
    i_idx, j_idx = basis_pairs(n)
    rows = np.arange(i_idx.shape[0])
    jac = np.zeros((i_idx.shape[0], n))
    jac[rows, i_idx] += e[j_idx]
    jac[rows, j_idx] += e[i_idx]
    return jac


def weights_from_quadratic_form(p: FloatArray) -> FloatArray:
    """Weights W with Wᵀφ(e) = eᵀPe: W_ii = P_ii, W_ij = P_ij + P_ji (= 2P_ij if symmetric)."""
    p = np.asarray(p, dtype=float)
    i_idx, j_idx = basis_pairs(p.shape[0])
    w = p[i_idx, j_idx] + p[j_idx, i_idx]
    diag = i_idx == j_idx
    w[diag] *= 0.5
    return w


def quadratic_form_from_weights(w: FloatArray, n_states: int) -> FloatArray:
    """Symmetric P with eᵀPe = Wᵀφ(e)."""
    i_idx, j_idx = basis_pairs(n_states)
    p = np.zeros((n_states, n_states))
    p[i_idx, j_idx] = 0.5 * np.asarray(w, dtype=float)
    p = p + p.T
    return p


@dataclass(frozen=True)
class CriticConfig:
    """Parameters of the critic and its adaptive law (defaults = paper Eq. 29).

    ``gamma`` is the discount rate of Eq. 6 [1/s] (−γV in Eq. 8, −γφ in Eq. 16).
    ``attenuation`` is the H∞ level in ẑ = 1/(2·att²)·hᵀ∇φᵀŴ (Eq. 11/15); the paper uses the
    same symbol γ for both, so ``None`` means "= gamma" (the literal reading).
    ``bound_mode`` / ``bound_coeff`` select the uncertainty-bound term γ_z²(e) of Eq. 17:
    'zero' (0), 'constant' (coeff) or 'quadratic' (coeff·‖e‖²).
    ``weight_norm_max``: above this norm (or if non-finite) the weights are reset.
    ``require_positive_definite``: reject (skip) an update whose V̂ = eᵀPe is not positive
    definite (parameter projection onto the Lyapunov-function cone; not in the paper).
    ``normalization``: 'none' (the paper) or 'error_norm': A and B are both divided by
    (‖e‖² + ``normalization_floor_m``²) before entering the filters. Both are quadratic in e,
    so this is a weighted least squares with the same solution W; it makes the learning speed
    independent of the error size (otherwise E ∝ ‖e‖⁴ and the law is idle near e = 0).
    """

    n_states: int = 4
    gamma: float = 0.5
    attenuation: float | None = None
    eta: float = 100.0
    xi: float = 50.0
    q_diag: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    r_diag: tuple[float, ...] = (0.01, 0.01)
    bound_mode: str = 'zero'
    bound_coeff: float = 0.0
    weight_norm_max: float = 1.0e6
    normalization: str = 'none'
    normalization_floor_m: float = 0.01
    require_positive_definite: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.n_states, int) or self.n_states < 1:
            raise ValueError(f'n_states: must be an int >= 1, got {self.n_states!r}')
        for name in ('gamma', 'eta', 'xi', 'bound_coeff'):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f'{name}: must be finite and >= 0, got {value}')
        if self.attenuation is not None and not (math.isfinite(self.attenuation)
                                                 and self.attenuation > 0.0):
            raise ValueError(f'attenuation: must be finite and > 0 (or None), '
                             f'got {self.attenuation}')
        if len(self.q_diag) != self.n_states:
            raise ValueError(f'q_diag: needs {self.n_states} entries, got {len(self.q_diag)}')
        if any(not math.isfinite(v) or v < 0.0 for v in self.q_diag):
            raise ValueError(f'q_diag: entries must be finite and >= 0, got {self.q_diag}')
        if len(self.r_diag) < 1 or any(not math.isfinite(v) or v <= 0.0 for v in self.r_diag):
            raise ValueError(f'r_diag: entries must be finite and > 0, got {self.r_diag}')
        if self.bound_mode not in BOUND_MODES:
            raise ValueError(f'bound_mode: must be one of {BOUND_MODES}, got {self.bound_mode!r}')
        if self.normalization not in NORMALIZATIONS:
            raise ValueError(f'normalization: must be one of {NORMALIZATIONS}, '
                             f'got {self.normalization!r}')
        if not (math.isfinite(self.normalization_floor_m) and self.normalization_floor_m > 0.0):
            raise ValueError(f'normalization_floor_m: must be > 0, '
                             f'got {self.normalization_floor_m}')
        if not (self.weight_norm_max > 0.0):
            raise ValueError(f'weight_norm_max: must be > 0, got {self.weight_norm_max}')

    @property
    def n_weights(self) -> int:
        """Number of basis terms / weights."""
        return basis_size(self.n_states)

    @property
    def attenuation_level(self) -> float:
        """The H∞ attenuation level used by ẑ (``attenuation`` or ``gamma``)."""
        return self.gamma if self.attenuation is None else self.attenuation


class Critic:
    """Quadratic critic V̂ = Ŵᵀφ(e) with the discretized adaptive law of Eq. 16–24.

    ``w0`` (k,) is the warm start, ``e0`` (k, k) and ``o0`` (k,) the initial filter states
    (default zero, as the paper's text says; Eq. 29 uses E(0) = I, O(0) = 1).
    Attributes the caller may log: ``weights`` (k,), ``n_resets`` (weight resets so far),
    ``last_reset_reason`` ('' or why).
    """

    def __init__(self, config: CriticConfig, w0: FloatArray, e0: FloatArray | None = None,
                 o0: FloatArray | None = None) -> None:
        self.config = config
        n, k = config.n_states, config.n_weights
        self._w0 = self._checked(w0, (k,), 'w0')
        self._e0 = np.zeros((k, k)) if e0 is None else self._checked(e0, (k, k), 'e0')
        self._o0 = np.zeros(k) if o0 is None else self._checked(o0, (k,), 'o0')
        if np.linalg.norm(self._w0) > config.weight_norm_max:
            raise ValueError('w0: norm is above weight_norm_max')
        self._i_idx, self._j_idx = basis_pairs(n)
        self._flat_ij = self._i_idx * n + self._j_idx
        self._flat_ji = self._j_idx * n + self._i_idx
        self._q = np.asarray(config.q_diag, dtype=float)
        self._r = np.asarray(config.r_diag, dtype=float)
        self._r_inv_half = 0.5 / self._r
        self._pairs = tuple(zip(self._i_idx.tolist(), self._j_idx.tolist(), strict=True))
        self._q_list, self._r_list = self._q.tolist(), self._r.tolist()
        self._lhs = np.empty((k, k))
        self._eye = np.eye(k)
        # M = ∇²V̂ from W in one product: M_ii = 2W_ii, M_ij = M_ji = W_ij (one term each)
        self._w_to_m = np.zeros((k, n * n))
        self._w_to_m[np.arange(k), self._flat_ij] += 1.0
        self._w_to_m[np.arange(k), self._flat_ji] += 1.0
        self._decay_dt_s = math.nan        # the period the cached filter factors are for
        self._decay = self._gain = 0.0
        self.labels = weight_labels(n)
        self.n_resets = 0
        #: updates skipped because they would make V̂ indefinite (require_positive_definite)
        self.n_rejected = 0
        self.last_reset_reason = ''
        self.reset()

    @staticmethod
    def _checked(value: FloatArray, shape: tuple[int, ...], name: str) -> FloatArray:
        arr = np.array(value, dtype=float)
        if arr.shape != shape:
            raise ValueError(f'{name}: expected shape {shape}, got {arr.shape}')
        if not np.all(np.isfinite(arr)):
            raise ValueError(f'{name}: must be finite')
        return arr

    # ----------------------------------------------------------------- state
    def reset(self) -> None:
        """Weights to the warm start, E and O to their initial values (no reset counted)."""
        self.weights = self._w0.copy()
        self.e_filter = self._e0.copy()
        self.o_filter = self._o0.copy()
        self._grad_matrix = np.zeros((self.config.n_states, self.config.n_states))
        self._refresh_grad_matrix()

    def set_weights(self, w: FloatArray) -> None:
        """Overwrite the current weights (k,) (e.g. for a hand-checked test)."""
        self.weights = self._checked(w, (self.config.n_weights,), 'weights')
        self._refresh_grad_matrix()

    def rebase_warm_start(self, w0: FloatArray) -> FloatArray:
        """A new warm start ``w0`` (k,); what was learned (Ŵ − the old warm start) stays on it.

        Returns the shift w0 − old warm start. Weights that would leave the norm bound
        restart at ``w0``.
        """
        w0 = self._checked(w0, (self.config.n_weights,), 'w0')
        if np.linalg.norm(w0) > self.config.weight_norm_max:
            raise ValueError('w0: norm is above weight_norm_max')
        shift = w0 - self._w0
        weights = self.weights + shift
        self.weights = weights if np.linalg.norm(weights) <= self.config.weight_norm_max \
            else w0.copy()
        self._w0 = w0
        self._refresh_grad_matrix()
        return shift

    @property
    def warm_start(self) -> FloatArray:
        """Copy of the warm-start weights."""
        return self._w0.copy()

    def _refresh_grad_matrix(self) -> None:
        # ∇φ(e)ᵀŴ = M e with M_ii = 2W_ii, M_ij = M_ji = W_ij (= ∇V̂).
        m = self._grad_matrix
        m.fill(0.0)
        flat = m.reshape(-1)
        flat[self._flat_ij] = self.weights
        flat[self._flat_ji] += self.weights

    # ----------------------------------------------------------------- evaluation
    def phi(self, e: FloatArray, out: FloatArray | None = None) -> FloatArray:
        """φ(e) (k,), written into ``out`` (k,) when given."""
        return np.multiply(e[self._i_idx], e[self._j_idx], out=out)

    def jacobian(self, e: FloatArray) -> FloatArray:
        """∇φ(e) (k, n)."""
        return quadratic_basis_jacobian(e)

    def value(self, e: FloatArray) -> float:
        """V̂(e) = Ŵᵀφ(e) (Eq. 13)."""
        return float(self.weights @ self.phi(e))

    def value_gradient(self, e: FloatArray) -> FloatArray:
        """∇φ(e)ᵀŴ (n,) = dV̂/de."""
        return self._grad_matrix @ e

    def control(self, e: FloatArray, g: FloatArray) -> FloatArray:
        """Û = −½R⁻¹g(e)ᵀ∇φ(e)ᵀŴ (Eq. 14/28); ``g`` is (n, m)."""
        return -self._r_inv_half * (g.T @ (self._grad_matrix @ e))

    def disturbance(self, e: FloatArray, h: FloatArray) -> FloatArray:
        """Worst-case ẑ = 1/(2·att²)·h(e)ᵀ∇φ(e)ᵀŴ (Eq. 15); ``h`` is (n, p)."""
        att = self.config.attenuation_level
        return (0.5 / (att * att)) * (h.T @ (self._grad_matrix @ e))

    def regressor(self, e: FloatArray, e_dot: FloatArray) -> FloatArray:
        """A = −γφ(e) + ∇φ(e)·ė (Eq. 16) with ė = f + g u the model error rate (n,)."""
        # on floats: the same products in the same order as the array expression
        # −γ·(e_i·e_j) + e_i·ė_j + e_j·ė_i, without ~10 small array operations
        g = -self.config.gamma
        el, dl = e.tolist(), e_dot.tolist()
        return np.array([g * (el[i] * el[j]) + el[i] * dl[j] + el[j] * dl[i]
                         for i, j in self._pairs])

    def target(self, e: FloatArray, u: FloatArray) -> float:
        """B = γ_z²(e) + eᵀQe + uᵀRu (Eq. 17)."""
        # on floats, summed in order as np.dot does these few terms (runs bit-identical)
        el, ul = e.tolist(), u.tolist()
        if len(el) != len(self._q_list) or len(ul) != len(self._r_list):
            cost = float(np.dot(self._q * e, e) + np.dot(self._r * u, u))   # broadcast Q, R
        else:
            cost = 0.0
            for q_i, e_i in zip(self._q_list, el, strict=True):
                cost += (q_i * e_i) * e_i
            cost_u = 0.0
            for r_i, u_i in zip(self._r_list, ul, strict=True):
                cost_u += (r_i * u_i) * u_i
            cost += cost_u
        mode = self.config.bound_mode
        if mode == 'constant':
            cost += self.config.bound_coeff
        elif mode == 'quadratic':
            cost += self.config.bound_coeff * float(np.dot(e, e))
        return cost

    # ----------------------------------------------------------------- learning
    def update_ab(self, a: FloatArray, b: float, dt_s: float) -> bool:
        """One step of the law with regressor ``a`` (k,) and target ``b`` held over ``dt_s``.

        Returns True if the weights were reset (non-finite or norm above the bound).
        """
        cfg = self.config
        if not dt_s > 0.0:
            return False
        if dt_s != self._decay_dt_s:   # the period rarely changes: cache its factors
            eta = cfg.eta
            self._decay = math.exp(-eta * dt_s)
            self._gain = (1.0 - self._decay) / eta if eta > 0.0 else dt_s
            self._decay_dt_s = dt_s
        decay, gain = self._decay, self._gain
        e_f = self.e_filter
        e_f *= decay
        e_f += np.multiply.outer(gain * a, a)
        o_f = self.o_filter
        o_f *= decay
        o_f += (gain * b) * a
        return self.step_weights(e_f, o_f, dt_s, cfg.xi)

    def step_weights(self, e_mat: FloatArray, o_vec: FloatArray, dt_s: float,
                     xi: float) -> bool:
        """One backward-Euler step of Ŵ̇ = −ξ(EŴ + O) over ``dt_s`` [s], with every guard.

        ``e_mat`` (k, k) must be positive semidefinite, ``o_vec`` (k,). A non-finite or too
        large result resets the weights (returns True); with ``require_positive_definite`` an
        update that makes V̂ indefinite is skipped (``n_rejected`` counts it).
        """
        step = xi * dt_s
        if step > 0.0:
            # (I + ξΔt·E) is symmetric positive definite: Cholesky solve (LAPACK dposv)
            lhs = self._lhs
            np.multiply(e_mat, step, out=lhs)
            lhs += self._eye               # (cheaper than adding 1 on lhs.flat[::k + 1])
            _, w_new, info = lapack.dposv(lhs, self.weights - step * o_vec)
            if info != 0:
                return self._reset_weights('non-finite or indefinite filter state')
        else:
            w_new = self.weights.copy()
        return self.accept_weights(w_new)

    def accept_weights(self, w_new: FloatArray) -> bool:
        """Take ``w_new`` (k,) as the weights, with the guards of :meth:`step_weights`.

        Non-finite or above the norm bound: reset (returns True); indefinite with
        ``require_positive_definite``: skipped (``n_rejected``).
        """
        cfg = self.config
        norm_sq = float(np.dot(w_new, w_new))
        if not math.isfinite(norm_sq):
            return self._reset_weights('non-finite weights')
        if norm_sq > cfg.weight_norm_max ** 2:
            return self._reset_weights('weight norm above weight_norm_max')
        if cfg.require_positive_definite:
            m = (w_new @ self._w_to_m).reshape(self._grad_matrix.shape)
            if lapack.dpotrf(m)[1] != 0:      # M = 2P not positive definite
                self.n_rejected += 1
                return False
            self.weights = w_new
            self._grad_matrix = m
            return False
        self.weights = w_new
        self._refresh_grad_matrix()
        return False

    def update(self, e: FloatArray, e_dot: FloatArray, u: FloatArray, dt_s: float,
               target: float | None = None) -> bool:
        """One step of the adaptive law from error ``e``, model rate ``e_dot``, control ``u``.

        ``target``: :meth:`target` of (e, u) where the caller has it already.
        Returns True if the weights were reset.
        """
        a = self.regressor(e, e_dot)
        b = self.target(e, u) if target is None else target
        if self.config.normalization == 'error_norm':
            scale = 1.0 / (float(np.dot(e, e)) + self.config.normalization_floor_m ** 2)
            a *= scale
            b *= scale
        return self.update_ab(a, b, dt_s)

    def check_weights(self) -> bool:
        """Reset the weights if they are non-finite or above the bound; True if reset."""
        norm_sq = float(np.dot(self.weights, self.weights))
        if not math.isfinite(norm_sq):
            return self._reset_weights('non-finite weights')
        if norm_sq > self.config.weight_norm_max ** 2:
            return self._reset_weights('weight norm above weight_norm_max')
        return False

    def _reset_weights(self, reason: str) -> bool:
        self.n_resets += 1
        self.last_reset_reason = reason
        self.reset()
        return True
