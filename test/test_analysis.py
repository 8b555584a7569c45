"""analysis: a synthetic closed-loop run through a bag → metrics files and figures (no rclpy)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

from bag_messages import run_without_rclpy, write_run
import numpy as np
import pytest

from adp_tracker import path as path_mod
from adp_tracker.analysis import report as analysis
from adp_tracker.analysis.metrics import METRIC_NAMES
from adp_tracker.bag import BagWriter, read_run
from adp_tracker.core.rundata import RunData

PNG_MAGIC = b'\x89PNG\r\n\x1a\n'


def closed_loop_run(t_end_s: float = 60.0, dt_s: float = 0.02, slip_m_s: float = 0.2,
                    slip_on_s: float = 20.0, wheelbase_m: float = 0.8) -> RunData:
    """A run with realistic errors: Eq. 1 (Euler) under a simple feedback on the vineyard path.

    A lateral slip (to the right of the heading) acts from ``slip_on_s``.
    """
    ref_path = path_mod.vineyard_path(path_mod.VineyardConfig(), wheelbase_m=wheelbase_m)
    x, y, th, de = -0.8, -1.2, 4.0 * math.pi / 9.0, 0.0
    t = np.arange(int(round(t_end_s / dt_s)) + 1) * dt_s
    q, cmd = np.zeros((t.size, 4)), np.zeros((t.size, 2))
    s_hint = None
    for i, ti in enumerate(t):
        q[i] = x, y, th, de
        ref = ref_path.sample(float(ti))
        proj = ref_path.project(x, y, th, s_hint_m=s_hint)
        s_hint = proj.s_m
        v = min(1.0, max(0.0, ref.speed_m_s - 0.5 * (proj.s_m - ref.s_m)))
        de_des = math.atan(wheelbase_m * proj.curvature_1_m) - proj.cross_track_m \
            - 1.5 * proj.heading_error_rad
        rate = max(-1.0, min(1.0, (max(-0.6, min(0.6, de_des)) - de) / 0.1))
        cmd[i] = v, rate
        slip = slip_m_s if ti >= slip_on_s else 0.0
        x += dt_s * (v * math.cos(th) + slip * math.sin(th))
        y += dt_s * (v * math.sin(th) - slip * math.cos(th))
        th += dt_s * v * math.tan(de) / wheelbase_m
        de += dt_s * rate
    tw = t[::5]
    return RunData(t_s=t, q=q, path=ref_path, slip_t_s=t, slip_active=t >= slip_on_s,
                   cmd_t_s=t, cmd=cmd, weights_t_s=tw,
                   weights=np.column_stack([np.tanh(tw / 10.0), np.exp(-tw / 20.0)]),
                   weight_labels=('w1', 'w2'), source='synthetic closed loop')


@pytest.fixture(scope='module')
def run() -> RunData:
    return closed_loop_run()


@pytest.fixture(scope='module')
def bag(run: RunData, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_run(run, tmp_path_factory.mktemp('bags') / 'loop')


def finite_tree(tree: object) -> bool:
    if isinstance(tree, dict):
        return all(finite_tree(v) for v in tree.values())
    if isinstance(tree, list):
        return all(finite_tree(v) for v in tree)
    return not isinstance(tree, float) or math.isfinite(tree)


def test_cli_on_a_bag_writes_metrics_and_figures(bag: Path, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / 'out'
    assert analysis.main([str(bag), '--out', str(out), '--window', '30', '40']) == 0
    printed = capsys.readouterr().out
    assert '| error | RMSE | IE | IAE | ITAE | ISE | ITSE |' in printed
    metrics = json.loads((out / 'metrics.json').read_text())
    assert set(metrics['windows']) == {'whole', 'before_slip', 'during_slip', 'window_30_40'}
    assert metrics['missing'] == [] and metrics['warnings'] == []
    for name in ('e_x', 'e_y', 'e_theta', 'e_delta', 'cross_track', 'along_track'):
        assert set(METRIC_NAMES) <= set(metrics['errors'][name])
    assert finite_tree(metrics['windows']) and finite_tree(metrics['errors'])
    assert metrics['effort']['int_v2'] > 0.0
    # the run is tracked: bounded errors, no row jumps in the projection
    during = metrics['windows']['during_slip']['errors']
    assert 0.05 < during['cross_track']['max_abs'] < 1.0
    assert metrics['errors']['along_track']['max_abs'] < 1.5
    figures = sorted(p.name for p in (out / 'figures').glob('*.png'))
    assert figures == ['commands.png', 'fig4a_trajectory.png', 'fig4b-e_errors.png',
                       'fig5_path_errors.png', 'fig6_metrics.png', 'fig7_weights.png']
    for png in (out / 'figures').glob('*.png'):
        assert png.read_bytes()[:8] == PNG_MAGIC and png.stat().st_size > 10_000
    table = (out / 'metrics.md').read_text()
    assert '| e_x |' in table and '## during slip' in table
    with (out / 'metrics.csv').open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 * 7
    row = next(r for r in rows if r['window'] == 'whole' and r['error'] == 'e_x')
    assert float(row['itae']) == pytest.approx(metrics['errors']['e_x']['itae'])


def test_batch_path_matches_the_bag_path(run: RunData, bag: Path, tmp_path: Path) -> None:
    direct = analysis.analyze_run(run, tmp_path / 'direct', plots=False, quiet=True)
    via_bag = analysis.analyze_run(read_run(bag), tmp_path / 'bag', plots=False,
                                   quiet=True)
    for name in ('e_x', 'e_y', 'e_theta', 'e_delta'):     # state errors: same q and q_d(t)
        for key in METRIC_NAMES:
            assert via_bag['errors'][name][key] == pytest.approx(
                direct['errors'][name][key], rel=1e-3, abs=1e-4), (name, key)
    # path-frame errors go through the recorded (sampled) path: close, not identical
    assert via_bag['errors']['cross_track']['iae'] == pytest.approx(
        direct['errors']['cross_track']['iae'], rel=1e-2)
    assert not (tmp_path / 'direct' / 'figures').exists()


def test_compare_overlays_runs(run: RunData, bag: Path, tmp_path: Path) -> None:
    other = write_run(closed_loop_run(t_end_s=30.0, slip_m_s=0.3), tmp_path / 'other')
    out = tmp_path / 'cmp'
    assert analysis.main([str(bag), '--out', str(out), '--compare', str(other)]) == 0
    assert (out / 'figures' / 'fig8_compare.png').read_bytes()[:8] == PNG_MAGIC


def test_bag_without_path_gives_the_raw_trajectory(tmp_path: Path) -> None:
    base = closed_loop_run(t_end_s=10.0)
    run = RunData(t_s=base.t_s, q=base.q, cmd_t_s=base.cmd_t_s, cmd=base.cmd)
    bag = write_run(run, tmp_path / 'nopath')
    out = tmp_path / 'out'
    assert analysis.main([str(bag), '--out', str(out)]) == 0
    metrics = json.loads((out / 'metrics.json').read_text())
    assert metrics['errors'] == {}
    assert 'reference_path' in metrics['missing']
    assert [p.name for p in (out / 'figures').glob('fig4a*')] == ['fig4a_trajectory.png']
    assert 'No tracking errors' in (out / 'metrics.md').read_text()


def test_nan_metrics_become_null_in_json(tmp_path: Path) -> None:
    base = closed_loop_run(t_end_s=5.0)
    q = base.q.copy()
    q[:, 3] = np.nan                                  # no steering angle known
    run = RunData(t_s=base.t_s, q=q, path=base.path, missing=('joint_states',))
    metrics = analysis.analyze_run(run, tmp_path, plots=False, quiet=True)
    assert math.isnan(metrics['errors']['e_delta']['rmse'])
    saved = json.loads((tmp_path / 'metrics.json').read_text())
    assert saved['errors']['e_delta']['rmse'] is None
    assert saved['errors']['e_x']['rmse'] is not None


def test_cli_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert analysis.main([str(tmp_path / 'missing_bag')]) == 2
    assert 'does not exist' in capsys.readouterr().err
    empty = tmp_path / 'empty'
    with BagWriter(empty):
        pass
    assert analysis.main([str(empty)]) == 2
    assert 'no messages' in capsys.readouterr().err
    assert analysis.main([str(empty), '--window', '5', '1']) == 2
    assert 'T0 <= T1' in capsys.readouterr().err


def test_truncated_bag_analysed_with_a_warning_or_refused(bag: Path, tmp_path: Path,
                                                          capsys: pytest.CaptureFixture) -> None:
    cut = tmp_path / 'cut'
    cut.mkdir()
    data = (bag / 'loop.mcap').read_bytes()
    (cut / 'cut.mcap').write_bytes(data[:len(data) // 2])
    out = tmp_path / 'out'
    assert analysis.main([str(cut), '--out', str(out), '--no-plots']) == 0
    assert 'warning' in capsys.readouterr().out
    metrics = json.loads((out / 'metrics.json').read_text())
    assert any('truncated' in w or 'footer' in w for w in metrics['warnings'])
    assert 0 < metrics['n_samples'] < 3001
    assert analysis.main([str(cut), '--strict', '--no-plots', '--out', str(out)]) == 2


def test_strict_accepts_a_whole_bag_whatever_its_warnings_say(bag: Path, tmp_path: Path,
                                                             capsys: pytest.CaptureFixture
                                                             ) -> None:
    """--strict goes by warning codes: 'truncated' in a warning's text is no reason."""
    whole = tmp_path / 'truncated_looking'           # a complete file, no metadata.yaml
    whole.mkdir()
    (whole / 'x.mcap').write_bytes((bag / 'loop.mcap').read_bytes())
    out = tmp_path / 'out'
    assert analysis.main([str(whole), '--strict', '--no-plots', '--out', str(out)]) == 0
    warnings = json.loads((out / 'metrics.json').read_text())['warnings']
    assert len(warnings) == 1 and 'truncated_looking' in warnings[0]


