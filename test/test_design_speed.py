"""robust_adp's Riccati warm start at the path's typical speed (design_speed_from_path)."""

from __future__ import annotations

import math
from pathlib import Path

from conftest import run_scenario_loop
import numpy as np
import pytest

from adp_tracker.controllers import ControllerConfig, make_controller, warm_start
from adp_tracker.controllers.config import CriticSettings, RobustSettings
from adp_tracker.controllers.preview import linearized_error_model
from adp_tracker.controllers.robust_adp import ROBUST_Q_DIAG, ROBUST_R_DIAG, RobustAdpController
from adp_tracker.controllers.warm_start import (
    OperatingPoint,
    path_design_speed_m_s,
    riccati_weights,
    speed_room_short,
)
from adp_tracker.path import VineyardConfig, path_from_arrays, vineyard_path
from adp_tracker.runs.batch import evaluate
from adp_tracker.runs.scenario import Scenario, load_scenario

ROOT = Path(__file__).resolve().parents[1]

WHEELBASE_M = 0.8
GAMMA = 0.5
LEVER = RobustSettings().design_crab_lever   # the crabbed design's share of sin ψ₀


def _riccati(speed_m_s: float) -> np.ndarray:
    return riccati_weights(speed_m_s, WHEELBASE_M, ROBUST_Q_DIAG, ROBUST_R_DIAG, GAMMA)


def _line(speed_m_s: float):
    x = np.zeros(81)
    return path_from_arrays({'x_m': x, 'y_m': np.linspace(0.0, 20.0, 81)},
                            speed_m_s=speed_m_s, stamped=False)


@pytest.mark.parametrize('speed_m_s', [0.3, 0.8, 1.0])
def test_a_constant_speed_path_is_designed_at_its_speed(speed_m_s: float) -> None:
    assert path_design_speed_m_s(_line(speed_m_s)) == pytest.approx(speed_m_s, abs=1e-9)


def test_the_rows_speed_wins_where_the_rows_take_most_of_the_time() -> None:
    path = vineyard_path(VineyardConfig(n_rows=4, row_length_m=40.0, speed_m_s=0.7,
                                        turn_speed_m_s=0.3))
    assert path_design_speed_m_s(path) == pytest.approx(0.7, abs=1e-9)


def test_slow_turns_that_take_most_of_the_time_do_not_set_the_design() -> None:
    # rows at 0.5 m/s, turns at 0.1 m/s: the turns take 2 x 78 s against 3 x 20 s of rows.
    # Before, the median (0.1 m/s) was the design, and the critic was unstable on the rows
    path = vineyard_path(VineyardConfig(n_rows=3, speed_m_s=0.5, turn_speed_m_s=0.1))
    assert path_design_speed_m_s(path) == pytest.approx(0.5, abs=1e-9)


@pytest.mark.parametrize('controller', ['robust_adp', 'frozen_adp'])
def test_fast_rows_with_slow_turns_are_tracked(controller: str) -> None:
    # before (the median speed, 0.1 m/s, designed): robust_adp 18.6 cm RMSE during slip and
    # 81 cm max on the rows, frozen_adp 6.6 / 24.5 cm; then 5.6 / 9.3 cm both; 2026-12-25
    # with the crabbed design 2.8 / 5.9 cm (uncrabbed 4.1 / 7.7)
    scenario = load_scenario([ROOT / 'config' / 'vineyard.yaml']).with_overrides({
        'duration_s': 125.0, 'path.n_rows': 2, 'path.speed_m_s': 0.5,
        'path.turn_speed_m_s': 0.1, 'sim.slip_start_s': 10.0, 'sim.slip_stop_s': 125.0,
        'sim.slip_amplitude': 0.05, 'controller.controller': controller})
    result = evaluate(scenario)
    row = result.row()
    assert not result.lost and row['completed']
    assert row['cross_track_max_m'] < 0.15 and row['cross_track_rmse_m'] < 0.08


