"""Sweep throughput: one batch run, a 16-run sweep serial vs 2 processes, a 100-run study.

The same metrics whatever runs them (checked here too).

    PYTHONPATH=. .venv/bin/python bench/bench_sweep.py [--quick]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import statistics
import time

from adp_tracker.runs import sweep as sweeps
from adp_tracker.runs.batch import run_scenario
from adp_tracker.runs.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
#: the runs these targets were set for: 140 s of vineyard.yaml (the file now runs 170 s so the
#: path completes; the targets and earlier numbers are for 140 s)
RUN_140_S = {'duration_s': 140.0}


def one_run_compute_s(repeat: int = 3, **overrides: object) -> list[float]:
    """Wall time of ``run_scenario`` on vineyard.yaml (140 s) inside this process."""
    scenario = load_scenario([ROOT / 'config' / 'vineyard.yaml'], {**RUN_140_S, **overrides})
    run_scenario(scenario)  # warm caches and imports
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        run_scenario(scenario)
        times.append(time.perf_counter() - t0)
    return times


def sweep_wall_s(n_runs: int, jobs: int) -> tuple[float, list[str]]:
    scenario = load_scenario([ROOT / 'config' / 'vineyard.yaml'], RUN_140_S)
    specs = sweeps.sweep_specs(scenario, {sweeps.SEED_KEY: list(range(n_runs))})
    t0 = time.perf_counter()
    results = sweeps.run_specs(specs, jobs=jobs)
    wall = time.perf_counter() - t0
    return wall, [json.dumps(r.metrics, sort_keys=True, default=str) for r in results]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='4-run sweeps, no 100-run study')
    args = parser.parse_args()
    times = one_run_compute_s()
    print(f'one 140 s vineyard run (run_scenario, in process): median '
          f'{statistics.median(times):.3f} s of {len(times)} (min {min(times):.3f} s); '
          f'target <= 0.5 s')
    # how much of it is learning: the same run without any critic update
    frozen = one_run_compute_s(**{'controller.controller': 'frozen_adp'})
    print(f'  the same run with frozen_adp (no critic update): median '
          f'{statistics.median(frozen):.3f} s (min {min(frozen):.3f} s)')
    n = 4 if args.quick else 16
    serial, m1 = sweep_wall_s(n, jobs=1)
    pooled, m2 = sweep_wall_s(n, jobs=2)
    print(f'{n}-run seed sweep: --jobs 1 {serial:.1f} s, --jobs 2 {pooled:.1f} s wall, '
          f'speed-up {serial / pooled:.2f}x (target >= 1.8x); identical metrics: {m1 == m2}')
    if not args.quick:
        wall, _ = sweep_wall_s(100, jobs=0)
        print(f'100-run seed study on every core: {wall:.1f} s wall (target <= 40 s)')


if __name__ == '__main__':
    main()
