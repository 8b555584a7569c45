"""Path geometries over arc length s (ROS-free): exact lines/arcs and sampled poses.

Both answer the same questions (:class:`Geometry`): the point x [m], y [m], θ [rad],
κ [1/m], dκ/ds [1/m²] at s [m], the constant-curvature pieces, and the closest point to a
position within an s window.
"""

from __future__ import annotations

import bisect
from collections.abc import Callable
import math
from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from adp_tracker.core.angles import TWO_PI

__all__ = ['MANY_MAX_PIECES', 'CurvaturePiece', 'Geometry', 'GeometryPoint', 'SampledGeometry',
           'Segment', 'SegmentGeometry', 'closest_many', 'eval_many', 'libm']

#: x [m], y [m], θ [rad], κ [1/m], dκ/ds [1/m²] at one arc length
GeometryPoint = tuple[float, float, float, float, float]
#: (s_start [m], s_end [m], κ [1/m]) of a constant-curvature piece
CurvaturePiece = tuple[float, float, float]


class Segment(NamedTuple):
    """A line (κ = 0) or circular arc starting at arc length ``s0_m`` at pose (x, y, θ)."""

    s0_m: float
    length_m: float
    x0_m: float
    y0_m: float
    theta0_rad: float
    curvature_1_m: float


class Geometry(Protocol):
    """What :class:`~adp_tracker.path.ReferencePath` needs of a geometry."""

    length: float

    def breaks(self) -> list[float]:
        """Arc lengths [m] of the piece boundaries, 0 and the length included."""
        ...

    def pieces(self) -> list[CurvaturePiece]:
        """(s_start, s_end, curvature) of every constant-curvature piece."""
        ...

    def piece_arrays(self) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                    NDArray[np.float64]]:
        """:meth:`pieces` as three arrays (s_start, s_end, curvature), for long paths."""
        ...

    def eval(self, s: float) -> GeometryPoint:
        """x, y, θ, κ, dκ/ds at arc length s (clamped to [0, length])."""
        ...

    def closest(self, x: float, y: float, s_lo: float, s_hi: float) -> tuple[float, float]:
        """(s, squared distance) of the closest point with s in [s_lo, s_hi]."""
        ...


class SegmentGeometry:
    """Exact lines and circular arcs (the generated vineyard path)."""

    def __init__(self, segments: list[Segment]) -> None:
        self.segs = segments
        self.s0 = [seg[0] for seg in segments]
        self.length = segments[-1][0] + segments[-1][1]

    def breaks(self) -> list[float]:
        """Arc lengths [m] of the segment joins, 0 and the length included."""
        return self.s0 + [self.length]

    def pieces(self) -> list[CurvaturePiece]:
        """(s_start, s_end, curvature) of every constant-curvature piece."""
        return [(s0, s0 + ln, k) for s0, ln, _, _, _, k in self.segs]

    def piece_arrays(self) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                    NDArray[np.float64]]:
        """:meth:`pieces` as three arrays (s_start, s_end, curvature)."""
        arr = np.asarray(self.pieces(), dtype=float).reshape(-1, 3)
        return arr[:, 0], arr[:, 1], arr[:, 2]

    def _seg(self, s: float) -> int:
        i = bisect.bisect_right(self.s0, s) - 1
        return 0 if i < 0 else i

    def eval(self, s: float) -> GeometryPoint:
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
            end = s0 + ln    # max(s_lo, s0) and min(s_hi, end) in comparisons (cheaper)
            a = (s0 if s0 > s_lo else s_lo) - s0
            b = (end if end < s_hi else s_hi) - s0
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


