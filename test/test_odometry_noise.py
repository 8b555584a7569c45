"""The odometry error models (ROS-free).

White is the old stream bit for bit; drift is continuous, seeded, grows with the distance
travelled as documented, and is validated.
"""

import math

import numpy as np
import pytest

from sim_node.model import SIM_PARAMETER_DEFAULTS, SimConfig, Simulator, sim_config_from_params
from sim_node.odometry_noise import OdometryNoise, OdometryNoiseConfig

DRIFT = OdometryNoiseConfig(model='drift', drift_position_m_per_sqrt_m=0.002,
                            drift_heading_rad_per_sqrt_m=0.0005)


def straight_line(n, step_m=0.01, heading=0.3):
    """States along a line from (1, 2): n poses ``step_m`` apart."""
    c, s = math.cos(heading), math.sin(heading)
    return [np.array([1.0 + k * step_m * c, 2.0 + k * step_m * s, heading, 0.1])
            for k in range(n)]


def test_white_is_the_stream_of_the_simulator_before_the_drift_model():
    config = OdometryNoiseConfig(model='white', position_m=0.01, heading_rad=0.003)
    noise, rng = OdometryNoise(seed=5), np.random.default_rng(5)
    for q in straight_line(50):
        expected = q.copy()  # the old Simulator.measure, verbatim
        expected[:2] += rng.normal(0.0, 0.01, size=2)
        expected[2] += rng.normal(0.0, 0.003)
        assert np.array_equal(noise.measure(q, config), expected)


@pytest.mark.parametrize('sigma_p, sigma_h', [(0.01, 0.0), (0.0, 0.003), (0.01, 0.003)])
def test_white_stream_with_either_sigma_zero_and_a_list_state(sigma_p, sigma_h):
    # only the σ that are non-zero draw, in the order x, y, θ (one call or two: same floats)
    config = OdometryNoiseConfig(model='white', position_m=sigma_p, heading_rad=sigma_h)
    noise, rng = OdometryNoise(seed=3), np.random.default_rng(3)
    for q in straight_line(40):
        expected = q.copy()
        if sigma_p > 0.0:
            expected[:2] += rng.normal(0.0, sigma_p, size=2)
        if sigma_h > 0.0:
            expected[2] += rng.normal(0.0, sigma_h)
        got = noise.measure(q.tolist(), config)
        assert got.dtype == np.float64 and np.array_equal(got, expected)


def test_white_simulator_measurements_unchanged_by_default():
    # SimConfig's default model is white: the batch runner and the node draw what they drew
    cfg = SimConfig(noise_position_m=0.01, noise_heading_rad=0.003, noise_seed=7)
    sim, rng = Simulator(cfg), np.random.default_rng(7)
    for _ in range(20):
        sim.advance(0.5, 0.1, 0.02)
        expected = sim.state
        expected[:2] += rng.normal(0.0, 0.01, size=2)
        expected[2] += rng.normal(0.0, 0.003)
        assert np.array_equal(sim.measure(), expected)


def test_drift_keeps_odometry_continuous():
    poses = straight_line(500, step_m=0.01)
    drift_noise, white_noise = OdometryNoise(1), OdometryNoise(1)
    drift = np.array([drift_noise.measure(q, DRIFT) for q in poses])
    white = np.array([white_noise.measure(q, OdometryNoiseConfig(position_m=0.01))
                      for q in poses])
    truth_steps = np.diff(np.array(poses)[:, :2], axis=0)
    # drift: each odometry step is the true 1 cm step plus a sub-millimetre error
    drift_jumps = np.linalg.norm(np.diff(drift[:, :2], axis=0) - truth_steps, axis=1)
    white_jumps = np.linalg.norm(np.diff(white[:, :2], axis=0) - truth_steps, axis=1)
    assert drift_jumps.max() < 6 * 0.002 * math.sqrt(0.01) + 6 * 0.0005 * 0.01 * 5.0
    assert np.median(white_jumps) > 10 * np.median(drift_jumps)
    # it starts at the truth and the error accumulates
    assert np.array_equal(drift[0], poses[0])
    assert 0.0 < np.linalg.norm(drift[-1, :2] - poses[-1][:2])


