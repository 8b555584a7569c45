"""A :class:`ReferencePath` from poses (ROS-free): what a nav_msgs/Path or a waypoint list gives.

:func:`path_from_arrays` checks the poses, drops repeated ones, picks the headings (the poses'
or a spline's tangents), resamples sparse poses along a spline and takes s(t) from the stamps
or from a constant speed (docs/reference.md, "Any other path").
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import math
import warnings

import numpy as np
from numpy.typing import ArrayLike, NDArray

from adp_tracker.core.angles import TWO_PI, wrap_angle
from adp_tracker.path.errors import PathError
from adp_tracker.path.geometry import SampledGeometry
from adp_tracker.path.profiles import SpeedProfile, StampProfile, TimeProfile
from adp_tracker.path.reference import ReferencePath

__all__ = ['DUPLICATE_TOL_M', 'MIN_SPACING_M', 'path_from_arrays', 'path_is_stamped']

#: consecutive positions closer than this [m] are repeated points (dropped with a warning)
DUPLICATE_TOL_M = 1e-6
#: on an unstamped path, positions closer than this [m] to the last one kept are merged into
#: it: a spline through them turns their rounding or noise into curvature (0.1 mm of
#: rounding on points 0.1 mm apart made 225 1/m)
MIN_SPACING_M = 0.01
_ORDER_SIGMAS = 3.0    # with a position noise σ, points closer than this many σ: no order

FloatArray = NDArray[np.float64]


def path_is_stamped(t_s: ArrayLike) -> bool:
    """True when the stamps define q_d(t): they are not all equal.

    All zero (no stamps) or all equal (Nav2 stamps every pose with the plan time) say where
    to drive, not when: such a path is timed from its arrival (:mod:`adp_tracker.path.arrival`).
    """
    t = np.asarray(t_s, dtype=float).ravel()
    return bool(t.size > 1 and np.any(t != t[0]))


@dataclass(frozen=True)
class _Poses:
    """The checked input columns: positions [m], yaw [rad] and stamps [s] when given."""

    x: FloatArray
    y: FloatArray
    yaw: FloatArray | None
    t: FloatArray | None


@dataclass(frozen=True)
class _Nodes:
    """The distinct positions kept, and which kept node each input pose repeats."""

    x: FloatArray
    y: FloatArray
    yaw: FloatArray | None
    node_of: NDArray[np.intp]


def _column(arrays: Mapping[str, ArrayLike | None], key: str) -> FloatArray | None:
    value = arrays.get(key)
    if value is None:
        return None
    return np.asarray(value, dtype=float).ravel()


def _read_poses(arrays: Mapping[str, ArrayLike | None]) -> _Poses:
    """The columns, or PathError: missing, empty, lengths differ, not finite, one pose."""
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
    return _Poses(x, y, yaw, t)


def _is_stamped(poses: _Poses, stamped: bool | None, headings: str, speed_m_s: float) -> bool:
    """Check the options against the poses; whether s(t) comes from the stamps."""
    if headings not in ('auto', 'poses', 'tangents'):
        raise PathError(f"headings: must be 'auto', 'poses' or 'tangents', got {headings!r}")
    if headings == 'poses' and poses.yaw is None:
        raise PathError("headings='poses' but the arrays have no yaw_rad")
    t = poses.t
    if stamped is None:
        stamped = t is not None and path_is_stamped(t)
    if stamped and t is None:
        raise PathError('stamped=True but the arrays have no t_s')
    if not stamped and not (math.isfinite(speed_m_s) and speed_m_s > 0.0):
        raise PathError(f'speed_m_s: must be > 0 for an unstamped path, got {speed_m_s}')
    if t is not None and stamped:
        back = np.flatnonzero(np.diff(t) < 0.0)
        if back.size:
            i = int(back[0])
            raise PathError(f'stamps go backwards at pose {i + 1}: {t[i + 1]:.9f} s after '
                            f'{t[i]:.9f} s')
    return bool(stamped)


def _drop_repeats(poses: _Poses, stamped: bool, warnings: list[str]) -> _Nodes:
    """Drop consecutive repeated positions (a stamped repeat with a later stamp is a wait)."""
    x, y = poses.x, poses.y
    step = np.hypot(np.diff(x), np.diff(y))
    keep = np.concatenate(([True], step > DUPLICATE_TOL_M))
    if not np.all(keep):
        warnings.append(f'dropped {int(np.sum(~keep))} repeated pose(s) (first at index '
                        f'{int(np.flatnonzero(~keep)[0])})')
    if np.sum(keep) < 2:
        raise PathError('a path needs at least two distinct positions; all poses coincide')
    if stamped and poses.t is not None:
        # a repeat with a later stamp is a wait; equal stamps on different positions: no
        tk = poses.t[keep]
        dt = np.diff(tk)
        if np.any(dt <= 0.0):
            i = int(np.flatnonzero(dt <= 0.0)[0])
            raise PathError(f'poses {i} and {i + 1} (after dropping repeats) have the same '
                            f'stamp {tk[i]:.9f} s but different positions (infinite speed)')
    yaw = None if poses.yaw is None else poses.yaw[keep]
    # each original pose maps to the kept node it repeats
    return _Nodes(x[keep], y[keep], yaw, np.cumsum(keep) - 1)


def _merge_close(nodes: _Nodes, min_spacing_m: float, warnings: list[str]) -> _Nodes:
    """Positions closer than ``min_spacing_m`` to the last one kept merged into it.

    The path's two ends stay where they are: a last position too close to the one before
    replaces it.
    """
    x, y = nodes.x, nodes.y
    min_spacing_m -= 1e-9          # (points exactly min_spacing_m apart are kept)
    if np.all(np.hypot(np.diff(x), np.diff(y)) >= min_spacing_m):
        return nodes
    keep = np.zeros(len(x), dtype=bool)
    keep[0] = True
    last = 0
    for i in range(1, len(x)):
        if math.hypot(x[i] - x[last], y[i] - y[last]) >= min_spacing_m:
            keep[i] = True
            last = i
    if not keep[-1]:
        if last > 0:
            keep[last] = False
        keep[-1] = True
    if np.sum(keep) < 2:
        raise PathError(f'a path needs at least two positions {min_spacing_m:.3g} m apart')
    warnings.append(f'merged {int(np.sum(~keep))} pose(s) closer than {min_spacing_m:.3g} m to '
                    f'the one before (first at index {int(np.flatnonzero(~keep)[0])})')
    yaw = None if nodes.yaw is None else nodes.yaw[keep]
    return _Nodes(x[keep], y[keep], yaw, np.cumsum(keep)[nodes.node_of] - 1)


def _headings_from_poses(x: FloatArray, y: FloatArray, yaw: FloatArray, strict: bool,
                         warnings: list[str]) -> FloatArray | None:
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


def _spline_resample(u: FloatArray, x: FloatArray, y: FloatArray, th: FloatArray | None,
                     resample_m: float | None
                     ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Spline through the points (chord parameter u); optionally denser; tangent headings.

    Returns x [m], y [m], the unwrapped tangent headings [rad] and the new chord parameters.
    """
    from scipy.interpolate import CubicHermiteSpline, CubicSpline

    pts = np.column_stack((x, y))
    if th is not None:
        spl = CubicHermiteSpline(u, pts, np.column_stack((np.cos(th), np.sin(th))))
    elif len(u) >= 4:
        spl = CubicSpline(u, pts, bc_type='not-a-knot')
    elif len(u) == 3:
        spl = CubicSpline(u, pts, bc_type='natural')
    else:   # two points: the straight line between them (a clamped spline stops at each end)
        chord = (pts[1] - pts[0]) / (u[1] - u[0])
        spl = CubicHermiteSpline(u, pts, np.vstack((chord, chord)))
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
    p: FloatArray = spl(u_new)
    d: FloatArray = spl(u_new, 1)
    heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    if th is not None:
        heading += TWO_PI * round((th[0] - heading[0]) / TWO_PI)
    return p[:, 0], p[:, 1], heading, u_new