class SampledGeometry:
    """Poses with headings: cubic Hermite positions, heading linear in s, κ constant per interval.

    Exact for any path made of lines and arcs sampled with poses at the joins (the interval
    length is the arc length of the circle through both poses, κ = Δθ / Δs).
    """

    def __init__(self, x: NDArray[np.float64], y: NDArray[np.float64],
                 th: NDArray[np.float64]) -> None:
        dx, dy = np.diff(x), np.diff(y)
        chord = np.hypot(dx, dy)
        dth = np.diff(th)
        half = 0.5 * dth
        with np.errstate(invalid='ignore', divide='ignore'):
            ratio = np.where(np.abs(half) < 1e-8, 1.0, half / np.sin(half))
        h = chord * ratio
        s = np.concatenate(([0.0], np.cumsum(h)))
        self.x_arr: NDArray[np.float64] = np.asarray(x, float)
        self.y_arr: NDArray[np.float64] = np.asarray(y, float)
        self.s_arr, self.k_arr, self.h_arr = s, dth / h, h
        self.s: list[float] = s.tolist()
        self.x: list[float] = self.x_arr.tolist()
        self.y: list[float] = self.y_arr.tolist()
        self.th: list[float] = np.asarray(th, float).tolist()
        self.h: list[float] = h.tolist()
        self.k: list[float] = self.k_arr.tolist()
        self.c: list[float] = np.cos(th).tolist()
        self.sn: list[float] = np.sin(th).tolist()
        self.length = float(s[-1])
        self.n = len(self.s)
        self._runs = self._merge_runs()

    @property
    def line_arc_runs(self) -> SegmentGeometry | None:
        """The exact line/arc pieces the projection uses, or None (curvature varies)."""
        return self._runs

    def _merge_runs(self) -> SegmentGeometry | None:
        """Exact line/arc pieces for runs of equal curvature (a line/arc path), else None.

        Used only to speed up the projection; every node must lie within 1e-6 m of its piece.
        """
        k = self.k_arr
        brk = np.flatnonzero(np.abs(np.diff(k)) > 1e-7) + 1
        starts: list[int] = np.concatenate(([0], brk)).tolist()
        ends: list[int] = np.concatenate((brk, [len(k)])).tolist()
        if len(starts) > max(8, len(k) // 8):
            return None
        segs = []
        for a, b in zip(starts, ends, strict=True):
            kk = float(np.dot(k[a:b], self.h_arr[a:b]) / (self.s[b] - self.s[a]))
            seg = Segment(self.s[a], self.s[b] - self.s[a], self.x[a], self.y[a], self.th[a],
                          0.0 if abs(kk) < 1e-12 else kk)
            piece = SegmentGeometry([seg._replace(s0_m=0.0)])
            for j in range(a, b + 1):
                px, py, _, _, _ = piece.eval(self.s[j] - self.s[a])
                if (px - self.x[j]) ** 2 + (py - self.y[j]) ** 2 > 1e-12:
                    return None
            segs.append(seg)
        return SegmentGeometry(segs)

    def breaks(self) -> list[float]:
        """Arc lengths [m] of the nodes."""
        return list(self.s)

    def pieces(self) -> list[CurvaturePiece]:
        """(s_start, s_end, curvature) of every interval between two nodes."""
        return [(self.s[i], self.s[i + 1], self.k[i]) for i in range(self.n - 1)]

    def piece_arrays(self) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                    NDArray[np.float64]]:
        """:meth:`pieces` as three arrays (views of the node arrays: not to be written)."""
        return self.s_arr[:-1], self.s_arr[1:], self.k_arr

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

    def eval(self, s: float) -> GeometryPoint:
        """x, y, θ, κ, dκ/ds at arc length s (clamped to [0, length])."""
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
        """(s, squared distance) of the closest point with s in [s_lo, s_hi]."""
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


#: the vectorized closest-point search handles up to this many line/arc pieces at once
MANY_MAX_PIECES = 64


def libm(fn: Callable[..., float], *args: NDArray[np.float64]) -> NDArray[np.float64]:
    """``fn`` (a ``math`` function) element-wise: the scalar code's libm, bit for bit.

    numpy's own sin/cos/arctan2 loops may round differently in the last bit (SIMD
    implementations); the projection must give the scalar loop's numbers exactly.
    """
    out = np.frompyfunc(fn, len(args), 1)(*args)
    return np.asarray(out, dtype=float).reshape(np.shape(args[0]))


