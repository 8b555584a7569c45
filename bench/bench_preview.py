"""Preview in robust_adp (issue 25): corners, S-curve, nominal vineyard, step cost vs mpc.

Batch runs (no ROS) of vineyard.yaml with the path replaced (0.5 m/s, lateral slip 0.2 m/s
from 20 s, odometry noise as the scenario):

- a square, 10 m sides and 90° corners (dense 5 cm polyline poses, both turning directions,
  the robot starting on the first pose): the largest distance of the ground truth from the
  waypoints' polyline during the whole run (target ≤ 25 cm; the steering limit's geometric
  floor ≈ 18 cm) and the RMSE during slip;
- an S-curve y = 2 m·sin(2πx / 12 m), x ∈ [0, 40] m: cross-track RMSE during slip;
- nominal vineyard.yaml, seeds 0–2: max (target ≤ 7 cm each) and RMSE (≤ 1.2 cm) during slip;
- the step cost (p50, p99 µs, replaying each run's states as bench/compare_controllers.py
  does, best of ``--repeats`` replays: the machine is shared, a busy core only adds), and
  the same in CPU time of the thread (``cpu_p50``/``cpu_p99``: what another process's load
  does not add): robust_adp's p99 ≤ 1/5 of mpc's on the same run.

    .venv/bin/python bench/bench_preview.py [--controllers robust_adp,mpc] [--quick]
      [--set controller.preview.horizon_s=0]     (any scenario override, repeatable)
    .venv/bin/python bench/bench_preview.py --suite [--set ...]
      (robust_adp alone on every case of bench/compare_controllers.py, seed 0: RMSE and max
      during slip; the horizon table of docs/controller.md)

Prints numbers only.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
import sys
import tempfile
import time
from typing import Any

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'bench'))

from compare_controllers import CONFIG, all_cases, step_costs_us, summary  # noqa: E402

from adp_tracker.analysis.track_errors import polyline_distances_m  # noqa: E402
from adp_tracker.runs.batch import evaluate  # noqa: E402
from adp_tracker.runs.scenario import Scenario, load_scenario  # noqa: E402

SCENARIO = ROOT / 'config' / 'vineyard.yaml'
SPACING_M = 0.05


def square_xy(side_m: float = 10.0, turn: str = 'right') -> np.ndarray:
    """(N, 2) dense polyline of a closed square from (0, 0) heading +y, 90° corners."""
    n = int(round(side_m / SPACING_M))
    a = np.arange(n) * SPACING_M
    sign = 1.0 if turn == 'right' else -1.0
    legs = [np.column_stack((np.zeros(n), a)),
            np.column_stack((sign * a, np.full(n, side_m))),
            np.column_stack((np.full(n, sign * side_m), side_m - a)),
            np.column_stack((sign * (side_m - a), np.zeros(n)))]
    return np.vstack([*legs, [[0.0, 0.0]]])


def s_curve_xy(amplitude_m: float = 2.0, wavelength_m: float = 12.0,
               length_m: float = 40.0) -> np.ndarray:
    """(N, 2) dense samples of y = A·sin(2πx/λ), x ∈ [0, length]."""
    x = np.arange(0.0, length_m + 1e-9, 0.02)
    y = amplitude_m * np.sin(2.0 * math.pi * x / wavelength_m)
    # resample to ~5 cm arc length
    s = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))))
    si = np.arange(0.0, s[-1], SPACING_M)
    return np.column_stack((np.interp(si, s, x), np.interp(si, s, y)))


def _waypoint_scenario(xy: np.ndarray, folder: Path, name: str, extra: dict[str, Any]
                       ) -> Scenario:
    csv = folder / f'{name}.csv'
    csv.write_text('x_m,y_m\n' + ''.join(f'{x:.4f},{y:.4f}\n' for x, y in xy))
    length = float(np.sum(np.hypot(*np.diff(xy, axis=0).T)))
    duration = round(length / 0.5 + 5.0, 1)
    heading = math.atan2(xy[1, 1] - xy[0, 1], xy[1, 0] - xy[0, 0])
    over = {'path.waypoints_file': str(csv), 'duration_s': duration,
            'sim.initial_x_m': float(xy[0, 0]), 'sim.initial_y_m': float(xy[0, 1]),
            'sim.initial_heading_rad': heading, 'sim.slip_stop_s': duration,
            'analysis.windows.tracking': [0.0, duration], **extra}
    return load_scenario([SCENARIO], over)


def cpu_step_costs_us(scenario: Scenario, result: Any) -> tuple[float, float]:
    """p50, p99 of the control step in thread CPU time [µs], replaying the run's states."""
    return step_costs_us(scenario, result, clock_ns=time.thread_time_ns)


def _slip_stats(result: Any) -> tuple[float, float]:
    slip = result.metrics['windows'].get('during_slip', result.metrics['windows']['whole'])
    ct = slip['errors']['cross_track']
    return 100.0 * ct['rmse'], 100.0 * ct['max_abs']