def _smoothing_resample(u: FloatArray, x: FloatArray, y: FloatArray, noise_m: float,
                        resample_m: float
                        ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """A smoothing cubic spline of each coordinate over the chord u, every ``resample_m``.

    FITPACK's smoothing condition Σ((p − g)/σ)² ≤ n + 2√(2n) with σ = ``noise_m``: a smooth
    curve within the positions' noise. Fitted over the chord, then once more over the first
    fit's arc length. Returns x, y, the unwrapped tangent headings and the parameters.
    """
    from scipy.interpolate import UnivariateSpline

    if not (math.isfinite(resample_m) and resample_m > 0.0):
        raise PathError(f'resample_m: must be > 0, got {resample_m}')
    weight = np.full(len(u), 1.0 / noise_m)
    # Σ((p − g)/σ)² of the noise alone is n ± √(2n): allowing n + 2√(2n), the true curve
    # qualifies (97.7 %) and the fit need not follow the noise
    budget = len(u) + 2.0 * math.sqrt(2.0 * len(u))
    with warnings.catch_warnings():   # FITPACK: s not met exactly on a few points, still fit
        warnings.simplefilter('ignore', UserWarning)
        for refit in (True, False):   # the chord of noisy points is a noisy parameter:
            spl_x = UnivariateSpline(u, x, w=weight, k=3, s=budget)   # refit on the fit's
            spl_y = UnivariateSpline(u, y, w=weight, k=3, s=budget)   # arc length
            if not refit:
                break
            fine = np.linspace(u[0], u[-1], 20 * len(u))
            speed = np.hypot(spl_x(fine, 1), spl_y(fine, 1))
            arc = np.concatenate(([0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1])
                                                   * np.diff(fine))))
            u_arc = np.interp(u, fine, arc)
            if not np.all(np.diff(u_arc) > 0.0):
                break
            u = u_arc
    u_new = np.linspace(u[0], u[-1], max(2, math.ceil((u[-1] - u[0]) / resample_m) + 1))
    heading = np.unwrap(np.arctan2(spl_y(u_new, 1), spl_x(u_new, 1)))
    return spl_x(u_new), spl_y(u_new), heading, u_new