def segments_eval_many(geo: SegmentGeometry, s: NDArray[np.float64]
                       ) -> tuple[NDArray[np.float64], ...]:
    """x, y, θ, κ of :meth:`SegmentGeometry.eval` at every arc length in ``s`` (same sums)."""
    s = np.clip(np.asarray(s, dtype=float), 0.0, geo.length)
    seg = np.asarray(geo.segs, dtype=float).reshape(-1, 6)
    i = np.maximum(np.searchsorted(np.asarray(geo.s0), s, side='right') - 1, 0)
    s0, x0, y0, th0, k = seg[i, 0], seg[i, 2], seg[i, 3], seg[i, 4], seg[i, 5]
    c0 = libm(math.cos, seg[:, 4])[i]
    sn0 = libm(math.sin, seg[:, 4])[i]
    d = s - s0
    line = k == 0.0
    x, y, th = x0 + d * c0, y0 + d * sn0, th0.copy()
    arc = ~line
    if np.any(arc):
        ka, tha = k[arc], th0[arc] + k[arc] * d[arc]
        th[arc] = tha
        x[arc] = x0[arc] + (libm(math.sin, tha) - sn0[arc]) / ka
        y[arc] = y0[arc] - (libm(math.cos, tha) - c0[arc]) / ka
    return x, y, th, np.where(line, 0.0, k)


