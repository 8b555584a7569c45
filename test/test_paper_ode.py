"""The literal method as one continuous-time system (adp_tracker.reproduction)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

from adp_tracker.controllers import ControllerConfig, PaperAdpController
from adp_tracker.controllers.critic import CriticConfig, weights_from_quadratic_form
from adp_tracker.reproduction.critic_ode import CriticOde, DivergenceLimits, SolverSettings
from adp_tracker.reproduction.paper_ode import INITIAL_WEIGHTS, paper_ode, run_paper_ode
from adp_tracker.runs.scenario import load_scenario
from sim_node.model import state_derivative

CONFIG = Path(__file__).resolve().parents[1] / 'config'


class LinearSystem:
    """ẋ = A x + B u + d(t) with e = x: a model error rate f + g u = A x + B u without d."""

    n_plant = 2
    n_inputs = 1
    a_mat = np.array([[0.0, 1.0], [-2.0, -3.0]])   # stable: eigenvalues −1, −2
    b_mat = np.array([[0.0], [1.0]])

    def __init__(self, probing: bool = True) -> None:
        self.probing = probing

    def breakpoints(self, t0_s: float, t1_s: float) -> list[float]:
        return []

    def error_model(self, t_s: float, x: np.ndarray, interval_end_s: float):
        return x.copy(), self.a_mat @ x, self.b_mat

    def plant_rate(self, t_s: float, x: np.ndarray, u: np.ndarray, interval_end_s: float):
        # a probing disturbance the model does not know: it excites every direction of φ
        d = np.array([math.sin(1.3 * t_s) + math.sin(3.7 * t_s),
                      math.cos(0.7 * t_s) + math.sin(5.3 * t_s)]) if self.probing else 0.0
        return self.a_mat @ x + self.b_mat @ u + d

    def guard(self, t_s: float, x: np.ndarray, interval_end_s: float) -> float:
        return 1.0

    def guard_reason(self, t_s: float, x: np.ndarray, interval_end_s: float) -> str:
        return ''


def test_stable_linear_case_converges_to_the_riccati_solution():
    # HJB of the discounted LQR: (A − γ/2)ᵀP + P(A − γ/2) + Q − PBR⁻¹BᵀP = 0 → W* from P;
    # the law's fixed point E Ŵ + O = 0 is W* (Bellman residual zero for every e)
    gamma = 0.1
    cfg = CriticConfig(n_states=2, gamma=gamma, eta=1.0, xi=10.0, q_diag=(1.0, 1.0),
                       r_diag=(1.0,))
    p = solve_continuous_are(LinearSystem.a_mat - 0.5 * gamma * np.eye(2), LinearSystem.b_mat,
                             np.eye(2), np.eye(1))
    w_star = weights_from_quadratic_form(p)
    ode = CriticOde(LinearSystem(), cfg, np.zeros(3), np.zeros((3, 3)), np.zeros(3))
    run = ode.solve(np.array([1.0, 0.0]), 0.0, 40.0, SolverSettings('Radau', 1e-8, 1e-10))
    assert run.status == 'completed' and run.t_end_s == 40.0
    w = ode.unpack(run.y_end)[3]
    start_error = np.linalg.norm(w_star)           # from Ŵ(0) = 0: 100 %
    # measured 2e-15 (rtol 1e-8) and 3e-12 (rtol 1e-6) at 40 s, 1.4e-7 at 20 s
    assert np.linalg.norm(w - w_star) / start_error < 1e-9
    halfway = ode.unpack(run.states(np.array([20.0]))[:, 0])[3]
    assert np.linalg.norm(halfway - w_star) / start_error > 1e-9  # it converges, not jumps


def test_divergence_event_stops_at_the_analytic_time():
    # ẋ = x, u = 0 (Ŵ = 0, frozen): x = e^t crosses the limit 1e3 at ln(1000)
    class Unstable(LinearSystem):
        n_plant = 1
        a_mat = np.array([[1.0]])
        b_mat = np.array([[1.0]])

    cfg = CriticConfig(n_states=1, q_diag=(1.0,), r_diag=(1.0,))
    ode = CriticOde(Unstable(probing=False), cfg, np.zeros(1), np.zeros((1, 1)), np.zeros(1),
                    adapting=False)
    run = ode.solve(np.array([1.0]), 0.0, 20.0, SolverSettings('LSODA', 1e-10, 1e-12),
                    DivergenceLimits(error_norm=1e3))
    assert run.status == 'diverged' and '‖e‖∞ above 1000' in run.reason
    assert run.t_end_s == pytest.approx(math.log(1e3), abs=1e-6)


def test_step_budget_ends_the_solve_and_says_so():
    cfg = CriticConfig(n_states=2, q_diag=(1.0, 1.0), r_diag=(1.0,))
    ode = CriticOde(LinearSystem(), cfg, np.zeros(3), np.zeros((3, 3)), np.zeros(3))
    run = ode.solve(np.array([1.0, 0.0]), 0.0, 40.0,
                    SolverSettings('Radau', 1e-8, 1e-10, max_steps=20))
    assert run.status == 'budget' and 'step budget of 20 steps' in run.reason
    assert 0.0 < run.t_end_s < 40.0
    assert np.all(np.isfinite(run.states(np.linspace(0.0, run.t_end_s, 5))))


@pytest.mark.parametrize('kwargs, match', [
    ({'method': 'RK45'}, 'method'), ({'rtol': 1e-1}, 'rtol'), ({'atol': 0.0}, 'atol'),
    ({'max_steps': 0}, 'max_steps'), ({'max_wall_s': math.inf}, 'max_wall_s')])
def test_solver_settings_refuse_bad_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SolverSettings(**kwargs)


@pytest.fixture(scope='module')
def paper():
    return load_scenario([CONFIG / 'paper.yaml'])


def _random_case(rng: np.random.Generator, paper, t_s: float):
    ref = paper.reference().sample(t_s)
    q = ref.q + rng.normal(0.0, [0.3, 0.3, 0.2, 0.1])
    basis = rng.normal(size=(10, 10))
    e_mat = basis @ basis.T + np.eye(10)          # symmetric positive definite, ~1..40
    o_vec = rng.normal(0.0, 3.0, 10)
    w = np.array(INITIAL_WEIGHTS['package']) + rng.normal(0.0, 5.0, 10)
    return q, e_mat, o_vec, w


@pytest.mark.parametrize('t_s', [5.0, 21.0, 24.7, 33.0])   # row, U-turn, slip on
def test_ode_rhs_is_the_discrete_steps_derivative(paper, t_s):
    # the controller (PaperAdpController: the discrete Eq. 16-24 step) and the simulator's
    # plant, stepped by dt from the same state: (y(dt) − y)/dt → the ODE's right-hand side
    rng = np.random.default_rng(int(10 * t_s))
    ode, _ = paper_ode(paper, 'package', wrap_heading=True)
    q, e_mat, o_vec, w = _random_case(rng, paper, t_s)
    s = ode.slices
    y = np.zeros(ode.n_y)
    y[s['x']], y[s['E']], y[s['O']], y[s['W']] = q, e_mat[np.triu_indices(10)], o_vec, w
    parts = ode.parts(t_s, y, interval_end_s=140.0)
    config = ControllerConfig.from_mapping(paper.controller)
    rates: dict[str, list[np.ndarray]] = {}
    for dt in (1e-7, 1e-8):
        controller = PaperAdpController(config)
        controller.set_path(paper.reference())
        controller.critic.set_weights(w)
        controller.critic.e_filter[:] = e_mat
        controller.critic.o_filter[:] = o_vec
        out = controller.step(t_s, q, dt)
        u = np.array([out.speed_m_s, out.steer_rate_rad_s])
        assert u == pytest.approx(parts['u'], rel=1e-12)        # Eq. 28, same e and g
        qdot = state_derivative(q, u[0], u[1], 0.8, paper.sim_config().slip, t_s)
        assert parts['x_rate'] == pytest.approx(qdot, rel=1e-12)  # the simulator's plant
        c = controller.critic
        for name, new, old in (('E_rate', c.e_filter, e_mat), ('O_rate', c.o_filter, o_vec),
                               ('W_rate', c.weights, w)):
            rate = (new - old) / dt
            rates.setdefault(name, []).append(rate[np.triu_indices(10)] if name == 'E_rate'
                                              else rate)
    for name, (coarse, fine) in rates.items():
        scale = np.max(np.abs(parts[name]))
        err_coarse = np.max(np.abs(coarse - parts[name])) / scale
        err_fine = np.max(np.abs(fine - parts[name])) / scale
        # the step is first order in dt (measured: error ratio 10.0, E, O 5e-6 and Ŵ up to
        # 1e-3 at dt = 1e-7 s), so its derivative extrapolated to dt → 0 is the RHS
        assert 8.0 < err_coarse / err_fine < 12.0, (name, err_coarse, err_fine)
        extrapolated = (10.0 * fine - coarse) / 9.0      # measured within 1.4e-8 of the RHS
        assert np.max(np.abs(extrapolated - parts[name])) / scale < 1e-6, name


def test_paper_ode_refuses_what_is_not_the_literal_loop(paper):
    for overrides, match in (({'controller.controller': 'robust_adp'}, 'paper_adp'),
                             ({'vehicle.steer_max_rad': 0.6}, 'limits'),
                             ({'sim.noise_position_m': 0.01}, 'noise')):
        with pytest.raises(ValueError, match=match):
            paper_ode(paper.with_overrides(overrides))
    with pytest.raises(ValueError, match='start'):
        paper_ode(paper, 'nine')


def test_initial_filters_and_weights_as_written(paper):
    ode, q0 = paper_ode(paper, 'appended')
    x, e_mat, o_vec, w = ode.unpack(ode.initial_state(q0))
    assert np.array_equal(e_mat, np.eye(10)) and np.array_equal(o_vec, np.ones(10))
    assert w == pytest.approx(19.0 * np.array([1, 1, 1, 1, 1, 1, 5, 1, 5, 1]))
    assert x == pytest.approx([-0.8, -1.2, 4 * math.pi / 9, 0.0])


def test_short_paper_run_gives_a_rundata_with_metrics(paper):
    short = paper.with_overrides({'duration_s': 2.0})
    result = run_paper_ode(short, 'package', settings=SolverSettings('LSODA', 1e-6, 1e-8),
                           sample_rate_hz=100.0)
    data = result.data
    assert result.run.status == 'completed' and data.t_s[-1] == 2.0
    assert data.q.shape == (201, 4) and data.weights.shape == (201, 10)
    assert data.q[0] == pytest.approx([-0.8, -1.2, 4 * math.pi / 9, 0.0])
    assert result.metrics['errors']['e_x']['n'] == 201
    # the first command is Eq. 28 at q0 with Ŵ(0): thousands of m/s (R⁻¹ = 100)
    assert abs(data.cmd[0, 0]) > 1e3


def test_paper_yaml_leaves_q_and_r_to_each_formulation(paper):
    # `demo --scenario config/paper.yaml --controller robust_adp` used to run the robust
    # formulation with the paper's R = 0.01 I (gains 10x its own) and diverged at the slip
    # onset, while the reproduction reported the robust formulation with its own Q, R
    robust = paper.with_overrides({'controller.controller': 'robust_adp'})
    assert robust.controller_config().critic.q_diag == ()
    assert robust.controller_config().critic.r_diag == ()
    # paper_adp keeps Eq. 29's Q = I, R = 0.01 I as its defaults
    critic = PaperAdpController(paper.controller_config()).critic.config
    assert critic.q_diag == (1.0, 1.0, 1.0, 1.0) and critic.r_diag == (0.01, 0.01)
