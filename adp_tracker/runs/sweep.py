"""Sweeps at scale: serial, in a process pool or on a Dask cluster, with group statistics.

Every combination of swept scenario fields and seeds, summarised per group with mean, std and
a 95 % interval. ROS-free. A sweep is a list of :class:`RunSpec` (validated before anything
runs); the same list gives the same metrics whichever executor runs it (each run is
deterministic: seeded noise, fixed-step physics), so ``--jobs 2`` or a cluster only changes
the wall time. Executors: ``jobs=1`` runs in this process; ``jobs=N`` a
:class:`ProcessPoolExecutor` (``forkserver`` start method: workers never inherit a live ROS
context or its threads; single-threaded BLAS, :func:`process_pool`);
``executor='dask://HOST:PORT'`` a :class:`dask.distributed.Client`
of that scheduler (its futures interface is the pool's), so a study that outgrows one
machine runs unchanged on many.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import Future, as_completed
from contextlib import contextmanager
import csv
from dataclasses import dataclass, replace
import itertools
import json
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from adp_tracker.runs.batch import RunResult, evaluate, markdown_table, write_figures
from adp_tracker.runs.blas_threads import SINGLE_THREAD_ENV, single_thread_env
from adp_tracker.runs.scenario import Scenario, ScenarioError, parse_set

if TYPE_CHECKING:
    from concurrent.futures import ProcessPoolExecutor

__all__ = ['SEED_KEY', 'SINGLE_THREAD_ENV', 'RunSpec', 'group_stats', 'parse_axis',
           'parse_seeds', 'plot_sweep', 'process_pool', 'run_specs', 'sweep_specs',
           'write_stats']

#: the field a seed sweep varies (the simulator's odometry noise seed)
SEED_KEY = 'sim.noise_seed'
#: result-row columns summarised per group (the rest are labels or bookkeeping)
STAT_COLUMNS = ('lost', 'cross_track_rmse_m', 'cross_track_max_m',
                'cross_track_iae_m_s', 'along_track_rmse_m', 'int_v2', 'int_steer_rate2',
                'dv_step_p50_m_s', 'dv_step_p95_m_s', 'steer_rate_sign_changes_per_s',
                'steer_rate_tv_rad_s2')


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: its position, the swept values, and the scenario they give."""

    index: int
    label: Mapping[str, Any]
    scenario: Scenario
    #: render the run's figures into this directory (in the worker; '' = none)
    figures_dir: str = ''


def parse_axis(text: str) -> tuple[str, list[Any]]:
    """``KEY=V1,V2,...`` or ``KEY=[V1, V2, ...]`` (YAML: lists of lists sweep a list field).

    Each value is YAML (``0.2``, ``true``, ``robust_adp``, ``[1, 2]``); a YAML list after ``=``
    is the list of values, otherwise the text is split at commas.
    """
    key, sep, values = text.partition('=')
    key = key.strip()
    if not sep or not key or not values.strip():
        raise ScenarioError(f'--sweep {text!r}: expected SECTION.KEY=V1,V2,... or '
                            'SECTION.KEY=[V1, V2, ...]')
    try:
        parsed = yaml.safe_load(values)
    except yaml.YAMLError:
        parsed = None
    if isinstance(parsed, list):
        items = parsed
    else:
        items = []
        for part in values.split(','):
            try:
                items.append(parse_set([f'{key}={part}'])[key])
            except ScenarioError:
                raise ScenarioError(f'--sweep {text!r}: {part!r} is not a YAML value') from None
    if not items:
        raise ScenarioError(f'--sweep {text!r}: no values')
    return key, items


def parse_seeds(text: str) -> list[int]:
    """``0:100`` (start:stop[:step], stop excluded) or ``1,2,3`` → the seeds."""
    try:
        if ':' in text:
            parts = [int(p) for p in text.split(':')]
            if len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] <= 0):
                raise ValueError(text)
            seeds = list(range(*parts))
        else:
            seeds = [int(s) for s in text.split(',')]
    except ValueError:
        raise ScenarioError(f'--seeds {text!r}: expected START:STOP[:STEP] or N1,N2,...') \
            from None
    if not seeds or any(s < 0 or s > 2**31 - 1 for s in seeds):
        raise ScenarioError(f'--seeds {text!r}: expected seeds in [0, 2^31)')
    return seeds