class _Waiting:
    """A schedule that waits at its start from 0 to 5 s (the profile's side only)."""

    t_start_s, t_end_s = 0.0, 5.0

    @staticmethod
    def schedule_many(t_s: np.ndarray) -> np.ndarray:
        return np.zeros_like(t_s)


def test_a_path_that_never_moves_has_no_design_speed() -> None:
    assert path_design_speed_m_s(_Waiting()) is None  # type: ignore[arg-type]


@pytest.mark.parametrize('name', ['robust_adp', 'frozen_adp'])
def test_the_warm_start_follows_the_path_speed(name: str) -> None:
    """Before a path: robust.design_speed_m_s; on a 1.0 m/s path: the Riccati of 1.0 m/s."""
    ctrl = make_controller(ControllerConfig(controller=name))
    np.testing.assert_allclose(ctrl.critic.warm_start, _riccati(0.5), rtol=1e-12)
    ctrl.set_path(_line(1.0))
    assert ctrl.design.speed_m_s == pytest.approx(1.0)
    np.testing.assert_allclose(ctrl.critic.warm_start, _riccati(1.0), rtol=1e-12)
    np.testing.assert_allclose(ctrl.weights, _riccati(1.0), rtol=1e-12)
    np.testing.assert_allclose(ctrl.guard.checkpoint, _riccati(1.0), rtol=1e-12)
    ctrl.reset()                      # a reset goes back to the path's warm start
    np.testing.assert_allclose(ctrl.weights, _riccati(1.0), rtol=1e-12)


def test_off_the_design_speed_stays_fixed() -> None:
    ctrl = make_controller(ControllerConfig(
        robust=RobustSettings(design_speed_m_s=0.6, design_speed_from_path=False)))
    ctrl.set_path(_line(1.0))
    np.testing.assert_allclose(ctrl.critic.warm_start, _riccati(0.6), rtol=1e-12)


@pytest.mark.parametrize('critic', [
    CriticSettings(warm_start='wrong_model'),
    CriticSettings(w0=tuple(float(w) for w in 2.0 * _riccati(0.5))),
    CriticSettings(warm_start='identity'),
])
def test_a_start_that_names_its_own_design_is_kept(critic: CriticSettings) -> None:
    ctrl = make_controller(ControllerConfig(critic=critic))
    before = ctrl.critic.warm_start
    ctrl.set_path(_line(1.0))
    np.testing.assert_array_equal(ctrl.critic.warm_start, before)


def test_a_scaled_start_is_scaled_at_the_path_speed() -> None:
    ctrl = make_controller(ControllerConfig(
        critic=CriticSettings(warm_start='scaled', warm_start_scale=0.5)))
    ctrl.set_path(_line(0.3))
    np.testing.assert_allclose(ctrl.critic.warm_start, 0.5 * _riccati(0.3), rtol=1e-12)


def test_what_was_learned_stays_on_the_new_warm_start() -> None:
    """A new path at another speed moves the warm start; Ŵ − Ŵ₀ is kept, so is the guard's."""
    ctrl = make_controller(ControllerConfig())
    ctrl.set_path(_line(0.5))
    learned = 0.01 * np.arange(1.0, 11.0)
    ctrl.critic.set_weights(ctrl.critic.warm_start + learned)
    ctrl.guard.checkpoint = ctrl.critic.warm_start + 0.5 * learned
    ctrl.set_path(_line(0.8))
    np.testing.assert_allclose(ctrl.weights - _riccati(0.8), learned, atol=1e-12)
    np.testing.assert_allclose(ctrl.guard.checkpoint - _riccati(0.8), 0.5 * learned,
                               atol=1e-12)
    ctrl.set_path(_line(0.8))         # the same speed again: nothing moves
    np.testing.assert_allclose(ctrl.weights - _riccati(0.8), learned, atol=1e-12)


