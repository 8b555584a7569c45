"""What a SIGKILL of the recorder loses: data published but not in the bag afterwards.

A recorder subprocess (default parameters, or --flush-period-s) records `odom` and `cmd_vel`
fed at 50 Hz (wall clock) by an in-process publisher; after --seconds it is killed with
SIGKILL, and the bag (no footer, no metadata.yaml) is read back with `read_run`. Prints the
ticks published, the ticks readable and the loss in seconds, for --repeat kills.

    .venv/bin/python bench/bench_recorder_kill.py [--repeat 3] [--flush-period-s 1.0]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', '75')


def one_kill(seconds: float, flush_period_s: float) -> tuple[int, int]:
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from adp_tracker.bag import read_run
    from adp_tracker.ros.msgconv import s_to_sec_nanosec
    from adp_tracker.ros.qos import RELIABLE_QOS

    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / 'killed'
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        proc = subprocess.Popen(
            [sys.executable, '-m', 'adp_tracker.nodes.recorder', '--ros-args',
             '-p', f'bag_path:={bag}', '-p', f'flush_period_s:={flush_period_s}',
             '-p', "topics:=['odom', 'cmd_vel']", '-p', 'command_type:=twist'],
            env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        context = Context()
        rclpy.init(context=context)
        executor = SingleThreadedExecutor(context=context)
        node = rclpy.create_node('feeder', context=context)
        executor.add_node(node)
        odom_pub = node.create_publisher(Odometry, 'odom', RELIABLE_QOS)
        cmd_pub = node.create_publisher(Twist, 'cmd_vel', RELIABLE_QOS)
        try:
            deadline = time.monotonic() + 30.0
            while odom_pub.get_subscription_count() == 0 or cmd_pub.get_subscription_count() == 0:
                if time.monotonic() > deadline:
                    raise RuntimeError('the recorder did not subscribe')
                executor.spin_once(timeout_sec=0.05)
            ticks = 0
            t0 = time.monotonic()
            while time.monotonic() - t0 < seconds:
                odom = Odometry()
                odom.header.stamp.sec, odom.header.stamp.nanosec = s_to_sec_nanosec(
                    1.0 + 0.02 * ticks)
                odom_pub.publish(odom)
                cmd = Twist()
                cmd.linear.x = float(ticks)
                cmd_pub.publish(cmd)
                ticks += 1
                next_t = t0 + 0.02 * ticks
                while time.monotonic() < next_t:
                    executor.spin_once(timeout_sec=max(0.0, next_t - time.monotonic()))
            proc.send_signal(signal.SIGKILL)
            proc.wait(timeout=20.0)
        finally:
            if proc.poll() is None:
                proc.kill()
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown(context=context)
        run = read_run(bag)
        return ticks, int(run.t_s.size)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--seconds', type=float, default=4.0)
    parser.add_argument('--flush-period-s', type=float, default=1.0)
    args = parser.parse_args()
    losses = []
    for i in range(args.repeat):
        seconds = args.seconds + 0.7 * i
        published, readable = one_kill(seconds, args.flush_period_s)
        loss_s = 0.02 * (published - readable)
        losses.append(loss_s)
        print(f'kill {i + 1} after {seconds:.1f} s: {published} ticks published, {readable} '
              f'readable from the killed bag, lost {published - readable} ticks = '
              f'{loss_s:.2f} s (flush_period_s {args.flush_period_s})')
    print(f'SIGKILL loss: max {max(losses):.2f} s over {len(losses)} kills '
          f'(bound: flush_period_s plus messages in transit)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
