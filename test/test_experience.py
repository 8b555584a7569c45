"""Simulated experience of the design model (learning.experience_rate_1_s): issue 24's starts."""

from __future__ import annotations

from pathlib import Path

from conftest import run_scenario_loop
import numpy as np
import pytest
import scipy.linalg

from adp_tracker.controllers import ControllerConfig, make_controller
from adp_tracker.controllers.config import CriticSettings
from adp_tracker.controllers.critic import (
    quadratic_basis,
    quadratic_form_from_weights,
    weights_from_quadratic_form,
)
from adp_tracker.controllers.experience import ModelExperience, experience_points
from adp_tracker.controllers.learning import LearningSettings
from adp_tracker.controllers.preview import linearized_error_model
from adp_tracker.controllers.robust_adp import ROBUST_Q_DIAG, ROBUST_R_DIAG, RobustAdpController
from adp_tracker.controllers.warm_start import riccati_weights
from adp_tracker.path import path_from_arrays
from adp_tracker.runs.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
GAMMA = 0.5
WHEELBASE_M = 0.8


def _riccati(speed_m_s: float, wheelbase_m: float = WHEELBASE_M) -> np.ndarray:
    return riccati_weights(speed_m_s, wheelbase_m, ROBUST_Q_DIAG, ROBUST_R_DIAG, GAMMA)


def _experience() -> ModelExperience:
    return ModelExperience(ROBUST_Q_DIAG, ROBUST_R_DIAG, GAMMA)