# --------------------------------------------------------------- robust.design_for_crab
def _error_rates(e: np.ndarray, u: np.ndarray, speed_m_s: float, crab_rad: float) -> np.ndarray:
    """ė of robust_adp's path-frame model on a straight path (docs/controller.md, 3.)."""
    vx0, d = speed_m_s * math.cos(crab_rad), -speed_m_s * math.sin(crab_rad)
    vx, psi, delta = vx0 + u[0], crab_rad + e[2], e[3]
    return np.array([vx * math.cos(psi) - d * math.sin(psi) - speed_m_s,
                     vx * math.sin(psi) + d * math.cos(psi),
                     vx * math.tan(delta) / WHEELBASE_M, u[1]])


@pytest.mark.parametrize('crab_rad', [0.0, 0.4, -0.7])
def test_the_crabbed_model_is_the_jacobian_of_the_path_frame_model(crab_rad: float) -> None:
    a_mat, b_mat = linearized_error_model(0.5, WHEELBASE_M, crab_rad)
    zero_e, zero_u, h = np.zeros(4), np.zeros(2), 1e-6
    np.testing.assert_allclose(_error_rates(zero_e, zero_u, 0.5, crab_rad), 0.0, atol=1e-12)
    for j in range(4):
        de = np.zeros(4)
        de[j] = h
        col = (_error_rates(de, zero_u, 0.5, crab_rad)
               - _error_rates(-de, zero_u, 0.5, crab_rad)) / (2 * h)
        np.testing.assert_allclose(a_mat[:, j], col, atol=1e-7)
    for j in range(2):
        du = np.zeros(2)
        du[j] = h
        col = (_error_rates(zero_e, du, 0.5, crab_rad)
               - _error_rates(zero_e, -du, 0.5, crab_rad)) / (2 * h)
        np.testing.assert_allclose(b_mat[:, j], col, atol=1e-7)


def _point(**robust: object) -> OperatingPoint:
    config = ControllerConfig(robust=RobustSettings(design_for_crab=True, **robust))
    return OperatingPoint(config, ROBUST_Q_DIAG, ROBUST_R_DIAG)


def _count_solutions(monkeypatch: pytest.MonkeyPatch) -> list[tuple[object, ...]]:
    """The calls of the warm start's design from now on (appended as they happen)."""
    calls: list[tuple[object, ...]] = []
    real = warm_start.warm_start_weights

    def counted(*args: object, **kwargs: object) -> np.ndarray:
        calls.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(warm_start, 'warm_start_weights', counted)
    return calls


def test_the_design_follows_the_crab_at_its_rate_on_a_grid() -> None:
    point = _point(design_crab_rate_rad_s=0.5)
    crabs, solved = [], []
    for _ in range(100):                     # 2 s toward a 0.6 rad crab at 0.5 rad/s
        w0 = point.follow_crab(0.6, 0.4, False, 0.02)
        if w0 is not None:
            np.testing.assert_allclose(
                w0, riccati_weights(0.5, WHEELBASE_M, ROBUST_Q_DIAG, ROBUST_R_DIAG, GAMMA,
                                    point.crab_rad, LEVER), rtol=1e-12)
            solved.append(point.crab_rad)
        crabs.append(point.crab_rad)
    np.testing.assert_allclose(np.diff([0.0, *solved]), 0.02, atol=1e-12)  # node by node
    assert crabs[29] == pytest.approx(0.3)   # 0.5 rad/s: 0.3 rad after 0.6 s (30 periods)
    assert crabs[-1] == pytest.approx(0.6)
    assert point.follow_crab(0.61, 0.4, False, 0.02) is None   # within a node: kept


def test_a_crab_visited_again_reuses_its_design(monkeypatch: pytest.MonkeyPatch) -> None:
    """Each grid node is solved once: a crab swinging back and forth costs no Riccati."""
    point = _point(design_crab_rate_rad_s=100.0)
    calls = _count_solutions(monkeypatch)
    first = [point.follow_crab(crab, 0.4, False, 0.02) for crab in (0.3, 0.4, 0.3, 0.4, 0.3)]
    assert len(calls) == 2
    np.testing.assert_array_equal(first[0], first[2])
    first[0][0] = 1e6                        # the caller's copy, not the cache's
    assert point.follow_crab(0.4, 0.4, False, 0.02) is not None
    assert point.follow_crab(0.3, 0.4, False, 0.02)[0] != 1e6


