"""A critic-driven closed loop as ONE continuous-time system, integrated by solve_ivp (ROS-free).

The discrete controllers step the critic's law (Eq. 16–24) once per control period with A, B
held (``adp_tracker.controllers.critic``). Here the plant, the filters and the weights are one
ODE, as a Simulink model integrates them:

    ẋ = plant(t, x, u)                         (the true plant, slip included)
    e = e(t, x),   model ė = f(t, x) + g(t, x)·u   (the controller's model of the error rate)
    u = −½R⁻¹gᵀ∇φ(e)ᵀŴ                         (Eq. 14/28)
    A = −γφ(e) + ∇φ(e)(f + g u),  B = γ_z²(e) + eᵀQe + uᵀRu   (Eq. 16–17)
    Ė = −ηE + AAᵀ,   Ȯ = −ηO + AB,   Ŵ̇ = −ξ(EŴ + O)           (Eq. 19–24)

State layout y = [x (n_plant), E (the k(k+1)/2 entries of its upper triangle, row-major: E is
symmetric and so is AAᵀ, so the triangle is the whole matrix), O (k), Ŵ (k)].

The right-hand side can be discontinuous at known times (a reference whose curvature jumps, a
slip switched on): :class:`ErrorSystem` names them, and the solve runs one ``solve_ivp`` per
smooth interval, each evaluating the discontinuous inputs as their left limit at the interval's
end. Terminal events stop it on divergence (error or weight norm beyond a limit, or the
system's own guard) and on a step / wall-time budget (a stiff solver on a diverging system can
crawl), and say which.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
import math
import time
from typing import Any, Protocol

import numpy as np
from scipy.integrate import solve_ivp

from adp_tracker.controllers.api import FloatArray
from adp_tracker.controllers.critic import Critic, CriticConfig, basis_pairs

__all__ = ['METHODS', 'STATUSES', 'BudgetExceededError', 'CriticOde', 'DivergenceLimits',
           'ErrorSystem', 'OdeRun', 'SolverSettings']

#: the stiff solvers of solve_ivp this accepts (implicit; Radau and BDF use the Jacobian)
METHODS = ('Radau', 'LSODA', 'BDF')
#: how a solve ended: reached the end, hit a divergence limit, ran out of budget, solver failed
STATUSES = ('completed', 'diverged', 'budget', 'failed')


class ErrorSystem(Protocol):
    """The plant and the controller's error model that a :class:`CriticOde` closes the loop on.

    ``interval_end_s`` is the end of the smooth interval being integrated: quantities that jump
    at a breakpoint are evaluated as their left limit there (the value inside the interval).
    """

    #: plant state size and number of inputs
    n_plant: int
    n_inputs: int

    def breakpoints(self, t0_s: float, t1_s: float) -> list[float]:
        """Times in (t0_s, t1_s) where the right-hand side may jump [s]."""
        ...

    def error_model(self, t_s: float, x: FloatArray, interval_end_s: float
                    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(e (n,), f (n,), g (n, m)): the error and its model rate ė = f + g·u."""
        ...

    def plant_rate(self, t_s: float, x: FloatArray, u: FloatArray,
                   interval_end_s: float) -> FloatArray:
        """ẋ of the true plant under input ``u`` (disturbances included)."""
        ...

    def guard(self, t_s: float, x: FloatArray, interval_end_s: float) -> float:
        """> 0 while the loop is meaningful (e.g. away from a model singularity)."""
        ...

    def guard_reason(self, t_s: float, x: FloatArray, interval_end_s: float) -> str:
        """What the guard crossing at (t, x) means, for the report."""
        ...


@dataclass(frozen=True)
class SolverSettings:
    """solve_ivp's method and tolerances, and the budget of one solve.

    ``atol`` applies to every state entry; ``max_steps`` (accepted steps) and ``max_wall_s``
    [s] stop a solve that crawls (reported as status 'budget').
    """

    method: str = 'Radau'
    rtol: float = 1.0e-8
    atol: float = 1.0e-10
    max_steps: int = 1_000_000
    max_wall_s: float = 300.0

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f'method: must be one of {METHODS}, got {self.method!r}')
        if not (1.0e-13 <= self.rtol <= 1.0e-2):
            raise ValueError(f'rtol: must be in [1e-13, 1e-2], got {self.rtol}')
        if not (math.isfinite(self.atol) and self.atol > 0.0):
            raise ValueError(f'atol: must be finite and > 0, got {self.atol}')
        if isinstance(self.max_steps, bool) or not isinstance(self.max_steps, int) \
                or self.max_steps < 1:
            raise ValueError(f'max_steps: must be an integer >= 1, got {self.max_steps!r}')
        if not (math.isfinite(self.max_wall_s) and self.max_wall_s > 0.0):
            raise ValueError(f'max_wall_s: must be finite and > 0, got {self.max_wall_s}')

    @property
    def label(self) -> str:
        """'Radau rtol 1e-08 atol 1e-10'."""
        return f'{self.method} rtol {self.rtol:.0e} atol {self.atol:.0e}'


