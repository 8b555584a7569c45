"""Smoothness of the commands a drive gets, and the jerk the robot sees (ROS-free).

A controller can track well (small cross-track RMSE) with commands that chatter: a speed
command jumping by 0.1 m/s every 20 ms step, a steering rate flipping sign 17 times a second.
These metrics measure that, over a window [a, b] of the command series [v m/s, δ̇ rad/s]
(definitions in docs/analysis.md, "Command smoothness"):

    dv_step_p50_m_s, dv_step_p95_m_s   median, p95 of |Δv| per step [m/s]
    speed_rate_rms_m_s2                sqrt(Σ (Δv/Δt)² Δt / T) (time-weighted) [m/s²]
    speed_rate_p95_m_s2                p95 of |Δv|/Δt over the steps [m/s²]
    steer_rate_tv_rad_s2               Σ |Δδ̇| / T (total variation per second) [rad/s²]
    steer_rate_sign_changes_per_s      sign changes of δ̇ (outside ±dead band) / T [1/s]
    jerk_cmd_rms_m_s3, jerk_cmd_p95_m_s3      d²v/dt² of the commanded speed [m/s³]
    jerk_robot_rms_m_s3, jerk_robot_p95_m_s3  d²v/dt² of the robot's speed (ground truth) [m/s³]

A step is a pair of consecutive commands with both stamps in [a, b]; T = the time between the
first and the last of them. Non-finite commands are dropped first (a drive refuses them and
holds the previous one, so the step spans the gap); of commands sharing a stamp the last
counts. Everything is vectorized (no loop per sample).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
import math
from typing import Any

import numpy as np

from adp_tracker.core.rundata import RunData

__all__ = ['HEADLINE_SMOOTHNESS', 'JERK_ROBOT_NAMES', 'SMOOTHNESS_NAMES',
           'STEER_RATE_DEAD_BAND_RAD_S', 'headline_smoothness', 'robot_jerk_metrics',
           'run_smoothness', 'smoothness_markdown', 'smoothness_metrics']

#: |δ̇| at or below this counts as no sign [rad/s] (0.1 % of a 1 rad/s limit): a controller
#: at rest, a zero command of a fault hold, or float noise around zero flips no sign
STEER_RATE_DEAD_BAND_RAD_S = 1e-3
JERK_ROBOT_NAMES = ('jerk_robot_rms_m_s3', 'jerk_robot_p95_m_s3')
SMOOTHNESS_NAMES = ('dv_step_p50_m_s', 'dv_step_p95_m_s', 'speed_rate_rms_m_s2',
                    'speed_rate_p95_m_s2', 'steer_rate_tv_rad_s2',
                    'steer_rate_sign_changes_per_s', 'jerk_cmd_rms_m_s3', 'jerk_cmd_p95_m_s3',
                    *JERK_ROBOT_NAMES)
#: the smoothness columns of a results row (the headline window's)
HEADLINE_SMOOTHNESS = ('dv_step_p50_m_s', 'dv_step_p95_m_s', 'steer_rate_sign_changes_per_s',
                       'steer_rate_tv_rad_s2', 'speed_rate_rms_m_s2', 'jerk_robot_rms_m_s3')


def _derivative(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """dy/dt by finite differences, at the midpoints of the samples."""
    return 0.5 * (t[1:] + t[:-1]), np.diff(y) / np.diff(t)


def _rms_p95(t: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Time-weighted RMS (each value over half the spans either side) and p95 of |y|."""
    if y.size == 0:
        return math.nan, math.nan
    if y.size == 1:
        return abs(float(y[0])), abs(float(y[0]))
    w = np.zeros(y.size)
    half = 0.5 * np.diff(t)
    w[:-1] += half
    w[1:] += half
    total = float(np.sum(w))
    rms = math.sqrt(float(np.sum(w * y * y)) / total) if total > 0.0 else math.nan
    return rms, float(np.percentile(np.abs(y), 95.0))


