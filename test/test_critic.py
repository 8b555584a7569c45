"""Tests of the critic: basis, Jacobian, policies, discretized adaptive law (no rclpy)."""

from __future__ import annotations

import numpy as np
import pytest

from adp_tracker.controllers.critic import (
    Critic,
    CriticConfig,
    quadratic_basis,
    quadratic_basis_jacobian,
    quadratic_form_from_weights,
    weight_labels,
    weights_from_quadratic_form,
)


def test_basis_order_and_labels_follow_eq30():
    e = np.array([2.0, 3.0, 5.0, 7.0])
    np.testing.assert_allclose(
        quadratic_basis(e), [4, 6, 10, 14, 9, 15, 21, 25, 35, 49])
    assert weight_labels(4) == ('w_e1e1', 'w_e1e2', 'w_e1e3', 'w_e1e4', 'w_e2e2', 'w_e2e3',
                                'w_e2e4', 'w_e3e3', 'w_e3e4', 'w_e4e4')
    assert quadratic_basis(np.ones(3)).shape == (6,)


@pytest.mark.parametrize('n', [2, 4, 5])
def test_jacobian_matches_finite_differences(n):
    rng = np.random.default_rng(n)
    e = rng.normal(size=n)
    jac = quadratic_basis_jacobian(e)
    h = 1e-6
    fd = np.empty_like(jac)
    for m in range(n):
        d = np.zeros(n)
        d[m] = h
        fd[:, m] = (quadratic_basis(e + d) - quadratic_basis(e - d)) / (2 * h)
    np.testing.assert_allclose(jac, fd, rtol=1e-7, atol=1e-8)


def test_weight_quadratic_form_round_trip_and_value():
    rng = np.random.default_rng(1)
    m = rng.normal(size=(4, 4))
    p = m @ m.T
    w = weights_from_quadratic_form(p)
    np.testing.assert_allclose(quadratic_form_from_weights(w, 4), p, atol=1e-12)
    critic = Critic(CriticConfig(), w)
    e = rng.normal(size=4)
    assert critic.value(e) == pytest.approx(e @ p @ e)
    np.testing.assert_allclose(critic.value_gradient(e), 2 * p @ e, atol=1e-12)
    np.testing.assert_allclose(critic.value_gradient(e),
                               quadratic_basis_jacobian(e).T @ w, atol=1e-12)


def test_control_equals_eq28_by_hand():
    # W = [1..10], e = [0.1, -0.2, 0.05, 0.02], q = [x, y, θ = 0.3, δ = 0.1], L = 0.8, R = 0.01 I
    w = np.arange(1.0, 11.0)
    e = np.array([0.1, -0.2, 0.05, 0.02])
    theta, delta, wheelbase = 0.3, 0.1, 0.8
    g = np.array([[np.cos(theta), 0.0], [np.sin(theta), 0.0],
                  [np.tan(delta) / wheelbase, 0.0], [0.0, 1.0]])
    critic = Critic(CriticConfig(), w)
    # ∇φᵀW by hand: dV/de1 = 2·1·e1 + 2e2 + 3e3 + 4e4, etc.
    e1, e2, e3, e4 = e
    grad = np.array([2 * 1 * e1 + 2 * e2 + 3 * e3 + 4 * e4,
                     2 * e1 + 2 * 5 * e2 + 6 * e3 + 7 * e4,
                     3 * e1 + 6 * e2 + 2 * 8 * e3 + 9 * e4,
                     4 * e1 + 7 * e2 + 9 * e3 + 2 * 10 * e4])
    np.testing.assert_allclose(grad, [0.03, -1.36, 0.08, -0.15], atol=1e-12)
    v_expected = -0.5 * 100.0 * (np.cos(0.3) * 0.03 + np.sin(0.3) * -1.36
                                 + np.tan(0.1) / 0.8 * 0.08)
    rate_expected = -0.5 * 100.0 * -0.15
    u = critic.control(e, g)
    np.testing.assert_allclose(u, [v_expected, rate_expected], rtol=1e-12)
    np.testing.assert_allclose(u, [18.16070, 7.5], rtol=1e-6)
    # worst-case disturbance with h = I, literal γ = 0.5: 1/(2·0.25) = 2
    np.testing.assert_allclose(critic.disturbance(e, np.eye(4)), 2.0 * grad, rtol=1e-12)


def test_regressor_and_target_match_eq16_17():
    cfg = CriticConfig(gamma=0.5, bound_mode='quadratic', bound_coeff=3.0)
    critic = Critic(cfg, np.zeros(10))
    rng = np.random.default_rng(2)
    e, e_dot, u = rng.normal(size=4), rng.normal(size=4), rng.normal(size=2)
    a = -0.5 * quadratic_basis(e) + quadratic_basis_jacobian(e) @ e_dot
    np.testing.assert_allclose(critic.regressor(e, e_dot), a, atol=1e-12)
    b = e @ e + 0.01 * u @ u + 3.0 * e @ e
    assert critic.target(e, u) == pytest.approx(b)


def test_float_regressor_and_target_equal_the_array_expressions_bit_for_bit():
    # the law's A and B are computed on floats for speed; the runs stay bit-identical only
    # if every number is the array expression's, and one input weight still serves all inputs
    cfg = CriticConfig(gamma=0.5, q_diag=(1.0, 20.0, 1.0, 0.1), r_diag=(1.0, 0.5))
    critic = Critic(cfg, np.zeros(10))
    one_r = Critic(CriticConfig(q_diag=(1.0, 20.0, 1.0, 0.1), r_diag=(0.5,)), np.zeros(10))
    i, j = np.triu_indices(4)
    rng = np.random.default_rng(7)
    q, r = np.array(cfg.q_diag), np.array(cfg.r_diag)
    for _ in range(200):
        e, e_dot, u = rng.normal(size=4), rng.normal(size=4), rng.normal(size=2)
        a = -0.5 * (e[i] * e[j]) + e[i] * e_dot[j] + e[j] * e_dot[i]
        assert np.array_equal(critic.regressor(e, e_dot), a)
        assert critic.target(e, u) == float(np.dot(q * e, e) + np.dot(r * u, u))
        assert one_r.target(e, u) == float(np.dot(q * e, e) + np.dot(0.5 * u, u))


