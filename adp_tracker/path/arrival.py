"""Timing a path from its arrival, and the bounded catch-up of a schedule (ROS-free).

A path without usable stamps (all zero, or all equal as Nav2 stamps a plan) says where to
drive, not when: :func:`time_from_arrival` schedules it from the time it is received and the
robot's projection onto it, starting at the robot's current speed, with the path's speed
(its ``speed_m_s``) limited by the curvature (lateral acceleration) and the acceleration, and
slowing to a stop at the end. A stamped path keeps its schedule; once the robot is behind it
by more than ``catch_up_lag_m`` (a controller restarted mid-run, a stamped path that arrived
late), :func:`catch_up_cap_m_s` is the speed it may be commanded at most on that path
(``catch_up_ratio`` × the path's speed), so a delay never turns into a race.
docs/reference.md, "Timing from arrival".
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from adp_tracker.path.errors import PathError
from adp_tracker.path.profiles import SpeedProfile, TimeProfile
from adp_tracker.path.reference import ReferencePath

__all__ = ['TRACKING_MODES', 'ArrivalTiming', 'DelayedProfile', 'catch_up_cap_m_s', 'following',
           'path_speed_m_s', 'time_from_arrival']

#: time: the reference runs on the clock (q_d(t)); path: it waits for the robot (following)
TRACKING_MODES = ('time', 'path')

#: grid step of the speed profile along the path [m] (knots also at every curvature join)
_GRID_M = 0.1
_MIN_SPEED_M_S = 1e-3


@dataclass(frozen=True)
class ArrivalTiming:
    """How unstamped paths are timed and how far a late robot may catch up.

    ``accel_m_s2`` [m/s²] ramps the speed (start, slow-downs, the stop at the end);
    ``lateral_accel_m_s2`` [m/s²] limits the speed in curves to √(a_lat/|κ|);
    ``catch_up_ratio`` (≥ 1) caps the speed commands at that multiple of the path's speed
    from the first step the robot is more than ``catch_up_lag_m`` [m] behind the schedule
    to the end of that path (the nominal runs lag at most 0.8 m: never capped);
    ``follow_lead_m`` [m]: in path following, how far the reference may run ahead of the
    robot's projection before it waits (controllers without a speed feedforward, the literal
    paper_adp, move only towards a reference ahead of them).
    """

    accel_m_s2: float = 0.25
    lateral_accel_m_s2: float = 0.5
    catch_up_ratio: float = 1.2
    catch_up_lag_m: float = 2.0
    follow_lead_m: float = 0.25

    def __post_init__(self) -> None:
        for name in ('accel_m_s2', 'lateral_accel_m_s2'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name}: must be finite and > 0, got {value!r}')
        if not (math.isfinite(self.follow_lead_m) and self.follow_lead_m >= 0.0):
            raise ValueError(f'follow_lead_m: must be finite and >= 0, got '
                             f'{self.follow_lead_m!r}')
        if not (math.isfinite(self.catch_up_lag_m) and self.catch_up_lag_m >= 0.0):
            raise ValueError(f'catch_up_lag_m: must be finite and >= 0, got '
                             f'{self.catch_up_lag_m!r}')
        if not (math.isfinite(self.catch_up_ratio) and self.catch_up_ratio >= 1.0):
            raise ValueError(f'catch_up_ratio: must be finite and >= 1, got '
                             f'{self.catch_up_ratio!r}')


def path_speed_m_s(path: ReferencePath) -> float:
    """The path's speed [m/s]: the highest speed of its schedule."""
    speeds = getattr(path.profile, 'v', None)
    if speeds is None:
        return 0.0
    return float(max(speeds))


def catch_up_cap_m_s(path: ReferencePath, timing: ArrivalTiming) -> float:
    """The highest speed command on ``path`` [m/s]: ``catch_up_ratio`` × its speed."""
    return timing.catch_up_ratio * path_speed_m_s(path)


def _grid(path: ReferencePath, s0: float) -> np.ndarray:
    joins = [s for s in path.geometry.breaks() if s0 < s < path.length_m]
    n = max(1, math.ceil((path.length_m - s0) / _GRID_M))
    grid = np.unique(np.concatenate((np.linspace(s0, path.length_m, n + 1), joins)))
    keep = np.concatenate(([True], np.diff(grid) > 1e-6))
    return grid[keep]


