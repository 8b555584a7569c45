"""The operating envelope: never stuck, any start, any corner, any slip (issue 11), no rclpy.

Every case here stood still for good (or tracked far worse) before the approach/recovery
manoeuvre, the rounded corners and the sideslip observer: each asserts what the issue asks
for, measured with the pre-existing public APIs (batch runner, projection) only.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from adp_tracker.analysis.metrics import run_errors
from adp_tracker.controllers import ControllerConfig, make_controller
from adp_tracker.core.rundata import RunData
from adp_tracker.path import ReferencePath, VineyardConfig, path_from_arrays, vineyard_path
from adp_tracker.runs.batch import run_scenario
from adp_tracker.runs.scenario import default_scenario_file, load_scenario
from sim_node.model import SimConfig, Simulator

DT = 0.02
NO_SLIP = {'sim.slip_amplitude': 0.0}
#: the default robot's smallest turning radius L / tan(δmax) [m]
R_MIN_M = 0.8 / math.tan(0.6)


def _scenario(overrides):
    return load_scenario([default_scenario_file()], overrides)


def _end_reached(run: RunData, tolerance_m: float = 0.25) -> bool:
    """Whether the robot (ground truth) came within ``tolerance_m`` of the path end."""
    path = run.path
    ex, ey, _, _ = path.point_s(path.length_m)
    return bool(np.min(np.hypot(run.q[:, 0] - ex, run.q[:, 1] - ey)) < tolerance_m)


def _longest_standstill_s(run: RunData, moved_m: float = 0.05) -> float:
    """Longest stretch [s] before reaching the end in which the robot moved < ``moved_m``."""
    path = run.path
    ex, ey, _, _ = path.point_s(path.length_m)
    at_end = np.hypot(run.q[:, 0] - ex, run.q[:, 1] - ey) < 0.25
    n = int(np.argmax(at_end)) if np.any(at_end) else run.t_s.size
    longest, start = 0.0, 0
    for k in range(1, n):
        if math.hypot(*(run.q[k, :2] - run.q[start, :2])) >= moved_m:
            start = k
        longest = max(longest, run.t_s[k] - run.t_s[start])
    return longest


def _closed_loop(path: ReferencePath, q0, t_end_s: float, config=None, slip=None,
                 on_step=None):
    """Simulate ``config`` (default robust_adp) on ``path``; the run with ground truth.

    ``on_step(k, t, ctrl, meas)`` may change the measurement (returns it) or the path.
    """
    config = config or ControllerConfig()
    kwargs = {} if slip is None else {'slip': slip}
    sim = Simulator(SimConfig(limits=config.model.limits, initial_state=tuple(q0), **kwargs))
    ctrl = make_controller(config)
    ctrl.set_path(path)
    n = int(round(t_end_s / DT))
    t_s, q, meas_q, status = np.empty(n), np.empty((n, 4)), np.empty((n, 4)), []
    for k in range(n):
        t = k * DT
        meas = sim.state
        if on_step is not None:
            meas = on_step(k, t, ctrl, meas)
        out = ctrl.step(t, meas, DT)
        t_s[k], q[k], meas_q[k] = t, sim.state, meas
        status.append(out.status)
        sim.advance(out.speed_m_s, out.steer_rate_rad_s, DT)
    return t_s, q, meas_q, status


def _corner_path(leg_m: float = 10.0, spacing_m: float = 0.05) -> ReferencePath:
    """A dense polyline: 10 m along +y, then a right angle and 10 m along +x."""
    n = int(round(leg_m / spacing_m))
    a = np.arange(n + 1) * spacing_m
    x = np.concatenate((np.zeros(n + 1), a[1:]))
    y = np.concatenate((a, np.full(n, leg_m)))
    return path_from_arrays({'x_m': x, 'y_m': y}, wheelbase_m=0.8, speed_m_s=0.5)


# --------------------------------------------------------------- starts far from the path
@pytest.mark.parametrize('overrides', [
    # 90° off the path's heading at its start: cmd_vel all zeros for good, status saturated
    {'sim.initial_x_m': 0.0, 'sim.initial_y_m': 0.0, 'sim.initial_heading_rad': 0.0},
    # 2 m off, facing 60° back from the path: never moved in 140 s
    {'sim.initial_x_m': -2.0, 'sim.initial_y_m': 0.0, 'sim.initial_heading_rad': 2.618},
    # the heading sweep 2 m off: lost for heading errors of +30° and more, 9 cm RMSE at -60°
    {'sim.initial_x_m': -2.0, 'sim.initial_y_m': 0.0,
     'sim.initial_heading_rad': math.pi / 2 + math.radians(30.0)},
    {'sim.initial_x_m': -2.0, 'sim.initial_y_m': 0.0,
     'sim.initial_heading_rad': math.pi / 2 - math.radians(60.0)},
], ids=['90deg_at_start', '2m_off_150deg', '2m_off_heading+30', '2m_off_heading-60'])
def test_any_start_joins_the_path_and_completes_it(overrides):
    sc = _scenario({**NO_SLIP, 'path.n_rows': 2, 'duration_s': 90.0, **overrides})
    run = run_scenario(sc)
    cross = np.abs(run_errors(run)['cross_track'])
    assert _end_reached(run)
    assert _longest_standstill_s(run) < 5.0
    joined = np.flatnonzero(cross < 0.05)
    assert joined.size and run.t_s[joined[0]] < 30.0
    late = run.t_s >= 40.0   # the second row, well after joining
    assert np.max(cross[late]) < 0.03   # measured: 0.5-0.7 cm over seeds 0-4


def test_the_baselines_join_from_a_perpendicular_start_too():
    for name in ('pure_pursuit', 'stanley', 'frozen_adp'):
        sc = _scenario({**NO_SLIP, 'path.n_rows': 1, 'duration_s': 45.0,
                        'sim.initial_x_m': 0.0, 'sim.initial_y_m': 0.0,
                        'sim.initial_heading_rad': 0.0, 'controller.controller': name})
        run = run_scenario(sc)
        assert _end_reached(run), name
        assert _longest_standstill_s(run) < 5.0, name


# ----------------------------------------------------------- odometry jump, path replaced
def test_after_an_odometry_jump_the_robot_rejoins_and_completes():
    path = vineyard_path(VineyardConfig(n_rows=1))   # 10 m along +y from (0, 0)
    turn, shift = 1.2, np.array([1.5, 0.0])           # odometry jumps 1.5 m aside, 69° turned

    def jump(k, t, ctrl, meas):
        if t < 6.0:
            return meas
        c, s = math.cos(turn), math.sin(turn)   # a rigid jump: the odometry frame moved
        x, y = meas[0], meas[1]
        return np.array((c * x - s * y + shift[0], s * x + c * y + shift[1],
                         meas[2] + turn, meas[3]))

    t, _, meas, status = _closed_loop(path, (0.0, 0.0, math.pi / 2, 0.0), 50.0, on_step=jump)
    end = path.point_s(path.length_m)
    # in the controller's (jumped) frame the robot drives back onto the path and to its end
    assert np.min(np.hypot(meas[:, 0] - end[0], meas[:, 1] - end[1])) < 0.25
    after = t > 6.0
    assert 'approaching' in set(np.array(status)[after])
    assert _longest_standstill_s(RunData(t_s=t[after], q=meas[after], path=path)) < 5.0


def test_a_path_replaced_by_one_far_away_is_joined_and_completed():
    first = vineyard_path(VineyardConfig(n_rows=1))
    second = vineyard_path(VineyardConfig(n_rows=1, start_x_m=8.8, t_start_s=5.0))

    def replace(k, t, ctrl, meas):
        if k == int(round(5.0 / DT)):
            ctrl.set_path(second)
        return meas

    t, q, _, _ = _closed_loop(first, (0.0, 0.0, math.pi / 2, 0.0), 60.0, on_step=replace)
    end = second.point_s(second.length_m)
    assert np.min(np.hypot(q[:, 0] - end[0], q[:, 1] - end[1])) < 0.25
    run = RunData(t_s=t[t >= 5.0], q=q[t >= 5.0], path=second)
    assert _longest_standstill_s(run) < 5.0


# ------------------------------------------------------------------ geometry, slip, turns
def test_a_corner_sharper_than_the_turning_circle_is_driven_round():
    path = _corner_path()
    t, q, _, _ = _closed_loop(path, (0.0, 0.0, math.pi / 2, 0.0), 55.0)
    run = RunData(t_s=t, q=q, path=path)
    cross = np.abs(run_errors(run)['cross_track'])
    assert _end_reached(run)
    assert _longest_standstill_s(run) < 5.0
    # the least largest deviation a curve of radius R_min can have round a right angle is
    # 0.150·R_min (three full-lock arcs, bench/envelope.py); the issue allows 10 cm more
    assert np.max(cross) <= 0.150 * R_MIN_M + 0.10


def test_sideslip_is_compensated_during_slip():
    sc = _scenario({'sim.slip_model': 'sideslip', 'sim.slip_amplitude': 0.2})
    run = run_scenario(sc)
    cross = run_errors(run)['cross_track']
    during = run.t_s >= 20.0
    # the vineyard (140 s): 1.27-1.40 cm over seeds 0-4, was 9.07 cm (a steady offset)
    assert math.sqrt(np.mean(cross[during] ** 2)) <= 0.02


def test_tight_turns_under_slip_are_tracked():
    sc = _scenario({'path.turn_diameter_m': 3.0})
    run = run_scenario(sc)
    cross = run_errors(run)['cross_track']
    during = run.t_s >= 20.0
    # the vineyard (140 s): 1.47-1.52 cm over seeds 0-4, was 6.8 cm (turn margin 0.85); with
    # the default drive's 1 m/s² (issue 23) 2.10 cm on seed 0: the turn under slip needs the
    # robot faster at the turn entry at once (docs/controller.md, "Commands a drive can
    # follow")
    assert math.sqrt(np.mean(cross[during] ** 2)) <= 0.0225


# ------------------------------------------------------------------------ a true fault
def test_a_robot_that_cannot_move_reports_blocked():
    path = vineyard_path(VineyardConfig(n_rows=1))
    ctrl = make_controller(ControllerConfig())
    ctrl.set_path(path)
    q = np.array([0.0, 0.0, math.pi / 2, 0.0])
    statuses = [ctrl.step(k * DT, q, DT).status for k in range(int(round(12.0 / DT)))]
    # commanded to drive, the (blocked) robot never moves: a fault, not 'saturated'
    assert statuses[-1] == 'blocked'
    assert 'blocked' not in statuses[:int(round(4.0 / DT))]
