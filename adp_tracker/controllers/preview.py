"""Preview of the path ahead for ``robust_adp``: the critic over the error and the exosystem.

ROS-free. The linearized path-frame error model of the robust formulation (straight path at
speed v, :func:`linearized_error_model`) with the reference's heading ahead as a known
exosystem input,

    ė = A(v)·e + B·u + D·w(t),   D = −e₃ (the heading error),   w(t) = v·(κ(s(t)) − κ₀)

where κ₀ is the curvature the feed-forward holds now and κ(s) the path's curvature where
the robot will be. The discounted value of the augmented system [e; w(t + ·)] is
V(e, w) = eᵀPe + 2eᵀb(w) + c(w): P the Riccati solution of (A − γ/2·I, B) (the warm start),
and the off-diagonal block, the solution of the augmented Riccati equation's Sylvester block
for a shift exosystem (the costate of the preview problem), is the preview integral

    b(t) = ∫₀^T e^{(Ãc − γ/2·I)ᵀτ}·P·D·w(t + τ) dτ,   Ãc = A − γ/2·I − B R⁻¹ Bᵀ P

The policy is Eq. 14 over the augmented critic with the linear model's B,
u = −R⁻¹Bᵀ(Pe + b): the critic's Û plus the steering rate −b₄/R₂ (docs/controller.md,
"Preview"). With σ = vτ the integral is Σⱼ kⱼ·(Δθⱼ − κ₀·Δσ) over cells of ``step_s``, kⱼ the
kernel at the cell midpoint and Δθⱼ the path's heading change over the cell: exact for a
corner of any sharpness (the heading change, not a sampled curvature). The crab heading
the slip estimate is still turning adds (ψ̇_c/ω)(1 − e^{−ωτ}) to the heading ahead (the
observer of bandwidth ω settles so). :class:`PathPreview` keeps the path's heading over arc
length (cumulated from its constant-curvature pieces) and the kernels per path speed.
"""

from __future__ import annotations

import bisect
from collections import OrderedDict
from dataclasses import dataclass
import math
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg

from adp_tracker.controllers.api import FloatArray
from adp_tracker.core.settings import CheckedSection, setting

if TYPE_CHECKING:
    from adp_tracker.path import ReferencePath

__all__ = ['SPEED_QUANTUM_M_S', 'PathPreview', 'PreviewSettings', 'closed_loop_matrix',
           'curvature_changes', 'heading_kernel', 'heading_table', 'linearized_error_model',
           'preview_kernel', 'preview_riccati', 'preview_settings']

#: speeds are rounded to this for the kernel cache [m/s]
SPEED_QUANTUM_M_S = 0.02
#: kernels kept (one per rounded speed)
_CACHE_SIZE = 64
#: a heading change per cell below this is no change of the path ahead [rad]
_PATH_IDLE_RAD = 1.0e-9
#: curvatures this close are the same [1/m]
_KAPPA_TOL_1_M = 1.0e-9
#: no preview below this path speed [m/s]
_SPEED_MIN_M_S = 0.02

#: the ADP error vector [along m, cross m, heading rad, steering rad]
_N_ERRORS = 4


def linearized_error_model(speed_m_s: float, wheelbase_m: float, crab_rad: float = 0.0,
                           lever: float = 1.0) -> tuple[FloatArray, FloatArray]:
    """(A, B) of the path-frame error model linearized on a straight path at path speed V.

    No crab (the default): ė_s = u₁, ė_c = V·e_ψ, ė_ψ = V/L·e_δ, ė_δ = u₂ (inputs: speed and
    steering-rate deviations from the feed-forward). With a crab ψ₀ (``crab_rad``: the heading
    a lateral slip d asks for; body speed v_x = V·cos ψ₀, d = −V·sin ψ₀) the linearization of
    the model the policy's g(e) is exact for: ė_s = cos ψ₀·u₁, ė_c = V·e_ψ + sin ψ₀·u₁,
    ė_ψ = v_x/L·e_δ (∂ṡ/∂e_ψ = −ė_c = 0 on the crab): a speed change moves the robot across
    the path. ``lever`` scales that sin ψ₀ (1: exact for a slip velocity that does not change
    with the speed; 0: a slip angle, where a speed change does not move the robot across).
    """
    cos_crab = math.cos(crab_rad)
    a_mat = np.zeros((_N_ERRORS, _N_ERRORS))
    a_mat[1, 2] = speed_m_s
    a_mat[2, 3] = speed_m_s * cos_crab / wheelbase_m
    b_mat = np.zeros((_N_ERRORS, 2))
    b_mat[0, 0] = cos_crab
    b_mat[1, 0] = lever * math.sin(crab_rad)
    b_mat[3, 1] = 1.0
    return a_mat, b_mat


