"""robust_adp's preview of the path ahead (issue 25): gains, the heading table, closed loops."""

from __future__ import annotations

import math
from pathlib import Path
import sys

import numpy as np
import pytest
import scipy.linalg
from scipy.special import erf

from adp_tracker.controllers import ControllerConfig, make_controller
from adp_tracker.controllers.critic import quadratic_form_from_weights
from adp_tracker.controllers.preview import (
    PathPreview,
    PreviewSettings,
    heading_kernel,
    heading_table,
    linearized_error_model,
    preview_riccati,
)
from adp_tracker.controllers.robust_adp import ROBUST_Q_DIAG, ROBUST_R_DIAG, riccati_warm_start
from adp_tracker.path import VineyardConfig, path_from_arrays, vineyard_path

ROOT = Path(__file__).resolve().parents[1]
GAMMA = 0.5
WHEELBASE_M = 0.8


def _augmented_reference(speed_m_s: float, h_s: float, horizon_s: float
                         ) -> tuple[np.ndarray, np.ndarray]:
    """P_z of the augmented CARE with an upwind shift exosystem r_j = w(t + j·h) (reference).

    z = [e; r], ė = A e + B u + D r₀ (D = −e₃), ṙ_j = (r_{j+1} − r_j)/h; both blocks shifted by
    −γ/2 (the discount), Q only on e. Returns (P_z, the sample times of r).
    """
    a_mat, b_mat = linearized_error_model(speed_m_s, WHEELBASE_M)
    n, m = 4, int(round(horizon_s / h_s))
    a_z = np.zeros((n + m, n + m))
    a_z[:n, :n] = a_mat
    a_z[2, n] = -1.0
    for j in range(m):
        a_z[n + j, n + j] = -1.0 / h_s
        if j + 1 < m:
            a_z[n + j, n + j + 1] = 1.0 / h_s
    a_z -= 0.5 * GAMMA * np.eye(n + m)
    b_z = np.zeros((n + m, 2))
    b_z[:n] = b_mat
    q_z = np.zeros((n + m, n + m))
    q_z[:n, :n] = np.diag(ROBUST_Q_DIAG)
    p_z = scipy.linalg.solve_continuous_are(a_z, b_z, q_z, np.diag(ROBUST_R_DIAG))
    return p_z, (np.arange(m) + 0.5) * h_s


@pytest.mark.parametrize('speed_m_s', [0.3, 0.5, 1.0])
def test_preview_gains_match_the_augmented_riccati_solution(speed_m_s: float) -> None:
    """B of the kernel = the cross block of the augmented Riccati solution on a smooth bump."""
    centre, width = 1.0, 0.3

    def bump(tau: np.ndarray) -> np.ndarray:   # heading rate of the reference [rad/s]
        return np.exp(-((tau - centre) / width) ** 2)

    # the upwind exosystem smears the bump (first order in h): Richardson over h, h/2
    refs = []
    for h_s in (0.04, 0.02):
        p_z, tau = _augmented_reference(speed_m_s, h_s, 4.0)
        refs.append(p_z[:4, 4:] @ bump(tau))   # ½∂V/∂e = P e + P_er r: the cross term
    b_ref = 2.0 * refs[1] - refs[0]
    p_e = preview_riccati(speed_m_s, WHEELBASE_M, ROBUST_Q_DIAG, ROBUST_R_DIAG, GAMMA)
    np.testing.assert_allclose(p_z[:4, :4], p_e, rtol=1e-8, atol=1e-9)
    cell = 0.02
    kernel = heading_kernel(speed_m_s, WHEELBASE_M, ROBUST_Q_DIAG, ROBUST_R_DIAG, GAMMA,
                            int(round(4.0 / cell)), cell)
    mid = (np.arange(kernel.shape[0]) + 0.5) * cell
    half = 0.5 * width * math.sqrt(math.pi)           # ∫ w dτ = half·erf((τ − centre)/width)
    dtheta = half * (erf((mid + 0.5 * cell - centre) / width)
                     - erf((mid - 0.5 * cell - centre) / width))
    b = dtheta @ kernel
    assert np.max(np.abs(b - b_ref)) < 0.01 * np.max(np.abs(b_ref))
    assert abs(b[3]) > 0.1          # the steering component carries the anticipation


