"""`analyze`: a recorded run (bag) or a `RunData` → metrics.json/csv/md and figures (no rclpy).

    python -m adp_tracker.analysis.report BAG [--out DIR] [--window T0 T1]... [--compare BAG ...]
        [--no-plots] [--strict] [--odom TOPIC] [--path TOPIC] [--cmd TOPIC] [--joints TOPIC]
        [--steer-joint NAME] [--pose-from-tf PARENT CHILD] [--run N|all] [--no-split]
        [--max-speed M_S] [--restart-jump M] [--tracking-mode auto|time|path]

The batch runner calls :func:`analyze_run` with the `RunData` of its loop; the CLI reads the
bag with :func:`adp_tracker.bag.read_runs` first (any rosbag2 bag: topics named or found by
type, a bag spanning a restart split into runs, the last analysed unless ``--run``).
``--strict`` refuses a bag with a warning of a damage code (``adp_tracker.bag.DAMAGE_CODES``:
truncated, corrupted chunk, no footer). A path with several versions (replans) is applied
version by version (:func:`path_errors`). Schema and definitions: docs/analysis.md.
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
from typing import TYPE_CHECKING, Any

import numpy as np

from adp_tracker.analysis.metrics import METRIC_NAMES, compute_metrics, run_errors
from adp_tracker.analysis.smoothness import smoothness_markdown
from adp_tracker.core.rundata import RunData

if TYPE_CHECKING:
    from adp_tracker.bag import BagRuns

__all__ = ['add_bag_arguments', 'analyze_run', 'build_parser', 'json_safe', 'main',
           'markdown_table', 'mode_line',
           'metrics_markdown', 'path_errors', 'printed_tables', 'read_bag_runs', 'version_table',
           'write_csv']

TABLE_ROWS = ('e_x', 'e_y', 'e_theta', 'e_delta', 'cross_track', 'along_track', 'heading')
ROW_TITLES = {'e_x': 'e_x', 'e_y': 'e_y', 'e_theta': 'e_θ', 'e_delta': 'e_δ',
              'cross_track': 'cross-track', 'along_track': 'along-track', 'heading': 'heading'}
TABLE_METRICS = ('rmse', 'ie', 'iae', 'itae', 'ise', 'itse')


def json_safe(value: Any) -> Any:
    """NaN/inf → None (JSON has no NaN), numpy scalars → Python."""
    if isinstance(value, Mapping):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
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
             f"{metrics['n_samples']} state samples; τ = t − t0 in ITAE/ITSE.  \n"
             + mode_line(metrics) + '\n']
    state = metrics.get('state', {})
    if state.get('ground_truth') is False:
        parts.append('state: the robot\'s own estimate (no ground truth): the errors are '
                     'relative to it\n')
    for note in metrics.get('notes', []):
        parts.append(f'- {note}')
    if metrics.get('notes'):
        parts.append('')
    if len(metrics.get('path_versions', [])) > 1:
        parts.append('path versions (each applied from its time on):\n\n'
                     + version_table(metrics['path_versions']) + '\n')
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
        used = block.get('path_versions', [])
        version = (f" (path version{'s' if len(used) > 1 else ''} "
                   f"{', '.join(map(str, used))})" if len(metrics.get('path_versions', [])) > 1
                   and used else '')
        parts.append(f"## {title}: [{_fmt(block['t0_s'])}, {_fmt(block['t1_s'])}] s{version}\n")
        if block['errors']:
            parts.append(markdown_table(block['errors']) + '\n')
        if 'effort' in block:
            eff = block['effort']
            parts.append(f"control effort: ∫v² dt = {_fmt(eff['int_v2'])} m²/s, "
                         f"∫δ̇² dt = {_fmt(eff['int_steer_rate2'])} rad²/s, "
                         f"rms v = {_fmt(eff['rms_v'])} m/s, "
                         f"rms δ̇ = {_fmt(eff['rms_steer_rate'])} rad/s, "
                         f"max |δ̇| = {_fmt(eff['max_abs_steer_rate'])} rad/s\n")
    smooth = smoothness_markdown(metrics['windows'])
    if smooth:
        parts.append('## command smoothness (definitions: docs/analysis.md)\n\n' + smooth + '\n')
    return '\n'.join(parts)


def printed_tables(metrics: Mapping[str, Any],
                   windows: Mapping[str, tuple[float, float]] | None = None) -> str:
    """What ``analyze`` prints: the error tables and the command smoothness.

    The whole-run table, one per window of ``windows`` (the ``--window`` ones), and the
    smoothness of the automatic windows and those.
    """
    if not metrics['errors']:
        parts = ['no tracking errors (no reference path or no state samples)']
    else:
        parts = [mode_line(metrics), markdown_table(metrics['errors'])]
    for name in windows or {}:
        block = metrics['windows'].get(name)
        if block and block['errors']:
            parts.append(f"{name.replace('_', ' ')}: [{_fmt(block['t0_s'])}, "
                         f"{_fmt(block['t1_s'])}] s\n" + markdown_table(block['errors']))
    smooth = smoothness_markdown(metrics['windows'],
                                 ['whole', 'before_slip', 'during_slip', *(windows or {})])
    if smooth:
        parts.append('command smoothness\n' + smooth)
    return '\n'.join(parts)


def mode_line(metrics: Mapping[str, Any]) -> str:
    """Which tracking mode the errors are of (docs/reference.md, path following)."""
    if metrics.get('tracking_mode') == 'path':
        return ('tracking mode: path (path following: the errors, along-track included, are '
                'against the reference point the controller tracked, its delayed schedule)')
    return 'tracking mode: time (the errors are against the clock reference q_d(t))'


def version_table(versions: Sequence[Mapping[str, Any]]) -> str:
    """The path versions as a Markdown table (index, span, samples, length, label)."""
    lines = ['| version | from [s] | to [s] | samples | length [m] | path |',
             '|---:|---:|---:|---:|---:|---|']
    for v in versions:
        lines.append(f"| {v['index']} | {_fmt(v['t_from_s'])} | {_fmt(v['t_to_s'])} | "
                     f"{v['n_samples']} | {_fmt(v['length_m'])} | {v['label']} |")
    return '\n'.join(lines)


def path_errors(run: RunData) -> dict[str, np.ndarray]:
    """:func:`~adp_tracker.analysis.metrics.run_errors`, each path version over its span.

    One version (or none): exactly ``run_errors(run)``. Several: the samples of each span are
    measured against that version (the progress search restarts on each).
    """
    if len(run.path_versions) <= 1 or run.t_s.size == 0:
        return run_errors(run)
    out: dict[str, np.ndarray] = {}
    for i, t0, t1 in run.version_spans():
        idx = np.flatnonzero((run.t_s >= t0) & (run.t_s < t1))
        if idx.size == 0:
            continue
        part = run_errors(RunData(t_s=run.t_s[idx], q=run.q[idx],
                                  path=run.path_versions[i].path,
                                  tracking_mode=run.tracking_mode,
                                  reference_t_s=run.reference_t_s,
                                  reference_s_m=run.reference_s_m))
        for name, e in part.items():
            out.setdefault(name, np.full(run.t_s.size, np.nan))[idx] = e
    return out


def _versions_info(run: RunData, metrics: dict[str, Any]) -> None:
    """Which path version each window used (``path_versions`` in metrics.json)."""
    spans = run.version_spans()
    info = []
    for (i, t0, t1), version in zip(spans, run.path_versions, strict=True):
        n = int(np.sum((run.t_s >= t0) & (run.t_s < t1)))
        info.append({'index': i, 'label': version.label, 't_from_s': version.t_from_s,
                     't_to_s': t1, 'n_samples': n, 'length_m': version.path.length_m,
                     'stamped': bool(version.path.stamped)})
    metrics['path_versions'] = info
    for block in metrics['windows'].values():
        a, b = block['t0_s'], block['t1_s']
        block['path_versions'] = [
            i for i, t0, t1 in spans
            if np.any((run.t_s >= max(t0, a)) & (run.t_s < t1) & (run.t_s <= b))]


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
                label: str = 'this run', info: Mapping[str, Any] | None = None
                ) -> dict[str, Any]:
    """Metrics (and figures) of ``run`` into ``out_dir``; returns the metrics dict.

    Writes ``metrics.json`` (NaN as null), ``metrics.csv``, ``metrics.md`` and, with
    ``plots``, PNGs into ``out_dir/figures``; ``compare`` = other (label, run) pairs to
    overlay (Fig. 8; ``run`` itself is included first, as ``label``). Prints the whole-run
    table, those of ``windows`` and the command smoothness unless ``quiet``. The dict also
    holds ``warnings``, ``state`` (source, whether it is ground truth), ``notes``,
    ``path_versions`` (with each window's), ``figures`` (file names), ``timing_s`` (errors,
    figures) and the items of ``info`` (e.g. ``run``).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    errors = path_errors(run)
    metrics = compute_metrics(run, windows=windows, errors=errors)
    metrics['state'] = {'source': run.source, 'ground_truth': run.ground_truth}
    metrics['notes'] = list(run.notes)
    if run.path_versions:
        _versions_info(run, metrics)
    metrics.update(info or {})
    metrics['warnings'] = list(run.warnings)
    t_metrics = time.perf_counter()
    figures: list[Path] = []
    if plots:
        from adp_tracker.analysis import plots as plotting

        others = [(label, other, path_errors(other)) for label, other in compare]
        overlay = [(label, run, errors), *others] if others else []
        figures = plotting.make_figures(run, errors, metrics, out / 'figures', overlay)
    t_plots = time.perf_counter()
    metrics['figures'] = [str(f.relative_to(out)) for f in figures]
    metrics['timing_s'] = {'metrics': t_metrics - t_start, 'figures': t_plots - t_metrics}
    (out / 'metrics.json').write_text(json.dumps(json_safe(metrics), indent=2) + '\n')
    write_csv(metrics, out / 'metrics.csv')
    text = metrics_markdown(metrics)
    (out / 'metrics.md').write_text(text)
    if not quiet:
        print(f'{run.source}')
        for note in run.notes:
            print(f'  {note}')
        for warning in run.warnings:
            print(f'warning: {warning}')
        if run.missing:
            print('missing topics: ' + ', '.join(run.missing))
        print(printed_tables(metrics, windows))
        print(f'wrote {out}/metrics.json, metrics.csv, metrics.md'
              + (f' and {len(figures)} figures' if figures else ''))
    return metrics


