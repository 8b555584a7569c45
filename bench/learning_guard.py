"""Does learning ever hurt? robust_adp (learning, guarded) vs frozen_adp, and from poor starts.

Part 1: the learning suite (bench/learning_suite.py) plus the model-error cases of issue 24,
robust_adp vs frozen_adp with the same Riccati warm start, seeds 0..N−1, the change of the
mean cross-track RMSE during slip (target: ≤ +2 % on every case).
Part 2: from each poor start (``critic.warm_start``: 0.5 × and 0.2 × Riccati, the wrong
model's Riccati critic), learning's cross-track RMSE over 80–140 s (ground truth) against the
frozen Riccati critic's over the same window (target: within 10 %); the frozen poor start too.
``--guard off`` runs the same without the learning guard (today's law).

    PYTHONPATH=. .venv/bin/python bench/learning_guard.py [--seeds 3] [--jobs 1]
        [--guard on|off] [--mode model|measured] [--part 1|2|both] [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
from pathlib import Path
import statistics
import time

from learning_suite import cases

from adp_tracker.controllers import riccati_warm_start
from adp_tracker.runs import sweep as sweeps
from adp_tracker.runs.batch import evaluate
from adp_tracker.runs.scenario import load_scenario, parse_set

ROOT = Path(__file__).resolve().parents[1]
#: the model-error cases of issue 24 (scenario overrides on config/vineyard.yaml)
MODEL_ERRORS: dict[str, dict[str, object]] = {
    'steer gain 0.85 + slip 0.3 m/s': {'sim.steer_gain': 0.85, 'sim.slip_amplitude': 0.3},
    'steer lag 0.15 s + model wheelbase 0.9 m': {'sim.steer_lag_s': 0.15,
                                                 'controller.model.wheelbase_m': 0.9},
    'speed lag 0.2 s + steer lag 0.05 s + slip 0.25': {
        'sim.speed_lag_s': 0.2, 'sim.steer_lag_s': 0.05, 'sim.slip_amplitude': 0.25},
    'model wheelbase 0.7 m + steer lag 0.2 s': {'controller.model.wheelbase_m': 0.7,
                                                'sim.steer_lag_s': 0.2},
}
#: the poor starts of issue 24 (critic.warm_start)
STARTS: dict[str, dict[str, object]] = {
    '0.5 x Riccati': {'controller.critic.warm_start': 'scaled',
                      'controller.critic.warm_start_scale': 0.5},
    '0.2 x Riccati': {'controller.critic.warm_start': 'scaled',
                      'controller.critic.warm_start_scale': 0.2},
    'wrong model (1.0 m/s, 1.2 m)': {'controller.critic.warm_start': 'wrong_model'},
}
LATE_WINDOW_S = (80.0, 140.0)


def run_case(spec: sweeps.RunSpec) -> tuple[dict[str, object], dict[str, float]]:
    """One run (in a worker): the cross-track RMSE during slip and over the late window."""
    result = evaluate(spec.scenario, spec.label, stop_when_lost=False)
    late = result.metrics['windows'].get('late')
    late_rmse = late['errors']['cross_track']['rmse'] if late else float('nan')
    row = result.row()
    return dict(spec.label), {'rmse': row['cross_track_rmse_m'], 'late': late_rmse,
                              'lost': float(result.lost)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=3)
    parser.add_argument('--jobs', type=int, default=1)
    parser.add_argument('--guard', choices=('on', 'off'), default='on')
    parser.add_argument('--mode', choices=('model', 'measured'), default='model')
    parser.add_argument('--part', choices=('1', '2', 'both'), default='both')
    parser.add_argument('--criterion', choices=('residual', 'cost'), default='residual',
                        help="the learning guard's verdict (learning_guard.criterion)")
    parser.add_argument('--set', action='append', default=[], metavar='SECTION.KEY=VALUE',
                        help='an override of every run (a YAML value), e.g. '
                        'controller.robust.design_for_crab=false')
    args = parser.parse_args()
    common = {**parse_set(args.set),
              'controller.learning.mode': args.mode,
              'controller.learning_guard.enabled': args.guard == 'on',
              'controller.learning_guard.criterion': args.criterion,
              'analysis.windows.late': list(LATE_WINDOW_S)}
    base = load_scenario([ROOT / 'config' / 'vineyard.yaml'], common)
    w0 = [float(w) for w in riccati_warm_start(base.controller_config())]
    part1 = {**{k: v for k, v in cases(w0).items() if not k.startswith('poor')},
             **MODEL_ERRORS}
    part2 = {**STARTS, 'Riccati': {}}
    specs: list[sweeps.RunSpec] = []

    def add(group: str, name: str, overrides: dict[str, object], controller: str) -> None:
        for seed in range(args.seeds):
            scenario = base.with_overrides({**overrides, 'controller.controller': controller,
                                            'sim.noise_seed': seed})
            specs.append(sweeps.RunSpec(len(specs), {'group': group, 'case': name,
                                                     'controller': controller,
                                                     'seed': seed}, scenario))
    if args.part in ('1', 'both'):
        for name, overrides in part1.items():
            for controller in ('robust_adp', 'frozen_adp'):
                add('suite', name, overrides, controller)
    if args.part in ('2', 'both'):
        for name, overrides in part2.items():
            for controller in ('robust_adp', 'frozen_adp'):
                add('start', name, overrides, controller)
    t0 = time.perf_counter()
    with sweeps.process_pool(max(args.jobs, 1)) as pool:
        results = list(pool.map(run_case, specs))
    table: dict[tuple[str, str, str], list[dict[str, float]]] = {}
    for label, entry in results:
        key = (str(label['group']), str(label['case']), str(label['controller']))
        table.setdefault(key, []).append(entry)
    print(f'{len(results)} runs ({args.seeds} seeds each, guard {args.guard} '
          f'{args.criterion}, law {args.mode}) '
          f'in {time.perf_counter() - t0:.0f} s')

    def mean(key: tuple[str, str, str], field: str) -> float:
        return statistics.mean(r[field] for r in table[key])

    def lost(key: tuple[str, str, str]) -> int:
        return int(sum(r['lost'] for r in table[key]))
    if args.part in ('1', 'both'):
        print()
        print('| case | learning RMSE cm | frozen RMSE cm | change | lost (learning/frozen) |')
        print('|---|---|---|---|---|')
        worst = -1.0
        for name in part1:
            r_l = mean(('suite', name, 'robust_adp'), 'rmse')
            r_f = mean(('suite', name, 'frozen_adp'), 'rmse')
            worst = max(worst, (r_l - r_f) / r_f)
            print(f'| {name} | {100 * r_l:.3f} | {100 * r_f:.3f} | '
                  f'{100 * (r_l - r_f) / r_f:+.1f} % | '
                  f"{lost(('suite', name, 'robust_adp'))}/{lost(('suite', name, 'frozen_adp'))} |")
        print(f'\nworst case: {100 * worst:+.1f} % (target <= +2 %)')
    if args.part in ('2', 'both'):
        ref = mean(('start', 'Riccati', 'frozen_adp'), 'late')
        print()
        print(f'| start | learning 80-140 s cm | frozen same start cm | vs frozen Riccati '
              f'({100 * ref:.2f} cm) |')
        print('|---|---|---|---|')
        for name in part2:
            r_l = mean(('start', name, 'robust_adp'), 'late')
            r_f = mean(('start', name, 'frozen_adp'), 'late')
            print(f'| {name} | {100 * r_l:.2f} | {100 * r_f:.2f} | '
                  f'{100 * (r_l - ref) / ref:+.0f} % |')


if __name__ == '__main__':
    main()
