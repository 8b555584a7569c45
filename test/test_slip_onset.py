"""Slip onsets: the slip observer takes the pose estimator's faster lateral slip (issue 25).

The robust observer (bandwidth 4 rad/s) on the estimator's pose lags a slip step by ~0.5 s,
and the crab feed-forward needs the lateral slip at once. While the estimator's innovation
test sees a slip change (``PoseEstimator.detecting_slip_change``), ``robust_adp`` hands its
lateral slip estimate to the observer (``robust.onset_from_estimator``); the forward slip stays
the observer's (the estimator's absorbs the drive's own errors).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from adp_tracker.controllers.config import RobustSettings
from adp_tracker.controllers.slip_observer import SlipObserver
from adp_tracker.controllers.state_estimator import EstimatorSettings, PoseEstimator
from adp_tracker.runs.batch import evaluate
from adp_tracker.runs.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
DT = 0.02


@pytest.mark.parametrize('frame', ['body', 'world'])
def test_the_observer_adopts_a_velocity_slip_in_either_frame(frame: str) -> None:
    obs = SlipObserver(RobustSettings(), 1.0, wheelbase_m=0.8, frame=frame)
    heading = 0.7
    for k in range(3):
        obs.update(0.01 * k, 0.0, heading, 0.0, DT)
    obs.adopt_velocity_slip(0.05, -0.2)
    assert (obs.slip_forward_m_s, obs.slip_left_m_s) == pytest.approx((0.05, -0.2))
    obs.adopt_velocity_slip(math.nan, 0.3)          # not finite: ignored
    obs.adopt_velocity_slip(0.0, -5.0)              # bounded by slip_max_m_s
    assert obs.slip_left_m_s == pytest.approx(-RobustSettings().slip_max_m_s)


def test_the_estimator_detects_a_lateral_slip_step_and_not_the_noise() -> None:
    rng = np.random.default_rng(1)
    est = PoseEstimator(EstimatorSettings(), wheelbase_m=0.8)
    x = y = 0.0
    detected = []
    for k in range(1500):
        slip = -0.2 if k >= 1000 else 0.0
        est.update(np.array([x + rng.normal(0, 0.01), y + rng.normal(0, 0.01), 0.0, 0.0]), DT)
        est.command_applied(0.5, 0.0)
        detected.append(est.detecting_slip_change)
        x, y = x + 0.5 * DT, y + slip * DT
    before, after = np.array(detected[200:1000]), np.array(detected[1000:1050])
    assert before.mean() < 0.05          # the noise alone: a few percent of the steps
    assert after.any() and int(np.argmax(after)) * DT < 0.5   # the step within 0.5 s


def _slip_window(onset_from_estimator: bool) -> dict:
    scenario = load_scenario([ROOT / 'config' / 'vineyard.yaml'], {
        'duration_s': 40.0, 'controller.robust.onset_from_estimator': onset_from_estimator})
    return evaluate(scenario).metrics['windows']['during_slip']


def test_the_slip_onset_in_the_first_u_turn_is_met_sooner() -> None:
    """vineyard.yaml, seed 0, the onset at 20 s inside the first U-turn: a lower peak."""
    on, off = _slip_window(True), _slip_window(False)
    peak_on = on['errors']['cross_track']['max_abs']
    peak_off = off['errors']['cross_track']['max_abs']
    assert peak_on < peak_off - 0.005, (peak_on, peak_off)
    assert on['errors']['cross_track']['rmse'] < 0.9 * off['errors']['cross_track']['rmse']
    # the commands are no busier for it
    assert on['smoothness']['dv_step_p50_m_s'] <= 1.05 * off['smoothness']['dv_step_p50_m_s']