def segments_closest_many(geo: SegmentGeometry, x: NDArray[np.float64], y: NDArray[np.float64],
                          s_lo: NDArray[np.float64], s_hi: NDArray[np.float64]
                          ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(s, squared distance) of :meth:`SegmentGeometry.closest` for every (x, y, s_lo, s_hi).

    The same candidates in the same order (per piece in path order: a line's clamped foot;
    an arc's window ends, then its closest point inside the window) and the first minimum
    wins, as in the scalar loop. Only the (state, piece) pairs whose window overlaps the
    piece are evaluated.
    """
    x, y = np.asarray(x, float).reshape(-1), np.asarray(y, float).reshape(-1)
    lo, hi = np.asarray(s_lo, float).reshape(-1), np.asarray(s_hi, float).reshape(-1)
    seg = np.asarray(geo.segs, dtype=float).reshape(-1, 6)
    n_pts, n_seg = x.size, seg.shape[0]
    first = np.maximum(np.searchsorted(np.asarray(geo.s0), lo, side='right') - 1, 0)
    a_all = np.maximum(lo[:, None], seg[None, :, 0]) - seg[None, :, 0]
    b_all = np.minimum(hi[:, None], seg[None, :, 0] + seg[None, :, 1]) - seg[None, :, 0]
    used = ((np.arange(n_seg)[None, :] >= first[:, None]) & (seg[None, :, 0] <= hi[:, None])
            & (b_all >= a_all))
    pt, pc = np.nonzero(used)   # pairs in (state, piece) order
    a, b = a_all[pt, pc], b_all[pt, pc]
    s0, x0, y0, k = seg[pc, 0], seg[pc, 2], seg[pc, 3], seg[pc, 5]
    c = libm(math.cos, seg[:, 4])[pc]
    sn = libm(math.sin, seg[:, 4])[pc]
    xp, yp = x[pt], y[pt]
    d_cand = np.full((pt.size, 3), np.nan)
    d2 = np.full((pt.size, 3), np.inf)
    line = k == 0.0
    foot = (xp[line] - x0[line]) * c[line] + (yp[line] - y0[line]) * sn[line]
    foot = np.where(foot < a[line], a[line], np.where(foot > b[line], b[line], foot))
    d_cand[line, 0] = foot
    d2[line, 0] = ((xp[line] - (x0[line] + foot * c[line])) ** 2
                   + (yp[line] - (y0[line] + foot * sn[line])) ** 2)
    arc = ~line
    if np.any(arc):
        ka = k[arc]
        r = 1.0 / np.abs(ka)
        sg = np.where(ka > 0.0, 1.0, -1.0)
        cx, cy = x0[arc] - sn[arc] / ka, y0[arc] + c[arc] / ka
        phi0 = libm(math.atan2, y0[arc] - cy, x0[arc] - cx)
        phi = libm(math.atan2, yp[arc] - cy, xp[arc] - cx)
        dphi = np.fmod(np.fmod(sg * (phi - phi0), TWO_PI) + TWO_PI, TWO_PI)
        inner = dphi * r
        inside = (a[arc] <= inner) & (inner <= b[arc])
        cand = np.column_stack((a[arc], b[arc], np.where(inside, inner, a[arc])))
        px, py, _, _ = segments_eval_many(geo, (s0[arc][:, None] + cand).reshape(-1))
        dist = ((xp[arc][:, None] - px.reshape(cand.shape)) ** 2
                + (yp[arc][:, None] - py.reshape(cand.shape)) ** 2)
        dist[:, 2] = np.where(inside, dist[:, 2], np.inf)
        d_cand[arc], d2[arc] = cand, dist
    # per state: the first strict minimum over its pairs' candidates, in the loop's order
    flat_d2 = np.full((n_pts, n_seg * 3), np.inf)
    flat_s = np.full((n_pts, n_seg * 3), np.nan)
    cols = pc[:, None] * 3 + np.arange(3)[None, :]
    flat_d2[pt[:, None], cols] = d2
    flat_s[pt[:, None], cols] = s0[:, None] + d_cand
    best = np.argmin(flat_d2, axis=1)
    rows = np.arange(n_pts)
    best_d2 = flat_d2[rows, best]
    best_s = np.where(np.isfinite(best_d2), flat_s[rows, best], lo)
    return best_s, best_d2


def sampled_eval_many(geo: SampledGeometry, s: NDArray[np.float64]
                      ) -> tuple[NDArray[np.float64], ...]:
    """x, y, θ, κ of :meth:`SampledGeometry.eval` at every arc length in ``s`` (same sums)."""
    s = np.clip(np.asarray(s, dtype=float), 0.0, geo.length)
    i = np.clip(np.searchsorted(geo.s_arr, s, side='right') - 1, 0, geo.n - 2)
    d = s - geo.s_arr[i]
    h = geo.h_arr[i]
    u = d / h
    u2 = u * u
    u3 = u2 * u
    h00, h10 = 2 * u3 - 3 * u2 + 1, (u3 - 2 * u2 + u) * h
    h01, h11 = -2 * u3 + 3 * u2, (u3 - u2) * h
    c, sn = np.asarray(geo.c), np.asarray(geo.sn)
    x = h00 * geo.x_arr[i] + h10 * c[i] + h01 * geo.x_arr[i + 1] + h11 * c[i + 1]
    y = h00 * geo.y_arr[i] + h10 * sn[i] + h01 * geo.y_arr[i + 1] + h11 * sn[i + 1]
    k = geo.k_arr[i]
    return x, y, np.asarray(geo.th)[i] + k * d, k


def eval_many(geo: Geometry, s: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...] | None:
    """x, y, θ, κ at every ``s`` as ``geo.eval`` gives them, or None (not vectorized here)."""
    if isinstance(geo, SegmentGeometry):
        return segments_eval_many(geo, s)
    if isinstance(geo, SampledGeometry):
        return sampled_eval_many(geo, s)
    return None


def closest_many(geo: Geometry, x: NDArray[np.float64], y: NDArray[np.float64],
                 s_lo: NDArray[np.float64], s_hi: NDArray[np.float64]
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """``geo.closest`` for every position and window, or None where only the loop does it.

    Vectorized for line/arc paths of up to :data:`MANY_MAX_PIECES` pieces (a generated path,
    or sampled poses of one); other geometries answer None (the caller loops).
    """
    if isinstance(geo, SampledGeometry):
        runs = geo.line_arc_runs
        geo = runs if runs is not None else geo
    if not isinstance(geo, SegmentGeometry) or len(geo.segs) > MANY_MAX_PIECES:
        return None
    return segments_closest_many(geo, x, y, s_lo, s_hi)
