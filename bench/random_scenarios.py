"""Random robots, paths, slips and rates: every controller on cases nobody tuned for.

Each seed draws one scenario on top of vineyard.yaml: wheelbase 0.5-2.5 m, steering limit
0.4-0.8 rad and rate 0.5-2 rad/s, acceleration 0.5-3 m/s², 1-5 rows of 4-30 m, turns at
2.05-2.05 + 3 × the turning radius (the rows as far apart or up to 3 m more), row speed
0.2-1.2 m/s with turns at 0.2-1 × it, slip none / lateral (up to 0.5 × the row speed) /
sideslip (up to 0.15 rad) from 5-40 s to the end, odometry noise 0-2 cm, steering lag 0-0.15
s, speed lag 0-0.2 s, steering gain 0.9-1.1, control at 20-100 Hz, a start up to 1 m off.
The run lasts the schedule + 10 s. Prints one Markdown row per seed: what was drawn, then each
controller's cross-track RMSE during slip (the whole run without slip) [cm], L = lost, and
``<`` where robust_adp is lost or more than 1.5 × (and 2 cm above) the best tracking peer;
then per controller how often it is lost, how often it has the lowest RMSE and its median /
p90 ratio to the lowest where it tracks, and the seeds only robust_adp or only mpc keeps.

    PYTHONPATH=. .venv/bin/python bench/random_scenarios.py [--seeds 100:240]
        [--controllers robust_adp,mpc,lqr_i,pure_pursuit] [--jobs 2] [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
import time
from typing import Any

import numpy as np

from adp_tracker.runs import sweep as sweeps
from adp_tracker.runs.batch import evaluate
from adp_tracker.runs.scenario import Scenario, ScenarioError, load_scenario, parse_set

ROOT = Path(__file__).resolve().parents[1]


def draw(seed: int) -> dict[str, Any]:
    """The scenario overrides of ``seed`` (numpy's default generator)."""
    r = np.random.default_rng(seed)
    wheelbase = float(r.uniform(0.5, 2.5))
    steer_max = float(r.uniform(0.4, 0.8))
    radius = wheelbase / math.tan(steer_max)
    speed = float(r.uniform(0.2, 1.2))
    turn = float(r.uniform(0.2, 1.0)) * speed
    model = str(r.choice(['lateral', 'sideslip', 'none', 'lateral']))
    amplitude = (float(r.uniform(0.0, 0.5)) * speed if model == 'lateral'
                 else float(r.uniform(0.0, 0.15)) if model == 'sideslip' else 0.0)
    return {   # drawn in this order (a seed names one scenario)
        'control_rate_hz': float(r.choice([20, 25, 40, 50, 50, 100])),
        'path.n_rows': int(r.integers(1, 6)), 'path.row_length_m': float(r.uniform(4, 30)),
        'path.turn_diameter_m': (diameter := float(r.uniform(2.05 * radius,
                                                             2.05 * radius + 3.0))),
        'path.row_spacing_m': diameter + float(r.choice([0.0, r.uniform(0, 3)])),
        'path.first_turn': str(r.choice(['left', 'right'])),
        'path.speed_m_s': speed, 'path.turn_speed_m_s': turn,
        'vehicle.wheelbase_m': wheelbase, 'vehicle.steer_max_rad': steer_max,
        'vehicle.steer_rate_max_rad_s': float(r.uniform(0.5, 2.0)),
        'vehicle.speed_max_m_s': max(1.0, 1.5 * speed),
        'vehicle.accel_max_m_s2': float(r.uniform(0.5, 3.0)),
        'sim.initial_x_m': float(r.uniform(-1, 1)), 'sim.initial_y_m': float(r.uniform(-1.5, 0.5)),
        'sim.initial_heading_rad': float(math.pi / 2 + r.uniform(-0.4, 0.4)),
        'sim.slip_model': model, 'sim.slip_amplitude': amplitude,
        'sim.slip_start_s': float(r.uniform(5, 40)),
        'sim.noise_position_m': float(r.choice([0, 0.005, 0.01, 0.02])),
        'sim.noise_seed': int(seed),
        'sim.steer_lag_s': float(r.choice([0, 0, 0.05, 0.1, 0.15])),
        'sim.speed_lag_s': float(r.choice([0, 0, 0.1, 0.2])),
        'sim.steer_gain': float(r.choice([1.0, 1.0, 0.9, 1.1])),
    }


def scenario_of(seed: int) -> Scenario:
    """vineyard.yaml with ``draw(seed)``, lasting the schedule + 10 s (slip to the end)."""
    base = load_scenario([ROOT / 'config' / 'vineyard.yaml']).with_overrides(draw(seed))
    end_s = base.reference().t_end_s + 10.0
    over: dict[str, Any] = {'duration_s': end_s, 'sim.slip_stop_s': end_s}
    if base.sim['slip_start_s'] >= end_s:
        over['sim.slip_start_s'] = 0.5 * end_s
    return base.with_overrides(over)


def run_case(spec: sweeps.RunSpec) -> tuple[dict[str, object], dict[str, float]]:
    """One run (in a worker): RMSE [m] and lost."""
    result = evaluate(spec.scenario, spec.label)
    cmd = result.run.cmd if result.run is not None else np.zeros((0, 2))
    return dict(spec.label), {'rmse': result.row()['cross_track_rmse_m'],
                              'lost': float(result.lost),
                              'finite': float(bool(np.all(np.isfinite(cmd))))}


def summary(results: dict[tuple[int, str], dict[str, float]], seeds: list[int],
            controllers: list[str]) -> list[str]:
    """Per controller: lost, lowest RMSE, median / p90 × the lowest; who keeps what."""
    lost = {c: 0 for c in controllers}
    best = {c: 0 for c in controllers}
    ratios: dict[str, list[float]] = {c: [] for c in controllers}
    tracked_by_some = 0
    for seed in seeds:
        rmse = {c: math.inf if results[(seed, c)]['lost'] else results[(seed, c)]['rmse']
                for c in controllers}
        for c in controllers:
            lost[c] += rmse[c] == math.inf
        lowest = min(rmse.values())
        if lowest == math.inf:
            continue
        tracked_by_some += 1
        for c in controllers:
            best[c] += rmse[c] == lowest
            if rmse[c] < math.inf and lowest > 0.0:
                ratios[c].append(rmse[c] / lowest)
    lines = [f'| controller | lost (of {len(seeds)}) | lowest RMSE (of {tracked_by_some}) '
             '| median / p90 × the lowest, where tracked |', '|---|---|---|---|']
    for c in controllers:
        r = np.asarray(ratios[c])
        cell = (f'{np.median(r):.2f} / {np.percentile(r, 90):.2f}' if r.size else '-')
        lines.append(f'| {c} | {lost[c]} | {best[c]} | {cell} |')
    if 'robust_adp' in controllers and 'mpc' in controllers:
        for mine, other in (('robust_adp', 'mpc'), ('mpc', 'robust_adp')):
            only = [s for s in seeds if not results[(s, mine)]['lost']
                    and results[(s, other)]['lost']]
            lines.append(f'only {mine} keeps the robot (not {other}): {len(only)} seeds '
                         f'{", ".join(map(str, only))}')
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', default='100:240', help='START:STOP[:STEP] or N1,N2,...')
    parser.add_argument('--controllers', default='robust_adp,mpc,lqr_i,pure_pursuit')
    parser.add_argument('--jobs', type=int, default=2, help='processes')
    parser.add_argument('--set', action='append', default=[], metavar='SECTION.KEY=VALUE',
                        help='an override of every run (a YAML value), after the draw, e.g. '
                        'controller.robust.design_for_crab=false')
    args = parser.parse_args()
    extra = parse_set(args.set)
    controllers = args.controllers.split(',')
    specs, drawn, refused = [], {}, {}
    for seed in sweeps.parse_seeds(args.seeds):
        try:
            scenario = scenario_of(seed)
        except ScenarioError as exc:     # a draw the scenario checks refuse: say so
            refused[seed] = str(exc)
            continue
        drawn[seed] = draw(seed)
        for controller in controllers:
            specs.append(sweeps.RunSpec(len(specs), {'seed': seed, 'controller': controller},
                                        scenario.with_overrides(
                                            {**extra, 'controller.controller': controller})))
    t0 = time.perf_counter()
    with sweeps.process_pool(min(args.jobs, max(len(specs), 1))) as pool:
        results = {(lab['seed'], lab['controller']): entry
                   for lab, entry in pool.map(run_case, specs)}
    print(f'{len(specs)} runs in {time.perf_counter() - t0:.0f} s')
    print()
    print('| seed | L m | δmax | rows / turns m/s | slip | noise cm | lags s | Hz | '
          + ' | '.join(controllers) + ' | |')
    print('|---|---|---|---|---|---|---|---|' + '---|' * (len(controllers) + 1))
    for seed, o in drawn.items():
        cells, rmse = [], {}
        for controller in controllers:
            e = results[(seed, controller)]
            rmse[controller] = math.inf if e['lost'] else e['rmse']
            cells.append(f'{100 * e["rmse"]:.2f}' + (' L' if e['lost'] else '')
                         + ('' if e['finite'] else ' NONFINITE'))
        peers = [v for c, v in rmse.items() if c != 'robust_adp']
        best = min(peers, default=math.inf)
        mine = rmse.get('robust_adp', math.nan)
        flag = '<' if (mine == math.inf and best < math.inf) or (
            math.isfinite(best) and mine > 1.5 * best and mine - best > 0.02) else ''
        slip = (o['sim.slip_model'] if o['sim.slip_model'] == 'none'
                else f'{o["sim.slip_model"]} {o["sim.slip_amplitude"]:.3f}')
        print(f'| {seed} | {o["vehicle.wheelbase_m"]:.2f} | {o["vehicle.steer_max_rad"]:.2f} '
              f'| {o["path.speed_m_s"]:.2f} / {o["path.turn_speed_m_s"]:.2f} | {slip} '
              f'| {100 * o["sim.noise_position_m"]:g} '
              f'| {o["sim.steer_lag_s"]:g} / {o["sim.speed_lag_s"]:g} '
              f'| {o["control_rate_hz"]:g} | ' + ' | '.join(cells) + f' | {flag} |')
    for seed, why in refused.items():
        print(f'seed {seed}: refused by the scenario checks: {why}')
    print()
    print('\n'.join(summary(results, list(drawn), controllers)))


if __name__ == '__main__':
    main()
