"""The paper's literal method (Eq. 1–4, 16–29) as one continuous-time system (ROS-free).

Plant: Eq. 1–2 with the scenario's slip (``paper`` = the simulation section's D), ideal
actuators, no limits, perfect state. Controller: the literal ``paper_adp`` formulation —
e = q − q_d(t) (heading wrapped), g = J(q), f = −q̇_d, u = −½R⁻¹J(q)ᵀ∇φ(e)ᵀŴ (Eq. 28), the
Eq. 16–24 law with Eq. 29's parameters — integrated together with the plant by solve_ivp
(:mod:`adp_tracker.reproduction.critic_ode`), as the paper's Simulink model would.

Ŵ(0) has nine entries in Eq. 29 for ten basis terms; :data:`INITIAL_WEIGHTS` holds the two
simple readings and the paper's own "converged" weights as a third start. O(0) is written as
nine ones: all ten entries are 1 (the package's ``filter_init: paper``), E(0) = I.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import math
from types import MappingProxyType
from typing import Any

import numpy as np

from adp_tracker.analysis.metrics import LOST_CROSS_TRACK_M, compute_metrics, run_errors
from adp_tracker.controllers.adp_base import critic_config, initial_filters
from adp_tracker.controllers.api import FloatArray
from adp_tracker.controllers.critic import weight_labels
from adp_tracker.controllers.paper_adp import PAPER_Q_DIAG, PAPER_R_DIAG, PAPER_W0
from adp_tracker.core.angles import wrap_angle
from adp_tracker.core.rundata import RunData
from adp_tracker.path import ReferencePath
from adp_tracker.reproduction.critic_ode import (
    CriticOde,
    DivergenceLimits,
    OdeRun,
    SolverSettings,
)
from adp_tracker.runs.scenario import Scenario
from sim_node.slip import SlipConfig, disturbance

__all__ = ['HEADING_GUARD_RAD', 'INITIAL_WEIGHTS', 'PAPER_FINAL_WEIGHTS', 'STEER_GUARD_RAD',
           'PaperErrorSystem', 'PaperOdeResult', 'paper_ode', 'run_data', 'run_paper_ode']

#: the weights the paper reports as converged (Fig. 7), Eq. 30 order
PAPER_FINAL_WEIGHTS: tuple[float, ...] = (18.5, -1.3, -5.0, -5.9, 9.8, -16.3, 29.7, 51.3, 9.1,
                                          93.0)
#: starts of the weights: 'package' = the tenth entry a 1 among the off-diagonal terms
#: (PAPER_W0, what paper_adp runs); 'appended' = the nine entries as printed with a 1 appended,
#: 19·[1,1,1,1,1,1,5,1,5,1]; 'paper_final' = the paper's converged weights
INITIAL_WEIGHTS: Mapping[str, tuple[float, ...]] = MappingProxyType({
    'package': PAPER_W0,
    'appended': tuple(19.0 * np.array([1, 1, 1, 1, 1, 1, 5, 1, 5, 1], dtype=float)),
    'paper_final': PAPER_FINAL_WEIGHTS,
})
#: |δ| where the solve stops: tan δ (θ̇ = v tan δ / L) is singular at π/2 [rad]
STEER_GUARD_RAD = 1.5
#: |e_θ| where a solve with the wrapped heading error stops: just short of the jump at π [rad]
HEADING_GUARD_RAD = math.pi - 1.0e-3


class PaperErrorSystem:
    """Plant q = [x, y, θ, δ] (Eq. 1–2 + slip) and the literal error model (Eq. 25–27).

    ``plant_wheelbase_m`` is the robot's L, ``model_wheelbase_m`` the controller's (a
    deliberate mismatch is allowed); the loop stops at |δ| = ``steer_guard_rad``.
    ``wrap_heading``: e_θ = θ − θ_d as written in Eq. 25 (False, smooth) or wrapped into
    (−π, π] as the discrete ``paper_adp`` does (True); the two agree while |e_θ| < π, and the
    wrapped law jumps at ±π, where the solve stops (a solver cannot pass the jump when the law
    pushes into it from both sides: it chatters there).
    """

    n_plant = 4
    n_inputs = 2

    def __init__(self, reference: ReferencePath, slip: SlipConfig, plant_wheelbase_m: float,
                 model_wheelbase_m: float, steer_guard_rad: float = STEER_GUARD_RAD,
                 wrap_heading: bool = False) -> None:
        for name, value in (('plant_wheelbase_m', plant_wheelbase_m),
                            ('model_wheelbase_m', model_wheelbase_m)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name}: must be > 0, got {value}')
        if not (0.0 < steer_guard_rad < 0.5 * math.pi):
            raise ValueError(f'steer_guard_rad: must be in (0, pi/2), got {steer_guard_rad}')
        self.reference = reference
        self.slip = slip
        self._plant_l = plant_wheelbase_m
        self._model_l = model_wheelbase_m
        self.steer_guard_rad = steer_guard_rad
        self.wrap_heading = bool(wrap_heading)

    def breakpoints(self, t0_s: float, t1_s: float) -> list[float]:
        """Curvature joins of the reference, its start and end, slip segment ends [s]."""
        path = self.reference
        times = {path.t_start_s, path.t_end_s}
        times.update(path.sample_s(s0).t_s for s0, _, _ in path.curvature_pieces())
        for seg in self.slip.segments:
            times.update((seg.t0_s, seg.t1_s))
        return sorted(t for t in times if t0_s < t < t1_s)

    @staticmethod
    def _inside(t_s: float, interval_end_s: float) -> float:
        """A time just inside the interval: the left limit where t is at its end."""
        return min(t_s, interval_end_s - 1.0e-9 * max(1.0, abs(interval_end_s)))

    def reference_at(self, t_s: float, interval_end_s: float) -> tuple[FloatArray, FloatArray]:
        """(q_d, q̇_d) at ``t_s``; δ_d, θ̇_d, δ̇_d as their left limit at the interval's end."""
        ref = self.reference.sample(t_s)
        q_d, q_dot = ref.q.copy(), ref.q_dot.copy()
        t_in = self._inside(t_s, interval_end_s)
        if t_in != t_s:  # x, y, θ are continuous; δ_d and the rates jump with the curvature
            inner = self.reference.sample(t_in)
            q_d[3] = inner.q[3]
            q_dot[2:] = inner.q_dot[2:]
        return q_d, q_dot

    def error_model(self, t_s: float, x: FloatArray, interval_end_s: float
                    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(e, f, g): e = q − q_d (θ wrapped if so set), f = −q̇_d, g = J(q), the model's L."""
        q_d, q_dot = self.reference_at(t_s, interval_end_s)
        e = x - q_d
        if self.wrap_heading:
            e[2] = wrap_angle(float(e[2]))
        theta, delta = float(x[2]), float(x[3])
        g = np.zeros((4, 2))
        g[0, 0] = math.cos(theta)
        g[1, 0] = math.sin(theta)
        g[2, 0] = math.tan(delta) / self._model_l
        g[3, 1] = 1.0
        return e, -q_dot, g

    def plant_rate(self, t_s: float, x: FloatArray, u: FloatArray,
                   interval_end_s: float) -> FloatArray:
        """q̇ = J(q)u + K·D (Eq. 2), the slip segment of this interval."""
        theta, delta = float(x[2]), float(x[3])
        v, rate = float(u[0]), float(u[1])
        out = np.array((v * math.cos(theta), v * math.sin(theta),
                        v * math.tan(delta) / self._plant_l, rate))
        i = self.slip.segment_index(self._inside(t_s, interval_end_s))
        if i >= 0:
            seg = self.slip.segments[i]
            out += disturbance(seg.model, seg.amplitude_at(t_s), self.slip, theta, delta, v,
                               self._plant_l)
        return out

    def _margins(self, t_s: float, x: FloatArray, interval_end_s: float) -> tuple[float, float]:
        steer = self.steer_guard_rad - abs(float(x[3]))
        if not self.wrap_heading:
            return steer, math.inf
        q_d, _ = self.reference_at(t_s, interval_end_s)
        return steer, HEADING_GUARD_RAD - abs(wrap_angle(float(x[2] - q_d[2])))

    def guard(self, t_s: float, x: FloatArray, interval_end_s: float) -> float:
        """> 0 away from the tan δ singularity (and, wrapped, from the jump at e_θ = ±π)."""
        return min(self._margins(t_s, x, interval_end_s))

    def guard_reason(self, t_s: float, x: FloatArray, interval_end_s: float) -> str:
        """Which guard was reached."""
        steer, heading = self._margins(t_s, x, interval_end_s)
        if heading < steer:
            return (f'|e_θ| reached {HEADING_GUARD_RAD:.4f} rad (the wrapped law jumps at '
                    '±π)')
        return f'|δ| reached {self.steer_guard_rad:g} rad (tan δ singular at π/2)'


def _refuse_unless_literal(scenario: Scenario) -> None:
    """ValueError unless the scenario is the literal loop: paper_adp, ideal, unlimited, exact."""
    config = scenario.controller_config()
    if config.controller != 'paper_adp':
        raise ValueError(f'controller.controller: the continuous-time loop is the literal '
                         f'paper_adp, the scenario runs {config.controller!r}')
    if config.paper.apply_limits or not scenario.vehicle_config().limits.unlimited:
        raise ValueError('vehicle: the continuous-time loop has no actuator limits (the '
                         "paper's); set them to .inf and controller.paper.apply_limits false")
    sim = scenario.sim_config()
    noise = sim.odometry_noise
    if noise.position_sigma != 0.0 or noise.heading_sigma != 0.0:
        raise ValueError(f'sim.noise_*: the continuous-time loop has perfect odometry; the '
                         f'{noise.model} noise of the scenario is not zero')
    if sim.steer_lag_s != 0.0 or sim.speed_lag_s != 0.0 or sim.steer_gain != 1.0:
        raise ValueError('sim.steer_lag_s/speed_lag_s/steer_gain: the continuous-time loop '
                         'has ideal actuators (0, 0, 1)')


def paper_ode(scenario: Scenario, start: str = 'package', wrap_heading: bool = False,
              steer_guard_rad: float = STEER_GUARD_RAD) -> tuple[CriticOde, FloatArray]:
    """The literal closed loop of ``scenario`` as a :class:`CriticOde`, and q(0).

    ``start`` picks Ŵ(0) from :data:`INITIAL_WEIGHTS` ('package' honours the scenario's
    ``controller.critic.w0`` when set); ``wrap_heading`` see :class:`PaperErrorSystem`.
    ValueError (one line, naming the setting) if the scenario is not the literal loop:
    another controller, limits, noise or actuator lags.
    """
    if start not in INITIAL_WEIGHTS:
        raise ValueError(f'start: must be one of {tuple(INITIAL_WEIGHTS)}, got {start!r}')
    _refuse_unless_literal(scenario)
    config = scenario.controller_config()
    settings = config.critic
    w0 = settings.w0 if (start == 'package' and settings.w0) else INITIAL_WEIGHTS[start]
    e0, o0 = initial_filters(settings.filter_init, paper_by_default=True)
    cfg = critic_config(settings, PAPER_Q_DIAG, PAPER_R_DIAG)
    k = cfg.n_weights
    system = PaperErrorSystem(scenario.reference(), scenario.sim_config().slip,
                              scenario.vehicle['wheelbase_m'], config.model.wheelbase_m,
                              steer_guard_rad, wrap_heading)
    ode = CriticOde(system, cfg, np.array(w0, dtype=float),
                    np.zeros((k, k)) if e0 is None else e0, np.zeros(k) if o0 is None else o0,
                    adapting=settings.adaptation_enabled)
    return ode, np.array(scenario.sim_config().initial_state, dtype=float)


def run_data(ode: CriticOde, run: OdeRun, rate_hz: float, source: str) -> RunData:
    """The dense solution sampled at ``rate_hz`` [Hz] (and at its end) as a RunData."""
    if not (math.isfinite(rate_hz) and rate_hz > 0.0):
        raise ValueError(f'rate_hz: must be > 0, got {rate_hz}')
    t0 = run.pieces[0][0] if run.pieces else run.t_end_s
    t = np.arange(t0, run.t_end_s, 1.0 / rate_hz)
    t = np.append(t, run.t_end_s) if (t.size == 0 or t[-1] < run.t_end_s) else t
    y = run.states(t) if run.pieces else run.y_end[:, None]
    s = ode.slices
    cmd = np.array([ode.policy(float(ti), y[:, i], run.pieces[run.piece_index(float(ti))][1]
                               if run.pieces else run.t_end_s)
                    for i, ti in enumerate(t)])
    system = ode.system
    slip = system.slip if isinstance(system, PaperErrorSystem) else None
    path = system.reference if isinstance(system, PaperErrorSystem) else None
    active = np.array([slip.active(float(ti)) for ti in t]) if slip else np.zeros(t.size, bool)
    warnings = () if run.status == 'completed' else (
        f'solve ended at t = {run.t_end_s:.6g} s ({run.status}): {run.reason}',)
    return RunData(t_s=t, q=y[s['x']].T, path=path, slip_t_s=t, slip_active=active,
                   weights_t_s=t, weights=y[s['W']].T,
                   weight_labels=weight_labels(ode.config.n_states), cmd_t_s=t, cmd=cmd,
                   source=source, t0_s=t0, warnings=warnings)


@dataclass(frozen=True)
class PaperOdeResult:
    """One literal continuous-time run: the solve, its RunData, errors, metrics, the verdict.

    ``lost_at_s``: first time at or after the slip onset with |cross-track| above
    ``adp_tracker.analysis.metrics.LOST_CROSS_TRACK_M`` (None: never); ``tracked``: the solve
    reached the end and was never lost.
    """

    start: str
    wrap_heading: bool
    run: OdeRun
    data: RunData
    errors: dict[str, FloatArray]
    metrics: dict[str, Any]
    lost_at_s: float | None

    @property
    def tracked(self) -> bool:
        """Completed and never lost."""
        return self.run.status == 'completed' and self.lost_at_s is None

    def weights_at(self, t_s: float) -> FloatArray:
        """Ŵ at ``t_s`` (clamped into the solved interval)."""
        t = self.data.weights_t_s
        i = int(np.clip(np.searchsorted(t, t_s), 0, t.size - 1))
        return np.asarray(self.data.weights[i], dtype=float)

    def outcome(self) -> str:
        """One line: tracked / lost at / where and why the solve stopped."""
        lost = (f'lost (|cross-track| > 1 m) at t = {self.lost_at_s:.2f} s'
                if self.lost_at_s is not None else 'never lost')
        if self.run.status == 'completed':
            return f'{"tracked" if self.tracked else "not tracked"}: {lost}; solved to the end'
        return f'not tracked: {lost}; solve stopped ({self.run.status}): {self.run.reason}'


def run_paper_ode(scenario: Scenario, start: str = 'package', wrap_heading: bool = False,
                  settings: SolverSettings | None = None,
                  limits: DivergenceLimits | None = None,
                  sample_rate_hz: float = 1000.0) -> PaperOdeResult:
    """Solve the literal loop of ``scenario`` from Ŵ(0) = ``start`` over its duration."""
    settings = settings or SolverSettings()
    ode, q0 = paper_ode(scenario, start, wrap_heading)
    run = ode.solve(q0, 0.0, scenario.duration_s, settings, limits)
    heading = 'wrapped' if wrap_heading else 'unwrapped'
    data = run_data(ode, run, sample_rate_hz,
                    f'ode:{scenario.name} ({start} Ŵ(0), e_θ {heading}, {settings.label})')
    errors = run_errors(data)
    metrics = compute_metrics(data, scenario.windows, errors)
    onset = scenario.sim_config().slip.onset_s
    cross = errors.get('cross_track', np.zeros(0))
    off = np.flatnonzero((data.t_s >= onset) & ~(np.abs(cross) <= LOST_CROSS_TRACK_M))
    lost = float(data.t_s[off[0]]) if off.size else None
    return PaperOdeResult(start, wrap_heading, run, data, errors, metrics, lost)
