"""The paper's results next to ours: Table 1, Fig. 8, boundary, the literal loop as one ODE.

Mode ``discrete`` runs config/paper.yaml through the batch runner (the same modules as the
ROS nodes, so `demo --scenario config/paper.yaml [--controller NAME]` gives the same run):
1. Table 1 (slip amplitude 0.5): RMSE, IE, IAE, ITAE, ISE, ITSE of e_x, e_y, e_θ, e_δ for
   the paper's formulation (`paper_adp`, literal Eq. 25-29) next to the paper's numbers, and
   for `robust_adp` on the same scenario (as the demo runs it, and at its 50 Hz design rate);
2. Fig. 8: slip amplitudes 0.5, 0.7, 0.8 for both formulations (figure + table);
3. the stability boundary (largest amplitude still tracked) by bisection for both.
Mode ``paper_ode``: the literal closed loop (plant, filters, weights) as ONE ODE under
solve_ivp (adp_tracker.reproduction), for the readings of Ŵ(0), several solvers and
tolerances; outcome, solver agreement, weights, Table 1 from the dense output.

    .venv/bin/python bench/reproduce_paper.py [--mode all|discrete|paper_ode]
        [--out runs/reproduction] [--write-docs]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
import shutil
import sys
import time
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from adp_tracker.analysis.metrics import run_errors  # noqa: E402
from adp_tracker.reproduction import report  # noqa: E402
from adp_tracker.reproduction.critic_ode import DivergenceLimits, SolverSettings  # noqa: E402
from adp_tracker.reproduction.paper_ode import (  # noqa: E402
    STEER_GUARD_RAD,
    PaperOdeResult,
    run_paper_ode,
)
from adp_tracker.runs.batch import evaluate, stability_boundary  # noqa: E402
from adp_tracker.runs.scenario import Scenario, load_scenario  # noqa: E402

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
    # exactly `demo --scenario config/paper.yaml --controller robust_adp`: 1 kHz, no limits,
    # the robust formulation's own Q, R (paper.yaml leaves them to each formulation)
    'robust_adp 1 kHz (demo)': {'controller.controller': 'robust_adp'},
    # the same at its design rate (demo: add --set control_rate_hz=50)
    'robust_adp 50 Hz': {'controller.controller': 'robust_adp', 'control_rate_hz': 50.0},
}
GRID = [round(0.1 * i, 1) for i in range(11)]  # amplitudes for the tracked/lost grid
FIG8_RUNS = ('paper_adp 5 kHz', 'robust_adp 50 Hz')
#: the continuous-time solves: (Ŵ(0) start, wrapped e_θ, solver); the first of each start
#: is the reference the others are compared with
_TIGHT, _LOOSE = (1e-8, 1e-10), (1e-6, 1e-8)
ODE_RUNS = (
    ('package', False, SolverSettings('Radau', *_TIGHT)),
    ('package', False, SolverSettings('Radau', *_LOOSE)),
    ('package', False, SolverSettings('LSODA', *_TIGHT)),
    ('package', True, SolverSettings('Radau', *_TIGHT)),
    ('appended', False, SolverSettings('Radau', *_TIGHT)),
    ('appended', False, SolverSettings('Radau', *_LOOSE)),
    ('appended', False, SolverSettings('LSODA', *_TIGHT)),
    ('paper_final', False, SolverSettings('Radau', *_TIGHT)),
)


def fmt(value: float) -> str:
    """Compact number for the tables."""
    if not isinstance(value, float):
        return str(value)
    if math.isnan(value):
        return 'nan'
    if value != 0.0 and (abs(value) >= 1e5 or abs(value) < 1e-3):
        return f'{value:.2e}'
    return f'{value:.2f}'


def table1(results: dict[str, dict[str, Any]]) -> str:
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


def say(text: str) -> None:
    """Progress on stderr."""
    print(text, file=sys.stderr, flush=True)


def _figures(figures: list[Path], write_docs: bool) -> str:
    """Markdown links to the doc's own copies (docs/figures/) or the run's paths."""
    if not write_docs:
        return '\nFigures: ' + ', '.join(f'`{f}`' for f in figures)
    fig_dir = ROOT / 'docs' / 'figures'
    fig_dir.mkdir(exist_ok=True)
    copies = [Path(shutil.copy(f, fig_dir / f.name)) for f in figures]
    return '\n' + '\n'.join(f'![{f.stem}](figures/{f.name})' for f in copies)


def discrete(paper: Scenario, out: Path, amplitudes: list[float], boundary: bool,
             write_docs: bool) -> tuple[list[str], dict[str, Any]]:
    """Table 1, Fig. 8 and the boundary from the batch runner (the ROS path's numbers)."""
    from adp_tracker.analysis import plots  # noqa: PLC0415

    text: list[str] = []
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
        notes += [f'  - {warning}' for warning in result.metrics.get('warnings', [])]
        say(notes[-1])
    text += ['### Table 1: paper.yaml (paper slip D, amplitude 0.5), world-frame errors, '
             'whole run\n', table1(table_results), '', *notes]

    rows = []
    overlays: dict[str, list[Any]] = {name: [] for name in FIG8_RUNS}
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
        say(f'  amplitude {amp}: {row}')
    lines = ['| amplitude | ' + ' | '.join(FIG8_RUNS) + ' |',
             '|---|' + '---|' * len(FIG8_RUNS)]
    lines += ['| ' + ' | '.join(r[k] for k in ('amplitude', *FIG8_RUNS)) + ' |' for r in rows]
    text += ['\n### Fig. 8: slip amplitudes, cross-track RMSE / max during slip [cm]\n',
             '\n'.join(lines)]
    figures = [plots.plot_compare(runs, out / f'fig8_{name.replace(" ", "_")}.png')
               for name, runs in overlays.items()]
    text.append(_figures(figures, write_docs))

    if boundary:
        lines = ['| formulation | largest amplitude tracked | first lost |', '|---|---|---|']
        for name in FIG8_RUNS:
            b = stability_boundary(paper.with_overrides(RUNS[name]),
                                   'sim.slip_amplitude', 0.0, 2.0, 0.01)
            lines.append(f'| {name} | {b["boundary"]:.3f} | '
                         f'{b.get("first_lost", float("nan")):.3f} |')
            say(f'  boundary {name}: {b}')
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
            say(f'  grid {amp}: {cells}')
        text += ['\nTracked or lost on a grid of amplitudes (the bisection above is only '
                 'meaningful where this is monotone):\n', '\n'.join(grid_lines)]
    return text, {k: v['errors'] for k, v in table_results.items()}


def paper_ode_section(paper: Scenario, out: Path, amplitudes: list[float],
                      write_docs: bool) -> tuple[list[str], dict[str, Any]]:
    """The literal loop as one ODE: outcome, agreement, weights, Table 1, figures."""
    from adp_tracker.analysis import plots  # noqa: PLC0415

    onset = paper.sim_config().slip.onset_s
    limits, budget = DivergenceLimits(), ODE_RUNS[0][2]
    results: list[PaperOdeResult] = []
    for start, wrap, settings in ODE_RUNS:
        result = run_paper_ode(paper, start, wrap, settings)
        results.append(result)
        say(f'  ode {report.label(result)}: {result.outcome()} ({result.run.wall_s:.1f} s)')
    references: dict[str, PaperOdeResult] = {}
    for r in results:
        references.setdefault(r.start, r)
    odes = list(references.values())
    text = ['### The literal method as one continuous-time system (solve_ivp)\n',
            f'paper.yaml as above, integrated over [0, {paper.duration_s:g}] s as one ODE '
            '(module `adp_tracker.reproduction`): state y = q (4) + E (its 55 upper-triangle '
            'entries; E and AAᵀ are symmetric) + O (10) + Ŵ (10) = 79, RHS = Eq. 1–2 with the '
            "paper's D, A = −γφ + ∇φ(f + g u), B = eᵀQe + uᵀRu (bound term zero, as the "
            'critic config says), Ė = −ηE + AAᵀ, Ȯ = −ηO + AB, Ŵ̇ = −ξ(EŴ + O), u = Eq. 28; '
            'E(0) = I, O(0) = 1 (all ten entries), e_θ = θ − θ_d as Eq. 25 writes it (the '
            'discrete `paper_adp` wraps it: one row below does too). One solve_ivp per '
            'smooth interval between the curvature joins of the reference and the slip '
            f'switch; terminal events: ‖e‖∞ > {limits.error_norm:g}, ‖Ŵ‖ > '
            f'{limits.weight_norm:g} (where the discrete critic resets), |δ| = '
            f'{STEER_GUARD_RAD:g} rad (tan δ singular at π/2), and a budget of '
            f'{budget.max_steps:,} steps / {budget.max_wall_s:g} s wall per solve. Dense '
            'output sampled at 1 kHz into a RunData for the metrics. Radau takes its Jacobian '
            'by finite differences, 79 RHS evaluations each that solve_ivp does not count '
            'below; LSODA counts its own.\n',
            report.outcome_table(results, onset),
            '\nAgreement between solvers and tolerances (positions and headings from the '
            'dense outputs; each start against its first solve):\n',
            report.agreement_table([r for r in results if r.start == 'package'],
                                   references['package'], (10.0, onset, 40.0, 140.0)),
            '', report.agreement_table([r for r in results if r.start == 'appended'],
                                       references['appended'], (5.0, 9.0)),
            '\nWeights Ŵ (Eq. 30 order) at the start, the slip onset and the end of each '
            "solve, against the paper's converged weights:\n",
            report.weights_table(odes, onset),
            '\nTable 1 from the dense output (metrics over the solved part of the run only: '
            'each solve ended where the table above says):\n',
            table1({f'ODE {r.start} (to {r.run.t_end_s:.1f} s)': r.metrics for r in odes})]
    tracked = [r for r in odes if r.tracked]
    if not tracked:
        text.append(f'\nFig. 8 from the ODE: not produced, no start tracks amplitude '
                    f'{paper.sim["slip_amplitude"]:g}.')
    for r in tracked:
        cells = []
        for amp in amplitudes:
            other = run_paper_ode(paper.with_overrides({'sim.slip_amplitude': amp}), r.start,
                                  r.wrap_heading, r.run.settings)
            cells.append(f'{amp:g}: {other.outcome()}')
        text.append(f'\nFig. 8 from the ODE ({report.label(r)}): ' + '; '.join(cells))
    runs = [(report.label(r), r.data, r.errors) for r in odes]
    figures = [plots.plot_compare(runs, out / 'ode_trajectories.png'),
               plots.plot_weights(references['package'].data, out / 'ode_weights_package.png')]
    text.append(_figures(figures, write_docs))
    summary = {report.label(r): {'outcome': r.outcome(), 't_end_s': r.run.t_end_s,
                                 'lost_at_s': r.lost_at_s, 'nfev': r.run.nfev,
                                 'wall_s': r.run.wall_s, 'weights_end': r.weights_at(
                                     r.run.t_end_s).tolist()} for r in results}
    return text, summary


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--mode', choices=('all', 'discrete', 'paper_ode'), default='all')
    parser.add_argument('--out', default='runs/reproduction')
    parser.add_argument('--amplitudes', default='0.5,0.7,0.8')
    parser.add_argument('--no-boundary', action='store_true')
    parser.add_argument('--write-docs', action='store_true',
                        help='put the results into docs/reproduction.md (blocks "reproduction" '
                             'and "reproduction_ode")')
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    paper = load_scenario([ROOT / 'config' / 'paper.yaml'])
    amplitudes = [float(a) for a in args.amplitudes.split(',')]
    command = ' '.join(['bench/reproduce_paper.py', *sys.argv[1:]]).replace(' --write-docs', '')
    blocks = {}
    if args.mode in ('all', 'discrete'):
        t0 = time.perf_counter()
        text, table = discrete(paper, out, amplitudes, not args.no_boundary, args.write_docs)
        (out / 'table1.json').write_text(json.dumps(table, indent=2, default=str))
        blocks['reproduction'] = '\n'.join(text) + (
            f'\n\n(`{command}`, {time.perf_counter() - t0:.0f} s wall on this machine)\n')
    if args.mode in ('all', 'paper_ode'):
        t0 = time.perf_counter()
        text, summary = paper_ode_section(paper, out, amplitudes, args.write_docs)
        (out / 'paper_ode.json').write_text(json.dumps(summary, indent=2, default=str))
        blocks['reproduction_ode'] = '\n'.join(text) + (
            f'\n\n(`{command}`, {time.perf_counter() - t0:.0f} s wall on this machine)\n')
    for name, body in blocks.items():
        print(body)
        (out / f'{name}.md').write_text(body)
        if args.write_docs:
            from docblock import replace_block  # noqa: PLC0415
            replace_block(ROOT / 'docs' / 'reproduction.md', name, body)
    return 0


if __name__ == '__main__':
    sys.exit(main())
