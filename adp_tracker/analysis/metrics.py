"""Tracking-error metrics of a run: RMSE, IE, IAE, ITAE, ISE, ITSE, max |e| (ROS-free).

Definitions (the paper's Table 1 metrics, as implemented here), for an error series e(t)
sampled at t_0 ≤ … ≤ t_n inside a window [a, b], with τ = t − t_run the time since the run
start (``RunData.start_s``, not the window start):

    RMSE    = sqrt(mean_i e_i²)           (samples in the window, unweighted)
    IE      = ∫_a^b e dt
    IAE     = ∫_a^b |e| dt
    ITAE    = ∫_a^b τ·|e| dt
    ISE     = ∫_a^b e² dt
    ITSE    = ∫_a^b τ·e² dt
    max_abs = max_i |e_i|

Integrals use the trapezoidal rule on the samples in [a, b], with the integrand (e, |e|,
τ|e|, e², τe²) linearly interpolated at a and b, so the integrals over adjacent windows add
up exactly to the integral over their union. Non-finite samples are dropped
before anything is computed; ``n`` counts the finite samples used, ``n_nonfinite`` the
dropped ones (the trapezoid then spans the gap). Without a finite sample in the window every
metric is NaN; with a single sample the integrals are 0.

Completion (:func:`completion_metrics`), so that a standstill cannot pass for good tracking:
the robot's arc length s(t) is its projection on the path (``along_track`` + s_ref(t)),
counted only while it is within ``near_m`` of the path. ``progress`` = max s / path length,
``completed`` = it came within ``end_tolerance_m`` of the end (``t_complete_s`` the first
time), ``stalled`` = before completing, while the reference was ahead of the robot (the
schedule asked for progress: a robot waiting ahead of its schedule is not stalled), it gained
less than ``stall_progress_m`` of arc length for more than ``stall_s`` standing (it moved less
than that) or for more than ``STALL_MOVING_FACTOR``·``stall_s`` moving (circling: a joining
manoeuvre that loops back to the path takes a few seconds without progress).
"""

from __future__ import annotations

from collections.abc import Mapping
import math
from typing import Any

import numpy as np

from adp_tracker.analysis.following import reference_s, tracking_mode
from adp_tracker.analysis.smoothness import run_smoothness
from adp_tracker.analysis.track_errors import path_errors
from adp_tracker.core.interfaces import TRACKING_ERROR_LABELS
from adp_tracker.core.rundata import RunData

__all__ = ['COMPLETION_NAMES', 'EFFORT_NAMES', 'END_TOLERANCE_M', 'LOST_CROSS_TRACK_M',
           'METRIC_NAMES', 'NEAR_PATH_M', 'STALL_MOVING_FACTOR', 'STALL_PROGRESS_M', 'STALL_S',
           'completion_metrics', 'compute_metrics', 'default_windows', 'effort_metrics',
           'error_metrics', 'headline_errors', 'is_lost', 'robot_arc_length', 'run_errors']

METRIC_NAMES = ('rmse', 'ie', 'iae', 'itae', 'ise', 'itse', 'max_abs')
EFFORT_NAMES = ('int_v2', 'int_steer_rate2', 'rms_v', 'rms_steer_rate', 'max_abs_steer_rate')
COMPLETION_NAMES = ('completed', 'progress', 't_complete_s', 'stalled', 't_stall_s')
#: completed within this of the path end (arc length) [m]: the controllers stop within their
#: finish tolerance (0.1 m) of the end as they measure it, odometry errors come on top
END_TOLERANCE_M = 0.25
#: a run counts as lost (the robot left the row) when |cross-track| exceeds this after slip
#: starts [m]; rows are 5 m apart, so 1 m is well off the row but not yet in the next one
LOST_CROSS_TRACK_M = 1.0
#: the robot's arc length counts only while it is this close to the path [m] (the lost
#: threshold: farther is off the row)
NEAR_PATH_M = LOST_CROSS_TRACK_M
#: no progress for longer than this while the schedule asks for it is a stall [s]
STALL_S = 5.0
#: less arc length gained (or distance moved) than this in ``STALL_S`` is no progress [m]
STALL_PROGRESS_M = 0.05
#: a moving robot stalls after this many times ``stall_s`` without progress
STALL_MOVING_FACTOR = 4.0


