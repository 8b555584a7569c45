"""How much steering a turn's slip feed-forward may take, and the speed that needs (ROS-free).

Under a lateral slip d [m/s] the robot crabs: its body velocity (v_x, d) has the path speed
V = sqrt(v_x² + d²) along the path, and on a curvature κ [1/m] with a yaw slip c [1/m]
(:class:`~adp_tracker.controllers.slip_observer.SlipObserver`) the feed-forward steering is
tan δ = L·(κ·V / v_x − c): the slower the robot, the more steering the turn needs. The
steering the feed-forward may take, :func:`turn_steer_rad`, is derived from the path and the
limit instead of a fixed share of the limit: the path's own steering atan(L·|κ|) plus a share
of the headroom left to δmax, so the feedback always keeps the rest whatever the curvature.
How much that share is depends on how far the robot is off the path
(:func:`headroom_share`): on the path the feed-forward takes most of the headroom (the robot
keeps the schedule's speed in the turn), off it by ``off_path_m`` or more the feedback gets
more of it back to close the error (the turn's speed floor rises).
:func:`turn_speed_floor_m_s` is the lowest forward speed that stays within it,
v_x ≥ |κ·d| / sqrt(T'² − κ²) with T' = tan(δ_turn)/L + sign(κ)·c (none when T' ≤ |κ|: then
the turn is beyond the steering at any speed and the controller turns at what it has).

:func:`slip_beyond_steering` says when the estimated slip is more than the steering can hold at
the schedule's speed (the controller then drives faster than the schedule to make the turn,
or cannot hold the path at all): the status ``slip_beyond_steering``.
"""

from __future__ import annotations

from collections.abc import Mapping
import math
from types import MappingProxyType
from typing import Final

__all__ = ['HEADROOM_OFF_PATH_M', 'HEADROOM_SHARE', 'HEADROOM_SHARE_OFF_PATH', 'SLIP_LIMITS',
           'headroom_share', 'slip_beyond_steering', 'speed_floor_m_s', 'turn_speed_floor_m_s',
           'turn_steer_rad', 'turn_tan_max_1_m']

#: share of the headroom (δmax − the path's own steering) the slip feed-forward may take on
#: the path (``robust.turn_headroom_share``)
HEADROOM_SHARE = 0.75
#: ... and at :data:`HEADROOM_OFF_PATH_M` [m] off it or further
#: (``robust.turn_headroom_share_off_path``, ``robust.turn_headroom_off_path_m``)
HEADROOM_SHARE_OFF_PATH = 0.5
HEADROOM_OFF_PATH_M = 0.2
_STEER_MAX_RAD = 1.5   # never assume more steering than this (unlimited steering)
#: why :func:`slip_beyond_steering` says so: the key it returns → what it means
SLIP_LIMITS: Final[Mapping[str, str]] = MappingProxyType({
    'lateral': 'the lateral slip is at least the path speed: no crab keeps the schedule',
    'crab': 'the crab the lateral slip needs is beyond the largest the controller asks for',
    'steering': "the turn under the slip needs more steering than the limit at the schedule's "
                'speed',
    'steer_rate': "the slip's steering-rate part is at least the steering-rate limit",
})


def headroom_share(cross_track_m: float, on_path: float = HEADROOM_SHARE,
                   off_path: float = HEADROOM_SHARE_OFF_PATH,
                   off_path_m: float = HEADROOM_OFF_PATH_M) -> float:
    """The headroom share [-] the feed-forward may take ``cross_track_m`` [m] off the path.

    ``on_path`` on the path, falling linearly to ``off_path`` (never above ``on_path``) at
    ``off_path_m`` [m] and beyond: the farther off, the more steering the feedback has to
    close the error. A robot on the path under a known slip needs little of it, and every
    share the feed-forward gives up makes the turn's speed floor rise (a lead on the
    schedule the rows then have to close).
    """
    low = off_path if off_path < on_path else on_path
    off = abs(cross_track_m) / off_path_m if off_path_m > 0.0 else math.inf
    share = on_path - (on_path - low) * off if off < 1.0 else low    # NaN: the low share
    return 0.0 if share < 0.0 else 1.0 if share > 1.0 else share


