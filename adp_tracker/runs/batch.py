"""Batch runner: scenarios and sweeps without ROS, through the same pure modules.

One control step here is what the ROS nodes do in lockstep: the simulator's measurement goes
through the message conversions the controller node sees (heading via a quaternion, stamps in
nanoseconds, the reference rebuilt from its published poses), the controller node's
:class:`~adp_tracker.core.loop.ControlLoop` steps once (odometry gate, controller, governor), the
simulator integrates one control period. So a lockstep ROS run and a batch run of the same
scenario give the same metrics (tested to 1e-6 relative). The command line is
:mod:`adp_tracker.runs.batch_cli` (``ros2 run adp_tracker batch``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
import csv
from dataclasses import dataclass
import itertools
import json
import math
from pathlib import Path
import time
from typing import Any

import numpy as np

from adp_tracker.analysis.metrics import (
    LOST_CROSS_TRACK_M,
    compute_metrics,
    headline_errors,
    is_lost,
    run_errors,
)
from adp_tracker.analysis.smoothness import headline_smoothness
from adp_tracker.controllers import make_controller
from adp_tracker.core.governor import safety_settings
from adp_tracker.core.loop import ControlLoop, safety_values
from adp_tracker.core.rundata import RunData
from adp_tracker.path import ReferencePath, path_from_arrays
from adp_tracker.ros.msgconv import ns_to_s, s_to_sec_nanosec
from adp_tracker.runs.scenario import Scenario, ScenarioError
from sim_node.model import Simulator

#: a run lists at most this many held steps (faults) among its warnings
_MAX_WARNINGS = 20


def reference_arrays(scenario: Scenario) -> dict[str, np.ndarray]:
    """The poses the reference node publishes for ``scenario`` (stamped, every spacing_m)."""
    arrays = scenario.reference().to_arrays(scenario.path['spacing_m'])
    return {key: arrays[key] for key in ('t_s', 'x_m', 'y_m', 'yaw_rad')}


def as_received(arrays: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Path arrays as a subscriber decodes them: stamps in whole ns, yaw via a quaternion."""
    t = np.array([_stamp_roundtrip(v) for v in arrays['t_s']])
    yaw = np.array([_yaw_roundtrip(v) for v in arrays['yaw_rad']])
    return {'t_s': t, 'x_m': np.asarray(arrays['x_m'], float),
            'y_m': np.asarray(arrays['y_m'], float), 'yaw_rad': yaw}


def _yaw_roundtrip(yaw: float) -> float:
    half = 0.5 * yaw
    qz, qw = math.sin(half), math.cos(half)
    return math.atan2(2.0 * qw * qz, 1.0 - 2.0 * qz * qz)


def _stamp_roundtrip(t: float) -> float:
    sec, nanosec = s_to_sec_nanosec(t)
    return ns_to_s(sec * 1_000_000_000 + nanosec)


def reference_path(scenario: Scenario) -> ReferencePath:
    """The reference as the controller node builds it from the published Path."""
    return path_from_arrays(as_received(reference_arrays(scenario)),
                            wheelbase_m=scenario.controller['model.wheelbase_m'],
                            speed_m_s=scenario.path['speed_m_s'])


def robot_parameters(scenario: Scenario) -> dict[str, float]:
    """The controller node's read-only ``robot.*``: what the scenario's robot declares.

    Only the finite limits (the node keeps its defaults for the others; a scenario without
    limits, like the paper's, runs only with ``unbounded_commands``).
    """
    return {f'robot.{key}': float(value) for key, value in scenario.vehicle.items()
            if key != 'wheelbase_m' and math.isfinite(value)}


def control_loop(scenario: Scenario) -> ControlLoop:
    """The scenario's controller in the loop the controller node runs (gate, governor).

    ScenarioError when the governor refuses the limits (a scenario without limits needs
    ``unbounded_commands: true``), with the node's reason.
    """
    config = scenario.controller_config()
    values = safety_values(scenario.controller, robot_parameters(scenario),
                           scenario.unbounded_commands)
    try:
        limits, check = safety_settings(values)
    except ValueError as exc:
        raise ScenarioError(f'the controller refuses the scenario: {exc}') from None
    # the published reference is stamped: 'auto' keeps it on the clock, as the node does
    mode = 'path' if scenario.tracking_mode == 'path' else 'time'
    return ControlLoop(make_controller(config), limits, check, period_s=scenario.period_s,
                       wheelbase_m=config.model.wheelbase_m, mode=mode)


