"""Every controller on the same cases: vineyard, slip amplitudes, speeds, tight turn, sideslip.

Batch runs (no ROS), one Markdown table per case, then the stability boundary of each
controller (bisection on the lateral slip of vineyard.yaml) and the verdict on robust_adp
against the best controller and the MPC's step cost. Cross-track figures are measured on
the ground truth during slip; the step cost is timed by replaying each run's states through
a fresh controller of the same configuration (the states the closed loop visited, ground
truth instead of the noisy odometry, each step followed by the command the run applied).
Each case also has a table of the commands' smoothness during slip (docs/analysis.md,
"Command smoothness"): |Δv| per step, speed-command rate, steering-rate sign changes and
total variation per second, the commanded and the robot's jerk.

    .venv/bin/python bench/compare_controllers.py [--seeds 0,1,2] [--case-seeds 0] [--quick]
        [--write-docs]
        [--only robust_adp,frozen_adp] [--set controller.robust.design_for_crab=false]
    (`make bench` runs it and puts the output into docs/benchmarks.md; --write-docs also
    into docs/comparison.md; ``--only`` / ``--set``: some controllers, an option for every
    run, no bisection and no verdict)
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass, field
import json
import math
from pathlib import Path
import sys
import time
from typing import Any

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'bench'))

from docblock import replace_block  # noqa: E402

from adp_tracker.controllers import make_controller  # noqa: E402
from adp_tracker.path import VineyardConfig, vineyard_path  # noqa: E402
from adp_tracker.runs.batch import RunResult, evaluate, stability_boundary  # noqa: E402
from adp_tracker.runs.scenario import Scenario, load_scenario  # noqa: E402

CONFIG = ROOT / 'config'
_OBS = 'observer'
#: (label, controller overrides): every controller, and the baselines with the observer
VARIANTS: tuple[tuple[str, dict[str, Any]], ...] = (
    ('robust_adp', {'controller.controller': 'robust_adp'}),
    ('frozen_adp', {'controller.controller': 'frozen_adp'}),
    ('mpc', {'controller.controller': 'mpc'}),
    ('lqr_i', {'controller.controller': 'lqr_i'}),
    ('lqr_i+obs', {'controller.controller': 'lqr_i', 'controller.lqr_i.slip_compensation': _OBS}),
    ('rpp', {'controller.controller': 'rpp'}),
    ('rpp+obs', {'controller.controller': 'rpp', 'controller.geometric.slip_compensation': _OBS}),
    ('pure_pursuit', {'controller.controller': 'pure_pursuit'}),
    ('pure_pursuit+obs', {'controller.controller': 'pure_pursuit',
                          'controller.geometric.slip_compensation': _OBS}),
    ('stanley', {'controller.controller': 'stanley'}),
    ('stanley+obs', {'controller.controller': 'stanley',
                     'controller.geometric.slip_compensation': _OBS}),
)
AMPLITUDES_M_S = (0.1, 0.3, 0.4, 0.45)
KEYS = ['controller', 'mode', 'ct_rmse_slip_cm', 'ct_max_slip_cm', 'at_rmse_slip_cm',
        'int_v2_slip', 'int_steer_rate2_slip', 'lost', 'step_p50_us', 'step_p99_us']
#: (column, metrics.json smoothness key) of each case's smoothness table (during slip)
SMOOTH = (('dv_p50_m_s', 'dv_step_p50_m_s'), ('dv_p95_m_s', 'dv_step_p95_m_s'),
          ('v_rate_rms_m_s2', 'speed_rate_rms_m_s2'), ('v_rate_p95_m_s2', 'speed_rate_p95_m_s2'),
          ('steer_flips_per_s', 'steer_rate_sign_changes_per_s'),
          ('steer_tv_rad_s2', 'steer_rate_tv_rad_s2'), ('jerk_cmd_rms_m_s3', 'jerk_cmd_rms_m_s3'),
          ('jerk_robot_rms_m_s3', 'jerk_robot_rms_m_s3'))
SMOOTH_KEYS = ['controller', *(column for column, _ in SMOOTH), 'lost']
#: columns hidden for a lost run (it stopped at the loss: its slip window is cut short)
LOST_HIDDEN = ('ct_rmse_slip_cm', 'ct_max_slip_cm', 'at_rmse_slip_cm',
               *(column for column, _ in SMOOTH))


@dataclass(frozen=True)
class Case:
    """One table: its name, what it is, and the overrides of vineyard.yaml that make it."""

    name: str
    title: str
    overrides: dict[str, Any] = field(default_factory=dict)
    #: the case's own scenario file in config/ instead of vineyard.yaml ('' = vineyard.yaml)
    scenario_file: str = ''


def speed_case(speed_m_s: float) -> Case:
    """vineyard.yaml at another speed; runs end (and the slip stops) with the path."""
    t_end = vineyard_path(VineyardConfig(speed_m_s=speed_m_s, turn_speed_m_s=speed_m_s),
                          0.8).t_end_s
    over: dict[str, Any] = {'path.speed_m_s': speed_m_s, 'path.turn_speed_m_s': speed_m_s}
    title = f'reference speed {speed_m_s} m/s, lateral slip 0.2 m/s'
    if t_end + 1.0 < 140.0:
        over.update({'duration_s': round(t_end + 1.0, 1), 'sim.slip_stop_s': round(t_end, 1),
                     'analysis.windows.tracking': [10.0, round(t_end, 1)]})
        title += f' (the whole path, {t_end:.0f} s)'
    else:
        title += f' (the first 140 s of its {t_end:.0f} s)'
    return Case(f'speed_{speed_m_s}', title, over)


def all_cases(quick: bool) -> list[Case]:
    """The cases of the tables, vineyard.yaml first."""
    cases = [Case('vineyard', 'vineyard.yaml: lateral slip 0.2 m/s from 20 s, 0.5 m/s')]
    if quick:
        return cases
    cases += [Case(f'slip_{a}', f'lateral slip {a} m/s (vineyard.yaml otherwise)',
                   {'sim.slip_amplitude': a}) for a in AMPLITUDES_M_S]
    cases += [speed_case(v) for v in (0.3, 0.8, 1.0)]
    cases.append(Case('tight_turn', 'tight turns: 3 m turn diameter (radius 1.5 m, δ_d = 82 % '
                      'of the steering limit), lateral slip 0.2 m/s',
                      {'path.turn_diameter_m': 3.0}))
    cases.append(Case('sideslip', 'sideslip: rear-axle slip angle 0.2 rad and slip ratio 0.1 '
                      'from 20 s (vineyard.yaml otherwise)',
                      {'sim.slip_model': 'sideslip', 'sim.slip_amplitude': 0.2,
                       'sim.slip_ratio': 0.1}))
    cases.append(Case('realistic', 'realistic.yaml: 0.8 m/s, lateral slip ramping 0 → 0.3 m/s '
                      'over 10–110 s, 2 cm / 0.4° odometry noise, 0.1 s steering lag',
                      scenario_file='realistic.yaml'))
    return cases


def summary(metrics: dict[str, Any]) -> dict[str, float]:
    """Headline numbers of one run (cm for lengths) during slip."""
    win = metrics['windows']
    slip = win.get('during_slip', win['whole'])
    effort = slip.get('effort', {})
    smooth = slip.get('smoothness', {})
    return {
        'ct_rmse_slip_cm': 100 * slip['errors']['cross_track']['rmse'],
        'ct_max_slip_cm': 100 * slip['errors']['cross_track']['max_abs'],
        'at_rmse_slip_cm': 100 * slip['errors']['along_track']['rmse'],
        'int_v2_slip': effort.get('int_v2', math.nan),
        'int_steer_rate2_slip': effort.get('int_steer_rate2', math.nan),
        **{column: smooth.get(key, math.nan) for column, key in SMOOTH},
    }


def step_costs_us(scenario: Scenario, result: RunResult,
                  clock_ns: Callable[[], int] = time.perf_counter_ns) -> tuple[float, float]:
    """p50, p99 of the control step [µs], replaying the run's states (see the docstring).

    ``clock_ns``: wall time by default; ``time.thread_time_ns`` for CPU time (a loaded machine).
    """
    run = result.run
    if run is None or len(run.t_s) == 0:
        return math.nan, math.nan
    ctl = make_controller(scenario.controller_config())
    ctl.set_path(run.path)
    period = scenario.period_s
    times = np.empty(len(run.t_s))
    for k in range(len(run.t_s)):
        t0 = clock_ns()
        ctl.step(float(run.t_s[k]), run.q[k], period)
        times[k] = clock_ns() - t0
        ctl.command_applied(float(run.cmd[k, 0]), float(run.cmd[k, 1]))
    p50, p99 = np.percentile(times, [50.0, 99.0]) * 1e-3
    return float(p50), float(p99)


def tracking_mode(scenario: Scenario) -> str:
    """The scenario's ``tracking_mode`` as the batch runner runs it (time or path).

    ``auto`` is time: the published vineyard reference is stamped.
    """
    return 'path' if scenario.tracking_mode == 'path' else 'time'


def run_case(base: Scenario, case: Case, seeds: list[int],
             variants: tuple[tuple[str, dict[str, Any]], ...] = VARIANTS,
             extra: dict[str, Any] | None = None) -> list[dict[str, Any]]:
    """One row per variant (mean over ``seeds``; ``lost`` counts the lost seeds).

    ``extra``: overrides of every run (``--set``), after the case's and the variant's.
    """
    rows = []
    for label, over in variants:
        per_seed = []
        for seed in seeds:
            scenario = base.with_overrides({**case.overrides, **over, **(extra or {}),
                                            'sim.noise_seed': seed})
            result = evaluate(scenario, stop_when_lost=True)
            p50, p99 = step_costs_us(scenario, result)
            per_seed.append({**summary(result.metrics), 'lost': int(result.lost),
                             'step_p50_us': p50, 'step_p99_us': p99})
        row: dict[str, Any] = {'controller': label, 'mode': tracking_mode(scenario),
                               'lost': sum(r['lost'] for r in per_seed)}
        for key in per_seed[0]:
            if key != 'lost':
                row[key] = float(np.mean([r[key] for r in per_seed]))
        if row['lost']:   # the errors of a run stopped when lost mean nothing
            for key in LOST_HIDDEN:
                row[key] = 'lost'
        rows.append(row)
        print(f'  {case.name} {label}: {row["ct_rmse_slip_cm"]} cm, p99 '
              f'{row["step_p99_us"]:.0f} µs', file=sys.stderr, flush=True)
    return rows


def table(rows: list[dict[str, Any]], keys: list[str]) -> str:
    """Markdown table of ``rows`` with columns ``keys``."""
    def fmt(v: object) -> str:
        if isinstance(v, float):
            if math.isnan(v):
                return 'nan'
            return f'{v:.3g}' if abs(v) >= 100 or 0 < abs(v) < 0.1 else f'{v:.2f}'
        return str(v)
    lines = ['| ' + ' | '.join(keys) + ' |', '|' + '---|' * len(keys)]
    lines += ['| ' + ' | '.join(fmt(r.get(k, '')) for k in keys) + ' |' for r in rows]
    return '\n'.join(lines)


def verdict(results: dict[str, list[dict[str, Any]]]) -> list[dict[str, Any]]:
    """Per case: the best RMSE, robust_adp's ratio to it, MPC's step cost over robust_adp's."""
    out = []
    for name, rows in results.items():
        by = {r['controller']: r for r in rows}
        tracked = [r for r in rows if r['lost'] == 0]
        best = min(tracked, key=lambda r: r['ct_rmse_slip_cm']) if tracked else None
        robust, mpc = by['robust_adp'], by['mpc']
        ratio = (robust['ct_rmse_slip_cm'] / best['ct_rmse_slip_cm']
                 if best is not None and robust['lost'] == 0 else math.nan)
        out.append({'case': name, 'best': best['controller'] if best else 'none',
                    'best_rmse_cm': best['ct_rmse_slip_cm'] if best else math.nan,
                    'robust_rmse_cm': robust['ct_rmse_slip_cm'],
                    'robust_over_best': ratio,
                    'within_10pct': bool(ratio <= 1.10) if math.isfinite(ratio) else False,
                    'mpc_over_robust_p50': mpc['step_p50_us'] / robust['step_p50_us'],
                    'mpc_over_robust_p99': mpc['step_p99_us'] / robust['step_p99_us']})
    return out


