"""A path the steering can follow: corners beyond the steering limit rounded (ROS-free).

:func:`infeasible_runs` lists the stretches whose curvature needs more than the steering
limit (``first_infeasible_s``: where the first begins). :func:`feasible_path` replaces each
such stretch that is a corner between two straight legs (a polyline vertex, a sharp bend of
less than 0.9·π) by the curve of least deviation the robot can drive: turn outward by α,
inward by |Δ| + 2α, outward by α at the radius R = L / tan(margin·δmax) (the minimax curve:
with instant curvature changes its deviation is R·tan²(|Δ|/4), 0.17·R for a right angle),
the curvature changing linearly over the distance the steering-rate limit needs at the
reference speed there. α and where the curve starts are chosen to end on the outgoing leg
with the smallest largest distance from the corner's legs. Other infeasible stretches (an
arc tighter than the turning circle, a U-turn) are kept: the controller turns at what it has
and rejoins. The time profile is carried over (arc lengths mapped piecewise linearly), so the
schedule keeps its times and waits.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import NDArray

from adp_tracker.path.geometry import SampledGeometry
from adp_tracker.path.profiles import TimeProfile
from adp_tracker.path.reference import ReferencePath

__all__ = ['feasible_path', 'first_infeasible_s', 'infeasible_runs']

FloatArray = NDArray[np.float64]

_MAX_TURN_RAD = 0.9 * math.pi   # sharper bends (U-turns) are not rounded
_LEG_TOL_M = 0.02               # a leg is straight when the path stays this close to it
_STEP_M = 0.005                 # integration step of the rounded curve
_SPACING_M = 0.05               # the new path's pose spacing
_N_ALPHA = 41                   # outward angles tried in [0, π/3]
_PROBE_M = 0.5                  # the legs' directions are taken this far outside the stretch


def infeasible_runs(path: ReferencePath, steer_max_rad: float,
                    merge_gap_m: float = 0.0) -> list[tuple[float, float]]:
    """(s_start, s_end) [m] of the stretches with |κ| > tan(δmax)/L.

    Stretches closer than ``merge_gap_m`` are merged; none with unlimited (≥ π/2) steering.
    """
    if not (steer_max_rad > 0.0):
        raise ValueError(f'steer_max_rad: must be > 0, got {steer_max_rad}')
    if steer_max_rad >= 0.5 * math.pi:
        return []
    k_max = math.tan(steer_max_rad) / path.wheelbase_m * (1.0 + 1e-9)
    geometry = path.geometry
    pieces: Iterable[tuple[float, float]]
    if isinstance(geometry, SampledGeometry):   # poses: one interval each, vectorized
        bad = np.flatnonzero(np.abs(geometry.k_arr) > k_max)
        pieces = zip(geometry.s_arr[bad].tolist(), geometry.s_arr[bad + 1].tolist(),
                     strict=True)
    else:
        pieces = ((a, b) for a, b, k in path.curvature_pieces() if abs(k) > k_max)
    runs: list[tuple[float, float]] = []
    for a, b in pieces:
        if runs and a - runs[-1][1] <= merge_gap_m + 1e-9:
            runs[-1] = (runs[-1][0], b)
        else:
            runs.append((a, b))
    return runs


def first_infeasible_s(path: ReferencePath, steer_max_rad: float) -> float | None:
    """Arc length [m] where the path first needs more steering than ``steer_max_rad``."""
    runs = infeasible_runs(path, steer_max_rad)
    return runs[0][0] if runs else None


@dataclass(frozen=True)
class _Corner:
    """A rounded corner: the original arc lengths it replaces and its poses."""

    s_start_m: float
    s_end_m: float
    x: FloatArray
    y: FloatArray
    theta: FloatArray


class _MappedProfile:
    """A time profile on new arc lengths: s_new = piecewise-linear map of the old s."""

    def __init__(self, profile: TimeProfile, s_old: FloatArray, s_new: FloatArray) -> None:
        self._prof = profile
        self._old, self._new = s_old, s_new

    @property
    def t_start(self) -> float:
        """The wrapped profile's start [s] (it may be delayed: path following)."""
        return self._prof.t_start

    @property
    def t_end(self) -> float:
        """The wrapped profile's end [s]."""
        return self._prof.t_end

    def _slope(self, s_old: float) -> float:
        k = int(np.clip(np.searchsorted(self._old, s_old, side='right') - 1, 0,
                        len(self._old) - 2))
        return float((self._new[k + 1] - self._new[k]) / (self._old[k + 1] - self._old[k]))

    def at(self, t: float) -> tuple[float, float]:
        """(s, v) at time t inside [t_start, t_end)."""
        s, v = self._prof.at(t)
        return float(np.interp(s, self._old, self._new)), v * self._slope(s)

    def time_of(self, s: float) -> tuple[float, float]:
        """(t, v) at the first arrival at arc length s."""
        s_old = float(np.interp(s, self._new, self._old))
        t, v = self._prof.time_of(s_old)
        return t, v * self._slope(s_old)


