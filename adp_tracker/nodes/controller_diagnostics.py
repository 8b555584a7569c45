"""The `controller` node's `/diagnostics` status: rate achieved, saturation, critic health.

The control loop counts the steps (and their statuses) between two reports
(:class:`~adp_tracker.core.loop.LoopHealth`); :meth:`ControllerHealth.status` turns them and the
node's current status into one :class:`~adp_tracker.ros.diagnostics.Status`: ERROR while
``blocked``, ``odometry_jump`` or ``controller_fault``, WARN while ``stale_odometry``,
``no_path`` or ``slip_beyond_steering`` (with why), or when the critic's weights were reset
since the last report; OK otherwise.
"""

from __future__ import annotations

from collections.abc import Mapping
import math
import time
from typing import Any, Final

from adp_tracker.controllers import TrackingController
from adp_tracker.controllers.turn_margin import SLIP_LIMITS
from adp_tracker.core.loop import LoopHealth
from adp_tracker.core.statuses import (
    STATUS_BLOCKED,
    STATUS_CLIPPED,
    STATUS_CONTROLLER_FAULT,
    STATUS_NO_PATH,
    STATUS_ODOMETRY_JUMP,
    STATUS_PATH_FRAME,
    STATUS_SATURATED,
    STATUS_SLIP_BEYOND_STEERING,
    STATUS_STALE_ODOMETRY,
    STATUS_TRACKING,
)
from adp_tracker.ros.diagnostics import ERROR, OK, WARN, Status, ValueLike

__all__ = ['ERROR_STATUSES', 'QUIET_STATUSES', 'WARN_STATUSES', 'ControllerHealth',
           'log_status', 'status_text']

#: controller statuses reported as ERROR / WARN on /diagnostics
ERROR_STATUSES: Final = frozenset((STATUS_BLOCKED, STATUS_ODOMETRY_JUMP,
                                   STATUS_CONTROLLER_FAULT, STATUS_PATH_FRAME))
WARN_STATUSES: Final = frozenset((STATUS_STALE_ODOMETRY, STATUS_NO_PATH,
                                  STATUS_SLIP_BEYOND_STEERING))

#: a change among these is logged at debug level only (they come and go every few steps)
QUIET_STATUSES: Final = frozenset((STATUS_TRACKING, STATUS_SATURATED, STATUS_CLIPPED))


def status_text(status: str, controller: TrackingController) -> str:
    """``status``, with why for ``slip_beyond_steering`` (the controller's ``slip_limit``)."""
    why = SLIP_LIMITS.get(getattr(controller, 'slip_limit', ''), '')
    return f'{status}: {why}' if status == STATUS_SLIP_BEYOND_STEERING and why else status


def log_status(logger: Any, status: str, last: str, controller: TrackingController) -> None:
    """Log a change of the status from ``last``: debug, warning (slip_beyond_steering) or info.

    One call site per severity: rclpy refuses a severity change at one call site.
    """
    text = f'status: {status_text(status, controller)}'
    if {status, last} <= QUIET_STATUSES:
        logger.debug(text)
    elif status == STATUS_SLIP_BEYOND_STEERING:
        logger.warning(text)
    else:
        logger.info(text)


class ControllerHealth:
    """The ``/diagnostics`` report of the loop's counts, one window of wall time each."""

    def __init__(self, counts: LoopHealth) -> None:
        self.counts = counts
        self._window_wall = time.monotonic()

    @property
    def steps(self) -> int:
        """Control steps in all."""
        return self.counts.steps

    def status(self, name: str, current: str, controller: TrackingController,
               values: Mapping[str, ValueLike]) -> Status:
        """The report since the last one (starts a new window); ``values`` added as given."""
        counts = self.counts
        wall = time.monotonic()
        steps, wall_s = counts.window_steps, wall - self._window_wall
        span = counts.window_clock
        # steps per node-clock second: n steps span n - 1 periods
        rate = (steps - 1) / (span[1] - span[0]) if span and steps > 1 and span[1] > span[0] \
            else math.nan
        share = 100.0 / steps if steps else math.nan
        resets = controller.n_weight_resets
        rejected = getattr(controller, 'n_rejected_updates', 0)
        level, message = OK, current
        if current in ERROR_STATUSES:
            level = ERROR
        elif current in WARN_STATUSES:
            level, message = WARN, status_text(current, controller)
        elif resets > counts.resets_reported:
            level = WARN
            message = (f'{current}; critic weights reset {resets - counts.resets_reported} '
                       f'time(s): {controller.last_reset_reason}')
        counts.resets_reported = resets
        out: dict[str, ValueLike] = {
            'status': current, 'control_steps': counts.steps,
            'zero_command_holds': counts.holds, 'controller_faults': counts.faults,
            'rate_achieved_hz': rate, 'steps_per_wall_s': steps / wall_s if wall_s > 0 else 0.0,
            'saturated_percent': counts.window_saturated * share,
            'clipped_percent': counts.window_clipped * share,
            'critic': bool(controller.weight_labels), 'critic_weight_resets': resets,
            'critic_rejected_updates': int(rejected), 'controller_restarts': counts.restarts,
            **values}
        counts.new_window()
        self._window_wall = wall
        return Status(name=name, level=level, message=message,
                      hardware_id='adp_tracker/controller', values=out)
