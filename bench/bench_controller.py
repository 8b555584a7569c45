"""Cost and memory of the tracking controllers, plus the scenario numbers of docs/controller.md.

    .venv/bin/python bench/bench_controller.py              # step cost + 1 h memory run
    .venv/bin/python bench/bench_controller.py --scenarios  # + default-scenario comparison,
                                                            #   slip sweep, paper reproduction
    .venv/bin/python bench/bench_controller.py --against REV [--repeat 5]
                                    # robust_adp's step cost, this tree vs another, paired

Prints numbers only (no assertions). The scenarios use sim_node.model.Simulator (RK4, 1 ms).
``--against REV_OR_PATH`` (a git revision or another source tree) replays the step-cost run
of robust_adp in one process per tree, alternately, ``--repeat`` times each, timing every
step with the wall clock and with the thread's CPU time (a shared machine's load shows in the
first far more than in the second); it prints each run's p50/p99, the medians and the ratios
this / other (issue 24: control step p50 <= 60 us).
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
import platform
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from adp_tracker.controllers import ControllerConfig, make_controller  # noqa: E402
from adp_tracker.controllers.config import PaperSettings  # noqa: E402
from adp_tracker.core.vehicle import ActuatorLimits  # noqa: E402
from adp_tracker.path import VineyardConfig, tracking_errors, vineyard_path  # noqa: E402
from sim_node.model import SimConfig, Simulator, SlipConfig  # noqa: E402

PAPER_FINAL_W = (18.5, -1.3, -5.0, -5.9, 9.8, -16.3, 29.7, 51.3, 9.1, 93.0)
PAPER_TABLE1_RMSE = (0.21, 0.07, 0.02, 0.01)


def _rss_kib() -> float:
    with open(f'/proc/{os.getpid()}/statm') as fh:
        return int(fh.read().split()[1]) * os.sysconf('SC_PAGE_SIZE') / 1024.0


def _euler_plant(q: np.ndarray, v: float, rate: float, dt: float, wheelbase: float,
                 slip_left: float) -> None:
    """One explicit Euler step of Eq. 1 with a lateral slip (cheap plant for the cost run)."""
    c, s = math.cos(q[2]), math.sin(q[2])
    q[0] += dt * (v * c - slip_left * s)
    q[1] += dt * (v * s + slip_left * c)
    q[2] += dt * v * math.tan(q[3]) / wheelbase
    q[3] = min(max(q[3] + dt * rate, -0.6), 0.6)


def reference_cost(n: int = 20000) -> float:
    """p50 [µs] of a fixed workload like a control step's (small numpy calls, float maths).

    It never changes with the package, so it shows how fast the machine is at the moment
    (a shared VM's speed swings ~1.6x): a step cost is read next to it.
    """
    x = np.linspace(0.1, 0.4, 4)
    y = np.ones(4)
    m = np.eye(4)
    cost = np.empty(n)
    for k in range(n):
        t0 = time.perf_counter_ns()
        f = 0.0
        for _ in range(8):
            z = x * 0.5 + y
            f += float(np.dot(z, z)) + float((m @ z).item(1))
            f = math.cos(f) * math.sin(f) + math.atan2(f, 1.0 + f * f)
        cost[k] = (time.perf_counter_ns() - t0) * 1e-3
    return float(np.percentile(cost[100:], 50))


def step_cost(name: str, n_steps: int = 20000, dt: float = 0.02) -> float:
    """p50/p99 of one ``step`` (error + command + critic update) in µs, on the vineyard.

    Returns the p50 [µs].
    """
    cfg = ControllerConfig(controller=name, paper=PaperSettings(apply_limits=True))
    ctrl = make_controller(cfg)
    path = vineyard_path(VineyardConfig())
    ctrl.set_path(path)
    q = np.array([0.0, 0.0, math.pi / 2, 0.0])
    rng = np.random.default_rng(0)
    cost = np.empty(n_steps)
    for k in range(n_steps):
        t = (k * dt) % (path.t_end_s - 1.0)
        if k and t < dt:
            ctrl.set_path(path)
            q[:] = (0.0, 0.0, math.pi / 2, 0.0)
        qm = q + rng.normal(0.0, 0.01, 4) * (1, 1, 0.3, 0)
        t0 = time.perf_counter_ns()
        out = ctrl.step(t, qm, dt)
        cost[k] = (time.perf_counter_ns() - t0) * 1e-3
        _euler_plant(q, out.speed_m_s, out.steer_rate_rad_s, dt, 0.8, -0.2 if t > 20 else 0.0)
    cost = cost[100:]
    p50 = float(np.percentile(cost, 50))
    print(f'{name:13s} step: p50 {p50:6.1f} us  p99 '
          f'{np.percentile(cost, 99):6.1f} us  max {cost.max():7.1f} us  ({cost.size} steps)',
          flush=True)
    return p50


#: run in the child, from the tree on PYTHONPATH: robust_adp's step cost, wall and CPU [us]
_STEP_CHILD = r'''
import json, math, time
import numpy as np
from adp_tracker.controllers import ControllerConfig, make_controller
from adp_tracker.controllers.config import PaperSettings
from adp_tracker.path import VineyardConfig, vineyard_path
ctrl = make_controller(ControllerConfig(controller='robust_adp',
                                        paper=PaperSettings(apply_limits=True)))
path = vineyard_path(VineyardConfig())
ctrl.set_path(path)
q = np.array([0.0, 0.0, math.pi / 2, 0.0])
rng = np.random.default_rng(0)
n, dt = 20000, 0.02
wall, cpu = np.empty(n), np.empty(n)
for k in range(n):
    t = (k * dt) % (path.t_end_s - 1.0)
    if k and t < dt:
        ctrl.set_path(path)
        q[:] = (0.0, 0.0, math.pi / 2, 0.0)
    qm = q + rng.normal(0.0, 0.01, 4) * (1, 1, 0.3, 0)
    c0, w0 = time.thread_time_ns(), time.perf_counter_ns()
    out = ctrl.step(t, qm, dt)
    w1, c1 = time.perf_counter_ns(), time.thread_time_ns()
    wall[k], cpu[k] = (w1 - w0) * 1e-3, (c1 - c0) * 1e-3
    v, rate = out.speed_m_s, out.steer_rate_rad_s
    c, s = math.cos(q[2]), math.sin(q[2])
    slip_left = -0.2 if t > 20 else 0.0
    q[0] += dt * (v * c - slip_left * s)
    q[1] += dt * (v * s + slip_left * c)
    q[2] += dt * v * math.tan(q[3]) / 0.8
    q[3] = min(max(q[3] + dt * rate, -0.6), 0.6)
print(json.dumps({key: [float(np.percentile(x[100:], 50)), float(np.percentile(x[100:], 99))]
                  for key, x in (('wall', wall), ('cpu', cpu))}))
'''


def paired_step_cost(against: str, repeat: int, write_docs: bool = False) -> None:
    """robust_adp's step cost from this tree and ``against``, alternately (medians, ratios)."""
    from bench_demo import _tree  # (bench/ is on sys.path when run as a script)
    from docblock import replace_block
    root = Path(__file__).resolve().parents[1]
    lines: list[str] = []

    def say(text: str) -> None:
        lines.append(text)
        print(text, flush=True)

    with tempfile.TemporaryDirectory() as tmp:
        trees = {'other': _tree(against, Path(tmp)), 'this': root}
        runs: dict[str, list[dict[str, list[float]]]] = {label: [] for label in trees}
        for i in range(repeat):
            for label, tree in trees.items():
                load = os.getloadavg()[0]
                env = dict(os.environ, PYTHONPATH=str(tree), OPENBLAS_NUM_THREADS='1')
                proc = subprocess.run([sys.executable, '-c', _STEP_CHILD], env=env, check=True,
                                      capture_output=True, text=True, cwd=tmp)
                runs[label].append(json.loads(proc.stdout))
                r = runs[label][-1]
                say(f'run {i + 1} {label}: robust_adp step p50 {r["wall"][0]:.1f} us wall, '
                    f'{r["cpu"][0]:.1f} us CPU; p99 {r["wall"][1]:.1f} / {r["cpu"][1]:.1f} us; '
                    f'load {load:.1f}')
    med = {label: {key: [statistics.median(r[key][j] for r in rs) for j in (0, 1)]
                   for key in ('wall', 'cpu')} for label, rs in runs.items()}
    names = {'other': against, 'this': 'this tree'}
    for label, m in med.items():
        say(f'{label} ({names[label]}): robust_adp step median p50 {m["wall"][0]:.1f} us wall, '
            f'{m["cpu"][0]:.1f} us CPU; p99 {m["wall"][1]:.1f} / {m["cpu"][1]:.1f} us '
            f'({repeat} runs of 19900 steps)')
    ratio = {key: med['this'][key][0] / med['other'][key][0] for key in ('wall', 'cpu')}
    say(f'paired: this / other p50 = {ratio["wall"]:.3f} wall, {ratio["cpu"]:.3f} CPU '
        f'(target: p50 <= 60 us)')
    if write_docs:
        machine = (f'{platform.machine()}, {os.cpu_count()} cores, Python '
                   f'{platform.python_version()}, {time.strftime("%Y-%m-%d")}')
        command = ' '.join(['bench/bench_controller.py', *sys.argv[1:]]).replace(
            ' --write-docs', '')
        replace_block(root / 'docs' / 'benchmarks.md', 'controller_paired',
                      f'`{command}` ({machine})\n\n```\n' + '\n'.join(lines) + '\n```')


def critic_cost(n: int = 20000) -> None:
    """The critic alone: control (Eq. 14) and one adaptive-law update (Eq. 16–24)."""
    ctrl = make_controller(ControllerConfig())
    critic = ctrl.critic
    rng = np.random.default_rng(1)
    e = rng.normal(0.0, 0.05, 4)
    e_dot = rng.normal(0.0, 0.05, 4)
    u = np.zeros(2)
    g = np.zeros((4, 2))
    g[0, 0] = g[1, 0] = 1.0
    g[3, 1] = 1.0
    for label, fn in (('critic.control', lambda: critic.control(e, g)),
                      ('critic.update', lambda: critic.update(e, e_dot, u, 0.02)),
                      ('path.sample+project', lambda: (ctrl.path.sample(5.0),
                                                       ctrl.path.project(0.01, 2.5, 1.57, 2.5)))):
        if label.startswith('path'):
            ctrl.set_path(vineyard_path(VineyardConfig()))
        cost = np.empty(n)
        for k in range(n):
            t0 = time.perf_counter_ns()
            fn()
            cost[k] = (time.perf_counter_ns() - t0) * 1e-3
        print(f'  {label:22s} p50 {np.percentile(cost, 50):6.1f} us  '
              f'p99 {np.percentile(cost, 99):6.1f} us')


def memory_run(name: str, sim_hours: float = 1.0, dt: float = 0.02) -> None:
    """Tracemalloc + RSS before/after ``sim_hours`` of control steps (path restarted)."""
    ctrl = make_controller(ControllerConfig(controller=name,
                                            paper=PaperSettings(apply_limits=True)))
    path = vineyard_path(VineyardConfig())
    ctrl.set_path(path)
    q = np.array([0.0, 0.0, math.pi / 2, 0.0])
    n_steps = int(round(sim_hours * 3600.0 / dt))
    t_path = 0.0
    tracemalloc.start()
    checkpoints = {}
    wall0 = time.perf_counter()
    for k in range(n_steps):
        if k == 1000:
            checkpoints['after 1000 steps'] = (tracemalloc.get_traced_memory()[0], _rss_kib())
        out = ctrl.step(t_path, q, dt)
        _euler_plant(q, out.speed_m_s, out.steer_rate_rad_s, dt, 0.8, -0.2)
        t_path += dt
        if t_path > path.t_end_s + 1.0:     # start the field again (a new set_path)
            t_path = 0.0
            q[:] = (0.0, 0.0, math.pi / 2, 0.0)
            ctrl.set_path(path)
    checkpoints[f'after {n_steps} steps'] = (tracemalloc.get_traced_memory()[0], _rss_kib())
    tracemalloc.stop()
    wall = time.perf_counter() - wall0
    print(f'{name:13s} memory over {sim_hours:g} h sim ({n_steps} steps, {wall:.0f} s wall):')
    for label, (traced, rss) in checkpoints.items():
        print(f'  {label:22s} traced {traced / 1024.0:8.1f} KiB   RSS {rss:9.0f} KiB')
    print(f'  weight resets {ctrl.n_weight_resets if hasattr(ctrl, "n_weight_resets") else "-"}')


# --------------------------------------------------------------------------- scenarios
def run_scenario(cfg: ControllerConfig, slip: SlipConfig, limits: ActuatorLimits, dt: float,
                 t_end_s: float = 140.0, noise: tuple[float, float] = (0.0, 0.0),
                 seed: int = 1) -> dict:
    """Closed loop on the paper's vineyard with the Simulator; errors from the true state."""
    path = vineyard_path(VineyardConfig(), cfg.model.wheelbase_m)
    sim = Simulator(SimConfig(physics_dt_s=min(dt, 1e-3), limits=limits, slip=slip,
                              noise_position_m=noise[0], noise_heading_rad=noise[1],
                              noise_seed=seed))
    ctrl = make_controller(cfg)
    ctrl.set_path(path)
    n = int(round(t_end_s / dt))
    t_arr, err, sat = np.zeros(n), np.zeros((n, 7)), 0
    w_first = w_last = None
    s_hint = None
    diverged = None
    for k in range(n):
        t = k * dt
        out = ctrl.step(t, sim.measure(), dt)
        q = sim.state
        proj = path.project(q[0], q[1], q[2], s_hint)
        s_hint = proj.s_m
        t_arr[k], err[k] = t, tracking_errors(q, path.sample(t), proj)
        sat += out.saturated
        if out.weights is not None:
            w_last = out.weights
            if w_first is None:
                w_first = out.weights
        if not np.all(np.isfinite(q)) or np.abs(q[:2]).max() > 1e3 or abs(q[3]) > 1e3:
            diverged = t
            break
        sim.advance(out.speed_m_s, out.steer_rate_rad_s, dt)
    k += 1
    return {'t': t_arr[:k], 'e': err[:k], 'saturated': sat, 'w_first': w_first,
            'w_last': w_last, 'diverged_s': diverged, 'ctrl': ctrl, 'steps': k}


def _rmse(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x ** 2))) if x.size else math.nan


