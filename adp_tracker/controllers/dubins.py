"""Shortest forward paths with a bounded turning radius (Dubins 1957), ROS-free.

:func:`dubins_path` joins two poses (x [m], y [m], θ [rad]) with at most three pieces, each a
left arc (L), right arc (R) or straight (S) of radius ``radius_m``: the shortest of the six
words LSL, RSR, LSR, RSL, RLR, LRL (Shkel & Lumelsky 2001). Every candidate is checked by
following its pieces to the goal, so a word is used only when it really arrives there. The
pieces are :class:`~adp_tracker.path.geometry.Segment` lines and arcs, so a plan is a
:class:`~adp_tracker.path.geometry.SegmentGeometry` (evaluation, closest point).
"""

from __future__ import annotations

from collections.abc import Sequence
import math

from adp_tracker.core.angles import TWO_PI, wrap_angle
from adp_tracker.path.geometry import Segment, SegmentGeometry

__all__ = ['Pose', 'dubins_path', 'segment_end']

#: a planar pose: x [m], y [m], heading θ [rad]
Pose = tuple[float, float, float]

_ARRIVAL_TOL = 1e-6   # a word counts only if it ends this close to the goal (scaled by radius)


def segment_end(segment: Segment) -> Pose:
    """The pose at the end of ``segment``."""
    x, y, th, _, _ = SegmentGeometry([segment._replace(s0_m=0.0)]).eval(segment.length_m)
    return x, y, th


def _mod2pi(a: float) -> float:
    return a % TWO_PI


def _word_lengths(word: str, d: float, a: float, b: float) -> tuple[float, float, float] | None:
    """Piece lengths (radius 1) of ``word`` for distance d, angles α, β; None: no solution."""
    sa, sb, ca, cb = math.sin(a), math.sin(b), math.cos(a), math.cos(b)
    cab = math.cos(a - b)
    if word == 'LSL':
        p2 = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sa - sb)
        if p2 < 0.0:
            return None
        tmp = math.atan2(cb - ca, d + sa - sb)
        return _mod2pi(-a + tmp), math.sqrt(p2), _mod2pi(b - tmp)
    if word == 'RSR':
        p2 = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sb - sa)
        if p2 < 0.0:
            return None
        tmp = math.atan2(ca - cb, d - sa + sb)
        return _mod2pi(a - tmp), math.sqrt(p2), _mod2pi(-b + tmp)
    if word == 'LSR':
        p2 = -2.0 + d * d + 2.0 * cab + 2.0 * d * (sa + sb)
        if p2 < 0.0:
            return None
        p = math.sqrt(p2)
        tmp = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
        return _mod2pi(-a + tmp), p, _mod2pi(-_mod2pi(b) + tmp)
    if word == 'RSL':
        p2 = -2.0 + d * d + 2.0 * cab - 2.0 * d * (sa + sb)
        if p2 < 0.0:
            return None
        p = math.sqrt(p2)
        tmp = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
        return _mod2pi(a - tmp), p, _mod2pi(b - tmp)
    if word == 'RLR':
        c = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sa - sb)) / 8.0
        if abs(c) > 1.0:
            return None
        p = _mod2pi(TWO_PI - math.acos(c))
        t = _mod2pi(a - math.atan2(ca - cb, d - sa + sb) + p / 2.0)
        return t, p, _mod2pi(a - b - t + p)
    # LRL
    c = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sb - sa)) / 8.0
    if abs(c) > 1.0:
        return None
    p = _mod2pi(TWO_PI - math.acos(c))
    t = _mod2pi(-a - math.atan2(ca - cb, d + sa - sb) + p / 2.0)
    return t, p, _mod2pi(_mod2pi(b) - a - t + p)


_WORDS = ('LSL', 'RSR', 'LSR', 'RSL', 'RLR', 'LRL')
_TURN = {'L': 1.0, 'R': -1.0, 'S': 0.0}


def _pieces(start: Pose, word: str, lengths: Sequence[float], radius_m: float) -> list[Segment]:
    pieces = []
    pose = start
    s0 = 0.0
    for letter, length in zip(word, lengths, strict=True):
        piece = Segment(s0, length * radius_m, *pose, _TURN[letter] / radius_m)
        pieces.append(piece)
        pose = segment_end(piece)
        s0 += piece.length_m
    return pieces


def dubins_path(start: Pose, goal: Pose, radius_m: float) -> SegmentGeometry:
    """The shortest forward path from ``start`` to ``goal`` with turns of ``radius_m`` [m].

    Pieces of zero length are dropped (a goal straight ahead is one line). ValueError for a
    radius that is not finite and > 0.
    """
    if not (math.isfinite(radius_m) and radius_m > 0.0):
        raise ValueError(f'radius_m: must be finite and > 0, got {radius_m}')
    dx, dy = goal[0] - start[0], goal[1] - start[1]
    d = math.hypot(dx, dy) / radius_m
    phi = math.atan2(dy, dx) if d > 0.0 else 0.0
    a, b = _mod2pi(start[2] - phi), _mod2pi(goal[2] - phi)
    best: list[Segment] = [Segment(0.0, max(math.hypot(dx, dy), 1e-9), *start, 0.0)]
    best_len = math.inf   # the straight fallback cannot be needed for finite poses
    for word in _WORDS:
        lengths = _word_lengths(word, d, a, b)
        if lengths is None or sum(lengths) >= best_len:
            continue
        pieces = _pieces(start, word, lengths, radius_m)
        ex, ey, eth = segment_end(pieces[-1])
        if (math.hypot(ex - goal[0], ey - goal[1]) > _ARRIVAL_TOL * max(radius_m, 1.0)
                or abs(wrap_angle(eth - goal[2])) > _ARRIVAL_TOL):
            continue
        best, best_len = pieces, sum(lengths)
    kept = [p for p in best if p.length_m > 1e-9] or best[:1]
    s0 = 0.0
    out = []
    for piece in kept:
        out.append(piece._replace(s0_m=s0))
        s0 += piece.length_m
    return SegmentGeometry(out)
