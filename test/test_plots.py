"""Figures (analysis.plots) read as matplotlib objects, and the demo's printed summary."""

from __future__ import annotations

import math
from pathlib import Path
import re

import numpy as np
import pytest

from adp_tracker.analysis import plots
from adp_tracker.analysis.metrics import compute_metrics, run_errors
from adp_tracker.core.rundata import RunData
from adp_tracker.path import VineyardConfig, vineyard_path
from adp_tracker.runs.scenario import build_scenario

UNIT = re.compile(r'\[[^\]]+\]')
CRAB_RAD = 0.3
SLIP_ON_S = 5.0


@pytest.fixture(scope='module')
def run() -> RunData:
    """One straight row along +y at 0.5 m/s; from 5 s the robot crabs by 0.3 rad on the line."""
    path = vineyard_path(VineyardConfig(n_rows=1, row_length_m=10.0))
    t = np.linspace(0.0, 15.0, 1501)
    slip = t >= SLIP_ON_S
    x = 0.05 * np.sin(0.5 * t)
    y = 0.5 * t
    course = np.arctan2(0.5, 0.025 * np.cos(0.5 * t))        # direction of motion
    theta = course + np.where(slip, CRAB_RAD, 0.0)
    q = np.column_stack([x, y, theta, np.zeros_like(t)])
    w0 = np.array([2.0, 0.0, 1.0, 0.0, 20.0, 3.0, 0.0, 1.0, 0.0, 0.5])
    weights = w0 * (1.0 + 1e-4 * (1.0 - np.exp(-t[:, None] / 3.0)))  # tiny relative change
    cmd = np.column_stack([0.5 + 0 * t, 0.01 * np.sin(t)])
    return RunData(t_s=t, q=q, path=path, slip_t_s=t, slip_active=slip, weights_t_s=t,
                   weights=weights, cmd_t_s=t, cmd=cmd, t0_s=0.0)


@pytest.fixture(scope='module')
def errors(run: RunData) -> dict[str, np.ndarray]:
    return run_errors(run)


@pytest.fixture(scope='module')
def metrics(run: RunData, errors) -> dict:
    return compute_metrics(run, errors=errors)


def _all_figures(run, errors, metrics):
    names = ('cross_track', 'heading', 'course', 'e_delta')
    return {
        'fig4a': plots.trajectory_figure(run),
        'fig4b-e': plots.error_series_figure(run, errors, ('e_x', 'e_y', 'e_theta', 'e_delta'),
                                             'posture'),
        'fig5': plots.error_series_figure(run, errors, names, 'path'),
        'fig6': plots.metric_bars_figure(metrics, ('e_x', 'e_y', 'e_theta', 'e_delta')),
        'fig7': plots.weights_figure(run),
        'commands': plots.commands_figure(run),
        'fig8': plots.compare_figure([('a', run, errors)]),
    }


def test_every_axis_has_a_label_with_a_unit(run, errors, metrics):
    for name, fig in _all_figures(run, errors, metrics).items():
        assert fig.axes, name
        for ax in fig.axes:
            assert UNIT.search(ax.get_ylabel()), (name, ax.get_ylabel())
            categorical = name == 'fig6'     # bars over error names: the x axis is a list
            if ax.get_xlabel() or not categorical:
                shared_bottom = any(other.get_xlabel() for other in fig.axes
                                    if other is not ax and other.get_shared_x_axes()
                                    .joined(ax, other))
                if categorical:
                    assert ax.get_xlabel() == 'error'
                elif not shared_bottom or ax.get_xlabel():
                    assert UNIT.search(ax.get_xlabel()), (name, ax.get_xlabel())


def test_metric_bars_never_mix_metres_and_radians(metrics):
    fig = plots.metric_bars_figure(metrics, ('e_x', 'e_y', 'e_theta', 'e_delta'))
    assert len(fig.axes) == 12           # 6 metrics × (m, rad)
    for ax in fig.axes:
        ticks = {t.get_text() for t in ax.get_xticklabels()}
        unit = UNIT.search(ax.get_ylabel()).group(0)
        if ticks <= {'$e_x$', '$e_y$'}:
            assert 'm' in unit and 'rad' not in unit
        else:
            assert ticks <= {r'$e_\theta$', r'$e_\delta$'} and 'rad' in unit
    itae = [ax.get_ylabel() for ax in fig.axes if ax.get_title() == 'ITAE']
    assert sorted(itae) == ['[m·s²]', '[rad·s²]']


