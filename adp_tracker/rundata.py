"""`RunData`: one closed-loop run as plain arrays (ROS-free).

Both producers build the same object: the bag reader (:func:`adp_tracker.bag.read_run`) and
the batch runner (directly from its loop). The analysis (:mod:`adp_tracker.metrics`,
:mod:`adp_tracker.analysis`) only ever sees a `RunData`, so a recorded run and a batch run go
through one implementation.

All times are in seconds on the run's clock (sim time for simulated runs). Every series
carries its own time vector because the topics are sampled at different instants.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from adp_tracker.path import ReferencePath

STATE_LABELS = ('x_m', 'y_m', 'theta_rad', 'delta_rad')
CMD_LABELS = ('speed_m_s', 'steer_rate_rad_s')


def _empty(*shape: int) -> np.ndarray:
    return np.zeros((0, *shape))


@dataclass(frozen=True, eq=False)
class RunData:
    """One run as arrays; only ``t_s`` and ``q`` are required (they may be empty).

    Fields:
        t_s: (N,) times of the state samples [s], non-decreasing.
        q: (N, 4) robot state [x m, y m, θ rad (continuous, unwrapped), δ rad]; ground truth
            when the producer has it. δ may be NaN where unknown (no joint_states).
        path: the reference (``adp_tracker.path.ReferencePath``) or None when unknown.
        slip_t_s, slip_active: (M,) times [s] and whether slip was active from that instant on
            (zero-order hold until the next sample).
        weights_t_s, weights, weight_labels: (K,) times [s], (K, k) critic weights and their k
            names (empty without a critic).
        cmd_t_s, cmd: (J,) times [s] and (J, 2) commands [v m/s, δ̇ rad/s].
        source: where the run came from (free text, e.g. the bag path and state topic).
        missing: names of the topics (or series) that were absent.
        warnings: problems met while producing the run (e.g. a truncated bag), for the report.
        t0_s: the run's start for time-weighted metrics (ITAE, ITSE) [s]; NaN = ``t_s[0]``.

    Arrays are copied to float (bool for ``slip_active``) and checked in ``__post_init__``;
    a bad shape or order raises ValueError naming the field.
    """

    t_s: np.ndarray
    q: np.ndarray
    path: ReferencePath | None = None
    slip_t_s: np.ndarray = field(default_factory=lambda: _empty())
    slip_active: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    weights_t_s: np.ndarray = field(default_factory=lambda: _empty())
    weights: np.ndarray = field(default_factory=lambda: _empty(0))
    weight_labels: tuple[str, ...] = ()
    cmd_t_s: np.ndarray = field(default_factory=lambda: _empty())
    cmd: np.ndarray = field(default_factory=lambda: _empty(2))
    source: str = ''
    missing: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    t0_s: float = math.nan

    def __post_init__(self) -> None:
        def setf(name: str, value: object) -> None:
            object.__setattr__(self, name, value)

        for tname, aname, width in (('t_s', 'q', 4), ('slip_t_s', 'slip_active', None),
                                    ('weights_t_s', 'weights', -1), ('cmd_t_s', 'cmd', 2)):
            t = np.array(getattr(self, tname), dtype=float).reshape(-1)
            if np.any(~np.isfinite(t)):
                raise ValueError(f'{tname}: times must be finite')
            if t.size > 1 and np.any(np.diff(t) < 0.0):
                raise ValueError(f'{tname}: times must be non-decreasing (sort the samples)')
            if aname == 'slip_active':
                a = np.array(getattr(self, aname), dtype=bool).reshape(-1)
            else:
                a = np.array(getattr(self, aname), dtype=float)
                if a.size == 0 and a.ndim != 2:
                    a = a.reshape(0, 0 if width == -1 else width)
                if a.ndim != 2 or (width != -1 and a.shape[1] != width):
                    cols = 'k' if width == -1 else width
                    raise ValueError(f'{aname}: expected shape ({t.size}, {cols}), got {a.shape}')
            if a.shape[0] != t.size:
                raise ValueError(f'{aname}: {a.shape[0]} rows but {tname} has {t.size} times')
            setf(tname, t)
            setf(aname, a)
        labels = tuple(str(label) for label in self.weight_labels)
        if labels and len(labels) != self.weights.shape[1]:
            raise ValueError(f'weight_labels: {len(labels)} labels for '
                             f'{self.weights.shape[1]} weight columns')
        if not labels and self.weights.shape[1]:
            labels = tuple(f'w{i + 1}' for i in range(self.weights.shape[1]))
        setf('weight_labels', labels)
        setf('missing', tuple(str(m) for m in self.missing))
        setf('warnings', tuple(str(w) for w in self.warnings))
        setf('t0_s', float(self.t0_s))
        if not math.isnan(self.t0_s) and not math.isfinite(self.t0_s):
            raise ValueError(f't0_s: must be finite or NaN, got {self.t0_s}')

    @property
    def start_s(self) -> float:
        """Start of the run [s]: ``t0_s`` if set, else the first state sample (NaN if none)."""
        if not math.isnan(self.t0_s):
            return self.t0_s
        return float(self.t_s[0]) if self.t_s.size else math.nan

    @property
    def end_s(self) -> float:
        """Last state sample time [s] (NaN without samples)."""
        return float(self.t_s[-1]) if self.t_s.size else math.nan

    def slip_intervals(self) -> list[tuple[float, float]]:
        """Intervals [on, off) [s] where slip was active; an open end is closed at the run end."""
        out: list[tuple[float, float]] = []
        start: float | None = None
        for t, active in zip(self.slip_t_s, self.slip_active, strict=True):
            if active and start is None:
                start = float(t)
            elif not active and start is not None:
                out.append((start, float(t)))
                start = None
        if start is not None:
            end = self.end_s if self.t_s.size else float(self.slip_t_s[-1])
            out.append((start, max(start, end)))
        return out
