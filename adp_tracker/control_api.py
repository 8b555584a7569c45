"""The interface every tracking controller implements (ROS-free).

The controller node and the batch runner drive any controller through this protocol, so
the ADP formulations and the baselines are interchangeable by name.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from adp_tracker.vehicle import ActuatorLimits  # noqa: F401 (re-exported)

if TYPE_CHECKING:
    from adp_tracker.path import ReferencePath

STATUS_TRACKING = 'tracking'
STATUS_NO_PATH = 'no_path'
STATUS_STALE_ODOMETRY = 'stale_odometry'
STATUS_SATURATED = 'saturated'
STATUS_FINISHED = 'finished'


@dataclass(frozen=True)
class ControlOutput:
    """One control step's result.

    ``errors`` follows ``adp_tracker.interfaces.TRACKING_ERROR_LABELS``: world-frame e_x, e_y
    [m], e_theta, e_delta [rad], then path-frame cross_track (positive = robot left of the
    path), along_track (positive = ahead of the reference) [m] and heading error [rad].
    ``weights`` is the critic weight vector (None for controllers without a critic).
    """

    speed_m_s: float
    steer_rate_rad_s: float
    status: str
    errors: np.ndarray
    saturated: bool = False
    weights: np.ndarray | None = None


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

    def step(self, t_s: float, q: np.ndarray, dt_s: float) -> ControlOutput:
        """Command for state ``q`` = [x, y, θ, δ] measured at time ``t_s`` [s].

        ``dt_s`` is the time since the previous step (the control period) [s].
        """
