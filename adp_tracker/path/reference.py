"""The reference q_d(t) (ROS-free): :class:`ReferencePath`, its samples, projection, errors.

q = [x, y, θ, δ]: rear-axle position [m] in ``odom``, heading θ [rad] continuous (unwrapped),
steering δ = atan(L·κ) [rad], L the wheelbase [m], κ the curvature [1/m] (positive = left).
δ_d jumps where κ jumps: the reference is right-continuous there and δ̇_d carries no impulse.
Cross-track error is positive when the robot is LEFT of the path.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import NDArray

from adp_tracker.core.angles import TWO_PI, wrap_angle, wrap_difference
from adp_tracker.core.frozen import fast_init
from adp_tracker.core.scalar import clamp
from adp_tracker.path.errors import PathError
from adp_tracker.path.geometry import CurvaturePiece, Geometry, closest_many, eval_many, libm
from adp_tracker.path.profiles import TimeProfile

__all__ = ['MAX_COORDINATE_M', 'WINDOW_AHEAD_M', 'WINDOW_BACK_M', 'Projection',
           'ReferencePath', 'ReferenceSample', 'tracking_errors']

#: default projection window behind / ahead of the progress hint [m]
WINDOW_BACK_M = 2.0
WINDOW_AHEAD_M = 3.0
#: positions beyond this [m] are refused by ReferencePath.project
MAX_COORDINATE_M = 1.0e9


@fast_init
@dataclass(frozen=True, slots=True)
class ReferenceSample:
    """q_d(t) = [x, y, θ (unwrapped), δ] and q̇_d(t); speed [m/s], curvature [1/m]."""

    t_s: float
    s_m: float
    q: NDArray[np.float64]
    q_dot: NDArray[np.float64]
    speed_m_s: float
    curvature_1_m: float


@fast_init
@dataclass(frozen=True, slots=True)
class Projection:
    """The closest path point to a robot position, and the path-frame errors."""

    s_m: float
    x_m: float
    y_m: float
    heading_rad: float
    curvature_1_m: float
    cross_track_m: float
    heading_error_rad: float


class ReferencePath:
    """A reference q_d(t): geometry over arc length plus a time profile s(t).

    Built by :func:`~adp_tracker.path.vineyard_path` or
    :func:`~adp_tracker.path.path_from_arrays`, not directly. Attributes: ``wheelbase_m``,
    ``length_m``, ``t_start_s``, ``t_end_s``, ``stamped`` (time from the poses' stamps),
    ``warnings`` (what was repaired while building, e.g. dropped repeated poses),
    ``window_back_m`` / ``window_ahead_m`` (projection window around the progress hint).
    """

    def __init__(self, geometry: Geometry, profile: TimeProfile, wheelbase_m: float, *,
                 stamped: bool, warnings: tuple[str, ...] = (),
                 window_back_m: float = WINDOW_BACK_M,
                 window_ahead_m: float = WINDOW_AHEAD_M) -> None:
        if not (math.isfinite(wheelbase_m) and wheelbase_m > 0.0):
            raise PathError(f'wheelbase_m: must be > 0, got {wheelbase_m}')
        if not (window_back_m >= 0.0 and window_ahead_m > 0.0):
            raise PathError('window_back_m must be >= 0 and window_ahead_m > 0')
        self._geo = geometry
        self._prof = profile
        self.wheelbase_m = float(wheelbase_m)
        self.length_m = float(geometry.length)
        self.stamped = stamped
        self.warnings = tuple(warnings)
        self.window_back_m = float(window_back_m)
        self.window_ahead_m = float(window_ahead_m)

    def __repr__(self) -> str:
        return (f'ReferencePath(length_m={self.length_m:.3f}, t=[{self.t_start_s:.3f}, '
                f'{self.t_end_s:.3f}] s, stamped={self.stamped}, '
                f'{type(self._geo).__name__})')

    @property
    def t_start_s(self) -> float:
        """When the schedule starts [s] (the profile's: it may be delayed, path following)."""
        return float(self._prof.t_start)

    @property
    def t_end_s(self) -> float:
        """When the schedule ends [s]."""
        return float(self._prof.t_end)

    @property
    def geometry(self) -> Geometry:
        """The geometry over arc length (read only)."""
        return self._geo

    @property
    def profile(self) -> TimeProfile:
        """The time profile s(t) (read only)."""
        return self._prof

    def _make(self, t: float, s: float, v: float) -> ReferenceSample:
        x, y, th, k, dk = self._geo.eval(s)
        lk = self.wheelbase_m * k
        c, sn = math.cos(th), math.sin(th)
        q = np.array((x, y, th, math.atan(lk)))
        q_dot = np.array((v * c, v * sn, v * k, self.wheelbase_m * dk * v / (1.0 + lk * lk)))
        return ReferenceSample(t, s, q, q_dot, v, k)

    def sample(self, t_s: float) -> ReferenceSample:
        """q_d, q̇_d at time ``t_s`` [s]; at rest on the first/last pose outside the schedule."""
        if not math.isfinite(t_s):
            raise ValueError(f't_s: must be finite, got {t_s}')
        prof = self._prof    # (t_start_s and t_end_s read it every call: it may be delayed)
        if t_s < prof.t_start:
            return self._make(t_s, 0.0, 0.0)
        length = self.length_m
        if t_s >= prof.t_end:
            return self._make(t_s, length, 0.0)
        s, v = prof.at(t_s)
        s = 0.0 if 0.0 > s else s      # clamp(s, 0, length) in comparisons
        return self._make(t_s, length if length < s else s, v)

    def schedule_s(self, t_s: float) -> float:
        """The schedule's arc length at time ``t_s`` [m]: ``sample(t_s).s_m`` without the pose."""
        if not math.isfinite(t_s):
            raise ValueError(f't_s: must be finite, got {t_s}')
        if t_s < self.t_start_s:
            return 0.0
        if t_s >= self.t_end_s:
            return self.length_m
        return clamp(self._prof.at(t_s)[0], 0.0, self.length_m)

    def schedule_many(self, t_s: NDArray[np.float64]) -> NDArray[np.float64]:
        """(N,) :meth:`schedule_s` at each of the times ``t_s`` [s]: the same floats, vectorized.

        Vectorized where the profile evaluates many times at once (``s_many``: pose stamps,
        speed knots), one by one otherwise; a non-finite time raises ValueError as there.
        """
        t = np.asarray(t_s, dtype=float).reshape(-1)
        many = getattr(self._prof, 's_many', None)
        if many is None or not np.isfinite(t).all():
            return np.array([self.schedule_s(tk) for tk in t.tolist()], dtype=float)
        length = self.length_m
        out = np.where(t < self.t_start_s, 0.0, length)
        inside = (t >= self.t_start_s) & (t < self.t_end_s)
        s = many(t[inside])
        s = np.where(0.0 > s, 0.0, s)             # clamp(s, 0, length), exactly as the scalar
        out[inside] = np.where(length < s, length, s)
        return out

    def sample_s(self, s_m: float) -> ReferenceSample:
        """The reference at arc length ``s_m`` (clamped); ``t_s`` is its arrival time."""
        if not math.isfinite(s_m):
            raise ValueError(f's_m: must be finite, got {s_m}')
        s = clamp(s_m, 0.0, self.length_m)
        t, v = self._prof.time_of(s)
        return self._make(t, s, v if s < self.length_m else 0.0)

    def point_s(self, s_m: float) -> tuple[float, float, float, float]:
        """Geometry only at arc length ``s_m`` (clamped): x [m], y [m], θ [rad], κ [1/m]."""
        x, y, th, k, _ = self._geo.eval(s_m)
        return x, y, th, k

    def project(self, x_m: float, y_m: float, theta_rad: float | None = None,
                s_hint_m: float | None = None) -> Projection:
        """Closest path point to (x, y); within [hint − back, hint + ahead] when hinted.

        A position that is not finite or farther than ``MAX_COORDINATE_M`` from the origin
        raises PathError (no projection means anything there, and squares would overflow).
        """
        if not (abs(x_m) <= MAX_COORDINATE_M and abs(y_m) <= MAX_COORDINATE_M):
            raise PathError(f'position ({x_m:.3g}, {y_m:.3g}) m is not finite or out of range')
        if s_hint_m is None:
            s_lo, s_hi = 0.0, self.length_m
        else:
            # max(0, min(hint, L) − back) and min(L, max(hint, 0) + ahead) in comparisons
            length = self.length_m
            s_lo = (length if length < s_hint_m else s_hint_m) - self.window_back_m
            s_lo = s_lo if s_lo > 0.0 else 0.0
            s_hi = (0.0 if 0.0 > s_hint_m else s_hint_m) + self.window_ahead_m
            s_hi = s_hi if s_hi < length else length
        s, _ = self._geo.closest(x_m, y_m, s_lo, s_hi)
        px, py, th, k, _ = self._geo.eval(s)
        c, sn = math.cos(th), math.sin(th)
        cross = -sn * (x_m - px) + c * (y_m - py)
        he = math.nan if theta_rad is None else wrap_difference(theta_rad, th)
        return Projection(s, px, py, th, k, cross, he)

    def q_at_many(self, s_m: NDArray[np.float64]) -> NDArray[np.float64]:
        """(N, 4) q_d = [x, y, θ, δ] at arc lengths ``s_m`` (clamped): ``sample_s(s).q`` each.

        The same numbers as the scalar samples (the time profile is not needed for q).
        """
        s = np.clip(np.asarray(s_m, dtype=float).reshape(-1), 0.0, self.length_m)
        point = eval_many(self._geo, s)
        if point is None:
            return np.array([self.sample_s(v).q for v in s.tolist()]).reshape(-1, 4)
        x, y, th, k = point
        return np.column_stack((x, y, th, libm(math.atan, self.wheelbase_m * k)))

    def project_many(self, x_m: NDArray[np.float64], y_m: NDArray[np.float64],
                     theta_rad: NDArray[np.float64], s_hint_m: NDArray[np.float64]
                     ) -> tuple[NDArray[np.float64], ...] | None:
        """:meth:`project` of every position at once, each with its own hint (NaN: none).

        Returns (s, x, y, heading, curvature, cross-track, heading error) arrays, the same
        numbers as the scalar calls (NaN heading error where θ is NaN), or None for a
        geometry only the scalar loop projects. Positions must be finite and in range.
        """
        x = np.asarray(x_m, dtype=float)
        y = np.asarray(y_m, dtype=float)
        if not np.all((np.abs(x) <= MAX_COORDINATE_M) & (np.abs(y) <= MAX_COORDINATE_M)):
            raise PathError('a position is not finite or out of range')
        hint = np.asarray(s_hint_m, dtype=float)
        free = np.isnan(hint)
        s_lo = np.where(free, 0.0, np.maximum(
            0.0, np.minimum(hint, self.length_m) - self.window_back_m))
        s_hi = np.where(free, self.length_m, np.minimum(
            self.length_m, np.maximum(hint, 0.0) + self.window_ahead_m))
        found = closest_many(self._geo, x, y, s_lo, s_hi)
        point = None if found is None else eval_many(self._geo, found[0])
        if found is None or point is None:
            return None
        px, py, th, k = point
        c, sn = libm(math.cos, th), libm(math.sin, th)
        cross = -sn * (x - px) + c * (y - py)
        he = math.pi - np.fmod(np.fmod(math.pi - np.asarray(theta_rad, dtype=float) + th,
                                       TWO_PI) + TWO_PI, TWO_PI)
        return found[0], px, py, th, k, cross, he

    def to_arrays(self, spacing_m: float = 0.05) -> dict[str, NDArray[np.float64]]:
        """Poses to publish: every piece (segment / interval) split evenly at ≤ ``spacing_m``.

        Keys ``t_s`` (arrival time, absolute), ``x_m``, ``y_m``, ``yaw_rad`` (wrapped) and the
        additions ``s_m``, ``theta_rad`` (unwrapped). The joins are always poses.
        """
        if not (math.isfinite(spacing_m) and spacing_m > 0.0):
            raise PathError(f'spacing_m: must be > 0, got {spacing_m}')
        br = self._geo.breaks()
        ss = [0.0]
        for a, b in zip(br[:-1], br[1:], strict=True):
            n = max(1, math.ceil((b - a) / spacing_m - 1e-9))
            ss.extend(a + (b - a) * j / n for j in range(1, n + 1))
        s_arr = np.array(ss)
        pts = np.array([self._geo.eval(s)[:3] for s in ss])
        # evaluate at the piece's start value at the joins: θ is continuous, only κ jumps
        t_arr = np.array([self._prof.time_of(s)[0] for s in ss])
        return {'t_s': t_arr, 'x_m': pts[:, 0], 'y_m': pts[:, 1],
                'yaw_rad': wrap_angle(pts[:, 2]), 's_m': s_arr, 'theta_rad': pts[:, 2]}

    def curvature_pieces(self) -> list[CurvaturePiece]:
        """(s_start, s_end, κ) of the constant-curvature pieces [m, m, 1/m]."""
        return self._geo.pieces()

    def curvature_piece_arrays(self) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                              NDArray[np.float64]]:
        """:meth:`curvature_pieces` as arrays (s_start, s_end, κ), cheap on long paths."""
        return self._geo.piece_arrays()


def tracking_errors(q: NDArray[np.float64], ref: ReferenceSample,
                    proj: Projection) -> NDArray[np.float64]:
    """(7,) errors in interfaces.TRACKING_ERROR_LABELS order (see the module docstring).

    [e_x, e_y [m], e_θ [rad] (wrapped), e_δ [rad], cross-track [m], along-track [m],
    heading error [rad]]; a projection made without a heading gets it from ``q``.
    """
    x, y, th, de = np.asarray(q, dtype=float).tolist()[:4]   # floats, not numpy scalars
    xd, yd, thd, ded = ref.q.tolist()
    e_th = wrap_difference(th, thd)
    he = proj.heading_error_rad
    if he != he:  # NaN: projection made without a heading
        he = wrap_difference(th, proj.heading_rad)
    return np.array((x - xd, y - yd, e_th, de - ded, proj.cross_track_m, proj.s_m - ref.s_m,
                     he))