def _trapz(y: np.ndarray, t: np.ndarray) -> float:
    if y.size < 2:
        return 0.0
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def _window_integral(t_s: np.ndarray, y: np.ndarray, t0_s: float, t1_s: float) -> float:
    """Trapezoidal ∫y dt over [t0, t1] ∩ [t_0, t_n], y linearly interpolated at the bounds."""
    if t_s.size < 2:
        return 0.0
    lo, hi = max(t0_s, t_s[0]), min(t1_s, t_s[-1])
    if lo >= hi:
        return 0.0
    inside = (t_s > lo) & (t_s < hi)
    t_w = np.concatenate(([lo], t_s[inside], [hi]))
    y_w = np.concatenate(([np.interp(lo, t_s, y)], y[inside], [np.interp(hi, t_s, y)]))
    return _trapz(y_w, t_w)


def error_metrics(t_s: np.ndarray, e: np.ndarray, t_run_s: float | None = None,
                  t0_s: float = -math.inf, t1_s: float = math.inf) -> dict[str, float]:
    """RMSE, IE, IAE, ITAE, ISE, ITSE, max_abs of ``e(t_s)`` over [t0_s, t1_s] (module doc).

    ``t_run_s`` is the run start τ is measured from (default: the first sample) [s].
    Returns the metrics plus ``n`` and ``n_nonfinite`` (as floats).
    """
    t_s = np.asarray(t_s, dtype=float).reshape(-1)
    e = np.asarray(e, dtype=float).reshape(-1)
    if t_s.shape != e.shape:
        raise ValueError(f'e: {e.size} samples but t_s has {t_s.size}')
    if t_s.size > 1 and np.any(np.diff(t_s) < 0.0):
        raise ValueError('t_s: times must be non-decreasing')
    if t0_s > t1_s:
        raise ValueError(f'window: t0_s {t0_s} is after t1_s {t1_s}')
    finite = np.isfinite(e) & np.isfinite(t_s)
    in_window = (t_s >= t0_s) & (t_s <= t1_s)
    n_nonfinite = int(np.count_nonzero(in_window & ~finite))
    t_f, e_f = t_s[finite], e[finite]
    if t_run_s is None:
        t_run_s = float(t_f[0]) if t_f.size else 0.0
    inside = (t_f >= t0_s) & (t_f <= t1_s)
    out = {name: math.nan for name in METRIC_NAMES}
    out['n'] = float(np.count_nonzero(inside))
    out['n_nonfinite'] = float(n_nonfinite)
    if not np.any(inside):
        return out
    samples = e_f[inside]
    tau = t_f - t_run_s
    abs_e, sq_e = np.abs(e_f), e_f * e_f
    out.update(
        rmse=float(np.sqrt(np.mean(samples * samples))),
        ie=_window_integral(t_f, e_f, t0_s, t1_s),
        iae=_window_integral(t_f, abs_e, t0_s, t1_s),
        itae=_window_integral(t_f, tau * abs_e, t0_s, t1_s),
        ise=_window_integral(t_f, sq_e, t0_s, t1_s),
        itse=_window_integral(t_f, tau * sq_e, t0_s, t1_s),
        max_abs=float(np.max(np.abs(samples))),
    )
    return out


def run_errors(run: RunData) -> dict[str, np.ndarray]:
    """Tracking errors of ``run`` against its path, one (N,) array per name.

    Names follow ``interfaces.TRACKING_ERROR_LABELS`` (e_x, e_y, e_theta, e_delta,
    cross_track, along_track, heading), computed per state sample as
    ``path.tracking_errors(q, path.sample(t), path.project(x, y, θ, s_hint))`` with the
    previous projection's arc length as the hint (progress-aware: no jumping rows). The first
    projection is global when it lands within ``NEAR_PATH_M`` of the path, else at the
    path's start (as the controllers do: a robot off the path joins it at its beginning).
    Samples with a non-finite position give NaN errors. Empty dict without a path or samples.
    The chain of projections is solved vectorized (:mod:`~adp_tracker.analysis.track_errors`,
    the same numbers as the one-by-one loop).
    A path-following run (:func:`~adp_tracker.analysis.following.follows`) is measured
    against the reference point it recorded instead of q_d(t) (``path.sample_s``).
    """
    if run.path is None or run.t_s.size == 0:
        return {}
    path = run.path
    # the reference point of each state: q_d(t) at the schedule's s (``path.sample``), or
    # the recorded point of a path-following run (``path.sample_s``), clamped to the path
    ref_s = np.clip(reference_s(run), 0.0, path.length_m)
    finite = np.isfinite(run.q[:, 0]) & np.isfinite(run.q[:, 1])
    ref_s = np.where(finite, ref_s, np.nan)
    ref_q = path.q_at_many(np.where(finite, ref_s, 0.0))
    out = path_errors(path, run.q, ref_s, ref_q, NEAR_PATH_M)
    return {name: out[:, j] for j, name in enumerate(TRACKING_ERROR_LABELS)}


