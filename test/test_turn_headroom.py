"""The turn's steering headroom the slip feed-forward takes, by the distance to the path."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from adp_tracker.controllers import ControllerConfig, make_controller
from adp_tracker.controllers.config import RobustSettings
from adp_tracker.controllers.turn_margin import (
    HEADROOM_OFF_PATH_M,
    HEADROOM_SHARE,
    HEADROOM_SHARE_OFF_PATH,
    headroom_share,
    turn_speed_floor_m_s,
    turn_steer_rad,
)
from adp_tracker.path import VineyardConfig, vineyard_path
from adp_tracker.runs.batch import evaluate
from adp_tracker.runs.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def test_the_settings_defaults_are_the_module_s() -> None:
    robust = RobustSettings()
    assert robust.turn_headroom_share == HEADROOM_SHARE == 0.75
    assert robust.turn_headroom_share_off_path == HEADROOM_SHARE_OFF_PATH == 0.5
    assert robust.turn_headroom_off_path_m == HEADROOM_OFF_PATH_M == 0.2


@pytest.mark.parametrize('cross_m, share', [
    (0.0, 0.75), (0.05, 0.6875), (-0.1, 0.625), (0.2, 0.5), (-0.2, 0.5), (3.0, 0.5)])
def test_the_share_falls_linearly_to_the_off_path_share(cross_m: float, share: float) -> None:
    assert headroom_share(cross_m) == pytest.approx(share)


def test_the_off_path_share_is_never_above_the_on_path_share() -> None:
    assert headroom_share(0.0, 0.3, 0.5, 0.2) == 0.3
    assert headroom_share(0.5, 0.3, 0.5, 0.2) == 0.3
    assert headroom_share(0.5, 0.6, 0.6, 0.2) == 0.6      # equal shares: a fixed share


def test_the_share_stays_a_share_whatever_it_is_given() -> None:
    assert headroom_share(math.nan) == HEADROOM_SHARE_OFF_PATH       # no distance: the low one
    assert headroom_share(math.inf) == HEADROOM_SHARE_OFF_PATH
    assert headroom_share(0.1, 0.75, 0.5, 0.0) == 0.5                 # no distance scale
    assert headroom_share(1.0, 0.75, 0.5, -0.2) == 0.5                # nor a negative one
    assert headroom_share(0.0, 1.5, 0.5, 0.2) == 1.0
    assert headroom_share(0.5, 0.75, -0.5, 0.2) == 0.0


def test_the_controller_s_turn_floor_rises_off_the_path() -> None:
    """robust_adp's feed-forward in the 5 m U-turn under 0.4 m/s of lateral slip."""
    ctrl = make_controller(ControllerConfig(controller='robust_adp'))
    path = vineyard_path(VineyardConfig())
    ctrl.set_path(path)
    ref = path.sample(1.0)                     # a moving schedule at 0.5 m/s
    floors = [ctrl._feed_forward(ref, -0.4, 0.0, -0.4, 0.0, cross)[4]
              for cross in (0.0, 0.1, -0.1, 0.3)]
    assert floors[0] < floors[1] < floors[3]
    assert floors[1] == pytest.approx(floors[2])               # either side of the path
    assert floors[0] < 0.3 < floors[3]         # the crab's v_x at the schedule's speed: 0.3


def test_off_the_path_the_turn_needs_more_speed() -> None:
    """The vineyard's 5 m U-turn under 0.4 m/s of lateral slip, 0.8 m wheelbase, 0.6 rad.

    At the schedule's 0.5 m/s the crab needs v_x = 0.3 m/s and 0.49 rad of steering. On the
    path the feed-forward may take 0.53 rad (no floor above the schedule's v_x); a fixed half
    of the headroom (0.455 rad) asked for 0.35 m/s, 6 % faster than the schedule over the
    whole turn, a lead the next row had to close across the crab.
    """
    kappa, d = 0.4, 0.4
    on = turn_speed_floor_m_s(kappa, d, 0.0, 0.6, 0.8, headroom_share(0.0))
    off = turn_speed_floor_m_s(kappa, d, 0.0, 0.6, 0.8, headroom_share(0.3))
    assert on < 0.3 < off
    assert off == pytest.approx(turn_speed_floor_m_s(kappa, d, 0.0, 0.6, 0.8, 0.5))
    own = math.atan(0.8 * kappa)
    assert turn_steer_rad(kappa, 0.6, 0.8, headroom_share(0.0)) == pytest.approx(
        own + 0.75 * (0.6 - own))


def _during_slip(overrides: dict[str, object], slip_m_s: float = 0.4) -> dict[str, float]:
    """Cross- and along-track RMSE during slip [m] over 110 s of vineyard.yaml (inf: lost)."""
    scenario = load_scenario([ROOT / 'config' / 'vineyard.yaml'], {
        'sim.slip_amplitude': slip_m_s, 'duration_s': 110.0, **overrides})
    result = evaluate(scenario, stop_when_lost=True)
    if result.lost:
        return {'cross': math.inf, 'along': math.inf}
    errors = result.metrics['windows']['during_slip']['errors']
    return {'cross': errors['cross_track']['rmse'], 'along': errors['along_track']['rmse']}


def test_a_robot_on_the_path_keeps_the_schedule_in_turns_under_strong_slip() -> None:
    """0.4 m/s of lateral slip at 0.5 m/s, against the fixed half of the headroom before.

    The turns' speed floor put the robot 0.5-0.8 m ahead of the schedule; closing that lead
    on the rows held it ~4 cm to the slip's side (over these 110 s 3.78 cm RMSE during
    slip, along-track 58 cm; now 2.91 / 27 cm).
    """
    now = _during_slip({})
    fixed = _during_slip({'controller.robust.turn_headroom_share': 0.5})
    assert now['along'] < 0.3 < fixed['along']
    assert now['cross'] < 0.85 * fixed['cross']


def test_off_the_path_the_feedback_gets_its_steering_back() -> None:
    """0.45 m/s of lateral slip starting inside the first U-turn.

    The on-path share everywhere (0.75) loses the robot there: 28 cm off by 22.5 s, 54 cm
    by 25 s, then the joining manoeuvre; with the share falling off the path it is kept.
    """
    assert _during_slip({}, 0.45)['cross'] < 0.1
    fixed = _during_slip({'controller.robust.turn_headroom_share_off_path': 0.75}, 0.45)
    assert fixed['cross'] == math.inf