def test_preview_riccati_is_the_warm_start_at_the_design_speed() -> None:
    """The e-block of the augmented system is the critic's warm start (same equation)."""
    config = ControllerConfig()
    p_warm = quadratic_form_from_weights(riccati_warm_start(config), 4)
    p_e = preview_riccati(config.robust.design_speed_m_s, config.model.wheelbase_m,
                          ROBUST_Q_DIAG, ROBUST_R_DIAG, config.critic.gamma)
    np.testing.assert_allclose(p_e, p_warm, rtol=1e-9, atol=1e-9)


def test_heading_table_is_exact_for_a_sharp_polyline_corner() -> None:
    """Θ(s) from the constant-curvature pieces: a 90° corner is a 90° step, however sharp."""
    a = np.arange(0.0, 5.0 + 1e-9, 0.05)
    arrays = {'x_m': np.concatenate((np.zeros(a.size), a[1:])),
              'y_m': np.concatenate((a, np.full(a.size - 1, 5.0)))}
    path = path_from_arrays(arrays, wheelbase_m=WHEELBASE_M, speed_m_s=0.5)
    s_tab, theta_tab = heading_table(path)
    total = float(np.interp(path.length_m, s_tab, theta_tab))
    assert total == pytest.approx(-math.pi / 2, abs=1e-6)
    # the heading at arc length s agrees with the geometry everywhere
    for s in np.linspace(0.0, path.length_m, 37):
        th0 = path.point_s(0.0)[2]
        assert float(np.interp(s, s_tab, theta_tab)) == pytest.approx(
            path.point_s(float(s))[2] - th0, abs=1e-6)


def test_preview_term_sees_a_turn_ahead_and_nothing_on_a_straight() -> None:
    """B steers toward the turn before it; zero on a straight far from any turn, or off."""
    path = vineyard_path(VineyardConfig())
    preview = PathPreview(PreviewSettings(), ROBUST_Q_DIAG, ROBUST_R_DIAG, GAMMA, WHEELBASE_M)
    preview.set_path(path)
    first_turn_s = path.curvature_pieces()[1][0]
    kappa_turn = path.curvature_pieces()[1][2]
    assert kappa_turn < 0.0                          # vineyard.yaml turns right first
    straight = preview.term(first_turn_s - 5.0, 0.5, 0.0)
    assert np.all(straight == 0.0)
    before = preview.term(first_turn_s - 0.2, 0.5, 0.0).copy()
    # the steering input −b₄/R₂ turns right (negative) ahead of a right turn
    assert -before[3] / ROBUST_R_DIAG[1] < -0.05
    inside = preview.term(first_turn_s + 1.0, 0.5, kappa_turn)
    assert np.max(np.abs(inside)) < 1e-9            # constant curvature ahead: no preview
    off = PathPreview(PreviewSettings(horizon_s=0.0), ROBUST_Q_DIAG, ROBUST_R_DIAG, GAMMA,
                      WHEELBASE_M)
    off.set_path(path)
    assert np.all(off.term(first_turn_s - 0.2, 0.5, 0.0) == 0.0)
    assert preview.n_kernel_builds == 1              # one speed: one Riccati solution


def test_preview_settings_are_validated() -> None:
    """preview.* are dotted settings with ranges (bad values refused with the name)."""
    config = ControllerConfig.from_mapping({'preview.horizon_s': 2.0, 'preview.step_s': 0.05})
    assert config.preview.horizon_s == 2.0
    with pytest.raises(ValueError, match='preview.horizon_s'):
        ControllerConfig.from_mapping({'preview.horizon_s': -1.0})
    with pytest.raises(ValueError, match='preview.step_s'):
        ControllerConfig.from_mapping({'preview.step_s': 0.0})
    for bad in (0.0, -0.1, math.inf):
        with pytest.raises(ValueError, match='preview.crab_rate_smoothing_s'):
            ControllerConfig.from_mapping({'preview.crab_rate_smoothing_s': bad})


