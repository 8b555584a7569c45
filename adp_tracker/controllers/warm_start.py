"""The robust critic's warm starts (``critic.warm_start``), ROS-free.

'riccati': the discounted LQR of the linearized path-frame error model at the design speed
and the controller's wheelbase; 'scaled': that times ``critic.warm_start_scale`` (a poor
start: 0.5, 0.2); 'wrong_model': the Riccati solution of another robot
(``critic.warm_start_design_speed_m_s``, ``critic.warm_start_wheelbase_m``: a critic designed
for the wrong machine); 'zero'; 'identity' (V̂ = ‖e‖²). An explicit ``critic.w0`` wins.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg

from adp_tracker.controllers.api import FloatArray
from adp_tracker.controllers.critic import basis_size, weights_from_quadratic_form
from adp_tracker.controllers.preview import linearized_error_model

if TYPE_CHECKING:
    from adp_tracker.controllers.config import ControllerConfig

__all__ = ['riccati_weights', 'warm_start_weights']


def riccati_weights(design_speed_m_s: float, wheelbase_m: float, q_diag: tuple[float, ...],
                    r_diag: tuple[float, ...], gamma_1_s: float) -> FloatArray:
    """Critic weights of the discounted LQR of the linearized error model.

    Straight path at ``design_speed_m_s``: ė_s = u₁, ė_c = v·e_ψ, ė_ψ = v/L·e_δ, ė_δ = u₂.
    Discount γ enters as A − γ/2·I; P maps to W by W_ii = P_ii, W_ij = 2P_ij.
    """
    a_mat, b_mat = linearized_error_model(design_speed_m_s, wheelbase_m)
    n = a_mat.shape[0]
    shifted = a_mat - 0.5 * gamma_1_s * np.eye(n)
    p = np.asarray(scipy.linalg.solve_continuous_are(shifted, b_mat, np.diag(q_diag),
                                                     np.diag(r_diag)), dtype=float)
    return weights_from_quadratic_form(0.5 * (p + p.T))


def warm_start_weights(config: ControllerConfig, q_diag: tuple[float, ...],
                       r_diag: tuple[float, ...]) -> FloatArray:
    """Ŵ(0) of ``robust_adp`` by ``critic.warm_start`` (``critic.w0`` if given)."""
    critic = config.critic
    if critic.w0:
        return np.array(critic.w0, dtype=float)
    q = critic.q_diag or q_diag
    r = critic.r_diag or r_diag
    kind = critic.warm_start
    n = len(q)
    if kind == 'zero':
        return np.zeros(basis_size(n))
    if kind == 'identity':
        return weights_from_quadratic_form(np.eye(n))
    if kind == 'wrong_model':
        return riccati_weights(critic.warm_start_design_speed_m_s,
                               critic.warm_start_wheelbase_m, q, r, critic.gamma)
    w = riccati_weights(config.robust.design_speed_m_s, config.model.wheelbase_m, q, r,
                        critic.gamma)
    return critic.warm_start_scale * w if kind == 'scaled' else w
