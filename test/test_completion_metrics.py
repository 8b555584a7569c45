"""Completion metrics on synthetic runs: a stall can never pass for a success (no rclpy)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from adp_tracker.analysis.metrics import (
    STALL_MOVING_FACTOR,
    STALL_S,
    completion_metrics,
    compute_metrics,
    headline_errors,
    is_lost,
    run_errors,
)
from adp_tracker.core.rundata import RunData
from adp_tracker.path import VineyardConfig, vineyard_path

DT = 0.02
STRAIGHT = vineyard_path(VineyardConfig(n_rows=1))   # 10 m along +y from (0, 0), 0.5 m/s


def _run(xy, t_end_s: float, path=STRAIGHT, slip_from_s: float | None = None) -> RunData:
    """A run along positions ``xy(t)`` [m] (heading along +y) sampled every DT."""
    t = np.arange(0.0, t_end_s + 1e-9, DT)
    pts = np.array([xy(tk) for tk in t])
    q = np.column_stack((pts, np.full(t.size, math.pi / 2), np.zeros(t.size)))
    if slip_from_s is None:
        return RunData(t_s=t, q=q, path=path)
    return RunData(t_s=t, q=q, path=path, slip_t_s=t, slip_active=t >= slip_from_s)


def _on_schedule(t: float) -> tuple[float, float]:
    return 0.0, STRAIGHT.sample(t).s_m


def test_a_robot_standing_at_the_start_is_stalled_not_a_success():
    run = _run(lambda t: (0.0, 0.0), 40.0)
    errors = run_errors(run)
    m = compute_metrics(run, errors=errors)
    comp = m['completion']
    assert comp['stalled'] and not comp['completed']
    assert comp['progress'] == 0.0 and math.isnan(comp['t_complete_s'])
    # the reference leaves at t = 0 and is 5 cm ahead after ~0.6 s; 5 s later it is a stall
    assert 0.0 <= comp['t_stall_s'] < 1.0
    # the old headline: cross-track 0 cm, nothing "lost"; now lost
    assert m['errors']['cross_track']['max_abs'] == 0.0
    assert is_lost(run, errors, comp, after_s=0.0)


def test_a_robot_following_the_schedule_completes_and_does_not_stall():
    run = _run(_on_schedule, STRAIGHT.t_end_s + 5.0)
    comp = completion_metrics(run)
    assert comp['completed'] and not comp['stalled']
    assert comp['progress'] == pytest.approx(1.0)
    # within END_TOLERANCE_M (0.25 m) of the end: 0.5 s before the schedule ends
    arrival = STRAIGHT.sample_s(STRAIGHT.length_m - 0.25).t_s
    assert comp['t_complete_s'] == pytest.approx(arrival, abs=2 * DT)
    assert not is_lost(run, run_errors(run), comp, after_s=0.0)


def test_stopping_half_way_is_a_stall_with_partial_progress():
    run = _run(lambda t: (0.0, min(STRAIGHT.sample(t).s_m, 4.0)), 30.0)
    comp = completion_metrics(run)
    assert comp['stalled'] and not comp['completed']
    assert comp['progress'] == pytest.approx(0.4, abs=0.01)
    assert comp['t_stall_s'] == pytest.approx(STRAIGHT.sample_s(4.0).t_s, abs=0.2)


def test_a_stop_shorter_than_the_stall_time_is_no_stall():
    pause = STALL_S - 1.0

    def stop_and_go(t: float) -> tuple[float, float]:
        s_stop = STRAIGHT.sample(5.0).s_m
        if t < 5.0:
            return _on_schedule(t)
        if t < 5.0 + pause:
            return 0.0, s_stop
        return 0.0, min(s_stop + 0.5 * (t - 5.0 - pause), STRAIGHT.length_m)

    comp = completion_metrics(_run(stop_and_go, 40.0))
    assert comp['completed'] and not comp['stalled']


def test_waiting_ahead_of_the_schedule_is_not_a_stall():
    # 3 m ahead of the start: the reference reaches the robot after ~7 s, then it goes on
    def wait_then_go(t: float) -> tuple[float, float]:
        return 0.0, max(3.0, STRAIGHT.sample(t).s_m)

    comp = completion_metrics(_run(wait_then_go, STRAIGHT.t_end_s + 2.0))
    assert comp['completed'] and not comp['stalled']


def test_circling_off_the_path_stalls_only_after_the_longer_moving_limit():
    def circle(t: float) -> tuple[float, float]:   # 1.5 m circles 3 m beside the start
        w = 0.5 / 1.5
        return -3.0 + 1.5 * math.cos(w * t), 1.5 * math.sin(w * t)

    short = completion_metrics(_run(circle, STALL_S * STALL_MOVING_FACTOR - 2.0))
    long = completion_metrics(_run(circle, STALL_S * STALL_MOVING_FACTOR + 2.0))
    assert not short['stalled'] and long['stalled']
    assert short['progress'] == 0.0   # never within 1 m of the path


def test_a_robot_beside_the_end_of_a_later_row_has_not_completed():
    # 3 m beside the start of a two-row path, 2 m from the end of the second row: a global
    # first projection put it at the end (completed, progress 1) without driving anything
    path = vineyard_path(VineyardConfig(n_rows=2))
    run = _run(lambda t: (3.0, 0.0) if t < 1.0 else (4.2, 0.0), 10.0, path=path)
    comp = completion_metrics(run)
    assert not comp['completed'] and comp['progress'] == 0.0
    assert run_errors(run)['cross_track'][0] == pytest.approx(-3.0)


def test_leaving_the_path_after_completing_is_not_lost():
    def done_then_pushed(t: float) -> tuple[float, float]:
        if t <= STRAIGHT.t_end_s:
            return _on_schedule(t)
        return -0.2 * (t - STRAIGHT.t_end_s), STRAIGHT.length_m   # pushed aside at the end

    run = _run(done_then_pushed, STRAIGHT.t_end_s + 20.0)
    errors = run_errors(run)
    comp = completion_metrics(run, errors)
    assert comp['completed'] and np.nanmax(np.abs(errors['cross_track'])) > 1.0
    assert not is_lost(run, errors, comp, after_s=0.0)
    assert is_lost(run, errors, comp, after_s=0.0, duration_s=run.t_s[-1] + 1.0)   # cut short


def test_straying_before_completion_is_lost():
    run = _run(lambda t: (-0.3 * max(t - 5.0, 0.0), STRAIGHT.sample(t).s_m), 15.0)
    errors = run_errors(run)
    comp = completion_metrics(run, errors)
    assert not comp['completed'] and not comp['stalled']
    assert is_lost(run, errors, comp, after_s=0.0)                          # 3 m off at 15 s
    assert not is_lost(run, errors, comp, after_s=0.0, cross_track_max_m=5.0)


def test_the_headline_names_the_slip_window_only_with_slip():
    without = compute_metrics(_run(_on_schedule, 10.0))
    with_slip = compute_metrics(_run(_on_schedule, 10.0, slip_from_s=4.0))
    assert headline_errors(without)['window'] == 'whole'
    assert 'during_slip' not in without['windows']
    head = headline_errors(with_slip)
    assert head['window'] == 'during_slip'
    assert head['cross_track_rmse_m'] == \
        with_slip['windows']['during_slip']['errors']['cross_track']['rmse']


def test_without_a_path_nothing_is_completed_or_stalled():
    run = RunData(t_s=np.arange(0.0, 10.0, DT), q=np.zeros((500, 4)))
    comp = compute_metrics(run)['completion']
    assert not comp['completed'] and not comp['stalled'] and math.isnan(comp['progress'])


def test_without_slip_straying_after_joining_is_lost_and_a_far_start_is_not():
    # before, a run without slip (after_s = inf) was never lost unless it stalled: batch
    # rows said "lost: False" for a robot 2.2 m off its path
    def far_start(t: float) -> tuple[float, float]:   # 1.5 m off, joins at 1 m/s, stays on
        return -max(1.5 - t, 0.0), STRAIGHT.sample(t).s_m

    def strays(t: float) -> tuple[float, float]:      # on the path, 3 m off by 15 s
        return -0.3 * max(t - 5.0, 0.0), STRAIGHT.sample(t).s_m

    for xy, lost in ((far_start, False), (strays, True), (lambda t: (-2.0, t * 0.5), True)):
        run = _run(xy, 15.0)
        errors = run_errors(run)
        comp = completion_metrics(run, errors)
        assert not comp['stalled']
        assert is_lost(run, errors, comp, after_s=None, cross_track_max_m=1.0) is lost
        assert not is_lost(run, errors, comp, after_s=math.inf, cross_track_max_m=1.0)