def sweep_specs(scenario: Scenario, axes: Mapping[str, Sequence[Any]]) -> list[RunSpec]:
    """Every combination of ``axes`` applied to ``scenario``, each validated (ScenarioError)."""
    keys = list(axes)
    specs = []
    for i, values in enumerate(itertools.product(*(axes[k] for k in keys)) if keys else [()]):
        label = dict(zip(keys, values, strict=True))
        try:
            specs.append(RunSpec(i, label, scenario.with_overrides(label)))
        except ScenarioError as exc:
            raise ScenarioError(f'sweep point {label}: {exc}') from exc
    return specs


def _run_one(spec: RunSpec) -> RunResult:
    """A worker's job: evaluate one spec (and its figures); the RunData stays in the worker."""
    result = evaluate(spec.scenario, spec.label)
    if spec.figures_dir and result.run is not None:
        write_figures(result.run, result.metrics, spec.figures_dir)
    return replace(result, run=None)


def run_specs(specs: Sequence[RunSpec], *, jobs: int = 1, executor: str = '',
              progress: Callable[[int, int, RunResult], None] | None = None,
              progress_bar: bool = False, connect_timeout_s: float = 10.0) -> list[RunResult]:
    """Run ``specs``; results in spec order whatever order they finish in.

    ``jobs`` ≤ 0 means every core. ``executor`` ``dask://HOST:PORT`` sends the runs to a Dask
    scheduler instead, once its scheduler and workers are checked to import this version of
    adp_tracker (ScenarioError naming the cause and the fix otherwise); ``connect_timeout_s``
    [s] bounds the connection and the wait for a first worker. ``progress(done, total,
    result)`` after each run; ``progress_bar`` shows a tqdm bar on stderr (on a terminal only).
    """
    total = len(specs)
    results: list[RunResult | None] = [None] * total
    bar = _bar(total) if progress_bar else None

    def finished(index: int, result: RunResult, done: int) -> None:
        results[index] = result
        if bar is not None:
            bar.update(1)
        if progress is not None:
            progress(done, total, result)

    try:
        if executor:
            _run_dask(specs, executor, finished, connect_timeout_s)
        elif (jobs if jobs > 0 else (os.cpu_count() or 1)) == 1 or total <= 1:
            for position, spec in enumerate(specs):
                finished(position, _run_one(spec), position + 1)
        else:
            workers = min(jobs if jobs > 0 else (os.cpu_count() or 1), total)
            with process_pool(workers) as pool:
                _collect({pool.submit(_run_one, s): i for i, s in enumerate(specs)}, finished)
    finally:
        if bar is not None:
            bar.close()
    return [r for r in results if r is not None]


@contextmanager
def process_pool(workers: int) -> Iterator[ProcessPoolExecutor]:
    """The sweep's pool: ``workers`` processes (``forkserver``), single-threaded BLAS.

    The variables of :data:`SINGLE_THREAD_ENV` the user has not set are ``1`` in the
    environment while the pool starts its processes (and the forkserver, if this starts it),
    then removed again; this process's own BLAS is already loaded and keeps its threads.
    """
    # the pool's modules (multiprocessing, concurrent.futures.process: ~5 ms) only for a pool
    from concurrent.futures import ProcessPoolExecutor  # noqa: PLC0415
    import multiprocessing  # noqa: PLC0415

    with single_thread_env():
        context = multiprocessing.get_context('forkserver')
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            yield pool


def _collect(futures: Mapping[Future[RunResult], int],
             finished: Callable[[int, RunResult, int], None]) -> None:
    for done, future in enumerate(as_completed(futures), 1):
        finished(futures[future], future.result(), done)


def _run_dask(specs: Sequence[RunSpec], executor: str,
              finished: Callable[[int, RunResult, int], None], timeout_s: float) -> None:
    if not executor.startswith('dask://') or len(executor) <= len('dask://'):
        raise ScenarioError(f'--executor {executor!r}: expected dask://HOST:PORT')
    try:
        from dask.distributed import Client  # noqa: PLC0415 (only for a cluster)
        from dask.distributed import as_completed as dask_completed  # noqa: PLC0415
    except ImportError as exc:
        raise ScenarioError(f'--executor {executor}: dask.distributed is not installed '
                            f'({exc})') from exc
    address = 'tcp://' + executor.removeprefix('dask://')
    try:
        client = Client(address, timeout=timeout_s)
    except OSError as exc:
        raise ScenarioError(f'--executor {executor}: no Dask scheduler there ({exc})') from exc
    try:
        _check_cluster(client, executor, timeout_s)
        futures = {client.submit(_run_one, spec, pure=False): i for i, spec in enumerate(specs)}
        for done, future in enumerate(dask_completed(list(futures)), 1):
            finished(futures[future], future.result(), done)
    finally:
        client.close()


