"""Path following against the clock: every controller, both tracking modes (prints, no asserts).

The issue-22 case: config/vineyard.yaml at 0.8 m/s (turns too), 115 s, lateral slip ramping
0 -> 0.3 m/s over 10-110 s, 0.1 s steering lag, odometry noise 2 cm / 0.4 deg, seeds 0-2.
Prints per controller and mode the cross-track RMSE / max during slip, the along-track RMSE
(time mode: against q_d(t); path mode: against the delayed schedule the loop tracked,
docs/reference.md) and whether the path was completed; means over the seeds last.

    python bench/bench_path_mode.py [--controllers robust_adp,mpc] [--seeds 0,1,2]
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from adp_tracker.runs.batch import evaluate  # noqa: E402
from adp_tracker.runs.scenario import load_scenario  # noqa: E402

CASE = {'path.speed_m_s': 0.8, 'path.turn_speed_m_s': 0.8, 'duration_s': 115.0,
        'sim.slip_profile': [{'t0_s': 10.0, 't1_s': 110.0, 'model': 'lateral',
                              'amplitude': 0.3, 'shape': 'ramp'}],
        'sim.steer_lag_s': 0.1, 'sim.noise_position_m': 0.02, 'sim.noise_heading_rad': 0.00698}
CONTROLLERS = ('robust_adp', 'frozen_adp', 'mpc', 'lqr_i', 'rpp', 'stanley', 'pure_pursuit')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--controllers', default=','.join(CONTROLLERS))
    parser.add_argument('--seeds', default='0,1,2')
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(',')]
    summary = []
    print('| controller | mode | seed | cross RMSE [cm] | cross max [cm] | along RMSE [cm] | '
          'completed | lost |')
    print('|---|---|---:|---:|---:|---:|---|---|')
    for name in args.controllers.split(','):
        for mode in ('time', 'path'):
            rows = []
            for seed in seeds:
                scenario = load_scenario([str(ROOT / 'config/vineyard.yaml')], {
                    **CASE, 'controller.controller': name, 'tracking_mode': mode,
                    'sim.noise_seed': seed})
                row = evaluate(scenario).row()
                rows.append(row)
                print(f"| {name} | {row['tracking_mode']} | {seed} | "
                      f"{100 * row['cross_track_rmse_m']:.2f} | "
                      f"{100 * row['cross_track_max_m']:.2f} | "
                      f"{100 * row['along_track_rmse_m']:.1f} | {row['completed']} | "
                      f"{row['lost']} |", flush=True)
            summary.append((name, mode, *(np.mean([r[k] for r in rows]) for k in (
                'cross_track_rmse_m', 'cross_track_max_m', 'along_track_rmse_m'))))
    print('\nmeans over the seeds\n')
    print('| controller | mode | cross RMSE [cm] | cross max [cm] | along RMSE [cm] |')
    print('|---|---|---:|---:|---:|')
    for name, mode, rmse, cmax, along in summary:
        print(f'| {name} | {mode} | {100 * rmse:.2f} | {100 * cmax:.2f} | {100 * along:.1f} |')


if __name__ == '__main__':
    main()
