"""Closed-loop tests of the pure pursuit and Stanley baselines on a tiny Eq. 1 integrator."""

from __future__ import annotations

import math

from conftest import WHEELBASE, simulate, straight
import numpy as np
import pytest

from adp_tracker.controllers import (
    STATUS_FINISHED,
    STATUS_NO_PATH,
    ControllerConfig,
    PurePursuitController,
    StanleyController,
    make_controller,
)
from adp_tracker.controllers.config import (
    GeometricSettings,
    PurePursuitSettings,
    StanleySettings,
)
from adp_tracker.core.vehicle import ActuatorLimits
from adp_tracker.path import VineyardConfig, tracking_errors, vineyard_path

NAMES = ('pure_pursuit', 'stanley')
Q0_SCENARIO = (-0.8, -1.2, 4.0 * math.pi / 9.0, 0.0)


def make_baseline(name, **dotted):
    """The baseline ``name`` with its defaults, or with the dotted settings given."""
    return make_controller(ControllerConfig.from_mapping({'controller': name, **dotted}))


@pytest.fixture(scope='module')
def field():
    return vineyard_path(VineyardConfig(), WHEELBASE)


@pytest.mark.parametrize('name', NAMES)
def test_straight_row_offset_converges(name):
    # 0.5 m left of a +y row (left = -x), aligned with it
    log = simulate(make_baseline(name), straight(), (-0.5, 0.0, math.pi / 2, 0.0), 40.0)
    cross = log['errors'][:, 4]
    assert cross[0] == pytest.approx(0.5)
    late = log['t'] > 20.0
    assert np.max(np.abs(cross[late])) < 0.005
    assert np.min(cross) > -0.05  # overshoot to the other side stays small
    # and keeps the time schedule
    assert np.max(np.abs(log['errors'][late, 5])) < 0.01


@pytest.mark.parametrize('name,bound_m', [('pure_pursuit', 0.05), ('stanley', 0.03)])
def test_u_turn_tracked_within_bound(name, bound_m):
    path = vineyard_path(VineyardConfig(n_rows=2), WHEELBASE)
    log = simulate(make_baseline(name), path, (0.0, 0.0, math.pi / 2, 0.0), 60.0)
    s = np.array([path.project(q[0], q[1], None, None).s_m for q in log['q']])
    a, b, _ = path.curvature_pieces()[1]
    in_turn = (s > a) & (s < b)
    assert in_turn.sum() > 100
    cross = log['errors'][:, 4]
    assert np.max(np.abs(cross[in_turn])) < bound_m
    assert np.all(log['status'][:-1] != STATUS_FINISHED)
    assert log['status'][-1] == STATUS_FINISHED


@pytest.mark.parametrize('name', NAMES)
def test_limits_respected_on_the_field(name, field):
    log = simulate(make_baseline(name), field, Q0_SCENARIO, 175.0)
    assert log['status'][-1] == STATUS_FINISHED
    assert np.all(np.abs(log['rate']) <= 1.0 + 1e-12)
    assert np.all((log['v'] >= 0.0) & (log['v'] <= 1.0))
    assert np.all(np.abs(log['q'][:, 3]) <= 0.6 + 1e-9)
    settled = log['t'] > 15.0
    cross_rmse = math.sqrt(np.mean(log['errors'][settled, 4] ** 2))
    assert cross_rmse < 0.02


@pytest.mark.parametrize('name,lo,hi', [('pure_pursuit', 0.25, 0.45), ('stanley', 0.35, 0.55)])
def test_constant_lateral_slip_gives_a_bounded_steady_offset(name, lo, hi):
    """0.2 m/s slip to the right at 0.5 m/s: no integral action, so a steady offset remains.

    Holding the line needs a crab angle asin(0.2/0.5) = 0.41 rad; both laws reach a
    straight-ahead steering only with the rear axle to the right of the row (pure pursuit
    ≈ l_d·sin ψ, Stanley ≈ L·sin ψ + (k_ψ/k)(k_soft + v)·tan ψ).
    """
    log = simulate(make_baseline(name), straight(), (0.0, 0.0, math.pi / 2, 0.0), 60.0,
                   slip_m_s=0.2)
    cross = log['errors'][:, 4]
    late = log['t'] > 40.0
    offset = float(np.mean(cross[late]))
    assert -hi < offset < -lo  # to the right, bounded
    assert np.ptp(cross[late]) < 0.005  # steady, not drifting or oscillating
    assert np.max(np.abs(cross)) < hi + 0.05