@pytest.mark.parametrize('tau_s', [0.1, 0.2, 0.5])
def test_the_crab_rate_is_a_first_order_lag_of_its_smoothing(tau_s: float) -> None:
    """A crab step of 0.1 rad: the preview takes dt/τ of the step's rate, then it decays."""
    ctrl = make_controller(ControllerConfig.from_mapping(
        {'preview.crab_rate_smoothing_s': tau_s}))
    ctrl.set_path(vineyard_path(VineyardConfig()))
    dt = 0.02
    ctrl._preview_input(1.0, 0.5, 0.0, 0.0, dt)
    ctrl._preview_input(1.0, 0.5, 0.0, 0.1, dt)
    assert ctrl._crab_rate_rad_s == pytest.approx(dt / tau_s * 0.1 / dt)
    ctrl._preview_input(1.0, 0.5, 0.0, 0.1, dt)
    assert ctrl._crab_rate_rad_s == pytest.approx((1.0 - dt / tau_s) * 0.1 / tau_s)


def test_paper_adp_ignores_the_preview() -> None:
    """The literal paper_adp has no preview (its command does not change with the setting)."""
    path = vineyard_path(VineyardConfig())
    q = np.array([0.0, 9.8, math.pi / 2, 0.0])
    outs = []
    for horizon in (0.0, 1.0):
        ctl = make_controller(ControllerConfig.from_mapping(
            {'controller': 'paper_adp', 'preview.horizon_s': horizon}))
        ctl.set_path(path)
        outs.append(ctl.step(19.6, q, 0.02))
    assert outs[0].speed_m_s == outs[1].speed_m_s
    assert outs[0].steer_rate_rad_s == outs[1].steer_rate_rad_s


def test_robust_adp_anticipates_the_turn() -> None:
    """Before a right turn robust_adp already steers right with the preview, not without."""
    path = vineyard_path(VineyardConfig())
    first_turn_s = path.curvature_pieces()[1][0]
    t_turn = path.sample_s(first_turn_s).t_s
    rates = []
    for horizon in (0.0, 1.0):
        ctl = make_controller(ControllerConfig.from_mapping({'preview.horizon_s': horizon}))
        ctl.set_path(path)
        ref = path.sample(t_turn - 0.4)
        q = np.array([ref.q[0], ref.q[1], ref.q[2], 0.0])
        rates.append(ctl.step(t_turn - 0.4, q, 0.02).steer_rate_rad_s)
    assert abs(rates[0]) < 1e-6
    assert rates[1] < -0.05


def _square_run(horizon_s: float, tmp_path: Path) -> float:
    sys.path.insert(0, str(ROOT / 'bench'))
    try:
        import bench_preview as bp
    finally:
        sys.path.remove(str(ROOT / 'bench'))
    from adp_tracker.analysis.track_errors import polyline_distances_m
    from adp_tracker.runs.batch import evaluate
    xy = bp.square_xy(turn='right')
    scenario = bp._waypoint_scenario(xy, tmp_path, 'square', {
        'controller.controller': 'robust_adp', 'controller.preview.horizon_s': horizon_s})
    result = evaluate(scenario)
    assert result.run is not None and not result.lost
    return float(polyline_distances_m(xy, result.run.q[:, :2]).max())


def test_square_corners_under_slip_in_a_batch_run(tmp_path: Path) -> None:
    """10 m square, 90° corners, lateral slip 0.2 m/s from 20 s: the preview keeps the corners.

    Without the preview and the corners rounded for the slip (the code before issue 25) the
    largest distance from the polyline was 40 cm, with the preview alone 30 cm, with both
    22.5 cm (issue 25: ≤ 25 cm); without the preview 27 cm. The steering limit's geometric
    floor is 18 cm. Since a turn's headroom share follows the distance to the path (the
    rounded corners' arcs under slip keep the schedule's speed) 22.9 cm with the preview and
    25.4 cm without.
    """
    with_preview = _square_run(1.0, tmp_path)
    assert with_preview < 0.25
    without = _square_run(0.0, tmp_path)
    assert without > with_preview + 0.02


