"""The status ``slip_beyond_steering``: the slip estimate needs more than the steering has.

Issue 24: where the slip is beyond what the steering can follow, the controller says so (a
status) instead of tracking silently into a loss. The condition is the crab feed-forward's own
(``turn_margin.slip_beyond_steering``); the closed-loop tests run the default vineyard with a
lateral slip the 0.6 rad steering cannot hold in the 2.5 m U-turns at 0.5 m/s (0.5 m/s: the
run is lost) and with the default 0.2 m/s (it tracks: the status never shows).
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from adp_tracker.controllers.turn_margin import SLIP_LIMITS, slip_beyond_steering
from adp_tracker.core.status_hold import RANK
from adp_tracker.core.statuses import (
    STATUS_APPROACHING,
    STATUS_CLIPPED,
    STATUS_SLIP_BEYOND_STEERING,
    STATUSES,
)
from adp_tracker.runs.batch import control_loop, reference_path
from adp_tracker.runs.scenario import load_scenario
from sim_node.model import Simulator

CONFIG = Path(__file__).resolve().parents[1] / 'config'
L_M, TAN_MAX, RATE_MAX, CRAB_MAX = 0.8, math.tan(0.6), 1.0, 1.3
KAPPA_UTURN = 1.0 / 2.5     # the vineyard's 5 m turn diameter [1/m]


def beyond(speed: float, kappa: float, d_left: float, c: float = 0.0, rate: float = 0.0) -> str:
    return slip_beyond_steering(speed, kappa, d_left, c, rate, TAN_MAX, RATE_MAX, L_M, CRAB_MAX)


def test_a_slip_the_turn_can_take_is_not_beyond_the_steering():
    assert beyond(0.5, KAPPA_UTURN, 0.2) == ''       # the default vineyard's U-turn
    assert beyond(0.5, -KAPPA_UTURN, -0.4) == ''     # 0.4 m/s: tan δ 0.53 < 0.68
    assert beyond(0.5, 0.0, 0.45) == ''              # a straight row takes any crab below 75°
    assert beyond(0.0, KAPPA_UTURN, 0.6) == ''       # a standing schedule asks nothing


def test_each_reason_the_slip_is_beyond_the_steering():
    # 0.45 m/s in the U-turn: the crab's forward speed 0.22 m/s needs tan δ 0.73 > tan 0.6
    assert beyond(0.5, KAPPA_UTURN, 0.45) == 'steering'
    assert beyond(0.5, -KAPPA_UTURN, -0.45) == 'steering'
    # a yaw slip the steering must cancel on a straight row: L·|c| > tan δmax
    assert beyond(0.5, 0.0, 0.0, c=1.0) == 'steering'
    assert beyond(0.5, 0.0, 0.5) == 'lateral'        # no crab keeps the path speed
    assert beyond(0.5, 0.0, 0.49) == 'crab'          # 78° > the 75° the feed-forward asks
    assert beyond(0.5, 0.0, 0.0, rate=-1.0) == 'steer_rate'
    assert set(SLIP_LIMITS) == {'lateral', 'crab', 'steering', 'steer_rate'}


def test_a_path_beyond_the_steering_without_slip_is_not_the_slip():
    # a corner sharper than the steering (tan δ = L·κ = 1.6): the path's, not the slip's
    assert beyond(0.5, 2.0, 0.0) == ''
    assert beyond(0.5, 2.0, 0.1) == ''


def test_the_status_is_ranked_over_the_limits_and_the_approach_it_causes():
    assert STATUS_SLIP_BEYOND_STEERING in STATUSES
    assert RANK[STATUS_SLIP_BEYOND_STEERING] > max(RANK[STATUS_CLIPPED],
                                                   RANK[STATUS_APPROACHING])


def _statuses(slip_m_s: float, until_s: float) -> tuple[list[tuple[float, str]], set[str]]:
    """(time, reported status) of a batch-style closed loop, and the slip_limit keys seen."""
    scenario = load_scenario([CONFIG / 'vineyard.yaml'],
                             {'sim.slip_amplitude': slip_m_s, 'duration_s': until_s})
    sim, loop = Simulator(scenario.sim_config()), control_loop(scenario)
    assert not loop.set_path(reference_path(scenario))
    seen, why = [], set()
    while sim.t_s < until_s:
        step = loop.step_measured(sim.t_s, sim.measure())
        assert step is not None
        seen.append((sim.t_s, step.status))
        why.add(loop.controller.slip_limit)
        sim.advance(step.speed_m_s, step.steer_rate_rad_s, scenario.period_s)
    return seen, why - {''}


def test_robust_adp_says_so_in_the_u_turn_when_the_slip_is_beyond_its_steering():
    seen, why = _statuses(0.5, 24.0)      # slip from 20 s; lost at ~24.7 s
    first = next((t for t, status in seen if status == STATUS_SLIP_BEYOND_STEERING), None)
    assert first is not None and 20.0 <= first < 24.0, first
    assert why and why <= set(SLIP_LIMITS)


def test_robust_adp_never_says_so_on_the_default_vineyard():
    seen, why = _statuses(0.2, 40.0)      # the slip onset inside the first U-turn included
    assert not why
    assert STATUS_SLIP_BEYOND_STEERING not in {status for _, status in seen}


@pytest.mark.parametrize('status', [STATUS_SLIP_BEYOND_STEERING])
def test_diagnostics_warn_with_why(status):
    pytest.importorskip('rclpy')
    from adp_tracker.controllers import make_controller
    from adp_tracker.controllers.config import ControllerConfig
    from adp_tracker.core.loop import LoopHealth
    from adp_tracker.nodes.controller_diagnostics import ControllerHealth
    from adp_tracker.ros.diagnostics import WARN

    controller = make_controller(ControllerConfig())
    controller.slip_limit = 'steering'
    report = ControllerHealth(LoopHealth()).status('controller', status, controller, {})
    assert report.level == WARN
    assert report.message == f'{status}: {SLIP_LIMITS["steering"]}'


def test_the_node_logs_the_status_at_its_severity_without_rclpy_refusing():
    """info, then warning, then info: rclpy refuses a severity change at one call site."""
    rclpy = pytest.importorskip('rclpy')
    from adp_tracker.controllers import make_controller
    from adp_tracker.controllers.config import ControllerConfig
    from adp_tracker.nodes.controller_diagnostics import log_status

    class Recorder:
        def __init__(self) -> None:
            self.calls: list[tuple[str, str]] = []

        def __getattr__(self, level: str):
            return lambda text: self.calls.append((level, text))

    controller = make_controller(ControllerConfig())
    controller.slip_limit = 'crab'
    seen = Recorder()
    sequence = ['tracking', 'saturated', 'approaching', STATUS_SLIP_BEYOND_STEERING, 'tracking']
    for last, status in zip(['', *sequence[:-1]], sequence, strict=True):
        log_status(seen, status, last, controller)
    assert [level for level, _ in seen.calls] == ['info', 'debug', 'info', 'warning', 'info']
    assert seen.calls[3][1] == f'status: {STATUS_SLIP_BEYOND_STEERING}: {SLIP_LIMITS["crab"]}'
    logger = rclpy.logging.get_logger('test_slip_beyond_steering')
    for last, status in zip(['', *sequence[:-1]], sequence, strict=True):
        log_status(logger, status, last, controller)     # raised ValueError before
