"""Where the ADP critics' Riccati warm start is designed on a path of two speeds.

vineyard.yaml (lateral slip 0.2 m/s from 20 s, 1 cm odometry noise) with 3 rows at the
row speed and the two turns at ``ratio`` × it, run to the end of its schedule (+5 s). The
ADP controllers design their warm start once, at the path's design speed
(``warm_start.path_design_speed_m_s``: the 95th percentile of the schedule speed over time,
which is the row speed here). The other rule, the median of the schedule speed over time
(the rule before 2026-12-25), is the turn speed wherever the turns take most of the time;
it is run as a fixed design at that speed (``robust.design_speed_from_path: false``). mpc
alongside. Prints two Markdown tables: cross-track RMSE / max during slip [cm] (L = lost), and
the commands' steering-rate sign changes per second and median speed change per step.

    PYTHONPATH=. .venv/bin/python bench/design_speed.py [--jobs 2] [--wheelbase 0.8]
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path
import time

from adp_tracker.controllers.warm_start import path_design_speed_m_s
from adp_tracker.runs import sweep as sweeps
from adp_tracker.runs.batch import evaluate, reference_path
from adp_tracker.runs.scenario import Scenario, load_scenario

ROOT = Path(__file__).resolve().parents[1]
ROW_SPEEDS_M_S = (0.3, 0.5, 1.0)
TURN_RATIOS = (0.2, 0.5, 1.0)
#: (column, controller, design rule)
COLUMNS = (('robust_adp, 95th pct', 'robust_adp', 'p95'),
           ('robust_adp, median', 'robust_adp', 'median'),
           ('frozen_adp, 95th pct', 'frozen_adp', 'p95'),
           ('frozen_adp, median', 'frozen_adp', 'median'), ('mpc', 'mpc', 'p95'))


def case(row_m_s: float, ratio: float, wheelbase_m: float) -> Scenario:
    """The two-speed vineyard, run to its schedule's end + 5 s."""
    base = load_scenario([ROOT / 'config' / 'vineyard.yaml']).with_overrides({
        'path.n_rows': 3, 'path.speed_m_s': row_m_s, 'path.turn_speed_m_s': row_m_s * ratio,
        'vehicle.wheelbase_m': wheelbase_m})
    end_s = reference_path(base).t_end_s + 5.0
    return base.with_overrides({'duration_s': end_s, 'sim.slip_stop_s': end_s})


def run_case(spec: sweeps.RunSpec) -> tuple[dict[str, object], dict[str, float]]:
    """One run (in a worker): RMSE and max during slip [m], lost, the commands' smoothness."""
    result = evaluate(spec.scenario, spec.label)
    row = result.row()
    return dict(spec.label), {'rmse': row['cross_track_rmse_m'],
                              'max': row['cross_track_max_m'], 'lost': float(result.lost),
                              'flips': row['steer_rate_sign_changes_per_s'],
                              'dv': row['dv_step_p50_m_s']}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--jobs', type=int, default=2, help='processes')
    parser.add_argument('--wheelbase', type=float, default=0.8, help='robot wheelbase [m]')
    args = parser.parse_args()
    specs, designs = [], {}
    for row_m_s, ratio in itertools.product(ROW_SPEEDS_M_S, TURN_RATIOS):
        scenario = case(row_m_s, ratio, args.wheelbase)
        path = reference_path(scenario)
        median = path_design_speed_m_s(path, percentile=50.0)
        designs[(row_m_s, ratio)] = (path_design_speed_m_s(path), median)
        for column, controller, rule in COLUMNS:
            over: dict[str, object] = {'controller.controller': controller}
            if rule == 'median':
                over.update({'controller.robust.design_speed_from_path': False,
                             'controller.robust.design_speed_m_s': median})
            label = {'row': row_m_s, 'ratio': ratio, 'column': column}
            specs.append(sweeps.RunSpec(len(specs), label, scenario.with_overrides(over)))
    t0 = time.perf_counter()
    with sweeps.process_pool(min(args.jobs, len(specs))) as pool:
        results = {(lab['row'], lab['ratio'], lab['column']): entry
                   for lab, entry in pool.map(run_case, specs)}
    print(f'{len(specs)} runs in {time.perf_counter() - t0:.0f} s (wheelbase {args.wheelbase} m)')
    print()
    tables = (('cross-track RMSE / max during slip [cm], L = lost',
               lambda e: f'{100 * e["rmse"]:.2f} / {100 * e["max"]:.1f}'
               + (' L' if e['lost'] else '')),
              ('steering-rate sign changes per s / median |Δv| per step [m/s], during slip',
               lambda e: f'{e["flips"]:.2f} / {e["dv"]:.4f}'))
    for title, cell in tables:
        print(title)
        print()
        print('| rows m/s | turns m/s | design: 95th pct / median m/s | '
              + ' | '.join(c for c, _, _ in COLUMNS) + ' |')
        print('|---|---|---|' + '---|' * len(COLUMNS))
        for row_m_s, ratio in itertools.product(ROW_SPEEDS_M_S, TURN_RATIOS):
            p95, median = designs[(row_m_s, ratio)]
            cells = [cell(results[(row_m_s, ratio, column)]) for column, _, _ in COLUMNS]
            print(f'| {row_m_s:g} | {row_m_s * ratio:g} | {p95:g} / {median:g} | '
                  + ' | '.join(cells) + ' |')
        print()

if __name__ == '__main__':
    main()