def robot_arc_length(run: RunData, errors: Mapping[str, np.ndarray],
                     near_m: float = NEAR_PATH_M) -> np.ndarray:
    """(N,) arc length of the robot's projection on the path [m]; NaN farther than ``near_m``.

    s = along_track + s_ref(t) (:func:`run_errors`; s_ref the recorded reference of a
    path-following run); NaN also where the errors are unknown.
    """
    if run.path is None or 'along_track' not in errors:
        return np.full(run.t_s.size, np.nan)
    s_ref = reference_s(run)
    s = np.asarray(errors['along_track'], dtype=float) + s_ref
    cross = np.asarray(errors['cross_track'], dtype=float)
    with np.errstate(invalid='ignore'):
        return np.where(np.abs(cross) <= near_m, s, np.nan)


def _window_sums(flags: np.ndarray, j: np.ndarray, i: np.ndarray) -> np.ndarray:
    """Number of True ``flags`` in each index window [j, i] (inclusive)."""
    c = np.concatenate(([0], np.cumsum(flags)))
    return np.asarray(c[i + 1] - c[j])


def _first_stall(t: np.ndarray, reached: np.ndarray, demanded: np.ndarray, q: np.ndarray,
                 window_s: float, progress_m: float, moving: bool) -> float:
    """Start [s] of the first stall, NaN if none.

    A stall: a window of at least ``window_s`` with the schedule ahead throughout
    (``demanded``) and less than ``progress_m`` of arc length gained (``reached`` is the
    running maximum), the robot standing in it (or, ``moving``, anyhow).
    """
    n = t.size
    i = np.arange(n)
    j = np.searchsorted(t, t - window_s, side='right') - 1
    ok = j >= 0
    i, j = i[ok], j[ok]
    if i.size == 0:
        return math.nan
    stall = ((_window_sums(demanded, j, i) == i - j + 1)
             & (reached[i] - reached[j] < progress_m))
    if not moving:
        moved = np.hypot(*(q[i, :2] - q[j, :2]).T)
        with np.errstate(invalid='ignore'):
            stall &= ~(moved >= progress_m)   # NaN positions count as standing
    return float(t[j[int(np.argmax(stall))]]) if np.any(stall) else math.nan


def completion_metrics(run: RunData, errors: Mapping[str, np.ndarray] | None = None, *,
                       end_tolerance_m: float = END_TOLERANCE_M, near_m: float = NEAR_PATH_M,
                       stall_s: float = STALL_S,
                       stall_progress_m: float = STALL_PROGRESS_M) -> dict[str, Any]:
    """``completed``, ``progress`` (0-1), ``t_complete_s``, ``stalled``, ``t_stall_s`` of ``run``.

    Definitions in the module docstring; ``t_stall_s`` is the start of the first stall [s]
    (NaN: none, as ``t_complete_s`` when not completed). Without a path or samples: not
    completed, progress NaN, not stalled.
    """
    out: dict[str, Any] = {'completed': False, 'progress': math.nan,
                           't_complete_s': math.nan, 'stalled': False, 't_stall_s': math.nan}
    if errors is None:
        errors = run_errors(run)
    path = run.path
    if path is None or not errors or run.t_s.size == 0:
        return out
    t = run.t_s
    s = robot_arc_length(run, errors, near_m)
    near = np.isfinite(s)
    reached = np.fmax.accumulate(np.where(near, s, 0.0))   # furthest arc length so far
    length = max(path.length_m, 1e-9)
    out['progress'] = float(min(reached[-1] / length, 1.0))
    done = near & (s >= path.length_m - end_tolerance_m)
    n_active = t.size
    if np.any(done):
        first = int(np.argmax(done))
        out.update(completed=True, t_complete_s=float(t[first]))
        n_active = first
    s_ref = reference_s(run, t[:n_active])
    demanded = s_ref > reached[:n_active] + stall_progress_m   # the schedule is ahead
    starts = [_first_stall(t[:n_active], reached, demanded, run.q, window, stall_progress_m,
                           moving)
              for window, moving in ((stall_s, False), (STALL_MOVING_FACTOR * stall_s, True))]
    if not all(math.isnan(t_s) for t_s in starts):
        out.update(stalled=True, t_stall_s=float(np.nanmin(starts)))
    return out


