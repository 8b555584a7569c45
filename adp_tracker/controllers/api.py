"""The interface every tracking controller implements (ROS-free).

The controller node and the batch runner drive any controller through this protocol, so
the ADP formulations and the baselines are interchangeable by name.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import NDArray

from adp_tracker.core.statuses import (  # re-exported: defined in one place
    FAULT_STATUSES,
    STATUS_APPROACHING,
    STATUS_BLOCKED,
    STATUS_FINISHED,
    STATUS_NO_PATH,
    STATUS_SATURATED,
    STATUS_SLIP_BEYOND_STEERING,
    STATUS_STALE_ODOMETRY,
    STATUS_TRACKING,
    STATUSES,
)

if TYPE_CHECKING:
    from adp_tracker.path import ReferencePath

__all__ = ['FAULT_STATUSES', 'STATUSES', 'STATUS_APPROACHING', 'STATUS_BLOCKED',
           'STATUS_FINISHED', 'STATUS_NO_PATH', 'STATUS_SATURATED',
           'STATUS_SLIP_BEYOND_STEERING', 'STATUS_STALE_ODOMETRY', 'STATUS_TRACKING',
           'ControlOutput', 'FloatArray', 'TrackingController']

#: a float64 numpy array (states, errors, weights)
FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ControlOutput:
    """One control step's result.

    ``errors`` follows ``adp_tracker.core.interfaces.TRACKING_ERROR_LABELS``: world-frame e_x, e_y
    [m], e_theta, e_delta [rad], then path-frame cross_track (positive = robot left of the
    path), along_track (positive = ahead of the reference) [m] and heading error [rad].
    ``weights`` is the critic weight vector (None for controllers without a critic).
    """

    speed_m_s: float
    steer_rate_rad_s: float
    status: str
    errors: FloatArray
    saturated: bool = False
    weights: FloatArray | None = None


class TrackingController(Protocol):
    """A path-tracking controller: state in, (v, δ̇) out, one call per control period."""

    #: names of the entries of ``ControlOutput.weights`` (empty without a critic)
    weight_labels: tuple[str, ...]

    def set_path(self, path: ReferencePath) -> None:
        """Track ``path`` from now on (progress search restarts at its beginning)."""

    def reset(self) -> None:
        """Back to the initial state (critic weights to their warm start, estimators cleared)."""

    def set_adaptation(self, enabled: bool) -> None:
        """Freeze (False) or resume (True) online learning; a no-op without a critic."""

    def step(self, t_s: float, q: FloatArray, dt_s: float) -> ControlOutput:
        """Command for state ``q`` = [x, y, θ, δ] measured at time ``t_s`` [s].

        ``dt_s`` is the time since the previous step (the control period) [s].
        """

    def command_applied(self, speed_m_s: float, steer_rate_rad_s: float) -> None:
        """The command actually sent when it is not the last output (e.g. zero when stale).

        Estimators that integrate the command (the slip observer) use it; others ignore it.
        """

    @property
    def n_weight_resets(self) -> int:
        """Safety resets of the critic weights so far (0 without a critic)."""

    @property
    def last_reset_reason(self) -> str:
        """Why the critic weights were last reset ('' if never or without a critic)."""
