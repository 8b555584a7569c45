r"""What a controller and its slip observer do, window by window, on one run.

A batch run (the loop of ``runs.batch``: simulator, control loop, governor) of vineyard.yaml
with ``--set`` overrides, or of a seed of bench/random_scenarios.py (``--seed``). For each
window of ``--every`` seconds within ``--window`` it prints the speed command's mean and
standard deviation, the largest distance to the path and the mean distance along it ahead of
the schedule (ground truth; the time-tracking errors of the batch's verdicts are taken against
the schedule's point, so a robot far behind it in a turn counts as off), the observer's lateral
slip and yaw slip c (mean, min, max), the speed floor of a turn under that slip (the slowest
speed whose crab fits the steering, ``turn_margin.turn_speed_floor_m_s``: min / max where
there is one, and the share of steps it exists), the statuses seen and the joining
manoeuvre's plans made by the window's end. The numbers of
docs/controller.md and docs/comparison.md on the slow-turn and steering-edge cases.

    PYTHONPATH=. .venv/bin/python bench/trace_run.py --seed 178 --window 130,180
    PYTHONPATH=. .venv/bin/python bench/trace_run.py --window 20,100 --every 10 \
        --set duration_s=125 --set path.n_rows=2 --set path.turn_speed_m_s=0.1 \
        --set sim.slip_start_s=10 --set sim.slip_stop_s=125 --set sim.slip_amplitude=0.05
"""

from __future__ import annotations

import argparse
from collections import Counter
import math
from pathlib import Path
import sys

import numpy as np

from adp_tracker.controllers.turn_margin import headroom_share, turn_speed_floor_m_s
from adp_tracker.runs.batch import control_loop, reference_path
from adp_tracker.runs.scenario import load_scenario, parse_set
from sim_node.model import Simulator

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'bench'))
from random_scenarios import scenario_of  # noqa: E402  (a sibling script)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seed', type=int, help='a seed of bench/random_scenarios.py')
    parser.add_argument('--set', action='append', default=[], metavar='SECTION.KEY=VALUE')
    parser.add_argument('--controller', default='robust_adp')
    parser.add_argument('--window', default='0,inf', help='t0,t1 [s]')
    parser.add_argument('--every', type=float, default=5.0, help='window length [s]')
    args = parser.parse_args()
    overrides = {**parse_set(args.set), 'controller.controller': args.controller}
    scenario = (scenario_of(args.seed).with_overrides(overrides) if args.seed is not None
                else load_scenario([ROOT / 'config' / 'vineyard.yaml'], overrides))
    t0, t1 = (float(v) for v in args.window.split(','))
    sim = Simulator(scenario.sim_config())
    loop = control_loop(scenario)
    path = reference_path(scenario)
    if problem := loop.set_path(path):
        raise SystemExit(problem)
    observer = getattr(loop.controller, 'observer', None)
    model = scenario.controller_config().model
    robust = scenario.controller_config().robust
    shares = (robust.turn_headroom_share, robust.turn_headroom_share_off_path,
              robust.turn_headroom_off_path_m)
    rows = []
    hint = None
    for _ in range(scenario.n_steps):
        t = sim.t_s
        step = loop.step_measured(t, sim.measure())
        if step is None:
            break
        if t0 <= t <= t1:
            x, y, _, _ = sim.state_list()
            proj = path.project(x, y, None, hint)   # the robot's own projection (ground truth)
            hint = proj.s_m
            d_left = observer.slip_left_m_s if observer is not None else math.nan
            c = observer.slip_curvature_1_m if observer is not None else math.nan
            floor = turn_speed_floor_m_s(proj.curvature_1_m, d_left, c,
                                         model.limits.steer_max_rad, model.wheelbase_m,
                                         headroom_share(proj.cross_track_m, *shares)
                                         ) if observer is not None else -math.inf
            ahead = proj.s_m - path.sample(t).s_m    # along the path, of the schedule [m]
            approach = getattr(loop.controller, 'approach', None)
            rows.append((t, step.speed_m_s, abs(proj.cross_track_m), d_left, c, floor,
                         ahead, step.status, approach.n_plans if approach is not None else 0))
        sim.advance(step.speed_m_s, step.steer_rate_rad_s, scenario.period_s)
    print(f'{scenario.name} ({"seed " + str(args.seed) if args.seed is not None else "--set"}),'
          f' {args.controller}, windows of {args.every:g} s')
    print()
    print('| window s | v cmd mean / sd m/s | max off path cm | ahead of schedule m '
          '| lateral slip m/s | yaw slip c 1/m mean [min, max] '
          '| speed floor m/s [min, max] (share) | statuses | plans |')
    print('|---|---|---|---|---|---|---|---|---|')
    t = np.array([r[0] for r in rows])
    for a in np.arange(t0, min(t1, t[-1] if t.size else t0), args.every):
        sel = [r for r, tk in zip(rows, t, strict=True) if a <= tk < a + args.every]
        if not sel:
            continue
        v, off, dl, c, floor, ahead = (np.array([r[i] for r in sel]) for i in range(1, 7))
        finite = floor[np.isfinite(floor)]
        floor_cell = (f'[{finite.min():.2f}, {finite.max():.2f}] ({finite.size / floor.size:.0%})'
                      if finite.size else '- (0%)')
        statuses = ', '.join(f'{k} {n}' for k, n in Counter(r[7] for r in sel).most_common(3))
        print(f'| {a:g}–{a + args.every:g} | {v.mean():.3f} / {v.std():.3f} '
              f'| {100 * off.max():.1f} | {ahead.mean():+.2f} | {dl.mean():+.3f} '
              f'| {c.mean():+.4f} '
              f'[{c.min():+.4f}, {c.max():+.4f}] | {floor_cell} | {statuses} '
              f'| {sel[-1][8]} |')


if __name__ == '__main__':
    main()