@dataclass(frozen=True)
class DivergenceLimits:
    """When a solve counts as diverged: ‖e‖∞ [error units: m, rad] or ‖Ŵ‖₂ beyond these."""

    error_norm: float = 1.0e3
    weight_norm: float = 1.0e4

    def __post_init__(self) -> None:
        for name in ('error_norm', 'weight_norm'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name}: must be finite and > 0, got {value}')


class BudgetExceededError(RuntimeError):
    """The right-hand side was evaluated past the budget (a solver stuck without a step)."""


@dataclass
class _Budget:
    """Terminal pseudo-event: +1 within the step and wall budget, then t_spent − t.

    solve_ivp calls each event once per accepted step (and again while locating a sign
    change), so the calls count the steps. Once spent the value depends on t only and is 0
    at the time it ran out, so the root search lands there. :meth:`check` stops a solver that
    evaluates the right-hand side without accepting steps (every ``CHECK_EVERY`` calls).
    """

    CHECK_EVERY = 2000

    max_steps: int
    max_wall_s: float
    t_start: float = field(default_factory=time.perf_counter)
    calls: int = 0
    evaluations: int = 0
    reason: str = ''
    t_spent_s: float = math.inf

    def __call__(self, t_s: float, y: FloatArray, interval_end_s: float) -> float:
        if not self.reason:
            self.calls += 1
            if self.calls > self.max_steps:
                self.reason = f'step budget of {self.max_steps} steps used up'
            elif self.wall_s > self.max_wall_s:
                self.reason = f'wall-time budget of {self.max_wall_s:g} s used up'
            if self.reason:
                self.t_spent_s = t_s
        return 1.0 if not self.reason else self.t_spent_s - t_s

    @property
    def wall_s(self) -> float:
        """Wall time since the solve started [s]."""
        return time.perf_counter() - self.t_start

    def check(self) -> None:
        """BudgetExceededError once far past the wall budget (the solver is not stepping)."""
        self.evaluations += 1
        if self.evaluations % self.CHECK_EVERY == 0 and self.wall_s > 1.1 * self.max_wall_s:
            raise BudgetExceededError(f'wall-time budget of {self.max_wall_s:g} s used up '
                                      'without an accepted step')


@dataclass
class OdeRun:
    """One solve: where it ended and why, the solver's counters, the dense solution.

    ``pieces`` are (t_start, t_end, OdeSolution) of the smooth intervals in time order;
    :meth:`states` evaluates them. ``status`` is one of :data:`STATUSES`.
    """

    settings: SolverSettings
    status: str
    reason: str
    t_end_s: float
    y_end: FloatArray
    pieces: list[tuple[float, float, Any]]
    nfev: int = 0
    njev: int = 0
    nlu: int = 0
    n_steps: int = 0
    wall_s: float = 0.0

    def piece_index(self, t_s: float) -> int:
        """The piece holding ``t_s`` (the later one at a shared end: right-continuous)."""
        for i, (t0, t1, _) in enumerate(self.pieces):
            if t0 <= t_s < t1:
                return i
        return len(self.pieces) - 1

    def states(self, t_s: FloatArray) -> FloatArray:
        """States at the times ``t_s`` (in [0, t_end_s]) from the dense outputs: (len(y), N)."""
        t_s = np.asarray(t_s, dtype=float).reshape(-1)
        out = np.full((self.y_end.size, t_s.size), np.nan)
        last = len(self.pieces) - 1
        for i, (t0, t1, sol) in enumerate(self.pieces):
            sel = (t_s >= t0) & ((t_s < t1) | (i == last) & (t_s <= t1))
            if np.any(sel):
                out[:, sel] = sol(t_s[sel])
        return out