def turn_steer_rad(curvature_1_m: float, steer_max_rad: float, wheelbase_m: float,
                   headroom_share: float = HEADROOM_SHARE) -> float:
    """Steering [rad] a turn of curvature κ [1/m] may use for its feed-forward under slip."""
    limit = min(steer_max_rad, _STEER_MAX_RAD)
    own = math.atan(wheelbase_m * abs(curvature_1_m))
    if own >= limit:
        return limit
    return own + headroom_share * (limit - own)


def turn_tan_max_1_m(curvature_1_m: float, steer_max_rad: float, wheelbase_m: float,
                     headroom_share: float = HEADROOM_SHARE) -> float:
    """tan(δ_turn) / L [1/m] of :func:`turn_steer_rad`: the largest yaw rate per speed."""
    return math.tan(turn_steer_rad(curvature_1_m, steer_max_rad, wheelbase_m,
                                   headroom_share)) / wheelbase_m


def speed_floor_m_s(curvature_1_m: float, slip_left_m_s: float, slip_curvature_1_m: float,
                    tan_max_1_m: float) -> float:
    """Lowest forward speed [m/s] whose crab needs at most ``tan_max_1_m`` (-inf: none).

    tan δ / L = κ·V/v_x − c must stay within ±T: on a left turn c adds to T, on a right one
    it takes from it; no floor when straight, without lateral slip or beyond T.
    """
    kappa = curvature_1_m
    if kappa == 0.0 or slip_left_m_s == 0.0:
        return -math.inf
    t_eff = tan_max_1_m + (slip_curvature_1_m if kappa > 0.0 else -slip_curvature_1_m)
    den = t_eff * t_eff - kappa * kappa
    if t_eff <= 0.0 or den <= 0.0:
        return -math.inf
    return abs(kappa * slip_left_m_s) / math.sqrt(den)


def turn_speed_floor_m_s(curvature_1_m: float, slip_left_m_s: float, slip_curvature_1_m: float,
                         steer_max_rad: float, wheelbase_m: float,
                         headroom_share: float = HEADROOM_SHARE) -> float:
    """Lowest forward speed over ground [m/s] whose crab stays within :func:`turn_steer_rad`.

    -inf when there is no floor (straight, no lateral slip, or a turn beyond the steering).
    """
    return speed_floor_m_s(curvature_1_m, slip_left_m_s, slip_curvature_1_m,
                           turn_tan_max_1_m(curvature_1_m, steer_max_rad, wheelbase_m,
                                            headroom_share))


def slip_beyond_steering(speed_m_s: float, curvature_1_m: float, slip_left_m_s: float,
                         slip_curvature_1_m: float, slip_steer_rate_rad_s: float,
                         steer_tan_max: float, steer_rate_max_rad_s: float, wheelbase_m: float,
                         crab_max_rad: float) -> str:
    """Why the slip is beyond what the steering can hold at the schedule's speed ('' if not).

    At the path speed V = ``speed_m_s`` [m/s] the crab needs the forward speed
    v_x = sqrt(V² − d²) (d the lateral slip [m/s]) and the steering
    tan δ = L·(κ·V/v_x − c) (κ the path's curvature, c the yaw slip [1/m]); the slip is beyond
    the steering when d ≥ V, when the crab atan(d/v_x) exceeds ``crab_max_rad``, when
    |tan δ| exceeds ``steer_tan_max`` (tan δmax) where the path alone (|L·κ|) does not, or
    when the slip's own steering rate [rad/s] reaches ``steer_rate_max_rad_s``. Returns a
    key of :data:`SLIP_LIMITS`. A standing schedule (V ≤ 0) asks nothing of the steering.
    """
    if abs(slip_steer_rate_rad_s) >= steer_rate_max_rad_s:
        return 'steer_rate'
    if not speed_m_s > 0.0:
        return ''
    d = abs(slip_left_m_s)
    if d >= speed_m_s:
        return 'lateral'
    vx = math.sqrt(speed_m_s * speed_m_s - d * d)
    if math.atan2(d, vx) > crab_max_rad:
        return 'crab'
    tan_path = wheelbase_m * curvature_1_m
    if (abs(tan_path * speed_m_s / vx - wheelbase_m * slip_curvature_1_m) > steer_tan_max
            and abs(tan_path) <= steer_tan_max):
        return 'steering'
    return ''
