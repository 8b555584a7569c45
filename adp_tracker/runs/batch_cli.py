"""`ros2 run adp_tracker batch`: the batch runner's command line (runs, sweeps, bisection).

    ros2 run adp_tracker batch --scenario config/vineyard.yaml --out runs/batch
        --sweep sim.slip_amplitude=0.1,0.2,0.3 --sweep controller.controller=robust_adp,stanley
        --seeds 0:10 --jobs 2          # or --executor dask://HOST:PORT; --list-keys for keys

The runs themselves are :mod:`adp_tracker.runs.batch`'s; sweeps on a pool or a Dask cluster
:mod:`adp_tracker.runs.sweep`'s; ``--continuous`` the paper's loop as one ODE
(:mod:`adp_tracker.reproduction`).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import replace
import json
from pathlib import Path
import sys
import time
from typing import TYPE_CHECKING

from adp_tracker.runs.blas_threads import single_thread_env

if TYPE_CHECKING:
    from adp_tracker.runs.batch import RunResult

# the runs' modules (controllers, scipy; the sweep's pool) are imported by main() when it
# runs something: --help and --list-keys start in a fraction of the time

__all__ = ['build_parser', 'main']


def build_parser() -> argparse.ArgumentParser:
    """The `batch` command line."""
    parser = argparse.ArgumentParser(prog='batch', description='Scenarios and sweeps without '
                                     'ROS, through the same pure modules as the nodes.')
    parser.add_argument('--scenario', action='append', default=[],
                        help='scenario YAML (repeat: later files override earlier ones)')
    parser.add_argument('--set', action='append', default=[], metavar='SECTION.KEY=VALUE',
                        help='override one scenario field (the value is YAML)')
    parser.add_argument('--sweep', action='append', default=[],
                        metavar='SECTION.KEY=V1,V2|[V1,V2]',
                        help='sweep a field over values (YAML; a YAML list of lists sweeps a '
                             'list field); repeat for a grid')
    parser.add_argument('--seeds', default='', metavar='START:STOP|N1,N2',
                        help='noise seeds to sweep (sim.noise_seed), e.g. 0:100')
    parser.add_argument('--jobs', type=int, default=0, metavar='N',
                        help='runs in parallel in a process pool (default 0 = every core)')
    parser.add_argument('--executor', default='', metavar='dask://HOST:PORT',
                        help='run the sweep on a Dask distributed scheduler instead (its '
                             'scheduler and workers are checked to import this adp_tracker '
                             'first)')
    parser.add_argument('--list-keys', action='store_true',
                        help='print every scenario key with its default and unit, and exit')
    parser.add_argument('--boundary', metavar='SECTION.KEY', default='',
                        help='bisect the largest tracked value of this field instead')
    parser.add_argument('--range', nargs=2, type=float, default=(0.0, 1.0), metavar=('LO', 'HI'),
                        help='interval the --boundary bisection searches (default 0 1)')
    parser.add_argument('--continuous', nargs='?', const='package', default=None,
                        choices=('package', 'appended', 'paper_final'), metavar='W0',
                        help='the literal paper_adp loop as one ODE (solve_ivp Radau, rtol '
                             '1e-8) from the Ŵ(0) reading W0 (default package; appended, '
                             'paper_final): docs/reproduction.md')
    parser.add_argument('--out', default='runs/batch', help='output directory')
    parser.add_argument('--no-plots', action='store_true', help='skip the sweep plot')
    parser.add_argument('--figures', action='store_true',
                        help="each run's analysis figures (PNG) into OUT/figures (a sweep: "
                             'OUT/figures/run_N, rendered by the worker); default none')
    return parser


def main(argv: list[str] | None = None) -> int:
    """`ros2 run adp_tracker batch`: run a scenario or a sweep, write results and statistics."""
    args = build_parser().parse_args(argv)
    # single-threaded BLAS, as in the sweep's workers, when these imports load it
    # (adp_tracker.runs.blas_threads: ~15 % of a run's process under load; same results)
    with single_thread_env():
        from adp_tracker.runs.scenario import (  # noqa: PLC0415
            ScenarioError,
            default_scenario_file,
            load_scenario,
            parse_set,
        )

    if args.list_keys:
        from adp_tracker.runs.scenario_keys import describe_keys  # noqa: PLC0415

        print(describe_keys())
        return 0
    from adp_tracker.runs import sweep as sweeps  # noqa: PLC0415
    from adp_tracker.runs.batch import stability_boundary, write_table  # noqa: PLC0415

    try:
        files = args.scenario or [default_scenario_file()]
        scenario = load_scenario(files, parse_set(args.set))
        axes = dict(sweeps.parse_axis(text) for text in args.sweep)
        if args.seeds:
            axes[sweeps.SEED_KEY] = sweeps.parse_seeds(args.seeds)
        if args.boundary and axes:
            raise ScenarioError('--boundary bisects one field: it does not combine with '
                                '--sweep or --seeds')
        if args.continuous and (axes or args.boundary):
            raise ScenarioError('--continuous solves one scenario: it does not combine with '
                                '--sweep, --seeds or --boundary')
        specs = sweeps.sweep_specs(scenario, axes)  # every combination checked before any run
    except ScenarioError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2

    def say(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    if scenario.model_mismatch:
        say(f'batch: controller model mismatch (deliberate): {scenario.mismatch_text()}')
    if args.continuous:
        # the ODE solver's imports only when asked for
        from adp_tracker.reproduction.report import continuous_main  # noqa: PLC0415

        return continuous_main(scenario, args.continuous, args.out, not args.no_plots, say)

    if args.boundary:
        lo, hi = args.range
        result = stability_boundary(scenario, args.boundary, lo, hi, progress=say)
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / 'boundary.json').write_text(json.dumps(result, indent=2) + '\n')
        print(json.dumps(result))
        print(f'result: {out}/boundary.json')
        return 0
    wall0 = time.perf_counter()
    if args.figures:
        figures = Path(args.out) / 'figures'
        specs = [replace(spec, figures_dir=str(figures if len(specs) == 1
                                               else figures / f'run_{spec.index + 1}'))
                 for spec in specs]
    try:
        results = sweeps.run_specs(specs, jobs=args.jobs, executor=args.executor,
                                   progress=_progress_printer(say, len(specs) <= 50),
                                   progress_bar=len(specs) > 50)
    except ScenarioError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    md = write_table(results, args.out)
    print(md.read_text())
    print(f'results: {md.parent}/results.{{csv,json,md}} ({len(results)} runs, '
          f'{time.perf_counter() - wall0:.1f} s wall)')
    if args.figures:
        print(f'figures: {Path(args.out) / "figures"}')
    if axes:
        stats = sweeps.group_stats(results)
        stats_md = sweeps.write_stats(stats, args.out)
        print(stats_md.read_text())
        plot = None
        numeric = [k for k in axes if k != sweeps.SEED_KEY]
        if numeric and not args.no_plots:
            plot = sweeps.plot_sweep(stats, numeric[0], Path(args.out) / 'sweep.png')
        print(f'statistics: {stats_md.parent}/stats.{{csv,json,md}}'
              + (f', plot: {plot}' if plot else ''))
    return 0


def _progress_printer(say: Callable[[str], None], per_run: bool
                      ) -> Callable[[int, int, RunResult], None]:
    def progress(done: int, total: int, result: RunResult) -> None:
        if not per_run:
            return
        row = result.row()
        say(f'[{done}/{total}] {result.label or "run"}: cross-track RMSE '
            f'{100 * row["cross_track_rmse_m"]:.2f} cm, max '
            f'{100 * row["cross_track_max_m"]:.2f} cm'
            f'{" LOST" if result.lost else ""} ({result.wall_s:.1f} s)')
    return progress


if __name__ == '__main__':
    sys.exit(main())