def test_the_way_back_to_no_crab_costs_no_solution(monkeypatch: pytest.MonkeyPatch) -> None:
    """The first warm start is kept: the slip's end brings the design back for free.

    Before, the first return to no crab solved scipy's Riccati inside a step (1.3 ms on a
    slow phase of this machine, the largest step of a vineyard.yaml run).
    """
    point = _point(design_crab_rate_rad_s=100.0)
    w0 = riccati_weights(0.5, WHEELBASE_M, ROBUST_Q_DIAG, ROBUST_R_DIAG, GAMMA)
    point.keep(w0)
    calls = _count_solutions(monkeypatch)
    assert point.follow_crab(0.3, 0.4, False, 0.02) is not None
    back = point.follow_crab(0.0, 0.4, False, 0.02)
    assert len(calls) == 1 and point.crab_rad == 0.0
    np.testing.assert_array_equal(back, w0)


def test_the_paths_arrival_solves_every_crab_node(monkeypatch: pytest.MonkeyPatch) -> None:
    """After a path arrives, no crab the feed-forward can ask for costs a solution in a step.

    Before, each grid node's first visit solved its Riccati equation inside the step that
    reached it (22 of the right square's 4251 steps, ~100–150 µs each: its step p99).
    """
    point = _point(design_crab_rate_rad_s=100.0)
    point.for_path(_line(0.5))
    calls = _count_solutions(monkeypatch)
    moves = []
    for crab in np.linspace(-warm_start.CRAB_MAX_RAD, warm_start.CRAB_MAX_RAD, 301):
        w0 = point.follow_crab(float(crab), 0.4, False, 0.02)
        if w0 is not None:
            moves.append((point.crab_rad, w0))
    assert calls == [] and point.crab_rad == pytest.approx(warm_start.CRAB_MAX_RAD)
    assert len(moves) == 2 * round(warm_start.CRAB_MAX_RAD / 0.02) + 1   # 0 → −max, then up
    for crab_rad, w0 in moves:               # the same designs as the step solved before
        np.testing.assert_array_equal(w0, warm_start.warm_start_weights(
            point.config, ROBUST_Q_DIAG, ROBUST_R_DIAG, 0.5, crab_rad, fast=crab_rad != 0.0))
    calls.clear()
    point.for_path(_line(0.5))               # the same path again (a planner's re-plan)
    assert calls == []
    point.for_path(_line(0.8))               # another design speed: its nodes, once
    assert len(calls) == 2 * round(warm_start.CRAB_MAX_RAD / 0.02) + 1


def test_a_full_cache_keeps_the_current_speeds_designs(monkeypatch: pytest.MonkeyPatch
                                                       ) -> None:
    """Paths at many speeds fill the cache: the other speeds' designs go, not the current's.

    Before, a full cache was cleared at once, inside a step too, and the next return to no
    crab solved scipy's Riccati there.
    """
    point = _point(design_crab_rate_rad_s=100.0)
    for speed in (0.3, 0.4, 0.6, 0.7, 0.8, 0.9, 0.5):   # 7 × 131 designs of the 1024 kept
        point.for_path(_line(speed))
    _follow(point, 5.0, 0.1, -0.1 / (WHEELBASE_M * 0.5))   # a slip angle: the lever's nodes
    assert point.lever == 0.0
    sweep = np.linspace(warm_start.CRAB_MAX_RAD, -warm_start.CRAB_MAX_RAD, 300)
    for crab in sweep:                       # 130 nodes solved in the steps: > 1024 in all
        point.follow_crab(float(crab), 0.5, False, 0.02, 0.1, -0.1 / (WHEELBASE_M * 0.5))
    calls = _count_solutions(monkeypatch)
    for crab in (0.0, 0.4, 0.0):             # back to no crab, and a crab of this lever
        point.follow_crab(crab, 0.5, False, 0.02, 0.1, -0.1 / (WHEELBASE_M * 0.5))
    assert point.crab_rad == 0.0 and calls == []


