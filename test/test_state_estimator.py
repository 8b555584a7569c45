"""The estimator, the drive's default limit, smooth commands (issue 23, item 2).

The pose estimator the laws see the odometry through, the default 1 m/s² the governor
enforces, and the commands' smoothness on the default scenario.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from adp_tracker.controllers import ControllerConfig, make_controller
from adp_tracker.controllers.state_estimator import (
    EstimatorSettings,
    PoseEstimator,
    kalman_gains,
)
from adp_tracker.core.governor import CommandGovernor
from adp_tracker.core.vehicle import DEFAULT_LIMITS
from adp_tracker.runs.batch import evaluate
from adp_tracker.runs.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
DT = 0.02


def _drive(estimator: PoseEstimator, n: int, speed: float, slip_left: float, sigma: float,
           rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Straight along +x at ``speed`` with a lateral slip; (true, filtered) positions."""
    true, est = np.zeros((n, 2)), np.zeros((n, 2))
    x = y = 0.0
    for k in range(n):
        q = np.array([x + rng.normal(0, sigma), y + rng.normal(0, sigma), 0.0, 0.0])
        out = estimator.update(q, DT)
        true[k], est[k] = (x, y), out[:2]
        estimator.command_applied(speed, 0.0)
        x += speed * DT
        y += slip_left * DT
    return true, est


def test_kalman_gains_are_the_steady_state_filter() -> None:
    k1, k2 = kalman_gains(0.01, DT, 0.0, 0.02)
    r = 0.01 ** 2 * DT
    assert k2 == pytest.approx(0.02 / math.sqrt(r))
    assert k1 == pytest.approx(math.sqrt(2.0 * k2))   # q1 = 0: a Butterworth pair
    assert kalman_gains(0.0, DT, 0.0, 0.02) == (math.inf, math.inf)
    # more noise: a lower bandwidth
    assert kalman_gains(0.02, DT, 0.0, 0.02)[0] < k1


def test_the_filtered_pose_has_a_fraction_of_the_noise_and_no_slip_bias() -> None:
    rng = np.random.default_rng(3)
    est = PoseEstimator(EstimatorSettings(), wheelbase_m=0.8)
    true, filtered = _drive(est, 3000, 0.5, 0.2, 0.01, rng)
    err = filtered[1000:] - true[1000:]
    assert float(np.std(err[:, 1])) < 0.4 * 0.01
    assert abs(float(np.mean(err[:, 1]))) < 0.002          # the slip biases nothing
    assert est.slip_left_m_s == pytest.approx(0.2, abs=0.02)
    # step to step the pose moves smoothly: the noise's share of a step is small
    steps = np.diff(filtered[1000:, 1]) - 0.2 * DT
    assert float(np.median(np.abs(steps))) < 0.15 * 0.01


def test_the_drive_s_speed_error_moves_the_pose_along_the_heading_only() -> None:
    """A rolling wheel moves along its heading: across it only the slip state explains motion.

    The same noise along and across a straight drive: the cross-heading estimate takes the
    lower gain (no white lateral velocity error), so it is smoother step to step than the
    along-heading one; with ``lateral_speed_noise_m_s_per_sqrt_s`` equal to the speed's the
    two channels are the same filter (the old isotropic one) again.
    """
    settings = EstimatorSettings(speed_noise_m_s_per_sqrt_s=0.02)
    k_along = kalman_gains(0.01, DT, 0.02, settings.slip_change_m_s_per_sqrt_s)
    k_across = kalman_gains(0.01, DT, 0.0, settings.slip_change_m_s_per_sqrt_s)
    assert k_across[0] < k_along[0] and k_across[1] == k_along[1]

    def step_noise(s: EstimatorSettings) -> tuple[float, float]:
        _, filtered = _drive(PoseEstimator(s, wheelbase_m=0.8), 4000, 0.5, 0.1, 0.01,
                             np.random.default_rng(5))
        steps = np.diff(filtered[1000:], axis=0) - np.array([0.5, 0.1]) * DT
        return tuple(float(np.median(np.abs(steps[:, i]))) for i in (0, 1))

    along, across = step_noise(settings)
    assert across < 0.8 * along
    same = step_noise(EstimatorSettings(speed_noise_m_s_per_sqrt_s=0.02,
                                        lateral_speed_noise_m_s_per_sqrt_s=0.02))
    assert same[1] == pytest.approx(same[0], rel=0.15)
    assert across < 0.8 * same[1]