@dataclass(frozen=True)
class PreviewSettings(CheckedSection):
    """How far ``robust_adp`` looks ahead (``preview.*``); the other controllers ignore it."""

    horizon_s: float = setting(
        1.0, "robust: horizon T of the path preview (0 = off: the critic sees the error only)",
        's', min_value=0.0, max_value=20.0, finite=True)
    step_s: float = setting(0.1, 'robust: cell length of the preview integral (in time at the '
                            'path speed)', 's', min_value=0.0, max_value=1.0,
                            min_exclusive=True, finite=True)
    crab_rate_smoothing_s: float = setting(
        0.2, "robust: time constant of the low-pass on the crab angle's rate, which the preview "
        "takes as the heading reference's change (the slip estimate's noise against its lag)",
        's', min_value=0.0, max_value=10.0, min_exclusive=True, finite=True)


def preview_settings(config: object) -> PreviewSettings:
    """The ``preview`` section of a controller configuration (its defaults if it has none)."""
    settings = getattr(config, 'preview', None)
    return settings if isinstance(settings, PreviewSettings) else PreviewSettings()


def closed_loop_matrix(a_mat: FloatArray, b_mat: FloatArray, p_mat: FloatArray,
                       r_diag: FloatArray, gamma: float) -> FloatArray:
    """Ãc = A − γ/2·I − B R⁻¹ Bᵀ P: the discounted closed loop of the critic's policy."""
    n = a_mat.shape[0]
    return (a_mat - 0.5 * gamma * np.eye(n)
            - b_mat @ ((1.0 / np.asarray(r_diag))[:, None] * (b_mat.T @ p_mat)))


def preview_kernel(a_cl: FloatArray, p_mat: FloatArray, d_vec: FloatArray, n_cells: int,
                   cell_s: float) -> FloatArray:
    """(n_cells, n) kernels kⱼ = e^{Ãcᵀτⱼ}·P·d at the cell midpoints τⱼ = (j + ½)·cell_s."""
    step = scipy.linalg.expm(a_cl.T * cell_s)
    k = scipy.linalg.expm(a_cl.T * (0.5 * cell_s)) @ (p_mat @ d_vec)
    out = np.empty((n_cells, a_cl.shape[0]))
    for j in range(n_cells):
        out[j] = k
        k = step @ k
    return out


def heading_table(path: ReferencePath) -> tuple[FloatArray, FloatArray]:
    """(s [m], Θ [rad]): breaks of the constant-curvature pieces and ∫₀ˢ κ ds there.

    Θ is piecewise linear in s between the breaks, so ``np.interp`` of it is exact.
    """
    s_start, s_end, kappa = path.curvature_piece_arrays()
    if not len(s_start):
        return np.array([0.0, max(path.length_m, 1e-9)]), np.zeros(2)
    s = np.concatenate((s_start[:1], s_end))
    theta = np.concatenate(([0.0], np.cumsum((s_end - s_start) * kappa)))
    return s, theta


