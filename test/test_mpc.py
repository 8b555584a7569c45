"""Closed-loop tests of ``mpc`` (LTV-MPC, OSQP) and its recovery from solver failures."""

from __future__ import annotations

import math

from conftest import (
    LIMITS,
    TRACK_BOUND_M,
    assert_within_limits,
    controller,
    line_and_circle_errors,
    saturating_run,
    simulate,
    slip_offset,
    straight,
)
import numpy as np
import pytest

from adp_tracker.controllers import ControllerConfig

pytest.importorskip('osqp')

from adp_tracker.controllers.mpc import (  # noqa: E402  (after the skip: needs osqp)
    STATUS_SOLVER_FALLBACK,
    MpcController,
)
from adp_tracker.controllers.mpc_qp import LtvQp, QpResult  # noqa: E402

DT = 0.02
Q_ON_LINE = np.array([0.0, 0.0, math.pi / 2, 0.0])


class FlakyQp:
    """A real QP that fails (or raises inside OSQP's place) while ``failing`` is set."""

    def __init__(self, config: ControllerConfig) -> None:
        s = config.mpc
        self.real = LtvQp(round(s.horizon_s / s.step_s), s.q_diag, s.r_diag,
                          s.terminal_weight, int(s.solver_max_iterations),
                          s.solver_time_limit_s)
        self.failing = False

    def solve(self, *args: object) -> QpResult:
        result = self.real.solve(*args)
        if self.failing:
            return QpResult(False, 'forced failure', np.full_like(result.du, math.nan),
                            np.full_like(result.dx, math.nan))
        return result


def test_mpc_tracks_a_line_and_a_circle():
    line, around = line_and_circle_errors('mpc')
    assert line.max() < TRACK_BOUND_M and around.max() < TRACK_BOUND_M


def test_mpc_respects_the_limits_on_every_step():
    assert_within_limits(saturating_run('mpc'))


def test_plans_satisfy_the_limits_as_hard_constraints():
    ctl = controller('mpc')
    ctl.set_path(straight())
    ctl.step(0.0, np.array([1.0, 0.0, math.pi / 2 + 1.2, 0.3]), DT)
    assert ctl.last_solver_status == 'solved'
    speed, rate = ctl.plan_u[:, 0], ctl.plan_u[:, 1]
    tol = 1e-3   # OSQP's tolerance on the bounds
    assert np.all((speed >= -tol) & (speed <= 1.0 + tol))
    assert np.all(np.abs(rate) <= 1.0 + tol) and np.max(np.abs(rate)) > 0.99   # active
    steer = 0.3 + np.cumsum(rate) * ctl.step_s
    assert np.all(np.abs(steer) <= 0.6 + tol) and np.max(np.abs(steer)) > 0.59


def test_plans_know_the_drives_acceleration_limit():
    """From rest the planned speeds stay in what a 1 m/s² drive can reach.

    The QP used to plan 0.5 m/s from its second input on, which the governor then cut.
    """
    ctl = controller('mpc', **{'model.limits.accel_max_m_s2': 1.0})
    ctl.set_path(straight())
    ctl.command_applied(0.0, 0.0)
    ctl.step(0.0, Q_ON_LINE, DT)
    assert ctl.last_solver_status == 'solved'
    reach = 1.0 * (DT + ctl.step_s * np.arange(ctl.n_horizon))
    assert np.all(ctl.plan_u[:, 0] <= reach + 1e-3), (ctl.plan_u[:, 0], reach)
    assert ctl.plan_u[-1, 0] > 0.4   # and it does plan to reach the path's 0.5 m/s


def test_solver_failure_gives_the_previous_plans_command_and_a_status():
    config = ControllerConfig(controller='mpc')
    qp = FlakyQp(config)
    ctl = MpcController(config, qp=qp)
    ctl.set_path(straight())
    q = np.array([-0.2, 0.0, math.pi / 2, 0.0])
    for k in range(10):
        ctl.step(k * DT, q, DT)
    plan, t_plan = ctl.plan_u.copy(), ctl.plan_t_s
    qp.failing = True
    for k in range(10, 10 + 3 * ctl.n_horizon):    # past the end of the plan
        t = k * DT
        out = ctl.step(t, q, DT)                     # never raises
        assert out.status == STATUS_SOLVER_FALLBACK
        i = math.floor((t - t_plan) / ctl.step_s + 1e-9)
        want = plan[i] if i < ctl.n_horizon else (0.0, 0.0)   # then: stop
        v, rate, _ = LIMITS.clip_command(float(want[0]), float(want[1]), q[3], DT)
        assert (out.speed_m_s, out.steer_rate_rad_s) == (v, rate)
        assert ctl.plan_t_s == t_plan and ctl.last_solver_status == 'forced failure'
    assert ctl.n_solver_failures == 3 * ctl.n_horizon
    qp.failing = False
    out = ctl.step(1.0, q, DT)
    assert out.status in ('tracking', 'saturated') and ctl.plan_t_s == 1.0