def _stamp_profile(t: FloatArray, s_node: FloatArray) -> StampProfile:
    """Time knots: every original pose (repeats included, as waits) at its node's s."""
    t_kn, s_kn = [float(t[0])], [float(s_node[0])]
    for ti, si in zip(t[1:], s_node[1:], strict=True):
        if ti > t_kn[-1]:
            t_kn.append(float(ti))
            s_kn.append(float(si))
    return StampProfile(np.array(t_kn), np.array(s_kn))


def path_from_arrays(arrays: Mapping[str, ArrayLike | None], wheelbase_m: float = 0.8,
                     speed_m_s: float = 0.5, stamped: bool | None = None, *,
                     t_start_s: float = 0.0, headings: str = 'auto',
                     max_spacing_m: float = 0.25, resample_m: float = 0.05,
                     min_spacing_m: float = MIN_SPACING_M,
                     noise_m: float = 0.0) -> ReferencePath:
    """A reference from pose arrays ``t_s``, ``x_m``, ``y_m``, ``yaw_rad`` (t_s, yaw optional).

    ``stamped`` None = stamped when ``t_s`` is present and any stamp is non-zero. Stamped paths
    follow the stamps (piecewise constant speed between poses); unstamped ones run at
    ``speed_m_s`` from ``t_start_s``. ``headings``: 'poses' (use ``yaw_rad``), 'tangents'
    (from a cubic spline through the positions) or 'auto' (poses when given and consistent with
    the direction of travel, else tangents, with a warning). Poses further apart than
    ``max_spacing_m`` are first resampled every ``resample_m`` along a cubic (Hermite, when
    headings are known) spline. Consecutive repeated positions are dropped (listed in
    ``warnings``; a stamped repeat keeps its time: the reference waits there); on an
    unstamped path so are positions closer than ``min_spacing_m`` to the last one kept.
    ``noise_m`` > 0 (the positions' noise σ [m], an unstamped path of ≥ 4 positions): a
    smoothing spline within that noise instead, its tangents the headings (yaws unused).
    """
    if not (math.isfinite(noise_m) and noise_m >= 0.0):
        raise PathError(f'noise_m: must be finite and >= 0, got {noise_m!r}')
    poses = _read_poses(arrays)
    stamped = _is_stamped(poses, stamped, headings, speed_m_s)
    warnings: list[str] = []
    nodes = _drop_repeats(poses, stamped, warnings)
    if not stamped and max(min_spacing_m, noise_m) > 0.0:
        # positions closer than their noise allows to order are merged too
        nodes = _merge_close(nodes, max(min_spacing_m, _ORDER_SIGMAS * noise_m), warnings)
    xk, yk = nodes.x, nodes.y
    smooth = noise_m > 0.0 and not stamped and len(xk) >= 4
    th = None
    if nodes.yaw is not None and headings != 'tangents' and not smooth:
        th = _headings_from_poses(xk, yk, nodes.yaw, headings == 'poses', warnings)
    chord = np.hypot(np.diff(xk), np.diff(yk))
    u = np.concatenate(([0.0], np.cumsum(chord)))
    if smooth:
        xk, yk, th, u_new = _smoothing_resample(u, xk, yk, noise_m, resample_m)
    elif chord.max() > max_spacing_m or th is None:
        xk, yk, th, u_new = _spline_resample(u, xk, yk, th, resample_m
                                             if chord.max() > max_spacing_m else None)
    else:
        u_new = u
    dth = np.diff(th)
    if np.any(np.abs(dth) > 0.5 * math.pi):
        i = int(np.flatnonzero(np.abs(dth) > 0.5 * math.pi)[0])
        raise PathError(f'heading turns by {dth[i]:.3f} rad between poses {i} and {i + 1}: '
                        'cusps and in-place turns are not supported')
    geo = SampledGeometry(xk, yk, th)
    prof: TimeProfile
    if stamped and poses.t is not None:
        prof = _stamp_profile(poses.t, np.interp(u[nodes.node_of], u_new, geo.s_arr))
    else:
        prof = SpeedProfile.from_speeds(t_start_s, [0.0, geo.length], [speed_m_s, speed_m_s])
    return ReferencePath(geo, prof, wheelbase_m, stamped=stamped, warnings=tuple(warnings))
