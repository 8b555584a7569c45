"""Field bags (issue 17): other robots' layouts analysed like this package's own (no rclpy).

Each layout is written by rosbags' own Writer from the same run as a bag of this package's
recorder layout (bag_messages.write_run); the metrics must agree to 1e-9.
"""

from __future__ import annotations

import json
from pathlib import Path

import bag_messages as bm
import numpy as np
import pytest

from adp_tracker import path as path_mod
from adp_tracker.analysis import report as analysis
from adp_tracker.analysis.metrics import run_errors
from adp_tracker.bag import BagError, TopicMapping, read_run
from adp_tracker.core.rundata import RunData
from adp_tracker.runs import batch
from adp_tracker.runs import scenario as scenario_mod


@pytest.fixture(scope='module')
def field_run() -> RunData:
    """A 20 s closed-loop batch run (slip from 10 s), as a field robot records it."""
    scenario = scenario_mod.load_scenario([scenario_mod.default_scenario_file()],
                                          {'duration_s': 20.0, 'sim.slip_start_s': 10.0})
    run = batch.run_scenario(scenario)
    return bm.float32_commands(bm.without_extras(run))


@pytest.fixture(scope='module')
def own_metrics(field_run: RunData, tmp_path_factory: pytest.TempPathFactory) -> dict:
    """Metrics of the run recorded in this package's own layout."""
    tmp = tmp_path_factory.mktemp('own')
    bag = bm.write_run(field_run, tmp / 'own')
    return analysis.analyze_run(read_run(bag), tmp / 'out', plots=False, quiet=True)


def assert_same_metrics(got: dict, want: dict) -> None:
    """Every error metric and effort value of every window equal to 1e-9 (relative)."""
    assert got['n_samples'] == want['n_samples']
    assert set(got['windows']) == set(want['windows'])
    for wname, block in want['windows'].items():
        other = got['windows'][wname]
        assert set(other['errors']) == set(block['errors']), wname
        for ename, metrics in block['errors'].items():
            for key, value in metrics.items():
                np.testing.assert_allclose(other['errors'][ename][key], value, rtol=1e-9,
                                           atol=1e-12, err_msg=f'{wname} {ename} {key}')
        for key, value in block['effort'].items():
            np.testing.assert_allclose(other['effort'][key], value, rtol=1e-9, atol=1e-12,
                                       err_msg=f'{wname} effort {key}')


def analyse_cli(bag: Path, out: Path, *options: str) -> dict:
    assert analysis.main([str(bag), '--out', str(out), '--no-plots', *options]) == 0
    return json.loads((out / 'metrics.json').read_text())


def test_nav2_sqlite_bag_with_twist_stamped_matches_the_own_layout(
        field_run: RunData, own_metrics: dict, tmp_path: Path,
        capsys: pytest.CaptureFixture) -> None:
    bag = bm.write_field_bag(field_run, tmp_path / 'nav2', bm.NAV2_SQLITE)
    assert list(bag.glob('*.db3')) and not list(bag.glob('*.mcap'))
    metrics = analyse_cli(bag, tmp_path / 'out')
    assert_same_metrics(metrics, own_metrics)
    printed = capsys.readouterr().out
    # the choices by type are printed: /odometry/filtered over /odom, the plan, TwistStamped
    assert 'odometry: /odometry/filtered' in printed and 'also in the bag: /odom' in printed
    assert 'path: /plan' in printed and 'geometry_msgs/msg/TwistStamped' in printed
    assert 'steering joint: front_steer_joint' in printed
    assert metrics['state']['ground_truth'] is False
    assert any('no ground truth' in n for n in metrics['notes'])
    assert 'ground_truth/odom' in metrics['missing']
    assert 'no ground truth' in (tmp_path / 'out' / 'metrics.md').read_text()


