"""The kinematic model, RK4 integrator, slip models and limits (no ROS)."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from adp_tracker.vehicle import ActuatorLimits
from sim_node.model import SimConfig, Simulator, SlipConfig, input_matrix, state_derivative

L = 0.8


def make_sim(q0, **kwargs):
    return Simulator(SimConfig(wheelbase_m=L, initial_state=q0, **kwargs))


def test_straight_line_matches_analytic():
    theta0 = 0.3
    sim = make_sim((1.0, -2.0, theta0, 0.0))
    sim.advance(0.5, 0.0, 10.0)
    np.testing.assert_allclose(
        sim.state, [1.0 + 5.0 * math.cos(theta0), -2.0 + 5.0 * math.sin(theta0), theta0, 0.0],
        atol=1e-12)
    assert sim.t_s == pytest.approx(10.0)


def test_constant_steer_circle_has_radius_l_over_tan_delta():
    delta = 0.25
    radius = L / math.tan(delta)
    sim = make_sim((0.0, 0.0, 0.0, delta))
    xs, ys = [], []
    for _ in range(200):
        sim.advance(0.7, 0.0, 0.05)
        xs.append(sim.state[0])
        ys.append(sim.state[1])
    # circle centre at (0, R) for a left turn from the origin heading +x
    np.testing.assert_allclose(np.hypot(np.array(xs), np.array(ys) - radius), radius, atol=1e-9)
    arc = 0.7 * 10.0
    np.testing.assert_allclose(sim.state[:3], [radius * math.sin(arc / radius),
                                               radius * (1.0 - math.cos(arc / radius)),
                                               arc / radius], atol=1e-9)


def _reference_solution(q0, v, rate, t_end):
    def rhs(t, q):
        return state_derivative(q, v, rate, L, SlipConfig(), False)
    sol = solve_ivp(rhs, (0.0, t_end), q0, method='DOP853', rtol=1e-12, atol=1e-12)
    return sol.y[:, -1]


def test_rk4_error_at_default_step_is_tiny_and_fourth_order():
    q0 = (0.0, 0.0, 0.1, -0.6)
    exact = _reference_solution(q0, 0.9, 0.15, 8.0)

    def error(dt):
        sim = Simulator(SimConfig(initial_state=q0, physics_dt_s=dt))
        sim.advance(0.9, 0.15, 8.0)
        return np.max(np.abs(sim.state - exact))

    assert error(0.001) < 1e-10
    # at coarse steps (where truncation dominates round-off) halving the step divides the
    # error by about 2^4 = 16
    ratio = error(0.1) / error(0.05)
    assert 12.0 < ratio < 20.0


def test_input_matrix_is_eq1():
    q = np.array([0.0, 0.0, 0.4, 0.2])
    np.testing.assert_allclose(input_matrix(q, L) @ [2.0, 0.5],
                               [2 * math.cos(0.4), 2 * math.sin(0.4), 2 * math.tan(0.2) / L, 0.5])


@pytest.mark.parametrize('theta', [0.0, 1.0, -2.5])
def test_lateral_slip_pushes_right_of_heading(theta):
    sim = make_sim((0.0, 0.0, theta, 0.0),
                   slip=SlipConfig(model='lateral', amplitude=0.2, start_s=0.0))
    sim.advance(0.0, 0.0, 2.0)
    right = np.array([math.sin(theta), -math.cos(theta)])
    np.testing.assert_allclose(sim.state[:2], 0.4 * right, atol=1e-12)
    assert sim.state[2] == pytest.approx(theta)


def test_paper_slip_is_d_as_written():
    theta, delta, a = 0.7, 0.1, 0.5
    slip = SlipConfig(model='paper', amplitude=a, start_s=0.0, stop_s=140.0)
    rates = state_derivative((0.0, 0.0, theta, delta), 0.0, 0.0, L, slip, True)
    np.testing.assert_allclose(rates, [a * math.sin(theta), a * math.cos(theta),
                                       a * math.tan(delta) / L, 1.0])
    off = SlipConfig(model='paper', amplitude=a, start_s=0.0, paper_steer_rate_rad_s=0.0)
    assert state_derivative((0.0, 0.0, theta, delta), 0.0, 0.0, L, off, True)[3] == 0.0


def test_sideslip_angle_and_ratio():
    beta, s, v = 0.1, 0.2, 1.0
    sim = make_sim((0.0, 0.0, 0.0, 0.0),
                   slip=SlipConfig(model='sideslip', amplitude=beta, slip_ratio=s, start_s=0.0))
    sim.advance(v, 0.0, 1.0)
    v_eff = (1 - s) * v
    # the rear axle crabs: lateral velocity v_eff·tan β to the left, and the body yaws by
    # -v_eff·tan β / L so that the front wheels keep rolling
    rates = sim.rates()
    assert rates[2] == pytest.approx(-v_eff * math.tan(beta) / L)
    sim0 = make_sim((0.0, 0.0, 0.0, 0.0),
                    slip=SlipConfig(model='sideslip', amplitude=beta, slip_ratio=s, start_s=0.0))
    r0 = sim0.rates()
    assert r0 == pytest.approx((0.0, 0.0, 0.0, 0.0))  # at rest no slip
    d = state_derivative((0.0, 0.0, 0.0, 0.0), v, 0.0, L,
                         SlipConfig(model='sideslip', amplitude=beta, slip_ratio=s,
                                    start_s=0.0), True)
    np.testing.assert_allclose(d[:2], [v_eff, v_eff * math.tan(beta)])


def test_slip_window_is_h_t1_minus_h_t2():
    slip = SlipConfig(model='lateral', amplitude=0.3, start_s=1.0, stop_s=2.0)
    sim = make_sim((0.0, 0.0, 0.0, 0.0), slip=slip)
    sim.advance(0.0, 0.0, 1.0)
    np.testing.assert_allclose(sim.state[:2], 0.0, atol=1e-12)
    sim.advance(0.0, 0.0, 2.0)
    np.testing.assert_allclose(sim.state[:2], [0.0, -0.3], atol=1e-12)


def test_limits_clip_commands_and_saturate_steering():
    limits = ActuatorLimits(steer_max_rad=0.5, steer_rate_max_rad_s=1.0, speed_min_m_s=0.0,
                            speed_max_m_s=1.0)
    sim = make_sim((0.0, 0.0, 0.0, 0.0), limits=limits)
    sim.advance(5.0, 10.0, 0.2)
    assert sim.last_command == (1.0, 1.0)
    assert sim.state[3] == pytest.approx(0.2)
    sim.advance(-1.0, 10.0, 1.0)
    assert sim.last_command[0] == 0.0
    assert sim.state[3] == pytest.approx(0.5)
    sim.advance(0.0, -10.0, 2.0)
    assert sim.state[3] == pytest.approx(-0.5)


def test_non_finite_command_is_rejected_and_state_kept():
    sim = make_sim((0.0, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match='non-finite'):
        sim.advance(math.nan, 0.0, 0.1)
    assert np.all(sim.state == 0.0) and sim.t_s == 0.0


def test_noise_is_seeded_and_has_the_given_sigma():
    cfg = dict(noise_position_m=0.01, noise_heading_rad=0.003, noise_seed=7)
    a = [make_sim((0.0, 0.0, 0.0, 0.0), **cfg).measure() for _ in range(2)]
    np.testing.assert_array_equal(a[0], a[1])
    sim = make_sim((0.0, 0.0, 0.0, 0.0), **cfg)
    samples = np.array([sim.measure() for _ in range(4000)])
    assert np.std(samples[:, 0]) == pytest.approx(0.01, rel=0.05)
    assert np.std(samples[:, 2]) == pytest.approx(0.003, rel=0.05)
    assert np.all(samples[:, 3] == 0.0)
    assert np.all(make_sim((0.0, 0.0, 0.0, 0.0)).measure() == 0.0)


@pytest.mark.parametrize('kwargs, match', [
    (dict(wheelbase_m=-1.0), 'wheelbase_m'),
    (dict(physics_dt_s=0.0), 'physics_dt_s'),
    (dict(noise_position_m=-0.1), 'noise_position_m'),
    (dict(initial_state=(0.0, math.nan, 0.0, 0.0)), 'initial_state'),
])
def test_bad_config_is_refused_with_the_field_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SimConfig(**kwargs)


@pytest.mark.parametrize('kwargs, match', [
    (dict(model='mud'), 'slip_model'),
    (dict(model='lateral', start_s=5.0, stop_s=1.0), 'stop_s'),
    (dict(model='sideslip', slip_ratio=1.5), 'slip_ratio'),
    (dict(model='lateral', amplitude=math.inf), 'amplitude'),
])
def test_bad_slip_is_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SlipConfig(**kwargs)


def test_a_step_that_diverges_is_undone_and_reported():
    from sim_node.model import DivergedError
    sim = make_sim((0.0, 0.0, 0.0, 0.0), divergence_limit_m=100.0)
    sim.advance(1.0, 0.0, 1.0)
    before, t_before = sim.state, sim.t_s
    with pytest.raises(DivergedError, match='diverged'):
        sim.advance(1.0e6, 0.0, 0.02)  # 20 km in one step
    np.testing.assert_array_equal(sim.state, before)
    assert sim.t_s == t_before
    with pytest.raises(DivergedError):
        sim.advance(1e308, 1e308, 0.02)  # overflows to inf
