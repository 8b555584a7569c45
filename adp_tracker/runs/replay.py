"""`replay`: what would controller X have commanded on a recorded run? (open loop, no rclpy).

    python -m adp_tracker.runs.replay BAG --controller NAME [--set controller.KEY=VALUE]...
        [--scenario FILE]... [--out DIR] [--no-plots] [--own-commands] [bag options of analyze]

The controller (:func:`adp_tracker.controllers.make_controller`) is stepped through the
recorded states and path (each path version from its time on, as a controller node would
receive it), once per state sample, with ``dt`` = the time since the previous sample (the
median period for the first), as the controller node does. It does not move the robot: the
next state is the recorded one. After each step it is told the recorded command
(``command_applied``), since that is what the robot executed (``--own-commands``: it is not).

Per step the result holds the controller's command next to the recorded one: the first
recorded command in [t_k, t_{k+1}) (the answer to that state), else the last one before t_k
(held). ``replay.csv`` (per step), ``replay.json`` (RMSE and max |difference| of v and δ̇)
and ``replay.png`` go to ``--out`` (default ``<BAG>_replay``).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import csv
from dataclasses import asdict, dataclass
import json
import math
from pathlib import Path
import sys
from typing import Any

import numpy as np

from adp_tracker.analysis.report import add_bag_arguments, json_safe, read_bag_runs
from adp_tracker.controllers import CONTROLLERS, ControllerConfig, make_controller
from adp_tracker.core.governor import safety_settings
from adp_tracker.core.loop import ControlLoop, safety_values
from adp_tracker.core.rundata import PathVersion, RunData

__all__ = ['ReplayResult', 'build_parser', 'controller_config', 'main', 'matched_commands',
           'replay_run', 'write_replay']

MIN_SPEED_FOR_STEER_M_S = 0.05
"""Below this speed the steering angle cannot be told from the motion (held)."""


@dataclass(frozen=True)
class ReplayResult:
    """Per step: time [s], the controller's and the recorded [v m/s, δ̇ rad/s], status."""

    t_s: np.ndarray
    commanded: np.ndarray
    recorded: np.ndarray
    status: tuple[str, ...]
    notes: tuple[str, ...] = ()

    @property
    def difference(self) -> np.ndarray:
        """The difference commanded − recorded (NaN where either is missing)."""
        return self.commanded - self.recorded

    def summary(self) -> dict[str, Any]:
        """RMSE and max |difference| of v and δ̇ over the steps with both commands."""
        diff = self.difference
        both = np.all(np.isfinite(diff), axis=1)
        out: dict[str, Any] = {'n_steps': int(self.t_s.size), 'n_compared': int(both.sum())}
        for j, name in enumerate(('speed_m_s', 'steer_rate_rad_s')):
            d = diff[both, j]
            out[name] = {'rmse': float(np.sqrt(np.mean(d * d))) if d.size else math.nan,
                         'max_abs': float(np.max(np.abs(d))) if d.size else math.nan}
        return out


def matched_commands(t_s: np.ndarray, cmd_t_s: np.ndarray, cmd: np.ndarray) -> np.ndarray:
    """The recorded command answering each state time (see the module docstring); NaN: none."""
    out = np.full((t_s.size, 2), np.nan)
    if cmd_t_s.size == 0:
        return out
    nxt = np.append(t_s[1:], np.inf)
    j = np.searchsorted(cmd_t_s, t_s, side='left')
    answer = (j < cmd_t_s.size) & (cmd_t_s[np.minimum(j, cmd_t_s.size - 1)] < nxt)
    out[answer] = cmd[j[answer]]
    held = ~answer & (j > 0)
    out[held] = cmd[j[held] - 1]
    return out


def _steering(run: RunData, wheelbase_m: float, notes: list[str]) -> np.ndarray:
    """δ of each sample: recorded, else from the motion, δ = atan(L·ω/v) (held when slow)."""
    delta = run.q[:, 3].copy()
    if np.all(np.isfinite(delta)):
        return delta
    if run.t_s.size < 2:
        return np.nan_to_num(delta)
    t = run.t_s
    speed = np.hypot(np.gradient(run.q[:, 0], t), np.gradient(run.q[:, 1], t))
    yaw_rate = np.gradient(run.q[:, 2], t)
    est = np.arctan(wheelbase_m * yaw_rate / np.maximum(speed, MIN_SPEED_FOR_STEER_M_S))
    last = 0.0
    for i in range(t.size):
        if not np.isfinite(delta[i]):
            delta[i] = est[i] if speed[i] >= MIN_SPEED_FOR_STEER_M_S else last
        last = float(delta[i])
    notes.append('no recorded steering angle: δ = atan(L·ω/v) from the recorded motion')
    return delta


