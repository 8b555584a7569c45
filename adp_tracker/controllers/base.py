"""The bookkeeping every tracking controller shares (ROS-free).

:class:`ControllerBase` holds the path, the progress hint of the projection, the end-of-path
detection, the saturation count and the output/status; a controller implements
:meth:`ControllerBase._command` (and the optional hooks) and gets the whole
:class:`~adp_tracker.controllers.api.TrackingController` protocol.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from adp_tracker.controllers.api import (
    STATUS_FINISHED,
    STATUS_NO_PATH,
    STATUS_SATURATED,
    STATUS_TRACKING,
    ControlOutput,
    FloatArray,
)
from adp_tracker.controllers.config import ControllerConfig
from adp_tracker.path import tracking_errors

if TYPE_CHECKING:
    from adp_tracker.path import Projection, ReferencePath, ReferenceSample

__all__ = ['ControllerBase', 'checked_state']


def checked_state(q: FloatArray) -> FloatArray:
    """``q`` as a float array [x, y, θ, δ]; ValueError unless it has 4 finite entries."""
    q = np.asarray(q, dtype=float)
    if q.shape == (4,):
        x, y, th, de = q.tolist()
        if math.isfinite(x) and math.isfinite(y) and math.isfinite(th) and math.isfinite(de):
            return q
    raise ValueError(f'q: need 4 finite values [x, y, theta, delta], got {q!r}')


class ControllerBase:
    """Path, progress hint, end of path, saturation count and status for one controller.

    ``step`` samples the reference, projects the robot on the path (searching around the
    last projection), computes the errors, runs :meth:`_observe`, stops at the end of the
    path, otherwise asks :meth:`_command` for the clipped command. Attributes: ``config``,
    ``n_saturated`` (steps whose command was clipped by the limits), ``n_steps``.
    """

    #: names of the entries of ``ControlOutput.weights`` (empty without a critic)
    weight_labels: tuple[str, ...] = ()
    #: True: once finished, stay so until ``set_path``/``reset`` (the baselines); False:
    #: check again every step (the ADP controllers, which resume if pushed back in time)
    finish_latches: ClassVar[bool] = False

    def __init__(self, config: ControllerConfig) -> None:
        self.config = config
        self._path: ReferencePath | None = None
        self._s_hint: float | None = None
        self._finished = False
        self.n_saturated = 0
        self.n_steps = 0

    # --- protocol ---------------------------------------------------------------------
    @property
    def path(self) -> ReferencePath | None:
        """The path being tracked (None before ``set_path``)."""
        return self._path

    def set_path(self, path: ReferencePath) -> None:
        """Track ``path`` from now on (progress search restarts at its beginning)."""
        self._path = path
        self._s_hint = None
        self._finished = False

    def reset(self) -> None:
        """Back to the initial state: progress, counters and the controller's own state."""
        self._s_hint = None
        self._finished = False
        self.n_saturated = 0
        self.n_steps = 0
        self._reset_state()

    def set_adaptation(self, enabled: bool) -> None:
        """Freeze (False) or resume (True) online learning; a no-op without a critic."""

    def command_applied(self, speed_m_s: float, steer_rate_rad_s: float) -> None:
        """The command actually sent when it is not the last output; a no-op here."""

    @property
    def weights(self) -> FloatArray | None:
        """Current critic weights (a copy); None without a critic."""
        return None

    @property
    def n_weight_resets(self) -> int:
        """Safety resets of the critic weights so far (0 without a critic)."""
        return 0

    @property
    def last_reset_reason(self) -> str:
        """Why the critic weights were last reset ('' if never or without a critic)."""
        return ''

    def step(self, t_s: float, q: FloatArray, dt_s: float) -> ControlOutput:
        """Command (v, δ̇) for state ``q`` = [x, y, θ, δ] at time ``t_s`` [s], period ``dt_s``."""
        q = checked_state(q)
        if not math.isfinite(t_s):
            raise ValueError(f't_s: must be finite, got {t_s!r}')
        path = self._path
        if path is None:
            return ControlOutput(0.0, 0.0, STATUS_NO_PATH, np.full(7, np.nan),
                                 weights=self.weights)
        ref = path.sample(t_s)
        x, y, theta, _ = q.tolist()
        proj = path.project(x, y, theta, self._s_hint)
        self._s_hint = proj.s_m
        errors = tracking_errors(q, ref, proj)
        self.n_steps += 1
        self._observe(q, dt_s)
        if self._finished or self._end_reached(t_s, proj, path):
            self._finished = self.finish_latches
            self._on_finished()
            return ControlOutput(0.0, 0.0, STATUS_FINISHED, errors, False, self.weights)
        v, rate, saturated = self._command(t_s, q, dt_s, ref, proj, errors)
        self.n_saturated += saturated
        return ControlOutput(v, rate, STATUS_SATURATED if saturated else STATUS_TRACKING,
                             errors, saturated, self.weights)

    # --- for the controllers ------------------------------------------------------------
    def _end_reached(self, t_s: float, proj: Projection, path: ReferencePath) -> bool:
        """Past the schedule and at the end of the path (or past the timeout)."""
        if t_s < path.t_end_s:
            return False
        finish = self.config.finish
        return (proj.s_m >= path.length_m - finish.tolerance_m
                or t_s >= path.t_end_s + finish.timeout_s)

    def _command(self, t_s: float, q: FloatArray, dt_s: float, ref: ReferenceSample,
                 proj: Projection, errors: FloatArray) -> tuple[float, float, bool]:
        """The command (v [m/s], δ̇ [rad/s]) within the limits, and whether it was clipped."""
        raise NotImplementedError

    def _observe(self, q: FloatArray, dt_s: float) -> None:
        """Every step with a path, before the end-of-path check (estimators); a no-op here."""

    def _on_finished(self) -> None:
        """A step at the end of the path (zero command); a no-op here."""

    def _reset_state(self) -> None:
        """The controller's own state back to its start (``reset``); a no-op here."""