def is_lost(run: RunData, errors: Mapping[str, np.ndarray], completion: Mapping[str, Any], *,
            after_s: float | None, cross_track_max_m: float = NEAR_PATH_M,
            duration_s: float | None = None) -> bool:
    """Whether the run lost the path: stalled, ended early, or strayed off the path.

    Lost = it stalled, or ended before ``duration_s``, or was more than ``cross_track_max_m``
    off the path after ``after_s`` and before it completed (a finished robot standing at the
    end is not tracking any more). ``after_s`` None (a run without slip): after the robot
    first came within ``cross_track_max_m`` of the path (a start farther off is no loss),
    and a robot that never did is lost. ``completion`` is :func:`completion_metrics` of the
    run; times [s], distances [m].
    """
    if completion.get('stalled'):
        return True
    if duration_s is not None and (run.t_s.size == 0 or run.t_s[-1] < duration_s - 1e-6):
        return True
    cross = errors.get('cross_track')
    if cross is None:
        return False
    t_done = completion.get('t_complete_s', math.nan)
    cross = np.abs(np.asarray(cross, dtype=float))
    if after_s is None:
        near = np.flatnonzero(cross <= cross_track_max_m)
        if near.size == 0:
            return True
        window = np.arange(run.t_s.size) >= near[0]
    else:
        window = run.t_s >= after_s
    if math.isfinite(t_done):
        window &= run.t_s <= t_done
    with np.errstate(invalid='ignore'):
        return bool(np.any(cross[window] > cross_track_max_m))