def replay_loop(config: ControllerConfig, period_s: float,
                unbounded_commands: bool = False, mode: str = 'time') -> ControlLoop:
    """``config``'s controller in the controller node's loop (gate, output check, governor).

    ``mode``: the loop's tracking mode (time, or path: path following, as the run was driven).

    The recorded robot is taken to declare the model's finite limits; without finite limits
    the loop needs ``unbounded_commands`` (ValueError with the node's reason otherwise).
    """
    settings = config.to_parameters()
    robot = {f'robot.{key}': float(value) for key, value in asdict(config.model.limits).items()
             if math.isfinite(value)}
    try:
        limits, check = safety_settings(safety_values(settings, robot, unbounded_commands))
    except ValueError as exc:
        raise ValueError(f'the controller refuses these settings: {exc}') from None
    return ControlLoop(make_controller(config), limits, check, period_s=period_s,
                       wheelbase_m=config.model.wheelbase_m, mode=mode)


def replay_run(run: RunData, config: ControllerConfig, *, period_s: float | None = None,
               use_recorded: bool = True, unbounded_commands: bool = False) -> ReplayResult:
    """Step ``config``'s controller through ``run`` open loop (see the module docstring).

    ``period_s`` is the ``dt`` of the first step (default: the median sample period). Each
    step is the controller node's (:class:`~adp_tracker.core.loop.ControlLoop`: odometry gate,
    output check, governor; ``unbounded_commands`` lifts the limits).
    Raises ValueError when the run has no state samples or no path.
    """
    if run.t_s.size == 0:
        raise ValueError('the run has no state samples to replay')
    versions = run.path_versions or (
        (PathVersion(-math.inf, run.path),) if run.path is not None else ())
    if not versions:
        raise ValueError('the run has no path: a controller has nothing to track')
    notes: list[str] = []
    t = run.t_s
    if period_s is None:
        period_s = float(np.median(np.diff(t))) if t.size > 1 else 0.02
    if not (math.isfinite(period_s) and period_s > 0.0):
        raise ValueError(f'period_s: must be > 0, got {period_s}')
    q = run.q.copy()
    q[:, 3] = _steering(run, config.model.wheelbase_m, notes)
    recorded = matched_commands(t, run.cmd_t_s, run.cmd)
    # a path-following run is replayed following its path, as it was driven
    loop = replay_loop(config, period_s, unbounded_commands,
                       'path' if run.tracking_mode == 'path' else 'time')
    commanded = np.full((t.size, 2), np.nan)
    status: list[str] = []
    k_version = -1
    for k in range(t.size):
        while k_version + 1 < len(versions) and (
                k_version < 0 or versions[k_version + 1].t_from_s <= t[k]):
            k_version += 1
            if problem := loop.set_path(versions[k_version].path):
                notes.append(f'path {k_version + 1}: {problem}')
        given = (float(recorded[k, 0]), float(recorded[k, 1])) \
            if use_recorded and np.all(np.isfinite(recorded[k])) else None
        step = loop.step_measured(float(t[k]), q[k], applied=given)
        if step is None:
            status.append('out_of_order')
            continue
        if step.held:
            status.append(f'{step.status}: {step.message}')
            continue
        commanded[k] = step.speed_m_s, step.steer_rate_rad_s
        status.append(step.status)
    if not np.any(np.isfinite(recorded)):
        notes.append('the run has no recorded commands: nothing to compare with')
    return ReplayResult(t, commanded, recorded, tuple(status), tuple(notes))


def write_replay(result: ReplayResult, out_dir: Path, info: dict[str, Any],
                 plots: bool = True) -> dict[str, Any]:
    """replay.csv, replay.json (summary + ``info``) and replay.png; returns the summary."""
    out_dir.mkdir(parents=True, exist_ok=True)
    diff = result.difference
    with (out_dir / 'replay.csv').open('w', newline='') as fh:
        writer = csv.writer(fh)
        writer.writerow(('t_s', 'v_recorded_m_s', 'steer_rate_recorded_rad_s', 'v_replay_m_s',
                         'steer_rate_replay_rad_s', 'dv_m_s', 'dsteer_rate_rad_s', 'status'))
        for k in range(result.t_s.size):
            writer.writerow((repr(float(result.t_s[k])), *(repr(float(v)) for v in (
                *result.recorded[k], *result.commanded[k], *diff[k])), result.status[k]))
    summary = {**info, **result.summary(), 'notes': list(result.notes)}
    if plots:
        _plot(result, out_dir / 'replay.png', str(info.get('controller', '')))
        summary['figure'] = 'replay.png'
    (out_dir / 'replay.json').write_text(json.dumps(json_safe(summary), indent=2) + '\n')
    return summary