def default_scenario(amplitudes: tuple[float, ...]) -> None:
    """The vineyard.yaml scenario: lateral slip, limits, 50 Hz, seeded odometry noise."""
    limits = ActuatorLimits(0.6, 1.0, 0.0, 1.0)
    noise = (0.01, math.radians(0.2))
    print('\ndefault scenario: lateral slip 20-140 s, |δ|≤0.6, |δ̇|≤1, 0≤v≤1, 50 Hz, '
          'noise 1 cm / 0.2°; errors from the true state')
    print(f'{"controller":12s} {"slip":>5s} {"xt RMSE":>8s} {"xt max":>7s} {"max>30s":>8s} '
          f'{"at RMSE":>8s} {"sat%":>5s} {"|dW|/|W|":>8s} resets')
    for amp in amplitudes:
        slip = SlipConfig(model='lateral', amplitude=amp, start_s=20.0, stop_s=140.0)
        for name in ('robust_adp', 'frozen_adp', 'pure_pursuit', 'stanley'):
            r = run_scenario(ControllerConfig(controller=name), slip, limits, 0.02, noise=noise)
            t, e = r['t'], r['e']
            m = (t >= 20.0) & (t < 140.0)
            late = t >= 30.0
            dw = (np.linalg.norm(r['w_last'] - r['w_first']) / np.linalg.norm(r['w_first'])
                  if r['w_first'] is not None else 0.0)
            resets = getattr(r['ctrl'], 'n_weight_resets', '-')
            print(f'{name:12s} {amp:5.2f} {_rmse(e[m, 4]):8.4f} {np.abs(e[m, 4]).max():7.3f} '
                  f'{np.abs(e[late, 4]).max():8.3f} {_rmse(e[m, 5]):8.3f} '
                  f'{100.0 * r["saturated"] / r["steps"]:5.1f} {dw:8.4f} {resets}')


