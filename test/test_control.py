"""Tests of the ADP controllers and the controller config (no rclpy, short closed loops)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from adp_tracker.control import (
    PAPER_W0,
    ControllerConfig,
    PaperAdpController,
    RobustAdpController,
    make_controller,
    riccati_warm_start,
)
from adp_tracker.control_api import STATUS_FINISHED, STATUS_NO_PATH, STATUS_SATURATED
from adp_tracker.critic import quadratic_form_from_weights
from adp_tracker.path import VineyardConfig, vineyard_path
from sim_node.model import SimConfig, Simulator, SlipConfig

DT = 0.02


def _closed_loop(config, n_rows, t_end_s, slip=None,
                 q0=(0.3, -0.5, math.pi / 2 + 0.2, 0.0)):
    """Run ``config`` on a vineyard of ``n_rows`` rows; returns (t, errors, outputs, ctrl)."""
    path = vineyard_path(VineyardConfig(n_rows=n_rows))
    sim = Simulator(SimConfig(limits=config.limits, slip=slip or SlipConfig(), initial_state=q0))
    ctrl = make_controller(config)
    ctrl.set_path(path)
    times, errors, outputs = [], [], []
    for k in range(int(round(t_end_s / DT))):
        t = k * DT
        out = ctrl.step(t, sim.state, DT)
        times.append(t)
        errors.append(out.errors)
        outputs.append(out)
        sim.advance(out.speed_m_s, out.steer_rate_rad_s, DT)
    return np.array(times), np.array(errors), outputs, ctrl


def _straight_path():
    return vineyard_path(VineyardConfig(n_rows=1))  # 10 m along +y from (0, 0) at 0.5 m/s


# ------------------------------------------------------------------------ command by hand
def test_paper_command_equals_eq28_by_hand():
    ctrl = PaperAdpController(ControllerConfig(
        controller='paper_adp', w0=tuple(np.arange(1.0, 11.0)), adaptation_enabled=False))
    ctrl.set_path(_straight_path())
    # at t = 2 s the reference is q_d = [0, 1, π/2, 0]; e = [0.1, −0.2, 0.05, 0.02]
    q = np.array([0.1, 0.8, math.pi / 2 + 0.05, 0.02])
    out = ctrl.step(2.0, q, 0.001)
    np.testing.assert_allclose(out.errors[:4], [0.1, -0.2, 0.05, 0.02], atol=1e-12)
    # ∇φᵀŴ = [0.03, −1.36, 0.08, −0.15];  U = −½·100·J(q)ᵀ∇φᵀŴ
    # v = −50·(cos θ·0.03 + sin θ·(−1.36) + tan(0.02)/0.8·0.08) = 67.88997…, δ̇ = 7.5
    assert out.speed_m_s == pytest.approx(67.8899731, rel=1e-7)
    assert out.steer_rate_rad_s == pytest.approx(7.5, rel=1e-12)
    assert not out.saturated  # the paper preset has no limits


def test_paper_defaults_follow_eq29_with_the_tenth_entry():
    ctrl = PaperAdpController(ControllerConfig(controller='paper_adp'))
    np.testing.assert_allclose(ctrl.weights, 19.0 * np.array([1, 1, 1, 1, 1, 1, 1, 5, 1, 5]))
    np.testing.assert_allclose(ctrl.critic.e_filter, np.eye(10))
    np.testing.assert_allclose(ctrl.critic.o_filter, np.ones(10))
    assert np.all(np.linalg.eigvalsh(quadratic_form_from_weights(PAPER_W0, 4)) > 0.0)
    assert ctrl.weight_labels[0] == 'w_e1e1' and ctrl.weight_labels[-1] == 'w_e4e4'


def test_robust_on_the_reference_commands_the_feed_forward():
    ctrl = make_controller(ControllerConfig())
    path = _straight_path()
    ctrl.set_path(path)
    ref = path.sample(4.0)
    out = ctrl.step(4.0, ref.q.copy(), DT)
    assert out.speed_m_s == pytest.approx(ref.speed_m_s, abs=1e-9)
    assert out.steer_rate_rad_s == pytest.approx(0.0, abs=1e-9)
    assert not out.saturated


def test_riccati_warm_start_is_stabilizing_and_maps_p_to_w():
    cfg = ControllerConfig()
    w = riccati_warm_start(cfg)
    p = quadratic_form_from_weights(w, 4)
    assert np.all(np.linalg.eigvalsh(p) > 0.0)
    a_mat = np.zeros((4, 4))
    a_mat[1, 2], a_mat[2, 3] = 0.5, 0.5 / 0.8
    b_mat = np.zeros((4, 2))
    b_mat[0, 0] = b_mat[3, 1] = 1.0
    gain = np.diag(1.0 / np.array([1.0, 0.5])) @ b_mat.T @ p   # u = −½R⁻¹Bᵀ(2P)e
    assert np.all(np.linalg.eigvals(a_mat - b_mat @ gain).real < 0.0)


# ------------------------------------------------------------------------ closed loops
def test_robust_tracks_a_straight_row_and_stops_at_the_end():
    t, err, outs, _ = _closed_loop(ControllerConfig(), 1, 24.0)
    late = t > 8.0
    assert np.abs(err[late, 4]).max() < 0.01        # cross-track
    assert np.abs(err[late, 6]).max() < 0.02        # heading
    assert outs[-1].status == STATUS_FINISHED
    assert outs[-1].speed_m_s == 0.0 and outs[-1].steer_rate_rad_s == 0.0
    assert abs(err[-1, 5]) < 0.1                    # stopped at the end of the path


def test_robust_tracks_a_u_turn_within_limits():
    cfg = ControllerConfig()
    t, err, outs, _ = _closed_loop(cfg, 2, 54.0)
    late = t > 8.0
    assert np.abs(err[late, 4]).max() < 0.06
    assert np.sqrt(np.mean(err[late, 4] ** 2)) < 0.015
    speeds = np.array([o.speed_m_s for o in outs])
    rates = np.array([o.steer_rate_rad_s for o in outs])
    assert speeds.min() >= 0.0 and speeds.max() <= 1.0
    assert np.abs(rates).max() <= 1.0 + 1e-12


def test_slip_observer_removes_the_cross_track_offset():
    slip = SlipConfig(model='lateral', amplitude=0.2, start_s=5.0)
    results = {}
    for mode in ('observer', 'none'):
        t, err, _, ctrl = _closed_loop(ControllerConfig(slip_compensation=mode), 1, 19.0, slip)
        results[mode] = err[t > 15.0, 4]
        if mode == 'observer':
            assert ctrl.slip_left_m_s == pytest.approx(-0.2, abs=0.01)
    assert np.abs(results['none']).mean() > 0.2        # proportional offset without it
    assert np.abs(results['observer']).max() < 0.03    # about zero with it


def test_weights_move_under_slip_and_adaptive_vs_frozen_stay_stable():
    # Measured (docs/controller.md): with the Riccati warm start the paper's law moves the
    # weights only slightly (E grows with ‖e‖⁴), clearly more under slip than without, and
    # does not beat the frozen critic; both must track.
    slip = SlipConfig(model='lateral', amplitude=0.3, start_s=5.0)
    change, cross = {}, {}
    for name, s_cfg in (('robust_adp', slip), ('robust_adp_no_slip', SlipConfig()),
                        ('frozen_adp', slip)):
        cfg = ControllerConfig(controller=name.removesuffix('_no_slip'))
        t, err, outs, ctrl = _closed_loop(cfg, 2, 50.0, s_cfg)
        w_onset, w_last = outs[int(5.0 / DT)].weights, outs[-1].weights
        change[name] = np.linalg.norm(w_last - w_onset) / np.linalg.norm(w_onset)
        assert ctrl.n_weight_resets == 0
        cross[name] = np.sqrt(np.mean(err[t > 8.0, 4] ** 2))
    assert change['frozen_adp'] == 0.0
    assert change['robust_adp'] > 1e-3
    assert change['robust_adp'] > 10.0 * change['robust_adp_no_slip']
    assert cross['robust_adp'] < 0.03 and cross['frozen_adp'] < 0.03


def test_adaptation_beats_the_frozen_critic_from_a_poor_warm_start():
    # Default scenario (vineyard, lateral slip 0.2 m/s from 20 s, limits, seeded noise) with
    # the critic started at 0.2 × the Riccati weights: measured 7.0 vs 8.5 cm cross-track RMSE,
    # max 0.19 vs 0.40 m (docs/controller.md).
    w0 = tuple(0.2 * riccati_warm_start(ControllerConfig()))
    slip = SlipConfig(model='lateral', amplitude=0.2, start_s=20.0, stop_s=140.0)
    path = vineyard_path(VineyardConfig())
    rms, peak = {}, {}
    for name in ('robust_adp', 'frozen_adp'):
        cfg = ControllerConfig(controller=name, w0=w0)
        sim = Simulator(SimConfig(limits=cfg.limits, slip=slip, noise_position_m=0.01,
                                  noise_heading_rad=math.radians(0.2), noise_seed=1))
        ctrl = make_controller(cfg)
        ctrl.set_path(path)
        cross = []
        for k in range(int(140.0 / DT)):
            out = ctrl.step(k * DT, sim.measure(), DT)
            if k * DT >= 20.0:
                cross.append(out.errors[4])
            sim.advance(out.speed_m_s, out.steer_rate_rad_s, DT)
        cross = np.array(cross)
        rms[name], peak[name] = np.sqrt(np.mean(cross ** 2)), np.abs(cross).max()
    assert rms['robust_adp'] < 0.9 * rms['frozen_adp']
    assert peak['robust_adp'] < 0.6 * peak['frozen_adp']


# ------------------------------------------------------------------------ safety
def test_non_finite_weights_are_reset_and_never_returned():
    ctrl = RobustAdpController(ControllerConfig())
    ctrl.set_path(_straight_path())
    warm = ctrl.critic.warm_start
    ctrl.critic.weights[:] = np.nan          # corrupt the state behind the API
    ctrl.critic._refresh_grad_matrix()
    out = ctrl.step(1.0, np.array([0.2, 0.3, math.pi / 2, 0.0]), DT)
    assert math.isfinite(out.speed_m_s) and math.isfinite(out.steer_rate_rad_s)
    assert ctrl.n_weight_resets == 1 and 'non-finite' in ctrl.last_reset_reason
    np.testing.assert_allclose(out.weights, warm)


def test_runaway_weights_are_reset_to_the_warm_start():
    w0 = riccati_warm_start(ControllerConfig())
    bound = 1.001 * np.linalg.norm(w0)
    # a huge uncertainty-bound term γ_z² drives Ŵ far from the warm start
    ctrl = RobustAdpController(ControllerConfig(weight_norm_max=10.0 * bound,
                                                bound_mode='constant', bound_coeff=1e9))
    ctrl.set_path(_straight_path())
    for k in range(20):   # reference at y = 0.5 t; small unsaturated errors
        t = 1.0 + k * DT
        ctrl.step(t, np.array([0.05, 0.5 * t + 0.05, math.pi / 2 + 0.05, 0.0]), DT)
    assert ctrl.n_weight_resets >= 1 and 'norm' in ctrl.last_reset_reason
    assert np.linalg.norm(ctrl.weights) <= 10.0 * bound


def test_saturation_is_flagged_and_limits_hold():
    ctrl = make_controller(ControllerConfig())
    ctrl.set_path(_straight_path())
    out = ctrl.step(2.0, np.array([-2.0, -1.0, math.pi / 2, 0.0]), DT)
    assert out.status == STATUS_SATURATED and out.saturated
    assert 0.0 <= out.speed_m_s <= 1.0 and abs(out.steer_rate_rad_s) <= 1.0


def test_no_path_and_bad_state():
    ctrl = make_controller(ControllerConfig())
    out = ctrl.step(0.0, np.zeros(4), DT)
    assert out.status == STATUS_NO_PATH and out.speed_m_s == 0.0
    ctrl.set_path(_straight_path())
    with pytest.raises(ValueError, match='finite'):
        ctrl.step(0.0, np.array([0.0, np.nan, 0.0, 0.0]), DT)


def test_reset_and_set_adaptation():
    ctrl = make_controller(ControllerConfig())
    ctrl.set_path(_straight_path())
    warm = ctrl.weights
    def drive():
        for k in range(50):
            t = 1.0 + k * DT
            ctrl.step(t, np.array([0.05, 0.5 * t + 0.05, math.pi / 2 + 0.05, 0.0]), DT)

    drive()
    assert not np.allclose(ctrl.weights, warm, rtol=1e-6, atol=0.0)
    ctrl.reset()
    np.testing.assert_allclose(ctrl.weights, warm)
    ctrl.set_adaptation(False)
    drive()
    np.testing.assert_allclose(ctrl.weights, warm, rtol=0.0, atol=0.0)


# ------------------------------------------------------------------------ config
@pytest.mark.parametrize('kwargs, field', [
    ({'controller': 'mpc'}, 'controller'), ({'wheelbase_m': 0.0}, 'wheelbase_m'),
    ({'q_diag': (1.0, 2.0)}, 'q_diag'), ({'r_diag': (1.0, 0.0)}, 'r_diag'),
    ({'w0': (1.0,) * 9}, 'w0'), ({'eta': -1.0}, 'eta'), ({'gamma': math.nan}, 'gamma'),
    ({'slip_compensation': 'magic'}, 'slip_compensation'),
    ({'filter_init': 'ones'}, 'filter_init'), ({'bound_mode': 'cubic'}, 'bound_mode'),
    ({'adaptation_enabled': 1}, 'adaptation_enabled'),
    ({'speed_min_m_s': 2.0}, 'speed_min_m_s'), ({'steer_max_rad': 2.0}, 'steer_max_rad'),
])
def test_config_errors_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        ControllerConfig(**kwargs)


def test_from_mapping_converts_and_rejects_unknown_keys():
    cfg = ControllerConfig.from_mapping({'controller': 'frozen_adp', 'q_diag': [1, 2, 3, 4],
                                         'gamma': 1, 'w0': []})
    assert cfg.q_diag == (1.0, 2.0, 3.0, 4.0) and cfg.gamma == 1.0 and cfg.w0 == ()
    assert isinstance(cfg.gamma, float)
    with pytest.raises(ValueError, match='bogus_gain, wheel_base'):
        ControllerConfig.from_mapping({'bogus_gain': 1.0, 'wheel_base': 0.8})


def test_positive_definite_guard_rejects_indefinite_updates():
    # unlimited actuators, large initial errors: unguarded learning made V̂ indefinite and the
    # loop diverged at 14 s on the paper scenario; the guard skips such updates
    inf = math.inf
    common = {'steer_max_rad': inf, 'steer_rate_max_rad_s': inf, 'speed_min_m_s': -inf,
              'speed_max_m_s': inf}
    for guard in (True, False):
        ctrl = make_controller(ControllerConfig(require_positive_definite=guard, **common))
        ctrl.set_path(_straight_path())
        for k in range(25):
            t = k * DT
            ctrl.step(t, np.array([-0.8, -1.2 + 0.3 * t, 4 * math.pi / 9, 0.0]), DT)
        eig = np.linalg.eigvalsh(quadratic_form_from_weights(ctrl.weights, 4))
        if guard:
            assert eig.min() > 0.0 and ctrl.n_rejected_updates > 0
        else:
            assert eig.min() < 0.0 and ctrl.n_rejected_updates == 0


def test_observer_uses_the_applied_command_when_told():
    # the robot is held still (e.g. the node sent zero on stale odometry): told so, the
    # observer must not read the missing motion as a backward slip
    estimates = {}
    for told in (True, False):
        ctrl = RobustAdpController(ControllerConfig())
        ctrl.set_path(_straight_path())
        q = np.array([0.0, 0.0, math.pi / 2, 0.0])
        for k in range(100):
            out = ctrl.step(1.0 + k * DT, q, DT)
            if told:
                ctrl.command_applied(0.0, 0.0)
        assert out.speed_m_s > 0.0
        estimates[told] = ctrl.slip_forward_m_s
    assert abs(estimates[True]) < 1e-9
    assert estimates[False] < -0.3
