"""Restarts inside one bag (the simulator or the robot restarted while recording): find, split.

A restart shows in the state samples taken in the order they were recorded
(:attr:`adp_tracker.bag.reader.RawBag.order`):

- **time going back**: a stamp more than :data:`TIME_BACK_S` before the latest one of the
  current run (the controller node's rule; smaller steps back are out-of-order messages);
- **a jump beyond physics**: the position moves farther than ``max_speed_m_s`` · Δt +
  :data:`JUMP_MARGIN_M` between two samples, by at least ``restart_jump_m``
  (:data:`RESTART_JUMP_M`: a robot put back to a start pose, not a localization correction),
  and does not come back within :data:`MIN_RUN_SAMPLES` samples. An excursion that comes back
  (a later sample near the old track and far from the jumped one) is an outlier, and a
  smaller jump a discontinuity: both are kept in the run and reported, not restarts.

Every other message goes to the run it was recorded in: before the last state sample of the
old run → old run, after the first of the new → new run; one recorded in between (e.g. the
new reference path, published before the restarted simulator's first odometry) goes to the
run whose boundary sample is closer in log time. So a new path belongs to the run it starts;
inside a run a new path is a replan (applied from its time on), not a restart.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np

__all__ = ['DEFAULT_MAX_SPEED_M_S', 'JUMP_MARGIN_M', 'MIN_RUN_SAMPLES', 'RESTART_JUMP_M',
           'TIME_BACK_S', 'Restart', 'RunSplit', 'find_restarts']

TIME_BACK_S: Final = 1.0
"""A state stamp this much [s] before the run's latest is a restart (as the controller node)."""
JUMP_MARGIN_M: Final = 0.1
"""Position noise allowed on top of ``max_speed · Δt`` between two samples [m]."""
DEFAULT_MAX_SPEED_M_S: Final = 2.0
"""Fastest plausible robot speed for the jump test [m/s] (``analyze --max-speed``)."""
MIN_RUN_SAMPLES: Final = 5
"""A jump that returns within this many samples is an outlier, not a restart."""
RESTART_JUMP_M: Final = 0.5
"""A jump beyond physics of at least this [m] is a restart (``analyze --restart-jump``)."""


@dataclass(frozen=True)
class Restart:
    """One restart: the state stamps around it [s], why, and where it is in the recording."""

    t_before_s: float
    t_after_s: float
    reason: str
    last_seq: int       # reading position of the old run's last state sample
    first_seq: int      # … of the new run's first
    last_log_ns: int    # their log times [ns]
    first_log_ns: int

    def describe(self) -> str:
        """One line for the report."""
        return f'restart between t = {self.t_before_s:.3f} s and t = {self.t_after_s:.3f} s ' \
               f'({self.reason})'


@dataclass(frozen=True)
class RunSplit:
    """The restarts found (in recording order) and notes on outliers that were not split."""

    restarts: tuple[Restart, ...] = ()
    notes: tuple[str, ...] = ()

    @property
    def n_runs(self) -> int:
        """Number of runs in the bag."""
        return len(self.restarts) + 1

    def assign(self, seq: np.ndarray, log_ns: np.ndarray) -> np.ndarray:
        """Run index (0-based) of messages at reading positions ``seq`` with ``log_ns``."""
        seq = np.asarray(seq, dtype=np.int64)
        log = np.asarray(log_ns, dtype=np.int64)
        run = np.zeros(seq.size, dtype=int)
        for r in self.restarts:
            between = (seq > r.last_seq) & (seq < r.first_seq)
            nearer_new = np.abs(log - r.first_log_ns) < np.abs(log - r.last_log_ns)
            run += (seq >= r.first_seq) | (between & nearer_new)
        return run


def _time_back_starts(t_s: np.ndarray) -> list[int]:
    """Indices starting a new run because the stamp went back more than TIME_BACK_S."""
    starts: list[int] = []
    latest = float(t_s[0])
    for i, t in enumerate(t_s.tolist()):
        if t < latest - TIME_BACK_S:
            starts.append(i)
            latest = t
        elif t > latest:
            latest = t
    return starts


