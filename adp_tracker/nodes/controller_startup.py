"""The controller's start: waiting for the first odometry is normal, not a warning.

Before the first odometry and steering angle arrive the controller commands zero, as it does
for stale odometry; for ``first_odom_timeout_s`` of wall time from the start that is said once
as an info (every launch starts its nodes concurrently), after it as a (throttled) warning.
The same window covers the latched reference path, which reaches the controller when the two
have discovered each other (status ``no_path`` meanwhile, no warning).
"""

from __future__ import annotations

import time
from typing import Any

from adp_tracker.core import interfaces as itf
from adp_tracker.ros.workers import ThrottledLog

__all__ = ['FirstOdometryWatch']


class FirstOdometryWatch:
    """Says 'waiting' once, then warns once ``timeout_s`` of wall time passed without input."""

    def __init__(self, logger: Any, log: ThrottledLog) -> None:
        self._logger = logger
        self._log = log
        self._start_wall = time.monotonic()
        self._said = False

    def starting(self, timeout_s: float) -> bool:
        """Within ``timeout_s`` of wall time from the start (a missing path is normal yet)."""
        return time.monotonic() - self._start_wall <= timeout_s

    def quiet(self, waiting: bool, timeout_s: float) -> bool:
        """True when a hold for missing input needs no stale-odometry warning of its own.

        ``waiting``: no odometry or no steering angle has arrived since the start.
        """
        if not waiting:
            return False
        waited = time.monotonic() - self._start_wall
        if waited > timeout_s:
            self._log('warning', 'first_odom', f'no {itf.TOPIC_ODOM} or '
                      f'{itf.TOPIC_JOINT_STATES} {waited:.0f} s after the start (is the '
                      'simulator or driver running, in this namespace?): commanding zero')
        elif not self._said:
            self._said = True
            self._logger.info(f'waiting for the first {itf.TOPIC_ODOM} and '
                              f'{itf.TOPIC_JOINT_STATES}: commanding zero until then')
        return True
