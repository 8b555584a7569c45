"""riccati_fast: the eigenvector Riccati solution a control step can afford (ROS-free)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from adp_tracker.controllers import lqr_design
from adp_tracker.controllers.lqr_design import riccati_fast
from adp_tracker.controllers.preview import linearized_error_model

Q = np.diag([1.0, 20.0, 1.0, 0.1])
R_DIAG = (1.0, 0.5)


@pytest.mark.parametrize('speed_m_s', [0.05, 0.5, 1.5])
@pytest.mark.parametrize('crab_rad', [0.0, 0.4, -1.2])
def test_it_is_scipys_stabilizing_solution(speed_m_s: float, crab_rad: float) -> None:
    a_mat, b_mat = linearized_error_model(speed_m_s, 0.8, crab_rad, 0.5)
    a_mat = a_mat - 0.25 * np.eye(4)
    p = riccati_fast(a_mat, b_mat, Q, R_DIAG)
    expected = scipy.linalg.solve_continuous_are(a_mat, b_mat, Q, np.diag(R_DIAG))
    np.testing.assert_allclose(p, expected, rtol=1e-10, atol=1e-12)
    k = np.diag(1.0 / np.asarray(R_DIAG)) @ b_mat.T @ p
    assert np.linalg.eigvals(a_mat - b_mat @ k).real.max() < 0.0


def test_unusable_eigenvectors_fall_back_to_scipy(monkeypatch: pytest.MonkeyPatch) -> None:
    """Rank-deficient eigenvectors (a defective Hamiltonian) give scipy's answer, not garbage."""
    a_mat, b_mat = linearized_error_model(0.5, 0.8, 0.3, 0.5)
    real_eig = np.linalg.eig

    def defective(ham: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        w, vecs = real_eig(ham)
        vecs[:, :] = vecs[:, :1]          # every eigenvector the same one
        return w, vecs

    monkeypatch.setattr(lqr_design.np.linalg, 'eig', defective)
    p = riccati_fast(a_mat, b_mat, Q, R_DIAG)
    np.testing.assert_allclose(
        p, scipy.linalg.solve_continuous_are(a_mat, b_mat, Q, np.diag(R_DIAG)), rtol=1e-12)
