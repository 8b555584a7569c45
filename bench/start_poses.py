r"""How each controller leaves a start beside the row: when it moves, when it is on the row.

Batch runs (the loop of ``runs.batch``: simulator, control loop, governor, the scenario's
odometry noise) of vineyard.yaml's first 20 s from start poses beside the first row (along
+y from the origin), turned toward or away from it. Prints, per controller and pose, the
first time the speed command exceeds 5 cm/s, the first time the robot (ground truth) is
within 5 cm of the row, and the steps spent in the joining manoeuvre. The numbers of
docs/controller.md, robust_adp item 11.

    PYTHONPATH=. .venv/bin/python bench/start_poses.py --controllers robust_adp,mpc,lqr_i
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from adp_tracker.runs.batch import control_loop, reference_path
from adp_tracker.runs.scenario import load_scenario
from sim_node.model import Simulator

ROOT = Path(__file__).resolve().parents[1]
#: (x [m], heading offset from the row [rad]); left of the row is x < 0, + turns left
POSES = ((-0.8, 0.4), (0.8, -0.4), (-0.5, 0.8), (-0.3, 0.2), (0.0, 0.6))


def run(controller: str, x0_m: float, heading_rad: float) -> tuple[float, float, int]:
    """(first move [s], on the row [s], approach steps); nan where it never happens."""
    scenario = load_scenario([ROOT / 'config' / 'vineyard.yaml'], {
        'controller.controller': controller, 'sim.initial_x_m': x0_m, 'sim.initial_y_m': 0.0,
        'sim.initial_heading_rad': math.pi / 2 + heading_rad, 'duration_s': 20.0})
    sim = Simulator(scenario.sim_config())
    loop = control_loop(scenario)
    path = reference_path(scenario)
    if problem := loop.set_path(path):
        raise SystemExit(problem)
    first_move = joined = math.nan
    approaching = 0
    for _ in range(scenario.n_steps):
        t = sim.t_s
        step = loop.step_measured(t, sim.measure())
        if step is None:
            break
        approaching += step.status == 'approaching'
        if math.isnan(first_move) and step.speed_m_s > 0.05:
            first_move = t
        x, y, _, _ = sim.state_list()
        if math.isnan(joined) and abs(path.project(x, y, None, None).cross_track_m) < 0.05:
            joined = t
        sim.advance(step.speed_m_s, step.steer_rate_rad_s, scenario.period_s)
    return first_move, joined, approaching


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--controllers', default='robust_adp,mpc,lqr_i')
    args = parser.parse_args()
    print('| controller | start x m | heading off the row rad | first move s | on the row s '
          '| joining-manoeuvre steps |')
    print('|---|---|---|---|---|---|')
    for controller in args.controllers.split(','):
        for x0, heading in POSES:
            first_move, joined, approaching = run(controller, x0, heading)
            print(f'| {controller} | {x0:+.1f} | {heading:+.1f} | {first_move:.2f} '
                  f'| {joined:.2f} | {approaching} |')


if __name__ == '__main__':
    main()
