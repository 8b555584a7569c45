"""Corners rounded for the slip (controllers/corner_rounding.py; no rclpy)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from adp_tracker.analysis.metrics import run_errors
from adp_tracker.controllers.approach import ApproachSettings
from adp_tracker.controllers.corner_rounding import MARGIN_STEP, CornerRounding, slip_margin
from adp_tracker.core.vehicle import ActuatorLimits
from adp_tracker.path import VineyardConfig, path_from_arrays, vineyard_path
from adp_tracker.runs.batch import evaluate
from adp_tracker.runs.scenario import load_scenario

CONFIG = Path(__file__).resolve().parents[1] / 'config'
LIMITS = ActuatorLimits(steer_max_rad=0.6, steer_rate_max_rad_s=1.0)


def _corner_xy() -> np.ndarray:
    """8 m up +y from the origin, a right-angle corner, 4 m along +x (5 cm poses)."""
    up = np.arange(0.0, 8.0, 0.05)
    right = np.arange(0.05, 4.0 + 1e-9, 0.05)
    return np.vstack([np.column_stack((np.zeros_like(up), up)),
                      np.column_stack((right, np.full_like(right, 8.0)))])


def _corner_path():
    xy = _corner_xy()
    return path_from_arrays({'x_m': xy[:, 0], 'y_m': xy[:, 1]}, speed_m_s=0.5)


def test_the_margin_takes_the_crab_factor_and_is_the_configured_one_without_slip():
    assert slip_margin(0.9, 0.6, 0.5, 0.0) == 0.9
    assert slip_margin(0.9, 0.6, 0.0, 0.2) == 0.9           # standing: no opinion
    m = slip_margin(0.9, 0.6, 0.5, -0.2)
    vx = math.sqrt(0.5 ** 2 - 0.2 ** 2)
    # the rounded curves under the crab need the steering of the no-slip margin
    assert math.tan(m * 0.6) * 0.5 / vx == pytest.approx(math.tan(0.9 * 0.6))
    assert slip_margin(0.9, 0.6, 0.5, 0.2) == m              # either side
    assert slip_margin(0.9, 0.6, 0.5, 5.0) >= 0.45           # never below half


def test_a_path_without_corners_is_tracked_as_given_whatever_the_slip():
    rounding = CornerRounding(ApproachSettings(), LIMITS)
    path = vineyard_path(VineyardConfig(n_rows=2))
    assert rounding.set_path(path) is path
    assert not rounding.has_corners and not rounding.follows_slip
    proj = path.project(0.0, 1.0, math.pi / 2)
    assert rounding.follow_slip(proj, 0.0, 1.0, math.pi / 2, 0.5, 0.3) is None


def test_the_rounding_follows_the_slip_only_a_step_away_and_where_the_roundings_meet():
    rounding = CornerRounding(ApproachSettings(), LIMITS)
    given = _corner_path()
    tracked = rounding.set_path(given)
    assert rounding.has_corners and tracked is not given and rounding.margin == 0.9
    on_leg = tracked.project(0.0, 2.0, math.pi / 2)
    # an estimate's noise asks for less than a step: nothing changes
    assert rounding.follow_slip(on_leg, 0.0, 2.0, math.pi / 2, 0.5, 0.02) is None
    # in the corner the two roundings differ: wait
    in_corner = tracked.project(0.5, 7.6, 1.0)
    assert rounding.follow_slip(in_corner, 0.5, 7.6, 1.0, 0.5, -0.2) is None
    assert rounding.margin == 0.9
    switched = rounding.follow_slip(on_leg, 0.0, 2.0, math.pi / 2, 0.5, -0.2)
    assert switched is not None
    new_path, new_proj = switched
    assert rounding.margin == pytest.approx(0.84) and rounding.n_switches == 1
    assert (0.9 - rounding.margin) / MARGIN_STEP == pytest.approx(3.0)
    assert math.hypot(new_proj.x_m - on_leg.x_m, new_proj.y_m - on_leg.y_m) < 1e-3
    # the wider rounding leaves the leg earlier: it starts turning before the old one
    s_turn_old = next(s for s in np.arange(0.0, 8.0, 0.01)
                      if abs(tracked.point_s(s)[0]) > 1e-3)
    s_turn_new = next(s for s in np.arange(0.0, 8.0, 0.01)
                      if abs(new_path.point_s(s)[0]) > 1e-3)
    assert s_turn_new < s_turn_old
    # the same slip again: no switch; no slip: back to the configured margin
    assert rounding.follow_slip(new_proj, 0.0, 2.0, math.pi / 2, 0.5, -0.2) is None
    assert rounding.follow_slip(new_proj, 0.0, 2.0, math.pi / 2, 0.5, 0.0) is not None
    assert rounding.margin == 0.9


def _corner_run(tmp_path: Path, **overrides) -> float:
    """Largest distance [m] of robust_adp's ground truth from the corner under 0.2 m/s slip."""
    xy = _corner_xy()
    csv = tmp_path / 'corner.csv'
    csv.write_text('x_m,y_m\n' + ''.join(f'{x:.4f},{y:.4f}\n' for x, y in xy))
    scenario = load_scenario([CONFIG / 'vineyard.yaml'], {
        'path.waypoints_file': str(csv), 'duration_s': 28.0, 'sim.initial_x_m': 0.0,
        'sim.initial_y_m': 0.0, 'sim.initial_heading_rad': math.pi / 2,
        'sim.slip_start_s': 4.0, 'sim.slip_stop_s': 28.0,
        'analysis.windows.tracking': [0.0, 28.0], **overrides})
    result = evaluate(scenario, stop_when_lost=False)
    assert not result.lost
    return float(np.max(np.abs(run_errors(result.run)['cross_track'])))


def test_a_corner_with_the_slip_toward_its_inside_keeps_the_feedback_its_steering(tmp_path):
    # vineyard.yaml's slip (0.2 m/s to the right) toward the inside of a right-angle right
    # corner at 0.5 m/s: rounded for no slip the curve took all the steering and the robot
    # left it on the exit (29.7 cm from the corner's legs); rounded for the crab, 22.2 cm
    assert _corner_run(tmp_path) < 0.25
    assert _corner_run(tmp_path, **{'controller.approach.corners_for_slip': False}) > 0.27
