"""A bag spanning a restart (issue 12, item 4): found, split into runs, said (no rclpy).

The old reader spliced the runs into one (state stamps of both runs sorted together, the
state jumping between them; the only warning "2 paths recorded").
"""

from __future__ import annotations

import json
from pathlib import Path

import bag_messages as bm
import numpy as np
import pytest

from adp_tracker.analysis import report as analysis
from adp_tracker.bag import BagWriter, read_run, read_runs
from adp_tracker.bag.restarts import find_restarts
from adp_tracker.core import interfaces as itf
from adp_tracker.core.rundata import RunData
from adp_tracker.runs import batch
from adp_tracker.runs import scenario as scenario_mod


@pytest.fixture(scope='module')
def two_runs() -> tuple[RunData, RunData]:
    """A 12 s run and, after the restart, an 8 s run from another start pose."""
    scenario = scenario_mod.load_scenario([scenario_mod.default_scenario_file()],
                                          {'duration_s': 12.0, 'sim.slip_start_s': 6.0})
    first = batch.run_scenario(scenario)
    second = batch.run_scenario(scenario.with_overrides({'duration_s': 8.0,
                                                         'sim.initial_x_m': -0.5}))
    return first, second


def metrics_of(bag: Path, out: Path, *options: str) -> dict:
    assert analysis.main([str(bag), '--out', str(out), '--no-plots', *options]) == 0
    return json.loads((out / 'metrics.json').read_text())


def same_errors(a: dict, b: dict) -> None:
    assert a['n_samples'] == b['n_samples']
    for name, metrics in b['errors'].items():
        for key, value in metrics.items():
            np.testing.assert_allclose(a['errors'][name][key], value, rtol=1e-12, atol=1e-12,
                                       err_msg=f'{name} {key}')


@pytest.mark.parametrize('log_clock', ['sim', 'wall'])
def test_restart_splits_the_bag_and_each_run_is_analysed_as_recorded_alone(
        two_runs: tuple[RunData, RunData], tmp_path: Path, log_clock: str,
        capsys: pytest.CaptureFixture) -> None:
    """'sim': the recorder's clock restarts with the simulator; 'wall': it runs on."""
    first, second = two_runs
    bag = bm.write_runs([first, second], tmp_path / 'both', log_clock=log_clock)
    alone = [metrics_of(bm.write_run(r, tmp_path / f'alone{i}'), tmp_path / f'a{i}')
             for i, r in enumerate(two_runs)]
    capsys.readouterr()
    last = metrics_of(bag, tmp_path / 'last')                # default: the last run
    printed = capsys.readouterr().out
    assert 'the bag holds 2 runs' in printed and 'time went back 12.000 s' in printed
    same_errors(last, alone[1])
    assert last['run'] == {'index': 2, 'of': 2, 'restarts': [
        'restart between t = 12.000 s and t = 0.000 s (the state time went back 12.000 s)']}
    assert any('the bag holds 2 runs' in w for w in last['warnings'])
    assert analysis.main([str(bag), '--out', str(tmp_path / 'all'), '--no-plots', '--run',
                          'all']) == 0
    index = json.loads((tmp_path / 'all' / 'runs.json').read_text())
    assert [r['n_samples'] for r in index['runs']] == [first.t_s.size, second.t_s.size]
    for i in range(2):
        same_errors(json.loads((tmp_path / 'all' / f'run_{i + 1}' / 'metrics.json')
                               .read_text()), alone[i])
    same_errors(metrics_of(bag, tmp_path / 'one', '--run', '1'), alone[0])
    spliced = read_run(bag, split=False)    # what the old reader did: one run of both
    n2 = second.t_s.size
    np.testing.assert_allclose(spliced.q[:n2, :2], second.q[:, :2], atol=1e-9)
    np.testing.assert_allclose(spliced.q[n2:, :2], first.q[n2:, :2], atol=1e-9)


def test_a_restart_without_a_new_path_keeps_the_path_in_force(
        two_runs: tuple[RunData, RunData], tmp_path: Path) -> None:
    first, second = two_runs
    no_path = RunData(t_s=second.t_s, q=second.q, cmd_t_s=second.cmd_t_s, cmd=second.cmd)
    runs = read_runs(bm.write_runs([first, no_path], tmp_path / 'b')).runs
    assert runs[1].path is runs[0].path_versions[-1].path
    assert any('none published in run 2' in n for n in runs[1].notes)