def add_bag_arguments(parser: argparse.ArgumentParser, *, wheelbase: bool = True) -> None:
    """The bag-reading options shared by ``analyze`` and ``replay`` (topics, runs, model).

    ``wheelbase`` False leaves out ``--wheelbase`` (replay takes the controller model's).
    """
    from adp_tracker.bag.restarts import (  # the bag package: rosbags
        DEFAULT_MAX_SPEED_M_S,
        RESTART_JUMP_M,
    )
    group = parser.add_argument_group('bag topics (default: found by message type, printed)')
    group.add_argument('--odom', metavar='TOPIC', help='odometry (nav_msgs/Odometry) as the state')
    group.add_argument('--path', metavar='TOPIC', help='the path (nav_msgs/Path); replans count')
    group.add_argument('--cmd', metavar='TOPIC',
                       help='commands: Twist(Stamped) or AckermannDrive(Stamped)')
    group.add_argument('--joints', metavar='TOPIC', help='joint states (sensor_msgs/JointState)')
    group.add_argument('--steer-joint', metavar='NAME',
                       help='the joint whose position is the steering angle')
    group.add_argument('--pose-from-tf', nargs=2, metavar=('PARENT', 'CHILD'),
                       help='the state from /tf (e.g. map base_link) instead of odometry')
    runs = parser.add_argument_group('runs (a bag spanning a restart holds several)')
    runs.add_argument('--run', default='last', metavar='N|all|last',
                      help='which run: 1-based index, all, or last (default)')
    runs.add_argument('--no-split', action='store_true',
                      help='read the bag as one run (no restart detection)')
    runs.add_argument('--max-speed', type=float, default=DEFAULT_MAX_SPEED_M_S, metavar='M_S',
                      help='fastest plausible motion for the restart test [m/s] '
                      f'(default {DEFAULT_MAX_SPEED_M_S:g})')
    runs.add_argument('--restart-jump', type=float, default=RESTART_JUMP_M, metavar='M',
                      help='a jump beyond --max-speed this large [m] is a restart, a smaller '
                      f'one is reported only (default {RESTART_JUMP_M:g})')
    parser.add_argument('--strict', action='store_true',
                        help='fail on a truncated/corrupted bag instead of using what is readable')
    if wheelbase:
        parser.add_argument('--wheelbase', type=float, default=0.8, help='wheelbase L [m]')
    parser.add_argument('--speed', type=float, default=0.5,
                        help='reference speed for an unstamped path [m/s]')
    parser.add_argument('--tracking-mode', choices=('auto', 'time', 'path'), default='auto',
                        help='how the controller advanced its reference: time (q_d(t)), path '
                        '(path following: errors against the point it tracked), auto (path '
                        'when its tracking_error says so or every path is unstamped)')


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f'{name} {value}: must be > 0')


