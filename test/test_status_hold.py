"""No status flapping (core/status_hold.py) and a limited command's log line that shows the change.

Issue 22 item 6 / issue 23: the reported status changed back and forth within 2 s (saturated /
tracking every few steps in a default vineyard run, finished / tracking at the end); the log
line "command limited (steer_angle): v 0.7826 -> 0.7826 m/s, steering rate -0.5439 -> -0.5439"
showed no change.
"""

from __future__ import annotations

from dataclasses import replace
import math

from conftest import record_loop_statuses
import numpy as np
import pytest

from adp_tracker.controllers import ControllerConfig, make_controller
from adp_tracker.core.governor import DEFAULT_COMMAND_LIMITS, JumpCheck
from adp_tracker.core.loop import ControlLoop
from adp_tracker.core.loop_step import limited_message
from adp_tracker.core.status_hold import IMMEDIATE_STATUSES, RANK, STATUS_HOLD_S, StatusHold
from adp_tracker.core.statuses import (
    FAULT_STATUSES,
    HOLD_STATUSES,
    STATUS_FINISHED,
    STATUS_SATURATED,
    STATUS_SOLVER_FALLBACK,
    STATUS_STALE_ODOMETRY,
    STATUS_TRACKING,
    STATUSES,
)
from adp_tracker.path import VineyardConfig, path_from_arrays, vineyard_path

DT_S = 0.02


def _changes(statuses):
    """(t, status) at every change of the reported status."""
    return [(t, s) for k, (t, s) in enumerate(statuses) if k == 0 or statuses[k - 1][1] != s]


def _flaps(statuses, within_s=STATUS_HOLD_S):
    """Changes A -> B -> A within ``within_s`` [s] (immediate statuses left out)."""
    ch = _changes(statuses)
    return [(ch[k - 2], ch[k - 1], ch[k]) for k in range(2, len(ch))
            if ch[k][1] == ch[k - 2][1] and ch[k][0] - ch[k - 2][0] < within_s
            and not ({ch[k][1], ch[k - 1][1]} & IMMEDIATE_STATUSES)]


# -- pure -------------------------------------------------------------------------------------
def test_a_status_toggling_every_step_is_reported_steadily():
    hold = StatusHold()
    raw = [STATUS_SATURATED if k % 3 == 0 else STATUS_TRACKING for k in range(500)]
    raw += [STATUS_TRACKING] * 200
    out = [(k * DT_S, hold.report(s, k * DT_S)) for k, s in enumerate(raw)]
    assert not _flaps(out)
    assert [s for _, s in _changes(out)] == [STATUS_SATURATED, STATUS_TRACKING]
    # tracking once the limit was not touched for the hold time
    t_back = _changes(out)[1][0]
    assert t_back == pytest.approx(499 * DT_S - 1 * DT_S + STATUS_HOLD_S, abs=3 * DT_S)


def test_finished_is_stable_and_faults_are_never_delayed():
    hold = StatusHold()
    out = [hold.report(STATUS_FINISHED if k % 2 else STATUS_TRACKING, 100.0 + k * DT_S)
           for k in range(300)]
    assert out[0] == STATUS_TRACKING and set(out[100:]) == {STATUS_FINISHED}
    for status in sorted({*FAULT_STATUSES, *HOLD_STATUSES, STATUS_SOLVER_FALLBACK}):
        assert hold.report(status, 106.0) == status
        assert hold.report(STATUS_TRACKING, 106.02) == STATUS_TRACKING   # and out at once
    assert hold.interrupt(STATUS_STALE_ODOMETRY) == STATUS_STALE_ODOMETRY
    # every status is either held or immediate, never both
    assert set(RANK) | IMMEDIATE_STATUSES == set(STATUSES) and not set(RANK) & IMMEDIATE_STATUSES
    with pytest.raises(ValueError, match='hold_s'):
        StatusHold(0.0)


def test_time_going_back_starts_afresh():
    hold = StatusHold()
    assert hold.report(STATUS_SATURATED, 50.0) == STATUS_SATURATED
    assert hold.report(STATUS_TRACKING, 50.5) == STATUS_SATURATED
    assert hold.report(STATUS_TRACKING, 0.0) == STATUS_TRACKING


