"""The end of a path under slip, every controller (batch runs; docs/controller.md, item 7).

A 12 m row at 1 m/s (the drive's top speed: the robot lags the schedule all along) with the
0.2 m/s lateral slip of vineyard.yaml through the end: how far off the row each controller
stops. Then orchard.yaml and headland.yaml at 1 m/s (turns 0.8 m/s), cross-track RMSE
during slip, with the commands' steering-rate sign changes per second and median speed change
per step (a lower RMSE bought with chatter is no gain).

    .venv/bin/python bench/path_end_slip.py [--pythonpath DIR]   # DIR: another tree's code
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import subprocess
import sys
import tempfile

ROOT = Path(__file__).resolve().parents[1]

#: (controller, overrides) of the row's table
ROW_CASES = (
    ('robust_adp', {}), ('frozen_adp', {}), ('mpc', {}), ('lqr_i', {}),
    ('lqr_i', {'controller.lqr_i.slip_compensation': 'observer'}),
    ('pure_pursuit', {'controller.geometric.slip_compensation': 'observer'}),
    ('stanley', {'controller.geometric.slip_compensation': 'observer'}),
    ('rpp', {'controller.geometric.slip_compensation': 'observer'}),
)
FIELD_CASES = (('robust_adp', {}), ('mpc', {}), ('lqr_i', {}),
               ('lqr_i', {'controller.lqr_i.slip_compensation': 'observer'}),
               ('pure_pursuit', {'controller.geometric.slip_compensation': 'observer'}))

_CHILD = r'''
import json, sys
from pathlib import Path
import numpy as np
from adp_tracker.analysis.metrics import run_errors
from adp_tracker.runs.batch import evaluate
from adp_tracker.runs.scenario import load_scenario
config, files, overrides = Path(sys.argv[1]), sys.argv[2], json.loads(sys.argv[3])
scenario = load_scenario([config / f for f in files.split(',')], overrides)
result = evaluate(scenario, stop_when_lost=False)
cross = np.abs(run_errors(result.run)['cross_track'])
slip = result.metrics['windows']['during_slip']
print(json.dumps({'lost': bool(result.lost), 'end_cm': 100.0 * float(cross[-1]),
                  'rmse_cm': 100.0 * slip['errors']['cross_track']['rmse'],
                  'flips': slip['smoothness']['steer_rate_sign_changes_per_s'],
                  'dv': slip['smoothness']['dv_step_p50_m_s']}))
'''


def _run(pythonpath: str, files: str, overrides: dict[str, object]) -> dict[str, float]:
    import json
    env = dict(os.environ, PYTHONPATH=pythonpath)
    out = subprocess.run([sys.executable, '-c', _CHILD, str(ROOT / 'config'), files,
                           json.dumps(overrides)], env=env, cwd=pythonpath, check=True,
                         capture_output=True,
                         text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _label(controller: str, overrides: dict[str, object]) -> str:
    return controller + ('+obs' if any(k.endswith('slip_compensation') for k in overrides)
                         else '')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--pythonpath', default=str(ROOT),
                        help='the tree whose controllers run (e.g. an old copy)')
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        row = Path(tmp) / 'row.csv'
        row.write_text('x_m,y_m\n' + ''.join(f'{0.25 * i:.2f},0.0\n' for i in range(49)))
        base = {'path.waypoints_file': str(row), 'path.speed_m_s': 1.0, 'duration_s': 20.0,
                'sim.initial_x_m': 0.0, 'sim.initial_y_m': 0.0, 'sim.initial_heading_rad': 0.0,
                'sim.slip_start_s': 3.0, 'sim.slip_stop_s': 20.0,
                'analysis.windows.tracking': [0.0, 20.0]}
        print(f'12 m row at 1 m/s, 0.2 m/s slip from 3 s through the end ({args.pythonpath}):')
        for controller, overrides in ROW_CASES:
            r = _run(args.pythonpath, 'vineyard.yaml',
                     {**base, 'controller.controller': controller, **overrides})
            print(f'  {_label(controller, overrides):18s} off the row at the end '
                  f'{r["end_cm"]:6.2f} cm{" (lost)" if r["lost"] else ""}')
    print('at 1 m/s (turns 0.8 m/s), cross-track RMSE during slip, sign changes /s, '
          'median |dv| per step:')
    for field in ('orchard.yaml', 'headland.yaml'):
        for controller, overrides in FIELD_CASES:
            r = _run(args.pythonpath, field, {'path.speed_m_s': 1.0, 'path.turn_speed_m_s': 0.8,
                                               'controller.controller': controller, **overrides})
            lost = ' (lost)' if r['lost'] else ''
            print(f'  {field:14s} {_label(controller, overrides):18s} {r["rmse_cm"]:6.2f} cm'
                  f'{lost}, {r["flips"]:.2f} /s, {r["dv"]:.4f} m/s')


if __name__ == '__main__':
    main()
