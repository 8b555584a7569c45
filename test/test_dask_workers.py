"""A Dask cluster that cannot import adp_tracker is one line naming cause and fix (exit 2).

Workers started from a shell where the workspace was not sourced lack the package: the task
that brings them a run cannot be unpickled, and before the cluster check the sweep waited
forever (a scheduler without it gave Dask's "Error during deserialization of the task
graph"). Each cluster here listens on 127.0.0.1 only; worker processes get this process's
``sys.path`` and working directory when they start (multiprocessing spawn), so the tests start
them with both pointing away from the package.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
import json
import os
from pathlib import Path
import socket
import subprocess
import sys
import threading
from typing import Any

import pytest

from adp_tracker.runs import batch_cli
from adp_tracker.runs import sweep as sweeps
from adp_tracker.runs.scenario import ScenarioError, load_scenario

distributed = pytest.importorskip('dask.distributed')

REPO = Path(__file__).resolve().parents[1]
SCENARIO = ['--scenario', str(REPO / 'config' / 'vineyard.yaml'), '--set', 'duration_s=2.0']
#: longer than the check ever takes; a sweep still running then hangs (the old behaviour)
HANG_S = 120.0


def specs() -> list[sweeps.RunSpec]:
    scenario = load_scenario([REPO / 'config' / 'vineyard.yaml'], {'duration_s': 2.0})
    return sweeps.sweep_specs(scenario, {'sim.noise_seed': [0, 1]})


def holds_package(entry: str) -> bool:
    """Whether ``import adp_tracker`` finds it in this sys.path entry ('' is the cwd)."""
    return (Path(entry or os.getcwd()) / 'adp_tracker').exists()


@contextmanager
def local_cluster(cwd: Path, n_workers: int = 1, without_package: bool = True,
                  extra_path: Sequence[Path] = ()) -> Iterator[Any]:
    """A LocalCluster of worker processes whose sys.path lacks adp_tracker (cwd ``cwd``)."""
    saved_path, saved_cwd = list(sys.path), os.getcwd()
    if without_package:
        sys.path[:] = [p for p in sys.path if not holds_package(p)] + [str(p) for p in extra_path]
        os.chdir(cwd)
    try:   # the workers start (and copy sys.path and the cwd) before this returns
        cluster = distributed.LocalCluster(
            n_workers=n_workers, threads_per_worker=1, processes=True, protocol='tcp',
            host='127.0.0.1', dashboard_address='127.0.0.1:0', local_directory=str(cwd))
    finally:
        sys.path[:] = saved_path
        os.chdir(saved_cwd)
    with cluster:
        yield cluster


def executor_of(cluster: Any) -> str:
    return 'dask://' + cluster.scheduler_address.removeprefix('tcp://')


def within(seconds: float, call: Callable[[], Any]) -> Any:
    """``call()`` in a daemon thread: its result or exception; a failure if still running."""
    box: dict[str, Any] = {}

    def target() -> None:
        try:
            box['value'] = call()
        except BaseException as exc:  # noqa: BLE001 (re-raised in the test's thread)
            box['error'] = exc

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(seconds)
    if thread.is_alive():
        pytest.fail(f'still running after {seconds:g} s: the sweep hangs')
    if 'error' in box:
        raise box['error']
    return box['value']


def sweep_error(executor: str, **kwargs: Any) -> str:
    with pytest.raises(ScenarioError) as caught:
        within(HANG_S, lambda: sweeps.run_specs(specs(), executor=executor, **kwargs))
    return str(caught.value)


@pytest.fixture(scope='module')
def bare_cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Any]:
    """Two workers without the package on their path, like an unsourced shell's."""
    with local_cluster(tmp_path_factory.mktemp('bare'), n_workers=2) as cluster:
        client = distributed.Client(cluster)
        try:   # the premise: these workers cannot import it
            found = client.run(eval, "__import__('importlib.util').util.find_spec('adp_tracker')")
            assert list(found.values()) == [None, None]
        finally:
            client.close()
        yield cluster


