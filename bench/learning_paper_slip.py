"""Where the critic's learning does measurable work: the paper's own large slip.

robust_adp against frozen_adp (the same Riccati warm start, adaptation off) on
config/paper.yaml (the paper's slip model D with amplitude 0.5 from 20 s, no actuator limits,
perfect odometry) at several control rates, over the first 60 s and the whole 140 s. Unlike
the centimetre errors of bench/learning_suite.py, the errors here are decimetres, so the law
has a signal. Prints one Markdown table: cross-track RMSE / max during slip, lost (more than
1 m off the path after the slip starts) and the weights' relative change ‖ΔW‖/‖W₀‖.

    PYTHONPATH=. .venv/bin/python bench/learning_paper_slip.py [--rates 50,100,200,1000]
        [--durations 60,140] [--jobs 0] [--mpc] [--set SECTION.KEY=VALUE ...]

``--mpc`` adds mpc on the same runs (issue 24's rate sweep: robust_adp, frozen_adp and mpc at
20–1000 Hz, ``--rates 20,25,40,50,100,125,200,250,500,1000 --durations 140 --mpc``).
"""

from __future__ import annotations

import argparse
from pathlib import Path
import time

import numpy as np

from adp_tracker.runs import sweep as sweeps
from adp_tracker.runs.batch import evaluate
from adp_tracker.runs.scenario import load_scenario, parse_set

ROOT = Path(__file__).resolve().parents[1]
CONTROLLERS = ('robust_adp', 'frozen_adp')


def run_case(spec: sweeps.RunSpec) -> tuple[dict[str, object], dict[str, float]]:
    """One run (in a worker): RMSE and max during slip [m], lost, ‖ΔW‖/‖W₀‖."""
    result = evaluate(spec.scenario, spec.label)
    row, run = result.row(), result.run
    w = run.weights if run is not None else np.zeros((0, 0))
    change = (float(np.linalg.norm(w[-1] - w[0]) / np.linalg.norm(w[0])) if w.shape[0] > 1
              else float('nan'))
    return dict(spec.label), {'rmse': row['cross_track_rmse_m'],
                              'max': row['cross_track_max_m'], 'lost': float(result.lost),
                              'dw': change}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rates', default='50,100,200,1000', help='control rates [Hz]')
    parser.add_argument('--durations', default='60,140', help='run lengths [s]')
    parser.add_argument('--jobs', type=int, default=0, help='processes (0 = one per run)')
    parser.add_argument('--mpc', action='store_true', help='mpc on the same runs too')
    parser.add_argument('--set', action='append', default=[], metavar='SECTION.KEY=VALUE',
                        help='an override of every run (a YAML value), e.g. '
                        'controller.robust.design_for_crab=false')
    args = parser.parse_args()
    common = parse_set(args.set)
    controllers = CONTROLLERS + (('mpc',) if args.mpc else ())
    rates = [float(r) for r in args.rates.split(',')]
    durations = [float(d) for d in args.durations.split(',')]
    base = load_scenario([ROOT / 'config' / 'paper.yaml'])
    specs = []
    for duration in durations:
        for rate in rates:
            for controller in controllers:
                label = {'duration_s': duration, 'control_rate_hz': rate,
                         'controller': controller}
                scenario = base.with_overrides({**common, 'duration_s': duration,
                                                'control_rate_hz': rate,
                                                'controller.controller': controller})
                specs.append(sweeps.RunSpec(len(specs), label, scenario))
    t0 = time.perf_counter()
    jobs = args.jobs if args.jobs > 0 else len(specs)
    with sweeps.process_pool(min(jobs, len(specs))) as pool:
        results = {(lab['duration_s'], lab['control_rate_hz'], lab['controller']): entry
                   for lab, entry in pool.map(run_case, specs)}
    print(f'{len(specs)} runs of config/paper.yaml in {time.perf_counter() - t0:.0f} s')
    print()
    mpc_head, mpc_rule = (' mpc RMSE / max cm |', '---|') if args.mpc else ('', '')
    print('| run | control rate | learning RMSE / max cm | frozen RMSE / max cm | change | '
          f'‖ΔW‖/‖W₀‖ |{mpc_head}')
    print(f'|---|---|---|---|---|---|{mpc_rule}')

    def cell(entry: dict[str, float]) -> str:
        text = f'{100 * entry["rmse"]:.2f} / {100 * entry["max"]:.1f}'
        return text + (' (LOST)' if entry['lost'] else '')

    for duration in durations:
        for rate in rates:
            learn = results[(duration, rate, 'robust_adp')]
            frozen = results[(duration, rate, 'frozen_adp')]
            change = 100.0 * (learn['rmse'] / frozen['rmse'] - 1.0)
            mpc = (f' {cell(results[(duration, rate, "mpc")])} |' if args.mpc else '')
            print(f'| first {duration:g} s | {rate:g} Hz | {cell(learn)} | {cell(frozen)} | '
                  f'{change:+.1f} % | {learn["dw"]:.3g} |{mpc}')


if __name__ == '__main__':
    main()
