"""Command smoothness and tracking of every controller on a scenario (default vineyard.yaml).

Batch runs (no ROS), one per controller variant, over the slip window (``during_slip``:
[20, 140] s on vineyard.yaml): median and p95 of |Δv| per step [m/s], steering-rate sign
changes per second, steering-rate total variation Σ|Δδ̇|/T [rad/s²] (docs/analysis.md,
"Command smoothness") and the cross-track RMSE / max during slip [cm]. Then issue 23's
targets: robust_adp's absolute ones, and for every variant "no worse than before" on each
smoothness figure and an RMSE at most 10 % above before — ``--before`` names the JSON a run
of this script on the old code wrote (``--json``).

    .venv/bin/python bench/bench_smoothness.py [--scenario config/vineyard.yaml]
        [--seeds 0] [--only robust_adp,mpc] [--json out.json] [--before before.json]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
import sys
import time
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'bench'))

import compare_controllers  # noqa: E402

from adp_tracker.runs.batch import evaluate  # noqa: E402
from adp_tracker.runs.scenario import load_scenario  # noqa: E402

VARIANTS = compare_controllers.VARIANTS   # every controller, the baselines with the observer
#: (column, metrics key) of the smoothness figures; smaller is smoother for each
SMOOTH = (('dv_p50_m_s', 'dv_step_p50_m_s'), ('dv_p95_m_s', 'dv_step_p95_m_s'),
          ('flips_per_s', 'steer_rate_sign_changes_per_s'),
          ('steer_tv_rad_s2', 'steer_rate_tv_rad_s2'))
COLUMNS = ('ct_rmse_cm', 'ct_max_cm', *(column for column, _ in SMOOTH))
#: issue 23's absolute targets for robust_adp: column → the largest value allowed
ROBUST_TARGETS = {'dv_p50_m_s': 0.01, 'dv_p95_m_s': 0.03, 'flips_per_s': 3.0,
                  'steer_tv_rad_s2': 1.0, 'ct_rmse_cm': 1.5, 'ct_max_cm': 9.5}
#: a peer's RMSE may grow by at most this factor over its figure before
RMSE_SLACK = 1.10


def figures(metrics: dict[str, Any]) -> dict[str, float]:
    """The columns of one run, during slip (the whole run without slip)."""
    win = metrics['windows']
    slip = win.get('during_slip', win['whole'])
    smooth = slip.get('smoothness', {})
    errors = slip['errors']['cross_track']
    return {'ct_rmse_cm': 100.0 * errors['rmse'], 'ct_max_cm': 100.0 * errors['max_abs'],
            **{column: float(smooth.get(key, math.nan)) for column, key in SMOOTH}}


def measure(scenario_files: list[Path], seeds: list[int], only: set[str]
            ) -> dict[str, dict[str, float]]:
    """Label → mean figures over ``seeds`` (plus ``lost``: the lost seeds)."""
    base = load_scenario(scenario_files)
    out: dict[str, dict[str, float]] = {}
    for label, over in VARIANTS:
        if only and label not in only:
            continue
        runs = []
        t0 = time.perf_counter()
        for seed in seeds:
            result = evaluate(base.with_overrides({**over, 'sim.noise_seed': seed}))
            runs.append({**figures(result.metrics), 'lost': float(result.lost)})
        row = {key: sum(r[key] for r in runs) / len(runs) for key in runs[0]}
        row['lost'] = sum(r['lost'] for r in runs)
        out[label] = row
        print(f'  {label}: {time.perf_counter() - t0:.0f} s', file=sys.stderr, flush=True)
    return out


def _fmt(value: float) -> str:
    return 'nan' if not math.isfinite(value) else f'{value:.3g}' if abs(value) < 0.1 \
        else f'{value:.2f}'


def report(now: dict[str, dict[str, float]], before: dict[str, dict[str, float]] | None
           ) -> tuple[str, bool]:
    """The table (before → now when given) and the targets; (text, all targets met)."""
    lines = ['| controller | ' + ' | '.join(COLUMNS) + ' | lost |',
             '|' + '---|' * (len(COLUMNS) + 2)]
    checks: list[str] = []
    ok = True
    for label, row in now.items():
        old = (before or {}).get(label)
        cells = [(f'{_fmt(old[c])} → {_fmt(row[c])}' if old else _fmt(row[c])) for c in COLUMNS]
        lines.append(f'| {label} | ' + ' | '.join(cells) + f' | {int(row["lost"])} |')
        if label == 'robust_adp':
            for column, limit in ROBUST_TARGETS.items():
                met = row[column] <= limit
                ok &= met
                checks.append(f'robust_adp {column} {_fmt(row[column])} <= {limit}: '
                              f'{"met" if met else "NOT met"}')
        elif old:
            worse = [c for c, _ in SMOOTH if row[c] > old[c] * (1.0 + 1e-9)]
            rmse_ok = row['ct_rmse_cm'] <= RMSE_SLACK * old['ct_rmse_cm']
            met = not worse and rmse_ok and row['lost'] <= old['lost']
            ok &= met
            checks.append(f'{label}: smoothness no worse '
                          f'{"met" if not worse else "NOT met (" + ", ".join(worse) + ")"}; '
                          f'RMSE {_fmt(row["ct_rmse_cm"])} <= 1.1 x {_fmt(old["ct_rmse_cm"])}: '
                          f'{"met" if rmse_ok else "NOT met"}')
    return '\n'.join(lines + [''] + checks), ok


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenario', action='append', type=Path,
                        help='scenario file(s), later ones override (default vineyard.yaml)')
    parser.add_argument('--seeds', default='0', help='odometry-noise seeds, comma-separated')
    parser.add_argument('--only', default='', help='variants to run, comma-separated')
    parser.add_argument('--json', type=Path, help='write the figures here')
    parser.add_argument('--before', type=Path, help='figures of the old code (--json of it)')
    args = parser.parse_args()
    files = args.scenario or [ROOT / 'config' / 'vineyard.yaml']
    seeds = [int(s) for s in args.seeds.split(',')]
    only = {s for s in args.only.split(',') if s}
    now = measure(files, seeds, only)
    if args.json:
        args.json.write_text(json.dumps(now, indent=2))
    before = json.loads(args.before.read_text()) if args.before else None
    text, ok = report(now, before)
    print(f'scenario {", ".join(str(f) for f in files)}, seeds {seeds}, during slip\n')
    print(text)
    print(f'\nall targets met: {ok}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
