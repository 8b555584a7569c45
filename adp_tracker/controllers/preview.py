"""Preview of the path ahead for ``robust_adp``: the critic over the error and the exosystem.

ROS-free. The linearized path-frame error model of the robust formulation (straight path at
speed v, :func:`~adp_tracker.controllers.robust_adp.linearized_error_model`) with the path's
heading ahead as a known exosystem input,

    ė = A(v)·e + B·u + D·w(t),   D = −e₃ (the heading error),   w(t) = v·(κ(s(t)) − κ₀)

where κ₀ is the curvature the feed-forward holds now (tan δ_ff / L) and κ(s) the path's
curvature where the robot will be. With the discount γ the value of the augmented system
[e; w(t + ·)] is V(e, w) = eᵀPe + 2eᵀb(w) + c(w), P the Riccati solution of (A, B) (the
critic's Ŵ, warm start or learnt), and the off-diagonal block is the preview integral

    b(t) = ∫₀^T e^{Ãcᵀτ}·P·D·w(t + τ) dτ,   Ãc = A − γ/2·I − B R⁻¹ Bᵀ P

(the costate of the augmented problem, the solution of the augmented Riccati equation's
off-diagonal Sylvester block for a shift exosystem; docs/controller.md, "Preview"). The policy
is Eq. 14 over the augmented critic, Û = −½R⁻¹gᵀ∇ₑV = −½R⁻¹gᵀ(∇φᵀŴ + 2b). With σ = vτ the
integral over the path ahead is Σⱼ kⱼ·(Δθⱼ − κ₀·Δσ) with kⱼ = e^{Ãcᵀτⱼ}·P·e₃ at each cell's
midpoint and Δθⱼ the path's heading change over the cell: exact for a corner of any
sharpness (the heading change, not a sampled curvature). :class:`PathPreview` keeps the path's
heading as a function of arc length (cumulated from its constant-curvature pieces) and the
kernels kⱼ per speed, recomputed when the critic's weights have moved.
"""

from __future__ import annotations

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

__all__ = ['PathPreview', 'PreviewSettings', 'closed_loop_matrix', 'heading_table',
           'linearized_error_model', 'preview_kernel', 'preview_settings']

#: speeds are rounded to this for the kernel cache [m/s]
SPEED_QUANTUM_M_S = 0.02
#: kernels kept (one per rounded speed)
_CACHE_SIZE = 64
#: the kernels are recomputed when ‖Ŵ − Ŵ_kernel‖ exceeds this share of ‖Ŵ_kernel‖
_REFRESH_SHARE = 0.01
#: no preview below this path speed [m/s]
_SPEED_MIN_M_S = 0.02

#: the ADP error vector [along m, cross m, heading rad, steering rad]
_N_ERRORS = 4


def linearized_error_model(speed_m_s: float, wheelbase_m: float
                           ) -> tuple[FloatArray, FloatArray]:
    """(A, B) of the path-frame error model linearized on a straight path at ``speed_m_s``.

    ė_s = u₁, ė_c = v·e_ψ, ė_ψ = v/L·e_δ, ė_δ = u₂ (inputs: speed and steering-rate
    deviations from the feed-forward).
    """
    a_mat = np.zeros((_N_ERRORS, _N_ERRORS))
    a_mat[1, 2] = speed_m_s
    a_mat[2, 3] = speed_m_s / wheelbase_m
    b_mat = np.zeros((_N_ERRORS, 2))
    b_mat[0, 0] = 1.0
    b_mat[3, 1] = 1.0
    return a_mat, b_mat


@dataclass(frozen=True)
class PreviewSettings(CheckedSection):
    """How far ``robust_adp`` looks ahead (``preview.*``); the other controllers ignore it."""

    horizon_s: float = setting(
        3.0, "robust: horizon T of the path preview (0 = off: the critic sees the error only)",
        's', min_value=0.0, max_value=20.0, finite=True)
    step_s: float = setting(0.1, 'robust: cell length of the preview integral (in time at the '
                            'path speed)', 's', min_value=0.0, max_value=1.0,
                            min_exclusive=True, finite=True)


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
    pieces = path.curvature_pieces()
    if not pieces:
        return np.array([0.0, max(path.length_m, 1e-9)]), np.zeros(2)
    arr = np.asarray(pieces, dtype=float)
    s = np.concatenate((arr[:1, 0], arr[:, 1]))
    theta = np.concatenate(([0.0], np.cumsum((arr[:, 1] - arr[:, 0]) * arr[:, 2])))
    return s, theta