def curvature_changes(s_tab: FloatArray, theta_tab: FloatArray
                      ) -> tuple[list[float], list[float]]:
    """Where the curvature of a heading table changes, and the curvature of each stretch.

    Returns the arc lengths [m] of the changes (the path's end included) and the curvature
    [1/m] of the stretches before, between and after them (0 beyond the end).
    """
    ds = np.diff(s_tab)
    kappa = np.divide(np.diff(theta_tab), ds, out=np.zeros_like(ds), where=ds > 0.0)
    change = np.flatnonzero(np.abs(np.diff(kappa)) > 1e-12) + 1
    changes = s_tab[change].tolist() + [float(s_tab[-1])]
    pieces = [float(kappa[0])] + kappa[change].tolist() + [0.0]
    return changes, pieces


def preview_riccati(speed_m_s: float, wheelbase_m: float, q_diag: tuple[float, ...],
                    r_diag: tuple[float, ...], gamma: float) -> FloatArray:
    """P of the discounted Riccati equation of the error model at ``speed_m_s`` (the e-block).

    The same equation as the warm start (``robust_adp.riccati_warm_start``) at this speed.
    """
    a_mat, b_mat = linearized_error_model(speed_m_s, wheelbase_m)
    shifted = a_mat - 0.5 * gamma * np.eye(a_mat.shape[0])
    p = scipy.linalg.solve_continuous_are(shifted, b_mat, np.diag(q_diag), np.diag(r_diag))
    return np.asarray(0.5 * (p + p.T), dtype=float)


def heading_kernel(speed_m_s: float, wheelbase_m: float, q_diag: tuple[float, ...],
                   r_diag: tuple[float, ...], gamma: float, n_cells: int, cell_s: float
                   ) -> FloatArray:
    """(n_cells, n): b = Σⱼ kⱼ·Δθⱼ for heading changes Δθⱼ of the reference over cell j [rad].

    kⱼ = e^{(Ãc − γ/2·I)ᵀτⱼ}·P·D at the cell midpoints, D = −e₃ (the reference's heading
    rate enters ė_ψ with a minus), P and Ãc of the Riccati solution at ``speed_m_s``.
    """
    a_mat, b_mat = linearized_error_model(speed_m_s, wheelbase_m)
    p_mat = preview_riccati(speed_m_s, wheelbase_m, q_diag, r_diag, gamma)
    a_cl = closed_loop_matrix(a_mat, b_mat, p_mat, np.asarray(r_diag, dtype=float), gamma)
    # the costate of the discounted problem decays at Ãc − γ/2 (the exosystem is discounted
    # as the error: the augmented Riccati equation shifts both blocks by −γ/2)
    a_cl -= 0.5 * gamma * np.eye(a_cl.shape[0])
    d_vec = np.zeros(a_mat.shape[0])
    d_vec[2] = -1.0
    return preview_kernel(a_cl, p_mat, d_vec, n_cells, cell_s)