def test_named_topics_and_the_other_odometry(field_run: RunData, tmp_path: Path) -> None:
    bag = bm.write_field_bag(field_run, tmp_path / 'nav2', bm.NAV2_SQLITE)
    named = analyse_cli(bag, tmp_path / 'named', '--odom', '/odometry/filtered', '--path',
                        'plan', '--cmd', '/cmd_vel', '--steer-joint', 'front_steer_joint')
    wheel = analyse_cli(bag, tmp_path / 'wheel', '--odom', '/odom')
    assert any('(named' in n for n in named['notes'])
    # the drifting wheel odometry is another state: other errors
    assert wheel['errors']['e_x']['rmse'] > named['errors']['e_x']['rmse'] + 0.01


def test_ackermann_mcap_bag_with_the_pose_in_tf_matches_the_own_layout(
        field_run: RunData, own_metrics: dict, tmp_path: Path) -> None:
    bag = bm.write_field_bag(field_run, tmp_path / 'ack', bm.ACKERMANN_MCAP_TF)
    assert list(bag.glob('*.mcap'))
    found = analyse_cli(bag, tmp_path / 'found')           # no odometry: /tf found by itself
    named = analyse_cli(bag, tmp_path / 'named', '--pose-from-tf', 'map', 'base_link',
                        '--steer-joint', 'front_steer_joint', '--cmd', 'ackermann_cmd')
    for metrics in (found, named):
        assert_same_metrics(metrics, own_metrics)
        assert metrics['state']['ground_truth'] is False
        assert any('/tf map → base_link' in n for n in metrics['notes'])


def test_pose_composed_along_a_tf_chain(field_run: RunData, tmp_path: Path) -> None:
    """The chain map → odom (identity) → base_link gives the pose map → base_link."""
    layout = bm.FieldLayout(storage='mcap', odom_topic=None, other_odom_topic=None,
                            cmd='ackermann', cmd_topic='/ackermann_cmd',
                            tf=('map', 'odom', 'base_link'), frame='map')
    bag = bm.write_field_bag(field_run, tmp_path / 'chain', layout)
    run = read_run(bag, mapping=TopicMapping(pose_from_tf=('map', 'base_link')))
    np.testing.assert_allclose(run.q[:, :3], field_run.q[:, :3], rtol=0, atol=1e-12)
    assert any('map → odom → base_link' in n for n in run.notes)
    from_odom = read_run(bag, mapping=TopicMapping(pose_from_tf=('odom', 'base_link')))
    np.testing.assert_allclose(from_odom.q[:, :2], field_run.q[:, :2], atol=1e-12)
    inverse = read_run(bag, mapping=TopicMapping(pose_from_tf=('base_link', 'map')))
    c, s = np.cos(field_run.q[:, 2]), np.sin(field_run.q[:, 2])   # base_link → map
    np.testing.assert_allclose(inverse.q[:, 0], -c * field_run.q[:, 0] - s * field_run.q[:, 1],
                               atol=1e-9)