def test_the_design_model_follows_the_crab_under_any_warm_start() -> None:
    """A warm start from another robot stays; the model the law learns with is crabbed."""
    config = ControllerConfig(robust=RobustSettings(design_for_crab=True,
                                                    design_crab_rate_rad_s=100.0),
                              critic=CriticSettings(warm_start='wrong_model'))
    point = OperatingPoint(config, ROBUST_Q_DIAG, ROBUST_R_DIAG)
    assert not point.for_crab and point.follows_crab
    assert point.follow_crab(0.4, 0.4, False, 0.02) is None
    assert point.crab_rad == pytest.approx(0.4)
    np.testing.assert_array_equal(point.model()[1],
                                  linearized_error_model(0.5, WHEELBASE_M, 0.4, LEVER)[1])


@pytest.mark.parametrize(('vx_m_s', 'floored'), [(0.97, False), (0.4, True)])
def test_a_pinned_speed_takes_the_crab_out_of_the_design(vx_m_s: float, floored: bool) -> None:
    point = _point(design_crab_rate_rad_s=100.0)
    point.follow_crab(0.5, 0.4, False, 0.02)
    assert point.crab_rad == pytest.approx(0.5)
    point.follow_crab(0.5, vx_m_s, floored, 0.02)   # top speed 1 m/s; or a turn's floor
    assert point.crab_rad == 0.0


def _closed_loop(scenario: Scenario) -> RobustAdpController:
    """The scenario's loop run to its end (as the batch runner); its controller."""
    ctrl = run_scenario_loop(scenario)
    assert isinstance(ctrl, RobustAdpController)
    return ctrl


def test_the_crab_design_is_on_by_default_and_off_when_asked() -> None:
    """Under a lateral slip the crabbed design moves the warm start; asked not to, it stays."""
    for overrides, crabbed in (({}, True), ({'controller.robust.design_for_crab': False}, False)):
        scenario = load_scenario([ROOT / 'config' / 'vineyard.yaml'],
                                 {'duration_s': 26.0, **overrides})
        ctrl = _closed_loop(scenario)
        if crabbed:
            assert abs(ctrl.design.crab_rad) > 0.2     # 0.2 m/s slip at 0.5 m/s: ~0.41 rad
        else:
            assert ctrl.design.crab_rad == 0.0
        np.testing.assert_allclose(ctrl.critic.warm_start, riccati_weights(
            0.5, WHEELBASE_M, ROBUST_Q_DIAG, ROBUST_R_DIAG, GAMMA, ctrl.design.crab_rad, LEVER),
            rtol=1e-12)


def test_a_wrong_model_start_keeps_its_weights_and_learns_on_the_crabbed_model() -> None:
    """Under slip the law's model follows the crab; the warm start stays the other robot's.

    Before, the design model stayed uncrabbed for any warm start but Riccati's, and the
    wrong-model start ended 41 % behind the frozen Riccati critic (bench/learning_guard.py).
    """
    scenario = load_scenario([ROOT / 'config' / 'vineyard.yaml'], {
        'duration_s': 26.0, 'controller.robust.design_for_crab': True,
        'controller.critic.warm_start': 'wrong_model'})
    ctrl = _closed_loop(scenario)
    assert abs(ctrl.design.crab_rad) > 0.2
    critic = scenario.controller_config().critic
    np.testing.assert_array_equal(ctrl.critic.warm_start, riccati_weights(
        critic.warm_start_design_speed_m_s, critic.warm_start_wheelbase_m, ROBUST_Q_DIAG,
        ROBUST_R_DIAG, GAMMA))
    np.testing.assert_array_equal(ctrl.design.model()[1], linearized_error_model(
        0.5, WHEELBASE_M, ctrl.design.crab_rad, LEVER)[1])


