"""The operating envelope (issue 11): any start, slip, sideslip, tight turns, a sharp corner.

Batch runs (no ROS) of config/vineyard.yaml with overrides, ground-truth errors, the metrics
of adp_tracker.analysis.metrics (completion, stalls). Prints the tables of docs/benchmarks.md:

- starts on a grid around the path's first pose (0, 0), heading +y: the centre, 1.5 m
  (4 directions) and 3 m (8 directions) away, headings −150° … +150° off the path's, with
  no slip and with lateral slip 0.2 m/s from t = 0 (3 rows, 150 s): completed, joined
  within 30 s (joined: |e_c| < 5 cm with the direction of travel within 0.1 rad of the
  path's, staying within 5 cm for 2 s), cross-track RMSE from joining to the end ≤ 2 cm;
- sideslip β = 0.2 rad and turn diameter 3 m (row spacing 5 m): RMSE during slip ≤ 2 cm;
- a dense 90° polyline (10 m legs, 5 cm poses): completed, max |e_c| ≤ the geometric
  minimum + 10 cm, the geometric minimum being the least largest distance a curve of the
  robot's smallest turning radius can keep round the corner (found here: three full-lock
  arcs out-in-out, instant steering changes), no slip and with the scenario's slip;
- the nominal vineyard (seeds 0, 1, 2): RMSE during slip ≤ 1.5 cm, max ≤ 9 cm (means).

    .venv/bin/python bench/envelope.py [--quick] [--controllers robust_adp,stanley]
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import math
from pathlib import Path
import sys
import tempfile
import time
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from adp_tracker.analysis.metrics import compute_metrics, run_errors  # noqa: E402
from adp_tracker.controllers import make_controller  # noqa: E402
from adp_tracker.core.angles import wrap_angle  # noqa: E402
from adp_tracker.core.rundata import RunData  # noqa: E402
from adp_tracker.path import ReferencePath, path_from_arrays  # noqa: E402
from adp_tracker.runs.batch import reference_path, run_scenario  # noqa: E402
from adp_tracker.runs.scenario import Scenario, load_scenario  # noqa: E402
from sim_node.model import Simulator  # noqa: E402

SCENARIO = ROOT / 'config' / 'vineyard.yaml'
HEADINGS_DEG = (-150, -100, -50, 0, 50, 100, 150)
JOIN_M, JOIN_COURSE_RAD, JOIN_HOLD_S = 0.05, 0.1, 2.0


@dataclass(frozen=True)
class Outcome:
    """What one run achieved (distances in m, times in s)."""

    completed: bool
    stalled: bool
    t_join_s: float
    rmse_after_join_m: float
    rmse_slip_m: float
    max_m: float
    max_slip_m: float


def _scenario(overrides: dict[str, Any]) -> Scenario:
    return load_scenario([SCENARIO], overrides)


def _corner_arrays(leg_m: float = 10.0, spacing_m: float = 0.05) -> dict[str, np.ndarray]:
    n = int(round(leg_m / spacing_m))
    a = np.arange(n + 1) * spacing_m
    return {'x_m': np.concatenate((np.zeros(n + 1), a[1:])),
            'y_m': np.concatenate((a, np.full(n, leg_m)))}


def _own_loop(scenario: Scenario, path: ReferencePath) -> RunData:
    """The closed loop on ``path`` (until the batch runner takes ``path.waypoints_file``)."""
    sim = Simulator(scenario.sim_config())
    ctrl = make_controller(scenario.controller_config())
    ctrl.set_path(path)
    n, dt = scenario.n_steps, scenario.period_s
    t, q = np.empty(n + 1), np.empty((n + 1, 4))
    slip = np.empty(n + 1, dtype=bool)
    for k in range(n + 1):
        t[k], q[k], slip[k] = sim.t_s, sim.state, sim.slip_active
        out = ctrl.step(t[k], sim.measure(), dt)
        if k < n:
            sim.advance(out.speed_m_s, out.steer_rate_rad_s, dt)
    return RunData(t_s=t, q=q, path=path, slip_t_s=t, slip_active=slip)


def _corner_run(overrides: dict[str, Any], folder: Path) -> RunData:
    """The corner through the batch runner when it reads waypoint files, else own loop."""
    arrays = _corner_arrays()
    csv = folder / 'corner.csv'
    rows = zip(arrays['x_m'], arrays['y_m'], strict=True)
    csv.write_text('x_m,y_m\n' + ''.join(f'{x:.4f},{y:.4f}\n' for x, y in rows))
    try:
        scenario = _scenario({**overrides, 'path.waypoints_file': str(csv)})
        if abs(reference_path(scenario).length_m - 20.0) < 0.1:
            return run_scenario(scenario)
    except ValueError:
        scenario = _scenario(overrides)
    path = path_from_arrays(arrays, wheelbase_m=scenario.vehicle['wheelbase_m'],
                            speed_m_s=scenario.path['speed_m_s'])
    return _own_loop(scenario, path)


def _outcome(run: RunData) -> Outcome:
    errors = run_errors(run)
    comp = compute_metrics(run, errors=errors)['completion']
    t, cross = run.t_s, np.abs(errors['cross_track'])
    course = np.arctan2(np.gradient(run.q[:, 1]), np.gradient(run.q[:, 0]))
    path_heading = run.q[:, 2] - errors['heading']
    near = cross < JOIN_M
    aligned = near & (np.abs(wrap_angle(course - path_heading)) < JOIN_COURSE_RAD)
    hold = int(round(JOIN_HOLD_S / (t[1] - t[0])))
    t_join = next((float(t[k]) for k in np.flatnonzero(aligned) if np.all(near[k:k + hold])),
                  math.nan)
    t_end = comp['t_complete_s'] if comp['completed'] else float(t[-1])
    after = (t >= t_join) & (t <= t_end)
    slip = np.zeros(t.size, dtype=bool)
    for on, off in run.slip_intervals():
        slip |= (t >= on) & (t <= off)
    return Outcome(comp['completed'], comp['stalled'], t_join,
                   float(np.sqrt(np.mean(cross[after] ** 2))) if after.any() else math.nan,
                   float(np.sqrt(np.nanmean(cross[slip] ** 2))) if slip.any() else math.nan,
                   float(np.nanmax(cross)), float(np.nanmax(cross[slip])) if slip.any()
                   else math.nan)


def _grid_starts(quick: bool) -> list[tuple[float, float, int]]:
    """(x, y, heading offset [deg]) of the starts: path start (0, 0) heading +y."""
    offsets = [(0.0, 0.0)]
    offsets += [(1.5 * math.cos(a), 1.5 * math.sin(a)) for a in np.radians([0, 90, 180, 270])]
    offsets += [(3.0 * math.cos(a), 3.0 * math.sin(a)) for a in np.radians(range(0, 360, 45))]
    if quick:
        offsets = offsets[::3]
    return [(x, y, h) for x, y in offsets for h in HEADINGS_DEG]


def envelope_grid(controller: str, quick: bool) -> list[str]:
    """The grid table rows (one per slip condition) and the worst starts."""
    lines = ['| controller | slip | runs | completed | joined ≤ 30 s | stalled | '
             'max t_join s | RMSE after join: mean / max cm | met |', '|' + '---|' * 9]
    worst: list[tuple[float, str]] = []
    for slip in (0.0, 0.2):
        outs = []
        for x, y, h in _grid_starts(quick):
            run = run_scenario(_scenario({
                'controller.controller': controller, 'path.n_rows': 3, 'duration_s': 150.0,
                'sim.initial_x_m': x, 'sim.initial_y_m': y,
                'sim.initial_heading_rad': math.pi / 2 + math.radians(h),
                'sim.slip_amplitude': slip, 'sim.slip_start_s': 0.0}))
            out = _outcome(run)
            outs.append(out)
            worst.append((out.rmse_after_join_m if math.isfinite(out.rmse_after_join_m)
                          else math.inf,
                          f'slip {slip}, start ({x:+.2f}, {y:+.2f}) m, {h:+d}°: t_join '
                          f'{out.t_join_s:.1f} s, RMSE {100 * out.rmse_after_join_m:.2f} cm'))
        n = len(outs)
        done = sum(o.completed for o in outs)
        joined = sum(o.t_join_s <= 30.0 for o in outs)
        rmse = np.array([o.rmse_after_join_m for o in outs])
        ok = done == n and joined == n and bool(np.all(rmse <= 0.02))
        lines.append(f'| {controller} | {slip:.1f} m/s | {n} | {100 * done / n:.0f} % | '
                     f'{100 * joined / n:.0f} % | {sum(o.stalled for o in outs)} | '
                     f'{np.nanmax([o.t_join_s for o in outs]):.1f} | '
                     f'{100 * np.nanmean(rmse):.2f} / {100 * np.nanmax(rmse):.2f} | '
                     f'{"yes" if ok else "NO"} |')
    worst.sort(reverse=True)
    lines += ['', 'worst starts (by RMSE after joining):', '']
    lines += [f'- {text}' for _, text in worst[:4]]
    return lines


def corner_minimum_m(radius_m: float) -> float:
    """Least largest distance [m] from a right-angle corner's legs for turns of ``radius_m``.

    Searched over out-in-out full-lock arcs L(α₁)·R(π/2+α₁+α₂)·L(α₂), started where they end
    on the outgoing leg (instant steering changes; a lower bound for the rate-limited robot).
    """
    best = math.inf
    ds = 0.002 * radius_m
    for a1 in np.linspace(0.0, 1.0, 41):
        for a2 in np.linspace(0.0, 1.0, 41):
            pieces = ((1.0, a1), (-1.0, math.pi / 2 + a1 + a2), (1.0, a2))
            k = np.concatenate([np.full(max(1, round(ang * radius_m / ds)), sgn / radius_m)
                                for sgn, ang in pieces])
            th = math.pi / 2 + np.concatenate(([0.0], np.cumsum(k[:-1] * ds)))
            mid = th + 0.5 * k * ds
            x = np.concatenate(([0.0], np.cumsum(np.cos(mid[:-1]) * ds)))
            y = np.concatenate(([0.0], np.cumsum(np.sin(mid[:-1]) * ds)))
            y = y - y[-1]      # start so that it ends on the outgoing leg y = 0 (corner 0, 0)
            leg1 = np.where(y <= 0.0, np.abs(x), np.hypot(x, y))
            leg2 = np.where(x >= 0.0, np.abs(y), np.hypot(x, y))
            best = min(best, float(np.max(np.minimum(leg1, leg2))))
    return best


def _vineyard_cases(controller: str, seeds: tuple[int, ...]) -> list[str]:
    lines = ['| case | measured | target | met |', '|---|---|---|---|']
    base = {'controller.controller': controller}
    for label, over in (('sideslip β = 0.2 rad', {'sim.slip_model': 'sideslip'}),
                        ('turn diameter 3 m, lateral slip 0.2 m/s',
                         {'path.turn_diameter_m': 3.0})):
        rmse = [_outcome(run_scenario(_scenario({**base, **over, 'sim.noise_seed': s})))
                .rmse_slip_m for s in seeds]
        lines.append(f'| {label}: RMSE during slip (mean of seeds {list(seeds)}) | '
                     f'{100 * np.mean(rmse):.2f} cm (worst {100 * max(rmse):.2f}) | ≤ 2 cm | '
                     f'{"yes" if np.mean(rmse) <= 0.02 else "NO"} |')
    nominal = [_outcome(run_scenario(_scenario({**base, 'sim.noise_seed': s}))) for s in seeds]
    rmse = float(np.mean([o.rmse_slip_m for o in nominal]))
    peak = float(np.mean([o.max_slip_m for o in nominal]))
    lines.append(f'| nominal vineyard: RMSE during slip (mean of seeds {list(seeds)}) | '
                 f'{100 * rmse:.2f} cm | ≤ 1.5 cm | {"yes" if rmse <= 0.015 else "NO"} |')
    lines.append(f'| nominal vineyard: max during slip (mean of seeds) | {100 * peak:.2f} cm | '
                 f'≤ 9 cm | {"yes" if peak <= 0.09 else "NO"} |')
    return lines


def _corner_cases(controller: str) -> list[str]:
    scenario = _scenario({})
    wheelbase = scenario.vehicle['wheelbase_m']
    radius = wheelbase / math.tan(scenario.vehicle['steer_max_rad'])
    minimum = corner_minimum_m(radius)
    lines = [f'90° polyline corner: smallest turning radius {radius:.3f} m, geometric '
             f'minimum of the largest deviation {100 * minimum:.1f} cm '
             f'({minimum / radius:.3f}·R); target ≤ {100 * (minimum + 0.10):.1f} cm', '',
             '| slip | completed | stalled | max cm | met |', '|---|---|---|---|---|']
    with tempfile.TemporaryDirectory() as tmp:
        for label, slip in (('none', 0.0), ('lateral 0.2 m/s from 20 s', 0.2)):
            run = _corner_run({'controller.controller': controller, 'duration_s': 60.0,
                               'sim.initial_x_m': 0.0, 'sim.initial_y_m': 0.0,
                               'sim.initial_heading_rad': math.pi / 2,
                               'sim.slip_amplitude': slip}, Path(tmp))
            out = _outcome(run)
            ok = out.completed and out.max_m <= minimum + 0.10
            lines.append(f'| {label} | {out.completed} | {out.stalled} | '
                         f'{100 * out.max_m:.1f} | {"yes" if ok else "NO"} |')
    return lines


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='a third of the grid, one seed')
    parser.add_argument('--controllers', default='robust_adp', help='comma-separated')
    args = parser.parse_args()
    t0 = time.perf_counter()
    seeds = (0,) if args.quick else (0, 1, 2)
    for controller in args.controllers.split(','):
        print(f'### {controller}\n')
        print('\n'.join(envelope_grid(controller, args.quick)) + '\n', flush=True)
        print('\n'.join(_vineyard_cases(controller, seeds)) + '\n', flush=True)
        print('\n'.join(_corner_cases(controller)) + '\n', flush=True)
    print(f'({time.perf_counter() - t0:.0f} s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
