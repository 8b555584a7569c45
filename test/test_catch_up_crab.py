"""Catching up under slip, robust_adp crabs for the speed it drives (no rclpy).

The control loop caps the speed of a robot more than 2 m behind its schedule at 1.2 × the
path's speed (0.6 m/s on vineyard.yaml), so it never races it. robust_adp set its crab for
the catching-up speed it asked for (up to the 1 m/s limit), 11.5° under 0.2 m/s of lateral
slip instead of the 19.5° that 0.6 m/s needs, and drove the whole catch-up 10–13 cm beside
the path (bench/envelope.py's starts under slip joined after up to 87 s).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from adp_tracker.runs.batch import control_loop, reference_path
from adp_tracker.runs.scenario import load_scenario
from sim_node.model import Simulator

ROOT = Path(__file__).resolve().parents[1]


def _catch_up(y0_m: float, slip_m_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run vineyard.yaml's first 80 s from ``y0_m`` behind the first row's start.

    On the row's line, under lateral slip from t = 0, no odometry noise. Returns (t [s],
    |cross-track| [m], lag behind the schedule [m]), ground truth.
    """
    scenario = load_scenario([ROOT / 'config' / 'vineyard.yaml'], {
        'duration_s': 80.0, 'sim.initial_x_m': 0.0, 'sim.initial_y_m': -y0_m,
        'sim.initial_heading_rad': float(np.pi / 2), 'sim.slip_amplitude': slip_m_s,
        'sim.slip_start_s': 0.0, 'sim.noise_position_m': 0.0, 'sim.noise_heading_rad': 0.0})
    sim = Simulator(scenario.sim_config())
    loop = control_loop(scenario)
    path = reference_path(scenario)
    assert not loop.set_path(path)
    rows = []
    for _ in range(scenario.n_steps):
        t = sim.t_s
        step = loop.step_measured(t, sim.measure())
        assert step is not None
        x, y, _, _ = sim.state_list()
        proj = path.project(x, y, None, None)
        rows.append((t, abs(proj.cross_track_m), path.sample(t).s_m - proj.s_m))
        sim.advance(step.speed_m_s, step.steer_rate_rad_s, scenario.period_s)
    t, off, lag = (np.array(c) for c in zip(*rows, strict=True))
    return t, off, lag


def test_a_capped_catch_up_under_slip_stays_on_the_path():
    t, off, lag = _catch_up(8.0, 0.2)
    catching_up = (t > 8.0) & (lag > 1.0)
    assert catching_up.sum() > 500, 'the case must catch up for 10 s at least'
    # before: 9–11 cm all along the catch-up
    assert off[catching_up].max() < 0.05
    assert lag[-1] < 0.3            # and it does catch up


def test_without_slip_the_catch_up_is_as_before():
    t, off, lag = _catch_up(8.0, 0.0)
    assert off[t > 8.0].max() < 0.03
    assert lag[-1] < 0.3
