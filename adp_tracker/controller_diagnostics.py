"""The `controller` node's `/diagnostics` status: rate achieved, saturation, critic health.

:class:`ControllerHealth` counts the control steps (and their statuses) between two reports;
:meth:`ControllerHealth.status` turns them and the node's current status into one
:class:`~adp_tracker.diagnostics.Status`: ERROR while ``blocked`` or ``odometry_jump``, WARN
while ``stale_odometry`` or ``no_path``, or when the critic's weights were reset since the
last report; OK otherwise.
"""

from __future__ import annotations

from collections.abc import Mapping
import math
import time
from typing import Final

from adp_tracker import governor as gov
from adp_tracker.controllers import (
    STATUS_NO_PATH,
    STATUS_SATURATED,
    STATUS_STALE_ODOMETRY,
    TrackingController,
)
from adp_tracker.controllers.api import STATUS_BLOCKED
from adp_tracker.diagnostics import ERROR, OK, WARN, Status, ValueLike

__all__ = ['ERROR_STATUSES', 'WARN_STATUSES', 'ControllerHealth']

#: controller statuses reported as ERROR / WARN on /diagnostics
ERROR_STATUSES: Final = frozenset((STATUS_BLOCKED, gov.STATUS_ODOMETRY_JUMP))
WARN_STATUSES: Final = frozenset((STATUS_STALE_ODOMETRY, STATUS_NO_PATH))


class ControllerHealth:
    """Control steps since the last report: count, clock span, saturated and clipped ones."""

    def __init__(self) -> None:
        self.steps = 0        # control steps in all
        self.holds = 0        # zero commands for a fault (stale, no path, jump, ...)
        self._window_steps = 0
        self._window_saturated = 0
        self._window_clipped = 0
        self._window_clock: tuple[float, float] | None = None  # first, last step [s]
        self._window_wall = time.monotonic()
        self._resets_reported = 0
        self._restarts = 0

    def stepped(self, status: str, clock_s: float) -> None:
        """One control step ending in ``status`` at node-clock time ``clock_s`` [s]."""
        self.steps += 1
        self._window_steps += 1
        self._window_saturated += status == STATUS_SATURATED
        self._window_clipped += status == gov.STATUS_CLIPPED
        first = clock_s if self._window_clock is None else self._window_clock[0]
        self._window_clock = (first, clock_s)

    def held(self, status: str) -> None:
        """A zero command was published for ``status``."""
        self.holds += 1

    def controller_restarted(self) -> None:
        """The controller was rebuilt (new gains): its reset counter starts again."""
        self._resets_reported = 0
        self._restarts += 1

    def status(self, name: str, current: str, controller: TrackingController,
               values: Mapping[str, ValueLike]) -> Status:
        """The report since the last one (starts a new window); ``values`` added as given."""
        wall = time.monotonic()
        steps, wall_s = self._window_steps, wall - self._window_wall
        span = self._window_clock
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
            level = WARN
        elif resets > self._resets_reported:
            level = WARN
            message = (f'{current}; critic weights reset {resets - self._resets_reported} '
                       f'time(s): {controller.last_reset_reason}')
        self._resets_reported = resets
        out: dict[str, ValueLike] = {
            'status': current, 'control_steps': self.steps, 'zero_command_holds': self.holds,
            'rate_achieved_hz': rate, 'steps_per_wall_s': steps / wall_s if wall_s > 0 else 0.0,
            'saturated_percent': self._window_saturated * share,
            'clipped_percent': self._window_clipped * share,
            'critic': bool(controller.weight_labels), 'critic_weight_resets': resets,
            'critic_rejected_updates': int(rejected), 'controller_restarts': self._restarts,
            **values}
        self._window_steps = self._window_saturated = self._window_clipped = 0
        self._window_clock, self._window_wall = None, wall
        return Status(name=name, level=level, message=message,
                      hardware_id='adp_tracker/controller', values=out)