def paper_reproduction(dts: tuple[float, ...], t_end_s: float) -> None:
    """paper_adp on the paper's scenario (paper slip 0.5 from 20 s, no limits, exact odometry)."""
    slip = SlipConfig(model='paper', amplitude=0.5, start_s=20.0, stop_s=140.0)
    print(f'\npaper_adp, paper scenario ({t_end_s:g} s); Table 1 RMSE e_x,e_y,e_θ,e_δ = '
          f'{PAPER_TABLE1_RMSE}')
    for dt in dts:
        for label, kw in (('Eq. 29 start', {}),
                          ('start = paper final W', {'critic.w0': PAPER_FINAL_W})):
            cfg = ControllerConfig.from_mapping({'controller': 'paper_adp', **kw})
            r = run_scenario(cfg, slip, ActuatorLimits(), dt, t_end_s)
            e, t = r['e'], r['t']
            status = f'diverged at {r["diverged_s"]:.3f} s' if r['diverged_s'] is not None \
                else 'ran to the end'
            before = t < min(20.0, t[-1] + dt)
            print(f'  dt {dt * 1e3:5.2f} ms  {label:22s} {status}; RMSE '
                  f'{[round(_rmse(e[:, i]), 3) for i in range(4)]}; |cross| at 10 s '
                  f'{abs(e[min(int(10 / dt), len(e) - 1), 4]):.3f} m, max before 20 s '
                  f'{np.abs(e[before, 4]).max():.3f} m')
            print(f'      final W {np.round(r["w_last"], 1).tolist()}')