def boundaries(base: Scenario) -> list[dict[str, Any]]:
    """Largest lateral slip each variant still tracks on vineyard.yaml (bisection, 0.01)."""
    rows = []
    for label, over in VARIANTS:
        b = stability_boundary(base.with_overrides(over), 'sim.slip_amplitude', 0.0, 1.0, 0.01)
        rows.append({'controller': label, 'boundary_m_s': b['boundary'],
                     'boundary_x_speed': b['boundary'] / 0.5, 'bounded': b['bounded']})
        print(f'  boundary {label}: {b}', file=sys.stderr, flush=True)
    return rows


def targets(results: dict[str, list[dict[str, Any]]]) -> str:
    """The issue's MPC targets, measured."""
    mpc = {r['controller']: r for r in results['vineyard']}['mpc']
    p99 = max({r['controller']: r for r in rows}['mpc']['step_p99_us']
               for rows in results.values())
    rmse = mpc['ct_rmse_slip_cm']
    ok_rmse = isinstance(rmse, float) and rmse <= 2.0
    return (f'mpc control step p99: worst case {p99 / 1000:.2f} ms (target ≤ 20 ms: '
            f'{"met" if p99 <= 20000 else "NOT met"}); vineyard cross-track RMSE during slip '
            f'{rmse if isinstance(rmse, str) else f"{rmse:.2f}"} cm (target ≤ 2 cm: '
            f'{"met" if ok_rmse else "NOT met"})')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', default='0,1,2',
                        help='odometry-noise seeds of the vineyard and realistic tables')
    parser.add_argument('--case-seeds', default='0',
                        help='odometry-noise seeds of every other case (realistic: --seeds)')
    parser.add_argument('--quick', action='store_true', help='vineyard only, no bisection')
    parser.add_argument('--no-boundary', action='store_true', help='skip the bisections')
    parser.add_argument('--write-docs', action='store_true',
                        help='also put the output into docs/comparison.md')
    parser.add_argument('--out', default='runs/compare')
    parser.add_argument('--only', default='',
                        help='comma-separated controller labels of the tables (default all)')
    parser.add_argument('--set', action='append', default=[], metavar='SECTION.KEY=VALUE',
                        help='a scenario override for every run (YAML value), e.g. '
                        'controller.robust.design_for_crab=false; not with --write-docs')
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(',')]
    other_seeds = [int(s) for s in args.case_seeds.split(',')]
    extra = {key: yaml.safe_load(value) for key, _, value in
             (item.partition('=') for item in args.set)}
    variants = tuple(v for v in VARIANTS if not args.only or v[0] in args.only.split(','))
    if not variants:
        parser.error(f'--only {args.only!r}: none of {[label for label, _ in VARIANTS]}')
    if args.write_docs and (extra or args.only or other_seeds != [0]):
        parser.error('--write-docs writes the default tables: no --set, --only or '
                     '--case-seeds with it')
    base = load_scenario([CONFIG / 'vineyard.yaml'])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    results: dict[str, list[dict[str, Any]]] = {}
    text = []
    for case in all_cases(args.quick):
        case_seeds = seeds if case.name in ('vineyard', 'realistic') else other_seeds
        case_base = load_scenario([CONFIG / case.scenario_file]) if case.scenario_file else base
        results[case.name] = run_case(case_base, case, case_seeds, variants, extra)
        text += [f'### {case.name}: {case.title}; noise seeds {case_seeds}\n',
                 table(results[case.name], KEYS), '',
                 f'{case.name}: command smoothness during slip\n',
                 table(results[case.name], SMOOTH_KEYS), '']
    if len(results) > 1:
        sweep = [{'slip_m_s': a, **{r['controller']: r['ct_rmse_slip_cm']
                                    for r in results[name]}}
                 for a, name in zip((0.1, 0.2, *AMPLITUDES_M_S[1:]),
                                    ('slip_0.1', 'vineyard', *[f'slip_{a}'
                                                               for a in AMPLITUDES_M_S[1:]]),
                                    strict=True)]
        text += ['### cross-track RMSE during slip [cm] by lateral slip amplitude\n',
                 table(sweep, ['slip_m_s', *[label for label, _ in variants]]), '']
    bounds: list[dict[str, Any]] = []
    if not (args.quick or args.no_boundary or extra or args.only):
        bounds = boundaries(base)
        text += ['### stability boundary: largest lateral slip tracked on vineyard.yaml '
                 '(bisection, 0.01 m/s; lost = |cross-track| > 1 m after slip starts)\n',
                 table(bounds, ['controller', 'boundary_m_s', 'boundary_x_speed', 'bounded']),
                 '']
    checks = verdict(results) if len(variants) == len(VARIANTS) else []
    if checks:
        text += ['### robust_adp against the best controller of each case\n',
                 table(checks, ['case', 'best', 'best_rmse_cm', 'robust_rmse_cm',
                                'robust_over_best', 'within_10pct', 'mpc_over_robust_p50',
                                'mpc_over_robust_p99']),
                 '', targets(results)]
    if extra:
        text.insert(0, f'(every run with {extra})\n')
    report = '\n'.join(text) + f'\n\n({time.perf_counter() - t0:.0f} s wall)\n'
    print(report)
    (out / 'compare.md').write_text(report)
    (out / 'compare.json').write_text(json.dumps(
        {'cases': results, 'boundaries': bounds, 'verdict': checks}, indent=2, default=str))
    if args.write_docs:
        replace_block(ROOT / 'docs' / 'comparison.md', 'compare',
                      '`bench/compare_controllers.py`\n\n' + report)
    return 0


if __name__ == '__main__':
    sys.exit(main())
