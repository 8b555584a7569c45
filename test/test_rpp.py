"""Closed-loop tests of ``rpp`` (regulated pure pursuit) on conftest's RK4 integrator."""

from __future__ import annotations

import math

from conftest import (
    TRACK_BOUND_M,
    assert_within_limits,
    circle,
    controller,
    line_and_circle_errors,
    saturating_run,
    simulate,
    slip_offset,
    straight,
)
import numpy as np
import pytest

from adp_tracker.controllers import ControllerConfig
from adp_tracker.controllers.rpp import RegulatedPurePursuitController


def test_rpp_tracks_a_line_and_a_circle():
    line, around = line_and_circle_errors('rpp')
    assert line.max() < TRACK_BOUND_M and around.max() < TRACK_BOUND_M


def test_rpp_respects_the_limits_on_every_step():
    assert_within_limits(saturating_run('rpp'))


def _commands(ctl, path, q0, t_end_s=20.0):
    log = simulate(ctl, path, q0, t_end_s)
    return np.column_stack([log['v'], log['rate']])


def test_lookahead_adapts_to_the_speed_within_its_bounds():
    """l_d = clip(v·t, min, max): at the 0.5 m/s of the path that is pure pursuit at l_d."""
    path, q0 = circle(), (0.0, -0.2, 0.0, 0.0)
    off = {'rpp.regulated_min_radius_m': 0.0}
    for time_s, expected_m in ((1.5, 0.75), (0.0, 0.6), (10.0, 1.5)):   # inside, min, max
        rpp = controller('rpp', **off, **{'rpp.lookahead_time_s': time_s})
        pp = controller('pure_pursuit', **{'pure_pursuit.lookahead_m': expected_m})
        # the same law once the speed is the scheduled 0.5 m/s (after the approach, 8 s)
        got, want = _commands(rpp, path, q0), _commands(pp, path, q0)
        np.testing.assert_allclose(got[400:], want[400:], atol=1e-3)


def test_speed_is_regulated_on_tight_arcs():
    # a 1.5 m circle is tighter than the 2 m regulated radius: v = v_sched·1.5/2, so the
    # robot lags until the along-track feedback (k_v = 0.5 1/s) makes up for it:
    # (0.5 + 0.5·lag)·0.75 = 0.5 → lag = 1/3 m; without regulation there is no lag
    path, q0 = circle(radius_m=1.5), (0.0, 0.0, 0.0, math.atan(0.8 / 1.5))
    lags = {}
    for radius_m in (2.0, 0.0):
        log = simulate(controller('rpp', **{'rpp.regulated_min_radius_m': radius_m}), path, q0,
                       15.0)
        lags[radius_m] = float(np.mean(log['errors'][log['t'] > 12.0, 5]))
        assert np.max(np.abs(log['errors'][log['t'] > 12.0, 4])) < TRACK_BOUND_M
    assert lags[2.0] == pytest.approx(-1.0 / 3.0, abs=0.03)
    assert abs(lags[0.0]) < 0.01
    # never below the regulated minimum speed, however tight the arc is for the radius
    log = simulate(controller('rpp', **{'rpp.regulated_min_radius_m': 100.0,
                                        'rpp.regulated_min_speed_m_s': 0.2}), path, q0, 8.0)
    assert np.min(log['v'][log['t'] > 1.0]) == pytest.approx(0.2)


def test_crab_correction_option_removes_the_slip_offset():
    textbook = slip_offset('rpp')
    assert textbook < -0.15   # no slip model: settles well right of the row
    assert abs(slip_offset('rpp', **{'geometric.slip_compensation': 'observer'})) < 0.01


def test_rpp_settings_are_validated():
    with pytest.raises(ValueError, match=r'rpp\.min_lookahead_m'):
        ControllerConfig.from_mapping({'controller': 'rpp', 'rpp.min_lookahead_m': 2.0,
                                       'rpp.max_lookahead_m': 1.0})
    with pytest.raises(ValueError, match=r'rpp\.regulated_min_speed_m_s'):
        ControllerConfig.from_mapping({'rpp.regulated_min_speed_m_s': -0.1})
    assert isinstance(controller('rpp'), RegulatedPurePursuitController)
    assert isinstance(RegulatedPurePursuitController(), RegulatedPurePursuitController)
    ctl = controller('rpp')
    ctl.set_path(straight())
    assert ctl.step(0.0, np.array([0.0, 0.0, math.pi / 2, 0.0]), 0.02).status == 'tracking'
