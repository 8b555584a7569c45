"""The demo in-process: bag + metrics, and the lockstep ROS run equals the batch run."""

import json
import math

import pytest

from adp_tracker.bag import read_run
from adp_tracker.runs.batch import evaluate
from adp_tracker.runs.demo import DemoError, run_demo
from adp_tracker.runs.scenario import build_scenario

SHORT = {'duration_s': 24.0, 'sim': {'slip_start_s': 8.0, 'slip_stop_s': 24.0}}


def test_demo_writes_bag_metrics_and_equals_the_batch_run(ros_context, tmp_path):
    scenario = build_scenario(SHORT)
    metrics = run_demo(scenario, tmp_path / 'out', plots=False, context=ros_context,
                       progress=False)
    out = tmp_path / 'out'
    assert (out / 'bag' / 'metadata.yaml').is_file()
    assert json.loads((out / 'metrics.json').read_text())['errors']['cross_track']
    run = read_run(out / 'bag')
    assert run.t_s.size == scenario.n_steps + 1
    assert run.weights.shape[1] == 10 and not run.missing
    batch = evaluate(scenario).metrics
    for window in ('whole', 'before_slip', 'during_slip'):
        ros_errors = metrics['windows'][window]['errors']
        for name, values in batch['windows'][window]['errors'].items():
            for metric, expected in values.items():
                got = ros_errors[name][metric]
                if isinstance(expected, float) and math.isfinite(expected):
                    assert got == pytest.approx(expected, rel=1e-6, abs=1e-9), \
                        (window, name, metric)


def test_demo_refuses_an_existing_bag(ros_context, tmp_path):
    (tmp_path / 'bag').mkdir()
    with pytest.raises(DemoError, match='exists'):
        run_demo(build_scenario(SHORT), tmp_path, context=ros_context, progress=False)


def test_demo_command_line_refuses_bad_input_with_exit_2(tmp_path, capfd):
    from adp_tracker.runs.demo import main
    bad = tmp_path / 'bad.yaml'
    bad.write_text('scenario:\n  sim:\n    slip_amplitud: 0.3\n')
    assert main(['--scenario', str(bad), '--out', str(tmp_path / 'a')]) == 2
    assert 'sim.slip_amplitud' in capfd.readouterr().err
    assert main(['--scenario', str(tmp_path / 'missing.yaml')]) == 2
    assert 'not found' in capfd.readouterr().err
    # outside the simulator's range
    assert main(['--set', 'vehicle.wheelbase_m=25.0',
                 '--set', 'duration_s=1.0', '--out', str(tmp_path / 'b'), '--no-plots']) == 2
    assert 'wheelbase_m' in capfd.readouterr().err


def test_demo_errors_are_one_line_with_exit_2(tmp_path, capfd):
    from adp_tracker.runs.demo import main
    a_file = tmp_path / 'a_file'
    a_file.write_text('')
    # on the landed main: a NotADirectoryError traceback
    assert main(['--out', str(a_file / 'run'), '--set', 'duration_s=1.0', '--no-plots']) == 2
    assert 'cannot create the directory' in capfd.readouterr().err
    # the paper's scenario has no limits: refused unless the scenario asks for unbounded
    # commands (config/paper.yaml does itself)
    assert main(['--scenario', 'config/paper.yaml', '--set', 'duration_s=0.1',
                 '--set', 'unbounded_commands=false', '--out', str(tmp_path / 'p'),
                 '--no-plots']) == 2
    assert 'unbounded_commands: true' in capfd.readouterr().err


@pytest.mark.parametrize('controller', ['paper_adp', 'robust_adp'])
def test_the_paper_scenario_gives_the_same_states_in_the_demo_and_in_batch(
        ros_context, tmp_path, controller):
    """config/paper.yaml (no limits: it sets unbounded_commands itself) runs in both."""
    import numpy as np

    from adp_tracker.runs.batch import run_scenario
    from adp_tracker.runs.scenario import default_scenario_file, load_scenario

    scenario = load_scenario([default_scenario_file('paper.yaml')], {
        'duration_s': 0.4, 'controller.controller': controller})
    assert scenario.unbounded_commands
    metrics = run_demo(scenario, tmp_path / 'out', plots=False, context=ros_context,
                       progress=False)
    ros = read_run(tmp_path / 'out' / 'bag', split=False)
    batch = run_scenario(scenario)
    n = min(ros.t_s.size, batch.t_s.size)
    assert n >= 10, (ros.t_s.size, batch.t_s.size, metrics['demo'])
    np.testing.assert_allclose(ros.t_s[:n], batch.t_s[:n], rtol=0, atol=1e-9)
    diff = ros.q[:n] - batch.q[:n]
    diff[:, 2] = np.remainder(diff[:, 2] + np.pi, 2 * np.pi) - np.pi  # the bag's θ is unwrapped
    assert np.all(np.abs(diff) <= 1e-6 * (1.0 + np.abs(batch.q[:n]))), diff


def test_a_path_following_demo_is_analysed_against_the_point_the_controller_tracked(
        ros_context, tmp_path):
    """A path-following demo's bag is measured against the point the controller tracked.

    tracking_error carries reference_s_m (at monitor_rate_hz); the along-track error equals
    the batch run's, which records the point at every step.
    """
    scenario = build_scenario({**SHORT, 'tracking_mode': 'path'})
    metrics = run_demo(scenario, tmp_path / 'out', plots=False, context=ros_context,
                       progress=False)
    assert metrics['tracking_mode'] == 'path'
    run = read_run(tmp_path / 'out' / 'bag')
    assert run.tracking_mode == 'path' and run.reference_s_m is not None
    batch = evaluate(scenario).metrics
    for window in ('whole', 'during_slip'):
        ros_errors = metrics['windows'][window]['errors']
        for name in ('along_track', 'cross_track'):
            expected = batch['windows'][window]['errors'][name]['rmse']
            # the bag has the reference point at 10 Hz, the batch at every step: linear
            # between samples (exact on the straights, 0.1 mm off in the join; a
            # sample-and-hold bag would be 16 mm off during slip)
            assert ros_errors[name]['rmse'] == pytest.approx(expected, abs=3e-4), (window, name)