#: the longest the cluster check waits for the scheduler and every worker to answer [s]
#: (each imports adp_tracker.runs.sweep: numpy, scipy, yaml); a missing package answers at once
CLUSTER_CHECK_TIMEOUT_S = 60.0
#: what the scheduler and each worker run to say whether they can run a sweep: source text
#: (pickled code cannot cross Python versions) setting ``result`` to {'version', 'path'} or
#: {'error'}; the version is package.xml's, next to a source tree's package or in a colcon
#: install's share/adp_tracker/
_PROBE_SOURCE = r"""
import importlib
import pathlib
import re
try:
    package = pathlib.Path(importlib.import_module('adp_tracker.runs.sweep').__file__).parents[1]
except Exception as exc:
    result = {'error': f'{type(exc).__name__}: {exc}'}
else:
    xmls = [package.parent / 'package.xml']
    if len(package.parents) > 3:
        xmls.append(package.parents[3] / 'share' / 'adp_tracker' / 'package.xml')
    found = [re.search(r'<version>\s*([^<\s]+)', x.read_text()) for x in xmls if x.is_file()]
    versions = [m.group(1) for m in found if m]
    result = {'version': versions[0] if versions else 'unknown', 'path': str(package)}
"""
#: the probe as one expression, for ``eval`` (a builtin: nothing of ours to unpickle there)
_PROBE = f'(lambda ns: exec({_PROBE_SOURCE!r}, ns) or ns["result"])({{}})'


def _check_cluster(client: Any, executor: str, timeout_s: float) -> None:
    """Refuse a cluster whose scheduler or workers lack this adp_tracker version.

    The ScenarioError is one line: who, the cause, the fix. Without the package the
    scheduler cannot read the task graph (Dask's "Error during deserialization") and a worker
    drops the connection that brings it a task (the sweep waits forever). Waits up to
    ``timeout_s`` [s] for a first worker to join.
    """
    local: dict[str, str] = eval(_PROBE)
    fix = _environment_fix(Path(local['path']))
    scheduler = client.scheduler.address
    try:
        problem = _probe_problem(client.run_on_scheduler(
            eval, _PROBE, callback_timeout=CLUSTER_CHECK_TIMEOUT_S), local)
        if problem:
            raise ScenarioError(f'--executor {executor}: the scheduler at {scheduler} '
                                f'{problem}: start the scheduler and workers {fix}')
        try:
            client.wait_for_workers(1, timeout=timeout_s)
        except TimeoutError:
            raise ScenarioError(f'--executor {executor}: no worker joined the scheduler at '
                                f'{scheduler} in {timeout_s:g} s: start workers (dask worker '
                                f'{scheduler}) {fix}') from None
        answers = client.run(eval, _PROBE, on_error='return',
                             callback_timeout=CLUSTER_CHECK_TIMEOUT_S)
    except (OSError, TimeoutError) as exc:  # a scheduler or worker that does not answer
        raise ScenarioError(f'--executor {executor}: could not check the cluster '
                            f'({type(exc).__name__}: {exc})') from exc
    failing: dict[str, list[str]] = {}
    for worker, answer in sorted(answers.items()):
        problem = _probe_problem(answer, local)
        if problem:
            failing.setdefault(problem, []).append(worker)
    if failing:   # the first problem, with the workers that have it
        problem, workers = next(iter(failing.items()))
        who = f'the worker at {workers[0]}' if len(workers) == 1 else \
            f'the workers at {", ".join(workers[:3])}' + \
            (f' and {len(workers) - 3} more' if len(workers) > 3 else '')
        raise ScenarioError(f'--executor {executor}: {who} {problem}: start the scheduler and '
                            f'workers {fix}')


def _probe_problem(answer: Any, local: Mapping[str, str]) -> str:
    """What keeps the process that gave probe ``answer`` from running our tasks ('' if none)."""
    if isinstance(answer, BaseException):
        return f'did not answer the check ({type(answer).__name__}: {answer})'
    if not isinstance(answer, dict) or 'error' in answer:
        error = answer.get('error') if isinstance(answer, dict) else repr(answer)
        return f'cannot import adp_tracker ({error})'
    if answer.get('version') != local['version']:
        return (f'imports adp_tracker {answer.get("version")} ({answer.get("path")}), not '
                f'this {local["version"]} ({local["path"]})')
    return ''