def run_scenario(scenario: Scenario, progress: Callable[[float], None] | None = None,
                 stop_when_lost: bool = False) -> RunData:
    """Simulate ``scenario`` closed loop; the run as :class:`RunData` (ground-truth states).

    Each step is :class:`~adp_tracker.core.loop.ControlLoop`'s, as in the controller node: the
    gate, the controller, the governor (faults answered with a zero command and listed in
    ``warnings``). ``progress`` gets the fraction done now and then. With ``stop_when_lost``
    the run ends early once the robot is more than ``LOST_CROSS_TRACK_M`` off the path after
    slip starts (for stability sweeps; the metrics then cover the run up to that point).
    """
    sim = Simulator(scenario.sim_config())
    loop = control_loop(scenario)
    path = reference_path(scenario)
    if problem := loop.set_path(path):
        raise ScenarioError(problem)
    labels = loop.controller.weight_labels
    n = scenario.n_steps
    t_s = np.empty(n + 1)
    q = np.empty((n + 1, 4))
    cmd = np.empty((n + 1, 2))
    slip = np.empty(n + 1, dtype=bool)
    weights = np.full((n + 1, len(labels)), np.nan)
    ref_s = np.full(n + 1, np.nan)   # path following: the reference point the loop tracked
    slip_start = scenario.sim_config().slip.onset_s
    last = n
    warnings: list[str] = []
    isfinite = math.isfinite
    for k in range(n + 1):
        t = sim.t_s
        stamp = _stamp_roundtrip(t)
        state = sim.state_list()   # floats: no array to build and to read back
        t_s[k], q[k], slip[k] = stamp, state, sim.slip_active
        if not all(map(isfinite, state)):
            # the loop broke down (diverged): keep what was simulated up to here
            warnings.append(f'run stopped at t = {t:.3f} s: the state is no longer finite')
            last = k - 1
            break
        meas = sim.measure()
        meas[2] = _yaw_roundtrip(meas.item(2))
        step = loop.step_measured(stamp, meas)
        if step is None:  # cannot happen with a simulator's increasing stamps
            raise RuntimeError(f'the loop gave no command at t = {t:.3f} s')
        cmd[k] = step.speed_m_s, step.steer_rate_rad_s
        ref_s[k] = step.reference_s_m   # NaN unless following
        out = step.output
        if out is None:
            if len(warnings) < _MAX_WARNINGS:
                warnings.append(f't = {t:.3f} s: {step.status}: {step.message}')
        elif out.weights is not None:
            weights[k] = out.weights
        if stop_when_lost and out is not None and t >= slip_start \
                and abs(out.errors[4]) > LOST_CROSS_TRACK_M:
            last = k
            break
        if k < n:
            try:
                sim.advance(step.speed_m_s, step.steer_rate_rad_s, scenario.period_s)
            except ValueError as exc:
                warnings.append(f'run stopped at t = {t:.3f} s: {exc}')
                last = k
                break
        if progress is not None and k % 500 == 0:
            progress(k / n)
    m = last + 1
    has_weights = bool(labels)
    stepped = np.isfinite(ref_s[:m])
    return RunData(
        t_s=t_s[:m], q=q[:m], path=path, slip_t_s=t_s[:m], slip_active=slip[:m],
        weights_t_s=t_s[:m] if has_weights else np.zeros(0),
        weights=weights[:m] if has_weights else np.zeros((0, 0)),
        weight_labels=labels, cmd_t_s=t_s[:m], cmd=cmd[:m], source=f'batch:{scenario.name}',
        t0_s=0.0, ground_truth=True, warnings=tuple(warnings),
        tracking_mode='path' if loop.mode == 'path' else 'time',
        reference_t_s=t_s[:m][stepped], reference_s_m=ref_s[:m][stepped])


@dataclass(frozen=True)
class RunResult:
    """One run's metrics and the summary row of a results table."""

    label: dict[str, Any]
    metrics: dict[str, Any]
    lost: bool
    wall_s: float
    run: RunData | None = None

    def row(self) -> dict[str, Any]:
        """Flat row: the swept values, then the headline numbers.

        The cross-track and smoothness columns are of one window (``error_window``: during
        slip when the run has slip, else the whole run); the others of the whole run.
        ``tracking_mode``: 'time' (errors against q_d(t)) or 'path' (path following: against
        the reference point the run recorded, docs/reference.md).
        """
        whole = self.metrics['errors']
        head = headline_errors(self.metrics)  # during slip when the run has slip, else whole
        done = self.metrics.get('completion', {})
        effort = self.metrics.get('effort', {})
        return {
            **self.label,
            'tracking_mode': self.metrics.get('tracking_mode', 'time'),
            'lost': self.lost,
            'completed': bool(done.get('completed', False)),
            'progress': round(float(done.get('progress', math.nan)), 4),
            't_complete_s': done.get('t_complete_s', math.nan),
            'stalled': bool(done.get('stalled', False)),
            't_end_s': round(self.metrics['t1_s'], 3),
            'error_window': head['window'],
            'cross_track_rmse_m': head['cross_track_rmse_m'],
            'cross_track_max_m': head['cross_track_max_m'],
            'cross_track_iae_m_s': whole['cross_track']['iae'],
            'cross_track_itae_m_s2': whole['cross_track']['itae'],
            'along_track_rmse_m': whole['along_track']['rmse'],
            'e_x_rmse_m': whole['e_x']['rmse'],
            'e_y_rmse_m': whole['e_y']['rmse'],
            'int_v2': effort.get('int_v2', math.nan),
            'int_steer_rate2': effort.get('int_steer_rate2', math.nan),
            **headline_smoothness(self.metrics),
            'wall_s': round(self.wall_s, 3),
        }


