"""The end of a path under slip: the robot closes its lag on a schedule that has stopped.

A schedule at the drive's top speed leaves the robot behind it for the whole path; at the
end the reference stands while the robot still drives the last half metre. robust_adp's
crab feed-forward was set only while the schedule moved, so those metres had no crab and the
slip pushed the robot across the path at the slip's speed (ROS-free, batch runs).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from adp_tracker.analysis.metrics import run_errors
from adp_tracker.controllers import ControllerConfig, make_controller
from adp_tracker.path import VineyardConfig, vineyard_path
from adp_tracker.runs.batch import evaluate
from adp_tracker.runs.scenario import load_scenario

CONFIG = Path(__file__).resolve().parents[1] / 'config'


def _end_offset_m(tmp_path: Path, controller: str, slip_m_s: float) -> tuple[float, float]:
    """(|cross-track| when the run ends, the largest over the last 4 s) [m], robust_adp."""
    csv = tmp_path / 'row.csv'
    csv.write_text('x_m,y_m\n' + ''.join(f'{x:.2f},0.0\n' for x in np.arange(0.0, 12.01, 0.25)))
    scenario = load_scenario([CONFIG / 'vineyard.yaml'], {
        'path.waypoints_file': str(csv), 'path.speed_m_s': 1.0, 'duration_s': 20.0,
        'controller.controller': controller,
        'sim.initial_x_m': 0.0, 'sim.initial_y_m': 0.0, 'sim.initial_heading_rad': 0.0,
        'sim.slip_amplitude': slip_m_s, 'sim.slip_start_s': 3.0, 'sim.slip_stop_s': 20.0,
        'analysis.windows.tracking': [0.0, 20.0]})
    result = evaluate(scenario, stop_when_lost=False)
    assert not result.lost
    run = result.run
    cross = np.abs(run_errors(run)['cross_track'])
    late = run.t_s >= run.t_s[-1] - 4.0
    return float(cross[-1]), float(cross[late].max())


@pytest.mark.parametrize('slip_m_s', [0.2, -0.2])
def test_the_crab_holds_while_the_robot_closes_its_lag_at_the_end(tmp_path, slip_m_s):
    # 1 m/s = the drive's speed_max: the robot is ~0.5 m behind the schedule all along; at the
    # end it drove the last 0.5 m uncrabbed and stopped 18-20 cm off the row
    final, worst = _end_offset_m(tmp_path, 'robust_adp', slip_m_s)
    assert final < 0.03
    assert worst < 0.04
    assert math.isfinite(final)


def test_frozen_adp_has_the_same_feed_forward(tmp_path):
    final, _ = _end_offset_m(tmp_path, 'frozen_adp', 0.2)
    assert final < 0.03


def test_no_crab_once_arrived_at_a_standing_schedule():
    # within the finish tolerance of where the schedule stands the robot has arrived: a crab
    # there would swing with the sign of the slip estimate's noise (±75° at a 1 cm/s estimate)
    ctrl = make_controller(ControllerConfig(controller='robust_adp'))
    path = vineyard_path(VineyardConfig())
    ctrl.set_path(path)
    ref = path.sample(path.t_end_s + 1.0)
    assert ref.speed_m_s == 0.0
    noise_m_s = 0.01
    *_, psi_arrived, _ = ctrl._feed_forward(ref, 0.0, 0.0, noise_m_s, -0.05)
    assert psi_arrived == 0.0
    *_, psi_closing, _ = ctrl._feed_forward(ref, 0.0, 0.0, noise_m_s, -0.5)
    assert psi_closing == pytest.approx(-math.atan2(noise_m_s, math.sqrt(0.25 - 1e-4)))
