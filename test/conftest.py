"""Shared test fixtures: a private rclpy Context and executor per test, and `spin_until`."""

from __future__ import annotations

from collections.abc import Callable, Iterator
import itertools
import os
import time

import pytest

# DDS stays on this machine whatever the caller's environment.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', '47')
os.environ.setdefault('MPLBACKEND', 'Agg')

_DOMAIN_OFFSETS = itertools.count()


def _domain_id() -> int:
    """A domain per test, spread by pid so concurrent pytest runs do not hear each other."""
    base = int(os.environ['ROS_DOMAIN_ID'])
    return 1 + (base + 7 * os.getpid() + next(_DOMAIN_OFFSETS)) % 100


@pytest.fixture
def ros_context() -> Iterator[object]:
    """An initialized rclpy Context of this test's own (own DDS domain), shut down after."""
    rclpy = pytest.importorskip('rclpy')
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=_domain_id())
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


@pytest.fixture
def executor(ros_context: object) -> Iterator[object]:
    """A SingleThreadedExecutor on the test's context; its nodes are destroyed after."""
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=ros_context)
    try:
        yield ex
    finally:
        for node in list(ex.get_nodes()):
            ex.remove_node(node)
            node.destroy_node()
        ex.shutdown()


def spin_until(executor: object, predicate: Callable[[], bool], timeout_s: float = 5.0) -> bool:
    """Spin ``executor`` until ``predicate()`` holds or ``timeout_s`` of wall time pass."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.01)
    return True


@pytest.fixture(scope='module')
def vineyard():
    """The default vineyard reference, analytic (module-scoped: the path tests share it)."""
    from adp_tracker.path import VineyardConfig, vineyard_path
    return vineyard_path(VineyardConfig())


@pytest.fixture(scope='module')
def rebuilt(vineyard):
    """The same path rebuilt from its poses every 5 cm, as a subscriber rebuilds it."""
    from adp_tracker.path import path_from_arrays
    return path_from_arrays(vineyard.to_arrays(0.05))
