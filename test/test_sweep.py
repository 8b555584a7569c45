"""Sweeps: any field (lists too), seed ranges, keys listing, statistics, pool and Dask (no ROS)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from adp_tracker.controllers import riccati_warm_start
from adp_tracker.runs import batch_cli
from adp_tracker.runs import sweep as sweeps
from adp_tracker.runs.scenario import ScenarioError, load_scenario

CONFIG = Path(__file__).resolve().parents[1] / 'config'
SHORT = {'duration_s': 6.0, 'sim.slip_start_s': 2.0}


def short_scenario(**extra: object):
    return load_scenario([CONFIG / 'vineyard.yaml'], {**SHORT, **extra})


def metrics_of(results):
    return [json.dumps(r.metrics, sort_keys=True, default=str) for r in results]


def test_a_list_field_can_be_swept_and_errors_name_the_sweep():
    w0 = [float(v) for v in riccati_warm_start(short_scenario().controller_config())]
    key, values = sweeps.parse_axis(f'controller.critic.w0=[{w0}, {[2 * v for v in w0]}]')
    assert key == 'controller.critic.w0' and values == [w0, [2 * v for v in w0]]
    specs = sweeps.sweep_specs(short_scenario(), {key: values})
    assert specs[1].scenario.controller['critic.w0'] == tuple(2 * v for v in w0)
    # on the landed main this failed with a message that named --set
    with pytest.raises(ScenarioError, match='--sweep'):
        sweeps.parse_axis('controller.critic.w0=[1,2')
    with pytest.raises(ScenarioError, match='sweep point'):
        sweeps.sweep_specs(short_scenario(), {'controller.critic.w0': [[1.0, 2.0]]})
    assert sweeps.parse_axis('sim.slip_amplitude=0.1,0.2') == ('sim.slip_amplitude', [0.1, 0.2])


def test_seed_ranges():
    assert sweeps.parse_seeds('0:5') == [0, 1, 2, 3, 4]
    assert sweeps.parse_seeds('2:10:4') == [2, 6]
    assert sweeps.parse_seeds('3,1') == [3, 1]
    for bad in ('a:b', '5:5', '1:9:0', '-1,2', ''):
        with pytest.raises(ScenarioError, match='--seeds'):
            sweeps.parse_seeds(bad)


def test_list_keys_names_every_section_with_defaults_and_units(capsys):
    assert batch_cli.main(['--list-keys']) == 0
    text = capsys.readouterr().out
    for key in ('vehicle.wheelbase_m', 'sim.slip_amplitude', 'path.waypoints_file',
                'controller.critic.eta', 'controller.model.wheelbase_m', 'duration_s'):
        assert key in text, key
    line = next(li for li in text.splitlines() if li.startswith('vehicle.wheelbase_m'))
    assert '0.8' in line and ' m' in line
    units = {li.split()[0]: li for li in text.splitlines()}
    # the drift's σ per √m was listed in metres (the name's last suffix)
    assert 'rad/√m' in units['sim.drift_heading_rad_per_sqrt_m']
    assert 'm/√m' in units['sim.drift_position_m_per_sqrt_m']
    assert 'm/s' in units['sim.slip_amplitude'] and 'rad' in units['sim.slip_amplitude']


def test_group_statistics_match_a_hand_computation():
    specs = sweeps.sweep_specs(short_scenario(), {'sim.noise_seed': [0, 1, 2]})
    results = sweeps.run_specs(specs)
    rmse = [r.row()['cross_track_rmse_m'] for r in results]
    (stats,) = sweeps.group_stats(results)
    mean = sum(rmse) / 3
    std = math.sqrt(sum((v - mean) ** 2 for v in rmse) / 2)
    assert stats['n'] == 3
    assert stats['cross_track_rmse_m_mean'] == pytest.approx(mean, rel=1e-12)
    assert stats['cross_track_rmse_m_std'] == pytest.approx(std, rel=1e-12)
    # Student t, 2 degrees of freedom: t(0.975) = 4.302653
    assert stats['cross_track_rmse_m_ci95'] == pytest.approx(4.302653 * std / math.sqrt(3),
                                                                  rel=1e-6)
    assert std > 0.0  # the seeds do differ


def test_the_pool_gives_the_serial_results(tmp_path):
    specs = sweeps.sweep_specs(short_scenario(), {'sim.slip_amplitude': [0.1, 0.3],
                                                  'sim.noise_seed': [0, 1]})
    serial = sweeps.run_specs(specs, jobs=1)
    pooled = sweeps.run_specs(specs, jobs=2)
    assert [r.label for r in pooled] == [s.label for s in specs]
    assert metrics_of(pooled) == metrics_of(serial)


def test_pool_workers_run_single_threaded_blas():
    """Pool workers get OPENBLAS/OMP/MKL_NUM_THREADS=1 unless the user set one.

    A worker's BLAS threads spin on the core another worker needs (the 2-core speed-up was
    1.58x). In a fresh interpreter: the forkserver keeps the environment it was started with.
    """
    import os  # noqa: PLC0415
    import subprocess  # noqa: PLC0415
    import sys  # noqa: PLC0415

    script = (
        'import json, os\n'
        'from adp_tracker.runs import sweep\n'
        'with sweep.process_pool(1) as pool:\n'
        '    seen = {n: pool.submit(os.getenv, n).result() for n in sweep.SINGLE_THREAD_ENV}\n'
        'print(json.dumps([seen, os.getenv("OPENBLAS_NUM_THREADS")]))\n')
    env = {k: v for k, v in os.environ.items() if k not in sweeps.SINGLE_THREAD_ENV}
    env['MKL_NUM_THREADS'] = '3'                              # the user's choice is kept
    env['PYTHONPATH'] = str(CONFIG.parent) + os.pathsep + env.get('PYTHONPATH', '')
    out = subprocess.run([sys.executable, '-c', script], env=env, capture_output=True,
                         text=True, timeout=120, check=True)
    seen, parent_after = json.loads(out.stdout.strip().splitlines()[-1])
    assert seen == {'OPENBLAS_NUM_THREADS': '1', 'OMP_NUM_THREADS': '1', 'MKL_NUM_THREADS': '3'}
    assert parent_after is None                           # this process's environment restored


def test_dask_gives_the_serial_results():
    distributed = pytest.importorskip('dask.distributed')
    specs = sweeps.sweep_specs(short_scenario(), {'sim.slip_amplitude': [0.1, 0.3]})
    serial = sweeps.run_specs(specs, jobs=1)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  protocol='tcp', host='127.0.0.1',
                                  dashboard_address=None) as cluster:
        address = cluster.scheduler_address.removeprefix('tcp://')
        on_dask = sweeps.run_specs(specs, executor=f'dask://{address}')
    assert metrics_of(on_dask) == metrics_of(serial)


def test_a_missing_scheduler_is_one_clear_error():
    pytest.importorskip('dask.distributed')
    specs = sweeps.sweep_specs(short_scenario(), {})
    with pytest.raises(ScenarioError, match='dask://127.0.0.1:9'):
        sweeps.run_specs(specs, executor='dask://127.0.0.1:9', connect_timeout_s=1.0)
    with pytest.raises(ScenarioError, match='expected dask://HOST:PORT'):
        sweeps.run_specs(specs, executor='tcp://x')


def test_the_command_line_writes_results_statistics_and_a_plot(tmp_path, capsys):
    out = tmp_path / 'sweep'
    code = batch_cli.main(['--scenario', str(CONFIG / 'vineyard.yaml'), '--set', 'duration_s=4.0',
                       '--set', 'sim.slip_start_s=1.0', '--sweep', 'sim.slip_amplitude=0.1,0.2',
                       '--seeds', '0:2', '--jobs', '1', '--out', str(out)])
    assert code == 0
    rows = json.loads((out / 'results.json').read_text())
    assert len(rows) == 4
    stats = json.loads((out / 'stats.json').read_text())
    assert [s['n'] for s in stats] == [2, 2]
    assert (out / 'sweep.png').stat().st_size > 1000
    assert 'mean and 95 % interval' in (out / 'stats.md').read_text()


def test_the_batch_command_line_loads_single_threaded_blas():
    """`batch` imports numpy and scipy under single_thread_env: one thread, not OpenBLAS's.

    A fresh interpreter (the libraries read the variables when they load); the user's own
    setting is kept and the environment is as before afterwards.
    """
    import os  # noqa: PLC0415
    import subprocess  # noqa: PLC0415
    import sys  # noqa: PLC0415

    script = (
        'import json, os, sys\n'
        'from adp_tracker.runs import batch_cli\n'
        'batch_cli.main(["--list-keys"])\n'
        'print(json.dumps(["scipy.linalg" in sys.modules, len(os.listdir("/proc/self/task")),'
        ' os.getenv("OMP_NUM_THREADS"), os.getenv("MKL_NUM_THREADS")]))\n')
    env = {k: v for k, v in os.environ.items() if k not in sweeps.SINGLE_THREAD_ENV}
    env['MKL_NUM_THREADS'] = '3'
    env['PYTHONPATH'] = str(CONFIG.parent) + os.pathsep + env.get('PYTHONPATH', '')
    out = subprocess.run([sys.executable, '-c', script], env=env, capture_output=True,
                         text=True, timeout=120, check=True)
    loaded, threads, omp_after, mkl_after = json.loads(out.stdout.strip().splitlines()[-1])
    assert loaded
    assert threads == 1                       # no BLAS worker threads (OpenBLAS starts them)
    assert (omp_after, mkl_after) == (None, '3')
