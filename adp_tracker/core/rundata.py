"""`RunData`: one closed-loop run as plain arrays (ROS-free).

Both producers build the same object: the bag reader (:func:`adp_tracker.bag.read_run`) and
the batch runner (directly from its loop). The analysis (:mod:`adp_tracker.analysis.metrics`,
:mod:`adp_tracker.analysis.report`) only ever sees a `RunData`, so a recorded run and a batch
run go through one implementation.

All times are in seconds on the run's clock (sim time for simulated runs). Every series
carries its own time vector because the topics are sampled at different instants.

A path that changed during the run (a planner's replans) is kept as :class:`PathVersion` s,
each applied from its time on (:meth:`RunData.version_spans`); ``RunData.path`` is then the
last version.

In path following (``tracking_mode`` 'path') the reference point does not run on the clock:
``reference_t_s`` / ``reference_s_m`` record the arc length the controller's (delayed)
schedule gave at each control step, and the analysis measures against it
(docs/reference.md, "Along-track error in path following").
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from adp_tracker.path import ReferencePath

__all__ = ['CMD_LABELS', 'STATE_LABELS', 'TRACKING_MODES', 'PathVersion', 'RunData']

STATE_LABELS = ('x_m', 'y_m', 'theta_rad', 'delta_rad')
CMD_LABELS = ('speed_m_s', 'steer_rate_rad_s')
#: how the run's reference advanced: on the clock, with the robot's progress, '' not known
TRACKING_MODES = ('time', 'path', '')


def _empty(*shape: int) -> np.ndarray:
    return np.zeros((0, *shape))


@dataclass(frozen=True, eq=False)
class PathVersion:
    """One version of the reference: applied to the state samples from ``t_from_s`` [s] on.

    ``label`` names it in reports (topic, index, when it arrived, poses).
    """

    t_from_s: float
    path: ReferencePath
    label: str = ''

    def __post_init__(self) -> None:
        if math.isnan(self.t_from_s) or self.t_from_s == math.inf:
            raise ValueError(f'PathVersion.t_from_s: must be finite or -inf, got '
                             f'{self.t_from_s}')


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
        path_versions: the versions of a path that changed during the run, in order (empty:
            ``path`` holds for the whole run). ``path`` is then the last version's.
        ground_truth: the state is ground truth (True), a robot's own estimate such as
            odometry (False), or not stated (None).
        notes: how the producer built the run (topics chosen, runs split), for the report.
        tracking_mode: 'time' (the reference is q_d(t) on the clock), 'path' (path following:
            the schedule waits for the robot) or '' (not known: as 'time').
        reference_t_s, reference_s_m: (R,) control-step times [s] and the arc length [m] of
            the reference point the controller tracked then (path following: its delayed
            schedule's), held until the next step; empty: the path's own schedule.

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
    path_versions: tuple[PathVersion, ...] = ()
    ground_truth: bool | None = None
    notes: tuple[str, ...] = ()
    tracking_mode: str = ''
    reference_t_s: np.ndarray = field(default_factory=lambda: _empty())
    reference_s_m: np.ndarray = field(default_factory=lambda: _empty())

    def __post_init__(self) -> None:
        def setf(name: str, value: object) -> None:
            object.__setattr__(self, name, value)

        series: tuple[tuple[str, str, int], ...] = (
            ('t_s', 'q', 4), ('slip_t_s', 'slip_active', 0), ('weights_t_s', 'weights', -1),
            ('cmd_t_s', 'cmd', 2))
        for tname, aname, width in series:  # width -1: any number of columns
            t = np.array(getattr(self, tname), dtype=float).reshape(-1)
            if np.any(~np.isfinite(t)):
                raise ValueError(f'{tname}: times must be finite')
            if t.size > 1 and np.any(np.diff(t) < 0.0):
                raise ValueError(f'{tname}: times must be non-decreasing (sort the samples)')
            a: np.ndarray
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
        ref_t = np.array(self.reference_t_s, dtype=float).reshape(-1)
        ref_s = np.array(self.reference_s_m, dtype=float).reshape(-1)
        if ref_s.size != ref_t.size:
            raise ValueError(f'reference_s_m: {ref_s.size} values but reference_t_s has '
                             f'{ref_t.size} times')
        if not (np.all(np.isfinite(ref_t)) and np.all(np.diff(ref_t) >= 0.0)):
            raise ValueError('reference_t_s: times must be finite and non-decreasing')
        setf('reference_t_s', ref_t)
        setf('reference_s_m', ref_s)
        if self.tracking_mode not in TRACKING_MODES:
            raise ValueError(f'tracking_mode: must be one of {TRACKING_MODES}, got '
                             f'{self.tracking_mode!r}')
        labels = tuple(str(label) for label in self.weight_labels)
        if labels and len(labels) != self.weights.shape[1]:
            raise ValueError(f'weight_labels: {len(labels)} labels for '
                             f'{self.weights.shape[1]} weight columns')
        if not labels and self.weights.shape[1]:
            labels = tuple(f'w{i + 1}' for i in range(self.weights.shape[1]))
        setf('weight_labels', labels)
        versions = tuple(self.path_versions)
        starts = [v.t_from_s for v in versions]
        if any(b < a for a, b in zip(starts[:-1], starts[1:], strict=True)):
            raise ValueError('path_versions: t_from_s must be non-decreasing')
        setf('path_versions', versions)
        if versions and self.path is None:
            setf('path', versions[-1].path)
        setf('notes', tuple(str(n) for n in self.notes))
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

    def version_spans(self) -> list[tuple[int, float, float]]:
        """(version index, from, to) [s]: each path version's time span, [from, to).

        The first version also covers the samples before its ``t_from_s``; the last runs to
        +inf. Empty without ``path_versions``.
        """
        versions = self.path_versions
        return [(i, -math.inf if i == 0 else v.t_from_s,
                 versions[i + 1].t_from_s if i + 1 < len(versions) else math.inf)
                for i, v in enumerate(versions)]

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