class CriticOde:
    """The closed loop of a critic and an :class:`ErrorSystem` as one ODE (module docstring).

    ``w0`` (k,), ``e0`` (k, k, symmetric), ``o0`` (k,) are Ŵ(0), E(0), O(0); with
    ``adapting`` False the weights stay at ``w0`` (E and O still integrate).
    """

    def __init__(self, system: ErrorSystem, config: CriticConfig, w0: FloatArray,
                 e0: FloatArray, o0: FloatArray, adapting: bool = True) -> None:
        self.system = system
        self.config = config
        k, n = config.n_weights, config.n_states
        # a Critic validates the shapes and holds the B of Eq. 17 (target) and A (regressor)
        self._critic = Critic(config, w0, e0, o0)
        self._w0 = self._critic.warm_start
        self._e0 = np.array(e0, dtype=float)
        if not np.allclose(self._e0, self._e0.T):
            raise ValueError('e0: must be symmetric')
        self._o0 = np.array(o0, dtype=float)
        self.adapting = bool(adapting)
        self._upper = np.triu_indices(k)
        full = np.zeros((k, k), dtype=np.intp)
        full[self._upper] = np.arange(self._upper[0].size)
        self._full_index = np.triu(full) + np.triu(full, 1).T
        i_idx, j_idx = basis_pairs(n)
        self._flat_ij, self._flat_ji = i_idx * n + j_idx, j_idx * n + i_idx
        self._r = np.asarray(config.r_diag, dtype=float)
        n_plant = system.n_plant
        n_upper = self._upper[0].size
        self.slices = {'x': slice(0, n_plant), 'E': slice(n_plant, n_plant + n_upper),
                       'O': slice(n_plant + n_upper, n_plant + n_upper + k),
                       'W': slice(n_plant + n_upper + k, n_plant + n_upper + 2 * k)}
        self.n_y = n_plant + n_upper + 2 * k

    # ----------------------------------------------------------------- layout
    def initial_state(self, x0: FloatArray) -> FloatArray:
        """y(0) from the plant's x0 and the initial filters and weights."""
        x0 = np.asarray(x0, dtype=float)
        if x0.shape != (self.system.n_plant,) or not np.all(np.isfinite(x0)):
            raise ValueError(f'x0: need {self.system.n_plant} finite values, got {x0!r}')
        return np.concatenate([x0, self._e0[self._upper], self._o0, self._w0])

    def unpack(self, y: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """(x, E (k, k), O, Ŵ) of a state vector."""
        s = self.slices
        return y[s['x']], y[s['E']][self._full_index], y[s['O']], y[s['W']]

    # ----------------------------------------------------------------- the loop
    def parts(self, t_s: float, y: FloatArray, interval_end_s: float) -> dict[str, Any]:
        """Every quantity of the right-hand side at (t, y): e, f, g, u, A, B, and ẏ's blocks."""
        x, e_mat, o_vec, w = self.unpack(y)
        e, f, g = self.system.error_model(t_s, x, interval_end_s)
        u = self._control(w, e, g)
        e_dot = f + g @ u
        a = self._critic.regressor(e, e_dot)
        b = self._critic.target(e, u)
        cfg = self.config
        if cfg.normalization == 'error_norm':   # as Critic.update does
            scale = 1.0 / (float(np.dot(e, e)) + cfg.normalization_floor_m ** 2)
            a, b = a * scale, b * scale
        eta = cfg.eta
        e_rate = -eta * y[self.slices['E']] + a[self._upper[0]] * a[self._upper[1]]
        o_rate = -eta * o_vec + a * b
        w_rate = -cfg.xi * (e_mat @ w + o_vec) if self.adapting else np.zeros_like(w)
        x_rate = self.system.plant_rate(t_s, x, u, interval_end_s)
        return {'e': e, 'f': f, 'g': g, 'u': u, 'e_dot_model': e_dot, 'A': a, 'B': b,
                'x_rate': x_rate, 'E_rate': e_rate, 'O_rate': o_rate, 'W_rate': w_rate}

    def rhs(self, t_s: float, y: FloatArray, interval_end_s: float) -> FloatArray:
        """ẏ at (t, y)."""
        p = self.parts(t_s, y, interval_end_s)
        return np.concatenate([p['x_rate'], p['E_rate'], p['O_rate'], p['W_rate']])

    def _control(self, w: FloatArray, e: FloatArray, g: FloatArray) -> FloatArray:
        """The input −½R⁻¹gᵀ∇φ(e)ᵀŴ, with ∇φᵀŴ = M e (M_ii = 2W_ii, M_ij = M_ji = W_ij)."""
        n = self.config.n_states
        m = np.zeros(n * n)
        m[self._flat_ij] = w
        m[self._flat_ji] += w
        return np.asarray(-0.5 * (g.T @ (m.reshape(n, n) @ e)) / self._r, dtype=float)

    def policy(self, t_s: float, y: FloatArray, interval_end_s: float) -> FloatArray:
        """The input u of Eq. 28 at (t, y)."""
        x, _, _, w = self.unpack(y)
        e, _, g = self.system.error_model(t_s, x, interval_end_s)
        return self._control(w, e, g)

    # ----------------------------------------------------------------- solving
    def _events(self, limits: DivergenceLimits,
                budget: _Budget) -> list[Callable[[float, FloatArray, float], float]]:
        s = self.slices

        def error_norm(t: float, y: FloatArray, interval_end_s: float) -> float:
            e, _, _ = self.system.error_model(t, y[s['x']], interval_end_s)
            return limits.error_norm - float(np.max(np.abs(e)))

        def weight_norm(t: float, y: FloatArray, interval_end_s: float) -> float:
            return limits.weight_norm - float(np.linalg.norm(y[s['W']]))

        def guard(t: float, y: FloatArray, interval_end_s: float) -> float:
            return self.system.guard(t, y[s['x']], interval_end_s)

        events: list[Callable[[float, FloatArray, float], float]] = [
            error_norm, weight_norm, guard, budget]
        for event in events:
            event.terminal = True  # type: ignore[attr-defined]
            event.direction = -1.0  # type: ignore[attr-defined]
        return events

    def solve(self, x0: FloatArray, t0_s: float, t1_s: float,
              settings: SolverSettings | None = None,
              limits: DivergenceLimits | None = None) -> OdeRun:
        """Integrate from ``x0`` at ``t0_s`` to ``t1_s`` [s], one solve_ivp per smooth interval."""
        settings = settings or SolverSettings()
        limits = limits or DivergenceLimits()
        if not (math.isfinite(t0_s) and math.isfinite(t1_s) and t1_s > t0_s):
            raise ValueError(f't_span: need finite t0 < t1, got ({t0_s}, {t1_s})')
        y = self.initial_state(x0)
        cuts = sorted(t for t in set(self.system.breakpoints(t0_s, t1_s)) if t0_s < t < t1_s)
        bounds = [t0_s, *cuts, t1_s]
        budget = _Budget(settings.max_steps, settings.max_wall_s)
        run = OdeRun(settings, 'completed', '', t0_s, y, [])
        names = (f'‖e‖∞ above {limits.error_norm:g}', f'‖Ŵ‖ above {limits.weight_norm:g}')
        events = self._events(limits, budget)

        def fun(t: float, y: FloatArray, interval_end_s: float) -> FloatArray:
            budget.check()
            return self.rhs(t, y, interval_end_s)

        for ta, tb in zip(bounds[:-1], bounds[1:], strict=True):
            try:
                sol = solve_ivp(fun, (ta, tb), y, method=settings.method,
                                rtol=settings.rtol, atol=settings.atol, dense_output=True,
                                events=events, args=(tb,))
            except BudgetExceededError as exc:
                run.status, run.reason = 'budget', f'{exc} (in the interval from {ta:.6g} s)'
                break
            except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
                run.status, run.reason = 'failed', f'{type(exc).__name__}: {exc}'
                break
            run.nfev += int(sol.nfev)
            run.njev += int(sol.njev)
            run.nlu += int(sol.nlu)
            run.n_steps += int(sol.t.size - 1)
            if sol.t.size > 1 and sol.sol is not None:
                run.pieces.append((ta, float(sol.t[-1]), sol.sol))
            y = sol.y[:, -1]
            run.t_end_s, run.y_end = float(sol.t[-1]), y
            if sol.status == 1:   # a terminal event
                hit = next(i for i, te in enumerate(sol.t_events) if te.size)
                t_hit = float(sol.t_events[hit][0])
                if hit == len(events) - 1:
                    run.status, run.reason = 'budget', f'{budget.reason} at t = {t_hit:.6g} s'
                else:
                    what = names[hit] if hit < len(names) else self.system.guard_reason(
                        t_hit, y[self.slices['x']], tb)
                    run.status, run.reason = 'diverged', f'{what} at t = {t_hit:.6g} s'
                break
            if sol.status != 0 or not np.all(np.isfinite(y)):
                run.status, run.reason = 'failed', str(sol.message)
                break
        run.wall_s = budget.wall_s
        return run
