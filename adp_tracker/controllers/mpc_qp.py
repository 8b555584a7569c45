"""The sparse QP of the LTV model predictive controller, solved by OSQP (ROS-free).

Deviations from a nominal trajectory (x̄_k, ū_k) are the variables, w = [δx_1 … δx_N,
δu_0 … δu_{N−1}] (δx_0 = 0: the nominal starts at the measured state)::

    min  Σ_k ½·(δx_k + x̄_k − x_ref,k)ᵀ Q_k (…) + ½·(δu_k + ū_k − u_ref,k)ᵀ R (…)
    s.t. δx_{k+1} = A_k δx_k + B_k δu_k,   u_min ≤ ū + δu ≤ u_max,   |δ̄_k + δδ_k| ≤ δ_max

(Q_N = terminal weight · Q). The sparsity pattern is built once; each solve only updates the
dynamics entries, the linear cost and the bounds, and warm-starts from the last solution.
OSQP is an optional dependency, imported when a :class:`LtvQp` is made.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import import_module
import math
from typing import Any

import numpy as np
import scipy.sparse

from adp_tracker.controllers.api import FloatArray

__all__ = ['N_INPUTS', 'N_STATES', 'LtvQp', 'QpResult', 'load_osqp']

N_STATES = 4   # [along-track, cross-track, heading, steering]
N_INPUTS = 2   # [speed, steering rate]
#: OSQP statuses whose solution is used (the command is clipped to the limits anyway)
_USABLE = ('solved', 'solved inaccurate')
#: ± this stands for an infinite bound (OSQP's own infinity is 1e30)
_BIG = 1.0e20


def load_osqp() -> Any:
    """The ``osqp`` module; ImportError with the pip line when it is not installed."""
    try:
        return import_module('osqp')
    except ImportError as exc:
        raise ImportError('controller mpc needs the OSQP solver: pip install osqp==1.1.3'
                          ) from exc


@dataclass(frozen=True)
class QpResult:
    """One solve: whether its solution is usable, OSQP's status, the deviations found.

    ``du`` (N, 2) and ``dx`` (N, 4: δx_1 … δx_N) are NaN when not ``ok``; ``solve_s`` is
    OSQP's own run time [s].
    """

    ok: bool
    status: str
    du: FloatArray
    dx: FloatArray
    iterations: int = 0
    solve_s: float = 0.0


class LtvQp:
    """The horizon's QP for ``n_steps`` stages; :meth:`solve` with this step's data."""

    def __init__(self, n_steps: int, q_diag: tuple[float, ...], r_diag: tuple[float, ...],
                 terminal_weight: float, max_iterations: int, time_limit_s: float) -> None:
        """``time_limit_s`` 0 = no time limit; ImportError when OSQP is missing."""
        osqp = load_osqp()
        if n_steps < 1:
            raise ValueError(f'n_steps: must be >= 1, got {n_steps}')
        n, nx, nu = n_steps, N_STATES, N_INPUTS
        self.n_steps = n
        self._n_x = n * nx                       # δx variables come first
        q = np.asarray(q_diag, dtype=float)
        r = np.asarray(r_diag, dtype=float)
        self._q_stage = np.tile(q, (n, 1))
        self._q_stage[-1] *= terminal_weight
        self._r_stage = np.tile(r, (n, 1))
        p_diag = np.concatenate([self._q_stage.ravel(), self._r_stage.ravel()])
        # a tiny floor keeps P positive definite when a weight is 0 (a free state)
        p_mat = scipy.sparse.diags(np.maximum(p_diag, 1e-9), format='csc')
        rows, cols = self._pattern()
        ids = np.arange(1, len(rows) + 1, dtype=float)
        a_mat = scipy.sparse.csc_matrix((ids, (rows, cols)), shape=(7 * n, self._n_x + n * nu))
        a_mat.sort_indices()
        #: for each position of the CSC data, the entry (in :meth:`_values` order) it holds
        self._order = a_mat.data.astype(np.int64) - 1
        a_mat.data = self._values(np.tile(np.eye(nx), (n, 1, 1)), np.zeros((n, nx, nu)))
        self._lower = np.zeros(7 * n)
        self._upper = np.zeros(7 * n)
        self._solver = osqp.OSQP()
        self._solver.setup(p_mat, np.zeros(p_mat.shape[0]), a_mat, self._lower, self._upper,
                           verbose=False, polishing=False, warm_starting=True,
                           eps_abs=1e-4, eps_rel=1e-4, max_iter=int(max_iterations),
                           time_limit=float(time_limit_s) if time_limit_s > 0.0 else 1e10,
                           check_termination=5)

    def _pattern(self) -> tuple[FloatArray, FloatArray]:
        """(rows, cols) of the constraint entries in :meth:`_values` order."""
        n, nx, nu, n_x = self.n_steps, N_STATES, N_INPUTS, self._n_x
        k, i, j = np.meshgrid(np.arange(1, n), np.arange(nx), np.arange(nx), indexing='ij')
        a_rows, a_cols = nx * k + i, nx * (k - 1) + j               # −A_k δx_k, k ≥ 1
        k, i, j = np.meshgrid(np.arange(n), np.arange(nx), np.arange(nu), indexing='ij')
        b_rows, b_cols = nx * k + i, n_x + nu * k + j               # −B_k δu_k
        eye_x = np.arange(n_x)                                      # δx_{k+1}
        u_rows = nx * n + np.arange(n * nu)                         # input bounds
        s_rows = (nx + nu) * n + np.arange(n)                       # steering bounds
        rows = np.concatenate([eye_x, a_rows.ravel(), b_rows.ravel(), u_rows, s_rows])
        cols = np.concatenate([eye_x, a_cols.ravel(), b_cols.ravel(), n_x + np.arange(n * nu),
                               nx * np.arange(n) + 3])
        return rows.astype(float), cols.astype(float)

    def _values(self, a_blocks: FloatArray, b_blocks: FloatArray) -> FloatArray:
        """The constraint matrix data (CSC order) for these A_k (N, 4, 4), B_k (N, 4, 2)."""
        n = self.n_steps
        values = np.concatenate([np.ones(self._n_x), -a_blocks[1:].ravel(), -b_blocks.ravel(),
                                 np.ones(n * N_INPUTS + n)])
        return np.asarray(values[self._order], dtype=float)

    def solve(self, a_blocks: FloatArray, b_blocks: FloatArray, x_err: FloatArray,
              u_err: FloatArray, u_bounds: tuple[FloatArray, FloatArray],
              steer_bounds: tuple[FloatArray, FloatArray]) -> QpResult:
        """Solve for the deviations; never raises on a solver failure (``ok`` False).

        ``x_err`` (N, 4) = x̄_k − x_ref,k for k = 1 … N; ``u_err`` (N, 2) = ū_k − u_ref,k;
        ``u_bounds`` (lower, upper) (N, 2) of δu; ``steer_bounds`` (lower, upper) (N,) of
        δδ_k, k = 1 … N.
        """
        n, nx = self.n_steps, N_STATES
        q_lin = np.concatenate([(self._q_stage * x_err).ravel(),
                                (self._r_stage * u_err).ravel()])
        lo, hi = self._lower, self._upper
        lo[nx * n:] = np.concatenate([u_bounds[0].ravel(), steer_bounds[0]])
        hi[nx * n:] = np.concatenate([u_bounds[1].ravel(), steer_bounds[1]])
        np.clip(lo, -_BIG, _BIG, out=lo)
        np.clip(hi, -_BIG, _BIG, out=hi)
        values = self._values(a_blocks, b_blocks)
        nan = np.full((n, nx), math.nan)
        if not (np.all(np.isfinite(values)) and np.all(np.isfinite(q_lin))
                and not np.any(np.isnan(lo)) and not np.any(np.isnan(hi))):
            return QpResult(False, 'non-finite data', nan[:, :N_INPUTS], nan)
        try:
            self._solver.update(q=q_lin, l=lo, u=hi, Ax=values)
            result = self._solver.solve(raise_error=False)
        except (ValueError, ArithmeticError, RuntimeError) as exc:  # the wrapper's errors
            return QpResult(False, f'solver error: {exc}', nan[:, :N_INPUTS], nan)
        info = result.info
        status = str(info.status)
        w = np.asarray(result.x, dtype=float)
        ok = status in _USABLE and w.shape == (self._n_x + n * N_INPUTS,) and bool(
            np.all(np.isfinite(w)))
        if not ok:
            return QpResult(False, status, nan[:, :N_INPUTS], nan, int(info.iter),
                            float(info.run_time))
        return QpResult(True, status, w[self._n_x:].reshape(n, N_INPUTS),
                        w[:self._n_x].reshape(n, nx), int(info.iter), float(info.run_time))
