"""The paper's results side by side with ours: Table 1, Fig. 8, the stability boundary.

Runs config/paper.yaml through the batch runner (the same modules as the ROS nodes):
1. Table 1 (slip amplitude 0.5): RMSE, IE, IAE, ITAE, ISE, ITSE of e_x, e_y, e_θ, e_δ for
   the paper's formulation (`paper_adp`, literal Eq. 25-29) next to the paper's numbers, and
   for `robust_adp` on the same scenario;
2. Fig. 8: slip amplitudes 0.5, 0.7, 0.8 for both formulations (figure + table);
3. the stability boundary (largest amplitude still tracked) by bisection for both.

    .venv/bin/python bench/reproduce_paper.py [--out runs/reproduction] [--write-docs]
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
from adp_tracker.metrics import run_errors  # noqa: E402
from adp_tracker.scenario import load_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PAPER_TABLE1 = {  # the paper's Table 1 (slip amplitude 0.5)
    'e_x': (0.21, -6.94, 21.69, 924.10, 6.40, 130.67),
    'e_y': (0.07, -2.15, 6.35, 256.34, 0.69, 19.00),
    'e_theta': (0.02, -0.63, 2.21, 91.99, 0.07, 1.85),
    'e_delta': (0.01, 0.2, 0.67, 29.75, 0.01, 0.32),
}
METRICS = ('rmse', 'ie', 'iae', 'itae', 'ise', 'itse')
#: the runs compared: label -> overrides of paper.yaml. paper.yaml itself runs the paper's
#: controller at 1 kHz; 5 kHz (0.2 ms) is the period at which it stays numerically bounded
#: (docs/controller.md), the most favourable faithful case.
RUNS = {
    'paper_adp 1 kHz': {'controller.controller': 'paper_adp'},
    'paper_adp 5 kHz': {'controller.controller': 'paper_adp', 'control_rate_hz': 5000.0,
                        'sim.physics_dt_s': 0.0002},
    # the robust formulation with its own Q, R (paper.yaml sets the paper's Q = I, R = 0.01 I)
    # at its design rate of 50 Hz (same plant: 1 ms RK4, the paper's slip, no limits)
    'robust_adp': {'controller.controller': 'robust_adp', 'controller.critic.q_diag': [],
                   'controller.critic.r_diag': [], 'control_rate_hz': 50.0},
}
GRID = [round(0.1 * i, 1) for i in range(11)]  # amplitudes for the tracked/lost grid
FIG8_RUNS = ('paper_adp 5 kHz', 'robust_adp')


def fmt(value: float) -> str:
    """Compact number for the tables."""
    if not isinstance(value, float):
        return str(value)
    if math.isnan(value):
        return 'nan'
    if value != 0.0 and (abs(value) >= 1e5 or abs(value) < 1e-3):
        return f'{value:.2e}'
    return f'{value:.2f}'


def table1(results: dict[str, dict]) -> str:
    """Table 1 layout: one row per error and source."""
    lines = ['| error | source | RMSE | IE | IAE | ITAE | ISE | ITSE |',
             '|---|---|---:|---:|---:|---:|---:|---:|']
    for name, paper in PAPER_TABLE1.items():
        lines.append(f'| {name} | paper | ' + ' | '.join(f'{v:g}' for v in paper) + ' |')
        for label, metrics in results.items():
            errors = metrics['errors'][name]
            lines.append(f'| {name} | {label} | '
                         + ' | '.join(fmt(errors[m]) for m in METRICS) + ' |')
    return '\n'.join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--out', default='runs/reproduction')
    parser.add_argument('--amplitudes', default='0.5,0.7,0.8')
    parser.add_argument('--no-boundary', action='store_true')
    parser.add_argument('--write-docs', action='store_true',
                        help='put the results into docs/reproduction.md (block "reproduction")')
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    paper = load_scenario([ROOT / 'config' / 'paper.yaml'])
    text = []

    # 1. Table 1
    table_results = {}
    notes = []
    for name, overrides in RUNS.items():
        result = evaluate(paper.with_overrides(overrides))
        table_results[name] = result.metrics
        state = 'LOST' if result.lost else 'tracked'
        slip = result.metrics['windows'].get('during_slip')
        cross = result.metrics['errors']['cross_track']
        where = 'whole run'
        if slip is not None:
            cross, where = slip['errors']['cross_track'], 'during slip'
        notes.append(f'- `{name}`: {state}; run ended at t = {result.metrics["t1_s"]:.3f} s; '
                     f'cross-track ({where}) RMSE {fmt(100 * cross["rmse"])} cm, max '
                     f'{fmt(100 * cross["max_abs"])} cm ({result.wall_s:.1f} s wall)')
        for warning in result.metrics.get('warnings', []):
            notes.append(f'  - {warning}')
        print(notes[-1], file=sys.stderr, flush=True)
    text += ['### Table 1: paper.yaml (paper slip D, amplitude 0.5), world-frame errors, '
             'whole run\n',
             table1(table_results), '', *notes]

    # 2. Fig. 8: amplitudes
    amplitudes = [float(a) for a in args.amplitudes.split(',')]
    rows = []
    overlays = {name: [] for name in FIG8_RUNS}
    for amp in amplitudes:
        row: dict[str, str] = {'amplitude': f'{amp:g}'}
        for name in FIG8_RUNS:
            scenario = paper.with_overrides({**RUNS[name], 'sim.slip_amplitude': amp})
            result = evaluate(scenario, stop_when_lost=True)
            window = result.metrics['windows'].get('during_slip', result.metrics['windows']
                                                   ['whole'])
            slip = window['errors']['cross_track']
            t_end = result.metrics['t1_s']
            if result.lost and t_end < paper.duration_s - 1e-6:
                row[name] = f'LOST at t = {t_end:.1f} s'
            elif result.lost:
                row[name] = f'LOST (max {slip["max_abs"]:.2f} m)'
            else:
                row[name] = f'{100 * slip["rmse"]:.2f} / {100 * slip["max_abs"]:.2f}'
            overlays[name].append((f'{name} D={amp:g}', result.run, run_errors(result.run)))
        rows.append(row)
        print(f'  amplitude {amp}: {row}', file=sys.stderr, flush=True)
    lines = ['| amplitude | ' + ' | '.join(FIG8_RUNS) + ' |',
             '|---|' + '---|' * len(FIG8_RUNS)]
    lines += ['| ' + ' | '.join(r[k] for k in ('amplitude', *FIG8_RUNS)) + ' |'
              for r in rows]
    text += ['\n### Fig. 8: slip amplitudes, cross-track RMSE / max during slip [cm]\n',
             '\n'.join(lines)]
    from adp_tracker import plots
    figures = []
    for name, runs in overlays.items():
        figures.append(plots.plot_compare(runs, out / f'fig8_{name.replace(" ", "_")}.png'))
    if args.write_docs:  # the doc links its own copies, so a fresh clone shows them
        import shutil
        fig_dir = ROOT / 'docs' / 'figures'
        fig_dir.mkdir(exist_ok=True)
        figures = [Path(shutil.copy(f, fig_dir / f.name)) for f in figures]
        text.append('\n' + '\n'.join(f'![{f.stem}](figures/{f.name})' for f in figures))
    else:
        text.append('\nFigures: ' + ', '.join(f'`{f}`' for f in figures))

    # 3. stability boundary
    if not args.no_boundary:
        lines = ['| formulation | largest amplitude tracked | first lost |', '|---|---|---|']
        for name in FIG8_RUNS:
            b = stability_boundary(paper.with_overrides(RUNS[name]),
                                   'sim.slip_amplitude', 0.0, 2.0, 0.01)
            lines.append(f'| {name} | {b["boundary"]:.3f} | '
                         f'{b.get("first_lost", float("nan")):.3f} |')
            print(f'  boundary {name}: {b}', file=sys.stderr, flush=True)
        text += ['\n### Stability boundary on paper.yaml (bisection to 0.01; lost = '
                 '|cross-track| > 1 m after slip starts)\n', '\n'.join(lines)]
        # bisection assumes "lost" is monotone in the amplitude; the grid shows whether it is
        grid_lines = ['| amplitude | ' + ' | '.join(FIG8_RUNS) + ' |',
                      '|---|' + '---|' * len(FIG8_RUNS)]
        for amp in GRID:
            cells = []
            for name in FIG8_RUNS:
                r = evaluate(paper.with_overrides({**RUNS[name], 'sim.slip_amplitude': amp}),
                             stop_when_lost=True)
                cells.append('lost' if r.lost else 'tracked')
            grid_lines.append(f'| {amp:g} | ' + ' | '.join(cells) + ' |')
            print(f'  grid {amp}: {cells}', file=sys.stderr, flush=True)
        text += ['\nTracked or lost on a grid of amplitudes (the bisection above is only '
                 'meaningful where this is monotone):\n', '\n'.join(grid_lines)]

    command = ' '.join(['bench/reproduce_paper.py', *sys.argv[1:]]).replace(' --write-docs', '')
    report = '\n'.join(text) + (f'\n\n(`{command}`, {time.perf_counter() - t0:.0f} s wall '
                                f'on this machine)\n')
    print(report)
    (out / 'reproduction.md').write_text(report)
    (out / 'table1.json').write_text(json.dumps(
        {k: v['errors'] for k, v in table_results.items()}, indent=2, default=str))
    if args.write_docs:
        from docblock import replace_block
        replace_block(ROOT / 'docs' / 'reproduction.md', 'reproduction', report)
    return 0


if __name__ == '__main__':
    sys.exit(main())
