"""The slip observer's bandwidth follows the odometry's declared noise (issue 24).

config/paper.yaml's slip D turns in the body frame twice as fast as the robot and in the
world frame as fast: no frame holds it, and at the fixed 4 rad/s the observer lags it so far
that robust_adp and frozen_adp were lost at 4 and 8 of issue 24's 10 control rates. With a
perfect odometry nothing asks for a slow observer: the bandwidth is raised to what the
declared noise allows (the estimator's Kalman bandwidth), at most
``robust.slip_observer_bandwidth_max_rad_s`` and 1/(2T). The default noise keeps 4 rad/s.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from adp_tracker.controllers.config import ControllerConfig, RobustSettings
from adp_tracker.controllers.slip_observer import SlipObserver
from adp_tracker.controllers.state_estimator import EstimatorSettings, kalman_gains
from adp_tracker.runs.batch import evaluate
from adp_tracker.runs.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
PERFECT = EstimatorSettings(position_noise_m=0.0, heading_noise_rad=0.0)


def _observer(odometry: EstimatorSettings | None, **robust: float) -> SlipObserver:
    return SlipObserver(RobustSettings(**robust), 1.0, wheelbase_m=0.8, odometry=odometry)


def test_the_default_noise_keeps_the_set_bandwidth() -> None:
    obs = _observer(EstimatorSettings())
    assert obs.bandwidth_for(0.02) == 4.0          # Kalman: 3.8 rad/s, below the floor
    assert _observer(None).bandwidth_for(0.02) == 4.0


def test_a_perfect_odometry_runs_at_the_top_within_the_step() -> None:
    obs = _observer(PERFECT)
    assert obs.bandwidth_for(0.02) == 16.0
    assert obs.bandwidth_for(0.001) == 16.0
    assert obs.bandwidth_for(0.05) == pytest.approx(10.0)   # 1/(2T): the position gain is 1
    assert _observer(PERFECT, slip_observer_bandwidth_max_rad_s=2.0).bandwidth_for(0.02) == 4.0


def test_a_small_noise_gives_the_estimators_kalman_bandwidth() -> None:
    odometry = EstimatorSettings(position_noise_m=0.001, heading_noise_rad=0.002)
    k2_pos = kalman_gains(0.001, 0.02, 0.0, odometry.slip_change_m_s_per_sqrt_s)[1]
    k2_yaw = kalman_gains(0.002, 0.02, 0.0, odometry.yaw_slip_change_rad_s_per_sqrt_s)[1]
    expected = math.sqrt(min(k2_pos, k2_yaw))
    assert 4.0 < expected < 16.0 and k2_yaw < k2_pos   # the heading channel sets it
    assert _observer(odometry).bandwidth_for(0.02) == pytest.approx(expected)


def test_the_observer_applies_the_bandwidth_of_its_step() -> None:
    obs = _observer(PERFECT)
    for k in range(3):
        obs.update(0.01 * k, 0.0, 0.0, 0.0, 0.05)
    assert obs.bandwidth_rad_s == pytest.approx(10.0)
    obs.update(0.03, 0.0, 0.0, 0.0, 0.02)
    assert obs.bandwidth_rad_s == 16.0


def test_controllers_pass_the_declared_noise() -> None:
    from adp_tracker.controllers import make_controller
    config = ControllerConfig(estimator=PERFECT)
    for name in ('robust_adp', 'frozen_adp', 'mpc'):
        ctl = make_controller(ControllerConfig(controller=name, estimator=PERFECT))
        assert ctl.observer.bandwidth_for(0.02) == 16.0, name
    assert config.robust.slip_observer_bandwidth_max_rad_s == 16.0


def test_the_range_is_declared_and_enforced() -> None:
    with pytest.raises(ValueError, match='slip_observer_bandwidth_max_rad_s'):
        RobustSettings(slip_observer_bandwidth_max_rad_s=-1.0)


@pytest.mark.parametrize(('controller', 'rate_hz'), [('robust_adp', 50.0),
                                                     ('robust_adp', 200.0),
                                                     ('frozen_adp', 100.0)])
def test_the_papers_scenario_is_kept_at_rates_it_was_lost(controller: str,
                                                         rate_hz: float) -> None:
    # lost on the tree before (docs/benchmarks.md, paper_rates): the first U-turn under the
    # slip spun the robot round
    scenario = load_scenario([ROOT / 'config' / 'paper.yaml'], {
        'controller.controller': controller, 'control_rate_hz': rate_hz})
    result = evaluate(scenario)
    assert not result.lost
    assert result.row()['cross_track_rmse_m'] < 0.15