@pytest.mark.parametrize('n', [1, 2, 4, 5])
def test_the_points_excite_every_basis_term(n: int) -> None:
    points = experience_points(n)
    phi = np.array([quadratic_basis(p) for p in points])
    assert phi.shape == (n * (n + 1) // 2, n * (n + 1) // 2)
    assert np.linalg.matrix_rank(phi) == phi.shape[1]


def test_the_riccati_critic_is_the_value_of_its_own_policy() -> None:
    a_mat, b_mat = linearized_error_model(0.5, WHEELBASE_M)
    w = _riccati(0.5)
    np.testing.assert_allclose(_experience().policy_value(w, a_mat, b_mat), w, rtol=1e-9,
                               atol=1e-9)


@pytest.mark.parametrize('scale', [0.2, 0.5, 2.0])
def test_the_policy_value_is_the_lyapunov_solution_of_the_closed_loop(scale: float) -> None:
    """Weights of 'scale' × Riccati on a crabbed model: the Lyapunov value of u = −K e."""
    a_mat, b_mat = linearized_error_model(0.8, WHEELBASE_M, 0.3)
    w = scale * _riccati(0.8)
    p_mat = quadratic_form_from_weights(w, 4)
    r_mat = np.diag(ROBUST_R_DIAG)
    k_mat = np.linalg.solve(r_mat, b_mat.T @ p_mat)          # u = −½R⁻¹Bᵀ∇V, ∇V = 2Pe
    closed = a_mat - b_mat @ k_mat - 0.5 * GAMMA * np.eye(4)
    value = scipy.linalg.solve_continuous_lyapunov(
        closed.T, -(np.diag(ROBUST_Q_DIAG) + k_mat.T @ r_mat @ k_mat))
    expected = weights_from_quadratic_form(0.5 * (value + value.T))
    np.testing.assert_allclose(_experience().policy_value(w, a_mat, b_mat), expected,
                               rtol=1e-8, atol=1e-9)


def test_a_policy_without_a_value_answers_none() -> None:
    """No input authority and no discount: the residual does not see the weights."""
    experience = ModelExperience((1.0, 1.0), (1.0,), 0.0)
    assert experience.policy_value(np.ones(3), np.zeros((2, 2)), np.zeros((2, 1))) is None


@pytest.mark.parametrize('start', [0.0, 0.2, 0.5, 3.0])
def test_relaxing_reaches_the_riccati_critic_from_any_start(start: float) -> None:
    a_mat, b_mat = linearized_error_model(0.5, WHEELBASE_M)
    target = _riccati(0.5)
    w = start * target
    experience = _experience()
    for _ in range(300):                        # 30 s in 0.1 s steps at 0.5 1/s
        relaxed = experience.relax(w, a_mat, b_mat, 0.5, 0.1)
        assert relaxed is not None
        w = relaxed
    np.testing.assert_allclose(w, target, rtol=1e-4, atol=1e-6)


def test_the_relaxation_means_the_same_at_every_step_size() -> None:
    """From 0.2 × Riccati: after 4 s in steps of 0.02 s and of 0.2 s, within 3 % of each other."""
    a_mat, b_mat = linearized_error_model(0.5, WHEELBASE_M)
    target = _riccati(0.5)
    paths = []
    for span_s in (0.02, 0.2):
        w = 0.2 * target
        for _ in range(round(4.0 / span_s)):
            w = _experience().relax(w, a_mat, b_mat, 0.5, span_s)
        paths.append(w)
    moved = np.linalg.norm(paths[0] - 0.2 * target)
    assert np.linalg.norm(paths[0] - paths[1]) < 0.03 * moved
    assert _experience().relax(target, a_mat, b_mat, 0.0, 1.0) is not None


def _line(speed_m_s: float):
    return path_from_arrays({'x_m': np.zeros(81), 'y_m': np.linspace(0.0, 20.0, 81)},
                            speed_m_s=speed_m_s, stamped=False)


def test_off_it_is_not_built_and_on_its_model_follows_the_path_speed() -> None:
    off = make_controller(ControllerConfig(learning=LearningSettings(experience_rate_1_s=0.0)))
    assert off.experience is None
    ctrl = make_controller(ControllerConfig(critic=CriticSettings(warm_start='wrong_model')))
    assert ctrl.experience is not None
    ctrl.set_path(_line(0.8))
    a_mat, b_mat = ctrl.design.model()
    expected = linearized_error_model(0.8, WHEELBASE_M)
    np.testing.assert_allclose(a_mat, expected[0])
    np.testing.assert_allclose(b_mat, expected[1])
    assert ctrl.design.model()[0] is a_mat          # cached


POOR_STARTS = [
    {'controller.critic.warm_start': 'scaled', 'controller.critic.warm_start_scale': 0.2},
    {'controller.critic.warm_start': 'scaled', 'controller.critic.warm_start_scale': 0.5},
    {'controller.critic.warm_start': 'wrong_model'},
    {'controller.critic.warm_start': 'zero'},
    {'controller.critic.warm_start': 'identity'},
]


def _run_40_s(overrides: dict) -> RobustAdpController:
    ctrl = run_scenario_loop(load_scenario([ROOT / 'config' / 'vineyard.yaml'],
                                           {**overrides, 'duration_s': 40.0}))
    assert isinstance(ctrl, RobustAdpController)
    return ctrl


@pytest.mark.parametrize('start', POOR_STARTS)
def test_learning_recovers_the_riccati_critic_from_a_poor_start(start: dict) -> None:
    """Issue 24, item 3: robust_adp from each poor start, 40 s of vineyard.yaml with slip.

    On the design at no crab (``robust.design_for_crab`` false: a design that stays put).
    Without the simulated experience (learning.experience_rate_1_s 0, the law before it) the
    weights end 0.79 / 0.50 / 0.24 × ‖W*‖ off from the first three starts, and learning
    tracked 7.6× worse than the Riccati critic late on from 0.2 × Riccati; from 'zero' and
    'identity' the robot was lost (72 / 80 cm RMSE during slip).
    """
    ctrl = _run_40_s({**start, 'controller.robust.design_for_crab': False})
    target = _riccati(0.5)
    assert np.linalg.norm(ctrl.weights - target) < 0.02 * np.linalg.norm(target)


@pytest.mark.parametrize('start', POOR_STARTS[:4])
def test_learning_follows_the_crabbed_design_from_a_poor_start(start: dict) -> None:
    """The same with the design at the slip's crab (the default): the crabbed Riccati critic.

    Measured 0.9 / 0.5 / 0.8 / 1.1 % off at 40 s. Not from 'identity': there the learning
    guard reverts to a checkpoint verified early on (25 % off in the weights at 40-60 s),
    whose late tracking is the Riccati critic's (0.305 / 0.307 cm over 80-140 s).
    """
    ctrl = _run_40_s(start)
    crabbed = riccati_weights(0.5, WHEELBASE_M, ROBUST_Q_DIAG, ROBUST_R_DIAG, GAMMA,
                              ctrl.design.crab_rad, ctrl.config.robust.design_crab_lever)
    assert abs(ctrl.design.crab_rad) > 0.2
    assert np.linalg.norm(ctrl.weights - crabbed) < 0.02 * np.linalg.norm(crabbed)


def test_another_model_is_another_answer() -> None:
    """The model's parts are kept per (A, B): a new design point is evaluated on its own."""
    experience = _experience()
    slow, fast = linearized_error_model(0.3, WHEELBASE_M), linearized_error_model(1.0,
                                                                                  WHEELBASE_M)
    for speed_m_s, model in ((0.3, slow), (1.0, fast), (0.3, slow)):
        np.testing.assert_allclose(experience.policy_value(_riccati(speed_m_s), *model),
                                   _riccati(speed_m_s), rtol=1e-8, atol=1e-9)



def test_a_model_seen_before_reuses_its_parts_and_gives_the_same_value() -> None:
    """Crabbed designs swing between a few models: each is prepared once, never mixed up."""
    models = [linearized_error_model(0.5, WHEELBASE_M, crab, 0.5) for crab in (0.2, 0.4)]
    w = 0.7 * _riccati(0.5)
    exp = _experience()
    first, parts = [], []
    for m in models:
        first.append(exp.policy_value(w, *m))
        parts.append(exp._a_basis)                          # the model's prepared parts
        np.testing.assert_array_equal(first[-1], _experience().policy_value(w, *m))
    for m, want, kept in zip(reversed(models), reversed(first), reversed(parts), strict=True):
        np.testing.assert_array_equal(exp.policy_value(w, *m), want)
        assert exp._a_basis is kept                         # not prepared again
    copy = (models[1][0].copy(), models[1][1].copy())       # equal, but other objects
    np.testing.assert_array_equal(exp.policy_value(w, *copy), first[1])
    assert exp._a_basis is not parts[1]                     # prepared anew, not by id
