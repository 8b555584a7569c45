"""`analyze`: a recorded run (bag) or a `RunData` → metrics.json/csv/md and figures (no rclpy).

    python -m adp_tracker.analysis BAG [--out DIR] [--window T0 T1]... [--compare BAG ...]
                                       [--no-plots] [--strict]

The batch runner calls :func:`analyze_run` with the `RunData` of its loop; the CLI reads the
bag with :func:`adp_tracker.bag.read_run` first. ``--strict`` refuses a bag with a warning of
a damage code (``adp_tracker.bag.DAMAGE_CODES``: truncated, corrupted chunk, no footer).
Schema and definitions: docs/analysis.md.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
import csv
import json
import math
from pathlib import Path
import sys
import time
from typing import Any

import numpy as np

from adp_tracker.metrics import METRIC_NAMES, compute_metrics, run_errors
from adp_tracker.rundata import RunData

TABLE_ROWS = ('e_x', 'e_y', 'e_theta', 'e_delta', 'cross_track', 'along_track', 'heading')
ROW_TITLES = {'e_x': 'e_x', 'e_y': 'e_y', 'e_theta': 'e_θ', 'e_delta': 'e_δ',
              'cross_track': 'cross-track', 'along_track': 'along-track', 'heading': 'heading'}
TABLE_METRICS = ('rmse', 'ie', 'iae', 'itae', 'ise', 'itse')


def _json_safe(value: Any) -> Any:
    """NaN/inf → None (JSON has no NaN), numpy scalars → Python."""
    if isinstance(value, Mapping):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _fmt(value: float) -> str:
    if value is None or not math.isfinite(value):
        return '–'
    return f'{value:.4g}' if abs(value) < 1e5 else f'{value:.3e}'


def markdown_table(errors: Mapping[str, Mapping[str, float]]) -> str:
    """Table 1 layout: rows = errors, columns RMSE IE IAE ITAE ISE ITSE (+ max |e|)."""
    head = '| error | RMSE | IE | IAE | ITAE | ISE | ITSE | max \\|e\\| |'
    lines = [head, '|---|' + '---:|' * (len(TABLE_METRICS) + 1)]
    for name in [n for n in TABLE_ROWS if n in errors] + [n for n in errors
                                                          if n not in TABLE_ROWS]:
        m = errors[name]
        cells = [_fmt(m[k]) for k in (*TABLE_METRICS, 'max_abs')]
        lines.append(f'| {ROW_TITLES.get(name, name)} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def metrics_markdown(metrics: Mapping[str, Any]) -> str:
    """metrics.md: the whole-run table, one table per other window, effort, notes."""
    parts = [f"# Tracking metrics\n\nsource: {metrics.get('source', '')}  \n"
             f"run: t0 = {_fmt(metrics['t0_s'])} s to t1 = {_fmt(metrics['t1_s'])} s, "
             f"{metrics['n_samples']} state samples; τ = t − t0 in ITAE/ITSE.\n"]
    if metrics.get('slip_intervals_s'):
        spans = ', '.join(f'[{_fmt(a)}, {_fmt(b)}] s' for a, b in metrics['slip_intervals_s'])
        parts.append(f'slip active: {spans}\n')
    if metrics.get('missing'):
        parts.append('missing topics: ' + ', '.join(metrics['missing']) + '\n')
    for warning in metrics.get('warnings', []):
        parts.append(f'**warning**: {warning}\n')
    if not metrics['errors']:
        parts.append('No tracking errors: the run has no reference path or no state samples.\n')
    for wname, block in metrics['windows'].items():
        if not block['errors'] and wname != 'whole':
            continue
        title = 'whole run' if wname == 'whole' else wname.replace('_', ' ')
        parts.append(f"## {title}: [{_fmt(block['t0_s'])}, {_fmt(block['t1_s'])}] s\n")
        if block['errors']:
            parts.append(markdown_table(block['errors']) + '\n')
        if 'effort' in block:
            eff = block['effort']
            parts.append(f"control effort: ∫v² dt = {_fmt(eff['int_v2'])} m²/s, "
                         f"∫δ̇² dt = {_fmt(eff['int_steer_rate2'])} rad²/s, "
                         f"rms v = {_fmt(eff['rms_v'])} m/s, "
                         f"rms δ̇ = {_fmt(eff['rms_steer_rate'])} rad/s, "
                         f"max |δ̇| = {_fmt(eff['max_abs_steer_rate'])} rad/s\n")
    return '\n'.join(parts)


def write_csv(metrics: Mapping[str, Any], path: Path) -> None:
    """metrics.csv: one row per (window, error): window,t0_s,t1_s,error,<metrics>,n."""
    cols = (*METRIC_NAMES, 'n', 'n_nonfinite')
    with path.open('w', newline='') as fh:
        writer = csv.writer(fh)
        writer.writerow(('window', 't0_s', 't1_s', 'error', *cols))
        for wname, block in metrics['windows'].items():
            for ename, m in block['errors'].items():
                writer.writerow((wname, repr(block['t0_s']), repr(block['t1_s']), ename,
                                 *(repr(float(m[c])) for c in cols)))


def analyze_run(run: RunData, out_dir: str | Path,
                windows: Mapping[str, tuple[float, float]] | None = None, plots: bool = True,
                compare: Sequence[tuple[str, RunData]] = (), quiet: bool = False,
                label: str = 'this run') -> dict[str, Any]:
    """Metrics (and figures) of ``run`` into ``out_dir``; returns the metrics dict.

    Writes ``metrics.json`` (NaN as null), ``metrics.csv``, ``metrics.md`` and, with
    ``plots``, PNGs into ``out_dir/figures``; ``compare`` = other (label, run) pairs to
    overlay (Fig. 8; ``run`` itself is included first, as ``label``). Prints the whole-run
    table unless ``quiet``. The dict also holds ``warnings``, ``figures`` (file names) and
    ``timing_s`` (errors, figures).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    errors = run_errors(run)
    metrics = compute_metrics(run, windows=windows, errors=errors)
    metrics['warnings'] = list(run.warnings)
    t_metrics = time.perf_counter()
    figures: list[Path] = []
    if plots:
        from adp_tracker import plots as plotting

        others = [(label, other, run_errors(other)) for label, other in compare]
        overlay = [(label, run, errors), *others] if others else []
        figures = plotting.make_figures(run, errors, metrics, out / 'figures', overlay)
    t_plots = time.perf_counter()
    metrics['figures'] = [str(f.relative_to(out)) for f in figures]
    metrics['timing_s'] = {'metrics': t_metrics - t_start, 'figures': t_plots - t_metrics}
    (out / 'metrics.json').write_text(json.dumps(_json_safe(metrics), indent=2) + '\n')
    write_csv(metrics, out / 'metrics.csv')
    text = metrics_markdown(metrics)
    (out / 'metrics.md').write_text(text)
    if not quiet:
        print(f'{run.source}')
        for warning in run.warnings:
            print(f'warning: {warning}')
        if run.missing:
            print('missing topics: ' + ', '.join(run.missing))
        print(markdown_table(metrics['errors']) if metrics['errors']
              else 'no tracking errors (no reference path or no state samples)')
        print(f'wrote {out}/metrics.json, metrics.csv, metrics.md'
              + (f' and {len(figures)} figures' if figures else ''))
    return metrics


