"""Pure pursuit and Stanley with the slip observer's crab correction as an option.

Default off: the textbook laws exactly as before the option existed (the golden numbers
below were printed by the code of the commit before it). On: the same observer as
robust_adp removes the steady offset a constant lateral slip leaves.
"""

from __future__ import annotations

import math

from conftest import controller, simulate, slip_offset, straight
import numpy as np
import pytest

from adp_tracker.controllers import ControllerConfig
from adp_tracker.controllers.observed import crab_feed_forward
from adp_tracker.controllers.slip_observer import SlipObserver
from adp_tracker.path import VineyardConfig, vineyard_path

OBSERVER = {'geometric.slip_compensation': 'observer'}
#: final state, speed and steering rate after 30 s on a U-turn field from its start with
#: 0.2 m/s slip from 5 s, printed by the code before the option (git HEAD 3a8b971)
GOLDEN = {
    'pure_pursuit': ([3.5697252304838307, 11.874441525330777, -0.038003763453458135,
                      -0.3943999493396939], 0.38326803286581246, -0.0012957432316723638),
    'stanley': ([3.550390181873827, 11.760159392471238, -0.03132424078747328,
                 -0.4176723732170379], 0.35896374313275103, -0.0012470617309970344),
}


@pytest.mark.parametrize('name', ['pure_pursuit', 'stanley'])
def test_default_is_the_textbook_law_unchanged(name):
    path = vineyard_path(VineyardConfig(n_rows=2), 0.8)
    # the law on the odometry as it is (the estimator, issue 23, filters it by default)
    for dotted in ({}, {'geometric.slip_compensation': 'none'}):
        ctl = controller(name, **dotted, **{'estimator.enabled': False})
        assert ctl.observer is None
        log = simulate(ctl, path, (0.0, 0.0, math.pi / 2, 0.0), 30.0, slip_m_s=0.2,
                       slip_from_s=5.0)
        q, v, rate = GOLDEN[name]
        assert log['q'][-1].tolist() == q
        assert (log['v'][-1], log['rate'][-1]) == (v, rate)


@pytest.mark.parametrize('name', ['pure_pursuit', 'stanley'])
def test_crab_correction_removes_the_slip_offset(name):
    # textbook: 0.25-0.55 m right of the row (test_baselines); with the observer: on it
    assert slip_offset(name) < -0.2
    assert abs(slip_offset(name, **OBSERVER)) < 0.01
    ctl = controller(name, **OBSERVER)
    simulate(ctl, straight(), (0.0, 0.0, math.pi / 2, 0.0), 40.0, slip_m_s=0.2)
    assert ctl.slip_left_m_s == pytest.approx(-0.2, abs=0.01)   # 0.2 m/s to the right
    assert ctl.slip_forward_m_s == pytest.approx(0.0, abs=0.01)


@pytest.mark.parametrize('name', ['pure_pursuit', 'stanley'])
def test_crab_correction_keeps_the_turns_and_the_limits(name):
    # a U-turn field under 0.2 m/s slip from 5 s: textbook RMSE 35 (pp) / 45 (Stanley) cm,
    # with the crab correction 0.6 / 3.5 cm (Stanley's front-axle target is approximate in
    # the turn)
    path = vineyard_path(VineyardConfig(n_rows=2), 0.8)
    rmse = {}
    for option in ('none', 'observer'):
        log = simulate(controller(name, **{'geometric.slip_compensation': option}), path,
                       (0.0, 0.0, math.pi / 2, 0.0), 60.0, slip_m_s=0.2, slip_from_s=5.0)
        assert log['status'][-1] == 'finished'
        assert np.all(np.abs(log['rate']) <= 1.0 + 1e-12)
        assert np.all(np.abs(log['q'][:, 3]) <= 0.6 + 1e-9)
        assert np.all((log['v'] >= 0.0) & (log['v'] <= 1.0))
        settled = log['t'] > 15.0
        rmse[option] = math.sqrt(np.mean(log['errors'][settled, 4] ** 2))
    assert rmse['observer'] < 0.05 and rmse['observer'] < 0.1 * rmse['none']


def test_observer_is_told_the_applied_command():
    # held still while commanding motion (e.g. stale odometry): told so, no slip is read
    for told in (True, False):
        ctl = controller('pure_pursuit', **OBSERVER)
        ctl.set_path(straight())
        q = np.array([0.0, 0.0, math.pi / 2, 0.0])
        for k in range(100):
            ctl.step(1.0 + 0.02 * k, q, 0.02)
            if told:
                ctl.command_applied(0.0, 0.0)
        slip = abs(ctl.slip_forward_m_s)
        assert slip < 1e-6 if told else slip > 0.1
        ctl.reset()
        assert ctl.slip_forward_m_s == 0.0


def test_crab_feed_forward_without_slip_is_the_plain_reference():
    ff = crab_feed_forward(0.5, 0.4, 0.1, 0.8, 1.0, None)
    assert (ff.speed_m_s, ff.crab_rad, ff.steer_rate_rad_s) == (0.5, 0.0, 0.1)
    assert ff.steer_rad == math.atan(0.8 * 0.4) and ff.speed_floor_m_s == -math.inf
    observer = SlipObserver(ControllerConfig().robust, 1.0)
    observer.slip_left_m_s = -0.3   # to the right: crab to the left, a bit slower forward
    ff = crab_feed_forward(0.5, 0.0, 0.0, 0.8, 1.0, observer)
    assert ff.crab_rad == pytest.approx(math.asin(0.3 / 0.5))
    assert math.hypot(ff.speed_m_s, 0.3) == pytest.approx(0.5)


def test_bad_option_is_refused_with_the_reason():
    with pytest.raises(ValueError, match=r"geometric\.slip_compensation: must be one of"):
        ControllerConfig.from_mapping({'geometric.slip_compensation': 'crab'})
