"""The least cross-track peak any controller can have at a slip onset, under the robot's limits.

Issue 23 asks for a cross-track max during slip ≤ 9.5 cm and issue 25 for ≤ 7 cm on
vineyard.yaml, whose lateral slip (0.2 m/s) starts as a step at 20 s. Neither a controller
nor its observer can know the onset before it happens; this script bounds what any of them
can do from the moment it happens:

- the robot is exactly on the reference at the onset (pose, steering, speed of the
  schedule: the best any tracker can be in);
- after a detection delay τ_d (0 = the slip is known the instant it starts; the reference
  command is held until then), the steering turns at its rate limit to one side until the
  steering limit, and the speed runs at the drive's acceleration limit, down first and up
  from a switch time on (every switch time on a 0.05 s grid, never, and both steering sides
  are tried);
- ideal actuators (no lag: a lag only makes it worse, so the bound holds for lagged robots),
  the scenario's own slip model and path, the simulator's RK4 (sim_node.integrator) at 1 ms;
- the peak is the first local maximum of |cross-track| after the onset; the floor is its
  least value over the policies.

The steering toward the side the slip pushes away from, at the fastest rate, maximizes the
heading turned at every instant, and a faster robot turns faster and needs a smaller crab
angle, so on a straight path this family contains the time-optimal response; in a turn the
path's own curvature enters the heading error, which the search over the speed switch covers.
It is a lower bound for feedback with perfect knowledge of the slip, not a controller.

    PYTHONPATH=. .venv/bin/python bench/slip_onset_floor.py [config/vineyard.yaml]
      [--delays 0,0.05,0.1,0.2] [--set key=value ...]

Prints numbers only (a table: delay, floor [cm], the policy that reaches it).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path
import sys

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from adp_tracker.runs.batch import reference_path  # noqa: E402
from adp_tracker.runs.scenario import load_scenario  # noqa: E402
from sim_node.integrator import integrate  # noqa: E402

DT_S = 0.001
HORIZON_S = 5.0
SWITCH_STEP_S = 0.05


def first_peak_m(scenario, path, t0_s: float, delay_s: float, side: float,
                 switch_s: float) -> float:
    """|cross-track| [m] at its first local maximum after the onset, for one policy."""
    # the simulator's own RK4 (sim_node.integrator) with ideal actuators, from the onset
    sim = dataclasses.replace(scenario.sim_config(), steer_lag_s=0.0, speed_lag_s=0.0,
                              steer_gain=1.0, physics_dt_s=DT_S)
    limits = sim.limits
    ref = path.sample(t0_s)
    q = [float(v) for v in ref.q]
    q += [q[3], ref.speed_m_s]             # X = [q, steering setpoint, wheel speed]
    step = 0
    v = ref.speed_m_s
    s_hint = ref.s_m
    t = t0_s
    peak = 0.0
    accel = limits.accel_max_m_s2 if math.isfinite(limits.accel_max_m_s2) else 1e3
    v_lo = max(limits.speed_min_m_s, 0.0)
    v_hi = limits.speed_max_m_s if math.isfinite(limits.speed_max_m_s) else 10.0
    d_max = min(limits.steer_max_rad, 1.5)
    rate_max = limits.steer_rate_max_rad_s if math.isfinite(limits.steer_rate_max_rad_s) \
        else 1e3
    while t < t0_s + HORIZON_S:
        tau = t - t0_s
        if tau < delay_s:
            r = path.sample(t)
            v, rate = r.speed_m_s, float(r.q_dot[3])
        else:
            up = switch_s >= 0.0 and tau - delay_s >= switch_s
            v = min(max(v + (accel if up else -accel) * DT_S, v_lo), v_hi)
            rate = side * rate_max if abs(q[3]) < d_max or q[3] * side < 0.0 else 0.0
        q = integrate(q, v, rate, sim, t0_s, step, 1)
        step += 1
        t = t0_s + step * DT_S
        proj = path.project(q[0], q[1], s_hint_m=s_hint)
        s_hint = proj.s_m
        err = abs(proj.cross_track_m)
        if err >= peak:
            peak = err
        elif peak > 1e-3 and tau > delay_s:
            return peak
    return peak


def floor_m(scenario, path, t0_s: float, delay_s: float) -> tuple[float, float, float]:
    """(least peak [m], steering side, speed switch time [s], -1 = never accelerate)."""
    best = (math.inf, 0.0, 0.0)
    n = int(round(1.5 / SWITCH_STEP_S))
    switches = [-1.0] + [k * SWITCH_STEP_S for k in range(n + 1)]
    for side in (1.0, -1.0):
        for switch in switches:
            peak = first_peak_m(scenario, path, t0_s, delay_s, side, switch)
            if peak < best[0]:
                best = (peak, side, switch)
    return best


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('scenario', nargs='?', default=str(ROOT / 'config' / 'vineyard.yaml'))
    parser.add_argument('--delays', default='0,0.05,0.1,0.2',
                        help='detection delays [s], comma-separated')
    parser.add_argument('--onset', type=float, default=None,
                        help='onset time [s] (default: the scenario slip onset)')
    parser.add_argument('--set', action='append', default=[], help='override key=value')
    args = parser.parse_args()
    over = {}
    for item in args.set:
        key, _, value = item.partition('=')
        over[key] = yaml.safe_load(value)
    scenario = load_scenario([args.scenario], over)
    path = reference_path(scenario)
    sim = scenario.sim_config()
    t0 = sim.slip.onset_s if args.onset is None else args.onset
    lim = sim.limits
    ref = path.sample(t0)
    print(f'{scenario.name}: slip onset at {t0:g} s, reference speed {ref.speed_m_s:.3g} m/s, '
          f'curvature {ref.curvature_1_m:.3g} 1/m; limits: steering {lim.steer_max_rad:g} rad '
          f'at {lim.steer_rate_max_rad_s:g} rad/s, speed [{lim.speed_min_m_s:g}, '
          f'{lim.speed_max_m_s:g}] m/s, acceleration {lim.accel_max_m_s2:g} m/s²\n')
    print('| detection delay [s] | floor of the cross-track peak [cm] | steering side | '
          'speed up from [s] |')
    print('|---:|---:|---:|---:|')
    for delay in (float(d) for d in args.delays.split(',')):
        peak, side, switch = floor_m(scenario, path, t0, delay)
        up = 'never' if switch < 0.0 else f'{switch:.2f}'
        print(f'| {delay:g} | {100.0 * peak:.2f} | {"left" if side > 0 else "right"} | '
              f'{up} |', flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
