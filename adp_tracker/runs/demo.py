"""`ros2 run adp_tracker demo`: the vineyard scenario end to end in one process.

sim + reference + controller + recorder on one executor and on sim time: the simulator runs
in lockstep (deterministic) as fast as possible (``--real-time`` paces it by the wall clock),
the recorder writes ``OUT/bag``; then the bag is analysed into ``OUT/metrics.json``,
``metrics.csv``, ``metrics.md`` and ``OUT/figures/``, and the metrics table is printed.

    demo [--scenario FILE ...] [--set SECTION.KEY=VALUE ...] [--controller NAME]
         [--out DIR] [--real-time] [--no-plots] [--full-rate]
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from datetime import datetime
import json
import os
from pathlib import Path
import sys
import time
from typing import Any

from adp_tracker.analysis.smoothness import smoothness_markdown
from adp_tracker.runs.batch import robot_parameters
from adp_tracker.runs.scenario import (
    Scenario,
    ScenarioError,
    default_scenario_file,
    load_scenario,
    parse_set,
)


def _overrides(section: dict[str, Any], **extra: Any) -> list[Any]:
    from rclpy.parameter import Parameter
    values = {**section, **extra}
    return [Parameter(k, value=list(v) if isinstance(v, tuple) else v)
            for k, v in values.items() if not (isinstance(v, tuple | list) and not v)]


class DemoError(RuntimeError):
    """The demo could not run (the message says why)."""


def run_ros(scenario: Scenario, bag_path: Path, real_time: bool = False,
            timeout_s: float | None = None, context: Any = None,
            progress: bool = True, domain_id: int | None = None,
            monitor_rate_hz: float | None = None,
            record_topics: Sequence[str] | None = None) -> dict[str, float]:
    """Run ``scenario`` through the four nodes on one executor; record to ``bag_path``.

    Sim time (/clock) where a node needs it: the reference (the path's stamp) and the
    recorder (the bag's log times); the controller runs per odometry stamp and its node clock
    is the wall clock (its /diagnostics stamps).

    The scenario's ``unbounded_commands`` lets the controller node publish without the
    command governor's limits (the paper's literal method, which has none): never on a robot.

    ``monitor_rate_hz`` (None: the nodes' default, 0 = every step) sets the rate of the
    monitoring topics (weights, errors, slip state) and ``record_topics`` the recorder's
    ``topics`` (None: its default, what the analysis reads; ``['all']`` the full set).

    Returns the recorder's message counts per topic (and ``diverged_at_s`` when the simulated
    state diverged and the run ended early). Raises DemoError on a stall.
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.exceptions import ParameterException
    from rclpy.executors import SingleThreadedExecutor

    from adp_tracker.nodes.controller import ControllerNode
    from adp_tracker.nodes.recorder import RecorderNode
    from adp_tracker.nodes.reference import ReferenceNode
    from sim_node.sim import SimNode

    own_context = context is None
    if own_context:
        context = Context()
        rclpy.init(context=context, domain_id=domain_id)
    if os.environ.get('ADP_DEMO_EXECUTOR', 'events') == 'events':
        from rclpy.experimental.events_executor import EventsExecutor
        executor = EventsExecutor(context=context)
    else:
        executor = SingleThreadedExecutor(context=context)
    nodes: list[Any] = []
    added: list[Any] = []
    recorder = None
    sim_time = {'use_sim_time': True}
    monitor = {} if monitor_rate_hz is None else {'monitor_rate_hz': float(monitor_rate_hz)}
    topics = {} if record_topics is None else {'topics': list(record_topics)}
    try:
        try:
            # the simulator first and the recorder last: a refused parameter leaves no bag
            sim = SimNode(context=context, parameter_overrides=_overrides(
                dict(scenario.sim), odom_rate_hz=scenario.control_rate_hz,
                real_time_factor=1.0 if real_time else 0.0, lockstep=True,
                duration_s=scenario.duration_s, autostart=False, **monitor))
            nodes.append(sim)
            controller = ControllerNode(context=context, parameter_overrides=_overrides(
                dict(scenario.controller), control_trigger='odometry',
                command_type=sim.command_type,
                control_rate_hz=scenario.control_rate_hz,
                reference_speed_m_s=scenario.path['speed_m_s'],
                unbounded_commands=scenario.unbounded_commands,
                tracking_mode=scenario.tracking_mode, **robot_parameters(scenario),
                **monitor))  # no /clock: the odometry trigger runs on the odometry's stamps
            nodes.append(controller)
            reference = ReferenceNode(context=context, parameter_overrides=_overrides(
                dict(scenario.path), wheelbase_m=scenario.vehicle['wheelbase_m'], **sim_time))
            nodes.append(reference)
            recorder = RecorderNode(context=context, parameter_overrides=_overrides(
                {}, bag_path=str(bag_path), command_type=sim.command_type, **topics,
                **sim_time))
            nodes.append(recorder)
        except (ValueError, ParameterException) as exc:
            hint = (' (the scenario key unbounded_commands: true, or demo '
                    '--unbounded-commands)' if 'unbounded_commands' in str(exc)
                    and not scenario.unbounded_commands else '')
            raise DemoError(f'a node refused the scenario: {type(exc).__name__}: {exc}{hint}') \
                from exc
        for node in nodes:
            executor.add_node(node)
            added.append(node)

        def spin_until(predicate: Any, what: str, limit_s: float) -> None:
            deadline = time.monotonic() + limit_s
            while not predicate():
                if time.monotonic() > deadline:
                    raise DemoError(f'timed out after {limit_s:.0f} s waiting for {what}')
                executor.spin_once(timeout_sec=0.05)

        # everything connected before t = 0, so the bag and the controller see every step
        spin_until(lambda: controller.path is not None, 'the reference path', 20.0)
        spin_until(lambda: sim.odom_pub.get_subscription_count() >= 2
                   and sim.truth_pub.get_subscription_count() >= 1
                   and sim.count_publishers(sim.cmd_topic) >= 1
                   and controller.cmd_pub.get_subscription_count() >= 2,
                   'the nodes to connect', 20.0)
        sim.start()
        n_steps = scenario.n_steps
        gt_topic = '/' + 'ground_truth/odom'
        cmd_topic = '/' + sim.cmd_topic
        wall0 = time.monotonic()
        limit = timeout_s if timeout_s is not None else (
            scenario.duration_s * 1.5 + 60.0 if real_time else 30.0 + 0.05 * n_steps)
        last_report = wall0

        def done() -> bool:
            nonlocal last_report
            counts = recorder.message_counts
            if progress and time.monotonic() - last_report > 2.0:
                last_report = time.monotonic()
                print(f'  t = {sim.sim.t_s:6.1f} / {scenario.duration_s:g} s sim '
                      f'({last_report - wall0:.1f} s wall)', file=sys.stderr, flush=True)
            # every state the simulator published is in the bag, with its command (a run
            # that diverged ends early: the simulator holds and says so)
            return (sim.finished and counts.get(gt_topic, 0) >= sim.published_steps
                    and counts.get(cmd_topic, 0) >= sim.published_steps)

        spin_until(done, f'{scenario.duration_s:g} s of sim time', limit)
        # let the last controller outputs of the final step reach the recorder
        deadline = time.monotonic() + 0.2
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        counts: dict[str, float] = dict(recorder.message_counts)
        if sim.diverged_at_s is not None:
            counts['diverged_at_s'] = sim.diverged_at_s
    finally:
        if recorder is not None:
            recorder.close()
        for node in added:
            executor.remove_node(node)
        for node in nodes:
            node.destroy_node()
        executor.shutdown()
        if own_context:
            rclpy.try_shutdown(context=context)
    return counts


def run_demo(scenario: Scenario, out_dir: str | Path, real_time: bool = False,
             plots: bool = True, context: Any = None, progress: bool = True,
             domain_id: int | None = None, full_rate: bool = False) -> dict[str, Any]:
    """Run, record, analyse. Returns the metrics dict (also written to ``out_dir``).

    ``full_rate``: every monitoring topic at every step, all recorded (a study's bag).
    """
    from adp_tracker.analysis.report import analyze_run
    from adp_tracker.bag import read_run

    out = Path(out_dir)
    bag = out / 'bag'
    if bag.exists():
        raise DemoError(f'{bag} exists: choose another --out (bags are never overwritten)')
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DemoError(f'--out {out}: cannot create the directory: {exc.strerror or exc}') \
            from None
    wall0 = time.perf_counter()
    counts = run_ros(scenario, bag, real_time=real_time, context=context, progress=progress,
                     domain_id=domain_id, monitor_rate_hz=0.0 if full_rate else None,
                     record_topics=('all',) if full_rate else None)
    wall_run = time.perf_counter() - wall0
    # one run by construction: a diverging robot's jumps are no restarts (split=False)
    run = read_run(bag, wheelbase_m=scenario.vehicle['wheelbase_m'],
                   speed_m_s=scenario.path['speed_m_s'], split=False)
    metrics = analyze_run(run, out, windows=scenario.windows, plots=plots, quiet=True,
                          label=scenario.name)
    wall = time.perf_counter() - wall0
    diverged = counts.pop('diverged_at_s', None)
    metrics['demo'] = {'scenario': scenario.source, 'wall_s_run': wall_run,
                       'wall_s_total': wall, 'messages': counts, 'diverged_at_s': diverged}
    stored = json.loads((out / 'metrics.json').read_text())
    stored['demo'] = metrics['demo']
    (out / 'metrics.json').write_text(json.dumps(stored, indent=2) + '\n')
    if progress:
        print(demo_summary(scenario, metrics, run.end_s, bag))
    return metrics


#: the rows of the printed error table: (error, title with its unit u)
SUMMARY_ROWS = (('cross_track', 'cross-track [m]'), ('along_track', 'along-track [m]'),
                ('heading', 'heading − path [rad]'), ('e_x', 'e_x [m]'), ('e_y', 'e_y [m]'),
                ('e_theta', 'e_θ [rad]'), ('e_delta', 'e_δ [rad]'))


def _number(value: float | None) -> str:
    if value is None or value != value:
        return '–'
    return f'{value:.4g}' if abs(value) < 1e5 else f'{value:.3e}'


def completion_line(name: str, completion: dict[str, Any]) -> str:
    """Whether the run completed the path (and when), or how far it got."""
    if completion.get('completed'):
        return f'{name}: path completed at t = {_number(completion.get("t_complete_s"))} s'
    return (f'{name}: path NOT completed (progress {_number(completion.get("progress"))}'
            f'{", stalled" if completion.get("stalled") else ""})')


def demo_summary(scenario: Scenario, metrics: dict[str, Any], end_s: float, bag: Path) -> str:
    """What the demo prints after a run: the slip window's errors first, every unit named.

    A divergence note, the error table of the slip window (of the whole run without slip;
    each row's unit u gives the columns' units), cross-track and heading per window, the
    command smoothness per window, the wall times and where the files are.
    """
    demo = metrics.get('demo', {})
    windows = metrics['windows']
    lines = []
    if demo.get('diverged_at_s') is not None:
        lines.append(f'{scenario.name}: the simulated state DIVERGED at t = '
                     f'{demo["diverged_at_s"]:.3f} s (controller '
                     f'{scenario.controller["controller"]}); the run ended there')
    lead = 'during_slip' if windows.get('during_slip', {}).get('errors') else 'whole'
    block = windows.get(lead, {'t0_s': float('nan'), 't1_s': float('nan'), 'errors': {}})
    lines.append(f'{scenario.name}: tracking errors {lead.replace("_", " ")} '
                 f'[{_number(block["t0_s"])}, {_number(block["t1_s"])}] s, tracking mode '
                 f'{metrics.get("tracking_mode", "time")} (u = the row\'s unit, '
                 'τ = t − run start)')
    lines.append('| error [u] | RMSE [u] | max abs [u] | IE [u·s] | IAE [u·s] | ITAE [u·s²] | '
                 'ISE [u²·s] | ITSE [u²·s²] |')
    lines.append('|---|' + '---:|' * 7)
    for name, title in SUMMARY_ROWS:
        m = block['errors'].get(name)
        if m:
            cells = [_number(m[k]) for k in ('rmse', 'max_abs', 'ie', 'iae', 'itae', 'ise',
                                             'itse')]
            lines.append(f'| {title} | ' + ' | '.join(cells) + ' |')
    lines.append('| window | [t0, t1] [s] | cross-track RMSE [cm] | cross-track max [cm] | '
                 'heading − path RMSE [rad] |')
    lines.append('|---|---|---:|---:|---:|')
    order = ['during_slip', *scenario.windows, 'before_slip', 'whole']
    for name in dict.fromkeys(order):
        errors = windows.get(name, {}).get('errors', {})
        if 'cross_track' in errors:
            w, ct = windows[name], errors['cross_track']
            lines.append(f'| {name.replace("_", " ")} | [{_number(w["t0_s"])}, '
                         f'{_number(w["t1_s"])}] | {_number(100 * ct["rmse"])} | '
                         f'{_number(100 * ct["max_abs"])} | '
                         f'{_number(errors.get("heading", {}).get("rmse"))} |')
    smooth = smoothness_markdown(windows, order)
    if smooth:
        lines.append(f'{scenario.name}: command smoothness (docs/analysis.md)')
        lines.append(smooth)
    lines.append(completion_line(scenario.name, metrics.get('completion', {})))
    lines.append(f'{scenario.name}: {end_s:g} s of sim time in {demo.get("wall_s_run", 0.0):.1f}'
                 f' s wall (ROS run + recording), {demo.get("wall_s_total", 0.0):.1f} s with '
                 'analysis and figures')
    out = bag.parent
    lines.append(f'bag: {bag}\nmetrics: {out / "metrics.json"} (all windows: metrics.md)')
    if metrics.get('figures'):
        lines.append(f'figures: {out / "figures"}')
    return '\n'.join(lines)


def _external_shutdown() -> type[BaseException]:
    from rclpy.executors import ExternalShutdownException
    return ExternalShutdownException


def build_parser() -> argparse.ArgumentParser:
    """The `demo` command line."""
    parser = argparse.ArgumentParser(prog='demo', description=__doc__.splitlines()[0])
    parser.add_argument('--scenario', action='append', default=[], metavar='FILE',
                        help='scenario YAML (default config/vineyard.yaml; repeat to layer)')
    parser.add_argument('--set', action='append', default=[], metavar='SECTION.KEY=VALUE',
                        help='override a scenario field, e.g. sim.slip_amplitude=0.3')
    parser.add_argument('--controller', help='controller name (= --set controller.controller=)')
    parser.add_argument('--out', help='output directory (default runs/<scenario>_<time>)')
    parser.add_argument('--real-time', action='store_true', help='pace by the wall clock')
    parser.add_argument('--no-plots', action='store_true', help='skip the figures')
    parser.add_argument('--full-rate', action='store_true',
                        help='every monitoring topic (weights, errors, convergence, slip) at '
                             'every step, and all recorded (default: 10 Hz, what the '
                             'analysis reads)')
    parser.add_argument('--unbounded-commands', action='store_true',
                        help='= --set unbounded_commands=true: publish without the command '
                             "limits (the paper's literal method, which has none; never on a "
                             'robot)')
    parser.add_argument('--domain-id', type=int, choices=range(0, 233), metavar='N',
                        help='ROS domain of the run (default: one of its own, 150-229)')
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `ros2 run adp_tracker demo` and `make demo`.

    Exit status: 0 done, 2 bad input (scenario, parameters, existing bag), 3 the run diverged
    (it ran, the results are written, but the robot was lost), 130 interrupted.
    """
    # DDS stays on this machine, and in a domain of this run's own unless one is given, so
    # two demos at once do not hear each other
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    args = build_parser().parse_args(list(argv) if argv is not None else None)
    domain = args.domain_id if args.domain_id is not None else 150 + os.getpid() % 80
    try:
        overrides = parse_set(args.set)
        if args.controller:
            overrides['controller.controller'] = args.controller
        if args.unbounded_commands:
            overrides['unbounded_commands'] = True
        scenario = load_scenario(args.scenario or [default_scenario_file()], overrides)
        out = Path(args.out) if args.out else Path('runs') / (
            f'{scenario.name}_{datetime.now().strftime("%Y%m%d_%H%M%S")}')
        print(f'demo: {scenario.source} in ROS domain {domain} (localhost only)',
              file=sys.stderr)
        if scenario.model_mismatch:
            print(f'demo: controller model mismatch (deliberate): {scenario.mismatch_text()}',
                  file=sys.stderr)
        metrics = run_demo(scenario, out, real_time=args.real_time, plots=not args.no_plots,
                           domain_id=domain, full_rate=args.full_rate)
    except (ScenarioError, DemoError) as exc:
        print(f'demo: {exc}', file=sys.stderr)
        return 2
    except (KeyboardInterrupt, _external_shutdown()):
        print('demo: interrupted; the bag written so far is closed and readable',
              file=sys.stderr)
        return 130
    return 3 if metrics['demo']['diverged_at_s'] is not None else 0


if __name__ == '__main__':
    sys.exit(main())