def _curvature_profile(alpha: float, turn: float, sign: float, kappa: float, ramp_m: float
                       ) -> FloatArray:
    """κ(u) every _STEP_M: −σκ for α/κ, +σκ for (|Δ|+2α)/κ, −σκ for α/κ, ramps of ramp_m."""
    knots = np.cumsum([0.0, alpha / kappa, (turn + 2.0 * alpha) / kappa, alpha / kappa])
    # running integral of the piecewise-constant profile, then a moving average over ramp_m
    values = np.array([-sign * kappa, sign * kappa, -sign * kappa])
    area = np.concatenate(([0.0], np.cumsum(values * np.diff(knots))))
    ramp_m = max(ramp_m, 2.0 * _STEP_M)
    half = 0.5 * ramp_m
    u = np.arange(-half, knots[-1] + half + _STEP_M, _STEP_M)
    lo, hi = np.clip(u - half, 0.0, knots[-1]), np.clip(u + half, 0.0, knots[-1])
    cum = np.interp(hi, knots, area) - np.interp(lo, knots, area)
    return np.asarray(cum / ramp_m, dtype=float)


def _integrate(theta0: float, kappa_u: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Positions (from 0, 0) and headings of a curve of curvature κ(u) every _STEP_M."""
    theta = theta0 + np.concatenate(([0.0], np.cumsum(kappa_u[:-1] * _STEP_M)))
    mid = theta + 0.5 * kappa_u * _STEP_M
    x = np.concatenate(([0.0], np.cumsum(np.cos(mid[:-1]) * _STEP_M)))
    y = np.concatenate(([0.0], np.cumsum(np.sin(mid[:-1]) * _STEP_M)))
    return x, y, theta


def _round_corner(corner: tuple[float, float], th_a: float, th_b: float, radius_m: float,
                  ramp_m: float) -> tuple[float, FloatArray, FloatArray, FloatArray, float]:
    """Largest deviation [m] and the curve (x, y, θ) of the best outward angle."""
    turn, sign = abs(th_b - th_a), math.copysign(1.0, th_b - th_a)
    u1 = np.array((math.cos(th_a), math.sin(th_a)))
    u2 = np.array((math.cos(th_b), math.sin(th_b)))
    n2 = np.array((-u2[1], u2[0]))
    c = np.array(corner)
    best: tuple[float, FloatArray, FloatArray, FloatArray, float] | None = None
    for alpha in np.linspace(0.0, math.pi / 3.0, _N_ALPHA):
        x, y, th = _integrate(th_a, _curvature_profile(alpha, turn, sign, 1.0 / radius_m,
                                                       ramp_m))
        # start on the first leg at C + a·u1 so that the curve ends on the second leg
        a = -float(np.dot((x[-1], y[-1]), n2)) / float(np.dot(u1, n2))
        px, py = c[0] + a * u1[0] + x, c[1] + a * u1[1] + y
        dev = float(np.max(np.minimum(_ray_distance(px, py, c, -u1),
                                      _ray_distance(px, py, c, u2))))
        if best is None or dev < best[0]:
            best = (dev, px, py, th, a)
    if best is None:  # _N_ALPHA > 0
        raise RuntimeError('no outward angle')
    return best


def _ray_distance(x: FloatArray, y: FloatArray, origin: FloatArray, direction: FloatArray
                  ) -> FloatArray:
    """Distance [m] of the points to the ray origin + t·direction, t ≥ 0."""
    dx, dy = x - origin[0], y - origin[1]
    t = np.maximum(dx * direction[0] + dy * direction[1], 0.0)
    return np.asarray(np.hypot(dx - t * direction[0], dy - t * direction[1]))


def _corner_of(path: ReferencePath, run: tuple[float, float], radius_m: float, ramp_m: float
               ) -> _Corner | None:
    """The rounded replacement of the infeasible stretch ``run``, or None (not a corner).

    The legs are taken a little (_PROBE_M) outside the stretch, where a spline through a
    polyline has stopped ringing.
    """
    run = (max(run[0] - _PROBE_M, 0.0), min(run[1] + _PROBE_M, path.length_m))
    xa, ya, th_a, _ = path.point_s(run[0])
    xb, yb, th_b, _ = path.point_s(run[1])
    turn = th_b - th_a
    if not 1e-3 < abs(turn) < _MAX_TURN_RAD:
        return None
    u1 = (math.cos(th_a), math.sin(th_a))
    u2 = (math.cos(th_b), math.sin(th_b))
    cross = u1[0] * u2[1] - u1[1] * u2[0]
    t1 = ((xb - xa) * u2[1] - (yb - ya) * u2[0]) / cross
    corner = (xa + t1 * u1[0], ya + t1 * u1[1])
    _, px, py, th, _ = _round_corner(corner, th_a, th_b, radius_m, ramp_m)
    s_start = run[0] - math.hypot(px[0] - xa, py[0] - ya)
    s_end = run[1] + math.hypot(px[-1] - xb, py[-1] - yb)
    if s_start < _SPACING_M or s_end > path.length_m - _SPACING_M:
        return None   # the rounding would not fit on the path
    for s0, s1, (ox, oy), u in ((s_start, run[0], (xa, ya), u1), (run[1], s_end, (xb, yb), u2)):
        for s in np.linspace(s0, s1, max(2, math.ceil((s1 - s0) / _SPACING_M) + 1)):
            x, y, _, _ = path.point_s(float(s))
            if abs(-(x - ox) * u[1] + (y - oy) * u[0]) > _LEG_TOL_M:
                return None   # the legs are not straight: not a corner to round
    keep = np.unique(np.concatenate((np.arange(0, len(px), round(_SPACING_M / _STEP_M)),
                                     [len(px) - 1])))
    return _Corner(s_start, s_end, px[keep], py[keep], th[keep])


def feasible_path(path: ReferencePath, steer_max_rad: float, steer_rate_max_rad_s: float,
                  steer_margin: float = 0.9) -> ReferencePath:
    """``path`` with its too-sharp corners rounded (module docstring); itself if none.

    ``steer_max_rad`` / ``steer_rate_max_rad_s``: the robot's limits (inf = none);
    ``steer_margin``: share of δmax the rounded corners use.
    """
    if not 0.0 < steer_margin <= 1.0:
        raise ValueError(f'steer_margin: must be in (0, 1], got {steer_margin}')
    radius = path.wheelbase_m / math.tan(min(steer_margin * steer_max_rad, 1.2))
    runs = infeasible_runs(path, steer_max_rad, merge_gap_m=radius)
    corners: list[_Corner] = []
    for run in runs:
        speed = max(path.sample_s(0.5 * (run[0] + run[1])).speed_m_s, 0.1)
        # the steering goes from one lock to the other over ramp_m at the reference speed
        ramp = (2.0 * math.atan(path.wheelbase_m / radius) * speed / steer_rate_max_rad_s
                if math.isfinite(steer_rate_max_rad_s) else 0.0)
        corner = _corner_of(path, run, radius, ramp)
        if corner is not None and (not corners or corner.s_start_m > corners[-1].s_end_m):
            corners.append(corner)
    if not corners:
        return path
    arrays = path.to_arrays(_SPACING_M)
    s_old = arrays['s_m']
    xs, ys, ths = [], [], []
    knot_old = [0.0]
    done = 0.0
    for corner in corners:
        keep = (s_old >= done) & (s_old < corner.s_start_m - 1e-3)
        xs += [arrays['x_m'][keep], corner.x]
        ys += [arrays['y_m'][keep], corner.y]
        ths += [arrays['theta_rad'][keep], corner.theta]
        knot_old += [corner.s_start_m, corner.s_end_m]
        done = corner.s_end_m + 1e-3
    keep = s_old >= done
    xs.append(arrays['x_m'][keep])
    ys.append(arrays['y_m'][keep])
    ths.append(arrays['theta_rad'][keep])
    geometry = SampledGeometry(np.concatenate(xs), np.concatenate(ys), np.concatenate(ths))
    knot_new = [0.0]
    n = 0
    for k, corner in enumerate(corners):
        n += len(xs[2 * k])
        knot_new += [float(geometry.s_arr[n]), float(geometry.s_arr[n + len(corner.x) - 1])]
        n += len(corner.x)
    knot_old.append(path.length_m)
    knot_new.append(geometry.length)
    note = ', '.join(f'{c.s_start_m:.2f}-{c.s_end_m:.2f} m' for c in corners)
    return ReferencePath(
        geometry, _MappedProfile(path.profile, np.array(knot_old), np.array(knot_new)),
        path.wheelbase_m, stamped=path.stamped,
        warnings=(*path.warnings, f'corners beyond the steering limit rounded: {note}'),
        window_back_m=path.window_back_m, window_ahead_m=path.window_ahead_m)
