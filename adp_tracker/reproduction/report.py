"""Markdown of the literal continuous-time runs: outcome, solver agreement, weights (ROS-free).

Used by ``bench/reproduce_paper.py`` (docs/reproduction.md) and ``batch --continuous``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
import sys
from typing import Any

import numpy as np

from adp_tracker.reproduction.paper_ode import PAPER_FINAL_WEIGHTS, PaperOdeResult

__all__ = ['agreement_table', 'continuous_main', 'label', 'outcome_table', 'weights_table']


def label(result: PaperOdeResult) -> str:
    """'package Ŵ(0), Radau rtol 1e-08' (with 'wrapped e_θ' when so)."""
    heading = ', wrapped e_θ' if result.wrap_heading else ''
    s = result.run.settings
    return f'{result.start} Ŵ(0){heading}, {s.method} rtol {s.rtol:.0e}'


def _cross_at(result: PaperOdeResult, t_s: float) -> float:
    errors = result.errors
    t = result.data.t_s
    if 'cross_track' not in errors or t_s > t[-1]:
        return float('nan')
    return float(np.interp(t_s, t, errors['cross_track']))


def _cell(value: float) -> str:
    return '–' if value != value else f'{value:.3f}'


def outcome_table(results: Sequence[PaperOdeResult], onset_s: float) -> str:
    """One row per solve: outcome, end, loss, cross-track before/at the slip onset, cost."""
    lines = ['| Ŵ(0), e_θ, solver (atol = rtol/100) | outcome | solve ended at [s] | lost at '
             '[s] | cross-track at 0 / 10 s / onset [m] | RHS evaluations / Jacobians / '
             'steps | wall [s] |',
             '|---|---|---:|---:|---:|---:|---:|']
    for r in results:
        end = f'{r.run.t_end_s:.4f}'
        lost = '–' if r.lost_at_s is None else f'{r.lost_at_s:.2f}'
        cross = ' / '.join(_cell(_cross_at(r, t)) for t in (0.0, 10.0, onset_s))
        why = (r.run.reason or 'reached the end').replace('|', '\\|')   # a table cell
        lines.append(f'| {label(r)} | {"tracked" if r.tracked else "not tracked"}: '
                     f'{r.run.status} ({why}) | {end} | {lost} | {cross} | {r.run.nfev} / '
                     f'{r.run.njev} / {r.run.n_steps} | {r.run.wall_s:.1f} |')
    return '\n'.join(lines)


def agreement_table(results: Sequence[PaperOdeResult], reference: PaperOdeResult,
                    windows_s: Sequence[float]) -> str:
    """Largest ‖Δ(x, y)‖ [m] and |Δθ| [rad] of each solve against ``reference`` up to a time."""
    head = ' | '.join(f'to {t:g} s' for t in windows_s)
    lines = [f'| solve vs {label(reference)} | {head} | end time difference [s] |',
             '|---|' + '---:|' * (len(windows_s) + 1)]
    for r in results:
        if r is reference:
            continue
        cells = []
        for t_max in windows_s:
            t_common = min(t_max, r.run.t_end_s, reference.run.t_end_s)
            t = np.linspace(0.0, t_common, max(2, int(200 * t_common)))
            a, b = reference.run.states(t)[:4], r.run.states(t)[:4]
            dxy = float(np.max(np.hypot(a[0] - b[0], a[1] - b[1])))
            dth = float(np.max(np.abs(a[2] - b[2])))
            cells.append(f'{dxy:.1e} m, {dth:.1e} rad')
        lines.append(f'| {label(r)} | ' + ' | '.join(cells)
                     + f' | {r.run.t_end_s - reference.run.t_end_s:+.2e} |')
    return '\n'.join(lines)


def weights_table(results: Sequence[PaperOdeResult], onset_s: float) -> str:
    """Ŵ at 0, at the slip onset and at the end of each solve, next to the paper's weights."""
    labels = results[0].data.weight_labels if results else ()
    lines = ['| Ŵ(0), e_θ, solver | t [s] | ' + ' | '.join(labels) + ' | ‖Ŵ − W_paper‖ / '
             '‖W_paper‖ |', '|---|---:|' + '---:|' * (len(labels) + 1)]
    paper = np.array(PAPER_FINAL_WEIGHTS)

    def row(name: str, t: str, w: np.ndarray) -> str:
        rel = float(np.linalg.norm(w - paper) / np.linalg.norm(paper))
        return f'| {name} | {t} | ' + ' | '.join(f'{v:.2f}' for v in w) + f' | {rel:.2f} |'

    lines.append(row('paper (Fig. 7, "converged")', '140', paper))
    for r in results:
        times = [0.0] + ([onset_s] if onset_s < r.run.t_end_s else []) + [r.run.t_end_s]
        lines += [row(label(r), f'{t:.2f}', r.weights_at(t)) for t in times]
    return '\n'.join(lines)


def continuous_main(scenario: Any, start: str, out_dir: str | Path, plots: bool,
                    say: Callable[[str], None]) -> int:
    """`batch --continuous`: solve, analyse into ``out_dir``, print the summary; exit status.

    0 tracked, 3 not tracked (diverged or lost; the results are written), 2 bad scenario.
    """
    from adp_tracker.analysis.report import analyze_run, markdown_table  # noqa: PLC0415
    from adp_tracker.reproduction.paper_ode import run_paper_ode  # noqa: PLC0415

    try:
        result = run_paper_ode(scenario, start)
    except ValueError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    out = Path(out_dir)
    metrics = analyze_run(result.data, out, windows=scenario.windows, plots=plots, quiet=True,
                          label=label(result))
    onset = scenario.sim_config().slip.onset_s
    say(f'continuous-time literal loop ({label(result)}, atol '
        f'{result.run.settings.atol:.0e}): {result.outcome()}')
    text = '\n\n'.join([
        f'# {scenario.name}: the literal method as one ODE\n\n{result.outcome()}',
        outcome_table([result], onset), weights_table([result], onset),
        '## whole solved run\n\n' + markdown_table(metrics['errors'])])
    (out / 'continuous.md').write_text(text + '\n')
    print(text)
    print(f'results: {out}/continuous.md, metrics.json' + (', figures/' if plots else ''))
    return 0 if result.tracked else 3
