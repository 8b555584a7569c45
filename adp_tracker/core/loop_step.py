"""What one step of :class:`~adp_tracker.core.loop.ControlLoop` answers and counts (ROS-free).

:class:`LoopStep` (the command, the reported status, what was limited), :func:`output_problem`
(the check of a controller's output), :func:`limited_message` (the log line of a limited
command: what changed and by how much) and :class:`LoopHealth` (the step counts /diagnostics
report).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from adp_tracker.controllers.api import ControlOutput
from adp_tracker.core.frozen import fast_init
from adp_tracker.core.interfaces import TRACKING_ERROR_LABELS
from adp_tracker.core.statuses import (
    STATUS_CLIPPED,
    STATUS_CONTROLLER_FAULT,
    STATUS_SATURATED,
    STATUSES,
)

__all__ = ['REFERENCE_S_LABEL', 'LoopHealth', 'LoopStep', 'limited_message', 'output_problem']

#: the entry of a path-following step's reference arc length [m] in the ``tracking_error``
#: labelled array (after the 7 errors), what the analysis of a bag measures against
REFERENCE_S_LABEL = 'reference_s_m'

_N_ERRORS = len(TRACKING_ERROR_LABELS)
_STATUS_SET = frozenset(STATUSES)


@fast_init
@dataclass(frozen=True)
class LoopStep:
    """One answer of the loop: the command to publish [m/s, rad/s] and the status.

    ``output`` is the controller's (checked) output, None for a zero command the loop chose
    (``held``); ``clipped`` names what the governor limited; ``message`` says why a command
    was held or what was clipped, ``weight_reset`` why the critic's weights were reset in
    this step (for log lines; '' otherwise). ``reference_s_m``: in path following, the arc
    length [m] of the reference point this step tracked (its delayed schedule's), NaN
    otherwise — what a run records for its along-track error (docs/reference.md).
    """

    speed_m_s: float
    steer_rate_rad_s: float
    status: str
    output: ControlOutput | None = None
    clipped: tuple[str, ...] = ()
    message: str = ''
    weight_reset: str = ''
    reference_s_m: float = math.nan

    @property
    def held(self) -> bool:
        """The loop answered with a zero command (no path, stale, jump, fault)."""
        return self.output is None


def output_problem(out: object, n_weights: int) -> str:
    """What is wrong with a controller's output ('' when it is usable)."""
    try:
        command = (float(out.speed_m_s), float(out.steer_rate_rad_s))  # type: ignore[attr-defined]
    except (AttributeError, TypeError, ValueError):
        return f'expected a ControlOutput with a numeric command, got {type(out).__name__}'
    if not (math.isfinite(command[0]) and math.isfinite(command[1])):
        return f'non-finite command (v, steering rate) = {command}'
    status = getattr(out, 'status', None)
    if not isinstance(status, str) or status not in _STATUS_SET:
        return f'status {status!r} is not one of {", ".join(STATUSES)}'
    try:
        errors = getattr(out, 'errors')  # noqa: B009
        if not (isinstance(errors, np.ndarray) and errors.dtype == np.float64):
            errors = np.asarray(errors, dtype=np.float64)   # (a float array needs no copy)
    except (AttributeError, TypeError, ValueError):
        return 'errors: expected 7 numbers'
    if errors.shape != (_N_ERRORS,):
        return f'errors: expected {_N_ERRORS} entries ({", ".join(TRACKING_ERROR_LABELS)}), ' \
               f'got shape {errors.shape}'
    weights = getattr(out, 'weights', None)
    if weights is None:
        return ''
    shape = weights.shape if isinstance(weights, np.ndarray) else np.shape(weights)
    if shape != (n_weights,):
        return f'weights: expected {n_weights} entries (weight_labels), got shape {shape}'
    return ''


class LoopHealth:
    """Control steps since the last report: count, clock span, saturated and clipped ones."""

    def __init__(self) -> None:
        self.steps = 0        # control steps in all
        self.holds = 0        # zero commands for a fault (stale, no path, jump, ...)
        self.faults = 0       # controller_fault holds among them
        self.restarts = 0     # the controller was rebuilt (new gains)
        self.resets_reported = 0
        self.new_window()

    def new_window(self) -> None:
        """Start counting a new report window."""
        self.window_steps = 0
        self.window_saturated = 0
        self.window_clipped = 0
        self.window_clock: tuple[float, float] | None = None  # first, last step [s]

    def stepped(self, status: str, clock_s: float) -> None:
        """One control step ending in ``status`` at clock time ``clock_s`` [s]."""
        self.steps += 1
        self.window_steps += 1
        self.window_saturated += status == STATUS_SATURATED
        self.window_clipped += status == STATUS_CLIPPED
        first = clock_s if self.window_clock is None else self.window_clock[0]
        self.window_clock = (first, clock_s)

    def held(self, status: str) -> None:
        """A zero command was published for ``status``."""
        self.holds += 1
        self.faults += status == STATUS_CONTROLLER_FAULT


def _pair(before: float, after: float) -> str:
    """``before -> after`` with as many significant digits as it takes to tell them apart."""
    for digits in range(4, 18):
        a, b = f'{before:.{digits}g}', f'{after:.{digits}g}'
        if a != b:
            break
    return f'{a} -> {b}'


def limited_message(names: tuple[str, ...], requested: tuple[float, float],
                    published: tuple[float, float]) -> str:
    """The log line of a limited command: the limits that acted, what changed, by how much.

    ``requested`` / ``published`` are (v [m/s], δ̇ [rad/s]) as the controller asked and as
    published; only a quantity that changed is named, with enough digits to see the change
    and the change itself, e.g. ``command limited (steer_angle): steering rate -0.54391 ->
    -0.54388 rad/s (+3.05e-05)``.
    """
    parts = []
    for label, unit, before, after in (('v', 'm/s', requested[0], published[0]),
                                        ('steering rate', 'rad/s', requested[1], published[1])):
        if before == after:
            continue
        change = after - before
        delta = f' ({change:+.3g})' if math.isfinite(change) else ''
        parts.append(f'{label} {_pair(before, after)} {unit}{delta}')
    return f'command limited ({", ".join(names)}): ' + ', '.join(parts or ['no change'])
