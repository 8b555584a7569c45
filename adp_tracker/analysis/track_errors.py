"""A run's tracking errors against its path, vectorized (ROS-free): :func:`path_errors`.

The projections are progress-aware: each state is projected within the window around the
previous projection's arc length (:meth:`~adp_tracker.path.ReferencePath.project`'s hint), so
they form a chain. The chain is solved as a fixed point: every state is projected at once
with guessed hints (the reference's arc length), then again from the first state whose hint
was not the previous state's result, until no hint changes. A fixed point is, state by
state, the sequential result (the first state's projection does not depend on a guess, and
each next one only on its predecessor), so the numbers are those of the scalar loop
(:func:`path_errors_loop`, kept for geometries the vectorized search does not cover and as
the reference the tests compare against).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from adp_tracker.core.angles import TWO_PI
from adp_tracker.path import ReferencePath, ReferenceSample, tracking_errors
from adp_tracker.path.reference import MAX_COORDINATE_M

__all__ = ['MAX_PASSES', 'path_errors', 'path_errors_loop', 'polyline_distances_m',
           'reference_arrays']

#: fixed-point passes before the rest of the chain is projected one state at a time
MAX_PASSES = 12


def _first_projection(path: ReferencePath, q: NDArray[np.float64], rejoin_m: float):
    """The chain's start: global, or at the path's start when farther than ``rejoin_m``."""
    x, y, theta = float(q[0]), float(q[1]), float(q[2])
    theta_arg = theta if math.isfinite(theta) else None
    proj = path.project(x, y, theta_arg, s_hint_m=None)
    if abs(proj.cross_track_m) > rejoin_m:
        proj = path.project(x, y, theta_arg, s_hint_m=0.0)
    return proj


def path_errors_loop(path: ReferencePath, q: NDArray[np.float64],
                     refs: list[ReferenceSample | None], rejoin_m: float) -> NDArray[np.float64]:
    """(N, 7) errors, one projection per state in a Python loop (the reference version).

    ``refs[i]`` is state i's reference sample (None: the state is skipped, NaN errors);
    a state with a non-finite or out-of-range position gives NaN errors and keeps the hint.
    """
    out = np.full((len(refs), 7), np.nan)
    s_hint: float | None = None
    for i, ref in enumerate(refs):
        x, y, theta, _ = q[i]
        if ref is None or not (math.isfinite(x) and math.isfinite(y)):
            continue
        theta_arg = float(theta) if math.isfinite(theta) else None
        try:
            if s_hint is None:
                proj = _first_projection(path, q[i], rejoin_m)
            else:
                proj = path.project(float(x), float(y), theta_arg, s_hint_m=s_hint)
        except ValueError:  # a position out of any sensible range (a diverged run)
            continue
        s_hint = proj.s_m
        out[i] = tracking_errors(q[i], ref, proj)
    return out


def _wrap_difference(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """``angles.wrap_difference`` element-wise (the same operations)."""
    return math.pi - np.fmod(np.fmod(math.pi - a + b, TWO_PI) + TWO_PI, TWO_PI)


def reference_arrays(refs: list[ReferenceSample | None]
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(N,) arc lengths and (N, 4) q_d of reference samples (NaN rows for None)."""
    s = np.array([math.nan if r is None else r.s_m for r in refs])
    q = np.array([np.full(4, np.nan) if r is None else r.q for r in refs]).reshape(-1, 4)
    return s, q


