"""The joining manoeuvre under a lateral slip plans the path over ground (no rclpy).

Found by bench/random_scenarios.py (seed 219: 0.41 m/s of lateral slip at the 0.5 m/s joining
speed, a 39° crab): the Dubins plan started along the robot's heading, not along its course,
and with the turning radius of a robot without slip, which the crab makes 1/cos χ wider. The
pursuit then held full lock off the plan, planned again and again, and never joined.
"""

from __future__ import annotations

import math

import pytest

from adp_tracker.controllers import ControllerConfig, make_controller
from adp_tracker.core.vehicle import ActuatorLimits, VehicleConfig
from adp_tracker.path import VineyardConfig, vineyard_path
from sim_node.model import SimConfig, Simulator, SlipConfig

DT = 0.02
LIMITS = ActuatorLimits(steer_max_rad=0.5, steer_rate_max_rad_s=1.0, speed_min_m_s=0.0,
                        speed_max_m_s=1.0)


def _join(controller: str, side: float, t_end_s: float = 30.0):
    """Join a 30 m row along +y against 0.45 m/s of lateral slip.

    The robot starts 1.5 m to one side, turned 0.5 rad away from the row, the slip pushing it
    away from the start on. Returns (time of the first hand-back to the tracking law or None,
    plans made, distance to the row at the end [m]).
    """
    vehicle = VehicleConfig(wheelbase_m=0.8, limits=LIMITS)
    path = vineyard_path(VineyardConfig(n_rows=1, row_length_m=30.0))
    sim = Simulator(SimConfig(
        wheelbase_m=0.8, limits=LIMITS,
        slip=SlipConfig(model='lateral', amplitude=0.45 * side, start_s=0.0),
        initial_state=(-1.5 * side, 0.0, math.pi / 2 + 0.5 * side, 0.0)))
    ctrl = make_controller(ControllerConfig(controller=controller, model=vehicle))
    ctrl.set_path(path)
    joined_s = None
    was_approaching = False
    for k in range(int(round(t_end_s / DT))):
        out = ctrl.step(k * DT, sim.state, DT)
        approaching = out.status == 'approaching'
        if was_approaching and not approaching and joined_s is None:
            joined_s = k * DT
        was_approaching = was_approaching or approaching
        sim.advance(out.speed_m_s, out.steer_rate_rad_s, DT)
    assert was_approaching, 'the case must start with a joining manoeuvre'
    return joined_s, ctrl.approach.n_plans, abs(float(sim.state[0]))


@pytest.mark.parametrize('side', [1.0, -1.0])
def test_robust_adp_joins_against_a_strong_slip_with_one_replan(side):
    # before: never handed back in 30 s (24 plans), the robot 8.8 m off the row at the end
    joined_s, n_plans, off_m = _join('robust_adp', side)
    assert joined_s is not None and joined_s < 10.0
    assert n_plans <= 3
    assert off_m < 0.1


@pytest.mark.parametrize('controller', ['lqr_i', 'pure_pursuit'])
def test_every_controller_joins_against_the_slip(controller):
    # the manoeuvre is the same for every controller; the plain peers cannot hold the slip
    # on the row afterwards (no observer), but each gets there (before: none did)
    joined_s, _, _ = _join(controller, 1.0)
    assert joined_s is not None and joined_s < 10.0
