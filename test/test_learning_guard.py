"""Tests of the learning guard and the warm starts (learning_guard, warm_start; no rclpy)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from adp_tracker.controllers import make_controller, riccati_warm_start
from adp_tracker.controllers.config import ControllerConfig
from adp_tracker.controllers.critic import Critic, CriticConfig, weights_from_quadratic_form
from adp_tracker.controllers.learning import CONVERGENCE_LABELS
from adp_tracker.controllers.learning_guard import (
    GUARD_LABELS,
    LearningGuard,
    LearningGuardSettings,
)
from adp_tracker.controllers.preview import linearized_error_model
from adp_tracker.controllers.robust_adp import ROBUST_Q_DIAG, ROBUST_R_DIAG
from adp_tracker.controllers.warm_start import riccati_weights
from adp_tracker.runs.batch import evaluate
from adp_tracker.runs.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
GAMMA = 0.5
SPEED_M_S, WHEELBASE_M = 0.5, 0.8


def _closed_loop(rate_hz: float, duration_s: float, kick_s: float = 4.0):
    """The linear error model under its discounted LQR policy: (e, u) at ``rate_hz``.

    Exact discretization (the matrix exponential of the closed loop), the state set back to a
    large error every ``kick_s`` (so the errors stay above the guard's excitation floor).
    """
    a_mat, b_mat = linearized_error_model(SPEED_M_S, WHEELBASE_M)
    q, r = np.diag(ROBUST_Q_DIAG), np.diag(ROBUST_R_DIAG)
    p = scipy.linalg.solve_continuous_are(a_mat - 0.5 * GAMMA * np.eye(4), b_mat, q, r)
    k_mat = np.linalg.solve(r, b_mat.T @ p)
    dt = 1.0 / rate_hz
    step = scipy.linalg.expm((a_mat - b_mat @ k_mat) * dt)
    e0 = np.array([0.4, 0.6, 0.3, 0.2])
    e = e0.copy()
    out = []
    n_kick = int(round(kick_s * rate_hz))
    for k in range(int(round(duration_s * rate_hz))):
        if k and k % n_kick == 0:
            e = e0 * (-1.0) ** (k // n_kick)
        out.append((e.copy(), -k_mat @ e))
        e = step @ e
    return out, n_kick


def _critic(w0: np.ndarray) -> Critic:
    config = CriticConfig(gamma=GAMMA, q_diag=ROBUST_Q_DIAG, r_diag=ROBUST_R_DIAG)
    return Critic(config, w0)


def _feed(guard: LearningGuard, rate_hz: float, duration_s: float) -> None:
    data, n_kick = _closed_loop(rate_hz, duration_s)
    for k, (e, u) in enumerate(data):
        if k % n_kick == 0:
            guard.interrupt()          # the kick is no closed-loop step
        guard.sample(e, u, 1.0 / rate_hz)


SETTINGS = LearningGuardSettings(window_s=8.0, interval_s=0.5, hold_s=5.0)
W_RICCATI = riccati_weights(SPEED_M_S, WHEELBASE_M, ROBUST_Q_DIAG, ROBUST_R_DIAG, GAMMA)


def test_guard_reverts_a_degrading_update_and_holds_learning():
    critic = _critic(W_RICCATI)
    guard = LearningGuard(SETTINGS, critic)
    degraded = W_RICCATI.copy()
    degraded[4] *= 0.3                 # the cross-track weight learned away
    critic.set_weights(degraded)
    assert guard.allows
    _feed(guard, 50.0, 10.0)
    assert guard.n_reverts == 1 and guard.n_verified == 0
    np.testing.assert_array_equal(critic.weights, W_RICCATI)   # back to the checkpoint
    assert not guard.allows            # held for hold_s
    assert guard.residual_ratio > 1.0 + SETTINGS.tolerance


def test_guard_keeps_an_update_the_data_back():
    critic = _critic(0.2 * W_RICCATI)  # a poor start; the data are of the Riccati policy
    guard = LearningGuard(SETTINGS, critic)
    critic.set_weights(W_RICCATI)
    _feed(guard, 50.0, 10.0)
    assert guard.n_verified == 1 and guard.n_reverts == 0 and guard.allows
    np.testing.assert_array_equal(guard.checkpoint, W_RICCATI)
    assert guard.residual_ratio < 0.5


def test_guard_residual_is_a_time_integral_the_same_at_50_and_100_hz():
    degraded = W_RICCATI.copy()
    degraded[4] *= 0.5
    residuals = []
    for rate in (50.0, 100.0):
        guard = LearningGuard(LearningGuardSettings(window_s=100.0, interval_s=0.5),
                              _critic(W_RICCATI))
        _feed(guard, rate, 10.0)        # no verdict yet: the window's statistics stand
        residuals.append(guard.mean_square_residual(degraded))
    assert residuals[0] > 0.0
    assert residuals[0] == pytest.approx(residuals[1], rel=0.05)


def test_guard_without_excitation_holds_learning_unverified():
    critic = _critic(W_RICCATI)
    guard = LearningGuard(LearningGuardSettings(window_s=2.0, interval_s=0.5), critic)
    for _ in range(200):               # errors of 1 mm: odometry noise would dominate
        guard.sample(np.array([0.001, 0.001, 0.0, 0.0]), np.zeros(2), 0.02)
    assert guard.n_unverified >= 1 and not guard.allows and guard.n_reverts == 0


def test_model_law_weights_are_the_same_at_50_and_100_hz():
    """critic.xi and critic.eta are rates [1/s]: the weights follow one continuous trajectory."""
    a_mat, b_mat = linearized_error_model(SPEED_M_S, WHEELBASE_M)
    trajectories = []
    for rate in (50.0, 100.0):
        config = CriticConfig(gamma=GAMMA, q_diag=ROBUST_Q_DIAG, r_diag=ROBUST_R_DIAG,
                              require_positive_definite=True)
        critic = Critic(config, 0.2 * W_RICCATI)
        dt = 1.0 / rate
        e = np.array([0.3, 0.5, 0.2, 0.1])
        samples = []
        for k in range(int(round(2.0 * rate))):
            t = k * dt
            u = critic.control(e, b_mat) + 0.2 * np.array([np.sin(1.3 * t), np.sin(2.1 * t)])
            e_dot = a_mat @ e + b_mat @ u
            critic.update(e, e_dot, u, dt)
            e = e + dt * e_dot
            if (k + 1) % int(round(rate / 10.0)) == 0:
                samples.append(critic.weights.copy())
        trajectories.append(np.array(samples))
    change = np.abs(trajectories[0][-1] - 0.2 * W_RICCATI).max()
    assert change > 0.05                       # the law did learn
    assert np.abs(trajectories[0] - trajectories[1]).max() < 0.05 * change


def test_guard_settings_are_validated():
    with pytest.raises(ValueError, match='criterion'):
        LearningGuardSettings(criterion='best')
    with pytest.raises(ValueError, match='window_s'):
        LearningGuardSettings(window_s=0.0)
    with pytest.raises(ValueError, match='tolerance'):
        LearningGuardSettings(tolerance=-0.1)
    with pytest.raises(ValueError, match='learning_guard.min_excited_share'):
        ControllerConfig.from_mapping({'learning_guard.min_excited_share': 1.5})


def test_robust_adp_reports_the_guard_in_its_convergence():
    ctl = make_controller(ControllerConfig())
    labels, values = ctl.convergence()
    assert labels == CONVERGENCE_LABELS and labels[-len(GUARD_LABELS):] == GUARD_LABELS
    assert len(values) == len(labels)


# --- warm starts (critic.warm_start) ---------------------------------------------------
def _w0(**critic: object) -> np.ndarray:
    config = ControllerConfig.from_mapping({f'critic.{k}': v for k, v in critic.items()})
    return make_controller(config).critic.warm_start


def test_warm_start_options():
    ric = riccati_warm_start(ControllerConfig())
    np.testing.assert_allclose(_w0(), ric)
    np.testing.assert_allclose(_w0(warm_start='scaled', warm_start_scale=0.2), 0.2 * ric)
    wrong = riccati_weights(1.0, 1.2, ROBUST_Q_DIAG, ROBUST_R_DIAG, 0.5)
    np.testing.assert_allclose(_w0(warm_start='wrong_model'), wrong)
    assert not np.allclose(wrong, ric)
    np.testing.assert_allclose(_w0(warm_start='wrong_model', warm_start_design_speed_m_s=0.5,
                                   warm_start_wheelbase_m=0.8), ric)
    np.testing.assert_array_equal(_w0(warm_start='zero'), np.zeros(10))
    np.testing.assert_array_equal(_w0(warm_start='identity'),
                                  weights_from_quadratic_form(np.eye(4)))


@pytest.mark.parametrize(('values', 'name'), [
    ({'critic.warm_start': 'lucky'}, 'critic.warm_start'),
    ({'critic.warm_start_scale': 0.0}, 'critic.warm_start_scale'),
    ({'critic.warm_start_wheelbase_m': -1.0}, 'critic.warm_start_wheelbase_m'),
    ({'critic.warm_start': 'scaled', 'critic.w0': [1.0] * 10}, 'warm_start'),
])
def test_warm_start_settings_are_validated(values, name):
    with pytest.raises(ValueError, match=name):
        ControllerConfig.from_mapping(values)


def test_a_scenario_names_a_warm_start():
    scenario = load_scenario([ROOT / 'config' / 'vineyard.yaml'],
                             {'controller.critic.warm_start': 'scaled',
                              'controller.critic.warm_start_scale': 0.5})
    config = scenario.controller_config()
    np.testing.assert_allclose(make_controller(config).critic.warm_start,
                               0.5 * riccati_warm_start(config))


def test_learning_with_the_guard_no_worse_than_frozen_under_model_error():
    """Steering gain 0.85 + slip 0.3 m/s, seed 0 (issue 24: +16.9 % on an older main)."""
    base = load_scenario([ROOT / 'config' / 'vineyard.yaml'],
                         {'sim.steer_gain': 0.85, 'sim.slip_amplitude': 0.3,
                          'sim.noise_seed': 0})
    rmse = {}
    for controller in ('robust_adp', 'frozen_adp'):
        result = evaluate(base.with_overrides({'controller.controller': controller}))
        rmse[controller] = result.row()['cross_track_rmse_m']
    assert rmse['robust_adp'] <= 1.02 * rmse['frozen_adp']


@pytest.mark.parametrize('criterion', ['residual', 'cost'])
def test_a_cost_handed_in_is_the_critics_own_target(criterion):
    """``sample(..., cost)`` with the critic's B(e, u) is the guard without it, exactly."""
    settings = dataclasses.replace(SETTINGS, criterion=criterion)
    ratios = []
    for offset in (None, 0.0, 1e-3):   # its own B; B handed in; a B that is not the critic's
        guard = LearningGuard(settings, _critic(0.2 * W_RICCATI))
        guard.critic.set_weights(W_RICCATI)
        data, n_kick = _closed_loop(50.0, 20.0)   # (the cost criterion: two 8 s windows)
        for k, (e, u) in enumerate(data):
            if k % n_kick == 0:
                guard.interrupt()
            cost = None if offset is None else guard.critic.target(e, u) + offset * (k % 7)
            guard.sample(e, u, 0.02, cost)
        ratios.append(guard.residual_ratio)
    assert math.isfinite(ratios[0])
    assert repr(ratios[0]) == repr(ratios[1])
    assert ratios[2] != ratios[0]
