"""The ROS-free batch runner: sweeps, tables, loss detection."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from adp_tracker.runs.batch import (
    as_received,
    evaluate,
    reference_arrays,
    run_scenario,
    sweep,
    write_table,
)
from adp_tracker.runs.batch_cli import main
from adp_tracker.runs.scenario import build_scenario

SHORT = {'duration_s': 30.0, 'sim': {'slip_start_s': 5.0, 'slip_stop_s': 30.0}}


def test_sweep_of_two_amplitudes_by_two_controllers_gives_four_rows(tmp_path):
    messages = []
    results = sweep(build_scenario(SHORT), {
        'sim.slip_amplitude': [0.1, 0.3],
        'controller.controller': ['robust_adp', 'stanley']}, progress=messages.append)
    assert len(results) == 4 and len(messages) == 4
    labels = [(r.label['sim.slip_amplitude'], r.label['controller.controller'])
              for r in results]
    assert labels == [(0.1, 'robust_adp'), (0.1, 'stanley'), (0.3, 'robust_adp'),
                      (0.3, 'stanley')]
    md = write_table(results, tmp_path)
    rows = json.loads((tmp_path / 'results.json').read_text())
    assert len(rows) == 4 and len(md.read_text().strip().splitlines()) == 2 + 4
    assert (tmp_path / 'results.csv').read_text().count('\n') == 5
    by = {(r['sim.slip_amplitude'], r['controller.controller']): r for r in rows}
    # Stanley has no slip compensation: more slip, more cross-track error
    assert by[(0.3, 'stanley')]['cross_track_rmse_m'] > \
        by[(0.1, 'stanley')]['cross_track_rmse_m']
    assert all(math.isfinite(r['cross_track_rmse_m']) for r in rows)


def test_run_records_every_step_with_ground_truth():
    scenario = build_scenario({'duration_s': 4.0, 'sim': {'noise_position_m': 0.0,
                                                          'noise_heading_rad': 0.0}})
    run = run_scenario(scenario)
    assert run.t_s.size == scenario.n_steps + 1 == 201
    np.testing.assert_allclose(np.diff(run.t_s), 0.02, atol=1e-9)
    np.testing.assert_allclose(run.q[0], [-0.8, -1.2, 4 * math.pi / 9, 0.0])
    assert run.cmd.shape == (201, 2) and run.weights.shape == (201, 10)
    assert not run.slip_active.any()


def test_reference_goes_through_the_message_conversions():
    arrays = reference_arrays(build_scenario({}))
    received = as_received(arrays)
    # stamps are whole nanoseconds, yaw comes back from a quaternion: equal to ~1e-9
    np.testing.assert_allclose(received['t_s'], arrays['t_s'], atol=1e-9)
    np.testing.assert_allclose(np.cos(received['yaw_rad'] - arrays['yaw_rad']), 1.0)
    # every 5 cm or closer along the 81.4 m path
    assert arrays['t_s'].size >= (5 * 10 + 4 * math.pi * 2.5) / 0.05


def test_large_slip_is_reported_lost():
    scenario = build_scenario({'duration_s': 30.0, 'controller': {'controller': 'stanley'},
                               'sim': {'slip_start_s': 2.0, 'slip_amplitude': 0.9}})
    result = evaluate(scenario, stop_when_lost=True)
    assert result.lost
    assert result.metrics['t1_s'] < 30.0


@pytest.mark.parametrize(('rate_hz', 'duration_s'), [(200.0 / 3.0, 2.0), (50.0, 2.01)])
def test_a_run_whose_period_does_not_divide_the_duration_is_not_lost(rate_hz, duration_s):
    # before, the run's last whole period (1.995 s at 66.7 Hz; 2.0 s for 2.01 s at 50 Hz)
    # counted as "ended early": every such run was reported lost
    result = evaluate(build_scenario({'duration_s': duration_s, 'control_rate_hz': rate_hz,
                                      'sim': {'slip_amplitude': 0.0}}))
    assert abs(result.run.t_s[-1] - duration_s) < 1.0 / rate_hz
    assert not result.lost and not result.row()['lost']


def test_cli_writes_the_table(tmp_path, capsys):
    config = Path(__file__).resolve().parents[1] / 'config' / 'vineyard.yaml'
    assert main(['--scenario', str(config), '--set', 'duration_s=10.0', '--sweep',
                 'controller.controller=robust_adp,pure_pursuit', '--out', str(tmp_path)]) == 0
    assert 'pure_pursuit' in capsys.readouterr().out
    assert len(json.loads((tmp_path / 'results.json').read_text())) == 2
    assert main(['--set', 'sim.slip_amplitud=0.2']) == 2
    assert 'sim.slip_amplitud' in capsys.readouterr().err


@pytest.mark.parametrize('controller', ['robust_adp', 'frozen_adp', 'pure_pursuit', 'stanley'])
def test_every_controller_tracks_the_default_start(controller):
    scenario = build_scenario({'duration_s': 20.0, 'controller': {'controller': controller}})
    result = evaluate(scenario)
    assert not result.lost
    assert result.metrics['errors']['cross_track']['rmse'] < 0.3


def test_cli_checks_every_sweep_value_before_running(tmp_path, capsys):
    assert main(['--set', 'duration_s=1.0', '--sweep', 'sim.slip_amplitude=0.1,foo',
                 '--out', str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert 'sim.slip_amplitude' in err and '[1/' not in err  # nothing ran
    assert main(['--seeds', '1,x', '--out', str(tmp_path)]) == 2
    assert '--seeds' in capsys.readouterr().err
    assert not (tmp_path / 'results.json').exists()


def test_a_run_without_slip_reports_the_whole_run_not_a_slip_window():
    # on the landed main the whole-run errors were filed under the slip column
    result = evaluate(build_scenario({'duration_s': 20.0, 'sim': {'slip_amplitude': 0.0}}))
    row = result.row()
    assert row['error_window'] == 'whole' and 'during_slip' not in result.metrics['windows']
    assert row['cross_track_rmse_m'] == result.metrics['errors']['cross_track']['rmse']


def test_a_robot_that_cannot_move_is_lost_not_a_success():
    # speed limited to ~0: on the landed main this standstill was 'lost = False'
    result = evaluate(build_scenario({'duration_s': 30.0, 'vehicle': {'speed_max_m_s': 0.001},
                                      'sim': {'slip_amplitude': 0.0}}))
    row = result.row()
    assert row['stalled'] and not row['completed'] and row['progress'] < 0.05
    assert result.lost


def test_results_rows_carry_the_slip_window_smoothness(tmp_path):
    from adp_tracker.analysis.smoothness import HEADLINE_SMOOTHNESS, smoothness_metrics

    result = evaluate(build_scenario(SHORT))
    row = result.row()
    run = result.run
    direct = smoothness_metrics(run.cmd_t_s, run.cmd, 5.0, 30.0)
    assert row['error_window'] == 'during_slip'
    for key in HEADLINE_SMOOTHNESS[:-1]:
        assert row[key] == pytest.approx(direct[key]), key
    assert row['dv_step_p95_m_s'] > 0.0 and row['steer_rate_sign_changes_per_s'] > 0.0
    assert 0.0 < row['jerk_robot_rms_m_s3'] < math.inf     # batch states are ground truth
    md = write_table([result], tmp_path).read_text()
    assert 'dv_step_p50_m_s' in md and 'steer_rate_tv_rad_s2' in md


def test_cli_figures_only_on_demand(tmp_path):
    """No figures by default; --figures renders each run's (a sweep: one folder per run)."""
    plain, single, swept = tmp_path / 'plain', tmp_path / 'single', tmp_path / 'swept'
    assert main(['--set', 'duration_s=4.0', '--out', str(plain), '--jobs', '1']) == 0
    assert (plain / 'results.json').exists() and not (plain / 'figures').exists()
    assert main(['--set', 'duration_s=4.0', '--out', str(single), '--jobs', '1',
                 '--figures']) == 0
    assert (single / 'figures' / 'fig4a_trajectory.png').exists()
    assert main(['--set', 'duration_s=4.0', '--sweep', 'sim.slip_amplitude=0.1,0.2',
                 '--out', str(swept), '--jobs', '1', '--figures', '--no-plots']) == 0
    for n in (1, 2):
        assert (swept / 'figures' / f'run_{n}' / 'fig5_path_errors.png').exists()


def test_batch_cli_help_imports_no_controller_or_plotting():
    """`batch --help` answers without importing the runs' modules (scipy) or matplotlib."""
    import subprocess
    import sys

    code = ('import sys\nfrom adp_tracker.runs import batch_cli\n'
            'try:\n    batch_cli.main(["--help"])\nexcept SystemExit:\n    pass\n'
            'print(sorted(m for m in ("scipy", "matplotlib", "adp_tracker.controllers") '
            'if m in sys.modules))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True, cwd=Path(__file__).resolve().parents[1]).stdout
    assert out.strip().splitlines()[-1] == '[]'


def test_a_run_without_slip_that_leaves_the_path_is_lost():
    # a steering that turns a fifth of what it is told: 1.5 m off the row, still moving.
    # Without slip this was "lost: False" (only a stall counted), however far it went
    result = evaluate(build_scenario({
        'duration_s': 30.0, 'sim': {'slip_amplitude': 0.0, 'steer_gain': 0.2},
        'controller': {'controller': 'pure_pursuit'}}))
    assert result.metrics['errors']['cross_track']['max_abs'] > 1.0
    assert not result.metrics['completion']['stalled']
    assert result.lost
