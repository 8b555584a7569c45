"""The along-track error of path following (issue 22 item 2), in batch and from bags.

In ``tracking_mode: path`` the loop delays the schedule while the robot is behind it; the
run's errors are measured against that delayed reference point (docs/reference.md), not
against the clock's q_d(t) — which, before, made a path-following run report the race it
never drove (the vineyard from its off-path start: metres of along-track error).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from adp_tracker.analysis.following import follows, reference_s
from adp_tracker.analysis.metrics import run_errors
from adp_tracker.core import interfaces as itf
from adp_tracker.core.rundata import RunData
from adp_tracker.path import VineyardConfig, vineyard_path

SHORT = {'path.n_rows': 2, 'duration_s': 60.0}


def _evaluate(mode: str):
    from adp_tracker.runs.batch import evaluate
    from adp_tracker.runs.scenario import load_scenario

    scenario = load_scenario(['config/vineyard.yaml'], {**SHORT, 'tracking_mode': mode})
    return scenario, evaluate(scenario)


def test_recorded_reference_is_interpolated_held_and_clamped():
    path = vineyard_path(VineyardConfig(n_rows=1))
    t = np.arange(0.0, 10.0, 0.5)
    run = RunData(t_s=t, q=np.zeros((t.size, 4)), path=path, tracking_mode='path',
                  reference_t_s=[1.0, 4.0, 6.0], reference_s_m=[0.5, 2.0, 1e9])
    s = reference_s(run)
    assert s[t < 1.0] == pytest.approx([path.schedule_s(tk) for tk in t[t < 1.0]])
    # between samples (a bag's 10 Hz tracking_error): linear, not the last sample held
    inside = (t >= 1.0) & (t <= 4.0)
    assert s[inside] == pytest.approx(np.interp(t[inside], [1.0, 4.0], [0.5, 2.0]))
    assert s[t == 2.5] == pytest.approx(1.25)
    between = (t > 4.0) & (t < 6.0)
    assert s[between] == pytest.approx(np.minimum(
        np.interp(t[between], [4.0, 6.0], [2.0, 1e9]), path.length_m))
    assert set(s[t >= 6.0]) == {path.length_m}   # held after the last sample, clamped
    assert not follows(RunData(t_s=t, q=run.q, path=path, tracking_mode='time',
                               reference_t_s=[1.0], reference_s_m=[0.5]))
    with pytest.raises(ValueError, match='tracking_mode'):
        RunData(t_s=t, q=run.q, tracking_mode='clock')
    with pytest.raises(ValueError, match='reference_s_m'):
        RunData(t_s=t, q=run.q, reference_t_s=[1.0], reference_s_m=[])


def test_a_robot_on_the_delayed_schedule_has_no_along_track_error():
    """A robot exactly on the schedule run 5 s late: 0 in path mode, 2.5 m on the clock."""
    path = vineyard_path(VineyardConfig(n_rows=1))
    t = np.arange(5.0, 20.0, 0.02)
    q = np.array([path.sample(tk - 5.0).q for tk in t])
    s_late = [path.schedule_s(tk - 5.0) for tk in t]
    follow = RunData(t_s=t, q=q, path=path, tracking_mode='path', reference_t_s=t,
                     reference_s_m=s_late)
    clock = RunData(t_s=t, q=q, path=path, tracking_mode='time')
    assert np.max(np.abs(run_errors(follow)['along_track'])) < 1e-6
    assert np.max(np.abs(run_errors(follow)['e_x'])) < 1e-6
    assert np.median(run_errors(clock)['along_track']) == pytest.approx(-2.5, abs=1e-3)


def test_batch_path_mode_reports_the_along_track_error_against_the_delayed_schedule():
    """Was: the path-following run measured against the clock (its delay counted as error)."""
    _, follow = _evaluate('path')
    _, clock = _evaluate('time')
    row, clock_row = follow.row(), clock.row()
    assert row['tracking_mode'] == 'path' and clock_row['tracking_mode'] == 'time'
    run = follow.run
    assert run.tracking_mode == 'path' and run.reference_t_s.size == run.t_s.size
    # independently: the ground truth's progress minus the recorded reference
    hint, gap = None, []
    for (x, y, th, _), s_ref in zip(run.q, run.reference_s_m, strict=True):
        proj = run.path.project(x, y, th, hint)
        if hint is None and abs(proj.cross_track_m) > 1.0:
            proj = run.path.project(x, y, th, 0.0)
        hint = proj.s_m
        gap.append(proj.s_m - s_ref)
    assert row['along_track_rmse_m'] == pytest.approx(math.sqrt(np.mean(np.square(gap))),
                                                      rel=1e-9)
    print(f"2-row vineyard: along-track RMSE path {100 * row['along_track_rmse_m']:.1f} cm, "
          f"time {100 * clock_row['along_track_rmse_m']:.1f} cm")
    assert row['along_track_rmse_m'] < 0.1 < clock_row['along_track_rmse_m']
    assert follow.metrics['tracking_mode'] == 'path' and row['completed']


def _bag_with_errors(tmp_path, scenario, run, layout):
    """The batch run as a bag, with the controller's tracking_error in ``layout``.

    'new': the 7 errors and ``reference_s_m``; 'old': the 7 errors only (the along-track one
    as the controller measured it, here on the ground truth).
    """
    import bag_messages as bm

    from adp_tracker.bag import BagWriter
    from adp_tracker.runs.batch import reference_arrays

    events = bm._run_events(run, itf.TOPIC_GROUND_TRUTH, reference_arrays(scenario), 0.05)
    errors = run_errors(run)
    labels = list(itf.TRACKING_ERROR_LABELS) + (['reference_s_m'] if layout == 'new' else [])
    for i, t in enumerate(run.t_s):
        values = [float(errors[name][i]) for name in itf.TRACKING_ERROR_LABELS]
        if layout == 'new':
            values.append(float(run.reference_s_m[i]))
        events.append((t, 5, itf.TOPIC_TRACKING_ERROR, bm.labelled_array_msg(labels, values)))
    events.sort(key=lambda e: (e[0], e[1]))
    with BagWriter(tmp_path / layout) as bag:
        for t, _, topic, msg in events:
            bag.write_msg(topic, int(round(t * 1e9)), msg)
    return tmp_path / layout


@pytest.mark.parametrize('layout', ['new', 'old'])
def test_a_path_following_bag_gives_the_batch_numbers(tmp_path, layout):
    from adp_tracker.analysis.metrics import compute_metrics
    from adp_tracker.bag import read_run

    scenario, follow = _evaluate('path')
    bag = _bag_with_errors(tmp_path, scenario, follow.run, layout)
    mode = 'auto' if layout == 'new' else 'path'     # an old bag says nothing: the option
    run = read_run(bag, tracking_mode=mode)
    assert run.tracking_mode == 'path' and follows(run)
    metrics = compute_metrics(run)
    assert metrics['tracking_mode'] == 'path'
    for name in ('along_track', 'cross_track', 'e_x'):
        assert metrics['errors'][name]['rmse'] == pytest.approx(
            follow.metrics['errors'][name]['rmse'], rel=1e-6, abs=1e-9), name
    assert any('path following' in note for note in run.notes)
    if layout == 'old':   # read as the clock's, by default (its path is stamped)
        assert read_run(bag).tracking_mode == 'time'


def test_each_step_says_which_reference_point_it_tracked():
    """What the node would publish in tracking_error (reference_s_m) and the batch records."""
    from adp_tracker.controllers import ControllerConfig, make_controller
    from adp_tracker.core.governor import DEFAULT_COMMAND_LIMITS, JumpCheck
    from adp_tracker.core.loop import ControlLoop
    from adp_tracker.core.loop_step import REFERENCE_S_LABEL

    assert REFERENCE_S_LABEL not in itf.TRACKING_ERROR_LABELS
    path = vineyard_path(VineyardConfig(n_rows=1))
    for mode in ('time', 'path'):
        loop = ControlLoop(make_controller(ControllerConfig()), DEFAULT_COMMAND_LIMITS,
                           JumpCheck(), period_s=0.02, wheelbase_m=0.8, mode=mode)
        assert loop.set_path(path) == ''
        step = loop.step_measured(10.0, np.array([0.0, 0.0, math.pi / 2, 0.0]))
        if mode == 'time':
            assert math.isnan(step.reference_s_m) and not loop.following
        else:   # the schedule waits at the robot (s = 0) plus the lead, not at 5 m
            assert loop.following and step.reference_s_m == pytest.approx(0.25, abs=1e-6)
            assert step.reference_s_m == pytest.approx(loop.path.schedule_s(10.0))


def test_the_tables_say_which_mode(tmp_path):
    from adp_tracker.analysis.report import analyze_run, printed_tables
    from adp_tracker.runs.batch import markdown_table
    from adp_tracker.runs.demo import demo_summary

    scenario, follow = _evaluate('path')
    metrics = analyze_run(follow.run, tmp_path, plots=False, quiet=True)
    assert metrics['tracking_mode'] == 'path'
    assert 'tracking mode: path' in (tmp_path / 'metrics.md').read_text()
    assert printed_tables(metrics).startswith('tracking mode: path')
    table = markdown_table([follow.row(), _evaluate('time')[1].row()])
    header = [cell.strip() for cell in table.splitlines()[0].split('|')]
    column = header.index('tracking_mode')
    assert [line.split('|')[column].strip() for line in table.splitlines()[2:]] == [
        'path', 'time']
    assert 'tracking mode path' in demo_summary(scenario, metrics, follow.run.end_s,
                                                tmp_path / 'bag')
