"""The bookkeeping every tracking controller shares (ROS-free).

:class:`ControllerBase` holds the path, the progress hint of the projection, the end-of-path
detection, the saturation count, the approach and recovery manoeuvre
(:mod:`~adp_tracker.controllers.approach`, settings ``approach.*``), the blocked-robot watch
and the output/status; a controller implements :meth:`ControllerBase._command` (and the
optional hooks) and gets the whole :class:`~adp_tracker.controllers.api.TrackingController`
protocol.

Corners of the path beyond the steering limit are rounded at the turning radius
(:func:`~adp_tracker.path.feasible.feasible_path`): the controller tracks the rounded path
(``path``; the given one is ``given_path``), and its errors are against it. Under a lateral
slip the controller's observer estimates, the corners are rounded for the steering the crab
leaves (:mod:`~adp_tracker.controllers.corner_rounding`).

Progress on a new path starts where the robot is when it is on the path (within
``approach.leave_distance_m`` and ``approach.leave_heading_rad``), else at the path's start:
a robot off the path joins it at its beginning, not at whatever stretch happens to be nearest.
The path is finished once the schedule is over and the robot is within
``finish.tolerance_m`` of its end, or when it has gained no arc length for
``finish.timeout_s`` after the schedule ended (``paper_adp``: once that timeout is over,
as before); stopped short of the end the status is ``blocked``, the fault status, as while
a robot commanded to move has not moved for ``approach.blocked_s`` or when the speed limit
allows no forward motion.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from adp_tracker.controllers.api import (
    STATUS_APPROACHING,
    STATUS_BLOCKED,
    STATUS_FINISHED,
    STATUS_NO_PATH,
    STATUS_SATURATED,
    STATUS_SLIP_BEYOND_STEERING,
    STATUS_TRACKING,
    ControlOutput,
    FloatArray,
)
from adp_tracker.controllers.approach import Approach, ApproachSettings
from adp_tracker.controllers.config import ControllerConfig
from adp_tracker.controllers.corner_rounding import CornerRounding
from adp_tracker.controllers.slip_observer import SlipObserver
from adp_tracker.controllers.state_estimator import EstimatorSettings, PoseEstimator
from adp_tracker.path import tracking_errors

if TYPE_CHECKING:
    from adp_tracker.path import Projection, ReferencePath, ReferenceSample

__all__ = ['ControllerBase', 'MotionWatch', 'approach_settings', 'checked_state']

_MOVING_M_S = 0.02    # commands slower than this do not ask the robot to move
_MOVED_M = 0.05       # the robot has moved once this far from where it stood


def checked_state(q: FloatArray) -> FloatArray:
    """``q`` as a float array [x, y, θ, δ]; ValueError unless it has 4 finite entries."""
    q = np.asarray(q, dtype=float)
    if q.shape == (4,):
        x, y, th, de = q.tolist()
        if math.isfinite(x) and math.isfinite(y) and math.isfinite(th) and math.isfinite(de):
            return q
    raise ValueError(f'q: need 4 finite values [x, y, theta, delta], got {q!r}')


def _pose_estimator(config: ControllerConfig) -> PoseEstimator | None:
    """The estimator of ``config.estimator`` (None: disabled, or the literal paper_adp)."""
    settings = getattr(config, 'estimator', None)
    if (not isinstance(settings, EstimatorSettings) or not settings.enabled
            or config.controller == 'paper_adp'):
        return None
    estimator = PoseEstimator(settings, config.model.wheelbase_m,
                              slip_max_m_s=config.robust.slip_max_m_s,
                              steer_max_rad=config.model.limits.steer_max_rad)
    return None if estimator.passthrough else estimator


def approach_settings(config: ControllerConfig) -> ApproachSettings:
    """The ``approach`` section of ``config`` (its defaults while the config has none)."""
    settings = getattr(config, 'approach', None)
    return settings if isinstance(settings, ApproachSettings) else ApproachSettings()


class MotionWatch:
    """Whether a robot commanded to move has not moved for ``blocked_s`` [s] (a fault)."""

    def __init__(self, blocked_s: float) -> None:
        self.blocked_s = blocked_s
        self.reset()

    def reset(self) -> None:
        """Forget where the robot stood."""
        self._x_m = self._y_m = math.nan
        self._t_s = math.nan
        self._asked = False

    def update(self, t_s: float, x_m: float, y_m: float, speed_m_s: float) -> bool:
        """Position at ``t_s`` and this step's speed command; True while blocked."""
        asked, self._asked = self._asked, abs(speed_m_s) >= _MOVING_M_S
        if not asked or not math.hypot(x_m - self._x_m, y_m - self._y_m) < _MOVED_M:
            self._x_m, self._y_m, self._t_s = x_m, y_m, t_s
            return False
        return t_s - self._t_s > self.blocked_s


