"""One batch run as a process (`python -m adp_tracker.runs.batch_cli`), and its metrics.

Each timed run is one process of the batch CLI on one scenario (vineyard.yaml: one run, no
sweep, ``--jobs 1``), from a source tree (this one, or ``--against`` another). Apart, in one
more process per tree: the run's full metrics (``batch.evaluate``, the metrics.json
structure) with the time of the run and of the analysis (``run_errors`` +
``compute_metrics``) split, and ``--help``'s start (the CLI's imports).

``--against REV_OR_PATH`` (a git revision or another source tree) runs that tree and this
one alternately, ``--repeat`` times each, prints the medians, the ratio this / other (issue
26: one batch run as a process <= 0.8 x today's tree) and whether the metrics and the
results rows (wall time aside) of both trees are equal.

Bytecode: the processes inherit the environment. Where it sets PYTHONDONTWRITEBYTECODE (this
sandbox does), every process compiles each module it imports from source (~75 of the
package's, ~0.15-0.25 s here); ``--bytecode-cache`` gives the children a cache of their own
(PYTHONPYCACHEPREFIX in a temporary directory, written by the untimed warm-up run), as a user's
installed or source tree has.

    .venv/bin/python bench/bench_batch.py [--repeat 5] [--against main] [--bytecode-cache]
                                          [--write-docs]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_demo import _tree  # noqa: E402
from docblock import replace_block  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

#: run in the child: the run's metrics (JSON, NaN as null) and where its time went
_METRICS = r'''
import json, math, sys, time
from adp_tracker.runs.scenario import load_scenario
from adp_tracker.runs.batch import run_scenario
from adp_tracker.analysis.metrics import compute_metrics, run_errors
scenario = load_scenario([sys.argv[1]])
best = {}
for _ in range(3):
    t0 = time.perf_counter()
    run = run_scenario(scenario)
    t1 = time.perf_counter()
    errors = run_errors(run)
    t2 = time.perf_counter()
    metrics = compute_metrics(run, scenario.windows, errors)
    t3 = time.perf_counter()
    for key, value in (('run_s', t1 - t0), ('errors_s', t2 - t1), ('metrics_s', t3 - t2)):
        best[key] = min(best.get(key, math.inf), value)
def safe(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else str(v)
    if isinstance(v, dict):
        return {k: safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [safe(x) for x in v]
    return v
print(json.dumps({'timing': best, 'metrics': safe(metrics), 'states': int(run.t_s.size)}))
'''


def _env(tree: Path, pycache: str | None = None) -> dict[str, str]:
    """The child's environment; ``pycache``: its bytecode cache directory (None: as inherited)."""
    env = dict(os.environ, PYTHONPATH=str(tree), MPLBACKEND='Agg',
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=os.environ.get('ROS_DOMAIN_ID', '74'))
    if pycache is not None:
        env.pop('PYTHONDONTWRITEBYTECODE', None)
        env['PYTHONPYCACHEPREFIX'] = pycache
    return env


