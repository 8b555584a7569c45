"""Where robust_adp reports ``slip_beyond_steering`` (issue 24), and how long before a loss.

Closed loops as the batch runner's (``runs.batch.control_loop``, the simulator, the loop's
statuses), no ROS:

- the cases of bench/compare_controllers.py (seed 0): steps whose controller status is
  ``slip_beyond_steering``, the first one's time and the reasons
  (``turn_margin.SLIP_LIMITS``);
- config/paper.yaml (robust_adp and frozen_adp, 140 s) at each ``--rates`` control rate: the
  first such step, and the time the run is lost (|cross-track| > 1 m after the slip starts).

    PYTHONPATH=. .venv/bin/python bench/slip_status.py [--rates 20,25,40,50,100,125,200,250,
        500,1000] [--part cases|paper|both]

Prints numbers only.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'bench'))

from compare_controllers import CONFIG, all_cases  # noqa: E402

from adp_tracker.core.statuses import STATUS_SLIP_BEYOND_STEERING  # noqa: E402
from adp_tracker.runs.batch import control_loop, reference_path  # noqa: E402
from adp_tracker.runs.scenario import Scenario, load_scenario  # noqa: E402
from sim_node.model import Simulator  # noqa: E402

LOST_M = 1.0


def statuses(scenario: Scenario, slip_start_s: float) -> tuple[int, float | None, set[str],
                                                                float | None]:
    """(steps beyond the steering, the first one's time [s], reasons, time lost [s] or None)."""
    sim, loop = Simulator(scenario.sim_config()), control_loop(scenario)
    problem = loop.set_path(reference_path(scenario))
    if problem:
        raise SystemExit(problem)
    n_beyond, first, why, lost = 0, None, set(), None
    for k in range(scenario.n_steps + 1):
        step = loop.step_measured(sim.t_s, sim.measure())
        if step is None:
            raise SystemExit(f'no command at t = {sim.t_s:.3f} s')
        out = step.output
        if out is not None and out.status == STATUS_SLIP_BEYOND_STEERING:
            n_beyond += 1
            why.add(loop.controller.slip_limit)
            first = sim.t_s if first is None else first
        if out is not None and sim.t_s >= slip_start_s and abs(out.errors[4]) > LOST_M:
            lost = sim.t_s
            break
        if k < scenario.n_steps:
            sim.advance(step.speed_m_s, step.steer_rate_rad_s, scenario.period_s)
    return n_beyond, first, why, lost


def _fmt(t: float | None) -> str:
    return '-' if t is None else f'{t:.2f} s'


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rates', default='20,25,40,50,100,125,200,250,500,1000',
                        help='paper.yaml control rates [Hz], comma-separated')
    parser.add_argument('--part', choices=('cases', 'paper', 'both'), default='both')
    args = parser.parse_args()
    if args.part in ('cases', 'both'):
        base = load_scenario([CONFIG / 'vineyard.yaml'])
        for case in all_cases(False):
            scenario = base.with_overrides({**case.overrides,
                                            'controller.controller': 'robust_adp'})
            n, first, why, lost = statuses(scenario, scenario.sim_config().slip.onset_s)
            print(f'{case.name:12s} robust_adp: {n:5d} steps slip_beyond_steering, first '
                  f'{_fmt(first)}, {sorted(why)}, lost {_fmt(lost)}', flush=True)
    if args.part in ('paper', 'both'):
        for controller in ('robust_adp', 'frozen_adp'):
            for rate in (float(r) for r in args.rates.split(',')):
                scenario = load_scenario([CONFIG / 'paper.yaml'], {
                    'controller.controller': controller, 'control_rate_hz': rate})
                n, first, why, lost = statuses(scenario, scenario.sim_config().slip.onset_s)
                print(f'paper.yaml {controller:10s} {rate:6.0f} Hz: first slip_beyond_steering '
                      f'{_fmt(first)} {sorted(why)}, lost {_fmt(lost)}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
