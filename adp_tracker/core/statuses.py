"""Every status a controller, the control loop and the controller node report (one place).

A status is a plain string (the ``controller_status`` topic carries it as it is): the
controllers' own (``tracking`` … ``blocked``, ``slip_beyond_steering``), the MPC's solver
fallback, and what the control loop adds around any controller — ``clipped`` (the governor
limited the command), ``odometry_jump`` (implausible odometry rejected), ``stale_odometry`` /
``no_path`` (nothing to act on), ``path_frame_unavailable`` (a path whose frame could not be
transformed: refused) and ``controller_fault`` (the controller raised or returned an unusable
output). The loop answers every fault with a zero command. ROS-free, numpy-free.
"""

from __future__ import annotations

from typing import Final

__all__ = ['FAULT_STATUSES', 'HOLD_STATUSES', 'STATUSES', 'STATUS_APPROACHING',
           'STATUS_BLOCKED', 'STATUS_CLIPPED', 'STATUS_CONTROLLER_FAULT', 'STATUS_FINISHED',
           'STATUS_NO_PATH', 'STATUS_ODOMETRY_JUMP', 'STATUS_PATH_FRAME', 'STATUS_SATURATED',
           'STATUS_SLIP_BEYOND_STEERING', 'STATUS_SOLVER_FALLBACK', 'STATUS_STALE_ODOMETRY',
           'STATUS_TRACKING']

STATUS_TRACKING: Final = 'tracking'
#: the controller's own command was clipped by its model's limits
STATUS_SATURATED: Final = 'saturated'
#: tracking, but the estimated slip is more than the steering can hold at the schedule's
#: speed (``turn_margin.slip_beyond_steering``): the controller drives faster than the
#: schedule to make the turn, or cannot hold the path at all
STATUS_SLIP_BEYOND_STEERING: Final = 'slip_beyond_steering'
#: driving the joining manoeuvre to the path (off the path, or recovering from a stall)
STATUS_APPROACHING: Final = 'approaching'
STATUS_FINISHED: Final = 'finished'
#: a fault: the robot cannot proceed (commanded to move, it has not moved for
#: ``approach.blocked_s``; or it gained no arc length for ``finish.timeout_s`` after the
#: schedule ended and was stopped short of the end)
STATUS_BLOCKED: Final = 'blocked'
#: the MPC's QP failed and the unconstrained LQ gain answered instead
STATUS_SOLVER_FALLBACK: Final = 'solver_fallback'
#: no reference path yet: zero command
STATUS_NO_PATH: Final = 'no_path'
#: the last reference path came in a frame that could not be transformed into the odometry's
#: (no tf2_ros, or no transform): refused, the loop has no path: zero command
STATUS_PATH_FRAME: Final = 'path_frame_unavailable'
#: no fresh odometry (or the controller refused its input): zero command
STATUS_STALE_ODOMETRY: Final = 'stale_odometry'
#: the command governor limited the command beyond the controller's own limits
STATUS_CLIPPED: Final = 'clipped'
#: odometry rejected as implausible (it jumped further than the limits allow): zero command
STATUS_ODOMETRY_JUMP: Final = 'odometry_jump'
#: the controller raised, or returned an output of the wrong shape or not finite: zero command
STATUS_CONTROLLER_FAULT: Final = 'controller_fault'

#: every status of ``ControlOutput.status`` and of the ``controller_status`` topic
STATUSES: Final = (STATUS_TRACKING, STATUS_SATURATED, STATUS_APPROACHING, STATUS_FINISHED,
                   STATUS_SLIP_BEYOND_STEERING, STATUS_BLOCKED, STATUS_SOLVER_FALLBACK,
                   STATUS_NO_PATH, STATUS_STALE_ODOMETRY, STATUS_CLIPPED, STATUS_ODOMETRY_JUMP,
                   STATUS_CONTROLLER_FAULT, STATUS_PATH_FRAME)
#: the statuses that report a fault (the robot cannot follow the path)
FAULT_STATUSES: Final = (STATUS_BLOCKED, STATUS_ODOMETRY_JUMP, STATUS_CONTROLLER_FAULT,
                         STATUS_PATH_FRAME)
#: the statuses the loop answers with a zero command whatever the controller would say
HOLD_STATUSES: Final = (STATUS_NO_PATH, STATUS_STALE_ODOMETRY, STATUS_ODOMETRY_JUMP,
                        STATUS_CONTROLLER_FAULT, STATUS_PATH_FRAME)
