"""Shared test fixtures and helpers; test modules import helpers from here, not from each other.

Fixtures: a private rclpy Context and executor per test, the vineyard paths. Helpers:
`spin_until`; the closed-loop runs of a controller on an RK4 integrator of Eq. 1 with a lateral
slip (`simulate`, `straight`, `circle`, ...); and, from `ros_loop` (imported on first use, so
that this module needs no rclpy), the in-process controller node's `Probe`, `Feeder`,
`make_loop` and `path_msg`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
import itertools
import math
import os
import time

import numpy as np
import pytest

from adp_tracker.controllers import STATUS_FINISHED, ControllerConfig, make_controller
from adp_tracker.core.vehicle import ActuatorLimits
from adp_tracker.path import VineyardConfig, path_from_arrays, vineyard_path
from adp_tracker.runs.batch import control_loop, reference_path
from sim_node.model import Simulator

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
    return vineyard_path(VineyardConfig())


@pytest.fixture(scope='module')
def rebuilt(vineyard):
    """The same path rebuilt from its poses every 5 cm, as a subscriber rebuilds it."""
    return path_from_arrays(vineyard.to_arrays(0.05))


# ------------------------------------------------ closed loop without ROS (the controllers' tests)

LIMITS = ActuatorLimits(0.6, 1.0, 0.0, 1.0, 50.0)
WHEELBASE = 0.8
CIRCLE_RADIUS_M = 3.0
#: the cross-track bound of the "tracks a line / a circle" tests [m]
TRACK_BOUND_M = 0.02


def rhs(q: np.ndarray, v: float, rate: float, slip_m_s: float) -> np.ndarray:
    """Eq. 1 plus a lateral slip velocity to the RIGHT of the heading: a·[sin θ, −cos θ]."""
    th, d = q[2], q[3]
    return np.array([v * math.cos(th) + slip_m_s * math.sin(th),
                     v * math.sin(th) - slip_m_s * math.cos(th),
                     v * math.tan(d) / WHEELBASE, rate])


def run_scenario_loop(scenario):
    """``scenario``'s control loop run to its end against the simulator (as the batch runner).

    Returns the loop's controller, in its state at the end.
    """
    sim = Simulator(scenario.sim_config())
    loop = control_loop(scenario)
    assert not loop.set_path(reference_path(scenario))
    for _ in range(scenario.n_steps):
        step = loop.step_measured(sim.t_s, sim.measure())
        assert step is not None
        sim.advance(step.speed_m_s, step.steer_rate_rad_s, scenario.period_s)
    return loop.controller


def simulate(ctl, path, q0, t_end_s, slip_m_s=0.0, slip_from_s=0.0, dt_s=0.02, substeps=4):
    """RK4 with a zero-order hold of the command over each control period; returns a log."""
    ctl.set_path(path)
    q = np.array(q0, dtype=float)
    h = dt_s / substeps
    log = {'t': [], 'q': [], 'v': [], 'rate': [], 'errors': [], 'status': []}
    n_steps = int(round(t_end_s / dt_s))
    for k in range(n_steps):
        t = k * dt_s
        out = ctl.step(t, q, dt_s)
        for key, val in (('t', t), ('q', q.copy()), ('v', out.speed_m_s),
                         ('rate', out.steer_rate_rad_s), ('errors', out.errors),
                         ('status', out.status)):
            log[key].append(val)
        slip = slip_m_s if t >= slip_from_s else 0.0
        for _ in range(substeps):
            k1 = rhs(q, out.speed_m_s, out.steer_rate_rad_s, slip)
            k2 = rhs(q + 0.5 * h * k1, out.speed_m_s, out.steer_rate_rad_s, slip)
            k3 = rhs(q + 0.5 * h * k2, out.speed_m_s, out.steer_rate_rad_s, slip)
            k4 = rhs(q + h * k3, out.speed_m_s, out.steer_rate_rad_s, slip)
            q = q + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        if out.status == STATUS_FINISHED:
            break
    return {key: np.array(val) for key, val in log.items()}


def straight(length_m=40.0):
    return vineyard_path(VineyardConfig(n_rows=1, row_length_m=length_m), WHEELBASE)


def circle(radius_m: float = CIRCLE_RADIUS_M, laps: float = 0.9):
    """A left circle from the origin heading +x, unstamped at 0.5 m/s.

    Less than one lap: the projection of a path that runs over itself can jump (a hint near
    the crossing found s = hint − window_back_m; see the report of issue 13).
    """
    th = np.linspace(0.0, 2.0 * math.pi * laps, int(400 * laps) + 1)
    return path_from_arrays({'x_m': radius_m * np.sin(th), 'y_m': radius_m * (1 - np.cos(th)),
                             'yaw_rad': th}, wheelbase_m=WHEELBASE, speed_m_s=0.5)


def controller(name: str, **dotted):
    """Controller ``name`` with the default limits and the dotted settings given."""
    return make_controller(ControllerConfig.from_mapping({'controller': name, **dotted}))


def assert_within_limits(log, limits=LIMITS, dt_s: float = 0.02) -> None:
    """Every command and every steering angle within the limits, at every step."""
    assert np.all(np.isfinite(log['v'])) and np.all(np.isfinite(log['rate']))
    assert np.all((log['v'] >= limits.speed_min_m_s) & (log['v'] <= limits.speed_max_m_s))
    assert np.all(np.abs(log['rate']) <= limits.steer_rate_max_rad_s + 1e-12)
    assert np.all(np.abs(log['q'][:, 3] + dt_s * log['rate']) <= limits.steer_max_rad + 1e-9)
    assert np.all(np.abs(log['q'][:, 3]) <= limits.steer_max_rad + 1e-9)


def line_and_circle_errors(name: str, **dotted) -> tuple[np.ndarray, np.ndarray]:
    """|cross-track| after settling: a 0.3 m offset on a line (t > 20 s), on a circle (t > 8 s)."""
    log = simulate(controller(name, **dotted), straight(), (-0.3, 0.0, math.pi / 2, 0.0), 40.0)
    line = np.abs(log['errors'][log['t'] > 20.0, 4])
    log = simulate(controller(name, **dotted), circle(), (0.0, -0.2, 0.0, 0.0), 32.0)
    assert np.all(log['status'] != 'finished')
    around = np.abs(log['errors'][log['t'] > 8.0, 4])
    return line, around


def saturating_run(name: str, **dotted):
    """1 m right of the path heading 69° across it: steering angle and rate limits bind."""
    log = simulate(controller(name, **dotted), straight(), (1.0, 0.0, math.pi / 2 + 1.2, 0.3),
                   30.0)
    assert np.max(np.abs(log['rate'])) == pytest.approx(LIMITS.steer_rate_max_rad_s)
    assert np.max(np.abs(log['q'][:, 3])) > 0.95 * LIMITS.steer_max_rad
    return log


def slip_offset(name: str, slip_m_s: float = 0.2, **dotted) -> float:
    """Mean cross-track error 40-60 s on a line under a constant lateral slip from 0 s [m]."""
    log = simulate(controller(name, **dotted), straight(), (0.0, 0.0, math.pi / 2, 0.0), 60.0,
                   slip_m_s=slip_m_s)
    return float(np.mean(log['errors'][log['t'] > 40.0, 4]))


# ------------------------------------------------------ the controller node in process (rclpy)

pytest.register_assert_rewrite('ros_loop')
_ROS_LOOP_NAMES = ('Driver', 'Feeder', 'Probe', 'make_loop', 'path_msg')


def __getattr__(name: str) -> object:
    """``from conftest import Probe``: the node helpers of ros_loop, imported on first use."""
    if name in _ROS_LOOP_NAMES:
        import ros_loop
        return getattr(ros_loop, name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')


def record_loop_statuses(monkeypatch: pytest.MonkeyPatch) -> list[tuple[float, str]]:
    """(t [s], reported status) of every measured step of every ControlLoop from now on."""
    from adp_tracker.core.loop import ControlLoop

    statuses: list[tuple[float, str]] = []
    step = ControlLoop.step_measured

    def recorded(self, t_s, q, **kwargs):
        out = step(self, t_s, q, **kwargs)
        if out is not None:
            statuses.append((float(t_s), out.status))
        return out

    monkeypatch.setattr(ControlLoop, 'step_measured', recorded)
    return statuses