def test_perfect_odometry_or_disabled_passes_through() -> None:
    q = np.array([1.0, 2.0, 0.3, 0.1])
    for settings in (EstimatorSettings(position_noise_m=0.0, heading_noise_rad=0.0),
                     EstimatorSettings(enabled=False)):
        est = PoseEstimator(settings, 0.8)
        assert est.passthrough
        assert est.update(q, DT) is q
    assert make_controller(ControllerConfig(estimator=EstimatorSettings(
        enabled=False))).estimator is None
    # the literal paper_adp never filters
    assert make_controller(ControllerConfig(controller='paper_adp')).estimator is None
    assert make_controller(ControllerConfig(controller='lqr_i')).estimator is not None


def test_a_jump_of_the_odometry_restarts_on_the_measurement() -> None:
    est = PoseEstimator(EstimatorSettings(), 0.8)
    est.update(np.zeros(4), DT)
    out = est.update(np.array([3.0, 0.0, 0.0, 0.0]), DT)
    assert out[0] == 3.0


def test_the_heading_stays_on_the_measurement_branch() -> None:
    est = PoseEstimator(EstimatorSettings(), 0.8)
    est.update(np.array([0.0, 0.0, math.pi - 0.001, 0.0]), DT)
    out = est.update(np.array([0.0, 0.0, -math.pi + 0.001, 0.0]), DT)
    assert abs(out[2] - (-math.pi + 0.001)) < 0.01


def test_the_default_drive_limits_the_acceleration_to_1_m_s2() -> None:
    """Old code: 50 m/s², which let a speed command jump 1 m/s in one 20 ms step."""
    assert DEFAULT_LIMITS.accel_max_m_s2 <= 1.0
    gov = CommandGovernor()
    speeds = [gov.govern(1.0, 0.0, 0.0, DT).speed_m_s for _ in range(60)]
    assert speeds[0] == pytest.approx(DEFAULT_LIMITS.accel_max_m_s2 * DT)
    assert float(np.max(np.diff(speeds))) <= DEFAULT_LIMITS.accel_max_m_s2 * DT * (1 + 1e-12)
    assert speeds[-1] == pytest.approx(1.0)
    assert load_scenario([ROOT / 'config' / 'vineyard.yaml']).vehicle['accel_max_m_s2'] <= 1.0


@pytest.mark.parametrize(('controller', 'dv_p50_max', 'flips_max', 'tv_max'), [
    ('robust_adp', 0.02, 6.0, 1.0),    # old code: 0.10 m/s, 17 /s, 3.5 rad/s²
    ('lqr_i', 0.002, 12.0, 5.0),       # old code: 0.005 m/s, 24 /s, 25 rad/s²
])
def test_commands_on_the_default_scenario_are_smooth(controller: str, dv_p50_max: float,
                                                     flips_max: float, tv_max: float) -> None:
    base = load_scenario([ROOT / 'config' / 'vineyard.yaml'])
    result = evaluate(base.with_overrides({'controller.controller': controller,
                                           'duration_s': 60.0}))
    slip = result.metrics['windows']['during_slip']
    smooth = slip['smoothness']
    assert not result.lost
    assert smooth['dv_step_p50_m_s'] < dv_p50_max
    assert smooth['steer_rate_sign_changes_per_s'] < flips_max
    assert smooth['steer_rate_tv_rad_s2'] < tv_max
    assert slip['errors']['cross_track']['rmse'] < 0.05


def test_the_realistic_case_file_is_the_issue_s_case() -> None:
    sc = load_scenario([ROOT / 'config' / 'realistic.yaml'])
    assert (sc.path['speed_m_s'], sc.path['turn_speed_m_s'], sc.duration_s) == (0.8, 0.8, 115.0)
    assert (sc.sim['noise_position_m'], sc.sim['noise_heading_rad']) == (0.02, 0.00698)
    assert sc.sim['steer_lag_s'] == 0.1
    config = sc.controller_config()
    # the controller is told the odometry's noise
    assert config.estimator.position_noise_m == sc.sim['noise_position_m']
    assert config.estimator.heading_noise_rad == sc.sim['noise_heading_rad']
    slip = sc.sim_config().slip
    assert slip.active(50.0) and not slip.active(5.0)
