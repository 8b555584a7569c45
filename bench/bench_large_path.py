"""A 100 000-pose reference path published mid-run: the largest cmd_vel gap, in control periods.

Three processes, as with `ros2 run`: the controller node (timer trigger, 50 Hz, wall clock), a
path publisher (builds the big `nav_msgs/Path` and publishes it at a given wall time) and this
script, which feeds odometry and steering at 50 Hz on the reference, publishes a small initial
path and records when each `cmd_vel` arrives. Prints the largest gap between commands before
the big path and in the seconds after it was published, in control periods, and when the
controller had the new path (its log line).

    .venv/bin/python bench/bench_large_path.py [--poses 100000] [--repeat 3]
        [--pythonpath DIR]   # the controller from another tree (e.g. an old copy)
        [-p NAME:=VALUE ...] # controller parameters
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', '81')

RATE_HZ = 50.0
SPEED_M_S = 0.5


def path_message(n_poses: int, t0_s: float, spacing_m: float) -> object:
    """A stamped row along +y from the origin at SPEED_M_S, gently winding (x = 0.5 sin)."""
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path as PathMsg
    import numpy as np

    from adp_tracker.ros.msgconv import s_to_sec_nanosec, yaw_to_quaternion

    s = np.arange(n_poses) * spacing_m
    x, y = 0.5 * np.sin(s / 20.0), s
    yaw = np.arctan2(np.gradient(y), np.gradient(x))
    msg = PathMsg()
    msg.header.frame_id = 'odom'
    poses = []
    for i in range(n_poses):
        pose = PoseStamped()
        pose.header.frame_id = 'odom'
        pose.header.stamp.sec, pose.header.stamp.nanosec = s_to_sec_nanosec(
            t0_s + float(s[i]) / SPEED_M_S)
        pose.pose.position.x, pose.pose.position.y = float(x[i]), float(y[i])
        _, _, pose.pose.orientation.z, pose.pose.orientation.w = yaw_to_quaternion(float(yaw[i]))
        poses.append(pose)
    msg.poses = poses
    return msg


def serve_path(n_poses: int, t0_s: float, at_s: float) -> None:
    """Subprocess: publish the big path at wall time ``at_s``; print when it went out."""
    from nav_msgs.msg import Path as PathMsg
    import rclpy

    from adp_tracker.ros.qos import LATCHED_QOS

    rclpy.init(args=[])
    node = rclpy.create_node('big_path_publisher')
    pub = node.create_publisher(PathMsg, 'reference_path', LATCHED_QOS)
    msg = path_message(n_poses, t0_s, 0.05)
    while time.time() < at_s:
        rclpy.spin_once(node, timeout_sec=0.01)
    pub.publish(msg)
    print(f'published {time.time():.6f}', flush=True)
    try:
        while True:  # latched: stay until stopped
            rclpy.spin_once(node, timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def one_run(n_poses: int, before_s: float, after_s: float, pythonpath: str,
            ros_params: list[str]) -> dict[str, float]:
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from nav_msgs.msg import Path as PathMsg
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from adp_tracker.ros.msgconv import s_to_sec_nanosec, yaw_to_quaternion
    from adp_tracker.ros.qos import LATCHED_QOS, RELIABLE_QOS

    env = dict(os.environ, PYTHONPATH=pythonpath)
    t0 = time.time() + 2.0
    with tempfile.TemporaryFile('w+') as log:
        controller = subprocess.Popen(
            [sys.executable, '-m', 'adp_tracker.nodes.controller', '--ros-args',
             '-p', 'control_trigger:=timer', '-p', f'control_rate_hz:={RATE_HZ}',
             '-p', 'command_type:=twist',  # what this probe subscribes to
             *(arg for param in ros_params for arg in ('-p', param))],
            env=env, cwd=pythonpath, stdout=subprocess.DEVNULL, stderr=log)
        context = Context()
        rclpy.init(args=[], context=context)
        executor = SingleThreadedExecutor(context=context)
        node = rclpy.create_node('probe', context=context)
        executor.add_node(node)
        arrivals: list[float] = []
        node.create_subscription(Twist, 'cmd_vel', lambda _: arrivals.append(time.time()),
                                 RELIABLE_QOS)
        odom_pub = node.create_publisher(Odometry, 'odom', RELIABLE_QOS)
        joint_pub = node.create_publisher(JointState, 'joint_states', RELIABLE_QOS)
        small_pub = node.create_publisher(PathMsg, 'reference_path', LATCHED_QOS)
        small_pub.publish(path_message(400, t0, 0.05))  # 20 m of the same row

        def feed() -> None:  # the robot exactly on the reference
            now = time.time()
            s = max(now - t0, 0.0) * SPEED_M_S
            stamp = s_to_sec_nanosec(now)
            joint = JointState(name=['steering_joint'], position=[0.0])
            joint.header.stamp.sec, joint.header.stamp.nanosec = stamp
            joint_pub.publish(joint)
            odom = Odometry()
            odom.header.stamp = joint.header.stamp
            odom.header.frame_id = 'odom'
            odom.pose.pose.position.x = 0.5 * math.sin(s / 20.0)
            odom.pose.pose.position.y = s
            yaw = math.atan2(1.0, 0.5 / 20.0 * math.cos(s / 20.0))
            _, _, odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = \
                yaw_to_quaternion(yaw)
            odom_pub.publish(odom)

        node.create_timer(1.0 / RATE_HZ, feed)
        publisher = None
        try:
            deadline = time.monotonic() + 60.0
            while len(arrivals) < 2 * RATE_HZ:  # the controller up and commanding
                if time.monotonic() > deadline:
                    raise RuntimeError('no cmd_vel from the controller')
                executor.spin_once(timeout_sec=0.01)
            at = time.time() + before_s + 4.0  # the publisher needs ~3 s to build the message
            publisher = subprocess.Popen(
                [sys.executable, __file__, '--serve', str(n_poses), str(t0), str(at)],
                env=dict(os.environ, PYTHONPATH=str(ROOT)), cwd=ROOT,
                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
            end = at + after_s + 3.0  # publish() itself serializes for ~1 s
            while time.time() < end:
                executor.spin_once(timeout_sec=0.005)
        finally:
            for proc in (publisher, controller):
                if proc is not None:
                    proc.send_signal(signal.SIGINT)
            out = publisher.communicate(timeout=30)[0] if publisher is not None else ''
            controller.wait(timeout=30)
            node.destroy_node()
            executor.shutdown()
            rclpy.try_shutdown(context=context)
        log.seek(0)
        text = log.read()
    published = float(re.search(r'published ([0-9.]+)', out).group(1))
    applied = [float(m.group(1)) for m in re.finditer(
        r'\[INFO\] \[([0-9.]+)\] \[controller\]: (?:reference|replan): ([0-9.]+) m', text)
        if float(m.group(2)) > 1000.0]
    period = 1.0 / RATE_HZ
    gaps = [(b - a, b) for a, b in zip(arrivals, arrivals[1:], strict=False)]
    before = [g for g, t in gaps if published - before_s <= t < published]
    after = [g for g, t in gaps if published <= t <= published + after_s]
    worst = max((g, t) for g, t in gaps if published <= t <= published + after_s)
    return {'max_gap_before': max(before) / period, 'max_gap_after': max(after) / period,
            'worst_at_s': worst[1] - published,
            'over_2_before': sum(g > 2 * period for g in before),
            'over_2_after': sum(g > 2 * period for g in after),
            'applied_after_s': applied[0] - published if applied else math.nan,
            'commands_after': len(after)}


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == '--serve':
        serve_path(int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4]))
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--poses', type=int, default=100_000)
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--before-s', type=float, default=3.0)
    parser.add_argument('--after-s', type=float, default=8.0)
    parser.add_argument('--pythonpath', default=str(ROOT),
                        help='where the controller node is imported from')
    parser.add_argument('-p', dest='params', action='append', default=[],
                        help='a controller parameter NAME:=VALUE (repeatable)')
    args = parser.parse_args()
    print(f'{args.poses} poses published mid-run; controller at {RATE_HZ:g} Hz from '
          f'{args.pythonpath} {" ".join(args.params)}')
    worst = [0.0, 0.0]
    for i in range(args.repeat):
        r = one_run(args.poses, args.before_s, args.after_s, args.pythonpath, args.params)
        worst = [max(worst[0], r['max_gap_before']), max(worst[1], r['max_gap_after'])]
        print(f'run {i + 1}: largest cmd_vel gap {r["max_gap_before"]:.2f} periods before, '
              f'{r["max_gap_after"]:.2f} periods in the {args.after_s:g} s after the path was '
              f'published ({r["commands_after"]} commands; the largest ending '
              f'{r["worst_at_s"]:.2f} s after publishing); new path in use '
              f'{r["applied_after_s"]:.2f} s after publishing; gaps > 2 periods: '
              f'{r["over_2_before"]} in the {args.before_s:g} s before, {r["over_2_after"]} '
              'after', flush=True)
    print(f'largest over {args.repeat} runs: {worst[0]:.2f} periods before, {worst[1]:.2f} '
          'after (target: <= 2 after)')


if __name__ == '__main__':
    main()
