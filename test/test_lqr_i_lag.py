"""``lqr_i`` against a lagging steering actuator (issue 25 item 3): the lag-aware design.

config/realistic.yaml (0.8 m/s, lateral slip ramping to 0.3 m/s, 2 cm / 0.4° odometry noise,
a 0.1 s steering lag, the robot starting 0.8 m off the path): the fixed-gain LQR designed on
an ideal steering saturates its rate limit and falls into a steering oscillation (with the
observer lost on every seed); designed on the lag (``lqr_i.steer_lag_s``, as the scenario
tells it) with the low-gain schedule for the rate limit it tracks.
"""

from __future__ import annotations

import math
from pathlib import Path

from conftest import controller, straight
import numpy as np
import pytest
import scipy.linalg

from adp_tracker.controllers.lqr_design import (
    LowGainSchedule,
    lower_gain_margin,
    lqr_design,
    lqr_model,
    saturation_depth,
)
from adp_tracker.controllers.lqr_i import lqr_gain
from adp_tracker.runs.batch import evaluate
from adp_tracker.runs.scenario import load_scenario

REALISTIC = Path(__file__).resolve().parents[1] / 'config' / 'realistic.yaml'
Q, R, WB = (400.0, 400.0, 10.0, 1.0), 1.0, 0.8


def _realistic(**over: object):
    """The first 45 s of realistic.yaml with lqr_i (the first U-turn's exit at 25 s)."""
    scenario = load_scenario([REALISTIC], {'duration_s': 45.0, 'controller.controller': 'lqr_i',
                                           'sim.noise_seed': 0, **over})
    return evaluate(scenario, stop_when_lost=True)


def _max_slip_cm(result) -> float:
    slip = result.metrics['windows']['during_slip']
    return 100.0 * slip['errors']['cross_track']['max_abs']


@pytest.mark.parametrize('slip_compensation', ['none', 'observer'])
def test_lqr_i_tracks_the_realistic_case_with_its_lag_modelled(slip_compensation):
    over = {'controller.lqr_i.slip_compensation': slip_compensation}
    result = _realistic(**over)
    assert not result.lost
    assert _max_slip_cm(result) < 12.0      # 3.6 / 4.8 cm
    # designed on an ideal steering (the old law): 59 cm, with the observer lost
    ideal = _realistic(**over, **{'controller.lqr_i.steer_lag_s': 0.0})
    assert ideal.lost or _max_slip_cm(ideal) > 30.0


def test_no_lag_is_the_four_state_design():
    ctl = controller('lqr_i')
    assert ctl.gains.shape[1] == 4
    k = lqr_gain(0.8, WB, Q, R)
    assert k.shape == (4,) and np.array_equal(k, lqr_gain(0.8, WB, Q, R, 0.0))


def test_the_lag_design_tends_to_the_ideal_one_and_is_its_riccati_solution():
    ideal = lqr_gain(0.8, WB, Q, R)
    small = lqr_gain(0.8, WB, Q, R, 1e-3)
    assert small.shape == (5,)
    assert np.allclose(small[:4], ideal, rtol=0.02)
    # with τ = 0.1 s the closed loop of the lag-augmented model is stable and the gain is
    # the Riccati solution's (B'P/R)
    tau = 0.1
    a = np.zeros((5, 5))
    a[0, 1], a[1, 2], a[2, 3], a[3, 4], a[4, 4] = 1.0, 0.8, 0.8 / WB, 1.0, -1.0 / tau
    b = np.zeros((5, 1))
    b[4, 0] = 1.0 / tau
    k = lqr_gain(0.8, WB, Q, R, tau)
    assert np.linalg.eigvals(a - b @ k[None, :]).real.max() < -0.5
    p = scipy.linalg.solve_continuous_are(a, b, np.diag([*Q, 0.0]), np.array([[R]]))
    assert np.allclose(k, (b.T @ p)[0] / R)


def _lower_gain_margin(gain: np.ndarray, tau: float, v: float = 1.0, t: float = 0.02) -> float:
    """Smallest loop-gain factor (a saturated rate's describing function) still stable.

    The real plant at 50 Hz (ZOH): [∫e_c, e_c, e_ψ, δ, δ_set], the rate command drives δ_set,
    δ follows with lag ``tau``; a 5-gain design predicts the rate from the commands.
    """
    a = np.zeros((5, 5))
    a[0, 1], a[1, 2], a[2, 3], a[3, 3], a[3, 4] = 1.0, v, v / WB, -1.0 / tau, 1.0 / tau
    b = np.zeros((5, 1))
    b[4, 0] = 1.0
    m = scipy.linalg.expm(np.block([[a, b], [np.zeros((1, 6))]]) * t)
    ad, bd = m[:5, :5], m[:5, 5]
    k_x = np.r_[gain[:4], 0.0]
    k_r = gain[4] if len(gain) == 5 else 0.0
    f = math.exp(-t / tau)
    for scale in np.arange(0.05, 1.0001, 0.01):
        cl = np.zeros((6, 6))
        cl[:5, :5] = ad - scale * np.outer(bd, k_x)
        cl[:5, 5] = -scale * k_r * bd
        cl[5, :5] = -(1.0 - f) * scale * k_x
        cl[5, 5] = f - (1.0 - f) * scale * k_r
        if np.abs(np.linalg.eigvals(cl)).max() < 1.0:
            return float(scale)
    return math.inf


