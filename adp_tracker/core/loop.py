"""The closed loop around any controller: one step for the node, the batch runner and replay.

:class:`ControlLoop` is what stands between a measurement and a published command, ROS-free:

1. the odometry gate (:class:`~adp_tracker.core.governor.OdometryGate`): odometry in time order and
   plausible under the limits; a jump is answered with a zero command (``odometry_jump``),
   time going back restarts the controller from its warm start;
2. the controller's step, whose output is checked (a command of two finite numbers, 7 error
   entries, a status of :data:`~adp_tracker.core.statuses.STATUSES`, as many weights as
   ``weight_labels``): an exception or an unusable output is the fault status
   ``controller_fault`` and a zero command, never an exception out of the loop (a controller
   refusing its input with ValueError/ArithmeticError gives ``stale_odometry``, as before);
3. the command governor (:class:`~adp_tracker.core.governor.CommandGovernor`): within the limits
   (``clipped`` when it changed the command), or unbounded (``unbounded_commands``: only
   non-finite commands become zero);
4. the applied command fed back to the controller (``command_applied``: its slip observer
   integrates what was sent, not what it asked for) — here, and nowhere else;
5. the step counts (:class:`LoopHealth`) the node's ``/diagnostics`` report.

Paths (:mod:`adp_tracker.path.arrival`): one given ``from_arrival`` (the controller node: a path
message without usable stamps) is timed from its arrival (the latest odometry's time, the
robot's projection, the last command's speed; at the next step before any odometry). Once
the robot is more than ``catch_up_lag_m`` behind a path's schedule, its speed commands are
capped at ``catch_up_ratio`` × the path's speed until the next path (with limits;
``clipped``), so a robot behind a schedule never races it. A new path mid-run (a replan) is
joined without a jump: for ``JOIN_S`` after it, the speed command changes by at most
``accel_m_s2`` per second (``clipped`` when that holds it). A path refused before it reaches
the loop (:meth:`ControlLoop.refuse_path`, e.g. its frame cannot be transformed) leaves the
loop with no path: a zero command with the refusal's status until the next path.
``mode`` 'path' (path following) delays the schedule whenever the robot is behind it, so the
reference waits at the robot's projection instead of running away on the clock.

:func:`safety_values` turns dotted controller settings, what the robot declares and
``unbounded_commands`` into the values :func:`~adp_tracker.core.governor.safety_settings` reads, so
every runner builds the governor from a scenario exactly as the controller node does from its
parameters.
"""

from __future__ import annotations

from collections.abc import Mapping
import dataclasses
import math
from typing import Any

import numpy as np

from adp_tracker.controllers.api import FloatArray, TrackingController
from adp_tracker.core import governor as gov
from adp_tracker.core.loop_step import LoopHealth, LoopStep, limited_message, output_problem
from adp_tracker.core.scalar import clamp
from adp_tracker.core.status_hold import StatusHold
from adp_tracker.core.statuses import (
    STATUS_APPROACHING,
    STATUS_CLIPPED,
    STATUS_CONTROLLER_FAULT,
    STATUS_NO_PATH,
    STATUS_ODOMETRY_JUMP,
    STATUS_SATURATED,
    STATUS_SLIP_BEYOND_STEERING,
    STATUS_STALE_ODOMETRY,
    STATUS_TRACKING,
)
from adp_tracker.core.vehicle import ActuatorLimits
from adp_tracker.path.arrival import (
    TRACKING_MODES,
    ArrivalTiming,
    DelayedProfile,
    catch_up_cap_m_s,
    following,
    time_from_arrival,
)

__all__ = ['JOIN_S', 'TIME_JUMP_BACK_S', 'ControlLoop', 'LoopHealth', 'LoopStep', 'output_problem',
           'safety_values']

#: odometry older than the last one by more than this [s] means time restarted
TIME_JUMP_BACK_S = 1.0
#: after a replan, the speed command is ramped at the arrival acceleration for this long [s]
JOIN_S = 2.0
#: what a controller may raise when it refuses its input (a bad measurement, not a bug)
_REFUSALS = (ValueError, ArithmeticError, np.linalg.LinAlgError)
_DRIVING = frozenset((STATUS_TRACKING, STATUS_SATURATED, STATUS_APPROACHING,
                      STATUS_SLIP_BEYOND_STEERING))