def _jerk(t: np.ndarray, v: np.ndarray) -> tuple[float, float]:
    """RMS and p95 of d²v/dt² (second differences of the samples) [m/s³]."""
    if t.size < 3:
        return math.nan, math.nan
    t_a, a = _derivative(t, v)
    t_j, j = _derivative(t_a, a)
    return _rms_p95(t_j, j)


def smoothness_metrics(t_s: np.ndarray, cmd: np.ndarray, t0_s: float = -math.inf,
                       t1_s: float = math.inf,
                       dead_band_rad_s: float = STEER_RATE_DEAD_BAND_RAD_S) -> dict[str, float]:
    """Smoothness of the commands ``cmd`` = (J, 2) [v m/s, δ̇ rad/s] over [t0_s, t1_s].

    Keys :data:`SMOOTHNESS_NAMES` (the robot's jerk NaN: :func:`robot_jerk_metrics`), plus
    ``n_steps`` (steps used) and ``n_nonfinite`` (commands dropped in the window), as floats.
    NaN where undefined (fewer than 2 commands: no step; fewer than 3: no jerk).
    """
    t_s = np.asarray(t_s, dtype=float).reshape(-1)
    cmd = np.asarray(cmd, dtype=float).reshape(-1, 2)
    if t_s.size != cmd.shape[0]:
        raise ValueError(f'cmd: {cmd.shape[0]} commands but t_s has {t_s.size}')
    if t_s.size > 1 and np.any(np.diff(t_s) < 0.0):
        raise ValueError('t_s: times must be non-decreasing')
    out = {name: math.nan for name in SMOOTHNESS_NAMES}
    in_window = (t_s >= t0_s) & (t_s <= t1_s)
    finite = np.all(np.isfinite(cmd), axis=1) & np.isfinite(t_s)
    out['n_nonfinite'] = float(np.count_nonzero(in_window & ~finite))
    t, c = t_s[in_window & finite], cmd[in_window & finite]
    last = np.append(t[1:] != t[:-1], True)[:t.size]   # of equal stamps the last counts
    t, v, r = t[last], c[last, 0], c[last, 1]
    out['n_steps'] = float(max(t.size - 1, 0))
    if t.size < 2:
        return out
    dt, dv, dr = np.diff(t), np.diff(v), np.diff(r)
    span = float(t[-1] - t[0])
    abs_dv = np.abs(dv)
    rate = abs_dv / dt
    sign = np.where(np.abs(r) > dead_band_rad_s, np.sign(r), 0.0)
    signed = sign[sign != 0.0]
    flips = int(np.count_nonzero(signed[1:] != signed[:-1]))
    p50, p95 = np.percentile(abs_dv, [50.0, 95.0])
    out.update(dv_step_p50_m_s=float(p50), dv_step_p95_m_s=float(p95),
               speed_rate_rms_m_s2=math.sqrt(float(np.sum(dv * dv / dt)) / span),
               speed_rate_p95_m_s2=float(np.percentile(rate, 95.0)),
               steer_rate_tv_rad_s2=float(np.sum(np.abs(dr))) / span,
               steer_rate_sign_changes_per_s=flips / span)
    out['jerk_cmd_rms_m_s3'], out['jerk_cmd_p95_m_s3'] = _jerk(t, v)
    return out


def robot_jerk_metrics(t_s: np.ndarray, q: np.ndarray, t0_s: float = -math.inf,
                       t1_s: float = math.inf) -> dict[str, float]:
    """RMS and p95 of the robot's jerk [m/s³] over [t0_s, t1_s], from its positions.

    The speed between two state samples is the displacement along the mean heading over Δt
    (signed: reversing is negative; lateral slip is not speed); the jerk its second finite
    difference, i.e. the third difference of the positions. Only meaningful on ground truth:
    odometry noise of 1 cm at 50 Hz differentiated three times is ~10³ m/s³.
    """
    t_s = np.asarray(t_s, dtype=float).reshape(-1)
    q = np.asarray(q, dtype=float).reshape(t_s.size, -1)
    keep = (t_s >= t0_s) & (t_s <= t1_s) & np.all(np.isfinite(q[:, :3]), axis=1)
    t, x, y, th = t_s[keep], q[keep, 0], q[keep, 1], q[keep, 2]
    unique = np.append(np.diff(t) > 0.0, True)[:t.size]
    t, x, y, th = t[unique], x[unique], y[unique], th[unique]
    out = dict.fromkeys(JERK_ROBOT_NAMES, math.nan)
    if t.size < 4:
        return out
    mid = 0.5 * (th[1:] + th[:-1])
    speed = (np.diff(x) * np.cos(mid) + np.diff(y) * np.sin(mid)) / np.diff(t)
    out['jerk_robot_rms_m_s3'], out['jerk_robot_p95_m_s3'] = _jerk(0.5 * (t[1:] + t[:-1]),
                                                                   speed)
    return out