def path_errors(path: ReferencePath, q: NDArray[np.float64], ref_s: NDArray[np.float64],
                ref_q: NDArray[np.float64], rejoin_m: float) -> NDArray[np.float64]:
    """(N, 7) errors in ``TRACKING_ERROR_LABELS`` order: :func:`path_errors_loop`'s numbers.

    ``ref_s`` [m] and ``ref_q`` (N, 4) are each state's reference (NaN ``ref_s``: skipped).
    Vectorized where the path's geometry allows (line/arc paths), the loop otherwise.
    """
    q = np.asarray(q, dtype=float).reshape(-1, 4)
    ref_s = np.asarray(ref_s, dtype=float).reshape(-1)
    ref_q = np.asarray(ref_q, dtype=float).reshape(-1, 4)
    n = ref_s.size
    finite = np.isfinite(q[:, 0]) & np.isfinite(q[:, 1])
    in_range = np.zeros(n, dtype=bool)
    in_range[finite] = ((np.abs(q[finite, 0]) <= MAX_COORDINATE_M)
                        & (np.abs(q[finite, 1]) <= MAX_COORDINATE_M))
    has_ref = ~np.isnan(ref_s)
    idx = np.flatnonzero(finite & has_ref & in_range)

    def loop() -> NDArray[np.float64]:
        refs = [None if not has_ref[i] else ReferenceSample(
            math.nan, float(ref_s[i]), ref_q[i], np.zeros(4), 0.0, 0.0) for i in range(n)]
        return path_errors_loop(path, q, refs, rejoin_m)

    if idx.size != np.count_nonzero(finite & has_ref):   # out-of-range positions: the loop
        return loop()
    out = np.full((n, 7), np.nan)
    if idx.size == 0:
        return out
    first = _first_projection(path, q[idx[0]], rejoin_m)
    xs, ys, ths = q[idx, 0], q[idx, 1], q[idx, 2]
    ref_s = ref_s[idx]
    # state k's hint is state k-1's s: exact for k = 1, guessed (the reference's s) after
    hints = np.concatenate(([math.nan, first.s_m], ref_s[1:-1]))[:idx.size]
    result = None
    start = 1   # states before this one have their exact hint
    for _ in range(MAX_PASSES if idx.size > 1 else 0):
        with np.errstate(invalid='ignore'):
            part = path.project_many(xs[start:], ys[start:], ths[start:], hints[start:])
        if part is None:
            return loop()
        if result is None:
            result = [np.concatenate(([np.nan], col)) for col in part]
        else:
            for col, new in zip(result, part, strict=True):
                col[start:] = new
        s = result[0]
        wrong = np.flatnonzero(hints[start + 1:] != s[start:-1])
        if wrong.size == 0:
            break
        start = start + 1 + int(wrong[0])
        hints[start:] = s[start - 1:-1]
    else:
        if idx.size > 1:
            return loop()
    if result is None:   # a single state
        result = [np.array([v]) for v in (first.s_m, first.x_m, first.y_m, first.heading_rad,
                                           first.curvature_1_m, first.cross_track_m,
                                           first.heading_error_rad)]
    else:
        for col, v in zip(result, (first.s_m, first.x_m, first.y_m, first.heading_rad,
                                   first.curvature_1_m, first.cross_track_m,
                                   first.heading_error_rad), strict=True):
            col[0] = v
    s, _, _, heading, _, cross, he = result
    qd = ref_q[idx]
    with np.errstate(invalid='ignore'):
        he = np.where(np.isnan(he), _wrap_difference(ths, heading), he)
        out[idx] = np.column_stack((xs - qd[:, 0], ys - qd[:, 1],
                                    _wrap_difference(ths, qd[:, 2]), q[idx, 3] - qd[:, 3],
                                    cross, s - ref_s, he))
    return out


def polyline_distances_m(xy: NDArray[np.float64], points: NDArray[np.float64]
                         ) -> NDArray[np.float64]:
    """Distance [m] of each of ``points`` (M, 2) to the polyline through ``xy`` (N, 2).

    The given waypoints themselves, not a path built from them (no spline, no rounding): what
    a user who drew the polyline measures.
    """
    a, b = xy[:-1], xy[1:]
    ab = b - a
    len_sq = np.maximum(np.einsum('ij,ij->i', ab, ab), 1e-12)
    out = np.empty(len(points))
    for k, p in enumerate(points):
        t = np.clip(np.einsum('ij,ij->i', p - a, ab) / len_sq, 0.0, 1.0)
        d = a + t[:, None] * ab - p
        out[k] = math.sqrt(float(np.min(np.einsum('ij,ij->i', d, d))))
    return out
