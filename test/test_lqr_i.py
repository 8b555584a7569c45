"""Closed-loop tests of ``lqr_i`` (LQR with integral action) on conftest's RK4 integrator."""

from __future__ import annotations

import math

from conftest import (
    TRACK_BOUND_M,
    WHEELBASE,
    assert_within_limits,
    controller,
    line_and_circle_errors,
    saturating_run,
    simulate,
    slip_offset,
    straight,
)
import numpy as np
import pytest

from adp_tracker.controllers.lqr_i import LqrIController, lqr_gain


def test_lqr_i_tracks_a_line_and_a_circle():
    line, around = line_and_circle_errors('lqr_i')
    assert line.max() < TRACK_BOUND_M and around.max() < TRACK_BOUND_M
    assert line.mean() < 0.002   # the integral leaves no offset


def test_lqr_i_respects_the_limits_on_every_step():
    assert_within_limits(saturating_run('lqr_i'))


def test_integral_action_removes_the_slip_offset():
    # pure pursuit settles ~0.3 m off under 0.2 m/s slip (test_baselines); the integral
    # state brings lqr_i back to the line, without and with the observer's feed-forward
    assert abs(slip_offset('lqr_i')) < 0.005
    assert abs(slip_offset('lqr_i', **{'lqr_i.slip_compensation': 'observer'})) < 0.005
    ctl = controller('lqr_i')
    simulate(ctl, straight(), (0.0, 0.0, math.pi / 2, 0.0), 40.0, slip_m_s=0.2)
    assert ctl.integral_m_s < -0.1   # the integral (of a rightward error) holds the crab


def test_anti_windup_clamps_and_gates_the_integral():
    # 0.5 m/s slip at 0.5 m/s cannot be held with |δ| ≤ 0.6 rad... at 0.45 m/s it can, but
    # the clamp at 0.2 m·s keeps the integral below what it would need
    ctl = controller('lqr_i', **{'lqr_i.integral_max_m_s': 0.2})
    log = simulate(ctl, straight(), (0.0, 0.0, math.pi / 2, 0.0), 30.0, slip_m_s=0.3)
    assert abs(ctl.integral_m_s) == pytest.approx(0.2)
    assert np.mean(log['errors'][log['t'] > 20.0, 4]) < -0.01   # clamped: an offset remains
    # far off the path (outside integral_window_m) nothing is integrated
    ctl = controller('lqr_i', **{'lqr_i.integral_window_m': 0.1})
    ctl.set_path(straight())
    for k in range(50):
        ctl.step(k * 0.02, np.array([-0.5, 0.0, math.pi / 2, 0.0]), 0.02)
    assert ctl.integral_m_s == 0.0
    ctl.reset()
    assert ctl.integral_m_s == 0.0


def test_gains_are_scheduled_on_the_speed():
    ctl = LqrIController()
    k_slow, k_fast = ctl.gain(0.2), ctl.gain(1.0)
    np.testing.assert_allclose(k_fast, lqr_gain(1.0, WHEELBASE, ctl.config.lqr_i.q_diag,
                                                ctl.config.lqr_i.r_steer_rate))
    assert not np.allclose(k_slow, k_fast)
    mid = ctl.gain(0.225)   # halfway between the 0.2 and 0.25 m/s rows
    np.testing.assert_allclose(mid, 0.5 * (ctl.gain(0.2) + ctl.gain(0.25)))
    np.testing.assert_allclose(ctl.gain(7.0), ctl.gains[-1])   # clamped at the top
    # each scheduled gain stabilizes its linear model
    for v, k in zip(ctl.schedule_m_s, ctl.gains, strict=True):
        a = np.zeros((4, 4))
        a[0, 1], a[1, 2], a[2, 3] = 1.0, v, v / WHEELBASE
        b = np.array([[0.0], [0.0], [0.0], [1.0]])
        assert np.max(np.linalg.eigvals(a - b @ k[None, :]).real) < 0.0


def test_lqr_i_settings_are_validated():
    with pytest.raises(ValueError, match=r'lqr_i\.q_diag'):
        controller('lqr_i', **{'lqr_i.q_diag': [1.0, 2.0]})
    with pytest.raises(ValueError, match=r'lqr_i\.r_steer_rate'):
        controller('lqr_i', **{'lqr_i.r_steer_rate': 0.0})
    with pytest.raises(ValueError, match=r'lqr_i\.slip_compensation'):
        controller('lqr_i', **{'lqr_i.slip_compensation': 'integral'})