def test_crab_corrected_heading(run, errors):
    course = plots.course_errors(run, errors)
    slip = run.t_s > SLIP_ON_S + 0.1
    # against the path the crab reads as a 0.3 rad "error"; against the crab-corrected
    # heading it is gone (the robot moves along the row)
    assert np.nanmax(np.abs(errors['heading'][slip] - CRAB_RAD)) < 0.06
    assert np.nanmax(np.abs(course['crab_angle'][slip] - CRAB_RAD)) < 1e-3
    assert np.nanmax(np.abs(course['course'][slip])) < 0.06
    fig = plots.error_series_figure(run, errors, ('cross_track', 'heading', 'course'), 't')
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels[1] == 'heading − path [rad]' and 'crab-' in labels[2]
    legend = [t.get_text() for t in fig.axes[1].get_legend().get_texts()]
    assert 'crab angle (intended under slip)' in legend


def test_course_is_undefined_at_standstill():
    t = np.linspace(0.0, 1.0, 11)
    still = RunData(t_s=t, q=np.zeros((11, 4)))
    course = plots.course_errors(still, {'heading': np.zeros(11)})
    assert np.all(np.isnan(course['crab_angle']))


def test_weights_figure_shows_the_relative_change_and_convergence(run):
    fig = plots.weights_figure(run)
    rel, dist, rate = fig.axes[:3]
    assert 'ΔW' in rel.get_ylabel() or r'\Delta W' in rel.get_ylabel()
    # the weights change by 1e-4 of their size: the lines show that change, not flat values
    peak = max(np.nanmax(np.abs(line.get_ydata())) for line in rel.get_lines()[:10])
    assert peak == pytest.approx(1e-4 * (1.0 - math.exp(-5.0)), rel=0.01)
    assert dist.get_yscale() == 'log' and rate.get_yscale() == 'log'
    changes = plots.weight_changes(run)
    assert changes['distance'][-1] == 0.0 and changes['distance'][0] > 0.0


def test_trajectory_legend_names_the_slip_onset(run):
    fig = plots.trajectory_figure(run)
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert 'slip onset' in texts


def test_make_figures_writes_the_same_files(run, errors, metrics, tmp_path):
    files = plots.make_figures(run, errors, metrics, tmp_path)
    assert sorted(f.name for f in files) == [
        'commands.png', 'fig4a_trajectory.png', 'fig4b-e_errors.png', 'fig5_path_errors.png',
        'fig6_metrics.png', 'fig7_weights.png']


def test_demo_summary_leads_with_the_slip_window_and_names_units(run, errors):
    from adp_tracker.runs.demo import demo_summary
    scenario = build_scenario({'analysis': {'windows': {'tracking': [10.0, 15.0]}}})
    metrics = compute_metrics(run, scenario.windows, errors)
    metrics['demo'] = {'wall_s_run': 1.0, 'wall_s_total': 2.0, 'diverged_at_s': None}
    text = demo_summary(scenario, metrics, run.end_s, Path('runs/x/bag'))
    lines = text.splitlines()
    assert lines[0].startswith('vineyard: tracking errors during slip [5, 15] s')
    assert lines[1].startswith('| error [u] | RMSE [u] | max abs [u] | IE [u·s]')
    assert lines[3].startswith('| cross-track [m] |')
    assert any(line.startswith('| heading − path [rad] |') for line in lines)
    def window_rows(part: str) -> list[str]:
        return [line.split('|')[1].strip() for line in part.splitlines()
                if line.startswith('| ') and line.split('|')[1].strip() in
                ('during slip', 'tracking', 'before slip', 'whole')]

    errors_part, smooth_part = text.split('vineyard: command smoothness (docs/analysis.md)')
    assert window_rows(errors_part) == ['during slip', 'tracking', 'before slip', 'whole']
    # the smoothness table: the same windows, in the same order, every unit named
    assert window_rows(smooth_part) == ['during slip', 'tracking', 'before slip', 'whole']
    assert '[m/s]' in smooth_part and '[rad/s²]' in smooth_part and '[1/s]' in smooth_part
    dv = metrics['windows']['during_slip']['smoothness']['dv_step_p50_m_s']
    assert f'| during slip | [5, 15] | {dv:.3g} |' in smooth_part
    slip_rmse_cm = 100 * metrics['windows']['during_slip']['errors']['cross_track']['rmse']
    assert f'| during slip | [5, 15] | {slip_rmse_cm:.4g} |' in text
    assert 'figures:' not in text                     # --no-plots: no figures to point at
    done = metrics['completion']
    assert ('vineyard: path completed at t = ' in text) is bool(done['completed'])
    assert ('vineyard: path NOT completed (progress' in text) is not bool(done['completed'])
    metrics['figures'] = ['figures/fig4a_trajectory.png']
    assert demo_summary(scenario, metrics, run.end_s, Path('runs/x/bag')).endswith(
        'figures: runs/x/figures')