def test_analysis_runs_without_rclpy(bag: Path, tmp_path: Path) -> None:
    run_without_rclpy('from adp_tracker.analysis import report as analysis\n'
                      f"assert analysis.main([{str(bag)!r}, '--out', {str(tmp_path / 'o')!r}, "
                      "'--no-plots']) == 0\n")
    assert (tmp_path / 'o' / 'metrics.json').is_file()


def test_metrics_say_which_state_and_path_version_they_used(bag: Path, tmp_path: Path) -> None:
    metrics = analysis.analyze_run(read_run(bag), tmp_path / 'o', plots=False, quiet=True)
    assert metrics['state']['ground_truth'] is True
    assert any('ground_truth/odom' in n for n in metrics['notes'])
    (version,) = metrics['path_versions']
    assert version['index'] == 0 and version['n_samples'] == metrics['n_samples']
    assert version['label'].startswith('/reference_path #1')
    assert all(block['path_versions'] == [0] for block in metrics['windows'].values())
    saved = json.loads((tmp_path / 'o' / 'metrics.json').read_text())
    assert saved['path_versions'][0]['t_from_s'] is None        # -inf: before the first too


def test_analyze_prints_the_window_tables_and_the_smoothness_of_a_bag(
        run: RunData, bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from adp_tracker.analysis.smoothness import SMOOTHNESS_NAMES, smoothness_metrics

    out = tmp_path / 'out'
    assert analysis.main([str(bag), '--out', str(out), '--window', '30', '40',
                          '--no-plots']) == 0
    printed = capsys.readouterr().out
    metrics = json.loads((out / 'metrics.json').read_text())
    window = metrics['windows']['window_30_40']
    # on the landed main only the whole-run table was printed, --window went to metrics.md
    assert 'window 30 40: [30, 40] s\n' + analysis.markdown_table(window['errors']) in printed
    assert '| during slip | [20, 60] |' in printed and '| window 30 40 | [30, 40] |' in printed
    for name, block in metrics['windows'].items():
        assert set(SMOOTHNESS_NAMES) <= set(block['smoothness']), name
    assert metrics['smoothness'] == metrics['windows']['whole']['smoothness']
    direct = smoothness_metrics(run.cmd_t_s, run.cmd, 20.0, 60.0)
    during = metrics['windows']['during_slip']['smoothness']
    for key in ('dv_step_p50_m_s', 'dv_step_p95_m_s', 'speed_rate_rms_m_s2',
                'steer_rate_tv_rad_s2', 'steer_rate_sign_changes_per_s', 'jerk_cmd_rms_m_s3'):
        assert during[key] == pytest.approx(direct[key], rel=1e-6, abs=1e-9), key
    assert during['steer_rate_tv_rad_s2'] > 0.0
    # the bag's state is ground truth: the robot's jerk is measured
    assert metrics['state']['ground_truth'] is True
    assert during['jerk_robot_rms_m_s3'] is not None and during['jerk_robot_rms_m_s3'] >= 0.0
    assert '## command smoothness' in (out / 'metrics.md').read_text()


def test_polyline_distances_are_to_the_nearest_segment_and_its_ends():
    from adp_tracker.analysis.track_errors import polyline_distances_m

    xy = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])        # an L: along +x, then +y
    points = np.array([[1.0, 0.5], [3.0, 1.0], [2.5, -0.5], [-1.0, 0.0], [1.5, 1.5]])
    expected = [0.5, 1.0, math.hypot(0.5, 0.5), 1.0, 0.5]
    np.testing.assert_allclose(polyline_distances_m(xy, points), expected, atol=1e-12)
