"""Decimation of per-step monitoring topics to a rate of their own (ROS-free).

A control step publishes its command every step; the monitoring topics (critic weights,
convergence, tracking errors, slip state) are for plots and dashboards and go out at
``rate_hz`` on the step's own time (the odometry stamp: sim time in a simulation, so a
lockstep run publishes on the same steps whatever the load), 0 Hz = every step.
"""

from __future__ import annotations

import math

__all__ = ['MONITOR_RATE_DESCRIPTION', 'RateGate']

#: the ``monitor_rate_hz`` parameter's description (controller and simulator)
MONITOR_RATE_DESCRIPTION = (
    'rate of the per-step monitoring topics on the stamp time (the grid k / rate from t = 0; '
    '0 = every step: the full rate, for studies); a topic nobody subscribes to is not built')


class RateGate:
    """``due(t_s)`` is true at most once per grid cell of ``1 / rate_hz`` seconds.

    The first stamp is due, then the first stamp at or after the next grid time k / rate_hz.
    Time going back (a restarted run) starts over. ``rate_hz`` 0: every stamp is due.
    """

    def __init__(self, rate_hz: float) -> None:
        if not (rate_hz >= 0.0 and math.isfinite(rate_hz)):
            raise ValueError(f'monitor_rate_hz: {rate_hz} must be finite and >= 0 Hz')
        self.period_s = 1.0 / rate_hz if rate_hz > 0.0 else 0.0
        self._next_s = -math.inf
        self._last_s = -math.inf

    def due(self, t_s: float) -> bool:
        """Whether the step at stamp ``t_s`` [s] publishes its monitoring topics."""
        if self.period_s == 0.0:
            return True
        if t_s < self._last_s:
            self._next_s = -math.inf  # a restart: the next stamp is due again
        self._last_s = t_s
        if t_s < self._next_s - 1e-6 * self.period_s:
            return False
        self._next_s = (math.floor(t_s / self.period_s + 1e-6) + 1) * self.period_s
        return True
