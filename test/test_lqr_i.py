"""Closed-loop tests of ``lqr_i`` (LQR with integral action), and the shared test helpers.

The helpers (a circle, the limits check, the closed-loop runs) serve test_rpp and test_mpc
too; the loop itself is test_baselines' RK4 integrator of Eq. 1 with a lateral slip.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_baselines import LIMITS, WHEELBASE, simulate, straight

from adp_tracker.controllers import ControllerConfig, make_controller
from adp_tracker.controllers.lqr_i import LqrIController, lqr_gain
from adp_tracker.path import path_from_arrays

CIRCLE_RADIUS_M = 3.0
#: the cross-track bound of the "tracks a line / a circle" tests [m]
TRACK_BOUND_M = 0.02


def circle(radius_m: float = CIRCLE_RADIUS_M, laps: float = 0.9):
    """A left circle from the origin heading +x, unstamped at 0.5 m/s.

    Less than one lap: the projection of a path that runs over itself can jump (a hint near
    the crossing found s = hint − window_back_m; see the report of issue 13).
    """
    th = np.linspace(0.0, 2.0 * math.pi * laps, int(400 * laps) + 1)
    return path_from_arrays({'x_m': radius_m * np.sin(th), 'y_m': radius_m * (1 - np.cos(th)),
                             'yaw_rad': th}, wheelbase_m=WHEELBASE, speed_m_s=0.5)


def controller(name: str, **dotted):
    """Controller ``name`` with the default limits and the dotted settings given."""
    return make_controller(ControllerConfig.from_mapping({'controller': name, **dotted}))


def assert_within_limits(log, limits=LIMITS, dt_s: float = 0.02) -> None:
    """Every command and every steering angle within the limits, at every step."""
    assert np.all(np.isfinite(log['v'])) and np.all(np.isfinite(log['rate']))
    assert np.all((log['v'] >= limits.speed_min_m_s) & (log['v'] <= limits.speed_max_m_s))
    assert np.all(np.abs(log['rate']) <= limits.steer_rate_max_rad_s + 1e-12)
    assert np.all(np.abs(log['q'][:, 3] + dt_s * log['rate']) <= limits.steer_max_rad + 1e-9)
    assert np.all(np.abs(log['q'][:, 3]) <= limits.steer_max_rad + 1e-9)


def line_and_circle_errors(name: str, **dotted) -> tuple[np.ndarray, np.ndarray]:
    """|cross-track| after settling: a 0.3 m offset on a line (t > 20 s), on a circle (t > 8 s)."""
    log = simulate(controller(name, **dotted), straight(), (-0.3, 0.0, math.pi / 2, 0.0), 40.0)
    line = np.abs(log['errors'][log['t'] > 20.0, 4])
    log = simulate(controller(name, **dotted), circle(), (0.0, -0.2, 0.0, 0.0), 32.0)
    assert np.all(log['status'] != 'finished')
    around = np.abs(log['errors'][log['t'] > 8.0, 4])
    return line, around


def saturating_run(name: str, **dotted):
    """1 m right of the path heading 69° across it: steering angle and rate limits bind."""
    log = simulate(controller(name, **dotted), straight(), (1.0, 0.0, math.pi / 2 + 1.2, 0.3),
                   30.0)
    assert np.max(np.abs(log['rate'])) == pytest.approx(LIMITS.steer_rate_max_rad_s)
    assert np.max(np.abs(log['q'][:, 3])) > 0.95 * LIMITS.steer_max_rad
    return log


def slip_offset(name: str, slip_m_s: float = 0.2, **dotted) -> float:
    """Mean cross-track error 40-60 s on a line under a constant lateral slip from 0 s [m]."""
    log = simulate(controller(name, **dotted), straight(), (0.0, 0.0, math.pi / 2, 0.0), 60.0,
                   slip_m_s=slip_m_s)
    return float(np.mean(log['errors'][log['t'] > 40.0, 4]))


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