def test_the_lever_scales_the_speeds_reach_across_the_path() -> None:
    """1: the Jacobian above (a slip velocity); 0: a slip angle, no reach; between: a share."""
    for lever in (0.0, 0.5, 1.0):
        a_mat, b_mat = linearized_error_model(0.5, WHEELBASE_M, 0.4, lever)
        exact_a, exact_b = linearized_error_model(0.5, WHEELBASE_M, 0.4)
        assert b_mat[1, 0] == pytest.approx(lever * math.sin(0.4))
        np.testing.assert_array_equal(a_mat, exact_a)
        np.testing.assert_array_equal(np.delete(b_mat, 1, axis=0), np.delete(exact_b, 1, axis=0))
    with pytest.raises(ValueError, match='design_crab_lever'):
        RobustSettings(design_crab_lever=1.5)


@pytest.mark.parametrize(('along_speed', 'floor', 'short'), [
    (0.1, -math.inf, False),   # ahead: 0.1 m/s slower fits below a 0.3 m/s feed-forward
    (0.4, -math.inf, True),    # ... 0.4 does not (the floor is at least 0)
    (0.1, 0.25, True),         # a turn's floor at 0.25 leaves 0.05
    (-0.6, -math.inf, False),  # behind: 0.6 m/s faster fits under the 1 m/s top
    (-0.8, -math.inf, True)])
def test_the_speed_room_is_what_the_feed_forward_leaves(along_speed: float, floor: float,
                                                       short: bool) -> None:
    assert speed_room_short(along_speed, 0.3, floor, 1.0) is short


def test_the_crab_design_keeps_the_robot_at_045_m_s_slip() -> None:
    """Before the speed-room guard the crabbed design lost the robot there.

    After the first U-turn the turn's speed floor had put the robot 1.5-1.7 m ahead of the
    schedule; the design followed the crab on the next row, where the speed had no room to
    act across the path as the design assumes, and the robot left the path at ~35 s.
    """
    scenario = load_scenario([ROOT / 'config' / 'vineyard.yaml'], {
        'sim.slip_amplitude': 0.45, 'controller.robust.design_for_crab': True})
    result = evaluate(scenario, stop_when_lost=True)
    assert not result.lost
    assert result.metrics['windows']['during_slip']['errors']['cross_track']['rmse'] < 0.1


def _follow(point: OperatingPoint, seconds: float, slip_left_m_s: float,
            curvature_1_m: float, noise: float = 0.0, vx_m_s: float = 0.5,
            returned: list[tuple[float, np.ndarray]] | None = None) -> list[float]:
    """Follow a 0.3 rad crab under the given lateral and yaw slip (+ white noise); the levers.

    The warm starts the steps return are appended to ``returned`` (lever, w0).
    """
    rng = np.random.default_rng(0)
    levers = []
    returned = [] if returned is None else returned
    for _ in range(int(round(seconds / 0.02))):
        d, c = noise * rng.standard_normal(2)      # [m/s], [1/m]
        w0 = point.follow_crab(0.3, vx_m_s, False, 0.02, slip_left_m_s + d, curvature_1_m + c)
        if w0 is not None:
            returned.append((point.lever, w0))
        levers.append(point.lever)
    return levers