def test_the_lag_aware_design_keeps_more_gain_margin_for_the_rate_limit():
    # a rate limit's saturation lowers the loop gain; the chain of integrators makes the
    # loop conditionally stable, so too little gain is unstable: the ideal design against
    # a 0.1 s lag goes unstable below 0.44 of its gain, the lag-aware one only below 0.33
    tau = 0.1
    ideal = _lower_gain_margin(lqr_gain(1.0, WB, Q, R), tau)
    aware = _lower_gain_margin(lqr_gain(1.0, WB, Q, R, tau), tau)
    assert aware < ideal - 0.05


def test_the_steering_rate_is_predicted_from_the_applied_commands():
    ctl = controller('lqr_i', **{'lqr_i.steer_lag_s': 0.1})
    ctl.set_path(straight())
    q = np.array([0.0, 0.0, math.pi / 2, 0.0])
    ctl.step(0.0, q, 0.02)
    ctl.command_applied(0.5, 0.4)                 # the governor sent 0.4 rad/s
    ctl.step(0.02, q, 0.02)
    assert ctl.steer_rate_rad_s == pytest.approx(0.4 * (1.0 - math.exp(-0.2)))
    ctl.reset()
    assert ctl.steer_rate_rad_s == 0.0


def test_the_low_gain_schedule_is_the_nominal_design_near_the_path():
    speeds = 0.05 * np.arange(1, 21)
    schedule = LowGainSchedule(speeds, WB, Q, R, 0.1, 1.0)
    nominal = lqr_gain(0.8, WB, Q, R, 0.1)
    near = np.array([0.0, 0.01, 0.005, 0.01, 0.0])
    assert np.array_equal(schedule.gain(0.8, near), nominal)
    assert schedule.q_scale == 1.0


def test_far_from_the_path_a_lower_gain_keeps_the_demand_within_the_tolerated_depth():
    speeds = 0.05 * np.arange(1, 21)
    schedule = LowGainSchedule(speeds, WB, Q, R, 0.1, 1.0)
    far = np.array([0.0, 0.8, 0.2, 0.0, 0.0])         # 0.8 m off, as realistic.yaml's start
    k = schedule.gain(0.8, far)
    assert schedule.q_scale < 0.1
    a_mat, b_mat = lqr_model(0.8, WB, 0.1)
    depth = saturation_depth(lower_gain_margin(a_mat, b_mat, lqr_gain(0.8, WB, Q, R, 0.1)))
    nominal_demand = abs(float(lqr_gain(0.8, WB, Q, R, 0.1) @ far))
    assert nominal_demand > 5.0 * depth               # the fixed gain asks 35 rad/s
    assert abs(float(k @ far)) <= depth * 1.0 * 1.05  # within the level set's bound
    # the level set of the chosen design holds the state and bounds |K·x| on all of it
    k_lo, p_lo = lqr_design(0.8, WB, Q, R, 0.1, schedule.q_scale)
    level = depth ** 2 / float(k_lo @ np.linalg.solve(p_lo, k_lo))
    assert float(far @ p_lo @ far) <= level * 1.05


def test_the_saturation_depth_inverts_the_describing_function():
    for a in (1.5, 3.0, 10.0):
        n = (2.0 / math.pi) * (math.asin(1.0 / a) + math.sqrt(1.0 - 1.0 / a ** 2) / a)
        assert saturation_depth(n) == pytest.approx(a, rel=1e-4)
    assert saturation_depth(1.0) == 1.0
    # the lag-aware loop tolerates its gain cut to ~0.32 (a demand ~3.9× the limit)
    a_mat, b_mat = lqr_model(0.8, WB, 0.1)
    margin = lower_gain_margin(a_mat, b_mat, lqr_gain(0.8, WB, Q, R, 0.1))
    assert 0.25 < margin < 0.4


def test_no_schedule_without_a_modelled_lag():
    assert controller('lqr_i').low_gain is None
    assert controller('lqr_i', **{'lqr_i.steer_lag_s': 0.1}).low_gain is not None
