"""Tests of the ADP controllers and the controller config (no rclpy, short closed loops)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from adp_tracker.controllers import (
    PAPER_W0,
    PARAMETER_SPECS,
    STATUS_FINISHED,
    STATUS_NO_PATH,
    STATUS_SATURATED,
    ControllerConfig,
    CriticSettings,
    PaperAdpController,
    RobustAdpController,
    RobustSettings,
    make_controller,
    riccati_warm_start,
)
from adp_tracker.controllers.critic import BOUND_MODES, quadratic_form_from_weights
from adp_tracker.controllers.learning import LearningSettings
from adp_tracker.core.vehicle import ActuatorLimits, VehicleConfig
from adp_tracker.path import VineyardConfig, vineyard_path
from adp_tracker.runs.scenario import ScenarioError, build_scenario, parse_set
from sim_node.model import SimConfig, Simulator, SlipConfig

DT = 0.02


def _closed_loop(config, n_rows, t_end_s, slip=None,
                 q0=(0.3, -0.5, math.pi / 2 + 0.2, 0.0)):
    """Run ``config`` on a vineyard of ``n_rows`` rows; returns (t, errors, outputs, ctrl)."""
    path = vineyard_path(VineyardConfig(n_rows=n_rows))
    sim = Simulator(SimConfig(limits=config.model.limits, slip=slip or SlipConfig(),
                              initial_state=q0))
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
        controller='paper_adp',
        critic=CriticSettings(w0=tuple(np.arange(1.0, 11.0)), adaptation_enabled=False)))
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
        cfg = ControllerConfig(robust=RobustSettings(slip_compensation=mode))
        t, err, _, ctrl = _closed_loop(cfg, 1, 19.0, slip)
        results[mode] = err[t > 15.0, 4]
        if mode == 'observer':
            assert ctrl.slip_left_m_s == pytest.approx(-0.2, abs=0.01)
    assert np.abs(results['none']).mean() > 0.2        # proportional offset without it
    assert np.abs(results['observer']).max() < 0.03    # about zero with it


def test_weights_move_under_slip_and_adaptive_vs_frozen_stay_stable():
    # Measured (docs/controller.md): with the Riccati warm start the paper's law moves the
    # weights only slightly (E grows with ‖e‖⁴), clearly more under slip than without, and
    # does not beat the frozen critic; both must track. The paper's data term alone: the
    # design model's simulated experience (on by default) holds the weights at the Riccati
    # critic, their change then ~1e-5 (test_experience.py).
    slip = SlipConfig(model='lateral', amplitude=0.3, start_s=5.0)
    change, cross = {}, {}
    for name, s_cfg in (('robust_adp', slip), ('robust_adp_no_slip', SlipConfig()),
                        ('frozen_adp', slip)):
        cfg = ControllerConfig(controller=name.removesuffix('_no_slip'),   # the law alone:
                               learning=LearningSettings(experience_rate_1_s=0.0),
                               robust=RobustSettings(design_for_crab=False))  # no redesigns
        t, err, outs, ctrl = _closed_loop(cfg, 2, 50.0, s_cfg)
        w_onset, w_last = outs[int(5.0 / DT)].weights, outs[-1].weights
        change[name] = np.linalg.norm(w_last - w_onset) / np.linalg.norm(w_onset)
        assert ctrl.n_weight_resets == 0
        cross[name] = np.sqrt(np.mean(err[t > 8.0, 4] ** 2))
    assert change['frozen_adp'] == 0.0
    assert change['robust_adp'] > 1e-3
    assert change['robust_adp'] > 10.0 * change['robust_adp_no_slip']
    assert cross['robust_adp'] < 0.03 and cross['frozen_adp'] < 0.03


def test_adaptation_halves_the_peak_from_a_poor_warm_start():
    # Default scenario (vineyard, lateral slip 0.2 m/s from 20 s, limits, seeded noise) with
    # the critic started at 0.2 × the Riccati weights: measured 7.0 vs 8.5 cm cross-track RMSE,
    # max 0.19 vs 0.40 m (docs/controller.md) before issue 25's preview and onset hand-over.
    w0 = tuple(0.2 * riccati_warm_start(ControllerConfig()))
    slip = SlipConfig(model='lateral', amplitude=0.2, start_s=20.0, stop_s=140.0)
    path = vineyard_path(VineyardConfig())
    rms, peak = {}, {}
    for name in ('robust_adp', 'frozen_adp'):
        cfg = ControllerConfig(controller=name, critic=CriticSettings(w0=w0))
        sim = Simulator(SimConfig(limits=cfg.model.limits, slip=slip, noise_position_m=0.01,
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
    # with the preview (issue 25) frozen's peak fell more (0.40 → 0.34 m) than learning's
    # moved (0.19 → 0.22 m, set by the slip onset in the first turn): 0.64 of frozen's. Since
    # the observer takes the estimator's lateral slip at onsets (robust.onset_from_estimator)
    # the poor frozen critic tracks far better (RMS 13.0 → 6.9 cm on this seed, peak 0.47 →
    # 0.38 m) and learning ends above it in RMS (8.5 cm; seed 2: 6.3 vs 13.2 cm), its peak
    # half of frozen's (0.18 m): what learning still buys from this start is the peak
    assert peak['robust_adp'] < 0.6 * peak['frozen_adp']
    assert rms['robust_adp'] < 0.1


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
    ctrl = RobustAdpController(ControllerConfig(critic=CriticSettings(
        weight_norm_max=10.0 * bound, bound_mode='constant', bound_coeff=1e9)))
    ctrl.set_path(_straight_path())
    for k in range(20):   # reference at y = 0.5 t; small unsaturated errors
        t = 1.0 + k * DT
        ctrl.step(t, np.array([0.05, 0.5 * t + 0.05, math.pi / 2 + 0.05, 0.0]), DT)
    assert ctrl.n_weight_resets >= 1 and 'norm' in ctrl.last_reset_reason
    assert np.linalg.norm(ctrl.weights) <= 10.0 * bound


def test_saturation_is_flagged_and_limits_hold():
    ctrl = make_controller(ControllerConfig())
    ctrl.set_path(_straight_path())
    # within the approach's 1 m: the tracking law itself saturates (2 m off is an approach)
    out = ctrl.step(2.0, np.array([-0.8, -1.0, math.pi / 2, 0.0]), DT)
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
    ctrl.reset()                 # also the design back at no crab (robust.design_for_crab)
    np.testing.assert_array_equal(ctrl.weights, warm)
    assert ctrl.design.crab_rad == 0.0
    ctrl.set_adaptation(False)
    drive()                      # nothing learned: the weights are the (crabbed) design's
    np.testing.assert_allclose(ctrl.weights, ctrl.critic.warm_start, rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------------ config
@pytest.mark.parametrize('values, field', [
    ({'controller': 'casadi_mpc'}, 'controller'),
    ({'model.wheelbase_m': 0.0}, 'model.wheelbase_m'),
    ({'critic.q_diag': (1.0, 2.0)}, 'critic.q_diag'),
    ({'critic.r_diag': (1.0, 0.0)}, 'critic.r_diag'),
    ({'critic.w0': (1.0,) * 9}, 'critic.w0'), ({'critic.eta': -1.0}, 'critic.eta'),
    ({'critic.gamma': math.nan}, 'critic.gamma'),
    ({'robust.slip_compensation': 'magic'}, 'robust.slip_compensation'),
    ({'critic.filter_init': 'ones'}, 'critic.filter_init'),
    ({'critic.bound_mode': 'cubic'}, 'critic.bound_mode'),
    ({'critic.adaptation_enabled': 1}, 'critic.adaptation_enabled'),
    ({'model.limits.speed_min_m_s': 2.0}, 'model.limits.speed_min_m_s'),
    ({'model.limits.steer_max_rad': 2.0}, 'model.limits.steer_max_rad'),
    ({'critic.eta': 'fast'}, 'critic.eta'), ({'robust.turn_steer_margin': 1.5},
                                             'robust.turn_steer_margin'),
    ({'stanley.softening_m_s': 0.0}, 'stanley.softening_m_s'),
    ({'critic': {'w0': (1.0,) * 10, 'weight_norm_max': 1.0}}, 'critic.w0'),
])
def test_config_errors_start_with_the_dotted_name(values, field):
    with pytest.raises(ValueError, match='^' + re.escape(field) + ':'):
        ControllerConfig.from_mapping(values)


def test_sections_validate_on_construction():
    with pytest.raises(ValueError, match='^eta:'):
        CriticSettings(eta=-1.0)
    with pytest.raises(ValueError, match='^slip_compensation:'):
        RobustSettings(slip_compensation='magic')
    with pytest.raises(ValueError, match='^critic:'):
        ControllerConfig(critic=RobustSettings())


def test_from_mapping_converts_and_rejects_unknown_keys():
    cfg = ControllerConfig.from_mapping({'controller': 'frozen_adp', 'critic': {
        'q_diag': [1, 2, 3, 4], 'gamma': 1}, 'critic.w0': []})
    assert cfg.critic.q_diag == (1.0, 2.0, 3.0, 4.0) and cfg.critic.gamma == 1.0
    assert cfg.critic.w0 == () and isinstance(cfg.critic.gamma, float)
    with pytest.raises(ValueError, match='bogus_gain, wheel_base'):
        ControllerConfig.from_mapping({'bogus_gain': 1.0, 'wheel_base': 0.8})
    with pytest.raises(ValueError, match='critic.etaa'):
        ControllerConfig.from_mapping({'critic': {'etaa': 1.0}})
    with pytest.raises(ValueError, match=r'critic\.eta\.x'):   # a setting is not a section
        ControllerConfig.from_mapping({'critic': {'eta': {'x': 1.0}}})


def test_nested_and_dotted_names_give_the_same_config():
    nested = {'controller': 'stanley', 'model': {'wheelbase_m': 1.1, 'limits': {
        'steer_max_rad': 0.5}}, 'critic': {'eta': 20.0, 'q_diag': [1, 2, 3, 4]},
        'paper': {'apply_limits': True}, 'stanley': {'cross_track_gain_1_s': 3.0}}
    dotted = {'controller': 'stanley', 'model.wheelbase_m': 1.1,
              'model.limits.steer_max_rad': 0.5, 'critic.eta': 20, 'critic.q_diag': (1, 2, 3, 4),
              'paper.apply_limits': True, 'stanley.cross_track_gain_1_s': 3.0}
    mixed = {'controller': 'stanley', 'model': {'wheelbase_m': 1.1, 'limits.steer_max_rad': 0.5},
             'critic.eta': 20.0, 'critic': {'q_diag': np.array([1.0, 2.0, 3.0, 4.0])},
             'paper.apply_limits': True, 'stanley': {'cross_track_gain_1_s': 3.0}}
    configs = [ControllerConfig.from_mapping(v) for v in (nested, dotted, mixed)]
    assert configs[0] == configs[1] == configs[2]
    assert configs[0].model.limits.steer_max_rad == 0.5 and configs[0].critic.eta == 20.0
    assert configs[0].model.limits.speed_max_m_s == 1.0     # untouched: the default
    assert configs[0] != ControllerConfig()


def test_the_old_flat_names_are_unknown():
    # the flat aliases of the unreleased package are gone: each is refused by name
    for old in ('eta', 'wheelbase_m', 'paper_adp_limits', 'stanley_gain', 'speed_max_m_s'):
        with pytest.raises(ValueError, match=f'unknown controller parameter.*: {old}$'):
            ControllerConfig.from_mapping({old: 1.0})
    # the later spelling of the same setting wins (a second file or --set over a first one)
    assert ControllerConfig.from_mapping({'critic.eta': 1.0, 'critic': {'eta': 2.0}}) \
        .critic.eta == 2.0
    assert ControllerConfig.from_mapping({'critic': {'eta': 2.0}, 'critic.eta': 1.0}) \
        .critic.eta == 1.0


def test_to_parameters_round_trips_through_from_mapping():
    cfg = ControllerConfig.from_mapping({
        'controller': 'paper_adp', 'model.limits.steer_max_rad': math.inf,
        'model.limits.speed_min_m_s': -math.inf, 'critic.w0': tuple(range(1, 11)),
        'critic.r_diag': [0.1, 0.2], 'critic.filter_init': 'zero', 'robust.slip_max_m_s': 0.5,
        'stanley.curvature_feedforward': False})
    params = cfg.to_parameters()
    assert params['critic.w0'] == [float(v) for v in range(1, 11)]
    assert isinstance(params['critic.r_diag'], list) and params['controller'] == 'paper_adp'
    assert all(isinstance(v, bool | float | str | list) for v in params.values())
    assert ControllerConfig.from_mapping(params) == cfg
    assert ControllerConfig.from_mapping(ControllerConfig().to_parameters()) == ControllerConfig()


def test_parameter_specs_describe_every_setting():
    params = ControllerConfig().to_parameters()
    assert list(PARAMETER_SPECS) == list(params)
    for name, spec in PARAMETER_SPECS.items():
        assert spec.name == name and spec.default == params[name] and spec.summary
        if isinstance(spec.default, float):
            assert spec.unit and spec.description.endswith(f'[{spec.unit}]'), name
    assert PARAMETER_SPECS['critic.eta'].description.endswith('[1/s]')
    assert PARAMETER_SPECS['critic.eta'].from_value == 0.0
    assert PARAMETER_SPECS['robust.turn_steer_margin'].to_value == 1.0
    assert PARAMETER_SPECS['model.limits.speed_min_m_s'].from_value is None
    assert 'stanley' in PARAMETER_SPECS['controller'].choices
    assert PARAMETER_SPECS['critic.bound_mode'].choices == BOUND_MODES  # one BOUND_MODES
    assert PARAMETER_SPECS['critic.filter_init'].choices == ('default', 'paper', 'zero')
    assert PARAMETER_SPECS['critic.q_diag'].from_value is None      # lists have no ROS range


def test_scenario_controller_section_takes_nested_and_dotted_keys():
    nested = build_scenario({'controller': {'critic': {'eta': 20.0},
                                            'model': {'wheelbase_m': 1.0}}})
    with pytest.raises(ScenarioError, match=r'controller\.eta: unknown key'):
        build_scenario({'controller': {'eta': 20.0}})   # an old flat name
    dotted = build_scenario({}).with_overrides(
        parse_set(['controller.critic.eta=20', 'controller.model.wheelbase_m=1.0']))
    assert nested.controller_config() == dotted.controller_config()
    assert nested.controller['model.wheelbase_m'] == 1.0
    assert nested.controller_config().critic.eta == 20.0
    # an override wins over the file
    later = nested.with_overrides({'controller.critic.eta': 5.0})
    assert later.controller_config().critic.eta == 5.0
    assert later.with_overrides({'controller.critic.eta': 7.0}).controller_config().critic.eta \
        == 7.0
    with pytest.raises(ScenarioError, match=r'controller\.critic\.q_diag'):
        build_scenario({'controller': {'critic': {'q_diag': [1.0, 2.0]}}})


def test_positive_definite_guard_rejects_indefinite_updates():
    # unlimited actuators, large initial errors: unguarded learning made V̂ indefinite and the
    # loop diverged at 14 s on the paper scenario; the guard skips such updates
    unlimited = VehicleConfig(limits=ActuatorLimits())
    for guard in (True, False):
        ctrl = make_controller(ControllerConfig(
            model=unlimited, critic=CriticSettings(require_positive_definite=guard)))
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


# ------------------------------------------------ issue 11: approach, slip in any direction
def _slip_plant(q, v, rate, dt, wheelbase, lateral_m_s=0.0, beta_rad=0.0, world=(0.0, 0.0)):
    """One Euler step of Eq. 1 with body-lateral, sideslip (angle β) and world-frame slip."""
    c, s = math.cos(q[2]), math.sin(q[2])
    side = lateral_m_s + v * math.tan(beta_rad)
    q[0] += dt * (v * c - side * s + world[0])
    q[1] += dt * (v * s + side * c + world[1])
    q[2] += dt * v * (math.tan(q[3]) - math.tan(beta_rad)) / wheelbase
    q[3] = min(max(q[3] + dt * rate, -0.6), 0.6)


def _observe(observer, steps, **slip):
    """Drive the observer along a slow left circle under ``slip``; returns the final q."""
    q = np.array([0.0, 0.0, 0.0, 0.2])
    for _ in range(steps):
        observer.update(*q.tolist(), DT)
        observer.command_applied(0.5, 0.0)
        _slip_plant(q, 0.5, 0.0, DT, 0.8, **slip)
    return q


def test_observer_learns_the_yaw_slip_of_a_sideslipping_robot():
    from adp_tracker.controllers.slip_observer import SlipObserver

    beta = 0.2
    obs = SlipObserver(RobustSettings(), 1.0, wheelbase_m=0.8, steer_max_rad=0.6)
    _observe(obs, 1000, beta_rad=beta)
    assert obs.slip_curvature_1_m == pytest.approx(-math.tan(beta) / 0.8, rel=0.05)
    assert obs.slip_left_m_s == pytest.approx(0.5 * math.tan(beta), rel=0.05)
    blind = SlipObserver(RobustSettings(), 1.0)      # no wheelbase: no yaw channel
    _observe(blind, 1000, beta_rad=beta)
    assert blind.slip_curvature_1_m == 0.0


def test_world_frame_observer_holds_a_drift_through_a_turn():
    from adp_tracker.controllers.slip_observer import SlipObserver

    drift = (0.0, -0.15)    # down a slope: fixed in the world while the robot turns round
    errors = {}
    for frame in ('body', 'world'):
        obs = SlipObserver(RobustSettings(), 1.0, frame=frame)
        q = _observe(obs, 1500, world=drift)       # 15 m on a 4 m circle: turned ~3.7 rad
        c, s = math.cos(q[2]), math.sin(q[2])
        true_left = -s * drift[0] + c * drift[1]
        errors[frame] = abs(obs.slip_left_m_s - true_left)
    assert errors['world'] < 0.2 * errors['body']
    with pytest.raises(ValueError, match='frame'):
        SlipObserver(RobustSettings(), 1.0, frame='map')


def test_observer_takes_an_odometry_jump_for_a_jump_not_for_slip():
    from adp_tracker.controllers.slip_observer import SlipObserver

    obs = SlipObserver(RobustSettings(), 1.0)
    obs.update(0.0, 0.0, 0.0, 0.0, DT)
    obs.command_applied(0.5, 0.0)
    obs.update(0.01, 0.0, 0.0, 0.0, DT)
    obs.update(3.0, 2.0, 0.0, 0.0, DT)             # relocalized 3.6 m away
    assert abs(obs.slip_left_m_s) < 1e-6 and abs(obs.slip_forward_m_s) < 1e-6


def test_turn_margin_follows_the_curvature_and_the_limit():
    from adp_tracker.controllers.turn_margin import turn_speed_floor_m_s, turn_steer_rad

    # with a share of 0.5 the feed-forward keeps half the headroom the path's own steering
    # leaves to δmax
    for kappa in (0.1, 0.4, 0.667):
        own = math.atan(0.8 * kappa)
        assert turn_steer_rad(kappa, 0.6, 0.8, 0.5) == pytest.approx(own + 0.5 * (0.6 - own))
    assert turn_steer_rad(2.0, 0.6, 0.8) == 0.6                    # beyond the limit
    # the 3 m turn under 0.2 m/s: the fixed 0.85 asked for 0.62 m/s (faster than the
    # 0.5 m/s schedule, 6.8 cm RMSE); the derived margin is met at 0.37 m/s
    floor = turn_speed_floor_m_s(1 / 1.5, 0.2, 0.0, 0.6, 0.8, 0.5)
    assert 0.3 < floor < 0.46
    assert turn_speed_floor_m_s(0.0, 0.2, 0.0, 0.6, 0.8) == -math.inf
    assert turn_speed_floor_m_s(2.0, 0.2, 0.0, 0.6, 0.8) == -math.inf   # no speed helps
    # a yaw slip against the turn needs more speed, one with it less
    assert turn_speed_floor_m_s(0.4, 0.2, -0.2, 0.6, 0.8) > turn_speed_floor_m_s(
        0.4, 0.2, 0.2, 0.6, 0.8)


def test_dubins_paths_arrive_and_are_no_longer_than_a_known_path():
    from adp_tracker.controllers.dubins import dubins_path

    rng = np.random.default_rng(3)
    for _ in range(300):
        start = (*rng.uniform(-4.0, 4.0, 2), rng.uniform(-math.pi, math.pi))
        goal = (*rng.uniform(-4.0, 4.0, 2), rng.uniform(-math.pi, math.pi))
        plan = dubins_path(start, goal, 1.3)
        x, y, th, _, _ = plan.eval(plan.length)
        assert math.hypot(x - goal[0], y - goal[1]) < 1e-6
        assert abs(math.remainder(th - goal[2], 2 * math.pi)) < 1e-6
        assert all(abs(k) <= 1 / 1.3 + 1e-12 for _, _, k in plan.pieces())
    # straight ahead is one line; turning round on the spot takes π·R + the chord back
    assert dubins_path((0.0, 0.0, 0.0), (5.0, 0.0, 0.0), 1.0).length == pytest.approx(5.0)
    assert dubins_path((0.0, 0.0, 0.0), (0.0, 2.0, math.pi), 1.0).length == \
        pytest.approx(math.pi)
    with pytest.raises(ValueError, match='radius'):
        dubins_path((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 0.0)


def test_approach_settings_are_validated_and_paper_adp_stays_literal():
    from adp_tracker.controllers.approach import ApproachSettings

    with pytest.raises(ValueError, match='join_distance_m'):
        ApproachSettings(join_distance_m=2.0, leave_distance_m=1.0)
    with pytest.raises(ValueError, match='steer_margin'):
        ApproachSettings(steer_margin=0.0)
    paper = make_controller(ControllerConfig(controller='paper_adp'))
    robust = make_controller(ControllerConfig())
    assert paper.approach is None and robust.approach is not None
    far = np.array([-3.0, 0.0, 0.0, 0.0])
    for ctrl in (paper, robust):
        ctrl.set_path(_straight_path())
    assert paper.step(1.0, far, DT).status != 'approaching'
    assert robust.step(1.0, far, DT).status == 'approaching'


def test_driving_up_to_the_start_from_behind_is_progress_not_a_stall():
    # behind the path's start the projection stays at s = 0: the stall watch must still see
    # the robot closing in (it handed a robot 2 m behind to the slow joining manoeuvre)
    limits = ActuatorLimits(steer_max_rad=0.6, steer_rate_max_rad_s=1.0, speed_min_m_s=0.0,
                            speed_max_m_s=1.0)
    config = ControllerConfig(model=VehicleConfig(limits=limits))
    _, _, outputs, ctrl = _closed_loop(config, 1, 6.0, q0=(-0.3, -2.0, math.pi / 2, 0.0))
    assert ctrl.n_approach_steps == 0
    assert all(out.status != 'approaching' for out in outputs)
    assert abs(outputs[-1].errors[4]) < 0.1     # cross-track [m]: joined by the law


def test_no_forward_speed_at_all_is_reported_blocked_at_once():
    limits = ActuatorLimits(steer_max_rad=0.6, steer_rate_max_rad_s=1.0, speed_min_m_s=0.0,
                            speed_max_m_s=0.0)
    ctrl = make_controller(ControllerConfig(model=VehicleConfig(limits=limits)))
    ctrl.set_path(_straight_path())
    out = ctrl.step(1.0, np.array([0.0, 0.0, math.pi / 2, 0.0]), DT)
    assert out.status == 'blocked' and out.speed_m_s == 0.0


def test_the_schedule_over_and_no_progress_stops_with_blocked_not_finished():
    ctrl = make_controller(ControllerConfig())
    path = _straight_path()
    ctrl.set_path(path)
    q = np.array([0.0, 2.0, math.pi / 2, 0.0])       # held 8 m short of the end
    t_late = path.t_end_s + ctrl.config.finish.timeout_s
    out = None
    for k in range(int(round((t_late + 1.0) / DT))):
        out = ctrl.step(k * DT, q, DT)
    assert out.status == 'blocked' and out.speed_m_s == 0.0
    ctrl.set_path(path)                              # at the end it is finished, not blocked
    at_end = np.array([0.0, path.length_m, math.pi / 2, 0.0])
    assert ctrl.step(t_late + 2.0, at_end, DT).status == STATUS_FINISHED
