"""Simulator throughput and the cost of one batch run: physics steps/s, odometry messages/s.

Targets: issue 2, 140 s of sim time at 1 ms physics / 50 Hz odometry in under 5 s wall (ROS);
issue 14, one 140 s vineyard run in the batch runner <= 0.5 s of compute inside the process
(`time.perf_counter` around `run_scenario`, median of 3; the breakdown shows where it goes).
Run: `make bench-sim` (or .venv/bin/python bench/bench_sim.py). Prints numbers, asserts nothing.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Iterator
import contextlib
import cProfile
import functools
import os
from pathlib import Path
import pstats
import statistics
import sys
import time
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', '71')

SCENARIO = Path(__file__).resolve().parents[1] / 'config' / 'vineyard.yaml'


def bench_pure(sim_s: float) -> None:
    """Simulator.advance + measure at 50 Hz: the fast kernels, the generic path, with lag."""
    from sim_node.model import SimConfig, Simulator, SlipConfig
    slip = SlipConfig(model='lateral', amplitude=0.2, start_s=20.0)
    cases = (('fast path (lateral step)', SimConfig(slip=slip, noise_position_m=0.01,
                                                     noise_heading_rad=0.0035), True),
             ('generic path (same case)', SimConfig(slip=slip, noise_position_m=0.01,
                                                    noise_heading_rad=0.0035), False),
             ('steering lag 0.1 s (generic)', SimConfig(slip=slip, steer_lag_s=0.1), True))
    n = int(round(sim_s * 50))
    for label, cfg, fast in cases:
        sim = Simulator(cfg, fast=fast)
        t0 = time.perf_counter()
        for _ in range(n):
            sim.advance(0.5, 0.05, 0.02)
            sim.measure()
        wall = time.perf_counter() - t0
        steps = sim_s / cfg.physics_dt_s
        print(f'ROS-free, {label}: {sim_s:.0f} s sim at 1 ms RK4 in {wall:.3f} s wall = '
              f'{steps / wall:,.0f} physics steps/s ({1e6 * wall / steps:.2f} us/step)')


def _definition(cls: type, name: str) -> Any:
    """The raw attribute ``name`` (function or property) from the first class defining it."""
    return next(c.__dict__[name] for c in cls.__mro__ if name in c.__dict__)


@contextlib.contextmanager
def timed(owners: list[tuple[type, str]]) -> Iterator[dict[str, float]]:
    """Accumulate the wall time spent in each ``(class, method or property)`` while inside."""
    spent: dict[str, float] = {}
    # (class, name, the definition found along the MRO, whether the class itself has it)
    saved = [(cls, name, _definition(cls, name), name in cls.__dict__) for cls, name in owners]

    def wrap(key: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(fn)
        def inner(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[key] = spent.get(key, 0.0) + time.perf_counter() - t0
        return inner

    try:
        for cls, name, fn, _ in saved:
            key = f'{cls.__name__}.{name}'
            setattr(cls, name, property(wrap(key, fn.fget)) if isinstance(fn, property)
                    else wrap(key, fn))
        yield spent
    finally:
        for cls, name, fn, own in saved:
            if own:
                setattr(cls, name, fn)
            else:
                delattr(cls, name)


def bench_batch(repeats: int, profile: bool) -> None:
    """`run_scenario` on vineyard.yaml: median wall, then where the time goes."""
    from adp_tracker.controllers import make_controller
    from adp_tracker.runs.batch import run_scenario
    from adp_tracker.runs.scenario import load_scenario
    from sim_node.model import Simulator
    scenario = load_scenario([SCENARIO], {'duration_s': 140.0})  # the target's 140 s run
    run_scenario(scenario)  # warm caches (as bench_sweep does)
    walls, cpus = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        run_scenario(scenario)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    print(f'batch run_scenario(vineyard.yaml, {scenario.duration_s:g} s, '
          f'{scenario.n_steps} control steps, {scenario.sim["physics_dt_s"] * 1e3:g} ms RK4): '
          f'median {statistics.median(walls):.3f} s wall of {repeats} '
          f'({", ".join(f"{w:.3f}" for w in walls)}), CPU {statistics.median(cpus):.3f} s '
          f'(target <= 0.5 s)')
    controller = type(make_controller(scenario.controller_config()))
    owners = [(Simulator, 'advance'), (Simulator, 'measure'), (Simulator, 'slip_active'),
              (Simulator, 'state'), (controller, 'step')]
    with timed(owners) as spent:
        t0 = time.perf_counter()
        run_scenario(scenario)
        total = time.perf_counter() - t0
    inside = sum(spent.values())
    parts = ', '.join(f'{key} {value:.3f} s' for key, value in spent.items())
    print(f'  where it goes (one instrumented run, {total:.3f} s): {parts}, the rest (batch '
          f'loop, path, RunData) {total - inside:.3f} s')
    if profile:
        prof = cProfile.Profile()
        prof.runcall(run_scenario, scenario)
        print('  cProfile, top functions by own time (the profiler inflates small calls):')
        stats = pstats.Stats(prof, stream=sys.stdout).sort_stats('tottime')
        stats.print_stats(12)


def bench_ros(sim_s: float, lockstep: bool) -> float:
    from nav_msgs.msg import Odometry
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from adp_tracker.ros.qos import RELIABLE_QOS
    from sim_node.sim import SimNode

    context = Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    listener = rclpy.create_node('bench_listener', context=context)
    stamps: list[float] = []
    listener.create_subscription(Odometry, 'odom', lambda m: stamps.append(m.header.stamp.sec),
                                 RELIABLE_QOS)
    executor.add_node(listener)
    # wait for discovery before starting the free-running simulator
    deadline = time.monotonic() + 10.0
    sim = None
    t_start = 0.0
    try:
        sim = SimNode(context=context, parameter_overrides=[
            Parameter('real_time_factor', value=0.0), Parameter('lockstep', value=lockstep)])
        # lockstep with an answering listener gives exactly one odom per period: the sim is
        # paced by the slowest part of the loop, as in the demo
        from geometry_msgs.msg import TwistStamped  # the default command_type
        pub = listener.create_publisher(TwistStamped, 'cmd_vel', RELIABLE_QOS)

        def answer(msg: Odometry) -> None:
            cmd = TwistStamped()
            cmd.header.stamp = msg.header.stamp  # the state it answers (lockstep matching)
            cmd.twist.linear.x = 0.5
            pub.publish(cmd)
        listener.create_subscription(Odometry, 'ground_truth/odom', answer, RELIABLE_QOS)
        executor.add_node(sim)
        while not stamps and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        t_start = time.perf_counter()
        n0 = len(stamps)
        t0_sim = sim.sim.t_s
        while sim.sim.t_s - t0_sim < sim_s - 1e-9:
            executor.spin_once(timeout_sec=1.0)
        wall = time.perf_counter() - t_start
        got = len(stamps) - n0
        mode = 'lockstep, command answered per step' if lockstep else 'free-running'
        print(f'ROS in-process (rtf 0, {mode}): {sim_s:.0f} s sim in {wall:.2f} s wall, '
              f'{got} odom messages received = {got / wall:,.0f} odom msg/s '
              f'({sim_s / wall:,.1f}x real time)')
    finally:
        executor.shutdown()
        if sim is not None:
            sim.destroy_node()
        listener.destroy_node()
        rclpy.try_shutdown(context=context)
    return wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--sim-s', type=float, default=140.0)
    parser.add_argument('--repeats', type=int, default=3, help='batch runs for the median')
    parser.add_argument('--profile', action='store_true', help='cProfile one batch run')
    parser.add_argument('--no-ros', action='store_true', help='skip the ROS benchmarks')
    args = parser.parse_args()
    print(f'bench_sim: {os.cpu_count()} cores')
    bench_pure(args.sim_s)
    bench_batch(args.repeats, args.profile)
    if not args.no_ros:
        bench_ros(args.sim_s, lockstep=False)
        bench_ros(args.sim_s, lockstep=True)


if __name__ == '__main__':
    main()