def _environment_fix(package: Path) -> str:
    """How to start a cluster that imports the adp_tracker at ``package`` (its directory)."""
    if (package.parent / 'package.xml').is_file():            # a source tree
        root = package.parent
        sourced = root / 'install' / 'setup.bash'
        return (f'from a shell where the workspace is sourced (. {sourced}) or with '
                f'PYTHONPATH={root}' if sourced.is_file() else f'with PYTHONPATH={root}')
    # a colcon install: <install>/adp_tracker/lib/pythonX.Y/site-packages/adp_tracker
    if len(package.parents) > 4 and (package.parents[4] / 'setup.bash').is_file():
        return f'from a shell where the workspace is sourced (. {package.parents[4]}/setup.bash)'
    return f'with {package.parent} on their PYTHONPATH'


def _bar(total: int) -> Any:
    try:
        from tqdm import tqdm  # noqa: PLC0415
    except ImportError:
        return None
    return tqdm(total=total, unit='run', disable=None, leave=False)


def group_stats(results: Iterable[RunResult], over: str = SEED_KEY) -> list[dict[str, Any]]:
    """Per group of runs that differ only in ``over``: n, then mean, std and 95 % interval.

    The interval is the Student-t half-width t₀.₉₇₅(n − 1)·s/√n around the mean (NaN for n = 1).
    """
    from scipy import stats  # noqa: PLC0415

    groups: dict[str, tuple[dict[str, Any], list[dict[str, Any]]]] = {}
    for result in results:
        row = result.row()
        label = {k: v for k, v in result.label.items() if k != over}
        key = json.dumps(label, sort_keys=True, default=str)
        groups.setdefault(key, (label, []))[1].append(row)
    out = []
    for label, rows in groups.values():
        entry: dict[str, Any] = {**label, 'n': len(rows)}
        for column in STAT_COLUMNS:
            values = [float(r[column]) for r in rows if column in r]
            finite = [v for v in values if math.isfinite(v)]
            n = len(finite)
            mean = sum(finite) / n if n else math.nan
            std = (math.sqrt(sum((v - mean) ** 2 for v in finite) / (n - 1)) if n > 1
                   else math.nan)
            half = (float(stats.t.ppf(0.975, n - 1)) * std / math.sqrt(n) if n > 1
                    else math.nan)
            entry[f'{column}_mean'] = mean
            entry[f'{column}_std'] = std
            entry[f'{column}_ci95'] = half
        out.append(entry)
    return out


def write_stats(stats: Sequence[Mapping[str, Any]], out_dir: str | Path) -> Path:
    """stats.csv, stats.json and stats.md in ``out_dir``; returns the Markdown path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if not stats:
        raise ValueError('no statistics to write')
    columns = list(stats[0])
    with (out / 'stats.csv').open('w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        writer.writerows(stats)
    (out / 'stats.json').write_text(json.dumps(list(stats), indent=2, default=str) + '\n')
    shown = [{k: v for k, v in s.items() if not k.endswith('_std')} for s in stats]
    md = out / 'stats.md'
    md.write_text('mean and 95 % interval (± half-width) per group\n\n'
                  + markdown_table(shown) + '\n')
    return md


def plot_sweep(stats: Sequence[Mapping[str, Any]], x_key: str, path: str | Path,
               metric: str = 'cross_track_rmse_m') -> Path | None:
    """The mean of ``metric`` [cm] with its 95 % interval against the numeric field ``x_key``.

    One line per combination of the other swept fields; None when ``x_key`` is not numeric.
    """
    points = [s for s in stats if isinstance(s.get(x_key), int | float)
              and not isinstance(s.get(x_key), bool)]
    if not points:
        return None
    import matplotlib  # noqa: PLC0415

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt  # noqa: PLC0415

    lines: dict[str, list[Mapping[str, Any]]] = {}
    for s in points:
        others = {k: v for k, v in s.items() if k != x_key and '.' in k}
        lines.setdefault(', '.join(f'{k}={v}' for k, v in others.items()), []).append(s)
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=100)
    for name, rows in lines.items():
        rows = sorted(rows, key=lambda r: r[x_key])
        ci = [0.0 if math.isnan(r[f'{metric}_ci95']) else 100 * r[f'{metric}_ci95'] for r in rows]
        ax.errorbar([r[x_key] for r in rows], [100 * r[f'{metric}_mean'] for r in rows],
                    yerr=ci, marker='o', capsize=3, label=name or 'mean')
    ax.set_xlabel(x_key)
    ax.set_ylabel(f'{metric.removesuffix("_m")} [cm] (mean, 95 % interval)')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize='small')
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out
