"""robust_adp behind a moving schedule keeps moving, so it can turn (no rclpy).

A car-like robot that stands cannot turn its heading. The quadratic critic is local in the
error: for a robot 0.8 m beside the row and heading 0.4 rad away from it, driving forward
raises the cross-track error first, so the policy asked for a negative speed, clipped to 0.
The robot stood with its steering at full lock until the stall watch handed it to the joining
manoeuvre after 2 s (joined after 8.4 s; lqr_i, which keeps moving, after 4 s). Behind a moving
schedule the speed is now at least 0.4 of the schedule's: it drives and turns at once, on the
row after 3.5 s.
"""

from __future__ import annotations

import math

import pytest

from adp_tracker.controllers import ControllerConfig, make_controller
from adp_tracker.path import VineyardConfig, vineyard_path
from sim_node.model import SimConfig, Simulator

DT = 0.02


def _start(controller: str, side: float, t_end_s: float = 8.0):
    """Vineyard rows (first along +y from the origin, 0.5 m/s); the robot 0.8 m to one side.

    Returns (time of the first speed command above 5 cm/s [s], statuses seen, time the robot
    is first within 5 cm of the row [s] or None).
    """
    path = vineyard_path(VineyardConfig())
    config = ControllerConfig(controller=controller)
    sim = Simulator(SimConfig(limits=config.model.limits,
                              initial_state=(-0.8 * side, 0.0, math.pi / 2 + 0.4 * side, 0.0)))
    ctrl = make_controller(config)
    ctrl.set_path(path)
    first_move_s = joined_s = None
    statuses = set()
    for k in range(int(round(t_end_s / DT))):
        t = k * DT
        out = ctrl.step(t, sim.state, DT)
        statuses.add(out.status)
        if first_move_s is None and out.speed_m_s > 0.05:
            first_move_s = t
        if joined_s is None and abs(float(sim.state[0])) < 0.05:
            joined_s = t
        sim.advance(out.speed_m_s, out.steer_rate_rad_s, DT)
    return first_move_s, statuses, joined_s


@pytest.mark.parametrize('controller', ['robust_adp', 'frozen_adp'])
@pytest.mark.parametrize('side', [1.0, -1.0])
def test_a_robot_heading_away_from_the_row_drives_and_turns_at_once(controller, side):
    # before: no speed for 2.14 s, then the joining manoeuvre, on the row after 8.4 s
    first_move_s, statuses, joined_s = _start(controller, side)
    assert first_move_s is not None and first_move_s < 0.2
    assert 'approaching' not in statuses
    assert joined_s is not None and joined_s < 6.0