def test_unstamped_nav2_plans_are_versions_applied_from_their_time(
        field_run: RunData, tmp_path: Path) -> None:
    """A replanned path: each plan measures the samples after it.

    A republished plan is not a new version. The old reader refused such plans (equal pose
    stamps) or used only the last one for the whole run.
    """
    ref = field_run.path
    assert ref is not None
    a = ref.to_arrays(0.05)
    shifted = {**a, 'x_m': a['x_m'] + 0.3}                   # the replan: 0.3 m to the side
    plans = [(0.0, a), (5.0, a), (12.0, shifted), (15.0, shifted)]
    bag = bm.write_field_bag(field_run, tmp_path / 'replan', bm.NAV2_SQLITE, plans=plans)
    run = read_run(bag, speed_m_s=0.5)
    assert [round(v.t_from_s, 6) for v in run.path_versions] == [-np.inf, 12.0]
    metrics = analysis.analyze_run(run, tmp_path / 'out', plots=False, quiet=True,
                                   windows={'early': (0.0, 11.0), 'late': (13.0, 20.0)})
    assert [v['index'] for v in metrics['path_versions']] == [0, 1]
    assert metrics['windows']['early']['path_versions'] == [0]
    assert metrics['windows']['late']['path_versions'] == [1]
    assert metrics['windows']['whole']['path_versions'] == [0, 1]
    # independent check: each span against its own plan, built as path_from_arrays does
    errors = analysis.path_errors(run)
    for t_start, arrays, lo, hi in ((0.0, a, -np.inf, 12.0), (12.0, shifted, 12.0, np.inf)):
        plan = path_mod.path_from_arrays({**arrays, 't_s': np.full(arrays['x_m'].size,
                                                                   t_start)},
                                         wheelbase_m=0.8, speed_m_s=0.5, stamped=False,
                                         t_start_s=t_start)
        idx = (run.t_s >= lo) & (run.t_s < hi)
        want = run_errors(RunData(t_s=run.t_s[idx], q=run.q[idx], path=plan))
        for name, e in want.items():
            np.testing.assert_allclose(errors[name][idx], e, rtol=0, atol=1e-12, err_msg=name)
    # after the replan the robot is ~0.3 m off the new plan, before it is on the old one
    late = np.abs(errors['cross_track'][run.t_s > 14.0])
    assert np.all(late > 0.2)
    md = (tmp_path / 'out' / 'metrics.md').read_text()
    assert 'path versions' in md and '/plan #3' in md


def test_state_and_path_in_different_frames_warn(field_run: RunData, tmp_path: Path) -> None:
    bag = bm.write_field_bag(field_run, tmp_path / 'map', bm.FieldLayout(frame='map'))
    same = read_run(bag)                                  # /odometry/filtered and /plan: map
    assert not any('frame' in w for w in same.warnings), same.warnings
    wheel = read_run(bag, mapping=TopicMapping(odom='/odom'))   # /odom is in 'odom'
    assert any('frame map' in w and '--pose-from-tf map base_link' in w
               for w in wheel.warnings), wheel.warnings


def test_bad_topic_names_are_one_line_errors(field_run: RunData, tmp_path: Path,
                                            capsys: pytest.CaptureFixture) -> None:
    bag = bm.write_field_bag(field_run, tmp_path / 'nav2', bm.NAV2_SQLITE)
    cases = [(['--odom', '/nope'], 'no such topic'), (['--path', '/cmd_vel'], 'expected'),
             (['--pose-from-tf', 'map', 'map'], 'two different frames'),
             (['--pose-from-tf', 'map', 'base_link'], 'no /tf'),
             (['--run', '3'], 'expected 1..1'), (['--max-speed', '0'], 'must be > 0')]
    for options, message in cases:
        assert analysis.main([str(bag), '--no-plots', '--out', str(tmp_path / 'o'),
                              *options]) == 2, options
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1, (options, err)
    with pytest.raises(BagError, match='no such topic'):
        read_run(bag, mapping=TopicMapping(cmd='/ackermann'))


def test_an_unknown_steering_joint_leaves_delta_unknown(field_run: RunData,
                                                       tmp_path: Path) -> None:
    bag = bm.write_field_bag(field_run, tmp_path / 'nav2', bm.NAV2_SQLITE)
    run = read_run(bag, mapping=TopicMapping(steer_joint='front_wheel'))
    assert np.all(np.isnan(run.q[:, 3]))
    assert any('front_wheel is not among the joints' in n for n in run.notes)
    ok = read_run(bag)
    np.testing.assert_array_equal(ok.q[:, 3], field_run.q[:, 3])


def test_analyze_help_names_the_topic_options(capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit):
        analysis.main(['--help'])
    text = capsys.readouterr().out
    for option in ('--odom', '--path', '--cmd', '--steer-joint', '--pose-from-tf', '--run'):
        assert option in text, option