def _plot(result: ReplayResult, file: Path, name: str) -> None:
    """Plot v and δ̇ over time, recorded and replayed, and their difference."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from adp_tracker.analysis.plots import decimate

    fig = Figure(figsize=(9.0, 7.0), dpi=100)
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.08, top=0.95, hspace=0.3)
    axes = fig.subplots(3, 1, sharex=True)
    t, rec, cmd, diff = decimate(result.t_s, result.recorded, result.commanded,
                                 result.difference)
    for ax, j, unit in ((axes[0], 0, 'v [m/s]'), (axes[1], 1, r'$\dot\delta$ [rad/s]')):
        ax.plot(t, rec[:, j], color='0.4', lw=1.2, label='recorded')
        ax.plot(t, cmd[:, j], color='tab:blue', lw=0.9, ls='--', label=f'replay ({name})')
        ax.set_ylabel(unit)
        ax.legend(loc='upper right', fontsize=8)
    axes[2].plot(t, diff[:, 0], lw=0.9, label='Δv [m/s]')
    axes[2].plot(t, diff[:, 1], lw=0.9, label=r'$\Delta\dot\delta$ [rad/s]')
    axes[2].set_ylabel('replay − recorded')
    axes[2].set_xlabel('t [s]')
    axes[2].legend(loc='upper right', fontsize=8)
    axes[0].set_title('commands: recorded vs replayed (open loop)')
    fig.savefig(file, dpi=100)


def controller_config(name: str | None, sets: Sequence[str],
                      scenarios: Sequence[str] = ()) -> ControllerConfig:
    """The configuration of ``--scenario`` (its controller section), ``--controller``, ``--set``.

    ``--set`` keys must start with ``controller.``; ValueError (ScenarioError) otherwise or
    for a bad value.
    """
    from adp_tracker.runs.scenario import load_scenario, parse_set

    values: dict[str, Any] = dict(load_scenario(list(scenarios)).controller) if scenarios else {}
    if name is not None:
        values['controller'] = name
    for key, value in parse_set(list(sets)).items():
        if not key.startswith('controller.') or key == 'controller.':
            raise ValueError(f'--set {key}: expected controller.<dotted key>=VALUE')
        values[key.removeprefix('controller.')] = value
    return ControllerConfig.from_mapping(values)


def build_parser() -> argparse.ArgumentParser:
    """The `replay` command line."""
    parser = argparse.ArgumentParser(
        prog='replay', description='Step a controller through a recorded run (open loop) and '
        'compare its commands with the recorded ones.')
    parser.add_argument('bag', help='rosbag2 directory (sqlite3 or MCAP) or .mcap file')
    parser.add_argument('--controller', choices=CONTROLLERS,
                        help='the controller to replay (default: the scenario\'s, else '
                        'robust_adp)')
    parser.add_argument('--set', action='append', default=[], metavar='controller.KEY=VALUE',
                        help='a controller setting (dotted name, repeatable)')
    parser.add_argument('--scenario', action='append', default=[], metavar='FILE',
                        help='take the controller settings (and its model) from a scenario')
    parser.add_argument('--out', help='output directory (default: <bag>_replay)')
    parser.add_argument('--no-plots', action='store_true', help='no figure')
    parser.add_argument('--own-commands', action='store_true',
                        help='do not tell the controller the recorded commands')
    add_bag_arguments(parser, wheelbase=False)  # the path takes the model's wheelbase
    return parser


def main(argv: list[str] | None = None) -> int:
    """CLI entry point; returns the exit status (0 ok, 2 bad input)."""
    from adp_tracker.bag import BagError
    from adp_tracker.runs.scenario import load_scenario

    args = build_parser().parse_args(argv)
    out = Path(args.out) if args.out else Path(str(Path(args.bag)).rstrip('/') + '_replay')
    try:
        config = controller_config(args.controller, args.set, args.scenario)
        unbounded = bool(args.scenario) and load_scenario(args.scenario).unbounded_commands
        runs, chosen = read_bag_runs(args, args.bag, wheelbase_m=config.model.wheelbase_m)
        results = [(i, replay_run(runs.runs[i], config, use_recorded=not args.own_commands,
                                  unbounded_commands=unbounded)) for i in chosen]
    except (BagError, ValueError) as exc:
        print(f'replay: {exc}', file=sys.stderr)
        return 2
    n = len(runs.runs)
    for i, result in results:
        run = runs.runs[i]
        info = {'bag': str(args.bag), 'run': {'index': i + 1, 'of': n},
                'controller': config.controller, 'settings': config.to_parameters(),
                'source': run.source, 'run_notes': list(run.notes),
                'warnings': list(run.warnings)}
        target = out / f'run_{i + 1}' if len(results) > 1 else out
        summary = write_replay(result, target, info, plots=not args.no_plots)
        print(f'{run.source}: replay of {config.controller}, {summary["n_steps"]} steps, '
              f'{summary["n_compared"]} with a recorded command')
        for note in (*run.notes, *result.notes):
            print(f'  {note}')
        for key, unit in (('speed_m_s', 'm/s'), ('steer_rate_rad_s', 'rad/s')):
            m = summary[key]
            print(f'  {key}: RMSE {m["rmse"]:.3g} {unit}, max |Δ| {m["max_abs"]:.3g} {unit}')
        print(f'wrote {target}/replay.json, replay.csv'
              + (', replay.png' if not args.no_plots else ''))
    return 0


if __name__ == '__main__':
    sys.exit(main())
