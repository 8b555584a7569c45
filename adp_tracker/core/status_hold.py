"""The status a run reports, without flapping (ROS-free): :class:`StatusHold`.

A controller's status can change every control step (``saturated`` / ``tracking`` /
``clipped`` as the command touches a limit and leaves it, ``finished`` / ``tracking`` at the
end of a path as noise moves the robot across the finish tolerance). What the run reports
(the ``controller_status`` topic, the batch runner, replay: they all take it from
:class:`~adp_tracker.core.loop.ControlLoop`) is held instead:

- a status of :data:`IMMEDIATE_STATUSES` (every fault and every zero command the loop chose:
  ``blocked``, ``odometry_jump``, ``controller_fault``, ``path_frame_unavailable``,
  ``stale_odometry``, ``no_path``, and the MPC's ``solver_fallback``) is reported at once,
  never delayed, and so is the first status after one of them;
- otherwise the reported status changes at most once per ``hold_s`` (2 s); when it may
  change, it becomes the highest-ranked status (:data:`RANK`) the controller gave within the
  last ``hold_s`` — so a limit touched now and then reads ``saturated`` / ``clipped`` until
  ``hold_s`` passes without it, and ``finished`` stays ``finished``.

No status changes back and forth within ``hold_s`` unless an immediate one is involved.
"""

from __future__ import annotations

import math

from adp_tracker.core.statuses import (
    FAULT_STATUSES,
    HOLD_STATUSES,
    STATUS_APPROACHING,
    STATUS_CLIPPED,
    STATUS_FINISHED,
    STATUS_SATURATED,
    STATUS_SLIP_BEYOND_STEERING,
    STATUS_SOLVER_FALLBACK,
    STATUS_TRACKING,
)

__all__ = ['IMMEDIATE_STATUSES', 'RANK', 'STATUS_HOLD_S', 'StatusHold']

#: a reported status other than an immediate one holds at least this long [s]
STATUS_HOLD_S = 2.0
#: reported at once whatever was reported before: faults (the MPC's solver failure among
#: them) and the loop's zero commands
IMMEDIATE_STATUSES = frozenset((*FAULT_STATUSES, *HOLD_STATUSES, STATUS_SOLVER_FALLBACK))
#: which of the held statuses a hold window reports (higher wins): finished over a slip beyond
#: the steering (what a slip-driven approach would hide) over approaching over the per-command
#: limits (saturated, clipped) over plain tracking
RANK = {STATUS_TRACKING: 0, STATUS_SATURATED: 1, STATUS_CLIPPED: 2, STATUS_APPROACHING: 3,
        STATUS_SLIP_BEYOND_STEERING: 4, STATUS_FINISHED: 5}


class StatusHold:
    """The reported status from the raw one, step by step (module doc); ``hold_s`` [s] > 0."""

    def __init__(self, hold_s: float = STATUS_HOLD_S) -> None:
        if not (math.isfinite(hold_s) and hold_s > 0.0):
            raise ValueError(f'hold_s: must be finite and > 0, got {hold_s!r}')
        self.hold_s = float(hold_s)
        self.reset()

    def reset(self) -> None:
        """Forget the history (a new path, time restarted): the next status is reported as is."""
        self.reported = ''
        self._changed_s = -math.inf
        self._seen: dict[str, float] = {}

    def interrupt(self, status: str) -> str:
        """A status reported at once (a zero command the loop chose, a fault); returns it."""
        self.reported = status
        self._seen.clear()
        return status

    def report(self, status: str, t_s: float) -> str:
        """The status to report for the controller's ``status`` at clock time ``t_s`` [s]."""
        if status in IMMEDIATE_STATUSES or status not in RANK or not math.isfinite(t_s):
            return self.interrupt(status)
        if t_s < self._changed_s:           # the clock went back: start afresh
            self.reset()
        self._seen[status] = t_s
        if self.reported not in RANK:        # the first, or the first after an immediate one
            self.reported, self._changed_s = status, t_s
            return status
        if t_s - self._changed_s < self.hold_s:
            return self.reported
        since = t_s - self.hold_s
        # the highest-ranked status seen within the window, the first of equals (as max())
        candidate, best = status, -1
        for seen, t in self._seen.items():
            if t >= since and RANK[seen] > best:
                candidate, best = seen, RANK[seen]
        if candidate != self.reported:
            self.reported, self._changed_s = candidate, t_s
        return self.reported