def evaluate(scenario: Scenario, label: Mapping[str, Any] | None = None,
             stop_when_lost: bool = False) -> RunResult:
    """Run ``scenario`` and compute its metrics (with the scenario's extra windows)."""
    t0 = time.perf_counter()
    run = run_scenario(scenario, stop_when_lost=stop_when_lost)
    errors = run_errors(run)
    metrics = compute_metrics(run, scenario.windows, errors)
    onset_s = scenario.sim_config().slip.onset_s   # inf without slip: after joining the path
    # the run ends at its last whole control period (n_steps of them), not at duration_s
    # when the period does not divide it (140 s at 66.7 Hz ends at 139.995 s)
    lost = is_lost(run, errors, metrics['completion'],
                   after_s=onset_s if math.isfinite(onset_s) else None,
                   cross_track_max_m=LOST_CROSS_TRACK_M,
                   duration_s=scenario.n_steps * scenario.period_s)
    metrics['warnings'] = list(run.warnings)
    return RunResult(dict(label or {}), metrics, lost, time.perf_counter() - t0, run)


def write_figures(run: RunData, metrics: Mapping[str, Any], out_dir: str | Path) -> list[Path]:
    """The analysis figures of a run (``analysis.plots.make_figures``) as PNGs in ``out_dir``.

    Only on demand (``batch --figures``): matplotlib is imported here, not by a batch run.
    """
    from adp_tracker.analysis import plots  # noqa: PLC0415 (matplotlib only when plotting)

    return plots.make_figures(run, run_errors(run), metrics, out_dir)


def sweep(scenario: Scenario, axes: Mapping[str, Sequence[Any]],
          progress: Callable[[str], None] | None = None) -> list[RunResult]:
    """Every combination of ``axes`` (dotted key → values) applied to ``scenario``."""
    keys = list(axes)
    combos = list(itertools.product(*(axes[k] for k in keys))) if keys else [()]
    results = []
    for i, values in enumerate(combos, 1):
        label = dict(zip(keys, values, strict=True))
        result = evaluate(scenario.with_overrides(label), label)
        results.append(result)
        if progress is not None:
            row = result.row()
            progress(f'[{i}/{len(combos)}] {label or scenario.name}: cross-track RMSE '
                     f'{100 * row["cross_track_rmse_m"]:.2f} cm, max '
                     f'{100 * row["cross_track_max_m"]:.2f} cm'
                     f'{" LOST" if result.lost else ""} ({result.wall_s:.1f} s)')
    return results


def stability_boundary(scenario: Scenario, key: str = 'sim.slip_amplitude', lo: float = 0.0,
                       hi: float = 1.0, tol: float = 0.01,
                       progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Largest value of ``key`` in [lo, hi] that is still tracked (bisection to ``tol``).

    Tracked = not lost (see :data:`LOST_CROSS_TRACK_M`). Lost already at ``lo``: boundary NaN;
    tracked at ``hi`` too: boundary ``hi`` with ``bounded`` False.
    """
    def tracked(value: float) -> bool:
        result = evaluate(scenario.with_overrides({key: value}), stop_when_lost=True)
        if progress is not None:
            progress(f'  {key}={value:.4f}: {"lost" if result.lost else "tracked"}')
        return not result.lost

    if not tracked(lo):
        return {'key': key, 'boundary': math.nan, 'first_lost': lo, 'bounded': True,
                'tol': tol, 'note': f'lost already at {key}={lo}'}
    if tracked(hi):
        return {'key': key, 'boundary': hi, 'bounded': False, 'tol': tol}
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if tracked(mid):
            lo = mid
        else:
            hi = mid
    return {'key': key, 'boundary': lo, 'first_lost': hi, 'bounded': True, 'tol': tol}


def write_table(results: Iterable[RunResult], out_dir: str | Path) -> Path:
    """results.csv, results.json and results.md in ``out_dir``; returns the Markdown path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = [r.row() for r in results]
    if not rows:
        raise ValueError('no results to write')
    with (out / 'results.csv').open('w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    (out / 'results.json').write_text(json.dumps(rows, indent=2, default=float) + '\n')
    md = out / 'results.md'
    md.write_text(markdown_table(rows) + '\n')
    return md


def markdown_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """A Markdown table of result rows; RMSE and max columns in m are shown in cm."""
    def in_cm(key: str) -> bool:
        return key.endswith('_m') and ('rmse' in key or 'max' in key)

    def fmt(key: str, value: Any) -> str:
        if isinstance(value, float):
            return f'{100 * value:.2f}' if in_cm(key) else f'{value:.4g}'
        return str(value)

    headers = [k[:-2] + '_cm' if in_cm(k) else k for k in rows[0]]
    lines = ['| ' + ' | '.join(headers) + ' |', '|' + '---|' * len(headers)]
    lines += ['| ' + ' | '.join(fmt(k, v) for k, v in row.items()) + ' |' for row in rows]
    return '\n'.join(lines)
