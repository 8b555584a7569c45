"""The kinematic model, RK4 integrator, slip models and limits (no ROS)."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from adp_tracker.core.vehicle import ActuatorLimits
from sim_node import integrator
from sim_node.model import (
    SimConfig,
    Simulator,
    SlipConfig,
    SlipSegment,
    input_matrix,
    state_derivative,
)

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
        return state_derivative(q, v, rate, L, SlipConfig(), t)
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
    sim.advance(0.5, 0.0, 2.0)  # rolling at 0.5 m/s >= v_ref: the full slip velocity
    ahead = np.array([math.cos(theta), math.sin(theta)])
    right = np.array([math.sin(theta), -math.cos(theta)])
    np.testing.assert_allclose(sim.state[:2], 1.0 * ahead + 0.4 * right, atol=1e-12)
    assert sim.state[2] == pytest.approx(theta)


def test_a_stopped_robot_is_not_pushed_sideways():
    # issue 11: lateral and sideslip act on a rolling robot only; the paper's D stays literal
    for model, amplitude in (('lateral', 0.2), ('lateral', -0.3), ('sideslip', 0.2)):
        sim = make_sim((1.0, 2.0, 0.7, 0.1),
                       slip=SlipConfig(model=model, amplitude=amplitude, start_s=0.0))
        sim.advance(0.0, 0.0, 5.0)
        np.testing.assert_array_equal(sim.state, [1.0, 2.0, 0.7, 0.1])
        assert sim.slip_now() == (True, 0.0, 0.0, 0.0, 0.0)
    paper = make_sim((0.0, 0.0, 0.0, 0.0),
                     slip=SlipConfig(model='paper', amplitude=0.5, start_s=0.0,
                                     paper_steer_rate_rad_s=0.0))
    paper.advance(0.0, 0.0, 1.0)
    np.testing.assert_allclose(paper.state, [0.0, 0.5, 0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize('speed', [0.02, 0.05, -0.08, 0.1, 0.3])
def test_lateral_slip_scales_with_the_wheel_speed_up_to_v_ref(speed):
    a, ref = 0.2, 0.1
    sim = make_sim((0.0, 0.0, 0.0, 0.0), slip=SlipConfig(model='lateral', amplitude=a,
                                                          start_s=0.0, ref_speed_m_s=ref))
    sim.advance(speed, 0.0, 2.0)
    a_eff = a * min(1.0, abs(speed) / ref)
    np.testing.assert_allclose(sim.state[:2], [2.0 * speed, -2.0 * a_eff], atol=1e-12)
    # v_ref = 0: no scaling, the slip velocity acts at standstill (the old behaviour)
    literal = make_sim((0.0, 0.0, 0.0, 0.0), slip=SlipConfig(
        model='lateral', amplitude=a, start_s=0.0, ref_speed_m_s=0.0))
    literal.advance(0.0, 0.0, 2.0)
    np.testing.assert_allclose(literal.state[:2], [0.0, -2.0 * a], atol=1e-12)


def test_paper_slip_is_d_as_written():
    theta, delta, a = 0.7, 0.1, 0.5
    slip = SlipConfig(model='paper', amplitude=a, start_s=0.0, stop_s=140.0)
    rates = state_derivative((0.0, 0.0, theta, delta), 0.0, 0.0, L, slip, 0.0)
    np.testing.assert_allclose(rates, [a * math.sin(theta), a * math.cos(theta),
                                       a * math.tan(delta) / L, 1.0])
    off = SlipConfig(model='paper', amplitude=a, start_s=0.0, paper_steer_rate_rad_s=0.0)
    assert state_derivative((0.0, 0.0, theta, delta), 0.0, 0.0, L, off, 0.0)[3] == 0.0
    assert state_derivative((0.0, 0.0, theta, delta), 0.0, 0.0, L, slip, 140.0)[3] == 0.0
    with pytest.raises(TypeError, match='t_s'):  # the old bool flag is refused, not misread
        state_derivative((0.0, 0.0, theta, delta), 0.0, 0.0, L, slip, True)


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
                                    start_s=0.0), 0.0)
    np.testing.assert_allclose(d[:2], [v_eff, v_eff * math.tan(beta)])


def test_slip_window_is_h_t1_minus_h_t2():
    slip = SlipConfig(model='lateral', amplitude=0.3, start_s=1.0, stop_s=2.0)
    sim = make_sim((0.0, 0.0, 0.0, 0.0), slip=slip)
    sim.advance(0.5, 0.0, 1.0)
    np.testing.assert_allclose(sim.state[:2], [0.5, 0.0], atol=1e-12)
    sim.advance(0.5, 0.0, 2.0)
    np.testing.assert_allclose(sim.state[:2], [1.5, -0.3], atol=1e-12)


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


def _commands(n, seed, v_lo=0.0):
    """A control sequence that saturates the steering, stops and crawls (below v_ref)."""
    rng = np.random.default_rng(seed)
    v = rng.uniform(v_lo, 1.0, n)
    v[rng.random(n) < 0.1] = v_lo
    return np.column_stack([v, rng.uniform(-1.5, 1.5, n)])


def _run(sim, commands, period=0.02):
    states = []
    for v, rate in commands:
        sim.advance(v, rate, period)
        states.append(sim.state)
    return np.array(states)


LIMITS = ActuatorLimits(steer_max_rad=0.6, steer_rate_max_rad_s=1.0, speed_min_m_s=0.0,
                        speed_max_m_s=1.0)


@pytest.mark.parametrize('slip', [
    SlipConfig(),
    SlipConfig(model='lateral', amplitude=0.2, start_s=1.013, stop_s=4.5071),
    SlipConfig(model='lateral', amplitude=-0.3, start_s=0.0),
    SlipConfig(model='lateral', amplitude=0.3, start_s=1.003, stop_s=1.011),
    SlipConfig(profile=(SlipSegment(0.5, 1.005, 'lateral', 0.2),
                        SlipSegment(1.005, 1.0101, 'lateral', -0.1),  # in one advance
                        SlipSegment(2.0, 3.0, 'lateral', 0.4))),
], ids=['none', 'lateral-window', 'lateral-always', 'lateral-in-one-advance',
                              'lateral-profile'])
def test_fast_path_is_bit_identical_to_the_generic_path(slip, monkeypatch):
    cfg = SimConfig(limits=LIMITS, slip=slip, initial_state=(0.3, -0.2, 2.5, 0.55),
                    steer_gain=0.9)
    commands = _commands(300, seed=4)
    fast, generic = Simulator(cfg), Simulator(cfg, fast=False)
    b = _run(generic, commands)
    calls = []
    generic_path = integrator._generic
    monkeypatch.setattr(integrator, '_generic', lambda *a: calls.append(1) or generic_path(*a))
    a = _run(fast, commands)
    # the fast kernels did the work (two segments in one advance: that one goes generic)
    assert len(calls) == (1 if slip.profile else 0)
    assert a.tobytes() == b.tobytes()  # every bit, every step
    assert fast.t_s == generic.t_s and fast.rates() == generic.rates()
    assert np.abs(a[:, 3]).max() == 0.6  # the run saturates the steering


def _old_advance(q, t0_steps, v, rate, n, slip_amp, start_s, stop_s, dt=0.001, steer_max=0.6):
    """The Simulator.advance loop before actuator dynamics (none / lateral), verbatim maths."""
    x, y, th, de = q
    half = 0.5 * dt

    def deriv(s, on):
        sx, sy = (slip_amp * math.sin(s[2]), -slip_amp * math.cos(s[2])) if on else (0.0, 0.0)
        return (v * math.cos(s[2]) + sx, v * math.sin(s[2]) + sy,
                v * math.tan(s[3]) / L + 0.0, rate + 0.0)
    for k in range(n):
        on = start_s <= (t0_steps + k) * dt < stop_s
        k1 = deriv((x, y, th, de), on)
        k2 = deriv((x + half * k1[0], y + half * k1[1], th + half * k1[2], de + half * k1[3]), on)
        k3 = deriv((x + half * k2[0], y + half * k2[1], th + half * k2[2], de + half * k2[3]), on)
        k4 = deriv((x + dt * k3[0], y + dt * k3[1], th + dt * k3[2], de + dt * k3[3]), on)
        sixth = dt / 6.0
        x += sixth * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        y += sixth * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        th += sixth * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
        de += sixth * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
        de = min(max(de, -steer_max), steer_max)
    return x, y, th, de


@pytest.mark.parametrize('fast', [True, False])
def test_ideal_actuators_are_the_model_before_actuator_dynamics(fast):
    # steer_lag_s 0, steer_gain 1, speed_lag_s 0 (and a rolling robot, v >= v_ref) reproduce
    # the old integrator's floats exactly
    slip = SlipConfig(model='lateral', amplitude=0.2, start_s=1.013, stop_s=4.5)
    sim = Simulator(SimConfig(limits=LIMITS, slip=slip, initial_state=(0.3, -0.2, 2.5, 0.55)),
                    fast=fast)
    q, steps = (0.3, -0.2, 2.5, 0.55), 0
    for v, rate in _commands(300, seed=5, v_lo=0.1):
        sim.advance(v, rate, 0.02)
        v_c, rate_c, _ = LIMITS.clip_command(v, rate, q[3])
        q = _old_advance(q, steps, v_c, rate_c, 20, 0.2, 1.013, 4.5)
        steps += 20
        assert list(sim.state) == list(q)
