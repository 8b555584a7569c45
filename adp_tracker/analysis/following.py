"""The reference point of a path-following run, per state sample (ROS-free).

In ``tracking_mode`` 'path' the reference point does not run on the clock: it waits for the
robot (the loop delays the schedule, :class:`~adp_tracker.path.arrival.DelayedProfile`). A run
records the arc length the delayed schedule gave at each control step
(``RunData.reference_t_s`` / ``reference_s_m``); the errors of such a run are measured against
that point, held from each control step to the next (docs/reference.md, "Along-track error in
path following"). Runs in time mode (or without the record) keep the clock schedule q_d(t).
"""

from __future__ import annotations

import numpy as np

from adp_tracker.core.rundata import RunData

__all__ = ['follows', 'reference_s', 'tracking_mode']


def tracking_mode(run: RunData) -> str:
    """'path' when the run's errors are measured against its recorded reference, else 'time'."""
    return 'path' if follows(run) else 'time'


def follows(run: RunData) -> bool:
    """The run followed its path and recorded the reference point it tracked."""
    return run.tracking_mode == 'path' and run.reference_t_s.size > 0


def reference_s(run: RunData, t_s: np.ndarray | None = None) -> np.ndarray:
    """Arc length [m] of the reference point at times ``t_s`` (default: the state samples).

    The recorded reference (path following) interpolated linearly between its samples (at
    the samples themselves, a batch run's every step, exactly the recorded point), held
    after the last, clamped to [0, path length]; before the first step, and for runs
    without the record, the path's clock schedule (``path.schedule_s``). NaN without a path.
    """
    t = run.t_s if t_s is None else np.asarray(t_s, dtype=float).reshape(-1)
    path = run.path
    if path is None:
        return np.full(t.size, np.nan)
    clock = path.schedule_many(t)
    if not follows(run):
        return clock
    idx = np.searchsorted(run.reference_t_s, t, side='right') - 1
    ok = np.isfinite(run.reference_s_m)
    held = run.reference_s_m[np.clip(idx, 0, None)]
    if np.count_nonzero(ok) >= 2:   # between samples (a bag's monitor rate): linear
        inside = t <= run.reference_t_s[ok][-1]
        lin = np.interp(t, run.reference_t_s[ok], run.reference_s_m[ok])
        held = np.where(inside, lin, held)
    held = np.clip(held, 0.0, path.length_m)
    return np.where((idx >= 0) & np.isfinite(held), held, clock)
