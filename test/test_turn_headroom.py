"""The turn's steering headroom the slip feed-forward takes, by the distance to the path."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from adp_tracker.controllers.config import RobustSettings
from adp_tracker.controllers.turn_margin import (
    HEADROOM_OFF_PATH_M,
    HEADROOM_SHARE,
    HEADROOM_SHARE_OFF_PATH,
    headroom_share,
    turn_speed_floor_m_s,
    turn_steer_rad,
)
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


def test_off_the_path_the_turn_needs_more_speed() -> None:
    """The vineyard's 5 m U-turn under 0.4 m/s of lateral slip, 0.8 m wheelbase, 0.6 rad.

    At the schedule's 0.5 m/s the crab needs v_x = 0.3 m/s and 0.49 rad of steering. On the
    path the feed-forward may take 0.53 rad (no floor above the schedule's v_x); a fixed half
    of the headroom (0.46 rad) asked for 0.35 m/s, 6 % faster than the schedule over the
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


def _during_slip(overrides: dict[str, object]) -> dict[str, float]:
    scenario = load_scenario([ROOT / 'config' / 'vineyard.yaml'], {
        'sim.slip_amplitude': 0.4, 'duration_s': 110.0, **overrides})
    result = evaluate(scenario, stop_when_lost=True)
    assert not result.lost
    errors = result.metrics['windows']['during_slip']['errors']
    return {'cross': errors['cross_track']['rmse'], 'along': errors['along_track']['rmse']}


def test_a_robot_on_the_path_keeps_the_schedule_in_turns_under_strong_slip() -> None:
    """0.4 m/s of lateral slip at 0.5 m/s, against the fixed half of the headroom before.

    The turns' speed floor put the robot 0.5-0.8 m ahead of the schedule; closing that lead
    on the rows held it ~4 cm to the slip's side (3.35 cm RMSE during slip over the whole
    run, along-track 56 cm; mpc 2.16 / 16 cm).
    """
    now = _during_slip({})
    fixed = _during_slip({'controller.robust.turn_headroom_share': 0.5})
    assert now['along'] < 0.3 < fixed['along']
    assert now['cross'] < 0.85 * fixed['cross']
