"""Approach and recovery for any tracking controller: join the path from any pose (ROS-free).

A tracking law is local: far from the path, heading away from it, or stuck where the path
bends more than the steering allows, it may stand still for good. :class:`Approach` takes
over then. It plans the shortest forward path the turning radius can follow
(:func:`~adp_tracker.controllers.dubins.dubins_path`, radius L / tan(``steer_margin``·δmax))
from the robot to a pose on the path ahead of the robot's progress, drives it by pure
pursuit (look-ahead ``lookahead_m``, continuing on the path after the joining point) at
``speed_m_s``, plans again when pushed off it by more than ``replan_distance_m``, and hands
back to the tracking law once within ``join_distance_m`` of the path with the direction of
travel within ``join_heading_rad`` of it. Under slip the pursuit steers the velocity over
ground, not the heading: its own :class:`~adp_tracker.controllers.slip_observer.SlipObserver`
(configured by ``robust.*``, restarted with each manoeuvre) gives the crab angle χ between
them, and the arc of curvature κ over ground needs tan δ = L·κ·|V| / v_x. So each plan
starts along the course (heading + χ at ``speed_m_s``) with the radius that crab allows,
1 / cos χ wider than without slip (a plan along the heading with the slip-free radius left a
0.45 m/s slip at 0.5 m/s at full lock off the plan, planning again and again).

It starts when the robot is more than ``leave_distance_m`` off the path or heading more than
``leave_heading_rad`` off it, and when the tracking law keeps less than half the schedule's
pace for ``stall_s`` while the schedule is ahead of the robot (a stall; beyond the path's
ends progress counts along its tangent, so driving up to the start is progress). The joining
point is the one of a few candidates 0.5 … 6 turning radii ahead whose plan is shortest: the
robot joins as soon as its turning radius lets it. ``ControllerBase`` runs it for every controller
that sets ``uses_approach`` (all but ``paper_adp``, which stays literal).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import TYPE_CHECKING

from adp_tracker.controllers.dubins import dubins_path
from adp_tracker.controllers.slip_observer import SlipObserver
from adp_tracker.core.angles import wrap_angle
from adp_tracker.core.settings import CheckedSection, setting
from adp_tracker.core.vehicle import VehicleConfig

if TYPE_CHECKING:
    from adp_tracker.controllers.api import FloatArray
    from adp_tracker.controllers.config import RobustSettings
    from adp_tracker.path import Projection, ReferencePath
    from adp_tracker.path.geometry import SegmentGeometry

__all__ = ['Approach', 'ApproachSettings', 'planning_radius_m']

#: joining points are tried this many turning radii ahead of the robot's progress
_TARGET_STEPS = (0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0)
_SEARCH_BACK_M = 0.3          # window of the robot's progress search along the plan
_SEARCH_AHEAD_M = 0.8
_STEER_GAIN_1_S = 5.0         # steering servo δ̇ = k·(δ_des − δ), as the geometric laws
_STEER_PLAN_MAX_RAD = 1.0     # planning steering when the steering is unlimited
_PROGRESS_M = 0.05            # less arc length than this is no progress


@dataclass(frozen=True)
class ApproachSettings(CheckedSection):
    """When a controller hands over to the joining manoeuvre, and how it is driven."""

    enabled: bool = setting(
        True, 'join the path from any pose and recover from stalls with a path the turning '
        'radius can follow (every controller but paper_adp)')
    leave_distance_m: float = setting(
        1.0, 'start a joining manoeuvre when farther than this from the path', 'm',
        min_value=0.0, min_exclusive=True, finite=True)
    leave_heading_rad: float = setting(
        1.2, "start one when the heading is off the path's by more than this", 'rad',
        min_value=0.0, max_value=math.pi, min_exclusive=True)
    join_distance_m: float = setting(
        0.15, 'hand back to the tracking law once this close to the path', 'm',
        min_value=0.0, min_exclusive=True, finite=True)
    join_heading_rad: float = setting(
        0.35, "... with the heading within this of the path's", 'rad', min_value=0.0,
        max_value=math.pi, min_exclusive=True)
    stall_s: float = setting(
        2.0, 'a tracking law gaining no arc length this long while behind its schedule is '
        'replaced by a joining manoeuvre', 's', min_value=0.0, min_exclusive=True)
    blocked_s: float = setting(
        5.0, "commanded to move but not moving for this long: status 'blocked'", 's',
        min_value=0.0, min_exclusive=True)
    steer_margin: float = setting(
        0.8, 'share of the steering limit the joining path is planned with', '-',
        min_value=0.0, max_value=1.0, min_exclusive=True)
    speed_m_s: float = setting(0.5, 'speed along the joining path (within the limits)', 'm/s',
                               min_value=0.0, min_exclusive=True, finite=True)
    lookahead_m: float = setting(0.8, 'pure-pursuit look-ahead along the joining path', 'm',
                                 min_value=0.0, min_exclusive=True, finite=True)
    replan_distance_m: float = setting(
        0.3, 'plan again when this far off the joining path', 'm', min_value=0.0,
        min_exclusive=True, finite=True)
    round_corners: bool = setting(
        True, 'track the path with its corners beyond the steering limit rounded')
    corner_steer_margin: float = setting(
        0.9, 'share of the steering limit the rounded corners use', '-', min_value=0.0,
        max_value=1.0, min_exclusive=True)
    corners_for_slip: bool = setting(
        True, 'robust: round the corners for the lateral slip the observer estimates (a crab '
        'needs V/v_x more steering in a curve), switched where the roundings coincide')

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.join_distance_m >= self.leave_distance_m:
            raise ValueError(f'join_distance_m: must be below leave_distance_m '
                             f'{self.leave_distance_m}, got {self.join_distance_m}')
        if self.join_heading_rad >= self.leave_heading_rad:
            raise ValueError(f'join_heading_rad: must be below leave_heading_rad '
                             f'{self.leave_heading_rad}, got {self.join_heading_rad}')


def planning_radius_m(settings: ApproachSettings, vehicle: VehicleConfig) -> float:
    """Turning radius the joining paths are planned with: L / tan(margin·δmax) [m]."""
    steer = min(settings.steer_margin * vehicle.limits.steer_max_rad, _STEER_PLAN_MAX_RAD)
    return vehicle.wheelbase_m / math.tan(steer)


class Approach:
    """The joining manoeuvre and the stall watch of one controller (see module docstring).

    ``active``: the manoeuvre drives (the tracking law rests); ``n_plans``: plans made so far;
    ``target_s_m``: arc length of the joining point [m].
    """

    def __init__(self, settings: ApproachSettings, vehicle: VehicleConfig,
                 robust: RobustSettings) -> None:
        self.settings = settings
        self._vehicle = vehicle
        self._radius_m = planning_radius_m(settings, vehicle)
        self.observer = SlipObserver(robust, vehicle.limits.steer_rate_max_rad_s)
        self.reset()

    def reset(self) -> None:
        """No manoeuvre, no plan, the stall watch restarted."""
        self.active = False
        self.observer.reset()
        self.n_plans = 0
        self.target_s_m = 0.0
        self._plan: SegmentGeometry | None = None
        self._u_robot = 0.0           # the robot's progress along the plan [m]
        self._best_s = -math.inf      # the stall watch: arc lengths [m] and time [s] of its
        self._ref_s_m = 0.0           # last restart (inf: restart at the next step)
        self._t_best_s = math.inf

    # --- deciding ---------------------------------------------------------------------
    def update(self, t_s: float, q: FloatArray, dt_s: float, proj: Projection,
               path: ReferencePath, ref_s_m: float) -> bool:
        """Decide this step's mode for state ``q`` at time ``t_s`` [s]; True = manoeuvre.

        ``dt_s``: time since the last step [s]; ``proj``: the robot's projection on
        ``path``; ``ref_s_m``: the schedule's arc length now [m].
        """
        st = self.settings
        off = abs(proj.cross_track_m)
        if self.active:
            x, y, theta, delta = (float(v) for v in q)
            self.observer.update(x, y, theta, delta, dt_s)
            course = abs(wrap_angle(proj.heading_error_rad + self._crab_rad()))
            if off < st.join_distance_m and course < st.join_heading_rad:
                self.active = False
                self._best_s, self._ref_s_m, self._t_best_s = proj.s_m, ref_s_m, t_s
            elif self._off_plan(q, proj):
                self._start(q, path, proj.s_m)
            return self.active
        # the stall watch: less than half the schedule's pace for stall_s while it is ahead;
        # it restarts when the robot is level with (or ahead of) the schedule or has kept up.
        # Progress is along the path's tangent line beyond its ends too: a robot driving up
        # to the start from behind makes progress while its projection stays at s = 0.
        s_m = proj.s_m + self._beyond_ends_m(q, proj, path)
        gained = s_m - self._best_s
        if (ref_s_m <= s_m + _PROGRESS_M or t_s < self._t_best_s
                or (gained >= _PROGRESS_M and gained >= 0.5 * (ref_s_m - self._ref_s_m))):
            self._best_s, self._ref_s_m, self._t_best_s = s_m, ref_s_m, t_s
            stalled = False
        else:
            stalled = t_s - self._t_best_s > st.stall_s
        if off > st.leave_distance_m or abs(proj.heading_error_rad) > st.leave_heading_rad \
                or stalled:
            self.active = True
            self.observer.reset()
            self.observer.update(float(q[0]), float(q[1]), float(q[2]), float(q[3]), dt_s)
            self._start(q, path, proj.s_m + (self._radius_m if stalled else 0.0))
        return self.active

    @staticmethod
    def _beyond_ends_m(q: FloatArray, proj: Projection, path: ReferencePath) -> float:
        """The robot's offset along the tangent at the path's start or end [m] (0 between)."""
        if 0.0 < proj.s_m < path.length_m:
            return 0.0
        hp = proj.heading_rad
        along = (math.cos(hp) * (float(q[0]) - proj.x_m)
                 + math.sin(hp) * (float(q[1]) - proj.y_m))
        return min(along, 0.0) if proj.s_m <= 0.0 else max(along, 0.0)

    def _crab_rad(self, speed_m_s: float | None = None) -> float:
        """Direction of the velocity over ground relative to the heading, χ [rad].

        At the commanded ``speed_m_s`` [m/s] under the estimated slip (None: the last one).
        """
        obs = self.observer
        v = obs.last_speed_m_s if speed_m_s is None else speed_m_s
        return math.atan2(obs.slip_left_m_s, max(v + obs.slip_forward_m_s, 0.05))

    def _off_plan(self, q: FloatArray, proj: Projection) -> bool:
        """Farther than ``replan_distance_m`` from the plan (or from the path after it)."""
        plan = self._plan
        limit = self.settings.replan_distance_m
        if plan is None or self._u_robot >= plan.length - 1e-9:
            return abs(proj.cross_track_m) > limit
        u, d2 = plan.closest(float(q[0]), float(q[1]), max(self._u_robot - _SEARCH_BACK_M, 0.0),
                             min(self._u_robot + _SEARCH_AHEAD_M, plan.length))
        self._u_robot = u
        return d2 > limit * limit

    # --- planning ---------------------------------------------------------------------
    def _start(self, q: FloatArray, path: ReferencePath, s_from_m: float) -> None:
        """Plan a joining path from ``q`` to the path beyond arc length ``s_from_m``.

        From the robot's course (heading + the crab χ at the joining speed) with the turning
        radius that crab allows: the plan is the path over ground, and under a lateral slip the
        course turns at the yaw rate v_x·tan δ / L, so the tightest turn over ground is
        |V| / v_x = 1 / cos χ times the one without slip. Without slip the heading and radius.
        """
        chi = self._crab_rad(self.settings.speed_m_s)
        start = (float(q[0]), float(q[1]), float(q[2]) + chi)
        radius = self._radius_m / math.cos(chi)
        s_from = min(max(s_from_m, 0.0), path.length_m)
        best: tuple[float, SegmentGeometry] | None = None
        for step in _TARGET_STEPS:
            s_t = min(s_from + step * radius, path.length_m)
            gx, gy, gth, _ = path.point_s(s_t)
            plan = dubins_path(start, (gx, gy, gth), radius)
            if best is None or plan.length < best[1].length:
                best = (s_t, plan)
            if s_t >= path.length_m:
                break
        if best is None:  # _TARGET_STEPS is not empty
            raise RuntimeError('no joining point')
        self.target_s_m, self._plan = best
        self._u_robot = 0.0
        self.n_plans += 1

    # --- driving ----------------------------------------------------------------------
    def _aim_point(self, path: ReferencePath) -> tuple[float, float]:
        """The pursuit point: ``lookahead_m`` ahead on the plan, then on the path [m]."""
        plan = self._plan
        u = self._u_robot + self.settings.lookahead_m
        plan_length = 0.0 if plan is None else plan.length
        if plan is not None and u <= plan_length:
            x, y, _, _, _ = plan.eval(u)
            return x, y
        s = self.target_s_m + (u - plan_length)
        if s <= path.length_m:
            x, y, _, _ = path.point_s(s)
            return x, y
        ex, ey, eth, _ = path.point_s(path.length_m)
        extra = s - path.length_m
        return ex + extra * math.cos(eth), ey + extra * math.sin(eth)

    def command(self, q: FloatArray, path: ReferencePath, dt_s: float
                ) -> tuple[float, float, bool]:
        """Pure pursuit along the plan: (v [m/s], δ̇ [rad/s], clipped by the limits)."""
        x, y, th, delta = (float(v) for v in q)
        ax, ay = self._aim_point(path)
        dx, dy = ax - x, ay - y
        chi = self._crab_rad()
        c, s = math.cos(th + chi), math.sin(th + chi)
        dist = max(math.hypot(dx, dy), 1e-6)
        alpha = math.atan2(-s * dx + c * dy, c * dx + s * dy)
        limits = self._vehicle.limits
        steer_max = min(limits.steer_max_rad, 0.5 * math.pi - 1e-3)
        # the arc over ground through the aim point; the body crabs along it at χ
        d_des = math.atan(2.0 * self._vehicle.wheelbase_m * math.sin(alpha)
                          / (dist * math.cos(chi)))
        d_des = min(max(d_des, -steer_max), steer_max)
        # slower while the steering still has far to go: the plan is followed more closely
        lag = min(abs(d_des - delta) / steer_max, 1.0)
        v = self.settings.speed_m_s * (1.0 - 0.6 * lag)
        v, rate, saturated = limits.clip_command(v, _STEER_GAIN_1_S * (d_des - delta), delta,
                                                 dt_s)
        self.observer.last_speed_m_s, self.observer.last_steer_rate_rad_s = v, rate
        plan_length = 0.0 if self._plan is None else self._plan.length
        if self._u_robot >= plan_length - 1e-9:   # past the plan: progress along the path
            self._u_robot += max(v, 0.0) * dt_s
        return v, rate, saturated