# -- the loop, batch ----------------------------------------------------------------------------
def test_default_vineyard_batch_run_reports_no_flapping_status(monkeypatch):
    """Was: 23 changes, 14 of them back and forth within 2 s (saturated / tracking)."""
    from adp_tracker.runs.batch import run_scenario
    from adp_tracker.runs.scenario import load_scenario

    statuses = record_loop_statuses(monkeypatch)
    run_scenario(load_scenario(['config/vineyard.yaml']))
    changes = _changes(statuses)
    print(f'default vineyard: {len(changes) - 1} status changes: {changes}')
    assert not _flaps(statuses)
    gaps = [b[0] - a[0] for a, b in zip(changes[:-1], changes[1:], strict=True)]
    assert min(gaps) >= STATUS_HOLD_S
    assert changes[-1][1] == STATUS_FINISHED and statuses[-1][0] - changes[-1][0] >= 2.0


@pytest.mark.parametrize('mode', ['time', 'path'])
def test_planner_replan_reports_no_flapping_status(mode):
    """The planner case (a replan at 30 s) in the pure loop, both tracking modes."""
    from test_planner_paths import PLAN_AT_S, planner_arrays

    loop = ControlLoop(make_controller(ControllerConfig()), DEFAULT_COMMAND_LIMITS, JumpCheck(),
                       period_s=DT_S, wheelbase_m=0.8, mode=mode)
    assert loop.set_path(vineyard_path(VineyardConfig(n_rows=5))) == ''
    q, statuses = np.array([-0.8, -1.2, 4 * math.pi / 9, 0.0]), []
    for k in range(int(90.0 / DT_S)):
        t = k * DT_S
        if k == int(PLAN_AT_S / DT_S):
            loop.offer(t, *q[:3])
            assert loop.set_path(path_from_arrays(planner_arrays(*q[:3])),
                                 from_arrival=True) == ''
        step = loop.step_measured(t, q)
        v, rate = step.speed_m_s, step.steer_rate_rad_s
        statuses.append((t, step.status))
        for _ in range(4):
            q = q + DT_S / 4 * np.array([v * math.cos(q[2]), v * math.sin(q[2]),
                                         v * math.tan(q[3]) / 0.8, rate])
    print(f'planner case ({mode}): {_changes(statuses)}')
    assert not _flaps(statuses)
    after = [s for t, s in _changes(statuses) if t >= PLAN_AT_S]
    assert after.count(STATUS_FINISHED) == 1 and statuses[-1][1] == STATUS_FINISHED


# -- the log line of a limited command ----------------------------------------------------------
def test_limited_message_shows_what_changed_and_by_how_much():
    text = limited_message(('steer_angle',), (0.7826, -0.543912), (0.7826, -0.543881))
    assert text == ('command limited (steer_angle): steering rate -0.54391 -> -0.54388 rad/s '
                    '(+3.1e-05)')
    text = limited_message(('speed', 'steer_rate'), (1.3, 2.0), (1.0, 1.0))
    assert text == ('command limited (speed, steer_rate): v 1.3 -> 1 m/s (-0.3), '
                    'steering rate 2 -> 1 rad/s (-1)')


def test_the_loop_logs_a_tiny_steering_angle_clip_visibly():
    """The steering angle 1e-7 rad short of what the rate asks: the clip was invisible."""
    loop = ControlLoop(make_controller(ControllerConfig()), DEFAULT_COMMAND_LIMITS, JumpCheck(),
                       period_s=DT_S, wheelbase_m=0.8)
    assert loop.set_path(vineyard_path(VineyardConfig(n_rows=1))) == ''
    inner = loop.controller.step
    loop.controller.step = lambda t, q, dt: replace(inner(t, q, dt), steer_rate_rad_s=0.5)
    steer_max = DEFAULT_COMMAND_LIMITS.steer_max_rad
    step = loop.step(0.0, np.array([0.0, 0.0, math.pi / 2, steer_max - 0.5 * DT_S + 1e-7]))
    assert step.clipped == ('steer_angle',)
    assert 'steering rate 0.5 -> 0.499995 rad/s (-5e-06)' in step.message
    assert ' v ' not in step.message    # the speed was not limited: not named