class ControllerBase:
    """Path, progress hint, end of path, approach, saturation count and status.

    ``step`` samples the reference, projects the robot on the path (searching around the
    last projection), computes the errors, runs :meth:`_observe`, stops at the end of the
    path, lets the approach manoeuvre drive when the robot is off the path or stalled,
    otherwise asks :meth:`_command` for the clipped command. Attributes: ``config``,
    ``approach`` (None when not used), ``n_saturated`` (steps whose command was clipped by
    the limits), ``n_steps``, ``n_approach_steps``.
    """

    #: names of the entries of ``ControlOutput.weights`` (empty without a critic)
    weight_labels: tuple[str, ...] = ()
    #: True: once finished, stay so until ``set_path``/``reset`` (the baselines); False:
    #: check again every step (the ADP controllers, which resume if pushed back in time)
    finish_latches: ClassVar[bool] = False
    #: the approach and recovery manoeuvre may take over from this controller
    uses_approach: ClassVar[bool] = True
    #: the corners are rounded for the slip estimate (``approach.corners_for_slip``): for
    #: the laws that follow the rounded curve by its error (the geometric laws cut it by
    #: their look-ahead, mpc plans within the limits: a wider rounding only costs them)
    rounds_corners_for_slip: ClassVar[bool] = False
    #: why the estimated slip is beyond what the steering can hold at the schedule's speed
    #: (a key of ``turn_margin.SLIP_LIMITS``; '' while it is not, and for controllers that
    #: estimate no slip): the status ``slip_beyond_steering``
    slip_limit: str = ''

    def __init__(self, config: ControllerConfig) -> None:
        self.config = config
        self._path: ReferencePath | None = None
        self._given_path: ReferencePath | None = None
        self._s_hint: float | None = None
        self._finished = False
        self.n_saturated = 0
        self.n_steps = 0
        self.n_approach_steps = 0
        settings = approach_settings(config)
        self.approach = (Approach(settings, config.model, config.robust)
                         if settings.enabled and self.uses_approach else None)
        self._watch = MotionWatch(settings.blocked_s)
        #: the roundings of the path's corners (None: tracked as given)
        self._rounding = (CornerRounding(settings, config.model.limits,
                                         for_slip=self.rounds_corners_for_slip)
                          if self.approach is not None and settings.round_corners else None)
        #: the limits allow no forward motion: the path cannot be followed at all
        self._cannot_move = config.model.limits.speed_max_m_s <= 0.0
        self._best_s = -math.inf       # end-of-path watch: furthest arc length, and when
        self._t_best_s = -math.inf
        #: the odometry filtered for its noise (None: the measurement as it is)
        self.estimator = _pose_estimator(config)
        self._measured = np.zeros(4)    # this step's measurement, before the estimator

    # --- protocol ---------------------------------------------------------------------
    @property
    def path(self) -> ReferencePath | None:
        """The path being tracked (None before ``set_path``).

        The given one with its corners beyond the steering limit rounded
        (``approach.round_corners``).
        """
        return self._path

    @property
    def given_path(self) -> ReferencePath | None:
        """The path as given to ``set_path`` (None before)."""
        return self._given_path

    def set_path(self, path: ReferencePath) -> None:
        """Track ``path`` from now on (progress search restarts at its beginning)."""
        self._given_path = path
        rounding = self._rounding
        self._path = rounding.set_path(path) if rounding is not None else path
        self._restart_progress()

    def _path_swapped(self) -> None:
        """The tracked rounding of the same given path changed (``path``); a no-op here."""

    def reset(self) -> None:
        """Back to the initial state: progress, counters and the controller's own state."""
        self._restart_progress()
        self.n_saturated = 0
        self.n_steps = 0
        self.n_approach_steps = 0
        if self.estimator is not None:
            self.estimator.reset()
        self._reset_state()

    def _restart_progress(self) -> None:
        self._s_hint = None
        self._finished = False
        self._best_s = self._t_best_s = -math.inf
        self._watch.reset()
        if self.approach is not None:
            self.approach.reset()

    def set_adaptation(self, enabled: bool) -> None:
        """Freeze (False) or resume (True) online learning; a no-op without a critic."""

    def command_applied(self, speed_m_s: float, steer_rate_rad_s: float) -> None:
        """The command actually sent when it is not the last output (the estimator's)."""
        if self.estimator is not None:
            self.estimator.command_applied(speed_m_s, steer_rate_rad_s)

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
        """Command (v, δ̇) for state ``q`` = [x, y, θ, δ] at time ``t_s`` [s], period ``dt_s``.

        ``q`` is the odometry; the law sees it filtered by ``estimator`` (when there is one).
        """
        measured = checked_state(q)
        if not math.isfinite(t_s):
            raise ValueError(f't_s: must be finite, got {t_s!r}')
        self._measured = measured
        q = self._estimated(measured, dt_s)
        path = self._path
        if path is None:
            return ControlOutput(0.0, 0.0, STATUS_NO_PATH, np.full(7, np.nan),
                                 weights=self.weights)
        ref = path.sample(t_s)
        x, y, theta, _ = q.tolist()
        hint = self._s_hint
        proj = (path.project(x, y, theta, hint) if hint is not None
                else self._first_projection(path, x, y, theta))
        rounding = self._rounding
        if rounding is not None and rounding.follows_slip:
            swapped = rounding.follow_slip(proj, x, y, theta, ref.speed_m_s,
                                           self._slip_left_m_s())
            if swapped is not None:
                path, proj = swapped
                self._path = path
                ref = path.sample(t_s)
                self._path_swapped()
        self._s_hint = proj.s_m
        errors = tracking_errors(q, ref, proj)
        self.n_steps += 1
        self._observe(q, dt_s)
        if self._finished or self._end_reached(t_s, proj, path):
            self._finished = self.finish_latches
            self._on_finished()
            self._watch.reset()
            status = STATUS_BLOCKED if proj.s_m < self._end_s(path) else STATUS_FINISHED
            return ControlOutput(0.0, 0.0, status, errors, False, self.weights)
        approach = self.approach
        if approach is not None and approach.update(t_s, q, dt_s, proj, path, ref.s_m):
            v, rate, saturated = approach.command(q, path, dt_s)
            self.command_applied(v, rate)
            self.n_approach_steps += 1
            status = STATUS_APPROACHING
        else:
            v, rate, saturated = self._command(t_s, q, dt_s, ref, proj, errors)
            self.n_saturated += saturated
            status = (STATUS_SLIP_BEYOND_STEERING if self.slip_limit
                      else STATUS_SATURATED if saturated else STATUS_TRACKING)
        if self._watch.update(t_s, x, y, v) or self._cannot_move:
            status = STATUS_BLOCKED
        if self.estimator is not None:   # until told otherwise, the output is applied
            self.estimator.command_applied(v, rate)
        return ControlOutput(v, rate, status, errors, saturated, self.weights)

    def _estimated(self, q: FloatArray, dt_s: float) -> FloatArray:
        """``q`` filtered by the estimator (as it is without one).

        The estimator predicts with the command applied since the last step: a controller's
        slip observer holds it when the controller keeps one (it is told every command).
        """
        estimator = self.estimator
        if estimator is None:
            return q
        observer = getattr(self, 'observer', None)
        if isinstance(observer, SlipObserver):
            estimator.command_applied(observer.last_speed_m_s, observer.last_steer_rate_rad_s)
        return estimator.update(q, dt_s).copy()

    def _slip_left_m_s(self) -> float:
        """The lateral slip the controller's observer estimates [m/s] (0 without one)."""
        observer = getattr(self, 'observer', None)
        return observer.slip_left_m_s if isinstance(observer, SlipObserver) else 0.0

    def _first_projection(self, path: ReferencePath, x: float, y: float, theta: float
                          ) -> Projection:
        """The first projection on a path: global, or at the path's start when that is off it.

        Off = beyond the approach's leave distance or heading.
        """
        proj = path.project(x, y, theta)
        if self.approach is not None:
            st = self.approach.settings
            if (abs(proj.cross_track_m) > st.leave_distance_m
                    or abs(proj.heading_error_rad) > st.leave_heading_rad):
                proj = path.project(x, y, theta, 0.0)
        return proj

    # --- for the controllers ------------------------------------------------------------
    def _end_s(self, path: ReferencePath) -> float:
        """Arc length from which the path counts as finished [m]."""
        return path.length_m - self.config.finish.tolerance_m

    def _end_reached(self, t_s: float, proj: Projection, path: ReferencePath) -> bool:
        """Past the schedule and at the end of the path, or no progress for the timeout."""
        if proj.s_m > self._best_s + _MOVED_M:
            self._best_s, self._t_best_s = proj.s_m, t_s
        if t_s < path.t_end_s:
            return False
        timeout = self.config.finish.timeout_s
        if proj.s_m >= self._end_s(path):
            return True
        # past the timeout: stop if no progress (with the approach) or anyway (paper_adp)
        return t_s >= path.t_end_s + timeout and (self.approach is None
                                                  or t_s - self._t_best_s >= timeout)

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
