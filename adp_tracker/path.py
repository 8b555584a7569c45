"""Reference paths: vineyard generator, q_d(t) and q̇_d(t), any-path parametrization, projection.

ROS-free. Conventions (see docs/reference.md):

- q = [x, y, θ, δ]: rear-axle position [m] in the ``odom`` frame, heading θ [rad] continuous
  (unwrapped), steering angle δ = atan(L·κ) [rad]; L = wheelbase [m], κ = path curvature [1/m],
  positive = turning left.
- A path is a geometry (x, y, θ, κ as functions of arc length s) plus a time profile s(t).
  Stamped paths (poses with header stamps) take s(t) from the stamps; unstamped ones from a
  constant speed.
- δ_d jumps where the curvature jumps (line/arc joins): the reference is right-continuous
  there (the value of the piece being entered) and δ̇_d carries no impulse (it is the derivative
  inside the pieces, 0 on lines and arcs).
- Cross-track error is positive when the robot is LEFT of the path.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
import math
from pathlib import Path as FilePath
from typing import Any

import numpy as np

TWO_PI = 2.0 * math.pi
#: consecutive positions closer than this [m] are repeated points (dropped with a warning)
DUPLICATE_TOL_M = 1e-6
#: default projection window behind / ahead of the progress hint [m]
WINDOW_BACK_M = 2.0
WINDOW_AHEAD_M = 3.0


#: positions beyond this [m] are refused by ReferencePath.project
MAX_COORDINATE_M = 1.0e9


class PathError(ValueError):
    """A path that cannot be built or used (empty, NaN, stamps going backwards, cusps...)."""


def wrap_angle(a: Any) -> Any:
    """Angle(s) wrapped into (-π, π]; floats in, float out; arrays in, array out."""
    if isinstance(a, float | int):
        return math.pi - math.fmod(math.fmod(math.pi - a, TWO_PI) + TWO_PI, TWO_PI)
    arr = np.asarray(a, dtype=float)
    return math.pi - np.mod(math.pi - arr, TWO_PI)


# ----------------------------------------------------------------------------- configs / samples


@dataclass(frozen=True)
class VineyardConfig:
    """The serpentine field path; defaults = the paper's vineyard (rows along +y from (0, 0)).

    Rows of ``row_length_m`` spaced ``row_spacing_m`` apart, joined by U-turns of
    ``turn_diameter_m``. With a diameter equal to the spacing the turn is a half circle; with a
    smaller diameter it is a quarter circle, a straight connector of (spacing − diameter) and a
    quarter circle; a larger diameter is refused (it would need an omega turn). Turns alternate
    sides, the first one is ``first_turn``. Speed ``speed_m_s`` on rows and ``turn_speed_m_s``
    in turns; the change happens with constant acceleration ``accel_m_s2`` on the row (speed is
    continuous; the ramp ends where the turn begins and starts where it ends).
    """

    n_rows: int = 5
    row_length_m: float = 10.0
    row_spacing_m: float = 5.0
    turn_diameter_m: float = 5.0
    start_x_m: float = 0.0
    start_y_m: float = 0.0
    start_heading_rad: float = math.pi / 2
    first_turn: str = 'right'
    speed_m_s: float = 0.5
    turn_speed_m_s: float = 0.5
    t_start_s: float = 0.0
    accel_m_s2: float = 0.25

    def __post_init__(self) -> None:
        for name in ('row_length_m', 'row_spacing_m', 'turn_diameter_m', 'start_x_m',
                     'start_y_m', 'start_heading_rad', 'speed_m_s', 'turn_speed_m_s',
                     't_start_s', 'accel_m_s2'):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise ValueError(f'{name}: must be a finite number, got {value!r}')
        if not isinstance(self.n_rows, int) or isinstance(self.n_rows, bool) or self.n_rows < 1:
            raise ValueError(f'n_rows: must be an integer >= 1, got {self.n_rows!r}')
        for name in ('row_length_m', 'row_spacing_m', 'turn_diameter_m', 'speed_m_s',
                     'turn_speed_m_s', 'accel_m_s2'):
            if getattr(self, name) <= 0.0:
                raise ValueError(f'{name}: must be > 0, got {getattr(self, name)}')
        if self.first_turn not in ('right', 'left'):
            raise ValueError(f"first_turn: must be 'right' or 'left', got {self.first_turn!r}")
        if self.turn_diameter_m > self.row_spacing_m + 1e-12:
            raise ValueError(
                f'turn_diameter_m: {self.turn_diameter_m} is larger than row_spacing_m '
                f'{self.row_spacing_m}; that needs an omega turn, which is not supported')
        ramp = self.ramp_length_m
        if self.n_rows > 1:
            for i in range(self.n_rows):
                need = ramp * ((i > 0) + (i < self.n_rows - 1))
                if need > self.row_length_m + 1e-12:
                    raise ValueError(
                        f'accel_m_s2: the speed change {self.speed_m_s} -> '
                        f'{self.turn_speed_m_s} m/s needs {ramp:.3f} m per turn, more than '
                        f'the row allows (row_length_m {self.row_length_m})')

    @property
    def ramp_length_m(self) -> float:
        """Distance [m] of each row/turn speed ramp (0 without a slow-down)."""
        return abs(self.speed_m_s ** 2 - self.turn_speed_m_s ** 2) / (2.0 * self.accel_m_s2)


@dataclass(frozen=True, slots=True)
class ReferenceSample:
    """q_d(t) = [x, y, θ (unwrapped), δ] and q̇_d(t); speed [m/s], curvature [1/m]."""

    t_s: float
    s_m: float
    q: np.ndarray
    q_dot: np.ndarray
    speed_m_s: float
    curvature_1_m: float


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


# ----------------------------------------------------------------------------- geometries


class _SegmentGeometry:
    """Exact lines and circular arcs (the generated vineyard path)."""

    def __init__(self, segments: list[tuple[float, float, float, float, float, float]]) -> None:
        # each: (s0, length, x0, y0, theta0, kappa)
        self.segs = segments
        self.s0 = [seg[0] for seg in segments]
        self.length = segments[-1][0] + segments[-1][1]

    def breaks(self) -> list[float]:
        return self.s0 + [self.length]

    def pieces(self) -> list[tuple[float, float, float]]:
        """(s_start, s_end, curvature) of every constant-curvature piece."""
        return [(s0, s0 + ln, k) for s0, ln, _, _, _, k in self.segs]

    def _seg(self, s: float) -> int:
        i = bisect.bisect_right(self.s0, s) - 1
        return 0 if i < 0 else i

    def eval(self, s: float) -> tuple[float, float, float, float, float]:
        """x, y, θ, κ, dκ/ds at arc length s (clamped to [0, length])."""
        s = 0.0 if s < 0.0 else (self.length if s > self.length else s)
        s0, _, x0, y0, th0, k = self.segs[self._seg(s)]
        d = s - s0
        if k == 0.0:
            return x0 + d * math.cos(th0), y0 + d * math.sin(th0), th0, 0.0, 0.0
        th = th0 + k * d
        return (x0 + (math.sin(th) - math.sin(th0)) / k,
                y0 - (math.cos(th) - math.cos(th0)) / k, th, k, 0.0)

    def closest(self, x: float, y: float, s_lo: float, s_hi: float) -> tuple[float, float]:
        """(s, squared distance) of the closest point with s in [s_lo, s_hi]."""
        best_s, best_d2 = s_lo, math.inf
        i = self._seg(s_lo)
        n = len(self.segs)
        while i < n:
            s0, ln, x0, y0, th0, k = self.segs[i]
            if s0 > s_hi:
                break
            a = max(s_lo, s0) - s0
            b = min(s_hi, s0 + ln) - s0
            if b >= a:
                c, sn = math.cos(th0), math.sin(th0)
                if k == 0.0:
                    d = (x - x0) * c + (y - y0) * sn
                    d = a if d < a else (b if d > b else d)
                    px, py = x0 + d * c, y0 + d * sn
                    d2 = (x - px) ** 2 + (y - py) ** 2
                    if d2 < best_d2:
                        best_s, best_d2 = s0 + d, d2
                else:
                    r = 1.0 / abs(k)
                    sg = 1.0 if k > 0.0 else -1.0
                    cx, cy = x0 - sn / k, y0 + c / k
                    phi0 = math.atan2(y0 - cy, x0 - cx)
                    phi = math.atan2(y - cy, x - cx)
                    dphi = math.fmod(math.fmod(sg * (phi - phi0), TWO_PI) + TWO_PI, TWO_PI)
                    cand = [a, b]
                    d = dphi * r
                    if a <= d <= b:
                        cand.append(d)
                    for d in cand:
                        px, py, _, _, _ = self.eval(s0 + d)
                        d2 = (x - px) ** 2 + (y - py) ** 2
                        if d2 < best_d2:
                            best_s, best_d2 = s0 + d, d2
            i += 1
        return best_s, best_d2


class _SampledGeometry:
    """Poses with headings: cubic Hermite positions, heading linear in s, κ constant per interval.

    Exact for any path made of lines and arcs sampled with poses at the joins (the interval
    length is the arc length of the circle through both poses, κ = Δθ / Δs).
    """

    def __init__(self, x: np.ndarray, y: np.ndarray, th: np.ndarray) -> None:
        dx, dy = np.diff(x), np.diff(y)
        chord = np.hypot(dx, dy)
        dth = np.diff(th)
        half = 0.5 * dth
        with np.errstate(invalid='ignore', divide='ignore'):
            ratio = np.where(np.abs(half) < 1e-8, 1.0, half / np.sin(half))
        h = chord * ratio
        s = np.concatenate(([0.0], np.cumsum(h)))
        self.x_arr, self.y_arr = np.asarray(x, float), np.asarray(y, float)
        self.s_arr, self.k_arr, self.h_arr = s, dth / h, h
        self.s = s.tolist()
        self.x, self.y, self.th = self.x_arr.tolist(), self.y_arr.tolist(), list(th)
        self.h, self.k = h.tolist(), self.k_arr.tolist()
        self.c, self.sn = np.cos(th).tolist(), np.sin(th).tolist()
        self.length = float(s[-1])
        self.n = len(self.s)
        self._runs = self._merge_runs()

    def _merge_runs(self) -> _SegmentGeometry | None:
        """Exact line/arc pieces for runs of equal curvature (a line/arc path), else None.

        Used only to speed up the projection; every node must lie within 1e-6 m of its piece.
        """
        k = self.k_arr
        brk = np.flatnonzero(np.abs(np.diff(k)) > 1e-7) + 1
        starts = np.concatenate(([0], brk)).tolist()
        ends = np.concatenate((brk, [len(k)])).tolist()
        if len(starts) > max(8, len(k) // 8):
            return None
        segs = []
        for a, b in zip(starts, ends, strict=True):
            kk = float(np.dot(k[a:b], self.h_arr[a:b]) / (self.s[b] - self.s[a]))
            seg = (self.s[a], self.s[b] - self.s[a], self.x[a], self.y[a], self.th[a],
                   0.0 if abs(kk) < 1e-12 else kk)
            piece = _SegmentGeometry([(0.0,) + seg[1:]])
            for j in range(a, b + 1):
                px, py, _, _, _ = piece.eval(self.s[j] - self.s[a])
                if (px - self.x[j]) ** 2 + (py - self.y[j]) ** 2 > 1e-12:
                    return None
            segs.append(seg)
        return _SegmentGeometry(segs)

    def breaks(self) -> list[float]:
        return list(self.s)

    def pieces(self) -> list[tuple[float, float, float]]:
        return [(self.s[i], self.s[i + 1], self.k[i]) for i in range(self.n - 1)]

    def _interval(self, s: float) -> int:
        i = bisect.bisect_right(self.s, s) - 1
        return 0 if i < 0 else (self.n - 2 if i > self.n - 2 else i)

    def _point(self, i: int, u: float) -> tuple[float, float]:
        h = self.h[i]
        u2 = u * u
        u3 = u2 * u
        h00, h10 = 2 * u3 - 3 * u2 + 1, (u3 - 2 * u2 + u) * h
        h01, h11 = -2 * u3 + 3 * u2, (u3 - u2) * h
        return (h00 * self.x[i] + h10 * self.c[i] + h01 * self.x[i + 1] + h11 * self.c[i + 1],
                h00 * self.y[i] + h10 * self.sn[i] + h01 * self.y[i + 1] + h11 * self.sn[i + 1])

    def eval(self, s: float) -> tuple[float, float, float, float, float]:
        s = 0.0 if s < 0.0 else (self.length if s > self.length else s)
        i = self._interval(s)
        d = s - self.s[i]
        px, py = self._point(i, d / self.h[i])
        k = self.k[i]
        return px, py, self.th[i] + k * d, k, 0.0

    def _closest_in(self, i: int, x: float, y: float) -> tuple[float, float]:
        """(d, squared distance): closest point of interval i, d = arc length from node i.

        Closed form on the interval's own arc (pose i, curvature κ_i), which the Hermite
        curve follows to within ~h⁴κ³; the distance is then taken to the Hermite point.
        """
        c, sn, k, h = self.c[i], self.sn[i], self.k[i], self.h[i]
        dx, dy = x - self.x[i], y - self.y[i]
        a = dx * c + dy * sn
        if abs(k) * h < 1e-9:
            d = a
        else:
            b = -dx * sn + dy * c
            d = math.atan2(k * a, 1.0 - k * b) / k
        d = 0.0 if d < 0.0 else (h if d > h else d)
        px, py = self._point(i, d / h)
        return d, (px - x) ** 2 + (py - y) ** 2

    def closest(self, x: float, y: float, s_lo: float, s_hi: float) -> tuple[float, float]:
        if self._runs is not None:
            return self._runs.closest(x, y, s_lo, s_hi)
        i_lo = self._interval(s_lo)
        i_hi = self._interval(s_hi) + 1  # node index, inclusive
        xs = self.x_arr[i_lo:i_hi + 1]
        ys = self.y_arr[i_lo:i_hi + 1]
        j = i_lo + int(np.argmin((xs - x) ** 2 + (ys - y) ** 2))
        best_s, best_d2 = s_lo, math.inf
        for i in (j - 1, j):
            if i < i_lo or i > i_hi - 1:
                continue
            d, d2 = self._closest_in(i, x, y)
            s = self.s[i] + d
            if s < s_lo or s > s_hi:
                s = min(max(s, s_lo), s_hi)
                px, py, _, _, _ = self.eval(s)
                d2 = (px - x) ** 2 + (py - y) ** 2
            if d2 < best_d2:
                best_s, best_d2 = s, d2
        return best_s, best_d2


# ----------------------------------------------------------------------------- time profiles


class _TimeProfile:
    """s(t) piecewise with constant acceleration between knots (t_k, s_k, v_k, a_k)."""

    def __init__(self, t: list[float], s: list[float], v: list[float], a: list[float]) -> None:
        self.t, self.s, self.v, self.a = t, s, v, a
        self.t_start, self.t_end = t[0], t[-1]

    @classmethod
    def from_speeds(cls, t_start: float, s_knots: list[float],
                    v_knots: list[float]) -> _TimeProfile:
        """Speed v_k at s_k, constant acceleration in between (v linear in t)."""
        t, a = [t_start], []
        for k in range(len(s_knots) - 1):
            ds = s_knots[k + 1] - s_knots[k]
            v0, v1 = v_knots[k], v_knots[k + 1]
            if abs(v1 - v0) < 1e-12:
                a.append(0.0)
                t.append(t[-1] + ds / v0)
            else:
                acc = (v1 * v1 - v0 * v0) / (2.0 * ds)
                a.append(acc)
                t.append(t[-1] + (v1 - v0) / acc)
        a.append(0.0)
        return cls(t, list(s_knots), list(v_knots), a)

    def at(self, t: float) -> tuple[float, float]:
        """(s, v) at time t inside [t_start, t_end)."""
        k = bisect.bisect_right(self.t, t) - 1
        tau = t - self.t[k]
        v, a = self.v[k], self.a[k]
        return self.s[k] + v * tau + 0.5 * a * tau * tau, v + a * tau

    def time_of(self, s: float) -> tuple[float, float]:
        """(t, v) at the first arrival at arc length s."""
        if s <= self.s[0]:
            return self.t[0], self.v[0]
        k = bisect.bisect_left(self.s, s) - 1
        if k >= len(self.s) - 1:
            return self.t[-1], 0.0
        ds = s - self.s[k]
        v, a = self.v[k], self.a[k]
        if a == 0.0:
            tau = ds / v if v > 0.0 else 0.0
        else:
            tau = (-v + math.sqrt(max(v * v + 2.0 * a * ds, 0.0))) / a
        return self.t[k] + tau, v + a * tau


class _StampProfile:
    """s(t) through stamped poses: monotone cubic Hermite (Fritsch–Carlson knot speeds).

    Exact for constant speed, within ~1e-5 m of a constant-acceleration ramp sampled every
    5 cm, speed continuous; waits (repeated positions) stay waits.
    """

    def __init__(self, t: np.ndarray, s: np.ndarray) -> None:
        dt = np.diff(t)
        m = np.diff(s) / dt
        d = np.empty(len(t))
        d[0], d[-1] = m[0], m[-1]
        if len(m) > 1:
            h0, h1, m0, m1 = dt[:-1], dt[1:], m[:-1], m[1:]
            w1, w2 = 2.0 * h1 + h0, h1 + 2.0 * h0
            with np.errstate(divide='ignore', invalid='ignore'):
                hm = (w1 + w2) / (w1 / m0 + w2 / m1)
            d[1:-1] = np.where((m0 > 0.0) & (m1 > 0.0), hm, 0.0)
        self.t, self.s, self.v = t.tolist(), s.tolist(), d.tolist()
        self.t_start, self.t_end = self.t[0], self.t[-1]

    def _eval(self, k: int, tau: float) -> tuple[float, float]:
        h = self.t[k + 1] - self.t[k]
        u = tau / h
        u2, u3 = u * u, u * u * u
        s0, s1, v0, v1 = self.s[k], self.s[k + 1], self.v[k], self.v[k + 1]
        s = ((2 * u3 - 3 * u2 + 1) * s0 + (u3 - 2 * u2 + u) * h * v0
             + (-2 * u3 + 3 * u2) * s1 + (u3 - u2) * h * v1)
        v = ((6 * u2 - 6 * u) * (s0 - s1) / h + (3 * u2 - 4 * u + 1) * v0
             + (3 * u2 - 2 * u) * v1)
        return s, v

    def at(self, t: float) -> tuple[float, float]:
        k = bisect.bisect_right(self.t, t) - 1
        k = len(self.t) - 2 if k > len(self.t) - 2 else k
        return self._eval(k, t - self.t[k])

    def time_of(self, s: float) -> tuple[float, float]:
        if s <= self.s[0]:
            return self.t[0], self.v[0]
        k = bisect.bisect_left(self.s, s) - 1
        if k >= len(self.s) - 1:
            return self.t[-1], 0.0
        h = self.t[k + 1] - self.t[k]
        lo, hi = 0.0, h
        tau = h * (s - self.s[k]) / (self.s[k + 1] - self.s[k])
        for _ in range(60):  # safeguarded Newton on the monotone cubic
            val, v = self._eval(k, tau)
            f = val - s
            if abs(f) < 1e-12:
                break
            if f > 0.0:
                hi = tau
            else:
                lo = tau
            nxt = tau - f / v if v > 0.0 else -1.0
            tau = nxt if lo < nxt < hi else 0.5 * (lo + hi)
        return self.t[k] + tau, self._eval(k, tau)[1]


# ----------------------------------------------------------------------------- the path


class ReferencePath:
    """A reference q_d(t): geometry over arc length plus a time profile s(t).

    Built by :func:`vineyard_path` or :func:`path_from_arrays`, not directly. Attributes:
    ``wheelbase_m``, ``length_m``, ``t_start_s``, ``t_end_s``, ``stamped`` (time from the poses'
    stamps), ``warnings`` (what was repaired while building, e.g. dropped repeated poses),
    ``window_back_m`` / ``window_ahead_m`` (projection window around the progress hint).
    """

    def __init__(self, geometry: _SegmentGeometry | _SampledGeometry,
                 profile: _TimeProfile | _StampProfile,
                 wheelbase_m: float, *, stamped: bool, warnings: tuple[str, ...] = (),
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
        self.t_start_s = float(profile.t_start)
        self.t_end_s = float(profile.t_end)
        self.stamped = stamped
        self.warnings = tuple(warnings)
        self.window_back_m = float(window_back_m)
        self.window_ahead_m = float(window_ahead_m)

    def __repr__(self) -> str:
        return (f'ReferencePath(length_m={self.length_m:.3f}, t=[{self.t_start_s:.3f}, '
                f'{self.t_end_s:.3f}] s, stamped={self.stamped}, '
                f'{type(self._geo).__name__[1:]})')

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
        if t_s < self.t_start_s:
            return self._make(t_s, 0.0, 0.0)
        if t_s >= self.t_end_s:
            return self._make(t_s, self.length_m, 0.0)
        s, v = self._prof.at(t_s)
        return self._make(t_s, min(max(s, 0.0), self.length_m), v)

    def sample_s(self, s_m: float) -> ReferenceSample:
        """The reference at arc length ``s_m`` (clamped); ``t_s`` is its arrival time."""
        if not math.isfinite(s_m):
            raise ValueError(f's_m: must be finite, got {s_m}')
        s = min(max(s_m, 0.0), self.length_m)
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
            s_lo = max(0.0, min(s_hint_m, self.length_m) - self.window_back_m)
            s_hi = min(self.length_m, max(s_hint_m, 0.0) + self.window_ahead_m)
        s, _ = self._geo.closest(x_m, y_m, s_lo, s_hi)
        px, py, th, k, _ = self._geo.eval(s)
        c, sn = math.cos(th), math.sin(th)
        cross = -sn * (x_m - px) + c * (y_m - py)
        if theta_rad is None:
            he = math.nan
        else:
            he = math.pi - math.fmod(math.fmod(math.pi - theta_rad + th, TWO_PI) + TWO_PI,
                                     TWO_PI)
        return Projection(s, px, py, th, k, cross, he)

    def to_arrays(self, spacing_m: float = 0.05) -> dict[str, np.ndarray]:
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

    def curvature_pieces(self) -> list[tuple[float, float, float]]:
        """(s_start, s_end, κ) of the constant-curvature pieces [m, m, 1/m]."""
        return self._geo.pieces()


# ----------------------------------------------------------------------------- builders


def vineyard_path(config: VineyardConfig, wheelbase_m: float = 0.8) -> ReferencePath:
    """The analytic serpentine path of ``config`` (exact lines and arcs)."""
    segs: list[tuple[float, float, float, float, float, float]] = []
    x, y, th, s = config.start_x_m, config.start_y_m, config.start_heading_rad, 0.0

    def add(length: float, k: float) -> None:
        nonlocal x, y, th, s
        if length <= 0.0:
            return
        segs.append((s, length, x, y, th, k))
        geo = _SegmentGeometry([(0.0, length, x, y, th, k)])
        x, y, th, _, _ = geo.eval(length)
        s += length

    r = 0.5 * config.turn_diameter_m
    connector = config.row_spacing_m - config.turn_diameter_m
    turn_spans: list[tuple[float, float]] = []
    side = -1.0 if config.first_turn == 'right' else 1.0
    for row in range(config.n_rows):
        add(config.row_length_m, 0.0)
        if row == config.n_rows - 1:
            break
        k = side / r
        start = s
        if connector <= 1e-12:
            add(math.pi * r, k)
        else:
            add(0.5 * math.pi * r, k)
            add(connector, 0.0)
            add(0.5 * math.pi * r, k)
        turn_spans.append((start, s))
        side = -side
    geo = _SegmentGeometry(segs)
    # speed knots: rows at speed, turns at turn speed, ramps on the rows
    v_row, v_turn, ramp = config.speed_m_s, config.turn_speed_m_s, config.ramp_length_m
    s_kn, v_kn = [0.0], [v_row]
    for a, b in turn_spans:
        if ramp > 0.0:
            s_kn += [a - ramp, a, b, b + ramp]
            v_kn += [v_row, v_turn, v_turn, v_row]
        else:
            s_kn += [a, b]
            v_kn += [v_row, v_row]
    s_kn.append(geo.length)
    v_kn.append(v_row)
    keep_s, keep_v = [s_kn[0]], [v_kn[0]]
    for sk, vk in zip(s_kn[1:], v_kn[1:], strict=True):
        if sk - keep_s[-1] > 1e-12:
            keep_s.append(sk)
            keep_v.append(vk)
    prof = _TimeProfile.from_speeds(config.t_start_s, keep_s, keep_v)
    return ReferencePath(geo, prof, wheelbase_m, stamped=False)


def _column(arrays: dict, key: str) -> np.ndarray | None:
    if key not in arrays or arrays[key] is None:
        return None
    return np.asarray(arrays[key], dtype=float).ravel()


def path_from_arrays(arrays: dict, wheelbase_m: float = 0.8, speed_m_s: float = 0.5,
                     stamped: bool | None = None, *, t_start_s: float = 0.0,
                     headings: str = 'auto', max_spacing_m: float = 0.25,
                     resample_m: float = 0.05) -> ReferencePath:
    """A reference from pose arrays ``t_s``, ``x_m``, ``y_m``, ``yaw_rad`` (t_s, yaw optional).

    ``stamped`` None = stamped when ``t_s`` is present and any stamp is non-zero. Stamped paths
    follow the stamps (piecewise constant speed between poses); unstamped ones run at
    ``speed_m_s`` from ``t_start_s``. ``headings``: 'poses' (use ``yaw_rad``), 'tangents'
    (from a cubic spline through the positions) or 'auto' (poses when given and consistent with
    the direction of travel, else tangents, with a warning). Poses further apart than
    ``max_spacing_m`` are first resampled every ``resample_m`` along a cubic (Hermite, when
    headings are known) spline. Consecutive repeated positions are dropped (listed in
    ``warnings``; a stamped repeat keeps its time: the reference waits there).
    """
    x, y = _column(arrays, 'x_m'), _column(arrays, 'y_m')
    if x is None or y is None:
        raise PathError('path arrays need x_m and y_m')
    n = len(x)
    if n == 0:
        raise PathError('empty path: no poses')
    yaw, t = _column(arrays, 'yaw_rad'), _column(arrays, 't_s')
    for key, col in (('y_m', y), ('yaw_rad', yaw), ('t_s', t)):
        if col is not None and len(col) != n:
            raise PathError(f'{key} has {len(col)} entries, x_m has {n}')
    for key, col in (('x_m', x), ('y_m', y), ('yaw_rad', yaw), ('t_s', t)):
        if col is not None and not np.all(np.isfinite(col)):
            bad = int(np.flatnonzero(~np.isfinite(col))[0])
            raise PathError(f'{key}[{bad}] is not finite ({col[bad]})')
    if n < 2:
        raise PathError('a path needs at least two poses, got one')
    if headings not in ('auto', 'poses', 'tangents'):
        raise PathError(f"headings: must be 'auto', 'poses' or 'tangents', got {headings!r}")
    if headings == 'poses' and yaw is None:
        raise PathError("headings='poses' but the arrays have no yaw_rad")
    if stamped is None:
        stamped = t is not None and bool(np.any(t != 0.0))
    if stamped and t is None:
        raise PathError('stamped=True but the arrays have no t_s')
    if not stamped and not (math.isfinite(speed_m_s) and speed_m_s > 0.0):
        raise PathError(f'speed_m_s: must be > 0 for an unstamped path, got {speed_m_s}')
    warnings: list[str] = []
    if stamped:
        back = np.flatnonzero(np.diff(t) < 0.0)
        if back.size:
            i = int(back[0])
            raise PathError(f'stamps go backwards at pose {i + 1}: {t[i + 1]:.9f} s after '
                            f'{t[i]:.9f} s')
    # drop consecutive repeated positions
    step = np.hypot(np.diff(x), np.diff(y))
    keep = np.concatenate(([True], step > DUPLICATE_TOL_M))
    if not np.all(keep):
        warnings.append(f'dropped {int(np.sum(~keep))} repeated pose(s) (first at index '
                        f'{int(np.flatnonzero(~keep)[0])})')
    if np.sum(keep) < 2:
        raise PathError('a path needs at least two distinct positions; all poses coincide')
    # each original pose maps to the kept node it repeats
    node_of = np.cumsum(keep) - 1
    xk, yk = x[keep], y[keep]
    tk = t[keep] if stamped else None
    if stamped:
        # a repeat with a later stamp is a wait; equal stamps on different positions: no
        dt = np.diff(tk)
        if np.any(dt <= 0.0):
            i = int(np.flatnonzero(dt <= 0.0)[0])
            raise PathError(f'poses {i} and {i + 1} (after dropping repeats) have the same '
                            f'stamp {tk[i]:.9f} s but different positions (infinite speed)')
    th = None
    if yaw is not None and headings != 'tangents':
        th = _headings_from_poses(xk, yk, yaw[keep], headings == 'poses', warnings)
    chord = np.hypot(np.diff(xk), np.diff(yk))
    u = np.concatenate(([0.0], np.cumsum(chord)))
    if chord.max() > max_spacing_m or th is None:
        xk, yk, th, u_new = _spline_resample(u, xk, yk, th, resample_m
                                             if chord.max() > max_spacing_m else None)
    else:
        u_new = u
    dth = np.diff(th)
    if np.any(np.abs(dth) > 0.5 * math.pi):
        i = int(np.flatnonzero(np.abs(dth) > 0.5 * math.pi)[0])
        raise PathError(f'heading turns by {dth[i]:.3f} rad between poses {i} and {i + 1}: '
                        'cusps and in-place turns are not supported')
    geo = _SampledGeometry(xk, yk, th)
    if stamped:
        # time knots: every original pose (repeats included, as waits) at its node's s
        s_node = np.interp(u[node_of], u_new, geo.s_arr)
        t_all = t
        t_kn, s_kn = [float(t_all[0])], [float(s_node[0])]
        for ti, si in zip(t_all[1:], s_node[1:], strict=True):
            if ti > t_kn[-1]:
                t_kn.append(float(ti))
                s_kn.append(float(si))
        prof = _StampProfile(np.array(t_kn), np.array(s_kn))
    else:
        prof = _TimeProfile.from_speeds(t_start_s, [0.0, geo.length], [speed_m_s, speed_m_s])
    return ReferencePath(geo, prof, wheelbase_m, stamped=bool(stamped), warnings=tuple(warnings))


def _headings_from_poses(x: np.ndarray, y: np.ndarray, yaw: np.ndarray, strict: bool,
                         warnings: list[str]) -> np.ndarray | None:
    """Unwrapped pose headings, or None (auto mode) when they disagree with the travel."""
    th = np.unwrap(yaw)
    mid = th[:-1] + 0.5 * np.diff(th)
    travel = np.arctan2(np.diff(y), np.diff(x))
    dev = np.abs(wrap_angle(travel - mid))
    worst = float(dev.max())
    if worst > 0.5 * math.pi:
        i = int(np.argmax(dev))
        msg = (f'pose headings disagree with the direction of travel by {worst:.2f} rad '
               f'at pose {i}: driving backwards is not supported')
        if strict:
            raise PathError(msg)
        warnings.append(msg + '; using tangent headings instead')
        return None
    if worst > 0.5:
        if strict:
            warnings.append(f'pose headings differ from the direction of travel by up to '
                            f'{worst:.2f} rad')
            return th
        warnings.append(f'pose headings differ from the direction of travel by up to '
                        f'{worst:.2f} rad; using tangent headings instead')
        return None
    return th


def _spline_resample(u: np.ndarray, x: np.ndarray, y: np.ndarray, th: np.ndarray | None,
                     resample_m: float | None):
    """Spline through the points (chord parameter u); optionally denser; tangent headings."""
    from scipy.interpolate import CubicHermiteSpline, CubicSpline

    pts = np.column_stack((x, y))
    if th is not None:
        spl = CubicHermiteSpline(u, pts, np.column_stack((np.cos(th), np.sin(th))))
    elif len(u) >= 4:
        spl = CubicSpline(u, pts, bc_type='not-a-knot')
    elif len(u) == 3:
        spl = CubicSpline(u, pts, bc_type='natural')
    else:
        spl = CubicSpline(u, pts, bc_type='clamped')
    if resample_m is None:
        u_new = u
    else:
        if not (math.isfinite(resample_m) and resample_m > 0.0):
            raise PathError(f'resample_m: must be > 0, got {resample_m}')
        parts = [u[:1]]
        for a, b in zip(u[:-1], u[1:], strict=True):
            k = max(1, math.ceil((b - a) / resample_m - 1e-9))
            parts.append(a + (b - a) * np.arange(1, k + 1) / k)
        u_new = np.concatenate(parts)
    p = spl(u_new)
    d = spl(u_new, 1)
    heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    if th is not None:
        heading += TWO_PI * round((th[0] - heading[0]) / TWO_PI)
    return p[:, 0], p[:, 1], heading, u_new


def load_waypoints(file_path: str) -> dict[str, np.ndarray]:
    """Waypoints from CSV (header ``x_m,y_m[,yaw_rad][,t_s]``) or YAML (list of such maps).

    YAML may also be a mapping with the list under ``waypoints``. Returns arrays keyed like
    :func:`path_from_arrays` expects; ``t_s`` as in the file (relative or absolute).
    """
    fp = FilePath(file_path)
    if not fp.is_file():
        raise PathError(f'waypoints file not found: {file_path}')
    text = fp.read_text()
    rows: list[dict[str, Any]]
    if fp.suffix.lower() in ('.yaml', '.yml'):
        import yaml

        data = yaml.safe_load(text)
        if isinstance(data, dict):
            data = data.get('waypoints')
        if not isinstance(data, list) or not all(isinstance(r, dict) for r in data):
            raise PathError(f'{file_path}: expected a list of {{x_m, y_m, ...}} maps')
        rows = data
    else:
        import csv

        lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith('#')]
        reader = csv.DictReader(lines)
        if reader.fieldnames is None:
            raise PathError(f'{file_path}: empty waypoints file')
        rows = list(reader)
        names = [f.strip() for f in reader.fieldnames]
        unknown = set(names) - {'x_m', 'y_m', 'yaw_rad', 't_s'}
        if unknown:
            raise PathError(f'{file_path}: unknown column(s) {sorted(unknown)}; the header is '
                            'x_m,y_m[,yaw_rad][,t_s]')
        rows = [{k.strip(): v for k, v in r.items()} for r in rows]
    if not rows:
        raise PathError(f'{file_path}: no waypoints')
    out: dict[str, np.ndarray] = {}
    for key in ('x_m', 'y_m', 'yaw_rad', 't_s'):
        present = [key in r and r[key] not in (None, '') for r in rows]
        if key in ('x_m', 'y_m') and not all(present):
            raise PathError(f'{file_path}: every waypoint needs {key}')
        if any(present):
            if not all(present):
                raise PathError(f'{file_path}: {key} is given for some waypoints only')
            try:
                out[key] = np.array([float(r[key]) for r in rows])
            except (TypeError, ValueError) as exc:
                raise PathError(f'{file_path}: bad {key} value: {exc}') from exc
    return out


def check_feasible(path: ReferencePath, steer_max_rad: float) -> list[str]:
    """Warnings for stretches whose curvature needs more than ``steer_max_rad`` of steering."""
    if not (steer_max_rad > 0.0):
        raise ValueError(f'steer_max_rad: must be > 0, got {steer_max_rad}')
    if steer_max_rad >= 0.5 * math.pi:
        return []
    k_max = math.tan(steer_max_rad) / path.wheelbase_m
    out: list[str] = []
    run: list[float] | None = None
    for a, b, k in path.curvature_pieces() + [(path.length_m, path.length_m, 0.0)]:
        if abs(k) > k_max * (1.0 + 1e-9):
            if run is not None and abs(run[1] - a) < 1e-9:
                run[1], run[2] = b, max(run[2], abs(k))
            else:
                if run is not None:
                    out.append(_infeasible_msg(run, path.wheelbase_m, steer_max_rad))
                run = [a, b, abs(k)]
        elif run is not None:
            out.append(_infeasible_msg(run, path.wheelbase_m, steer_max_rad))
            run = None
    return out


def _infeasible_msg(run: list[float], wheelbase_m: float, steer_max_rad: float) -> str:
    need = math.atan(wheelbase_m * run[2])
    return (f's in [{run[0]:.3f}, {run[1]:.3f}] m: curvature {run[2]:.3f} 1/m (radius '
            f'{1.0 / run[2]:.3f} m) needs |delta| = {need:.3f} rad > steer_max_rad '
            f'{steer_max_rad:.3f}')


def tracking_errors(q: np.ndarray, ref: ReferenceSample, proj: Projection) -> np.ndarray:
    """(7,) errors in interfaces.TRACKING_ERROR_LABELS order (see module docstring)."""
    qd = ref.q
    th = float(q[2])
    e_th = math.pi - math.fmod(math.fmod(math.pi - th + float(qd[2]), TWO_PI) + TWO_PI, TWO_PI)
    he = proj.heading_error_rad
    if he != he:  # NaN: projection made without a heading
        he = math.pi - math.fmod(math.fmod(math.pi - th + proj.heading_rad, TWO_PI) + TWO_PI,
                                 TWO_PI)
    return np.array((q[0] - qd[0], q[1] - qd[1], e_th, q[3] - qd[3], proj.cross_track_m,
                     proj.s_m - ref.s_m, he))
