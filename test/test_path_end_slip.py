"""The end of a path under slip: the robot closes its lag on a schedule that has stopped.

A schedule at the drive's top speed leaves the robot behind it for the whole path; at the
end the reference stands while the robot still drives the last metres. The feed-forward was
set only while the schedule moved: robust_adp drove those metres uncrabbed, the peers slowed
to k_v·lag with the cruise crab, and the slip pushed each across the path (ROS-free, batch
runs). Now a standing schedule not yet reached keeps the last moving step's feed-forward.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from adp_tracker.analysis.metrics import run_errors
from adp_tracker.controllers import ControllerConfig, make_controller
from adp_tracker.path import VineyardConfig, vineyard_path
from adp_tracker.runs.batch import evaluate
from adp_tracker.runs.scenario import load_scenario

CONFIG = Path(__file__).resolve().parents[1] / 'config'


def _end_offset_m(tmp_path: Path, controller: str, slip_m_s: float,
                  **overrides: object) -> tuple[float, float]:
    """(|cross-track| when the run ends, the largest over the last 4 s) [m]."""
    csv = tmp_path / 'row.csv'
    csv.write_text('x_m,y_m\n' + ''.join(f'{x:.2f},0.0\n' for x in np.arange(0.0, 12.01, 0.25)))
    scenario = load_scenario([CONFIG / 'vineyard.yaml'], {
        'path.waypoints_file': str(csv), 'path.speed_m_s': 1.0, 'duration_s': 20.0,
        'controller.controller': controller,
        'sim.initial_x_m': 0.0, 'sim.initial_y_m': 0.0, 'sim.initial_heading_rad': 0.0,
        'sim.slip_amplitude': slip_m_s, 'sim.slip_start_s': 3.0, 'sim.slip_stop_s': 20.0,
        'analysis.windows.tracking': [0.0, 20.0], **overrides})
    result = evaluate(scenario, stop_when_lost=False)
    assert not result.lost
    run = result.run
    cross = np.abs(run_errors(run)['cross_track'])
    late = run.t_s >= run.t_s[-1] - 4.0
    return float(cross[-1]), float(cross[late].max())


@pytest.mark.parametrize('slip_m_s', [0.2, -0.2])
def test_the_crab_holds_while_the_robot_closes_its_lag_at_the_end(tmp_path, slip_m_s):
    # 1 m/s = the drive's speed_max: the robot is ~0.3 m behind the schedule all along; at the
    # end it drove the last metres uncrabbed and stopped 15 cm off the row
    final, worst = _end_offset_m(tmp_path, 'robust_adp', slip_m_s)
    assert final < 0.03
    assert worst < 0.04


def test_frozen_adp_has_the_same_feed_forward(tmp_path):
    final, _ = _end_offset_m(tmp_path, 'frozen_adp', 0.2)
    assert final < 0.03


@pytest.mark.parametrize('controller, overrides', [
    ('lqr_i', {'controller.lqr_i.slip_compensation': 'observer'}),
    ('lqr_i', {}),
    ('pure_pursuit', {'controller.geometric.slip_compensation': 'observer'}),
    ('stanley', {'controller.geometric.slip_compensation': 'observer'}),
])
def test_the_peers_keep_their_feed_forward_too(tmp_path, controller, overrides):
    # they slowed to k_v·lag (0.5/s) at the standing schedule, the crab (or the integral's
    # heading offset) set for the cruise: 24-27 cm off the row at the end
    final, _ = _end_offset_m(tmp_path, controller, 0.2, **overrides)
    assert final < 0.03


def test_a_standing_schedule_keeps_the_last_moving_feed_forward_until_arrived():
    ctrl = make_controller(ControllerConfig(controller='robust_adp'))
    path = vineyard_path(VineyardConfig())
    ctrl.set_path(path)
    moving = path.sample(1.0)
    standing = path.sample(path.t_end_s + 1.0)
    assert moving.speed_m_s > 0.0 and standing.speed_m_s == 0.0
    # nothing moved yet on this path: no crab at a standing schedule
    assert ctrl._feed_forward(standing, 0.0, 0.0, 0.2, -0.5, 0.0)[3] == 0.0
    v_ff, _, delta_ff, psi_ff, _ = ctrl._feed_forward(moving, 0.0, 0.0, 0.2, 0.0, 0.0)
    assert psi_ff < -0.3
    held = ctrl._feed_forward(standing, 0.0, 0.0, 0.2, -0.5, 0.0)
    assert (held[0], held[2], held[3]) == (v_ff, delta_ff, psi_ff)
    # within the finish tolerance it has arrived: no speed, no crab
    arrived = ctrl._feed_forward(standing, 0.0, 0.0, 0.2, -0.05, 0.0)
    assert arrived[0] == 0.0 and arrived[3] == 0.0
    ctrl.set_path(path)          # another path: what moved on the last one is forgotten
    assert ctrl._feed_forward(standing, 0.0, 0.0, 0.2, -0.5, 0.0)[3] == 0.0