def build_parser() -> argparse.ArgumentParser:
    """The `analyze` command line."""
    parser = argparse.ArgumentParser(
        prog='analyze', description='Tracking metrics and figures of a recorded run (bag).')
    parser.add_argument('bag', help='rosbag2 directory or .mcap file')
    parser.add_argument('--out', help='output directory (default: <bag>_analysis)')
    parser.add_argument('--window', nargs=2, type=float, action='append', default=[],
                        metavar=('T0', 'T1'), help='an extra metrics window [s] (repeatable)')
    parser.add_argument('--compare', nargs='+', default=[], metavar='BAG',
                        help='other bags to overlay (Fig. 8)')
    parser.add_argument('--no-plots', action='store_true', help='metrics only')
    parser.add_argument('--strict', action='store_true',
                        help='fail on a truncated/corrupted bag instead of using what is readable')
    parser.add_argument('--wheelbase', type=float, default=0.8, help='wheelbase L [m]')
    parser.add_argument('--speed', type=float, default=0.5,
                        help='reference speed for an unstamped path [m/s]')
    return parser


def main(argv: list[str] | None = None) -> int:
    """CLI entry point; returns the exit status (0 ok, 2 unreadable input)."""
    from adp_tracker.bag import BagError, read_run

    args = build_parser().parse_args(argv)
    out = Path(args.out) if args.out else Path(str(Path(args.bag)).rstrip('/') + '_analysis')
    for name, value in (('--wheelbase', args.wheelbase), ('--speed', args.speed)):
        if not (math.isfinite(value) and value > 0.0):
            print(f'analyze: {name} {value}: must be > 0', file=sys.stderr)
            return 2
    windows = {}
    for t0, t1 in args.window:
        if not (math.isfinite(t0) and math.isfinite(t1)) or t0 > t1:
            print(f'analyze: --window {t0} {t1}: need finite T0 <= T1', file=sys.stderr)
            return 2
        windows[f'window_{t0:g}_{t1:g}'] = (t0, t1)
    try:
        run = read_run(args.bag, wheelbase_m=args.wheelbase, speed_m_s=args.speed,
                       strict=args.strict)
        compare = [(Path(b).name, read_run(b, wheelbase_m=args.wheelbase,
                                           speed_m_s=args.speed)) for b in args.compare]
    except BagError as exc:
        print(f'analyze: {exc}', file=sys.stderr)
        return 2
    if compare:
        labels = [Path(args.bag).name] + [label for label, _ in compare]
        print('comparing ' + ', '.join(labels))
    analyze_run(run, out, windows=windows, plots=not args.no_plots, compare=compare,
                label=Path(str(args.bag).rstrip('/')).name)
    return 0


if __name__ == '__main__':
    sys.exit(main())