def robust_on_paper_scenario() -> None:
    """robust_adp / frozen_adp on the paper's slip model, without and with the limits."""
    slip = SlipConfig(model='paper', amplitude=0.5, start_s=20.0, stop_s=140.0)
    inf = math.inf
    print('\nrobust/frozen on the paper scenario (paper slip 0.5 + 1 rad/s steering term, 50 Hz, '
          'exact odometry)')
    for lim_label, limits, kw in (
            ('no limits', ActuatorLimits(), {'model.limits': {
                'steer_max_rad': inf, 'steer_rate_max_rad_s': inf, 'speed_min_m_s': -inf,
                'speed_max_m_s': inf}}),
            ('default limits', ActuatorLimits(0.6, 1.0, 0.0, 1.0), {})):
        for name in ('robust_adp', 'frozen_adp'):
            r = run_scenario(ControllerConfig.from_mapping({'controller': name, **kw}), slip,
                             limits, 0.02)
            e, t = r['e'], r['t']
            m = t >= 20.0
            status = f'diverged at {r["diverged_s"]:.2f} s' if r['diverged_s'] is not None \
                else 'ran to the end'
            print(f'  {lim_label:14s} {name:10s} {status}; RMSE e_x,e_y,e_θ,e_δ '
                  f'{[round(_rmse(e[:, i]), 3) for i in range(4)]}; cross-track RMSE 20-140 s '
                  f'{_rmse(e[m, 4]):.3f} m, max {np.abs(e[m, 4]).max():.3f} m; '
                  f'sat {100.0 * r["saturated"] / r["steps"]:.0f} %')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenarios', action='store_true', help='also run the scenarios')
    parser.add_argument('--hours', type=float, default=1.0, help='sim hours of the memory run')
    parser.add_argument('--paper-dt', type=float, nargs='+', default=[1e-3, 2e-4, 1e-4],
                        help='control periods [s] for the paper reproduction')
    parser.add_argument('--paper-t-end', type=float, default=140.0)
    parser.add_argument('--against', metavar='REV_OR_PATH',
                        help='only the paired step cost of robust_adp vs another tree')
    parser.add_argument('--repeat', type=int, default=5,
                        help='runs per tree with --against; else the repeats of robust_adp')
    parser.add_argument('--write-docs', action='store_true',
                        help='with --against: the output into docs/benchmarks.md '
                        '(block controller_paired)')
    args = parser.parse_args()
    if args.against:
        paired_step_cost(args.against, args.repeat, args.write_docs)
        return
    print('control step cost (vineyard, 50 Hz, noisy odometry, cheap Euler plant):')
    for name in ('robust_adp', 'frozen_adp', 'paper_adp', 'pure_pursuit', 'stanley'):
        step_cost(name)
    print(f'robust_adp {args.repeat} more times, each after the machine reference '
          f'(a fixed workload: the machine\'s speed now):')
    pairs = []
    for _ in range(args.repeat):
        ref = reference_cost()
        print(f'  machine reference p50 {ref:5.1f} us', flush=True)
        pairs.append((ref, step_cost('robust_adp')))
    refs, steps = zip(*pairs, strict=True)
    print(f'robust_adp step p50: median {statistics.median(steps):.1f} us, range '
          f'{min(steps):.1f}-{max(steps):.1f} us over {len(steps)} runs; machine reference '
          f'median {statistics.median(refs):.1f} us ({min(refs):.1f}-{max(refs):.1f}); '
          f'target p50 <= 60 us')
    critic_cost()
    for name in ('robust_adp', 'paper_adp'):
        memory_run(name, args.hours)
    if args.scenarios:
        default_scenario((0.0, 0.2, 0.3, 0.4, 0.42, 0.45, 0.5, 0.6, -0.4))
        robust_on_paper_scenario()
        paper_reproduction(tuple(args.paper_dt), args.paper_t_end)


if __name__ == '__main__':
    main()
