"""Figures of a run in the paper's layout (Fig. 4–8), headless (Agg, no pyplot state).

Every axis carries its unit. Each ``plot_*`` saves the Figure its ``*_figure`` twin builds (the
tests read the matplotlib objects). Long series are decimated for drawing only (at most
``MAX_POINTS`` per line); metrics are always computed on the full data.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from adp_tracker.core.angles import wrap_angle
from adp_tracker.core.rundata import RunData

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ['ERROR_TITLES', 'ERROR_UNITS', 'METRIC_UNITS', 'MIN_COURSE_SPEED_M_S',
           'commands_figure', 'compare_figure', 'course_errors', 'decimate',
           'error_series_figure', 'make_figures', 'metric_bars_figure', 'plot_commands',
           'plot_compare', 'plot_error_series', 'plot_metric_bars', 'plot_trajectory',
           'plot_weights', 'trajectory_figure', 'weight_changes', 'weights_figure']

MAX_POINTS = 1500
DPI = 100
#: the unit of each error series
ERROR_UNITS = {'e_x': 'm', 'e_y': 'm', 'e_theta': 'rad', 'e_delta': 'rad', 'cross_track': 'm',
               'along_track': 'm', 'heading': 'rad', 'crab_angle': 'rad', 'course': 'rad'}
ERROR_TITLES = {
    'e_x': r'$e_x$ [m]', 'e_y': r'$e_y$ [m]', 'e_theta': r'$e_\theta$ [rad]',
    'e_delta': r'$e_\delta$ [rad]', 'cross_track': 'cross-track [m]',
    'along_track': 'along-track [m]', 'heading': 'heading − path [rad]',
    'crab_angle': 'crab angle [rad]', 'course': 'heading − crab-\ncorrected [rad]',
}
#: metric -> its unit for an error of unit u
METRIC_UNITS = {'rmse': '{u}', 'ie': '{u}·s', 'iae': '{u}·s', 'itae': '{u}·s²',
                'ise': '{u}²·s', 'itse': '{u}²·s²'}
#: below this ground speed the course (direction of motion) is undefined [m/s]
MIN_COURSE_SPEED_M_S = 0.05


def _figure(width_in: float, height_in: float, **margins: float) -> Figure:
    """A figure with fixed margins in inches (a layout engine would double the drawing time)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), dpi=DPI)
    FigureCanvasAgg(fig)
    adjust = {'left': 0.85 / width_in, 'right': 1.0 - 0.2 / width_in,
              'bottom': 0.55 / height_in, 'top': 1.0 - 0.45 / height_in,
              'hspace': 0.25, 'wspace': 0.3}
    adjust.update(margins)
    fig.subplots_adjust(**adjust)
    return fig


def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    return path


def decimate(*arrays: np.ndarray, max_points: int = MAX_POINTS) -> tuple[np.ndarray, ...]:
    """Every k-th sample (and the last) so that at most ~``max_points`` remain."""
    n = len(arrays[0])
    if n <= max_points:
        return arrays
    idx = np.unique(np.append(np.arange(0, n, int(np.ceil(n / max_points))), n - 1))
    return tuple(np.asarray(a)[idx] for a in arrays)


def _shade_slip(ax: Axes, run: RunData) -> None:
    for k, (on, off) in enumerate(run.slip_intervals()):
        ax.axvspan(on, off, color='tab:red', alpha=0.08, lw=0,
                   label='slip' if k == 0 else None)


def _reference_xy(run: RunData) -> tuple[np.ndarray, np.ndarray] | None:
    if run.path is None:
        return None
    arrays = run.path.to_arrays(spacing_m=max(0.05, run.path.length_m / MAX_POINTS))
    return arrays['x_m'], arrays['y_m']


