"""Simulator throughput: physics steps/s without ROS, odometry messages/s through ROS.

Target (issue 2): 140 s of sim time at 1 ms physics / 50 Hz odometry in under 5 s wall.
Run: `make bench-sim` (or .venv/bin/python bench/bench_sim.py). Prints numbers, asserts nothing.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', '71')


def bench_pure(sim_s: float) -> float:
    from sim_node.model import SimConfig, Simulator, SlipConfig
    sim = Simulator(SimConfig(slip=SlipConfig(model='lateral', amplitude=0.2, start_s=20.0),
                              noise_position_m=0.01, noise_heading_rad=0.0035))
    n = int(round(sim_s * 50))
    t0 = time.perf_counter()
    for _ in range(n):
        sim.advance(0.5, 0.05, 0.02)
        sim.measure()
    wall = time.perf_counter() - t0
    steps = sim_s / sim.config.physics_dt_s
    print(f'ROS-free: {sim_s:.0f} s sim at 1 ms RK4 in {wall:.3f} s wall '
          f'= {steps / wall:,.0f} physics steps/s ({sim_s / wall:,.0f}x real time)')
    return wall


def bench_ros(sim_s: float, lockstep: bool) -> float:
    from nav_msgs.msg import Odometry
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from adp_tracker.rosutil import RELIABLE_QOS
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
        from geometry_msgs.msg import Twist
        pub = listener.create_publisher(Twist, 'cmd_vel', RELIABLE_QOS)
        cmd = Twist()
        cmd.linear.x = 0.5

        def answer(_msg: Odometry) -> None:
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
    args = parser.parse_args()
    print(f'bench_sim: {os.cpu_count()} cores')
    bench_pure(args.sim_s)
    bench_ros(args.sim_s, lockstep=False)
    bench_ros(args.sim_s, lockstep=True)


if __name__ == '__main__':
    main()