def run_process(tree: Path, scenario: str, args: list[str] | None = None,
                pycache: str | None = None) -> tuple[float, list[dict[str, Any]]]:
    """Wall time [s] of one batch CLI process from ``tree`` and its results rows."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, '-m', 'adp_tracker.runs.batch_cli', *(args or [
            '--scenario', scenario, '--out', tmp + '/out', '--jobs', '1'])]
        t0 = time.perf_counter()
        subprocess.run(cmd, env=_env(tree, pycache), check=True, capture_output=True, cwd=tmp)
        wall = time.perf_counter() - t0
        rows_file = Path(tmp, 'out', 'results.json')
        rows = json.loads(rows_file.read_text()) if rows_file.exists() else []
    for row in rows:
        row.pop('wall_s', None)
    return wall, rows


def metrics_of(tree: Path, scenario: str, pycache: str | None = None) -> dict[str, Any]:
    """The full metrics and the in-process time split of ``tree``'s batch run."""
    proc = subprocess.run([sys.executable, '-c', _METRICS, scenario], env=_env(tree, pycache),
                          check=True, capture_output=True, text=True, cwd=tempfile.gettempdir())
    return json.loads(proc.stdout)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeat', type=int, default=5)
    parser.add_argument('--scenario', default=str(ROOT / 'config' / 'vineyard.yaml'))
    parser.add_argument('--against', metavar='REV_OR_PATH',
                        help='another tree (git revision or source directory), run alternately')
    parser.add_argument('--bytecode-cache', action='store_true',
                        help='give the children a bytecode cache (see the module docstring)')
    parser.add_argument('--write-docs', action='store_true',
                        help='put the output into docs/benchmarks.md (block batch_process)')
    args = parser.parse_args()
    lines: list[str] = []

    def say(text: str) -> None:
        lines.append(text)
        print(text, flush=True)

    with tempfile.TemporaryDirectory() as tmp:
        pycache = str(Path(tmp, 'pycache')) if args.bytecode_cache else None
        say('bytecode: ' + ('cached (PYTHONPYCACHEPREFIX, written by the warm-up run)' if pycache
                            else 'compiled in every process' if os.environ.get(
                                'PYTHONDONTWRITEBYTECODE') else 'as the environment has it'))
        trees = {'this': ROOT}
        if args.against:
            trees = {'other': _tree(args.against, Path(tmp)), 'this': ROOT}
        names = {'this': 'this tree', 'other': args.against}
        walls: dict[str, list[float]] = {k: [] for k in trees}
        helps: dict[str, list[float]] = {k: [] for k in trees}
        rows: dict[str, list[dict[str, Any]]] = {}
        for tree in trees.values():   # warm the file cache (and the bytecode's), not timed
            run_process(tree, args.scenario, pycache=pycache)
        for i in range(args.repeat):
            for label, tree in trees.items():
                load = os.getloadavg()[0]
                wall, rows[label] = run_process(tree, args.scenario, pycache=pycache)
                walls[label].append(wall)
                helps[label].append(run_process(tree, args.scenario, ['--help'], pycache)[0])
                say(f'run {i + 1} {label}: batch process {wall:.3f} s, --help '
                    f'{helps[label][-1]:.3f} s; load {load:.1f}')
        split = {label: metrics_of(tree, args.scenario, pycache)
                 for label, tree in trees.items()}
    for label in trees:
        t = split[label]['timing']
        say(f'{label} ({names[label]}): batch process median {statistics.median(walls[label]):.3f}'
            f' s (min {min(walls[label]):.3f}), --help {statistics.median(helps[label]):.3f} s;'
            f' in process (best of 3): run {t["run_s"]:.3f} s, run_errors {t["errors_s"]:.3f}'
            f' s, compute_metrics {t["metrics_s"]:.3f} s ({split[label]["states"]} states)')
    if 'other' in trees:
        ratio = statistics.median(walls['this']) / statistics.median(walls['other'])
        same = split['this']['metrics'] == split['other']['metrics']
        same_rows = rows['this'] == rows['other']
        analysis = {label: split[label]['timing']['errors_s'] + split[label]['timing']['metrics_s']
                    for label in trees}
        say(f'paired: this / other = {ratio:.3f} (target <= 0.8); analysis (run_errors + '
            f'compute_metrics) {analysis["other"]:.3f} -> {analysis["this"]:.3f} s; '
            f'metrics equal: {same}; results rows equal (wall_s aside): {same_rows}')
    if args.write_docs:
        machine = (f'{platform.machine()}, {os.cpu_count()} cores, Python '
                   f'{platform.python_version()}, {time.strftime("%Y-%m-%d")}')
        command = ' '.join(['bench/bench_batch.py', *sys.argv[1:]]).replace(' --write-docs', '')
        replace_block(ROOT / 'docs' / 'benchmarks.md', 'batch_process',
                      f'`{command}` ({machine})\n\n```\n' + '\n'.join(lines) + '\n```')
    return 0


if __name__ == '__main__':
    sys.exit(main())