def read_bag_runs(args: argparse.Namespace, bag: str, *, wheelbase_m: float | None = None
                  ) -> tuple[BagRuns, list[int]]:
    """The runs of ``bag`` as the options of :func:`add_bag_arguments` ask, and which to use.

    Raises ValueError for a bad option and BagError for an unreadable bag.
    """
    from adp_tracker.bag import TopicMapping, read_runs

    wheelbase = args.wheelbase if wheelbase_m is None else wheelbase_m
    for name, value in (('--wheelbase', wheelbase), ('--speed', args.speed),
                        ('--max-speed', args.max_speed), ('--restart-jump', args.restart_jump)):
        _positive(name, value)
    mapping = TopicMapping(odom=args.odom, path=args.path, cmd=args.cmd, joints=args.joints,
                           steer_joint=args.steer_joint,
                           pose_from_tf=tuple(args.pose_from_tf) if args.pose_from_tf else None)
    runs = read_runs(bag, mapping=mapping, wheelbase_m=wheelbase, speed_m_s=args.speed,
                     strict=args.strict, max_speed_m_s=args.max_speed,
                     restart_jump_m=args.restart_jump, split=not args.no_split,
                     tracking_mode=args.tracking_mode)
    n = len(runs.runs)
    choice = str(args.run).strip().lower()
    if choice == 'all':
        return runs, list(range(n))
    if choice == 'last':
        return runs, [n - 1]
    if not choice.isdigit() or not 1 <= int(choice) <= n:
        raise ValueError(f'--run {args.run}: expected 1..{n}, all or last (the bag holds {n} '
                         f'run{"s" if n > 1 else ""})')
    return runs, [int(choice) - 1]