class PathPreview:
    """The preview term b of the augmented critic for one controller (module docstring).

    :meth:`set_path` reads the path's headings; :meth:`term` returns b (n,) for the robot at
    arc length s with the feed-forward curvature κ₀, plus the change of the crab heading the
    slip estimate is still making. Kernels are cached per path speed (rounded to
    :data:`SPEED_QUANTUM_M_S`); ``n_kernel_builds`` counts the Riccati solutions;
    ``path_active``: the last term saw the path ahead change.
    """

    def __init__(self, settings: PreviewSettings, q_diag: tuple[float, ...],
                 r_diag: tuple[float, ...], gamma: float, wheelbase_m: float) -> None:
        self.enabled = settings.horizon_s > 0.0
        self._cell_s = settings.step_s
        self._n_cells = max(1, int(math.ceil(settings.horizon_s / settings.step_s - 1e-9)))
        self._q = tuple(q_diag)
        self._r = tuple(r_diag)
        self._gamma = gamma
        self._wheelbase_m = wheelbase_m
        self._kernels: OrderedDict[int, FloatArray] = OrderedDict()
        self._s_tab = np.zeros(2)
        self._theta_tab = np.zeros(2)
        self._changes: list[float] = [0.0]
        self._pieces: list[float] = [0.0, 0.0]
        self._crab: dict[tuple[int, float], FloatArray] = {}
        self._offsets = np.arange(self._n_cells + 1, dtype=float) * self._cell_s
        self._b = np.zeros(4)
        self.n_kernel_builds = 0
        #: whether the last term saw the path ahead change (not only the crab heading)
        self.path_active = False

    def set_path(self, path: ReferencePath | None) -> None:
        """Read the headings of ``path`` (None: no path, no preview)."""
        if path is None:
            self._s_tab, self._theta_tab = np.zeros(2), np.zeros(2)
        else:
            self._s_tab, self._theta_tab = heading_table(path)
        self._changes, self._pieces = curvature_changes(self._s_tab, self._theta_tab)

    def kernel(self, speed_m_s: float) -> FloatArray:
        """The (n_cells, n) heading kernel at ``speed_m_s`` rounded (cached)."""
        key = max(int(round(speed_m_s / SPEED_QUANTUM_M_S)), 1)
        kernel = self._kernels.get(key)
        if kernel is None:
            kernel = heading_kernel(key * SPEED_QUANTUM_M_S, self._wheelbase_m, self._q,
                                    self._r, self._gamma, self._n_cells, self._cell_s)
            self._kernels[key] = kernel
            self.n_kernel_builds += 1
            if len(self._kernels) > _CACHE_SIZE:
                self._kernels.popitem(last=False)
        return kernel

    def _crab_term(self, speed_m_s: float, settle_rate_1_s: float) -> FloatArray:
        """The term b per unit crab rate [rad/s] at this speed and settling rate (cached)."""
        key = (max(int(round(speed_m_s / SPEED_QUANTUM_M_S)), 1), settle_rate_1_s)
        vec = self._crab.get(key)
        if vec is None:
            if len(self._crab) >= _CACHE_SIZE:
                self._crab.clear()
            steps = -np.diff(np.exp(-settle_rate_1_s * self._offsets)) / settle_rate_1_s
            vec = steps @ self.kernel(speed_m_s)
            self._crab[key] = vec
        return vec

    def term(self, s_m: float, speed_m_s: float, kappa0_1_m: float,
             crab_rate_rad_s: float = 0.0, settle_rate_1_s: float = 0.0) -> FloatArray:
        """The term b (n,) at arc length ``s_m`` [m], path speed [m/s], feed-forward κ₀ [1/m].

        ``crab_rate_rad_s``: how fast the crab heading of the slip feed-forward turns now;
        it is taken to settle at ``settle_rate_1_s`` (the observer's bandwidth): the heading
        reference ahead turns by (ψ̇/ω)·(1 − e^{−ωτ}) more. Zero when off, standing or
        non-finite.
        """
        b = self._b
        self.path_active = False
        if not (self.enabled and speed_m_s > _SPEED_MIN_M_S and math.isfinite(s_m)
                and math.isfinite(kappa0_1_m)):
            b.fill(0.0)
            return b
        crab = (crab_rate_rad_s != 0.0 and math.isfinite(crab_rate_rad_s)
                and settle_rate_1_s > 0.0)
        j = bisect.bisect_right(self._changes, s_m)
        reach_m = s_m + self._offsets[-1] * speed_m_s
        if ((j >= len(self._changes) or self._changes[j] >= reach_m)
                and abs(self._pieces[j] - kappa0_1_m) <= _KAPPA_TOL_1_M):
            # the curvature ahead is κ₀ over the whole horizon: only the crab term
            if crab:
                np.multiply(self._crab_term(speed_m_s, settle_rate_1_s), crab_rate_rad_s, out=b)
            else:
                b.fill(0.0)
            return b
        kernel = self.kernel(speed_m_s)
        offsets = self._offsets
        theta = np.interp(s_m + offsets * speed_m_s, self._s_tab, self._theta_tab)
        w = np.diff(theta)
        w -= kappa0_1_m * (self._cell_s * speed_m_s)
        self.path_active = bool(np.max(np.abs(w)) > _PATH_IDLE_RAD)
        np.dot(w, kernel, out=b)
        if crab:
            b += crab_rate_rad_s * self._crab_term(speed_m_s, settle_rate_1_s)
        return b