def time_from_arrival(path: ReferencePath, t0_s: float, s0_m: float, v0_m_s: float,
                      timing: ArrivalTiming) -> ReferencePath:
    """``path`` scheduled from time ``t0_s`` [s] at arc length ``s0_m`` [m], speed ``v0_m_s``.

    The speed is the path's, at most √(a_lat/|κ|) in curves, ramped at ``accel_m_s2`` from
    ``v0_m_s`` and down to 0 at the end. The geometry is the same object; ``stamped`` False.
    """
    if not (math.isfinite(t0_s) and math.isfinite(s0_m) and math.isfinite(v0_m_s)):
        raise PathError(f'time_from_arrival: t0, s0, v0 must be finite, got {t0_s!r}, '
                        f'{s0_m!r}, {v0_m_s!r}')
    speed = path_speed_m_s(path)
    if not speed > 0.0:
        raise PathError('time_from_arrival: the path has no speed to schedule with')
    s0 = min(max(s0_m, 0.0), path.length_m)
    if path.length_m - s0 < 1e-3:   # at the end already: a last short step to the end
        s0 = max(0.0, path.length_m - 1e-3)
    s = _grid(path, s0)
    mids = 0.5 * (s[:-1] + s[1:])
    kappa = np.array([abs(path.point_s(m)[3]) for m in mids])
    with np.errstate(divide='ignore'):
        seg_cap = np.minimum(speed, np.sqrt(timing.lateral_accel_m_s2 / kappa))
    cap = np.empty(len(s))
    cap[0] = max(min(v0_m_s, speed * timing.catch_up_ratio), 0.0)
    cap[1:-1] = np.minimum(seg_cap[:-1], seg_cap[1:])
    cap[-1] = 0.0
    a2 = 2.0 * timing.accel_m_s2
    ds = np.diff(s)
    v = cap.copy()
    for i in range(1, len(s)):        # forward: accelerate at most a
        v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + a2 * ds[i - 1]))
    for i in range(len(s) - 2, -1, -1):   # backward: brake at most a
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + a2 * ds[i]))
    v[:-1] = np.maximum(v[:-1], _MIN_SPEED_M_S)   # never a stop before the end
    profile = SpeedProfile.from_speeds(float(t0_s), s.tolist(), v.tolist())
    return ReferencePath(path.geometry, profile, path.wheelbase_m, stamped=False,
                         warnings=path.warnings, window_back_m=path.window_back_m,
                         window_ahead_m=path.window_ahead_m)


class DelayedProfile:
    """A time profile run ``delay_s`` [s] later: what path following re-anchors.

    ``delay_s`` only grows (:meth:`hold_at`): the reference never goes back along the path.
    """

    def __init__(self, profile: TimeProfile) -> None:
        self._prof = profile
        self.delay_s = 0.0

    @property
    def t_start(self) -> float:
        """When the delayed schedule starts [s]."""
        return self._prof.t_start + self.delay_s

    @property
    def t_end(self) -> float:
        """When the delayed schedule ends [s]."""
        return self._prof.t_end + self.delay_s

    @property
    def v(self) -> list[float]:
        """The knot speeds of the wrapped profile [m/s] (its path speed)."""
        return list(getattr(self._prof, 'v', [0.0]))

    def at(self, t: float) -> tuple[float, float]:
        """(s, v) at time t inside [t_start, t_end)."""
        return self._prof.at(t - self.delay_s)

    def time_of(self, s: float) -> tuple[float, float]:
        """(t, v) at the first arrival at arc length s."""
        t, v = self._prof.time_of(s)
        return t + self.delay_s, v

    def hold_at(self, t_s: float, s_m: float) -> None:
        """Delay the schedule so that it is at arc length ``s_m`` at ``t_s`` (when behind)."""
        t_arrive = self._prof.time_of(s_m)[0] + self.delay_s
        if t_s > t_arrive:
            self.delay_s += t_s - t_arrive


def following(path: ReferencePath) -> tuple[ReferencePath, DelayedProfile]:
    """``path`` on a :class:`DelayedProfile` (same geometry), and that profile."""
    profile = DelayedProfile(path.profile)
    return ReferencePath(path.geometry, profile, path.wheelbase_m, stamped=path.stamped,
                         warnings=path.warnings, window_back_m=path.window_back_m,
                         window_ahead_m=path.window_ahead_m), profile