def test_new_path_published_before_the_restarted_odometry_goes_to_the_new_run(
        two_runs: tuple[RunData, RunData], tmp_path: Path) -> None:
    """The restarted reference node publishes before the simulator's first odometry."""
    first, second = two_runs
    bag = tmp_path / 'order'
    shifted = second.path.to_arrays(0.05)                     # type: ignore[union-attr]
    shifted = {**shifted, 'x_m': shifted['x_m'] + 1.0}
    with BagWriter(bag) as writer:
        for t, q in zip(first.t_s, first.q, strict=True):
            writer.write_msg(itf.TOPIC_GROUND_TRUTH, int(round(t * 1e9)),
                             bm.odometry_msg(t, *q[:3]))
        writer.write_msg(itf.TOPIC_REFERENCE_PATH, 0, bm.path_msg(0.0, shifted))
        for t, q in zip(second.t_s, second.q, strict=True):
            writer.write_msg(itf.TOPIC_GROUND_TRUTH, int(round(t * 1e9)) + 1000,
                             bm.odometry_msg(t, *q[:3]))
    runs = read_runs(bag).runs
    assert runs[0].path is None and runs[1].path is not None
    assert runs[1].path.point_s(0.0)[0] == pytest.approx(shifted['x_m'][0])


def test_a_jump_beyond_physics_is_a_restart_and_an_outlier_is_not(tmp_path: Path) -> None:
    t = np.arange(0, 10.0, 0.02)
    x, y = 0.5 * t, np.zeros_like(t)
    seq, log = np.arange(t.size), (t * 1e9).astype(np.int64)
    teleport = x.copy()
    teleport[300:] -= 2.0                          # put back 2 m within 20 ms, and staying
    split = find_restarts(t, teleport, y, seq, log)
    assert len(split.restarts) == 1 and 'jumped 1.990 m' in split.restarts[0].reason
    assert split.restarts[0].t_after_s == pytest.approx(t[300])
    # 0.18 m in 20 ms with time going on (9 m/s), and staying: beyond physics but small, as
    # a localization correction is: reported, kept in one run unless asked otherwise
    jumped = x.copy()
    jumped[300:] += 0.18
    split = find_restarts(t, jumped, y, seq, log)
    assert split.restarts == () and 'jump(s) beyond physics but under 0.5 m' in split.notes[0]
    split = find_restarts(t, jumped, y, seq, log, restart_jump_m=0.15)
    assert len(split.restarts) == 1 and 'jumped 0.190 m' in split.restarts[0].reason
    outlier = x.copy()
    outlier[200:202] += 0.5                                   # two samples off, then back
    split = find_restarts(t, outlier, y, seq, log)
    assert split.restarts == () and 'outliers' in split.notes[0]
    noisy = x + np.random.default_rng(3).normal(0.0, 0.01, t.size)   # 1 cm odometry noise
    assert find_restarts(t, noisy, y, np.arange(t.size), t.astype(np.int64)).restarts == ()
    back = np.concatenate([t[:100], t[100:] - 1.5])          # 1.5 s back: a restart
    assert len(find_restarts(back, x, y, np.arange(t.size), t.astype(np.int64)).restarts) == 1
    late = t.copy()
    late[[50, 51]] = late[[51, 50]]                           # reordered messages: not one
    assert find_restarts(late, x, y, np.arange(t.size), t.astype(np.int64)).restarts == ()


def test_jump_restart_in_a_bag_and_max_speed(tmp_path: Path) -> None:
    t = np.arange(0, 6.0, 0.02)
    q = np.column_stack([0.5 * t, np.zeros_like(t), np.zeros_like(t), np.zeros_like(t)])
    q[150:, 0] += 3.0                                         # 3 m in 20 ms
    bag = bm.write_run(RunData(t_s=t, q=q), tmp_path / 'jump')
    assert [r.t_s.size for r in read_runs(bag).runs] == [150, 150]
    assert len(read_runs(bag, max_speed_m_s=200.0).runs) == 1  # a robot that fast: one run
    assert len(read_runs(bag, restart_jump_m=5.0).runs) == 1
    assert len(read_runs(bag, split=False).runs) == 1
