"""Figures of a run in the paper's layout (Fig. 4–8), headless (Agg, no pyplot state).

Long series are decimated for drawing only (at most ``MAX_POINTS`` per line); metrics are
always computed on the full data.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from adp_tracker.rundata import RunData

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ['decimate', 'plot_trajectory', 'plot_error_series', 'plot_metric_bars', 'plot_weights',
           'plot_commands', 'plot_compare', 'make_figures']

MAX_POINTS = 1500
DPI = 100
ERROR_TITLES = {
    'e_x': r'$e_x$ [m]', 'e_y': r'$e_y$ [m]', 'e_theta': r'$e_\theta$ [rad]',
    'e_delta': r'$e_\delta$ [rad]', 'cross_track': 'cross-track [m]',
    'along_track': 'along-track [m]', 'heading': 'heading error [rad]',
}
METRIC_TITLES = {'rmse': 'RMSE', 'ie': 'IE', 'iae': 'IAE', 'itae': 'ITAE', 'ise': 'ISE',
                 'itse': 'ITSE'}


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


def plot_trajectory(run: RunData, path: Path) -> Path:
    """Fig. 4a: robot trajectory over the reference, the slip part in red, onset circled."""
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
                ax.plot(x[sel][0], y[sel][0], 'o', mfc='none', mec='tab:red', ms=10)
        ax.plot(x[0], y[0], 'k^', ms=6, label='start')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_aspect('equal', adjustable='datalim')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize=8)
    ax.set_title('trajectory' + ('' if ref is not None else ' (no reference path recorded)'))
    return _save(fig, path)


def plot_error_series(run: RunData, errors: Mapping[str, np.ndarray], names: Sequence[str],
                      path: Path, title: str) -> Path:
    """Error time series, one panel per name, slip shaded (Fig. 4b–e, Fig. 5)."""
    names = [n for n in names if n in errors]
    fig = _figure(7.0, 1.6 * max(1, len(names)) + 0.6)
    axes = fig.subplots(max(1, len(names)), 1, sharex=True, squeeze=False)[:, 0]
    for ax, name in zip(axes, names, strict=False):
        t, e = decimate(run.t_s, errors[name])
        ax.plot(t, e, lw=0.9)
        ax.axhline(0.0, color='0.5', lw=0.6)
        _shade_slip(ax, run)
        ax.set_ylabel(ERROR_TITLES.get(name, name))
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel('t [s]')
    fig.suptitle(title)
    return _save(fig, path)


def plot_metric_bars(metrics: Mapping[str, Any], names: Sequence[str], path: Path) -> Path:
    """Fig. 6: one bar chart per metric (RMSE … ITSE) over the errors ``names``."""
    errs = metrics.get('errors', {})
    names = [n for n in names if n in errs]
    fig = _figure(9.0, 5.0, hspace=0.35, wspace=0.35)
    axes = fig.subplots(2, 3).ravel()
    for ax, (key, title) in zip(axes, METRIC_TITLES.items(), strict=True):
        values = [errs[n][key] for n in names]
        ax.bar(range(len(names)), np.nan_to_num(np.asarray(values, dtype=float)),
               color='tab:blue')
        ax.set_xticks(range(len(names)), [ERROR_TITLES.get(n, n).split(' ')[0]
                                          for n in names], fontsize=8)
        ax.axhline(0.0, color='0.5', lw=0.6)
        ax.set_title(title)
        ax.grid(True, axis='y', alpha=0.3)
    return _save(fig, path)


def plot_weights(run: RunData, path: Path) -> Path:
    """Fig. 7: critic weights over time, slip shaded."""
    fig = _figure(7.0, 4.0)
    ax = fig.add_subplot()
    if run.weights_t_s.size:
        t, *cols = decimate(run.weights_t_s, *run.weights.T)
        for label, w in zip(run.weight_labels, cols, strict=True):
            ax.plot(t, w, lw=0.9, label=label)
        ax.legend(loc='best', fontsize=7, ncol=2)
    _shade_slip(ax, run)
    ax.set_xlabel('t [s]')
    ax.set_ylabel('critic weight')
    ax.grid(True, alpha=0.3)
    ax.set_title('critic weights')
    return _save(fig, path)


def plot_commands(run: RunData, path: Path) -> Path:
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
    return _save(fig, path)


def plot_compare(runs: Sequence[tuple[str, RunData, Mapping[str, np.ndarray]]],
                 path: Path) -> Path:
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
    return _save(fig, path)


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
        files.append(plot_error_series(run, errors, ('cross_track', 'heading', 'e_delta'),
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