def test_a_slip_angle_takes_the_speeds_lever_out_of_the_design() -> None:
    """A rear-axle slip angle turns the robot: the lever goes to the slip velocity's share.

    Before, the lever was design_crab_lever whatever the slip (sideslip case 1.03 cm against
    0.91 with the lever 0, where the slip grows with the speed).
    """
    point = _point(design_crab_rate_rad_s=100.0)
    _follow(point, 0.1, 0.0, 0.0)            # at 0.3 rad with no slip: the default lever
    crabbed_default = point.model()
    d = 0.1                                  # 0.5 m/s · tan β, β ≈ 0.2 rad
    returned: list[tuple[float, np.ndarray]] = []
    levers = _follow(point, 5.0, d, -d / (WHEELBASE_M * 0.5), returned=returned)
    assert levers[0] == LEVER and levers[-1] == 0.0
    assert point.angle_share == pytest.approx(1.0)
    lever, w0 = returned[-1]                 # the step's warm start at the lever's move
    assert lever == 0.0
    np.testing.assert_allclose(w0, riccati_weights(
        0.5, WHEELBASE_M, ROBUST_Q_DIAG, ROBUST_R_DIAG, GAMMA, point.crab_rad, 0.0),
        rtol=1e-12)
    for got, want in zip(point.model(), linearized_error_model(0.5, WHEELBASE_M,
                                                               point.crab_rad, 0.0),
                         strict=True):
        np.testing.assert_array_equal(got, want)
    assert not np.array_equal(point.model()[1], crabbed_default[1])
    half = _point(design_crab_rate_rad_s=100.0)   # half of the slip is an angle
    assert _follow(half, 8.0, 2 * d, -d / (WHEELBASE_M * 0.5))[-1] == pytest.approx(LEVER / 2)
    point.restart()
    assert point.lever == LEVER and point.angle_share == 0.0
    assert _follow(point, 0.02, 0.0, 0.0) == [LEVER]   # what was followed is forgotten


def test_no_crab_is_one_design_and_one_model_at_every_lever(monkeypatch: pytest.MonkeyPatch
                                                            ) -> None:
    """The lever acts on sin ψ₀: with no crab a lever's move costs no solution, no new model."""
    point = _point(design_crab_rate_rad_s=100.0)
    point.keep(riccati_weights(0.5, WHEELBASE_M, ROBUST_Q_DIAG, ROBUST_R_DIAG, GAMMA))
    model = point.model()
    calls = _count_solutions(monkeypatch)
    for _ in range(250):                     # 5 s of a slip angle, the crab asked for: none
        assert point.follow_crab(0.0, 0.5, False, 0.02, 0.1, -0.1 / (WHEELBASE_M * 0.5)) is None
    assert point.lever == 0.0 and calls == []
    assert point.model() is model


@pytest.mark.parametrize('noise', [0.0, 0.005])
def test_a_slip_velocity_keeps_the_lever(noise: float) -> None:
    """No yaw slip (noise of the estimates only): the lever stays; asked not to follow, too."""
    assert set(_follow(_point(design_crab_rate_rad_s=100.0), 100.0, -0.2, 0.0, noise)) == {LEVER}
    fixed = _point(design_crab_rate_rad_s=100.0, design_lever_from_slip=False)
    assert set(_follow(fixed, 5.0, 0.1, -0.1 / (WHEELBASE_M * 0.5))) == {LEVER}


def test_the_lever_follows_the_slip_model_in_closed_loop() -> None:
    """vineyard.yaml with its lateral slip keeps the lever; a rear-axle slip angle drops it."""
    for overrides, lever in (({}, LEVER), ({'sim.slip_model': 'sideslip',
                                            'sim.slip_amplitude': 0.2, 'sim.slip_ratio': 0.1},
                                           0.0)):
        scenario = load_scenario([ROOT / 'config' / 'vineyard.yaml'],
                                 {'duration_s': 30.0, **overrides})
        assert _closed_loop(scenario).design.lever == lever


def test_a_yaw_slip_swinging_against_the_lateral_slip_tells_no_slip_angle() -> None:
    """A yaw slip swinging ±0.5 1/m against a steady lateral slip (a speed lag's transient).

    Its first half-swing looks like a slip angle (the moments are as young as it is) and
    moves the lever; once the moments span the swings they average out: the lever is back.
    """
    point = _point(design_crab_rate_rad_s=100.0)
    levers = []
    for k in range(1500):                    # 30 s, the yaw slip's sign flips every 1.5 s
        c = 0.5 if (k * 0.02) % 3.0 < 1.5 else -0.5
        point.follow_crab(0.3, 0.5, False, 0.02, -0.2, c)
        levers.append(point.lever)
    assert set(levers[-750:]) == {LEVER} and point.angle_share < 0.2