class ControlLoop:
    """Odometry gate → controller → output check → governor → applied command (module doc).

    ``limits`` None is unbounded; ``period_s`` [s] is the nominal control period (the first
    step's dt and the hold time of a timer-driven command); ``wheelbase_m`` [m] scales the
    odometry plausibility check.
    """

    def __init__(self, controller: TrackingController, limits: ActuatorLimits | None,
                 check: gov.JumpCheck | None = None, *, period_s: float, wheelbase_m: float,
                 time_jump_back_s: float = TIME_JUMP_BACK_S,
                 timing: ArrivalTiming | None = None, mode: str = 'time') -> None:
        if not (math.isfinite(period_s) and period_s > 0.0):
            raise ValueError(f'period_s: must be finite and > 0, got {period_s!r}')
        self.controller = controller
        self.governor = gov.CommandGovernor(limits)
        self.gate = gov.OdometryGate(check, time_jump_back_s)
        self.period_s = float(period_s)
        self.wheelbase_m = float(wheelbase_m)
        self.path: Any = None
        #: the path as given (``path`` is it timed from its arrival when it had no stamps)
        self.given_path: Any = None
        #: ``path`` is ``given_path`` timed from its arrival
        self.from_arrival = False
        self.timing = timing if timing is not None else ArrivalTiming()
        if mode not in TRACKING_MODES:
            raise ValueError(f'mode: must be one of {TRACKING_MODES}, got {mode!r}')
        self.mode = mode
        self._follow = mode == 'path'
        self._delayed: DelayedProfile | None = None   # path following: the schedule's delay
        self._s_hint: float | None = None
        #: (status, reason) of the last path refused before the loop ('' status: none)
        self.refusal = ('', '')
        #: paths taken so far (the first and every replan)
        self.n_paths = 0
        self._arrival_pending = False
        self._cap_m_s = math.inf
        #: the robot fell behind the current path's schedule: speed capped (``_cap_m_s``)
        self.catching_up = False
        self._join: float | None = None   # a replan: ramp until this clock time (nan: unset)
        self.health = LoopHealth()
        #: what the steps report: no flapping (core/status_hold.py); faults never delayed
        self.status_hold = StatusHold()
        self.last_step_s: float | None = None
        self._weight_resets = 0

    # -- configuration ----------------------------------------------------------------------
    def set_controller(self, controller: TrackingController) -> str:
        """Run ``controller`` from now on (new gains), on the current path; '' or why not."""
        self.controller = controller
        self._weight_resets = 0
        self.health.restarts += 1
        self.health.resets_reported = 0
        return self._track(self.path)

    def set_path(self, path: Any, *, from_arrival: bool = False,
                 follow: bool | None = None) -> str:
        """Track ``path``; '' when the controller took it, else why not (the old one kept).

        ``from_arrival``: its schedule is timed from now (the latest odometry), or from the
        next step when no odometry came yet (a path without usable stamps). ``follow``: path
        following for this path (None: ``mode`` says).
        """
        given = path
        timed = from_arrival and path is not None
        if timed and self.gate.last is not None:
            t, x, y, theta = self.gate.last
            path = self._arrival(path, t, x, y, theta)
        self._follow = self.mode == 'path' if follow is None else bool(follow)
        path, delayed = self._following(path)
        problem = self._track(path)
        if problem:
            self._track(self.path)
            return problem
        self._delayed, self._s_hint = delayed, None
        self._join = math.nan if self.path is not None else None   # a replan mid-run
        self.path, self.given_path, self.refusal = path, given, ('', '')
        self.from_arrival = timed
        self._arrival_pending = timed and self.gate.last is None
        self._cap_m_s = catch_up_cap_m_s(given, self.timing) if given is not None else math.inf
        self.catching_up = False
        self.status_hold.reset()
        self.n_paths += 1
        return ''

    @property
    def delay_s(self) -> float:
        """How long path following has held the schedule back so far [s] (0 in time mode)."""
        return self._delayed.delay_s if self._delayed is not None else 0.0

    @property
    def following(self) -> bool:
        """Path following is on for the current path (its schedule waits for the robot)."""
        return self._delayed is not None

    def reference_s_m(self, t_s: float) -> float:
        """Arc length [m] of the current reference point at ``t_s`` [s] (NaN: no path).

        In path following, the delayed schedule's: what a run records for its along-track
        error (RunData.reference_s_m).
        """
        return math.nan if self.path is None else float(self.path.schedule_s(t_s))

    def _following(self, path: Any) -> tuple[Any, DelayedProfile | None]:
        if not self._follow or path is None:
            return path, None
        return following(path)

    def refuse_path(self, status: str, why: str) -> None:
        """A path refused before it got here: no path (a zero command with ``status``)."""
        self.path = self.given_path = None
        self.from_arrival = False
        self.refusal = (status, why)
        self._arrival_pending = False

    def _arrival(self, given: Any, t_s: float, x_m: float, y_m: float, theta_rad: float) -> Any:
        """``given`` timed from ``t_s`` at the robot's projection and the last speed command."""
        s0 = given.project(x_m, y_m, theta_rad).s_m
        return time_from_arrival(given, t_s, s0, self.governor.last_speed_m_s, self.timing)

    def _track(self, path: Any) -> str:
        if path is None:
            return ''
        try:
            self.controller.set_path(path)
        except (ValueError, ArithmeticError, MemoryError) as exc:
            return f'the controller refused the reference path: {exc}'
        return ''

    def restart(self) -> None:
        """The controller back to its warm start on the current path; step history cleared."""
        self.last_step_s = None
        try:
            self.controller.reset()
        except Exception:  # noqa: BLE001 (a plugin's bug must not stop the loop)
            self.health.faults += 1
        self._track(self.path)
        # a path timed from its arrival: timed again from the restarted clock
        self._arrival_pending = self.path is not None and self.from_arrival
        self.catching_up = False
        self._join = None
        self.status_hold.reset()
        if self._delayed is not None:   # time went back: the schedule as given again
            self._delayed.delay_s, self._s_hint = 0.0, None

    # -- one step ---------------------------------------------------------------------------
    def offer(self, t_s: float, x_m: float, y_m: float, theta_rad: float) -> str:
        """The gate's verdict on a finite odometry pose (``restart`` restarts the controller)."""
        verdict = self.gate.offer((t_s, x_m, y_m, theta_rad), self.governor.limits,
                                  self.wheelbase_m)
        if verdict == 'restart':
            self.restart()
        return verdict

    def step_measured(self, t_s: float, q: FloatArray, *,
                      applied: tuple[float, float] | None = None) -> LoopStep | None:
        """Offer ``q`` = [x, y, θ, δ] at ``t_s`` to the gate, then step (or hold on a jump)."""
        pose = (float(q[0]), float(q[1]), float(q[2]))
        verdict = self.offer(t_s, *pose)
        if verdict == 'out_of_order':
            return None
        if verdict == 'jump':
            return self.hold(STATUS_ODOMETRY_JUMP, f'{self.gate.rejected}: rejected')
        return self._step(t_s, q, pose, None, applied)

    def step(self, t_s: float, q: FloatArray, *, clock_s: float | None = None,
             applied: tuple[float, float] | None = None) -> LoopStep | None:
        """The command for state ``q`` = [x, y, θ, δ] measured at ``t_s`` [s].

        ``clock_s`` is the node clock's time for a timer-driven step (default: ``t_s``, one
        step per measurement, the command holding until the next one); None when this clock
        time was answered already (a repeated measurement gets no second command).
        ``applied`` is the command the robot will execute instead of the published one (replay
        of a recorded run): it is what the controller is told.
        """
        return self._step(t_s, q, None, clock_s, applied)

    def _step(self, t_s: float, q: FloatArray, pose: tuple[float, float, float] | None,
              clock_s: float | None, applied: tuple[float, float] | None) -> LoopStep | None:
        """:meth:`step`; ``pose``: (x, y, θ) as floats when the caller converted them already."""
        if self.path is None:
            if self.refusal[0]:
                return self.hold(*self.refusal)
            return self.hold(STATUS_NO_PATH, 'no reference path yet: commanding zero')
        clock = t_s if clock_s is None else clock_s
        last = self.last_step_s
        if last is not None and clock <= last:   # answered already: no schedule work either
            return None
        try:
            if pose is None:
                pose = (float(q[0]), float(q[1]), float(q[2]))
            if self._arrival_pending or self._delayed is not None:
                self._schedule(t_s, *pose)
        except _REFUSALS as exc:   # a position no projection means anything at
            return self.hold(STATUS_STALE_ODOMETRY, f'control step refused its input: {exc}')
        dt = self.period_s if last is None else clock - last
        controller = self.controller
        try:
            out = controller.step(t_s, q, dt)
        except _REFUSALS as exc:
            return self.hold(STATUS_STALE_ODOMETRY, f'control step refused its input: {exc}')
        except Exception as exc:  # noqa: BLE001 (a plugin's bug: a fault, never a crash)
            return self._fault(f'the controller raised {type(exc).__name__}: {exc}')
        problem = output_problem(out, len(controller.weight_labels))
        if problem:
            return self._fault(f'unusable controller output: {problem}')
        self.last_step_s = clock
        hold_s = dt if clock_s is None and 0.0 < dt <= 1.0 else self.period_s
        speed = out.speed_m_s
        governor = self.governor
        bounded = governor.limits is not None
        if not self.catching_up and bounded:
            lag = -float(out.errors[5])    # along-track error: negative = behind
            self.catching_up = lag > self.timing.catch_up_lag_m
        # path following: the reference waits, so never a reason to go faster than the cap
        capped = (self.catching_up or self._delayed is not None) and speed > self._cap_m_s
        capped = capped and bounded
        if capped:   # behind the schedule: catch up at most at the ratio
            speed = self._cap_m_s
        joining = self._join is not None and self._joining(clock) and out.status in _DRIVING
        if joining:   # a replan: no jump in the speed command (a stop is never delayed)
            step_m_s = self.timing.accel_m_s2 * hold_s
            last = governor.last_speed_m_s
            joined = clamp(speed, last - step_m_s, last + step_m_s)
            joining, speed = joined != speed, joined
        cmd = governor.govern(speed, out.steer_rate_rad_s, float(q[3]), hold_s)
        if capped or joining:
            names = ('catch_up',) * capped + ('join',) * joining
            cmd = dataclasses.replace(cmd, clipped=(*names, *cmd.clipped))
        status, message = out.status, ''
        if cmd.clipped:
            if status in (STATUS_TRACKING, STATUS_SATURATED):
                status = STATUS_CLIPPED
            message = limited_message(cmd.clipped, (out.speed_m_s, out.steer_rate_rad_s),
                                      (cmd.speed_m_s, cmd.steer_rate_rad_s))
        self._applied(*(applied or (cmd.speed_m_s, cmd.steer_rate_rad_s)))
        self.health.stepped(status, clock)
        status = self.status_hold.report(status, clock)
        ref_s = self.reference_s_m(t_s) if self._delayed is not None else math.nan
        return LoopStep(cmd.speed_m_s, cmd.steer_rate_rad_s, status, out, cmd.clipped, message,
                        self._weight_reset_message(), ref_s)

    def _schedule(self, t_s: float, x_m: float, y_m: float, theta_rad: float) -> None:
        """A path waiting for its arrival time is timed; path following delays the schedule."""
        if self._arrival_pending:
            timed = self._arrival(self.given_path, t_s, x_m, y_m, theta_rad)
            self._arrival_pending = False
            timed, delayed = self._following(timed)
            if not self._track(timed):
                self.path, self._delayed, self._s_hint = timed, delayed, None
        if self._delayed is not None:    # path following: the reference waits for the robot
            proj = self.path.project(x_m, y_m, theta_rad, self._s_hint)
            self._s_hint = proj.s_m
            target = proj.s_m + self.timing.follow_lead_m
            if target < self.path.length_m:    # near the end: the schedule may end
                self._delayed.hold_at(t_s, target)

    def _joining(self, clock_s: float) -> bool:
        """Within ``JOIN_S`` of the first step on a replanned path."""
        if self._join is None:
            return False
        if math.isnan(self._join):
            self._join = clock_s + JOIN_S
        if clock_s >= self._join:
            self._join = None
            return False
        return True

    def hold(self, status: str, why: str) -> LoopStep:
        """A zero command for ``status``; the controller is told (its observer: no slip)."""
        self.governor.stop()
        self.health.held(status)
        self._applied(0.0, 0.0)
        return LoopStep(0.0, 0.0, self.status_hold.interrupt(status), None, (), why)

    def _fault(self, why: str) -> LoopStep:
        """A controller fault: a zero command, and the controller back to its warm start."""
        try:
            self.controller.reset()
        except Exception:  # noqa: BLE001 (a plugin's bug must not stop the loop)
            self.health.faults += 1
        return self.hold(STATUS_CONTROLLER_FAULT, f'{why}: commanding zero')

    def _applied(self, speed_m_s: float, steer_rate_rad_s: float) -> None:
        try:
            self.controller.command_applied(speed_m_s, steer_rate_rad_s)
        except Exception:  # noqa: BLE001 (a plugin's bug must not stop the loop)
            self.health.faults += 1

    def _weight_reset_message(self) -> str:
        resets = self.controller.n_weight_resets
        if resets <= self._weight_resets:
            return ''
        self._weight_resets = resets
        return (f'critic weights reset to the warm start ({resets} so far): '
                f'{self.controller.last_reset_reason}')


def safety_values(settings: Mapping[str, object], robot: Mapping[str, float],
                  unbounded_commands: bool) -> dict[str, object]:
    """The controller node's safety parameter values from dotted controller ``settings``.

    ``robot`` holds what the robot declares (``robot.*`` names; the node's defaults for the
    others) and ``unbounded_commands`` lifts the limits; the governor's own settings take
    their node defaults. Feed the result to :func:`adp_tracker.core.governor.safety_settings`.
    """
    values: dict[str, object] = {p.name: p.default for p in gov.SAFETY_PARAMETERS}
    values.update(settings)
    values.update(robot)
    values['unbounded_commands'] = bool(unbounded_commands)
    return values
