"""``lqr_i``'s Riccati design and its low-gain schedule for a rate-limited steering (ROS-free).

The model (path frame, linearized at speed v, wheelbase L; see ``lqr_i``): state
x = [∫e_c, e_c, e_ψ, e_δ] with u = δ̇ − δ̇_ff, or with the steering actuator's lag τ the
fifth state x₅ = r − δ̇_ff (the wheel's rate r, ṙ = (u_c − r)/τ). K = R⁻¹BᵀP from the
continuous Riccati equation with Q = q_scale·diag(q_diag) (Q₅ = 0) and R.

Low-gain schedule (:class:`LowGainSchedule`): a linear law on a chain of integrators whose
input saturates is only locally stable. Far from the path the rate demand |K·x| is many
times the rate limit, the limit cuts the loop gain, and a loop that is stable only above a
gain (the chain's phase) falls into a growing steering oscillation. The classic remedy
(scheduled low-gain feedback, Lin & Saberi): a family of designs with Q scaled by
ε = 1, 2^-½, …, ε_min, each with its Lyapunov function V_ε = xᵀP_εx and the level
c_ε = u_max²/(K_ε P_ε⁻¹ K_εᵀ) below which |K_ε·x| ≤ u_max holds on the whole level set.
Each step uses the highest-gain design whose level set holds the state (V_ε(x) ≤ c_ε),
interpolated between the two neighbouring designs where V_ε(x)/c_ε crosses 1 (the gains stay
continuous in x). Near the path that is the nominal design (ε = 1).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from adp_tracker.controllers.api import FloatArray

__all__ = ['LowGainSchedule', 'lower_gain_margin', 'lqr_design', 'lqr_model', 'riccati_fast',
           'saturation_depth']

#: largest relative Riccati residual :func:`riccati_fast` takes from the eigenvectors
_RESIDUAL_MAX = 1e-9

#: the Q scales of the low-gain family: 1, 2^-1/2, … down to 2^-12
Q_SCALES = tuple(2.0 ** (-0.5 * k) for k in range(25))


def lqr_design(speed_m_s: float, wheelbase_m: float, q_diag: tuple[float, ...],
               r_steer_rate: float, steer_lag_s: float = 0.0,
               q_scale: float = 1.0) -> tuple[FloatArray, FloatArray]:
    """(K, P) of the continuous LQR at speed v [m/s]: K shape (n,), P (n, n), n = 4 or 5."""
    a_mat, b_mat = lqr_model(speed_m_s, wheelbase_m, steer_lag_s)
    n = a_mat.shape[0]
    q_mat = q_scale * np.diag([*q_diag, 0.0][:n])
    p = None if q_scale == 1.0 else _care_eig(a_mat, b_mat, q_mat, r_steer_rate)
    if p is None:
        p = np.asarray(scipy.linalg.solve_continuous_are(a_mat, b_mat, q_mat,
                                                         np.array([[r_steer_rate]])),
                       dtype=float)
    return np.asarray((b_mat.T @ p)[0] / r_steer_rate, dtype=float), p


def lqr_model(speed_m_s: float, wheelbase_m: float,
              steer_lag_s: float = 0.0) -> tuple[FloatArray, FloatArray]:
    """(A, B) of the design model at speed v (4 states, or 5 with the steering lag τ)."""
    n = 5 if steer_lag_s > 0.0 else 4
    a_mat = np.zeros((n, n))
    a_mat[0, 1] = 1.0
    a_mat[1, 2] = speed_m_s
    a_mat[2, 3] = speed_m_s / wheelbase_m
    b_mat = np.zeros((n, 1))
    if n == 5:
        a_mat[3, 4] = 1.0
        a_mat[4, 4] = -1.0 / steer_lag_s
        b_mat[4, 0] = 1.0 / steer_lag_s
    else:
        b_mat[3, 0] = 1.0
    return a_mat, b_mat


def lower_gain_margin(a_mat: FloatArray, b_mat: FloatArray, gain: FloatArray) -> float:
    """The smallest factor s of the loop gain with A − s·B·K still stable (bisection, 1e-4).

    A chain of integrators under state feedback is conditionally stable: too little gain
    (a saturated input's describing function) is unstable too. 1.0 when s = 1 is unstable.
    """
    def stable(s: float) -> bool:
        return bool(np.linalg.eigvals(a_mat - s * (b_mat @ gain[None, :])).real.max() < 0.0)

    if not stable(1.0):
        return 1.0
    lo, hi = 0.0, 1.0
    while hi - lo > 1e-4:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if stable(mid) else (mid, hi)
    return hi


def saturation_depth(gain_margin: float) -> float:
    """The input amplitude a (in multiples of the limit) where a saturation keeps that gain.

    The describing function N(a) = (2/π)·(asin(1/a) + √(1 − 1/a²)/a) falls to
    ``gain_margin`` at a (1 if the margin is ≥ 1).
    """
    if gain_margin >= 1.0:
        return 1.0
    lo, hi = 1.0, 1e6
    while hi / lo > 1.0 + 1e-6:
        mid = math.sqrt(lo * hi)
        n = (2.0 / math.pi) * (math.asin(1.0 / mid) + math.sqrt(1.0 - 1.0 / mid ** 2) / mid)
        lo, hi = (mid, hi) if n > gain_margin else (lo, mid)
    return lo


def _stable_subspace(a_mat: FloatArray, g_mat: FloatArray, q_mat: FloatArray
                     ) -> FloatArray | None:
    """The stable eigenvectors (2n, n) of the Hamiltonian [[A, −G], [−Q, −Aᵀ]], G = BR⁻¹Bᵀ.

    None unless exactly n eigenvalues are stable.
    """
    n = a_mat.shape[0]
    w, vecs = np.linalg.eig(np.block([[a_mat, -g_mat], [-q_mat, -a_mat.T]]))
    stable = vecs[:, w.real < 0.0]
    return stable if stable.shape[1] == n else None


def _care_eig(a_mat: FloatArray, b_mat: FloatArray, q_mat: FloatArray,
              r: float) -> FloatArray | None:
    """P from the stable eigenvectors of the Hamiltonian, or None when they are unusable.

    About 20× faster than scipy's QZ on these small systems (scipy then solves).
    """
    n = a_mat.shape[0]
    stable = _stable_subspace(a_mat, (b_mat @ b_mat.T) / r, q_mat)
    if stable is None:
        return None
    try:
        p = np.real(stable[n:] @ np.linalg.inv(stable[:n]))
    except np.linalg.LinAlgError:
        return None
    p = 0.5 * (p + p.T)
    if not np.all(np.isfinite(p)):
        return None
    return np.asarray(p, dtype=float)


def riccati_fast(a_mat: FloatArray, b_mat: FloatArray, q_mat: FloatArray,
                 r_diag: tuple[float, ...]) -> FloatArray:
    """The stabilizing P of AᵀP + PA − PBR⁻¹BᵀP + Q = 0 with R = diag(``r_diag``).

    From the Hamiltonian's stable eigenvectors (~85 µs for n = 4 against ~600 µs for scipy's
    QZ): a design inside a control step. Where they are unusable or the residual is above
    1e-9 of ‖Q‖ + ‖PBR⁻¹BᵀP‖, scipy's ``solve_continuous_are`` solves instead.
    """
    n = a_mat.shape[0]
    r = np.asarray(r_diag, dtype=float)
    g = (b_mat / r) @ b_mat.T
    stable = _stable_subspace(a_mat, g, q_mat)
    p = None
    if stable is not None:
        try:
            p = np.real(np.linalg.solve(stable[:n].T, stable[n:].T).T)
        except np.linalg.LinAlgError:
            p = None
    if p is not None and np.all(np.isfinite(p)):
        p = 0.5 * (p + p.T)
        quad = p @ g @ p
        residual = a_mat.T @ p + p @ a_mat - quad + q_mat
        if np.abs(residual).max() <= _RESIDUAL_MAX * (np.abs(q_mat).max() + np.abs(quad).max()):
            return np.asarray(p, dtype=float)
    return np.asarray(scipy.linalg.solve_continuous_are(a_mat, b_mat, q_mat, np.diag(r)),
                      dtype=float)


class LowGainSchedule:
    """The low-gain family on a speed grid; :meth:`gain` picks K for a speed and a state.

    ``speeds_m_s`` (ascending, ≥ 2), the design (as :func:`lqr_design`) and the steering-rate
    limit ``rate_max_rad_s`` (> 0, finite). A design's level set may ask up to
    ``saturation_depth(lower_gain_margin)`` times the limit (the saturation's describing
    function stays above the nominal loop's lower gain margin, at each grid speed).
    ``q_scale`` is the ε of the last :meth:`gain` (1 = the nominal design).
    """

    def __init__(self, speeds_m_s: FloatArray, wheelbase_m: float, q_diag: tuple[float, ...],
                 r_steer_rate: float, steer_lag_s: float, rate_max_rad_s: float) -> None:
        self.speeds_m_s = np.asarray(speeds_m_s, dtype=float)
        self._design = (wheelbase_m, tuple(q_diag), r_steer_rate, steer_lag_s)
        self._rate_max_sq = rate_max_rad_s ** 2
        self._rows: dict[int, tuple[FloatArray, FloatArray]] = {}
        self._eps = np.asarray(Q_SCALES)
        for i in range(len(self.speeds_m_s)):   # all now: no design inside a control step
            self._row(i)
        self.q_scale = 1.0

    def _row(self, i: int) -> tuple[FloatArray, FloatArray]:
        """The family at grid speed i: K (E, n) and P/c (E, n, n) (designed once)."""
        row = self._rows.get(i)
        if row is None:
            wheelbase_m, q_diag, r, lag_s = self._design
            v = float(self.speeds_m_s[i])
            designs = [lqr_design(v, wheelbase_m, q_diag, r, lag_s, eps) for eps in Q_SCALES]
            k = np.array([d[0] for d in designs])
            p = np.array([d[1] for d in designs])
            a_mat, b_mat = lqr_model(v, wheelbase_m, lag_s)
            depth = saturation_depth(lower_gain_margin(a_mat, b_mat, k[0]))
            reach = np.einsum('ei,eij,ej->e', k, np.linalg.inv(p), k)
            # V/c = xᵀ(P/c)x with the level c = u_max² / (K P⁻¹ Kᵀ), u_max = depth · limit
            scale = reach / (self._rate_max_sq * depth * depth)
            row = self._rows[i] = (k, p * scale[:, None, None])
        return row

    def gain(self, speed_m_s: float, x: FloatArray) -> FloatArray:
        """K at ``speed_m_s`` (interpolated, clamped to the grid) for the state ``x``."""
        v = self.speeds_m_s
        pos = min(max((abs(speed_m_s) - float(v[0])) / (float(v[1]) - float(v[0])), 0.0),
                  len(v) - 1.0)
        i = min(int(pos), len(v) - 2)
        f = pos - i
        (k_lo, p_lo), (k_hi, p_hi) = self._row(i), self._row(i + 1)
        k = (1.0 - f) * k_lo + f * k_hi                                     # (E, n)
        p = (1.0 - f) * p_lo + f * p_hi                                     # (E, n, n)
        ratio = np.einsum('i,eij,j->e', x, p, x)                            # V_ε(x) / c_ε
        inside = np.flatnonzero(ratio <= 1.0)
        if len(inside) and inside[0] == 0:
            self.q_scale = 1.0
            return np.asarray(k[0], dtype=float)
        if not len(inside):
            self.q_scale = float(self._eps[-1])
            return np.asarray(k[-1], dtype=float)
        j = int(inside[0])
        w = (ratio[j - 1] - 1.0) / (ratio[j - 1] - ratio[j])   # where V/c crosses 1
        w = min(max(float(w), 0.0), 1.0) if math.isfinite(w) else 1.0
        self.q_scale = float((1.0 - w) * self._eps[j - 1] + w * self._eps[j])
        return np.asarray((1.0 - w) * k[j - 1] + w * k[j], dtype=float)