def test_drift_is_seeded_and_exact_while_standing_still():
    poses = straight_line(30)
    a, b, c = ([noise.measure(q, DRIFT) for q in poses]
               for noise in (OdometryNoise(3), OdometryNoise(3), OdometryNoise(4)))
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[-1], c[-1])
    noise, still = OdometryNoise(3), poses[0]
    # no distance, no drift (random numbers are still drawn: the stream stays aligned)
    assert all(np.array_equal(noise.measure(still, DRIFT), still) for _ in range(5))
    assert noise.distance_m == 0.0 and noise.variances(DRIFT) == (0.0, 0.0)


def test_drift_grows_as_documented():
    # σ_p only: position error variance σ_p²·s per axis; σ_θ only: heading σ_θ²·s and the
    # lateral error of a straight run σ_θ²·s³/3
    n, step = 101, 0.1  # 10 m
    poses = straight_line(n, step_m=step, heading=0.0)
    s = (n - 1) * step
    pos_only = OdometryNoiseConfig(model='drift', drift_position_m_per_sqrt_m=0.01)
    head_only = OdometryNoiseConfig(model='drift', drift_heading_rad_per_sqrt_m=0.01)
    errors_p, errors_h = [], []
    for seed in range(400):
        noise_p, noise_h = OdometryNoise(seed), OdometryNoise(seed)
        for q in poses:
            out_p, out_h = noise_p.measure(q, pos_only), noise_h.measure(q, head_only)
        errors_p.append(out_p[:2] - q[:2])
        errors_h.append((out_h[1] - q[1], out_h[2] - q[2]))
    errors_p, errors_h = np.array(errors_p), np.array(errors_h)
    assert noise_p.distance_m == pytest.approx(s)
    assert np.var(errors_p, axis=0) == pytest.approx([0.01**2 * s] * 2, rel=0.2)
    assert np.var(errors_h[:, 1]) == pytest.approx(0.01**2 * s, rel=0.2)
    assert np.var(errors_h[:, 0]) == pytest.approx(0.01**2 * s**3 / 3.0, rel=0.25)
    var_xy, var_yaw = noise_h.variances(head_only)
    assert var_yaw == pytest.approx(0.01**2 * s) and var_xy == pytest.approx(0.01**2 * s**3 / 3)


def test_restart_sets_the_drift_back_to_zero():
    noise = OdometryNoise(2)
    for q in straight_line(100, step_m=0.1):
        noise.measure(q, DRIFT)
    q = straight_line(1)[0]
    assert noise.distance_m > 9.0
    noise.restart()
    assert np.array_equal(noise.measure(q, DRIFT), q) and noise.distance_m == 0.0


@pytest.mark.parametrize(('kwargs', 'match'), [
    (dict(model='pink'), 'noise_model'),
    (dict(model='drift', drift_position_m_per_sqrt_m=-1e-3), 'drift_position_m_per_sqrt_m'),
    (dict(model='drift', drift_heading_rad_per_sqrt_m=math.nan), 'drift_heading_rad_per_sqrt_m'),
])
def test_bad_noise_configuration_is_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        OdometryNoiseConfig(**kwargs)
    sim_kwargs = {{'model': 'noise_model'}.get(k, k): v for k, v in kwargs.items()}
    with pytest.raises(ValueError, match=match):
        SimConfig(**sim_kwargs)


def test_simulator_drift_from_parameters():
    # a drive that follows the speed step at once (the default one ramps at 1 m/s²)
    values = dict(SIM_PARAMETER_DEFAULTS, noise_model='drift', slip_model='none',
                  initial_x_m=0.0, initial_y_m=0.0, initial_heading_rad=0.0, noise_seed=3,
                  accel_max_m_s2=50.0)
    cfg = sim_config_from_params(values)
    assert cfg.noise_model == 'drift'
    assert cfg.odometry_noise.position_sigma == SIM_PARAMETER_DEFAULTS[
        'drift_position_m_per_sqrt_m']
    sim = Simulator(cfg)
    first = sim.measure()
    assert np.array_equal(first, sim.state)  # the drift starts at zero
    previous = first
    for _ in range(100):  # 2 s at 0.5 m/s: 1 m
        sim.advance(0.5, 0.0, 0.02)
        m = sim.measure()
        assert abs(m[0] - previous[0] - 0.01) < 1e-3  # continuous: each step ≈ 1 cm
        previous = m
    var_xy, var_yaw = sim.odometry_variances()
    assert var_yaw == pytest.approx(cfg.drift_heading_rad_per_sqrt_m**2 * 1.0, rel=1e-6)
    assert var_xy > cfg.drift_position_m_per_sqrt_m**2 * 0.99
    sim.reset()
    assert np.array_equal(sim.measure(), sim.state)  # a reset restarts the drift