def headline_errors(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """The cross-track RMSE and max [m] a results row shows, and the window they cover.

    ``window`` is 'during_slip' when the run has slip (``slip_intervals_s``), else 'whole'
    (a run without slip never reports under a slip label). NaN without errors.
    """
    name = 'during_slip' if metrics.get('slip_intervals_s') else 'whole'
    block = metrics.get('windows', {}).get(name, {})
    cross = block.get('errors', {}).get('cross_track', {})
    return {'window': name, 'cross_track_rmse_m': cross.get('rmse', math.nan),
            'cross_track_max_m': cross.get('max_abs', math.nan)}


def effort_metrics(t_s: np.ndarray, cmd: np.ndarray, t_end_s: float | None = None,
                   t0_s: float = -math.inf, t1_s: float = math.inf) -> dict[str, float]:
    """Control effort of commands held from each stamp to the next (zero-order hold).

    ``int_v2`` = ∫v² dt [m²/s], ``int_steer_rate2`` = ∫δ̇² dt [rad²/s], ``rms_v``,
    ``rms_steer_rate`` (time-weighted), ``max_abs_steer_rate``, over [t0_s, t1_s]; the last
    command is held until ``t_end_s`` (default: its own stamp, i.e. not counted).
    """
    t_s = np.asarray(t_s, dtype=float).reshape(-1)
    cmd = np.asarray(cmd, dtype=float).reshape(-1, 2)
    out = {name: math.nan for name in EFFORT_NAMES}
    keep = np.all(np.isfinite(cmd), axis=1)
    t_s, cmd = t_s[keep], cmd[keep]
    if t_s.size == 0:
        return out
    end = t_s[-1] if t_end_s is None else max(float(t_end_s), t_s[-1])
    starts = np.clip(t_s, t0_s, t1_s)
    ends = np.clip(np.append(t_s[1:], end), t0_s, t1_s)
    dt = np.maximum(ends - starts, 0.0)
    inside = (t_s >= t0_s) & (t_s <= t1_s)
    total = float(np.sum(dt))
    v2 = float(np.sum(cmd[:, 0] ** 2 * dt))
    r2 = float(np.sum(cmd[:, 1] ** 2 * dt))
    out.update(int_v2=v2, int_steer_rate2=r2)
    if total > 0.0:
        out.update(rms_v=math.sqrt(v2 / total), rms_steer_rate=math.sqrt(r2 / total))
    if np.any(inside):
        out['max_abs_steer_rate'] = float(np.max(np.abs(cmd[inside, 1])))
    return out


def default_windows(run: RunData) -> dict[str, tuple[float, float]]:
    """The automatic windows [t0, t1] of ``run`` [s].

    ``whole`` = [start, end]; with slip: ``before_slip`` = [start, first onset] (when the
    onset is after the start) and ``during_slip`` = [first onset, end of the last slip
    interval], clipped to the run.
    """
    if run.t_s.size == 0:
        return {}
    start, end = run.start_s, run.end_s
    windows = {'whole': (start, end)}
    intervals = run.slip_intervals()
    if intervals:
        on = min(max(intervals[0][0], start), end)
        off = min(max(intervals[-1][1], on), end)
        if on > start:
            windows['before_slip'] = (start, on)
        windows['during_slip'] = (on, off)
    return windows


def compute_metrics(run: RunData, windows: Mapping[str, tuple[float, float]] | None = None,
                    errors: Mapping[str, np.ndarray] | None = None) -> dict[str, Any]:
    """The metrics.json structure of ``run`` (schema in docs/analysis.md).

    ``windows`` adds named [t0, t1] windows [s] to the defaults (:func:`default_windows`);
    ``errors`` are precomputed :func:`run_errors` (computed here when None). Values are
    floats, NaN where undefined.

    Returns ``{'source', 'missing', 't0_s', 't1_s', 'n_samples', 'slip_intervals_s',
    'errors': {name: {metric: value}} (the whole run), 'effort': {...}, 'smoothness': {...}
    (both only with commands; ``smoothness.run_smoothness``),
    'windows': {window: {'t0_s', 't1_s', 'errors': {...}, 'effort': {...},
    'smoothness': {...}}},
    'completion': {completed, progress, t_complete_s, stalled, t_stall_s}}``
    (:func:`completion_metrics`).
    """
    if errors is None:
        errors = run_errors(run)
    all_windows = default_windows(run)
    for name, (t0, t1) in (windows or {}).items():
        if not (math.isfinite(t0) and math.isfinite(t1)) or t0 > t1:
            raise ValueError(f'window {name!r}: need finite t0 <= t1, got [{t0}, {t1}]')
        all_windows[name] = (float(t0), float(t1))
    t_run = run.start_s
    has_cmd = run.cmd_t_s.size > 0
    blocks: dict[str, Any] = {}
    for wname, (t0, t1) in all_windows.items():
        block: dict[str, Any] = {'t0_s': t0, 't1_s': t1, 'errors': {
            ename: error_metrics(run.t_s, e, t_run, t0, t1) for ename, e in errors.items()}}
        if has_cmd:
            block['effort'] = effort_metrics(run.cmd_t_s, run.cmd, run.end_s, t0, t1)
            block['smoothness'] = run_smoothness(run, t0, t1)
        blocks[wname] = block
    whole = blocks.get('whole', {'errors': {}})
    out: dict[str, Any] = {
        'source': run.source,
        'missing': list(run.missing),
        't0_s': t_run,
        't1_s': run.end_s,
        'n_samples': int(run.t_s.size),
        'slip_intervals_s': [list(iv) for iv in run.slip_intervals()],
        'tracking_mode': tracking_mode(run),
        'errors': whole['errors'],
        'windows': blocks,
    }
    if has_cmd:
        out['effort'] = whole.get(
            'effort', effort_metrics(run.cmd_t_s, run.cmd, run.end_s))
        out['smoothness'] = whole.get('smoothness', run_smoothness(run))
    out['completion'] = completion_metrics(run, errors)
    if run.weights.size and run.weights.ndim == 2:
        # how the critic learnt: total and last-60 s change of the weights (settling)
        from adp_tracker.controllers.learning import convergence_summary  # noqa: PLC0415
        out['weights'] = convergence_summary(run.weights_t_s, run.weights)
    return out