def test_protocol_without_path_and_bad_state():
    for ctl in (PurePursuitController(), StanleyController()):
        assert ctl.weight_labels == ()
        assert ctl.weights is None
        ctl.set_adaptation(False)
        out = ctl.step(0.0, np.zeros(4), 0.02)
        assert out.status == STATUS_NO_PATH and out.speed_m_s == 0.0
        assert out.steer_rate_rad_s == 0.0 and out.weights is None
        ctl.set_path(straight())
        with pytest.raises(ValueError, match='finite'):
            ctl.step(0.0, np.array([0.0, math.nan, 0.0, 0.0]), 0.02)


@pytest.mark.parametrize('name', NAMES)
def test_errors_follow_the_contract_and_finish_stops(name):
    path = straight(4.0)
    ctl = make_baseline(name)
    ctl.set_path(path)
    q = np.array([0.1, 1.0, math.pi / 2 + 0.05, 0.02])
    out = ctl.step(2.0, q, 0.02)
    ref = path.sample(2.0)
    proj = path.project(q[0], q[1], q[2], None)
    np.testing.assert_allclose(out.errors, tracking_errors(q, ref, proj))
    end = np.array([0.0, 4.0, math.pi / 2, 0.0])
    out = ctl.step(path.t_end_s + 0.1, end, 0.02)
    assert out.status == STATUS_FINISHED
    assert out.speed_m_s == 0.0 and out.steer_rate_rad_s == 0.0
    ctl.reset()
    ctl.set_path(path)
    assert ctl.step(0.0, np.array([0.0, 0.0, math.pi / 2, 0.0]), 0.02).status != \
        STATUS_FINISHED


def test_make_controller_by_name_and_from_nested_settings():
    pp = make_baseline('pure_pursuit', **{'pure_pursuit.lookahead_m': 1.2})
    assert isinstance(pp, PurePursuitController) and pp.config.pure_pursuit.lookahead_m == 1.2
    cfg = ControllerConfig.from_mapping({
        'controller': 'stanley', 'model': {'wheelbase_m': 0.8, 'limits': {
            'steer_max_rad': 0.5, 'steer_rate_max_rad_s': 2.0, 'speed_min_m_s': 0.0,
            'speed_max_m_s': 1.5}},
        'stanley': {'cross_track_gain_1_s': 3.0}, 'pure_pursuit': {'lookahead_m': 9.0}})
    st = make_controller(cfg)
    assert isinstance(st, StanleyController)
    assert st.config.stanley.cross_track_gain_1_s == 3.0
    # the acceleration limit not given: the model's default (model.limits.accel_max_m_s2)
    assert st.config.model.limits == ActuatorLimits(0.5, 2.0, 0.0, 1.5, accel_max_m_s2=50.0)
    with pytest.raises(ValueError, match='controller'):
        make_baseline('casadi_mpc')
    with pytest.raises(ValueError, match='unknown controller parameter.*stanley.lookahead_m'):
        make_baseline('stanley', **{'stanley.lookahead_m': 1.0})


def test_configs_validate():
    with pytest.raises(ValueError, match='lookahead_m'):
        PurePursuitSettings(lookahead_m=0.0)
    with pytest.raises(ValueError, match='cross_track_gain_1_s'):
        StanleySettings(cross_track_gain_1_s=-1.0)
    with pytest.raises(ValueError, match='steer_gain_1_s'):
        GeometricSettings(steer_gain_1_s=math.nan)
    with pytest.raises(ValueError, match='model'):
        ControllerConfig(model=(0.6, 1.0))