class PathPreview:
    """The preview term b of the augmented critic for one controller (module docstring).

    ``model(v)`` gives (A, B) at speed v; :meth:`set_path` reads the path's headings;
    :meth:`term` returns b (n,) for the robot at arc length s with the feed-forward curvature
    κ₀ and the critic's current P.
    """

    def __init__(self, settings: PreviewSettings, r_diag: tuple[float, ...], gamma: float,
                 wheelbase_m: float) -> None:
        self.enabled = settings.horizon_s > 0.0
        self._cell_s = settings.step_s
        self._n_cells = max(1, int(math.ceil(settings.horizon_s / settings.step_s - 1e-9)))
        self._r = np.asarray(r_diag, dtype=float)
        self._gamma = gamma
        self._wheelbase_m = wheelbase_m
        self._kernels: OrderedDict[int, FloatArray] = OrderedDict()
        self._w_kernel: FloatArray | None = None
        self._s_tab = np.zeros(2)
        self._theta_tab = np.zeros(2)
        self._offsets = (np.arange(self._n_cells + 1, dtype=float) * self._cell_s)
        self._b = np.zeros(4)
        self.n_kernel_builds = 0

    def set_path(self, path: ReferencePath | None) -> None:
        """Read the headings of ``path`` (None: no path, no preview)."""
        if path is None:
            self._s_tab, self._theta_tab = np.zeros(2), np.zeros(2)
            return
        self._s_tab, self._theta_tab = heading_table(path)

    def _kernel(self, speed_m_s: float, weights: FloatArray, p_mat: FloatArray) -> FloatArray:
        w_k = self._w_kernel
        if w_k is None or (float(np.linalg.norm(weights - w_k))
                           > _REFRESH_SHARE * float(np.linalg.norm(w_k))):
            self._kernels.clear()
            self._w_kernel = weights.copy()
        key = int(round(speed_m_s / SPEED_QUANTUM_M_S))
        kernel = self._kernels.get(key)
        if kernel is None:
            v = max(key * SPEED_QUANTUM_M_S, _SPEED_MIN_M_S)
            a_mat, b_mat = linearized_error_model(v, self._wheelbase_m)
            a_cl = closed_loop_matrix(a_mat, b_mat, p_mat, self._r, self._gamma)
            d_vec = np.zeros(a_mat.shape[0])
            d_vec[2] = -1.0
            # b = Σ kⱼ·wⱼ·τ-cell with wⱼ·Δτ = Δθⱼ − κ₀Δσ: the kernel per unit heading
            kernel = preview_kernel(a_cl, p_mat, d_vec, self._n_cells, self._cell_s)
            self._kernels[key] = kernel
            self.n_kernel_builds += 1
            if len(self._kernels) > _CACHE_SIZE:
                self._kernels.popitem(last=False)
        return kernel

    def term(self, s_m: float, speed_m_s: float, kappa0_1_m: float, weights: FloatArray,
             p_mat: FloatArray) -> FloatArray:
        """The term b (n,) at arc length ``s_m`` [m], path speed [m/s], feed-forward κ₀ [1/m].

        Zero when off, standing or non-finite. ``weights``/``p_mat``: the critic's Ŵ and P.
        """
        b = self._b
        if not (self.enabled and speed_m_s > _SPEED_MIN_M_S and math.isfinite(s_m)
                and math.isfinite(kappa0_1_m)):
            b.fill(0.0)
            return b
        kernel = self._kernel(speed_m_s, weights, p_mat)
        sigma = self._offsets * speed_m_s
        theta = np.interp(s_m + sigma, self._s_tab, self._theta_tab)
        w = np.diff(theta) - kappa0_1_m * (self._cell_s * speed_m_s)
        np.dot(w, kernel, out=b)
        return b