def run_smoothness(run: RunData, t0_s: float = -math.inf,
                   t1_s: float = math.inf) -> dict[str, float]:
    """:func:`smoothness_metrics` of ``run``'s commands over [t0_s, t1_s], and the robot's jerk.

    The jerk (:func:`robot_jerk_metrics`) only when the state is ground truth (else NaN).
    """
    out = smoothness_metrics(run.cmd_t_s, run.cmd, t0_s, t1_s)
    if run.ground_truth:
        out.update(robot_jerk_metrics(run.t_s, run.q, t0_s, t1_s))
    return out


def headline_smoothness(metrics: Mapping[str, Any]) -> dict[str, float]:
    """The smoothness columns of a results row (:data:`HEADLINE_SMOOTHNESS`).

    Of the window the error headline uses: 'during_slip' with slip, else 'whole'
    (``metrics.headline_errors``); NaN without commands.
    """
    name = 'during_slip' if metrics.get('slip_intervals_s') else 'whole'
    block = metrics.get('windows', {}).get(name, {}).get('smoothness', {})
    return {key: float(block.get(key, math.nan)) for key in HEADLINE_SMOOTHNESS}


#: (key, column title) of the printed smoothness table
_COLUMNS = (('dv_step_p50_m_s', 'median \\|Δv\\|/step [m/s]'),
            ('dv_step_p95_m_s', 'p95 \\|Δv\\|/step [m/s]'),
            ('speed_rate_rms_m_s2', 'rms \\|Δv\\|/Δt [m/s²]'),
            ('speed_rate_p95_m_s2', 'p95 \\|Δv\\|/Δt [m/s²]'),
            ('steer_rate_sign_changes_per_s', 'δ̇ sign changes [1/s]'),
            ('steer_rate_tv_rad_s2', 'Σ\\|Δδ̇\\|/T [rad/s²]'),
            ('jerk_cmd_rms_m_s3', 'rms jerk cmd [m/s³]'),
            ('jerk_robot_rms_m_s3', 'rms jerk robot [m/s³]'))


def _number(value: float | None) -> str:
    if value is None or not math.isfinite(value):
        return '–'
    return f'{value:.3g}' if abs(value) < 1e5 else f'{value:.3e}'


def smoothness_markdown(windows: Mapping[str, Mapping[str, Any]],
                        order: Iterable[str] | None = None) -> str:
    """Command smoothness as a Markdown table, one row per window that has it.

    ``order``: which windows, in that order (default all). Empty string when no window has
    commands.
    """
    names = [n for n in dict.fromkeys(order if order is not None else windows)
             if 'smoothness' in windows.get(n, {})]
    if not names:
        return ''
    lines = ['| window | [t0, t1] [s] | ' + ' | '.join(t for _, t in _COLUMNS) + ' |',
             '|---|---|' + '---:|' * len(_COLUMNS)]
    for name in names:
        block = windows[name]
        sm = block['smoothness']
        lines.append(f'| {name.replace("_", " ")} | [{_number(block["t0_s"])}, '
                     f'{_number(block["t1_s"])}] | '
                     + ' | '.join(_number(sm.get(k)) for k, _ in _COLUMNS) + ' |')
    return '\n'.join(lines)
