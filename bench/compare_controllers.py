"""Controllers compared on vineyard.yaml and across lateral-slip amplitudes (batch, no ROS).

Prints Markdown tables (the ones in docs/benchmarks.md) and writes them with CSV/JSON to
--out. Cross-track figures are measured on the ground truth; "tracking" is the window after
the initial convergence from q0 (10-140 s), "slip" is 20-140 s.

    .venv/bin/python bench/compare_controllers.py [--seeds 0,1,2] [--out runs/compare]
    (`make bench` runs it and puts the tables into docs/benchmarks.md)
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from adp_tracker.batch import evaluate, stability_boundary  # noqa: E402
from adp_tracker.scenario import load_scenario  # noqa: E402

CONFIG = Path(__file__).resolve().parents[1] / 'config'
CONTROLLERS = ('robust_adp', 'frozen_adp', 'paper_adp', 'pure_pursuit', 'stanley')


def summary(metrics: dict) -> dict[str, float]:
    """Headline numbers of one run (cm for lengths)."""
    win = metrics['windows']
    slip = win.get('during_slip', win['whole'])
    track = win.get('tracking', win['whole'])
    effort = slip.get('effort', {})
    return {
        'ct_rmse_slip_cm': 100 * slip['errors']['cross_track']['rmse'],
        'ct_max_slip_cm': 100 * slip['errors']['cross_track']['max_abs'],
        'ct_max_tracking_cm': 100 * track['errors']['cross_track']['max_abs'],
        'ct_iae_m_s': metrics['errors']['cross_track']['iae'],
        'ct_itae_m_s2': metrics['errors']['cross_track']['itae'],
        'at_rmse_slip_cm': 100 * slip['errors']['along_track']['rmse'],
        'int_v2_slip': effort.get('int_v2', math.nan),
        'int_steer_rate2_slip': effort.get('int_steer_rate2', math.nan),
    }


def table(rows: list[dict], keys: list[str]) -> str:
    """Markdown table of ``rows`` with columns ``keys``."""
    def fmt(v: object) -> str:
        if isinstance(v, float):
            return 'nan' if math.isnan(v) else f'{v:.3g}' if abs(v) >= 100 else f'{v:.2f}'
        return str(v)
    lines = ['| ' + ' | '.join(keys) + ' |', '|' + '---|' * len(keys)]
    lines += ['| ' + ' | '.join(fmt(r.get(k, '')) for k in keys) + ' |' for r in rows]
    return '\n'.join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', default='0,1,2', help='odometry-noise seeds to average')
    parser.add_argument('--amplitudes', default='0.0,0.1,0.2,0.3,0.4,0.45,0.5')
    parser.add_argument('--no-boundary', action='store_true', help='skip the bisections')
    parser.add_argument('--out', default='runs/compare')
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(',')]
    amplitudes = [float(a) for a in args.amplitudes.split(',')]
    base = load_scenario([CONFIG / 'vineyard.yaml'])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()

    # 1. vineyard.yaml, every controller, several noise seeds (mean and worst seed)
    main_rows = []
    for name in CONTROLLERS:
        per_seed = []
        for seed in seeds:
            result = evaluate(base.with_overrides({'controller.controller': name,
                                                   'sim.noise_seed': seed}))
            per_seed.append({**summary(result.metrics), 'lost': result.lost})
            print(f'  {name} seed {seed}: {per_seed[-1]["ct_rmse_slip_cm"]:.2f} cm '
                  f'({result.wall_s:.1f} s)', file=sys.stderr, flush=True)
        row = {'controller': name, 'lost': sum(r['lost'] for r in per_seed)}
        for key in per_seed[0]:
            if key != 'lost':
                values = [r[key] for r in per_seed]
                row[key] = sum(values) / len(values)
        row['ct_rmse_slip_cm_worst'] = max(r['ct_rmse_slip_cm'] for r in per_seed)
        main_rows.append(row)
    keys = ['controller', 'ct_rmse_slip_cm', 'ct_rmse_slip_cm_worst', 'ct_max_slip_cm',
            'ct_max_tracking_cm', 'ct_iae_m_s', 'ct_itae_m_s2', 'at_rmse_slip_cm',
            'int_v2_slip', 'int_steer_rate2_slip', 'lost']
    text = [f'### vineyard.yaml (lateral slip 0.2 m/s, 20-140 s), mean of seeds {seeds}\n',
            table(main_rows, keys)]

    # 2. across slip amplitudes (seed 0)
    amp_rows = []
    for amp in amplitudes:
        row: dict[str, object] = {'slip_m_s': amp}
        for name in CONTROLLERS:
            result = evaluate(base.with_overrides({'controller.controller': name,
                                                   'sim.slip_amplitude': amp}),
                              stop_when_lost=True)
            s = summary(result.metrics)
            row[name] = 'lost' if result.lost else round(s['ct_rmse_slip_cm'], 2)
            row[name + '_max'] = 'lost' if result.lost else round(s['ct_max_slip_cm'], 2)
        amp_rows.append(row)
        print(f'  amplitude {amp}: {row}', file=sys.stderr, flush=True)
    text += ['\n### cross-track RMSE during slip [cm] by lateral slip amplitude (seed 0)\n',
             table(amp_rows, ['slip_m_s', *CONTROLLERS]),
             '\n### cross-track max during slip [cm] by lateral slip amplitude (seed 0)\n',
             table(amp_rows, ['slip_m_s', *[c + '_max' for c in CONTROLLERS]])]

    # 3. stability boundary: the largest lateral slip still tracked (bisection)
    boundaries = []
    if not args.no_boundary:
        for name in CONTROLLERS:
            b = stability_boundary(base.with_overrides({'controller.controller': name}),
                                   'sim.slip_amplitude', 0.0, 1.0, 0.01)
            boundaries.append({'controller': name, 'boundary_m_s': b['boundary'],
                               'boundary_x_speed': b['boundary'] / 0.5,
                               'bounded': b['bounded']})
            print(f'  boundary {name}: {b}', file=sys.stderr, flush=True)
        text += ['\n### stability boundary: largest lateral slip tracked (bisection, 0.01 m/s; '
                 'lost = |cross-track| > 1 m after slip starts)\n',
                 table(boundaries, ['controller', 'boundary_m_s', 'boundary_x_speed',
                                    'bounded'])]
    report = '\n'.join(text) + f'\n\n({time.perf_counter() - t0:.0f} s wall)\n'
    print(report)
    (out / 'compare.md').write_text(report)
    (out / 'compare.json').write_text(json.dumps(
        {'vineyard': main_rows, 'amplitudes': amp_rows, 'boundaries': boundaries}, indent=2,
        default=str))
    return 0


if __name__ == '__main__':
    sys.exit(main())
