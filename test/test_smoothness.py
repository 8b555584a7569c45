"""Command smoothness on synthetic command series with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from adp_tracker.analysis.smoothness import (
    SMOOTHNESS_NAMES,
    robot_jerk_metrics,
    smoothness_metrics,
)

DT = 0.02
T = np.arange(0.0, 10.0 + DT / 2, DT)


def commands(v: np.ndarray, rate: np.ndarray | float = 0.0) -> np.ndarray:
    return np.column_stack([v, np.broadcast_to(rate, v.shape)])


def test_a_speed_ramp_changes_at_its_slope_and_has_no_jerk() -> None:
    m = smoothness_metrics(T, commands(0.1 * T))
    assert m['speed_rate_rms_m_s2'] == pytest.approx(0.1)
    assert m['speed_rate_p95_m_s2'] == pytest.approx(0.1)
    assert m['dv_step_p50_m_s'] == pytest.approx(0.1 * DT)
    assert m['dv_step_p95_m_s'] == pytest.approx(0.1 * DT)
    assert m['jerk_cmd_rms_m_s3'] == pytest.approx(0.0, abs=1e-9)
    assert m['n_steps'] == T.size - 1
    assert set(SMOOTHNESS_NAMES) <= set(m)


def test_a_chattering_speed_is_seen_per_step_and_per_second() -> None:
    v = 0.5 + 0.05 * (-1.0) ** np.arange(T.size)     # ±0.05 m/s every 20 ms step
    m = smoothness_metrics(T, commands(v))
    assert m['dv_step_p50_m_s'] == pytest.approx(0.1)
    assert m['dv_step_p95_m_s'] == pytest.approx(0.1)
    assert m['speed_rate_rms_m_s2'] == pytest.approx(5.0)
    # the second difference of ±0.05 is ±0.2 m/s over 20 ms², 500 m/s³
    assert m['jerk_cmd_rms_m_s3'] == pytest.approx(0.2 / DT ** 2)


def test_a_constant_jerk_is_measured_on_the_command_and_on_the_robot() -> None:
    jerk = 2.0
    m = smoothness_metrics(T, commands(0.5 * jerk * T ** 2))
    assert m['jerk_cmd_rms_m_s3'] == pytest.approx(jerk)
    assert m['jerk_cmd_p95_m_s3'] == pytest.approx(jerk)
    heading = 0.7    # a straight line at a heading: the speed is along it
    s = jerk * T ** 3 / 6.0
    q = np.column_stack([3.0 + s * math.cos(heading), -1.0 + s * math.sin(heading),
                         np.full(T.size, heading), np.zeros(T.size)])
    r = robot_jerk_metrics(T, q)
    assert r['jerk_robot_rms_m_s3'] == pytest.approx(jerk, rel=1e-6)
    assert r['jerk_robot_p95_m_s3'] == pytest.approx(jerk, rel=1e-6)
    # a lateral drift (slip) at constant speed is no jerk
    lateral = np.column_stack([0.5 * T, 0.2 * T, np.zeros(T.size), np.zeros(T.size)])
    assert robot_jerk_metrics(T, lateral)['jerk_robot_rms_m_s3'] == pytest.approx(0.0,
                                                                                  abs=1e-6)


@pytest.mark.parametrize('freq_hz', [0.5, 1.0, 3.0])
def test_a_sine_steering_rate_changes_sign_twice_per_period(freq_hz: float) -> None:
    amp = 0.4
    rate = amp * np.sin(2.0 * math.pi * freq_hz * T + 0.3)
    m = smoothness_metrics(T, commands(np.full(T.size, 0.5), rate))
    assert m['steer_rate_sign_changes_per_s'] == pytest.approx(2.0 * freq_hz)
    # total variation of a sine: 4·amplitude per period
    assert m['steer_rate_tv_rad_s2'] == pytest.approx(4.0 * amp * freq_hz, rel=2e-2)
    assert m['speed_rate_rms_m_s2'] == 0.0


def test_the_dead_band_ignores_zero_commands_but_not_a_change_across_them() -> None:
    t = np.arange(6) * DT
    rest = smoothness_metrics(t, commands(np.zeros(6), np.array([0, .5, 0, .5, 0, .5])))
    assert rest['steer_rate_sign_changes_per_s'] == 0.0
    noise = smoothness_metrics(t, commands(np.zeros(6), 1e-9 * (-1.0) ** np.arange(6)))
    assert noise['steer_rate_sign_changes_per_s'] == 0.0
    across = smoothness_metrics(t, commands(np.zeros(6), np.array([.5, .5, 0, 0, -.5, -.5])))
    assert across['steer_rate_sign_changes_per_s'] == pytest.approx(1 / (5 * DT))
    assert across['steer_rate_tv_rad_s2'] == pytest.approx(1.0 / (5 * DT))


def test_a_nonfinite_command_is_dropped_and_the_step_spans_it() -> None:
    cmd = commands(0.1 * T)
    cmd[100, 0] = math.nan
    m = smoothness_metrics(T, cmd)
    assert m['n_nonfinite'] == 1 and m['n_steps'] == T.size - 2
    assert m['speed_rate_rms_m_s2'] == pytest.approx(0.1)
    assert m['speed_rate_p95_m_s2'] == pytest.approx(0.1)
    assert m['dv_step_p95_m_s'] == pytest.approx(0.1 * DT)   # one 2-period step of 95 %


def test_a_window_sees_only_its_commands() -> None:
    v = np.where(T < 5.0, 0.5, 0.5 + 0.05 * (-1.0) ** np.arange(T.size))
    quiet = smoothness_metrics(T, commands(v), 1.0, 4.0)
    assert quiet['dv_step_p95_m_s'] == 0.0 and quiet['n_steps'] == pytest.approx(3.0 / DT)
    busy = smoothness_metrics(T, commands(v), 6.0, 9.0)
    assert busy['dv_step_p50_m_s'] == pytest.approx(0.1)


def test_too_few_commands_give_nan_and_bad_input_raises() -> None:
    one = smoothness_metrics(T[:1], commands(T[:1]))
    assert one['n_steps'] == 0 and all(math.isnan(one[k]) for k in SMOOTHNESS_NAMES)
    empty = smoothness_metrics(T, commands(T), 20.0, 30.0)      # a window after the run
    assert empty['n_steps'] == 0 and all(math.isnan(empty[k]) for k in SMOOTHNESS_NAMES)
    q = np.zeros((T.size, 4))
    assert all(math.isnan(v) for v in robot_jerk_metrics(T, q, 20.0, 30.0).values())
    two = smoothness_metrics(T[:2], commands(T[:2]))
    assert math.isfinite(two['dv_step_p50_m_s']) and math.isnan(two['jerk_cmd_rms_m_s3'])
    with pytest.raises(ValueError, match='non-decreasing'):
        smoothness_metrics(T[::-1], commands(T))
    with pytest.raises(ValueError, match='commands'):
        smoothness_metrics(T[:5], commands(T))