def course_errors(run: RunData, errors: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The crab angle and the heading error against the crab-corrected heading [rad].

    χ = direction of the ground velocity (from the positions), θ the heading:
    ``crab_angle`` = wrap(θ − χ) (what slip makes the robot hold on purpose) and ``course`` =
    wrap(heading error − crab angle) = χ − θ_path (the heading error once the crab is
    allowed for). NaN below :data:`MIN_COURSE_SPEED_M_S` and without a ``heading`` error.
    """
    n = run.t_s.size
    if 'heading' not in errors or n < 3:
        return {}
    x, y, theta = run.q[:, 0], run.q[:, 1], run.q[:, 2]
    dx, dy, dt = np.gradient(x), np.gradient(y), np.gradient(run.t_s)
    with np.errstate(divide='ignore', invalid='ignore'):
        speed = np.hypot(dx, dy) / dt
    moving = np.isfinite(speed) & (speed >= MIN_COURSE_SPEED_M_S)
    crab = np.where(moving, wrap_angle(theta - np.arctan2(dy, dx)), np.nan)
    course = wrap_angle(np.asarray(errors['heading'], dtype=float) - crab)
    return {'crab_angle': crab, 'course': course}


def trajectory_figure(run: RunData) -> Figure:
    """Fig. 4a: robot trajectory over the reference, the slip part in red, its onset circled."""
    fig = _figure(6.0, 6.0)
    ax = fig.add_subplot()
    ref = _reference_xy(run)
    if ref is not None:
        ax.plot(*ref, color='0.3', lw=1.0, ls='--', label='reference')
    if run.t_s.size:
        t, x, y = decimate(run.t_s, run.q[:, 0], run.q[:, 1])
        ax.plot(x, y, color='tab:blue', lw=1.2, label='robot')
        for k, (on, off) in enumerate(run.slip_intervals()):
            sel = (t >= on) & (t <= off)
            if np.any(sel):
                ax.plot(x[sel], y[sel], color='tab:red', lw=1.2,
                        label='robot (slip)' if k == 0 else None)
                ax.plot(x[sel][0], y[sel][0], 'o', mfc='none', mec='tab:red', ms=10,
                        label='slip onset' if k == 0 else None)
        ax.plot(x[0], y[0], 'k^', ms=6, label='start')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_aspect('equal', adjustable='datalim')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize=8)
    ax.set_title('trajectory' + ('' if ref is not None else ' (no reference path recorded)'))
    return fig


def plot_trajectory(run: RunData, path: Path) -> Path:
    """Fig. 4a as a PNG."""
    return _save(trajectory_figure(run), path)


def error_series_figure(run: RunData, errors: Mapping[str, np.ndarray], names: Sequence[str],
                        title: str) -> Figure:
    """Error time series, one panel per name, slip shaded (Fig. 4b–e, Fig. 5).

    The ``heading`` panel (against the path) also draws the crab angle; ``course`` is the
    heading error against the crab-corrected heading (:func:`course_errors`).
    """
    errors = {**errors, **course_errors(run, errors)}
    names = [n for n in names if n in errors]
    fig = _figure(7.0, 1.6 * max(1, len(names)) + 0.6, left=1.1 / 7.0)
    axes = fig.subplots(max(1, len(names)), 1, sharex=True, squeeze=False)[:, 0]
    for ax, name in zip(axes, names, strict=False):
        t, e = decimate(run.t_s, errors[name])
        ax.plot(t, e, lw=0.9, label=name.replace('_', ' '))
        if name == 'heading' and 'crab_angle' in errors:
            t, crab = decimate(run.t_s, errors['crab_angle'])
            ax.plot(t, crab, lw=0.9, ls='--', color='tab:orange',
                    label='crab angle (intended under slip)')
            ax.legend(loc='best', fontsize=7)
        ax.axhline(0.0, color='0.5', lw=0.6)
        _shade_slip(ax, run)
        ax.set_ylabel(ERROR_TITLES.get(name, name), fontsize=9)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel('t [s]')
    fig.suptitle(title)
    return fig


def plot_error_series(run: RunData, errors: Mapping[str, np.ndarray], names: Sequence[str],
                      path: Path, title: str) -> Path:
    """Error time series as a PNG (see :func:`error_series_figure`)."""
    return _save(error_series_figure(run, errors, names, title), path)


def metric_bars_figure(metrics: Mapping[str, Any], names: Sequence[str]) -> Figure:
    """Fig. 6: one bar chart per metric (RMSE … ITSE) and unit (m and rad never share an axis)."""
    errs = metrics.get('errors', {})
    names = [n for n in names if n in errs]
    units = list(dict.fromkeys(ERROR_UNITS.get(n, '-') for n in names)) or ['-']
    fig = _figure(13.0, 2.6 * len(units) + 0.8, hspace=0.55, wspace=0.45,
                  left=0.9 / 13.0)
    axes = fig.subplots(len(units), len(METRIC_UNITS), squeeze=False)
    for row, unit in zip(axes, units, strict=True):
        group = [n for n in names if ERROR_UNITS.get(n, '-') == unit]
        for ax, (key, unit_form) in zip(row, METRIC_UNITS.items(), strict=True):
            values = np.asarray([errs[n][key] for n in group], dtype=float)
            ax.bar(range(len(group)), np.nan_to_num(values), color='tab:blue')
            ax.set_xticks(range(len(group)), [ERROR_TITLES.get(n, n).split(' ')[0]
                                              for n in group], fontsize=8)
            ax.axhline(0.0, color='0.5', lw=0.6)
            ax.set_title(key.upper(), fontsize=9)
            ax.set_ylabel(f'[{unit_form.format(u=unit)}]', fontsize=8)
            ax.set_xlabel('error', fontsize=8)
            ax.grid(True, axis='y', alpha=0.3)
    return fig


def plot_metric_bars(metrics: Mapping[str, Any], names: Sequence[str], path: Path) -> Path:
    """Fig. 6 as a PNG."""
    return _save(metric_bars_figure(metrics, names), path)


def weight_changes(run: RunData) -> dict[str, np.ndarray]:
    """ΔW/W₀ per weight, the relative distance to the final weights and the relative rate.

    ``relative`` (K, k) = (W(t) − W(t₀)) / |W_i(t₀)| (a zero W_i(t₀) is scaled by ‖W(t₀)‖∞,
    or 1 if all are zero), ``distance`` (K,) = ‖W(t) − W(t_end)‖ / ‖W(t_end)‖ [-],
    ``rate`` (K,) = ‖dW/dt‖ / ‖W‖ [1/s] (NaN where not defined).
    """
    w, t = run.weights, run.weights_t_s
    if t.size == 0:
        return {}
    w0, w_end = w[0], w[-1]
    floor = max(float(np.max(np.abs(w0))), 1.0) * 1e-9
    scale = np.where(np.abs(w0) > floor, np.abs(w0), max(float(np.max(np.abs(w0))), 1.0))
    with np.errstate(divide='ignore', invalid='ignore'):
        distance = np.linalg.norm(w - w_end, axis=1) / np.linalg.norm(w_end)
        if t.size > 1:
            rate = np.linalg.norm(np.gradient(w, t, axis=0), axis=1) / np.linalg.norm(w, axis=1)
        else:
            rate = np.full(t.size, np.nan)
    return {'relative': (w - w0) / scale, 'distance': distance, 'rate': rate}


def weights_figure(run: RunData) -> Figure:
    """Fig. 7: relative weight changes ΔW/W₀, distance to the final weights, rate; slip shaded."""
    fig = _figure(7.0, 7.0, left=1.0 / 7.0)
    ax_rel, ax_dist, ax_rate = fig.subplots(3, 1, sharex=True)
    changes = weight_changes(run)
    if changes:
        t, *cols = decimate(run.weights_t_s, *changes['relative'].T)
        for label, w in zip(run.weight_labels, cols, strict=True):
            ax_rel.plot(t, w, lw=0.9, label=label)
        ax_rel.legend(loc='best', fontsize=6, ncol=5)
        for ax, key in ((ax_dist, 'distance'), (ax_rate, 'rate')):
            t, y = decimate(run.weights_t_s, changes[key])
            positive = np.where(y > 0.0, y, np.nan)
            if np.any(np.isfinite(positive)):
                ax.semilogy(t, positive, lw=0.9, color='tab:blue')
    ax_rel.axhline(0.0, color='0.5', lw=0.6)
    ax_rel.set_ylabel(r'$\Delta W_i/|W_i(0)|$ [-]')
    ax_dist.set_ylabel('‖W − W(end)‖ /\n‖W(end)‖ [-]')
    ax_rate.set_ylabel('‖dW/dt‖ / ‖W‖ [1/s]')
    for ax in (ax_rel, ax_dist, ax_rate):
        _shade_slip(ax, run)
        ax.grid(True, alpha=0.3)
    ax_rate.set_xlabel('t [s]')
    ax_rel.set_title('critic weights: relative change, convergence')
    return fig


def plot_weights(run: RunData, path: Path) -> Path:
    """Fig. 7 as a PNG."""
    return _save(weights_figure(run), path)


def commands_figure(run: RunData) -> Figure:
    """Commands v and δ̇ over time (control effort)."""
    fig = _figure(7.0, 3.6)
    axes = fig.subplots(2, 1, sharex=True)
    t, v, r = decimate(run.cmd_t_s, run.cmd[:, 0], run.cmd[:, 1])
    for ax, y, label in ((axes[0], v, 'v [m/s]'), (axes[1], r, r'$\dot\delta$ [rad/s]')):
        ax.plot(t, y, lw=0.9)
        _shade_slip(ax, run)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[1].set_xlabel('t [s]')
    return fig


def plot_commands(run: RunData, path: Path) -> Path:
    """The commands as a PNG."""
    return _save(commands_figure(run), path)


def compare_figure(runs: Sequence[tuple[str, RunData, Mapping[str, np.ndarray]]]) -> Figure:
    """Fig. 8: several runs' trajectories over the (first) reference, and cross-track error."""
    fig = _figure(11.0, 5.0, wspace=0.25)
    ax_xy, ax_ct = fig.subplots(1, 2)
    ref = next((_reference_xy(r) for _, r, _ in runs if r.path is not None), None)
    if ref is not None:
        ax_xy.plot(*ref, color='0.3', lw=1.0, ls='--', label='reference')
    for label, run, errors in runs:
        if run.t_s.size:
            _, x, y = decimate(run.t_s, run.q[:, 0], run.q[:, 1])
            ax_xy.plot(x, y, lw=1.0, label=label)
        if 'cross_track' in errors:
            t, e = decimate(run.t_s, errors['cross_track'])
            ax_ct.plot(t, e, lw=0.9, label=label)
    ax_xy.set_aspect('equal', adjustable='datalim')
    ax_xy.set_xlabel('x [m]')
    ax_xy.set_ylabel('y [m]')
    ax_xy.legend(fontsize=8)
    ax_xy.grid(True, alpha=0.3)
    ax_ct.set_xlabel('t [s]')
    ax_ct.set_ylabel('cross-track [m]')
    ax_ct.grid(True, alpha=0.3)
    ax_ct.legend(fontsize=8)
    return fig


def plot_compare(runs: Sequence[tuple[str, RunData, Mapping[str, np.ndarray]]],
                 path: Path) -> Path:
    """Fig. 8 as a PNG."""
    return _save(compare_figure(runs), path)


def make_figures(run: RunData, errors: Mapping[str, np.ndarray], metrics: Mapping[str, Any],
                 out_dir: str | Path,
                 compare: Sequence[tuple[str, RunData, Mapping[str, np.ndarray]]] = ()
                 ) -> list[Path]:
    """All figures the data allow, as PNGs in ``out_dir``; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files: list[Path] = []
    if run.t_s.size or run.path is not None:
        files.append(plot_trajectory(run, out / 'fig4a_trajectory.png'))
    if errors:
        files.append(plot_error_series(run, errors, ('e_x', 'e_y', 'e_theta', 'e_delta'),
                                       out / 'fig4b-e_errors.png', 'posture errors'))
        files.append(plot_error_series(run, errors, ('cross_track', 'heading', 'course',
                                                     'e_delta'),
                                       out / 'fig5_path_errors.png',
                                       'trajectory and angle tracking errors'))
        files.append(plot_metric_bars(metrics, ('e_x', 'e_y', 'e_theta', 'e_delta'),
                                      out / 'fig6_metrics.png'))
    if run.weights_t_s.size:
        files.append(plot_weights(run, out / 'fig7_weights.png'))
    if run.cmd_t_s.size:
        files.append(plot_commands(run, out / 'commands.png'))
    if compare:
        files.append(plot_compare(compare, out / 'fig8_compare.png'))
    return files
