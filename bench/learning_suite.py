"""Does online learning earn its place? robust_adp vs frozen_adp on a model-error suite.

Learning against the same warm start with adaptation off, on model errors a warm start cannot
know (actuator lags, steering gain, wheelbase, a slip ramp, a poor warm start), 3 seeds each.

Prints one Markdown table (cross-track RMSE / max during slip, the weights' relative change
and settling, weight resets counted as returns to the warm start; rejected updates are not
in a batch run's data) and the suite's verdict against the targets of issue 10.

    PYTHONPATH=. .venv/bin/python bench/learning_suite.py [--seeds 3] [--jobs 0] [--quick]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import statistics
import time

import numpy as np

from adp_tracker.controllers import riccati_warm_start
from adp_tracker.controllers.learning import convergence_summary
from adp_tracker.runs import sweep as sweeps
from adp_tracker.runs.batch import evaluate
from adp_tracker.runs.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
RAMP = '[{t0_s: 20.0, t1_s: 140.0, model: lateral, amplitude: 0.3, shape: ramp}]'


def cases(nominal_w0: list[float]) -> dict[str, dict[str, object]]:
    """Case name → scenario overrides (on config/vineyard.yaml)."""
    return {
        'nominal': {},
        'steer lag 0.1 s': {'sim.steer_lag_s': 0.1},
        'steer lag 0.25 s': {'sim.steer_lag_s': 0.25},
        'steer gain 0.8': {'sim.steer_gain': 0.8},
        'speed lag 0.3 s': {'sim.speed_lag_s': 0.3},
        'model wheelbase 0.68 m': {'controller.model.wheelbase_m': 0.68},
        'model wheelbase 0.92 m': {'controller.model.wheelbase_m': 0.92},
        'slip ramp 0 -> 0.3 m/s': {'sim.slip_profile': RAMP},
        'poor warm start (0.2 x Riccati)': {'controller.critic.w0': [0.2 * w for w in nominal_w0]},
    }


def run_case(spec: sweeps.RunSpec) -> tuple[dict[str, object], dict[str, float]]:
    """One run (in a worker): its label and headline numbers, the weights' settling."""
    result = evaluate(spec.scenario, spec.label)
    row, run = result.row(), result.run
    settle = (convergence_summary(run.weights_t_s, run.weights) if run is not None
              else convergence_summary([], []))
    w = run.weights if run is not None else np.zeros((0, 0))
    # a safety reset puts the weights back to the warm start: count the returns to it
    resets = (float(np.sum(np.all(w[1:] == w[0], axis=1) & ~np.all(w[:-1] == w[0], axis=1)))
              if w.shape[0] > 1 else float('nan'))
    return dict(spec.label), {
        'rmse': row['cross_track_rmse_m'], 'max': row['cross_track_max_m'],
        'dw': settle['relative_change'], 'settled': settle['settled_share'],
        'resets': resets, 'lost': float(result.lost)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=3)
    parser.add_argument('--jobs', type=int, default=0, help='processes (0 = every core)')
    parser.add_argument('--quick', action='store_true', help='40 s runs (a smoke test)')
    parser.add_argument('--mode', choices=('model', 'measured'), default='model',
                        help='the learning law of robust_adp (controller.learning.mode)')
    args = parser.parse_args()
    base = load_scenario([ROOT / 'config' / 'vineyard.yaml'],
                         {'duration_s': 40.0, 'controller.learning.mode': args.mode}
                         if args.quick else {'controller.learning.mode': args.mode})
    w0 = [float(w) for w in riccati_warm_start(base.controller_config())]
    specs = []
    for name, overrides in cases(w0).items():
        for controller in ('robust_adp', 'frozen_adp'):
            for seed in range(args.seeds):
                scenario = base.with_overrides({**overrides, 'controller.controller': controller,
                                                'sim.noise_seed': seed})
                specs.append(sweeps.RunSpec(len(specs), {'case': name, 'controller': controller,
                                                         'seed': seed}, scenario))
    t0 = time.perf_counter()
    jobs = args.jobs if args.jobs > 0 else (os.cpu_count() or 1)
    with sweeps.process_pool(jobs) as pool:   # forkserver, single-threaded BLAS
        results = list(pool.map(run_case, specs))
    wall = time.perf_counter() - t0
    table: dict[tuple[str, str], list[dict[str, float]]] = {}
    for label, entry in results:
        table.setdefault((label['case'], label['controller']), []).append(entry)
    print(f'{len(results)} runs ({args.seeds} seeds each, {base.duration_s:g} s) in {wall:.0f} s')
    print()
    print('| case | learning RMSE cm | frozen RMSE cm | change | learning max cm | '
          'frozen max cm | ‖ΔW‖/‖W₀‖ | last 60 s / total ΔW | resets | lost (learning/frozen) |')
    print('|---|---|---|---|---|---|---|---|---|---|')
    changes = []
    for name in cases(w0):
        learn, frozen = table[(name, 'robust_adp')], table[(name, 'frozen_adp')]
        r_l = statistics.mean(r['rmse'] for r in learn)
        r_f = statistics.mean(r['rmse'] for r in frozen)
        change = (r_l - r_f) / r_f
        changes.append(change)
        print(f'| {name} | {100 * r_l:.2f} | {100 * r_f:.2f} | {100 * change:+.1f} % | '
              f'{100 * max(r["max"] for r in learn):.2f} | '
              f'{100 * max(r["max"] for r in frozen):.2f} | '
              f'{statistics.mean(r["dw"] for r in learn):.2g} | '
              f'{statistics.mean(r["settled"] for r in learn):.2g} | '
              f'{sum(r["resets"] for r in learn):.0f} | '
              f'{sum(r["lost"] for r in learn):.0f}/{sum(r["lost"] for r in frozen):.0f} |')
    mean_change = float(np.mean(changes))
    print()
    print(f'mean change of the cross-track RMSE during slip, learning vs frozen: '
          f'{100 * mean_change:+.1f} % (target <= -25 %); worst single case '
          f'{100 * max(changes):+.1f} % (target <= +5 %)')


if __name__ == '__main__':
    main()