class _JumpScan:
    """Jumps beyond physics in one segment of samples (see the module docstring)."""

    def __init__(self, t_s: np.ndarray, x: np.ndarray, y: np.ndarray, max_speed_m_s: float,
                 margin_m: float, restart_jump_m: float) -> None:
        self.t, self.x, self.y = t_s, x, y
        self.speed, self.margin, self.restart_jump = max_speed_m_s, margin_m, restart_jump_m
        self.outliers: list[int] = []
        self.small: list[tuple[int, float]] = []   # (index, size [m]) of jumps kept in the run

    def too_far(self, a: int, b: int) -> bool:
        dist = float(np.hypot(self.x[b] - self.x[a], self.y[b] - self.y[a]))
        return dist > self.speed * abs(float(self.t[b] - self.t[a])) + self.margin

    def starts(self, lo: int, hi: int) -> list[int]:
        """Restart indices in [lo, hi); outliers go to ``self.outliers``."""
        step = np.hypot(np.diff(self.x[lo:hi]), np.diff(self.y[lo:hi]))
        limit = self.speed * np.abs(np.diff(self.t[lo:hi])) + self.margin
        if not np.any(step > limit):   # the usual case: nothing to look at sample by sample
            return []
        out: list[int] = []
        ref, i = lo, lo + 1
        while i < hi:
            if not (np.isfinite(self.x[i]) and np.isfinite(self.y[i])):
                i += 1
                continue
            if not self.too_far(ref, i):
                ref, i = i, i + 1
                continue
            back = next((j for j in range(i + 1, min(hi, i + 1 + MIN_RUN_SAMPLES))
                         if not self.too_far(ref, j) and self.too_far(i, j)), None)
            if back is None:
                dist = float(np.hypot(self.x[i] - self.x[ref], self.y[i] - self.y[ref]))
                if dist >= self.restart_jump:
                    out.append(i)
                else:
                    self.small.append((i, dist))
                ref, i = i, i + 1
            else:
                self.outliers.extend(range(i, back))
                ref, i = back, back + 1
        return out


def find_restarts(t_s: np.ndarray, x_m: np.ndarray, y_m: np.ndarray, seq: np.ndarray,
                  log_ns: np.ndarray, *, max_speed_m_s: float = DEFAULT_MAX_SPEED_M_S,
                  margin_m: float = JUMP_MARGIN_M,
                  restart_jump_m: float = RESTART_JUMP_M) -> RunSplit:
    """Restarts in state samples given in recording order (stamps [s], x, y [m], origin)."""
    t_s = np.asarray(t_s, dtype=float)
    n = t_s.size
    if n < 2:
        return RunSplit()
    x, y = np.asarray(x_m, dtype=float), np.asarray(y_m, dtype=float)
    back = _time_back_starts(t_s)
    scan = _JumpScan(t_s, x, y, max_speed_m_s, margin_m, restart_jump_m)
    bounds = [0, *back, n]
    starts: list[tuple[int, str]] = []
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        if lo > 0:
            starts.append((lo, f'the state time went back {t_s[lo - 1] - t_s[lo]:.3f} s'))
        for i in scan.starts(lo, hi):
            dist = float(np.hypot(x[i] - x[i - 1], y[i] - y[i - 1]))
            starts.append((i, f'the state jumped {dist:.3f} m in {abs(t_s[i] - t_s[i - 1]):.3f}'
                              f' s, beyond {max_speed_m_s:g} m/s + {margin_m:g} m'))
    restarts = tuple(
        Restart(float(t_s[i - 1]), float(t_s[i]), why, int(seq[i - 1]), int(seq[i]),
                int(log_ns[i - 1]), int(log_ns[i]))
        for i, why in sorted(starts))
    notes = []
    if scan.small:
        i, dist = scan.small[0]
        notes.append(f'state: {len(scan.small)} jump(s) beyond physics but under '
                     f'{restart_jump_m:g} m (first {dist:.3f} m at t = {t_s[i]:.3f} s, e.g. a '
                     'localization correction): kept in the run, not a restart')
    if scan.outliers:
        first = float(t_s[scan.outliers[0]])
        notes.append(f'state: {len(scan.outliers)} samples jump beyond physics and come back '
                     f'(first at t = {first:.3f} s): kept as outliers, not a restart')
        if len(scan.outliers) > max(10, n // 20):
            notes.append('state: this many jumps suggest the samples of two runs interleave (a '
                         'bag stored in log-time order whose recording clock restarted); '
                         'such runs cannot be told apart')
    return RunSplit(restarts, tuple(notes))