def _row(label: str, scenario: Scenario, xy: np.ndarray | None, repeats: int
         ) -> dict[str, Any]:
    result = evaluate(scenario, stop_when_lost=False)
    rmse, peak = _slip_stats(result)
    row: dict[str, Any] = {'case': label, 'rmse_slip_cm': rmse, 'max_slip_cm': peak,
                           'lost': bool(result.lost)}
    if xy is not None and result.run is not None:
        dist = polyline_distances_m(xy, result.run.q[:, :2])
        row['max_polyline_cm'] = 100.0 * float(dist.max())
    costs = [step_costs_us(scenario, result) for _ in range(repeats)]
    row['p50_us'] = min(c[0] for c in costs)
    row['p99_us'] = min(c[1] for c in costs)
    cpu = [cpu_step_costs_us(scenario, result) for _ in range(repeats)]
    row['cpu_p50_us'] = min(c[0] for c in cpu)
    row['cpu_p99_us'] = min(c[1] for c in cpu)
    return row


def _print(controller: str, row: dict[str, Any]) -> None:
    extra = (f"  max to polyline {row['max_polyline_cm']:6.2f} cm"
             if 'max_polyline_cm' in row else '')
    print(f"{controller:12s} {row['case']:16s} rmse(slip) {row['rmse_slip_cm']:5.2f} cm  "
          f"max(slip) {row['max_slip_cm']:6.2f} cm{extra}  step p50 {row['p50_us']:5.0f} "
          f"p99 {row['p99_us']:5.0f} µs  cpu p50 {row['cpu_p50_us']:5.0f} p99 "
          f"{row['cpu_p99_us']:5.0f} µs{'  LOST' if row['lost'] else ''}", flush=True)


def suite(extra: dict[str, Any]) -> None:
    """robust_adp (with ``extra``) on the comparison's cases, seed 0: RMSE, max during slip."""
    base = load_scenario([CONFIG / 'vineyard.yaml'])
    for case in all_cases(False):
        scenario = base.with_overrides({**case.overrides, 'controller.controller': 'robust_adp',
                                        **extra})
        result = evaluate(scenario, stop_when_lost=True)
        head = summary(result.metrics)
        print(f"{case.name:12s} rmse(slip) {head['ct_rmse_slip_cm']:5.2f} cm  max(slip) "
              f"{head['ct_max_slip_cm']:6.2f} cm{'  LOST' if result.lost else ''}", flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--controllers', default='robust_adp,mpc')
    parser.add_argument('--quick', action='store_true', help='seed 0 only, one square')
    parser.add_argument('--cases', default='square,s_curve,vineyard')
    parser.add_argument('--suite', action='store_true',
                        help="robust_adp on bench/compare_controllers.py's cases only")
    parser.add_argument('--repeats', type=int, default=3, help='replays for the step cost')
    parser.add_argument('--set', action='append', default=[],
                        help='scenario override key=value (YAML value), for robust_adp')
    args = parser.parse_args()
    repeats = max(1, args.repeats)
    extra = {}
    for item in args.set:
        key, _, value = item.partition('=')
        extra[key] = yaml.safe_load(value)
    if args.suite:
        suite(extra)
        return 0
    cases = args.cases.split(',')
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        rows: dict[str, list[dict[str, Any]]] = {}
        for controller in args.controllers.split(','):
            over = {'controller.controller': controller,
                    **(extra if controller == 'robust_adp' else {})}
            out = rows.setdefault(controller, [])
            if 'square' in cases:
                for turn in (('right',) if args.quick else ('right', 'left')):
                    xy = square_xy(turn=turn)
                    out.append(_row(f'square_{turn}', _waypoint_scenario(
                        xy, folder, f'square_{turn}', over), xy, repeats))
                    _print(controller, out[-1])
            if 's_curve' in cases:
                xy = s_curve_xy()
                out.append(_row('s_curve', _waypoint_scenario(xy, folder, 's_curve', over), xy,
                                repeats))
                _print(controller, out[-1])
            if 'vineyard' in cases:
                for seed in ((0,) if args.quick else (0, 1, 2)):
                    scenario = load_scenario([SCENARIO], {**over, 'sim.noise_seed': seed})
                    out.append(_row(f'vineyard_seed{seed}', scenario, None, repeats))
                    _print(controller, out[-1])
    if 'robust_adp' in rows and 'mpc' in rows:
        print('\nrobust_adp p99 / mpc p99 per run:')
        for r, m in zip(rows['robust_adp'], rows['mpc'], strict=False):
            print(f"  {r['case']:16s} wall {r['p99_us'] / m['p99_us']:.3f}, cpu "
                  f"{r['cpu_p99_us'] / m['cpu_p99_us']:.3f} (target <= 0.2)")
    print(f'\n({time.perf_counter() - t0:.0f} s)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