def build_parser() -> argparse.ArgumentParser:
    """The `analyze` command line."""
    parser = argparse.ArgumentParser(
        prog='analyze', description='Tracking metrics and figures of a recorded run (bag).')
    parser.add_argument('bag', help='rosbag2 directory (sqlite3 or MCAP) or .mcap file')
    parser.add_argument('--out', help='output directory (default: <bag>_analysis)')
    parser.add_argument('--window', nargs=2, type=float, action='append', default=[],
                        metavar=('T0', 'T1'), help='an extra metrics window [s] (repeatable)')
    parser.add_argument('--compare', nargs='+', default=[], metavar='BAG',
                        help='other bags to overlay (Fig. 8; their last run, same topics)')
    parser.add_argument('--no-plots', action='store_true', help='metrics only')
    add_bag_arguments(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    """CLI entry point; returns the exit status (0 ok, 2 unreadable input or bad option)."""
    from adp_tracker.bag import BagError

    args = build_parser().parse_args(argv)
    out = Path(args.out) if args.out else Path(str(Path(args.bag)).rstrip('/') + '_analysis')
    windows = {}
    for t0, t1 in args.window:
        if not (math.isfinite(t0) and math.isfinite(t1)) or t0 > t1:
            print(f'analyze: --window {t0} {t1}: need finite T0 <= T1', file=sys.stderr)
            return 2
        windows[f'window_{t0:g}_{t1:g}'] = (t0, t1)
    try:
        runs, chosen = read_bag_runs(args, args.bag)
        compare = [(Path(b).name, read_bag_runs(args, b)[0].runs[-1]) for b in args.compare]
    except (BagError, ValueError) as exc:
        print(f'analyze: {exc}', file=sys.stderr)
        return 2
    n = len(runs.runs)
    if n > 1:
        print(f'the bag holds {n} runs: '
              + '; '.join(r.describe() for r in runs.split.restarts))
        print(f'analysing run{"s" if len(chosen) > 1 else ""} '
              + ', '.join(str(i + 1) for i in chosen)
              + ('' if len(chosen) > 1 else ' (--run N or --run all for the others)'))
    if compare:
        labels = [Path(args.bag).name] + [label for label, _ in compare]
        print('comparing ' + ', '.join(labels))
    label = Path(str(args.bag).rstrip('/')).name
    restarts = [r.describe() for r in runs.split.restarts]
    index = []
    for i in chosen:
        target = out / f'run_{i + 1}' if len(chosen) > 1 else out
        metrics = analyze_run(runs.runs[i], target, windows=windows, plots=not args.no_plots,
                              compare=compare, label=label,
                              info={'run': {'index': i + 1, 'of': n, 'restarts': restarts}})
        index.append({'index': i + 1, 'dir': target.name, 't0_s': metrics['t0_s'],
                      't1_s': metrics['t1_s'], 'n_samples': metrics['n_samples']})
    if len(chosen) > 1:
        (out / 'runs.json').write_text(json.dumps(json_safe(
            {'bag': str(args.bag), 'restarts': restarts, 'runs': index}), indent=2) + '\n')
        print(f'wrote {out}/runs.json')
    return 0


if __name__ == '__main__':
    sys.exit(main())