@pytest.mark.parametrize('dotted,status', [
    ({'mpc.solver_time_limit_s': 1e-9}, 'run time limit reached'),
    ({'mpc.solver_max_iterations': 1.0}, 'maximum iterations reached'),
])
def test_real_timeouts_fall_back_without_an_exception(dotted, status):
    ctl = controller('mpc', **dotted)
    ctl.set_path(straight())
    q = np.array([-0.5, 0.0, math.pi / 2 + 0.3, 0.0])   # far enough to need iterations
    out = ctl.step(0.0, q, DT)
    assert ctl.last_solver_status == status
    assert out.status == STATUS_SOLVER_FALLBACK
    assert (out.speed_m_s, out.steer_rate_rad_s) == (0.0, 0.0)   # no plan yet: stop
    assert np.all(np.isfinite(out.errors))


def test_qp_refuses_non_finite_data_without_raising():
    qp = LtvQp(3, (1.0, 1.0, 1.0, 1.0), (1.0, 1.0), 1.0, 100, 0.0)
    a = np.tile(np.eye(4), (3, 1, 1))
    b = np.zeros((3, 4, 2))
    x_err = np.zeros((3, 4))
    x_err[1, 1] = math.nan
    bounds = (np.full((3, 2), -1.0), np.full((3, 2), 1.0))
    result = qp.solve(a, b, x_err, np.zeros((3, 2)), bounds, (np.full(3, -1.0), np.ones(3)))
    assert not result.ok and result.status == 'non-finite data'
    x_err[1, 1] = 0.5
    result = qp.solve(a, b, x_err, np.zeros((3, 2)), bounds, (np.full(3, -1.0), np.ones(3)))
    assert result.ok and result.du.shape == (3, 2) and result.dx.shape == (3, 4)


def test_the_observer_is_the_disturbance_estimate():
    # with the estimate in the model the slip leaves no offset; without it (no integral
    # action either) the MPC settles off the row like pure pursuit
    assert abs(slip_offset('mpc')) < 0.01
    assert slip_offset('mpc', **{'mpc.slip_compensation': 'none'}) < -0.05
    ctl = controller('mpc')
    simulate(ctl, straight(), (0.0, 0.0, math.pi / 2, 0.0), 30.0, slip_m_s=0.2)
    assert ctl.slip_left_m_s == pytest.approx(-0.2, abs=0.01)


def test_no_path_finish_and_reset():
    ctl = controller('mpc')
    assert ctl.step(0.0, Q_ON_LINE, DT).status == 'no_path'
    path = straight(4.0)
    ctl.set_path(path)
    out = ctl.step(path.t_end_s + 0.1, np.array([0.0, 4.0, math.pi / 2, 0.0]), DT)
    assert out.status == 'finished' and out.speed_m_s == 0.0
    ctl.reset()
    ctl.set_path(path)
    assert ctl.step(0.0, Q_ON_LINE, DT).status in ('tracking', 'saturated')
    assert ctl.n_solver_failures == 0 and ctl.plan_t_s == 0.0


def test_mpc_settings_are_validated():
    for dotted, field in (({'mpc.solver_max_iterations': 2.5}, 'solver_max_iterations'),
                          ({'mpc.horizon_s': 0.1}, 'horizon_s'),
                          ({'mpc.step_s': 0.0}, 'step_s'),
                          ({'mpc.r_diag': [1.0, 0.0]}, 'r_diag'),
                          ({'mpc.slip_compensation': 'integral'}, 'slip_compensation')):
        with pytest.raises(ValueError, match=rf'mpc\.{field}'):
            ControllerConfig.from_mapping({'controller': 'mpc', **dotted})