def _vineyard_run(controller: str, mode: str, duration_s: float = 40.0):
    from sim_node.model import SimConfig, Simulator, SlipConfig
    config = ControllerConfig.from_mapping({'controller': controller, 'learning.mode': mode})
    path = vineyard_path(VineyardConfig())
    sim = Simulator(SimConfig(limits=config.model.limits,
                              slip=SlipConfig(model='lateral', amplitude=0.2, start_s=20.0,
                                              stop_s=140.0),
                              noise_position_m=0.01, noise_seed=0))
    ctl = make_controller(config)
    ctl.set_path(path)
    dt = 0.02
    for k in range(int(duration_s / dt)):
        out = ctl.step(k * dt, sim.measure(), dt)
        sim.advance(out.speed_m_s, out.steer_rate_rad_s, dt)
    return ctl


@pytest.mark.parametrize('mode', ['model', 'measured'])
def test_the_law_still_learns_over_the_augmented_critic(mode: str) -> None:
    """The e-block Ŵ keeps learning with the preview on (both modes), no resets."""
    ctl = _vineyard_run('robust_adp', mode)
    moved = float(np.linalg.norm(ctl.weights - ctl.critic.warm_start))
    assert moved > 1e-6
    assert ctl.n_weight_resets == 0
    if mode == 'measured':
        assert ctl.learner is not None and ctl.learner.n_accepted > 0
        assert ctl.learner.n_breaks > 0     # windows restarted while the path ahead changed


def test_preview_term_equals_the_sum_over_the_cells() -> None:
    """term() (with its shortcut where the curvature ahead is constant) = Σⱼ kⱼ·wⱼ."""
    path = vineyard_path(VineyardConfig())
    settings = PreviewSettings()
    preview = PathPreview(settings, ROBUST_Q_DIAG, ROBUST_R_DIAG, GAMMA, WHEELBASE_M)
    preview.set_path(path)
    s_tab, theta_tab = heading_table(path)
    n = int(round(settings.horizon_s / settings.step_s))
    offsets = np.arange(n + 1) * settings.step_s
    omega, rate, v = 4.0, 0.3, 0.5
    kernel = heading_kernel(v, WHEELBASE_M, ROBUST_Q_DIAG, ROBUST_R_DIAG, GAMMA, n,
                            settings.step_s)
    for s in np.linspace(0.0, path.length_m, 301):
        kappa = path.point_s(float(s))[3]
        w = np.diff(np.interp(s + offsets * v, s_tab, theta_tab)) - kappa * settings.step_s * v
        w -= np.diff((rate / omega) * np.exp(-omega * offsets))
        np.testing.assert_allclose(preview.term(float(s), v, kappa, rate, omega), w @ kernel,
                                   rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize('sampled', [True, False])
def test_curvature_piece_arrays_are_the_pieces(sampled: bool) -> None:
    # the preview's heading table reads the arrays (a 100 000-pose path: 87 → 11 ms in
    # set_path, on the control thread); they must be the pieces, value for value
    if sampled:
        s = np.arange(2000) * 0.05
        x, y = 0.5 * np.sin(s / 20.0), s
        path = path_from_arrays({'x_m': x, 'y_m': y,
                                 'yaw_rad': np.arctan2(np.gradient(y), np.gradient(x))})
    else:
        path = vineyard_path(VineyardConfig())
    s_start, s_end, kappa = path.curvature_piece_arrays()
    pieces = np.asarray(path.curvature_pieces(), dtype=float)
    assert np.array_equal(np.column_stack((s_start, s_end, kappa)), pieces)
    s_tab, theta_tab = heading_table(path)
    assert np.array_equal(s_tab, np.concatenate((pieces[:1, 0], pieces[:, 1])))
    assert np.array_equal(theta_tab, np.concatenate(
        ([0.0], np.cumsum((pieces[:, 1] - pieces[:, 0]) * pieces[:, 2]))))
