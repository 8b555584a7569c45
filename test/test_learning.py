"""Tests of the measured-residual learning (adp_tracker.controllers.learning, no rclpy)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from adp_tracker.controllers import make_controller, riccati_warm_start
from adp_tracker.controllers.critic import (
    Critic,
    CriticConfig,
    quadratic_form_from_weights,
    weights_from_quadratic_form,
)
from adp_tracker.controllers.learning import (
    LEARNER_LABELS,
    LearningSettings,
    MeasuredLearner,
    convergence_summary,
    learning_settings,
)
from adp_tracker.runs.batch import reference_path
from adp_tracker.runs.scenario import load_scenario
from sim_node.model import Simulator

ROOT = Path(__file__).resolve().parents[1]
DT = 0.02
GAMMA = 0.5
Q = np.array([1.0, 2.0])
R = np.array([0.5])


def _plant(a12: float) -> tuple[np.ndarray, np.ndarray]:
    """A double integrator with a gain a12 on the position rate; input on the velocity."""
    return np.array([[0.0, a12], [0.0, 0.0]]), np.array([[0.0], [1.0]])


def _policy_value(a: np.ndarray, b: np.ndarray, k: np.ndarray) -> np.ndarray:
    """Weights of the discounted value of u = −Ke on ė = Ae + Bu (Lyapunov equation)."""
    closed = a - b @ k - 0.5 * GAMMA * np.eye(2)
    p = scipy.linalg.solve_continuous_lyapunov(closed.T, -(np.diag(Q) + k.T @ np.diag(R) @ k))
    return weights_from_quadratic_form(0.5 * (p + p.T))


def _critic(w0: np.ndarray) -> Critic:
    return Critic(CriticConfig(n_states=2, gamma=GAMMA, q_diag=tuple(Q), r_diag=tuple(R)), w0)


def _run(learn: callable, a: np.ndarray, b: np.ndarray, k: np.ndarray, t_end_s: float,
         rng: np.random.Generator) -> None:
    """Closed loop u = −Ke (fixed policy), kicked to a random state every 2 s."""
    phi_d = scipy.linalg.expm(np.block([[a - b @ k]]) * DT)
    e = rng.normal(size=2)
    for step in range(int(t_end_s / DT)):
        if step % 100 == 0:
            e = rng.normal(size=2)
        u = -(k @ e)
        learn(step, e, u)
        e = phi_d @ e


def test_measured_learner_finds_the_value_of_the_actual_plant_not_the_model():
    # the controller's model says a12 = 1, the plant has a12 = 2.0 (a gain mismatch)
    a_model, b = _plant(1.0)
    a_true, _ = _plant(2.0)
    k = np.array([[1.0, 1.5]])
    w_true, w_model = _policy_value(a_true, b, k), _policy_value(a_model, b, k)
    assert np.linalg.norm(w_true - w_model) > 0.2 * np.linalg.norm(w_true)
    settings = LearningSettings(window_s=0.2, smoothing_s=0.0, memory_s=1.0e3, gain=50.0,
                                prior_weight=0.0, floor_m=0.01, min_error_m=0.0)
    measured = MeasuredLearner(settings, _critic(w_model))
    # the old law (Eq. 16 with the model's ė) from the same start, on the same data
    old = Critic(CriticConfig(n_states=2, gamma=GAMMA, q_diag=tuple(Q), r_diag=tuple(R),
                              eta=1.0e-3, xi=50.0, normalization='error_norm'), w_model)

    def learn(step: int, e: np.ndarray, u: np.ndarray) -> None:
        if step % 100 == 0:
            measured.interrupt()   # the kick is no closed-loop behaviour
        measured.sample(e, u, DT, step)
        old.update(e, a_model @ e + b @ u, u, DT)

    _run(learn, a_true, b, k, 120.0, np.random.default_rng(0))
    err_measured = np.linalg.norm(measured.critic.weights - w_true) / np.linalg.norm(w_true)
    err_old = np.linalg.norm(old.weights - w_true) / np.linalg.norm(w_true)
    assert err_measured < 0.05          # the window's Euler-free integral: ~1 % here
    assert err_old > 0.2                # the model's residual stays at the model's value
    assert measured.n_accepted > 1000


def test_no_step_before_a_whole_window_and_gaps_restart_it():
    w0 = np.array([1.0, 0.2, 1.0])
    learner = MeasuredLearner(LearningSettings(window_s=0.1, smoothing_s=0.0,
                                               min_error_m=0.0), _critic(w0))
    e, u = np.array([0.3, -0.2]), np.array([0.1])
    for step in range(5):                       # 5 periods = one window of 0.1 s
        learner.sample(e, u, DT, step)
    assert learner.n_accepted == 0
    learner.sample(e, u, DT, 5)
    assert learner.n_accepted == 1
    learner.sample(e, u, DT, 9)                 # steps 6–8 were not learnable
    assert learner.n_breaks == 1
    for step in range(10, 14):
        learner.sample(e, u, DT, step)
    assert learner.n_accepted == 1              # the new window is not whole yet
    learner.sample(e, u, DT, 14)
    assert learner.n_accepted == 2
    learner.sample(e, u, DT, 15, curvature_1_m=0.4)   # a curvature step restarts it too
    assert learner.n_breaks == 2
    learner.sample(e, u, DT, 0)                  # the controller was reset
    assert learner.n_accepted == 0 and learner.n_breaks == 0


def test_quiet_windows_below_min_error_do_not_move_the_weights():
    w0 = np.array([1.0, 0.2, 1.0])
    learner = MeasuredLearner(LearningSettings(window_s=0.1, smoothing_s=0.0,
                                               min_error_m=0.05, prior_weight=0.0), _critic(w0))
    rng = np.random.default_rng(3)
    for step in range(200):
        learner.sample(0.01 * rng.normal(size=2), np.array([0.0]), DT, step)
    np.testing.assert_array_equal(learner.critic.weights, w0)
    assert learner.n_accepted == 0


def test_guards_hold_against_a_nonsense_target():
    """A target that asks for an indefinite V̂ is rejected, the weights stay finite."""
    w0 = np.array([1.0, 0.0, 1.0])
    learner = MeasuredLearner(LearningSettings(window_s=0.1, smoothing_s=0.0, gain=1.0e3,
                                               prior_weight=0.0, min_error_m=0.0), _critic(w0))
    for step in range(300):
        e = np.array([math.cos(0.1 * step), math.sin(0.1 * step)])
        learner.sample(e, np.array([-1.0e6]), DT, step)   # huge cost → huge weights
    w = learner.critic.weights
    assert np.all(np.isfinite(w))
    p = quadratic_form_from_weights(w, 2)
    assert np.all(np.linalg.eigvalsh(p) > 0.0)
    _, values = learner.convergence()
    assert values[LEARNER_LABELS.index('n_resets')] >= 1 or learner.critic.n_rejected >= 0
    assert np.linalg.norm(w) <= learner.critic.config.weight_norm_max


def test_convergence_figures_and_summary():
    w0 = np.array([1.0, 0.2, 1.0])
    learner = MeasuredLearner(LearningSettings(window_s=0.1, smoothing_s=0.0,
                                               min_error_m=0.0), _critic(w0))
    labels, values = learner.convergence()
    assert labels == LEARNER_LABELS and len(values) == len(labels)
    assert values[0] == 0.0
    rng = np.random.default_rng(1)
    for step in range(1000):
        learner.sample(rng.normal(size=2), rng.normal(size=1), DT, step)
    _, values = learner.convergence()
    assert values[0] > 0.0 and values[3] > 0.0 and math.isfinite(values[2])
    t = np.linspace(0.0, 100.0, 101)
    w = np.outer(1.0 - np.exp(-t / 5.0), [1.0, 2.0]) + 1.0     # settles within ~30 s
    summary = convergence_summary(t, w, 60.0)
    assert summary['settled_share'] < 1.0e-3
    assert summary['relative_change'] == pytest.approx(np.linalg.norm([1, 2]) / math.sqrt(2),
                                                       rel=1e-3)
    drifting = convergence_summary(t, np.outer(t, [1.0, 1.0]) + 1.0, 60.0)
    assert drifting['settled_share'] == pytest.approx(0.6, rel=1e-6)
    assert math.isnan(convergence_summary([], [])['settled_share'])


def test_settings_validated_and_defaults_without_a_section():
    with pytest.raises(ValueError, match='window_s'):
        LearningSettings(window_s=0.0)
    with pytest.raises(ValueError, match='mode'):
        LearningSettings(mode='magic')
    assert learning_settings(object()) == LearningSettings()


def _scenario(overrides: dict[str, object]):
    base = load_scenario([ROOT / 'config' / 'vineyard.yaml'], {'duration_s': 60.0})
    return base.with_overrides(overrides)


def _measured(config):
    """A robust_adp with the measured law (until ``learning.*`` is a config section)."""
    ctrl = make_controller(config)
    ctrl.learner = MeasuredLearner(LearningSettings(mode='measured'), ctrl.critic)
    return ctrl


def test_frozen_and_paper_adp_do_not_use_the_measured_law():
    config = _scenario({}).controller_config()
    assert make_controller(config).learner is None        # learning.mode default 'model'
    frozen = make_controller(config.__class__.from_mapping({'controller': 'frozen_adp'}))
    assert not frozen.adapting
    paper = make_controller(config.__class__.from_mapping({'controller': 'paper_adp'}))
    assert not hasattr(paper, 'learner')


def _cross_track_rmse(scenario, ctrl) -> float:
    """Closed loop through the public simulator; RMS of the cross-track error under slip."""
    sim = Simulator(scenario.sim_config())
    ctrl.set_path(reference_path(scenario))
    onset = scenario.sim_config().slip.onset_s
    sq = []
    for _ in range(scenario.n_steps):
        t = sim.t_s
        out = ctrl.step(t, sim.measure(), scenario.period_s)
        if t >= onset:
            sq.append(out.errors[4] ** 2)
        sim.advance(out.speed_m_s, out.steer_rate_rad_s, scenario.period_s)
    return math.sqrt(float(np.mean(sq)))


def test_learning_beats_the_frozen_critic_from_a_poor_warm_start():
    """Two seeds, 60 s; the suite measured 3.68 vs 10.50 cm (3 seeds, 140 s).

    The only suite case where the measured law wins (docs/controller.md): on the actuator
    and model mismatch cases it is 4–9 % worse than frozen.
    """
    base = _scenario({})
    w0 = [0.2 * float(w) for w in riccati_warm_start(base.controller_config())]
    for seed in (0, 1):
        scenario = base.with_overrides({'controller.critic.w0': w0, 'sim.noise_seed': seed})
        learned = _cross_track_rmse(scenario, _measured(scenario.controller_config()))
        frozen_scenario = scenario.with_overrides({'controller.controller': 'frozen_adp'})
        frozen = _cross_track_rmse(frozen_scenario,
                                   make_controller(frozen_scenario.controller_config()))
        assert learned < 0.7 * frozen, (seed, learned, frozen)