def test_update_with_the_target_handed_in_is_the_same_step():
    rng = np.random.default_rng(4)
    critics = [Critic(CriticConfig(gamma=0.5), np.ones(10)) for _ in range(3)]
    for _ in range(50):
        e, e_dot, u = rng.normal(size=4), rng.normal(size=4), rng.normal(size=2)
        critics[0].update(e, e_dot, u, 0.02)
        critics[1].update(e, e_dot, u, 0.02, critics[1].target(e, u))
        critics[2].update(e, e_dot, u, 0.02, critics[2].target(e, u) + 1.0)
    assert critics[0].weights.tobytes() == critics[1].weights.tobytes()
    assert not np.allclose(critics[0].weights, critics[2].weights)


def test_adaptive_law_converges_to_true_weights_with_persistent_excitation():
    # Theorem 1 setting: B = −WᵀA with a persistently exciting A; stiff paper gains at 1 ms.
    rng = np.random.default_rng(3)
    w_true = rng.normal(scale=10.0, size=10)
    critic = Critic(CriticConfig(), np.zeros(10), e0=np.eye(10), o0=np.ones(10))
    dt = 1e-3
    for _ in range(4000):
        a = 3.0 * rng.normal(size=10)
        critic.update_ab(a, -float(w_true @ a), dt)
    np.testing.assert_allclose(critic.weights, w_true, atol=1e-3 * np.linalg.norm(w_true))
    assert critic.n_resets == 0


def test_discretization_is_stable_where_explicit_euler_diverges():
    # |A|² ≈ 1e3, ξ = 50, Δt = 20 ms: ξΔt·λ_max(E) ≫ 2, explicit Euler would blow up.
    rng = np.random.default_rng(4)
    w_true = rng.normal(size=10)
    critic = Critic(CriticConfig(), np.zeros(10))
    for _ in range(500):
        a = 10.0 * rng.normal(size=10)
        reset = critic.update_ab(a, -float(w_true @ a), 0.02)
        assert not reset
        assert np.all(np.isfinite(critic.weights))
    np.testing.assert_allclose(critic.weights, w_true, atol=1e-6)


def test_non_finite_or_runaway_weights_reset_to_warm_start():
    w0 = np.full(10, 2.0)
    critic = Critic(CriticConfig(weight_norm_max=100.0), w0)
    assert critic.update_ab(np.full(10, np.nan), 1.0, 0.01)
    assert critic.n_resets == 1 and 'non-finite' in critic.last_reset_reason
    np.testing.assert_allclose(critic.weights, w0)
    # a huge target pushes Ŵ above the bound -> reset, counted
    a = np.zeros(10)
    a[0] = 1.0
    assert critic.update_ab(a, -1e9, 1.0)
    assert critic.n_resets == 2 and 'norm' in critic.last_reset_reason
    np.testing.assert_allclose(critic.weights, w0)


@pytest.mark.parametrize('kwargs, field', [
    ({'eta': -1.0}, 'eta'), ({'q_diag': (1.0, 1.0)}, 'q_diag'), ({'r_diag': (0.0,)}, 'r_diag'),
    ({'bound_mode': 'cubic'}, 'bound_mode'), ({'attenuation': 0.0}, 'attenuation'),
    ({'gamma': float('nan')}, 'gamma'),
])
def test_config_errors_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        CriticConfig(**kwargs)


def test_bad_initial_arrays_are_rejected():
    with pytest.raises(ValueError, match='w0'):
        Critic(CriticConfig(), np.zeros(9))
    with pytest.raises(ValueError, match='e0'):
        Critic(CriticConfig(), np.zeros(10), e0=np.eye(9))


def test_step_weights_is_the_backward_euler_step_with_the_guards():
    """update_ab = filter update + step_weights (the paper's path is unchanged by the split)."""
    config = CriticConfig(gamma=0.5, eta=100.0, xi=50.0)
    rng = np.random.default_rng(7)
    w0 = weights_from_quadratic_form(np.eye(4) * 2.0)
    critic = Critic(config, w0)
    a, b, dt = rng.normal(size=10), 3.0, 0.02
    decay = np.exp(-config.eta * dt)
    gain = (1.0 - decay) / config.eta
    e_f = gain * np.outer(a, a)
    o_f = gain * b * a
    expected = np.linalg.solve(np.eye(10) + config.xi * dt * e_f, w0 - config.xi * dt * o_f)
    critic.update_ab(a, b, dt)
    np.testing.assert_allclose(critic.weights, expected, rtol=1e-10)
    direct = Critic(config, w0)
    direct.step_weights(e_f, o_f, dt, config.xi)
    np.testing.assert_allclose(direct.weights, expected, rtol=1e-10)
    # a step that would make V̂ indefinite is skipped and counted
    guarded = Critic(CriticConfig(require_positive_definite=True), w0)
    guarded.step_weights(np.eye(10), 1.0e3 * w0, 1.0, 1.0)
    assert guarded.n_rejected == 1
    np.testing.assert_array_equal(guarded.weights, w0)
    # a runaway step resets
    bounded = Critic(CriticConfig(weight_norm_max=10.0), w0)
    assert bounded.step_weights(np.zeros((10, 10)), -1.0e3 * np.ones(10), 1.0, 1.0)
    assert bounded.n_resets == 1
