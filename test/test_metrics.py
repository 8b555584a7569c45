"""Metrics against analytic cases, windows, bad input, and RunData validation (no rclpy)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from adp_tracker.analysis.metrics import (
    compute_metrics,
    default_windows,
    effort_metrics,
    error_metrics,
    run_errors,
)
from adp_tracker.core.rundata import RunData
from adp_tracker.path import VineyardConfig, vineyard_path

T = 10.0


def grid(n: int = 10001, t0: float = 0.0) -> np.ndarray:
    return t0 + np.linspace(0.0, T, n)


def test_constant_error_exact() -> None:
    c = -0.3
    t = grid(101)
    m = error_metrics(t, np.full_like(t, c))
    np.testing.assert_allclose(
        [m['rmse'], m['ie'], m['iae'], m['itae'], m['ise'], m['itse'], m['max_abs']],
        [abs(c), c * T, abs(c) * T, abs(c) * T**2 / 2, c * c * T, c * c * T**2 / 2, abs(c)],
        rtol=1e-12)
    assert m['n'] == 101 and m['n_nonfinite'] == 0


def test_ramp_error_matches_integrals() -> None:
    t = grid()
    m = error_metrics(t, t)
    assert m['ie'] == pytest.approx(T**2 / 2, rel=1e-12)   # linear: trapezoid is exact
    assert m['iae'] == pytest.approx(T**2 / 2, rel=1e-12)
    assert m['itae'] == pytest.approx(T**3 / 3, rel=1e-6)
    assert m['ise'] == pytest.approx(T**3 / 3, rel=1e-6)
    assert m['itse'] == pytest.approx(T**4 / 4, rel=1e-6)
    assert m['rmse'] == pytest.approx(T / math.sqrt(3), rel=1e-3)
    assert m['max_abs'] == T


def test_time_weight_is_time_since_run_start() -> None:
    t = grid(101, t0=5.0)
    m = error_metrics(t, np.ones_like(t))                 # default: run start = first sample
    assert m['itae'] == pytest.approx(T**2 / 2)
    m0 = error_metrics(t, np.ones_like(t), t_run_s=0.0)   # absolute time
    assert m0['itae'] == pytest.approx((15.0**2 - 5.0**2) / 2)


def test_windows_interpolate_bounds_and_add_up() -> None:
    t = grid(11)                                          # 1 s steps: bounds off the grid
    e = t.copy()
    m = error_metrics(t, e, t0_s=2.5, t1_s=5.5)
    assert m['ie'] == pytest.approx((5.5**2 - 2.5**2) / 2)
    assert m['n'] == 3                                    # samples at 3, 4, 5
    a = error_metrics(t, np.sin(t), t1_s=4.2)
    b = error_metrics(t, np.sin(t), t0_s=4.2)
    whole = error_metrics(t, np.sin(t))
    for key in ('ie', 'iae', 'ise', 'itae', 'itse'):
        assert a[key] + b[key] == pytest.approx(whole[key])


def test_nonfinite_samples_dropped_and_counted() -> None:
    t = grid(101)
    e = np.ones_like(t)
    e[[10, 50]] = np.nan
    e[70] = np.inf
    m = error_metrics(t, e)
    assert m['n'] == 98 and m['n_nonfinite'] == 3
    assert m['ie'] == pytest.approx(T)                    # the trapezoid spans the gaps
    assert math.isfinite(m['itse'])


def test_empty_window_and_all_nan_give_nan() -> None:
    t = grid(11)
    m = error_metrics(t, t, t0_s=20.0, t1_s=30.0)
    assert all(math.isnan(m[k]) for k in ('rmse', 'ie', 'itae', 'max_abs'))
    m = error_metrics(t, np.full_like(t, np.nan))
    assert math.isnan(m['rmse']) and m['n_nonfinite'] == 11


def test_bad_input_raises() -> None:
    t = grid(11)
    with pytest.raises(ValueError, match='t0_s'):
        error_metrics(t, t, t0_s=5.0, t1_s=1.0)
    with pytest.raises(ValueError, match='samples'):
        error_metrics(t, t[:-1])
    with pytest.raises(ValueError, match='non-decreasing'):
        error_metrics(t[::-1], t)


def test_effort_zero_order_hold() -> None:
    t = np.arange(0.0, 10.0, 0.5)
    cmd = np.column_stack([np.full_like(t, 0.5), np.where(t < 5.0, 0.2, -0.4)])
    m = effort_metrics(t, cmd, t_end_s=10.0)
    assert m['int_v2'] == pytest.approx(0.25 * 10.0)
    assert m['int_steer_rate2'] == pytest.approx(0.04 * 5.0 + 0.16 * 5.0)
    assert m['rms_v'] == pytest.approx(0.5)
    assert m['max_abs_steer_rate'] == pytest.approx(0.4)
    late = effort_metrics(t, cmd, t_end_s=10.0, t0_s=5.0)
    assert late['int_steer_rate2'] == pytest.approx(0.16 * 5.0)


def make_run(**kwargs: object) -> RunData:
    t = np.arange(0.0, 40.0, 0.02)
    q = np.column_stack([np.zeros_like(t), 0.5 * t, np.full_like(t, math.pi / 2),
                         np.zeros_like(t)])
    return RunData(t_s=t, q=q, **kwargs)


def test_default_windows_from_slip() -> None:
    t = np.arange(0.0, 40.0, 0.02)
    run = make_run(slip_t_s=t[::50], slip_active=t[::50] >= 20.0)
    w = default_windows(run)
    assert w['whole'] == pytest.approx((0.0, t[-1]))
    assert w['before_slip'] == pytest.approx((0.0, 20.0))
    assert w['during_slip'] == pytest.approx((20.0, t[-1]))
    assert 'during_slip' not in default_windows(make_run())


def test_compute_metrics_without_path_has_no_errors() -> None:
    run = make_run(cmd_t_s=[0.0, 1.0], cmd=[[0.5, 0.0], [0.5, 0.1]])
    m = compute_metrics(run)
    assert m['errors'] == {} and m['windows']['whole']['errors'] == {}
    assert m['effort']['int_v2'] == pytest.approx(0.25 * run.end_s)
    assert run_errors(run) == {}


def test_compute_metrics_user_window_and_bad_window() -> None:
    errors = {'e_x': np.ones(2000)}
    run = make_run()
    m = compute_metrics(run, windows={'mid': (10.0, 12.0)}, errors=errors)
    assert m['windows']['mid']['errors']['e_x']['ie'] == pytest.approx(2.0)
    assert m['errors']['e_x']['ie'] == pytest.approx(run.end_s)
    with pytest.raises(ValueError, match='mid'):
        compute_metrics(run, windows={'mid': (12.0, 10.0)}, errors=errors)


def test_run_errors_against_a_vineyard_path() -> None:
    ref = vineyard_path(VineyardConfig())
    t = np.arange(0.0, 60.0, 0.02)
    q = np.array([ref.sample(ti).q for ti in t])
    offset = 0.1
    q[:, 0] += offset         # rows run along +y: +x is to the RIGHT of the heading on row 1
    run = RunData(t_s=t, q=q, path=ref, slip_t_s=[0.0, 20.0], slip_active=[False, True])
    errors = run_errors(run)
    row1 = t < 18.0
    np.testing.assert_allclose(errors['e_x'], offset, atol=1e-9)
    np.testing.assert_allclose(errors['e_y'], 0.0, atol=1e-9)
    np.testing.assert_allclose(errors['cross_track'][row1], -offset, atol=1e-6)
    np.testing.assert_allclose(errors['e_theta'], 0.0, atol=1e-9)
    m = compute_metrics(run, errors=errors)
    assert m['errors']['e_x']['ie'] == pytest.approx(offset * t[-1], rel=1e-9)
    before, during = m['windows']['before_slip'], m['windows']['during_slip']
    assert (before['errors']['e_x']['ie'] + during['errors']['e_x']['ie']
            == pytest.approx(m['errors']['e_x']['ie']))
    assert m['windows']['during_slip']['t0_s'] == pytest.approx(20.0)


def test_rundata_validates_and_derives() -> None:
    run = make_run(slip_t_s=[0.0, 5.0, 9.0, 30.0], slip_active=[0, 1, 0, 1])
    assert run.slip_intervals() == [(5.0, 9.0), (30.0, run.end_s)]
    assert run.start_s == 0.0
    assert make_run(t0_s=-1.0).start_s == -1.0
    assert run.weights.shape == (0, 0) and run.cmd.shape == (0, 2)
    w = make_run(weights_t_s=[0.0, 1.0], weights=np.ones((2, 3)))
    assert w.weight_labels == ('w1', 'w2', 'w3')
    with pytest.raises(ValueError, match='non-decreasing'):
        RunData(t_s=[0.0, 2.0, 1.0], q=np.zeros((3, 4)))
    with pytest.raises(ValueError, match='q'):
        RunData(t_s=[0.0, 1.0], q=np.zeros((2, 3)))
    with pytest.raises(ValueError, match='cmd'):
        make_run(cmd_t_s=[0.0], cmd=np.zeros((2, 2)))
    with pytest.raises(ValueError, match='weight_labels'):
        make_run(weights_t_s=[0.0], weights=np.ones((1, 2)), weight_labels=('a',))
    with pytest.raises(ValueError, match='finite'):
        RunData(t_s=[0.0, np.nan], q=np.zeros((2, 4)))


def test_compute_metrics_reports_completion_of_every_run() -> None:
    from adp_tracker.analysis.metrics import COMPLETION_NAMES

    ref = vineyard_path(VineyardConfig(n_rows=1))
    t = np.arange(0.0, ref.t_end_s + 2.0, 0.02)
    q = np.array([ref.sample(ti).q for ti in t])
    m = compute_metrics(RunData(t_s=t, q=q, path=ref))
    assert set(m['completion']) == set(COMPLETION_NAMES)
    assert m['completion']['completed'] and not m['completion']['stalled']
    standing = compute_metrics(RunData(t_s=t, q=np.repeat(q[:1], t.size, axis=0), path=ref))
    assert standing['completion']['stalled'] and not standing['completion']['completed']


def test_the_weights_settling_is_in_the_metrics() -> None:
    # weights that move for 20 s and then hold: the last 60 s hold none of the change
    t = np.arange(0.0, 100.0, 1.0)
    w = np.ones((t.size, 10))
    w[:, 0] += np.minimum(t, 20.0) / 20.0
    m = compute_metrics(make_run(weights_t_s=t, weights=w,
                                 weight_labels=tuple(f'w{i}' for i in range(10))))
    assert m['weights']['total_change'] == pytest.approx(1.0)
    assert m['weights']['relative_change'] == pytest.approx(1.0 / math.sqrt(10.0))
    assert m['weights']['settled_share'] == pytest.approx(0.0)
    assert 'weights' not in compute_metrics(make_run())
