"""Every node's `main()` (`adp_tracker.ros.spin.spin_node`) ends cleanly on a Ctrl-C at any time.

rclpy's SIGINT handler shuts the default context down. When that happened just as the node
began to spin, ``rclpy.spin`` with rclpy's global executor failed (the executor the context's
shutdown had just reset: AttributeError, exit status 1; seen in two fresh-clone CI runs of
test_install_layout's SIGINT test). The context shut down by the node itself right before the
spin is that moment made deterministic. Run in a process of its own: it inits and shuts down
rclpy's default context.
"""

from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys

import pytest

pytest.importorskip('rclpy')

REPO = Path(__file__).resolve().parents[1]
CHILD = r'''
import rclpy
from rclpy.node import Node
from adp_tracker.ros.spin import spin_node


class ShutDownAtTheStart(Node):
    def __init__(self):
        super().__init__('shut_down_at_the_start')
        rclpy.shutdown()       # what rclpy's SIGINT handler does, just before the spin


spin_node(ShutDownAtTheStart, [])
print('ended cleanly')
'''


def test_a_shutdown_just_before_the_spin_ends_the_node_cleanly() -> None:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        p for p in (str(REPO), os.environ.get('PYTHONPATH', '')) if p),
        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
        ROS_DOMAIN_ID=str(1 + (int(os.environ.get('ROS_DOMAIN_ID', '47')) + 7) % 100))
    done = subprocess.run([sys.executable, '-c', CHILD], env=env, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stdout + done.stderr
    assert 'ended cleanly' in done.stdout