def test_workers_without_the_package_are_named_with_the_cause_and_the_fix(bare_cluster):
    message = sweep_error(executor_of(bare_cluster))
    assert '\n' not in message
    workers = sorted(bare_cluster.scheduler_info['workers'])
    assert f'the workers at {workers[0]}, {workers[1]} cannot import adp_tracker' in message
    assert "ModuleNotFoundError: No module named 'adp_tracker'" in message
    assert f'PYTHONPATH={REPO}' in message                  # the fix
    assert executor_of(bare_cluster) in message


def test_the_batch_command_exits_2_with_one_line(bare_cluster, tmp_path, capsys):
    argv = [*SCENARIO, '--seeds', '0:2', '--out', str(tmp_path / 'out'),
            '--executor', executor_of(bare_cluster)]
    assert within(HANG_S, lambda: batch_cli.main(argv)) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1 and err[0].startswith('error: --executor dask://'), err
    assert 'cannot import adp_tracker' in err[0] and 'PYTHONPATH=' in err[0]
    assert not (tmp_path / 'out').exists()                  # nothing ran


def test_workers_with_another_version_are_refused(tmp_path):
    other = tmp_path / 'other'
    (other / 'adp_tracker').mkdir(parents=True)
    (other / 'adp_tracker' / 'runs').mkdir()
    for name in ('__init__.py', 'runs/__init__.py', 'runs/sweep.py'):
        (other / 'adp_tracker' / name).write_text('')
    (other / 'package.xml').write_text('<package><version>0.0.7</version></package>\n')
    with local_cluster(tmp_path, extra_path=[other]) as cluster:
        message = sweep_error(executor_of(cluster))
    assert f'imports adp_tracker 0.0.7 ({other / "adp_tracker"}), not this 0.1.0' in message
    assert '\n' not in message


def test_a_scheduler_without_the_package_is_named(tmp_path):
    """The issue's case: `dask scheduler` started where the workspace is not sourced."""
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    env = {k: v for k, v in os.environ.items() if k != 'PYTHONPATH'}
    log = (tmp_path / 'scheduler.log').open('w')
    scheduler = subprocess.Popen(
        [sys.executable, '-m', 'distributed.cli.dask_scheduler', '--host', '127.0.0.1',
         '--port', str(port), '--no-dashboard', '--dashboard-address', '127.0.0.1:0'],
        cwd=tmp_path, env=env, stdout=log,
        stderr=subprocess.STDOUT)
    try:   # the client retries until the scheduler listens
        message = sweep_error(f'dask://127.0.0.1:{port}', connect_timeout_s=60.0)
    finally:
        scheduler.terminate()
        scheduler.wait(timeout=30)
        log.close()
    assert f'the scheduler at tcp://127.0.0.1:{port} cannot import adp_tracker' in message
    assert "No module named 'adp_tracker'" in message and 'PYTHONPATH=' in message


def test_a_scheduler_without_workers_is_an_error_not_a_wait(tmp_path):
    with distributed.LocalCluster(n_workers=0, processes=False, protocol='tcp',
                                  host='127.0.0.1', dashboard_address='127.0.0.1:0') as cluster:
        message = sweep_error(executor_of(cluster), connect_timeout_s=1.0)
    assert 'no worker joined the scheduler' in message and 'dask worker tcp://' in message


def test_workers_that_import_the_package_run_the_sweep(tmp_path):
    """The check passes worker processes that have the package (here: the same sys.path)."""
    serial = sweeps.run_specs(specs())
    with local_cluster(tmp_path, without_package=False) as cluster:
        on_dask = within(HANG_S, lambda: sweeps.run_specs(specs(),
                                                          executor=executor_of(cluster)))
    as_json = [[json.dumps(r.metrics, sort_keys=True, default=str) for r in results]
               for results in (on_dask, serial)]
    assert as_json[0] == as_json[1]                          # NaN != NaN: compare the text
