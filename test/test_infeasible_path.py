"""Paths beyond the steering limit: where they first are, and the rounded path (no rclpy)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from adp_tracker.controllers import ControllerConfig, make_controller
from adp_tracker.path import VineyardConfig, path_from_arrays, vineyard_path
from adp_tracker.path.feasibility import infeasible_warning
from adp_tracker.path.feasible import feasible_path, first_infeasible_s, infeasible_runs
from sim_node.model import SimConfig, Simulator

STEER_MAX = 0.6
STEER_RATE_MAX = 1.0
WHEELBASE = 0.8
R_MIN_M = WHEELBASE / math.tan(STEER_MAX)
DT = 0.02


def _polyline(turn_rad: float, leg_m: float = 10.0, spacing_m: float = 0.05):
    """A dense polyline: ``leg_m`` along +y, then ``leg_m`` turned by ``turn_rad`` (left +)."""
    n = int(round(leg_m / spacing_m))
    a = np.arange(n + 1) * spacing_m
    heading = math.pi / 2 + turn_rad
    x = np.concatenate((np.zeros(n + 1), a[1:] * math.cos(heading)))
    y = np.concatenate((a, leg_m + a[1:] * math.sin(heading)))
    return path_from_arrays({'x_m': x, 'y_m': y}, wheelbase_m=WHEELBASE, speed_m_s=0.5)


def _deviation(rounded, original, n: int = 4000) -> float:
    """Largest distance [m] of the rounded path's points from the original path."""
    out = 0.0
    for s in np.linspace(0.0, rounded.length_m, n):
        x, y, _, _ = rounded.point_s(float(s))
        out = max(out, abs(original.project(x, y).cross_track_m))
    return out


def test_first_infeasible_arc_length_of_a_polyline_corner():
    path = _polyline(-math.pi / 2)
    s_bad = first_infeasible_s(path, STEER_MAX)
    assert s_bad is not None and 9.7 < s_bad <= 10.0   # the corner is at s = 10 m
    warning = infeasible_warning(path, STEER_MAX)
    assert warning is not None and f's = {s_bad:.2f} m' in warning
    assert 'steer_max_rad 0.600' in warning


def test_feasible_paths_give_no_warning_and_are_kept_as_they_are():
    path = vineyard_path(VineyardConfig())          # 2.5 m turns: tan(δ) = 0.32 < tan(0.6)
    assert first_infeasible_s(path, STEER_MAX) is None
    assert infeasible_warning(path, STEER_MAX) is None
    assert feasible_path(path, STEER_MAX, STEER_RATE_MAX) is path
    assert first_infeasible_s(_polyline(-math.pi / 2), math.inf) is None   # unlimited
    with pytest.raises(ValueError, match='steer_max_rad'):
        infeasible_runs(path, 0.0)


def test_a_tight_u_turn_is_reported_from_its_start():
    path = vineyard_path(VineyardConfig(n_rows=2, turn_diameter_m=2.0, row_spacing_m=2.0))
    runs = infeasible_runs(path, STEER_MAX)
    assert len(runs) == 1 and runs[0][0] == pytest.approx(10.0)
    assert runs[0][1] == pytest.approx(10.0 + math.pi)
    assert feasible_path(path, STEER_MAX, STEER_RATE_MAX) is path   # a U-turn: not rounded


@pytest.mark.parametrize('turn_deg', [-90.0, 60.0, -120.0])
def test_rounded_corners_are_within_the_limit_and_near_the_path(turn_deg):
    path = _polyline(math.radians(turn_deg))
    margin = 0.9
    rounded = feasible_path(path, STEER_MAX, STEER_RATE_MAX, margin)
    assert rounded is not path and 'rounded' in rounded.warnings[-1]
    k_max = max(abs(k) for _, _, k in rounded.curvature_pieces())
    assert k_max <= math.tan(margin * STEER_MAX) / WHEELBASE * 1.001
    assert first_infeasible_s(rounded, STEER_MAX) is None
    # with instant steering changes the best curve keeps 0.150·R of a right angle; the ramps
    # of the steering-rate limit add a few cm, R is 1/0.9 larger (measured: 0.195 m at 90°)
    radius = WHEELBASE / math.tan(margin * STEER_MAX)
    turn = math.radians(abs(turn_deg))
    assert _deviation(rounded, path) <= radius * math.tan(turn / 4.0) ** 2 + 0.05
    # the schedule keeps its times: start, end, and the arrival at the far end of each leg
    assert rounded.t_start_s == path.t_start_s and rounded.t_end_s == path.t_end_s
    for t in (0.0, 5.0, 30.0, path.t_end_s):
        assert rounded.sample(t).s_m == pytest.approx(
            path.sample(t).s_m * rounded.length_m / path.length_m, abs=0.3)
    s_t = [rounded.sample(t).s_m for t in np.arange(0.0, path.t_end_s, 0.1)]
    assert np.all(np.diff(s_t) > 0.0)


def test_the_controller_drives_a_tight_u_turn_without_stalling():
    # 1 m radius < R_min: kept as is, the robot turns at what it has and rejoins
    path = vineyard_path(VineyardConfig(n_rows=2, turn_diameter_m=2.0, row_spacing_m=2.0))
    config = ControllerConfig()
    sim = Simulator(SimConfig(limits=config.model.limits,
                              initial_state=(0.0, 0.0, math.pi / 2, 0.0)))
    ctrl = make_controller(config)
    ctrl.set_path(path)
    ex, ey, _, _ = path.point_s(path.length_m)
    closest = math.inf
    for k in range(int(round((path.t_end_s + 20.0) / DT))):
        out = ctrl.step(k * DT, sim.state, DT)
        sim.advance(out.speed_m_s, out.steer_rate_rad_s, DT)
        closest = min(closest, math.hypot(sim.state[0] - ex, sim.state[1] - ey))
    assert closest < 0.25
    assert R_MIN_M > 1.0
