"""End-to-end wall time and message budget of the main job: `demo` on vineyard.yaml.

Each run is one process, the demo's own ``main`` (what `make demo` runs) from a source tree
(this one, or ``--against`` another), with every ``Publisher.publish`` counted: the messages
published per control step (every topic, /tf, /clock and /diagnostics included; the
/parameter_events of the nodes' start counted apart), and the time split: process start
(interpreter, imports), ROS run + recording, reading the bag, metrics, figures.

``--against REV_OR_PATH`` (a git revision of this repository, or another source tree) runs
that tree and this one alternately, ``--repeat`` times each, and prints the medians and the
ratio this / other (issue 26: ``make demo`` <= 6 s quiet, <= 0.75 x today's tree paired;
<= 6 messages per control step). The machine's load (1-minute average) is printed with
each run: the ratio of a paired run holds under load better than the absolute times.

    .venv/bin/python bench/bench_demo.py [--repeat 3] [--against main]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from typing import Any

ROOT = Path(__file__).resolve().parents[1]

#: run in the child: count every publish, run the demo, write the counts next to metrics.json
_CHILD = r'''
import collections, json, sys
from rclpy.publisher import Publisher
counts = collections.Counter()
_publish = Publisher.publish
def publish(self, msg):
    counts[self.topic_name] += 1
    return _publish(self, msg)
Publisher.publish = publish
from adp_tracker.runs.demo import main
out = sys.argv[2]
status = main(['--scenario', sys.argv[1], '--out', out, '--domain-id', sys.argv[3]])
with open(out + '/published.json', 'w') as f:
    json.dump(dict(counts), f)
sys.exit(status)
'''


def _tree(against: str, tmp: Path) -> Path:
    """A source tree: ``against`` itself when it is one, else that git revision unpacked."""
    path = Path(against)
    if (path / 'adp_tracker').is_dir() and (path / 'sim_node').is_dir():
        return path.resolve()
    archive = tmp / 'tree.tar'
    with archive.open('wb') as f:
        subprocess.run(['git', '-C', str(ROOT), 'archive', against], stdout=f, check=True)
    tree = tmp / 'tree'
    with tarfile.open(archive) as tar:
        tar.extractall(tree, filter='data')
    return tree


def run_once(tree: Path, scenario: str, domain_id: int) -> dict[str, Any]:
    """One demo process from ``tree``: wall times [s] and publishes per control step."""
    env = dict(os.environ, PYTHONPATH=str(tree), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               MPLBACKEND='Agg')
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        out = tmp + '/out'
        t0 = time.perf_counter()
        subprocess.run([sys.executable, '-c', _CHILD, scenario, out, str(domain_id)],
                       env=env, check=True, capture_output=True, cwd=tmp)
        wall = time.perf_counter() - t0
        stored = json.loads(Path(out, 'metrics.json').read_text())
        published = json.loads(Path(out, 'published.json').read_text())
    demo, timing = stored['demo'], stored.get('timing_s', {})
    steps = stored['demo']['messages'].get('/ground_truth/odom') or 1
    start = published.pop('/parameter_events', 0)
    analysis = demo['wall_s_total'] - demo['wall_s_run']
    return {'wall_s': wall, 'ros_s': demo['wall_s_run'], 'analysis_s': analysis,
            'metrics_s': timing.get('metrics', float('nan')),
            'figures_s': timing.get('figures', float('nan')),
            'read_s': analysis - timing.get('metrics', 0.0) - timing.get('figures', 0.0),
            'start_s': wall - demo['wall_s_total'], 'load': load,
            'per_step': sum(published.values()) / steps, 'steps': steps,
            'start_messages': start, 'published': published,
            'recorded': sum(demo['messages'].values())}


def describe(label: str, r: dict[str, Any]) -> str:
    """One line per run."""
    return (f'{label}: {r["wall_s"]:.2f} s wall = start {r["start_s"]:.2f} + ROS run and '
            f'recording {r["ros_s"]:.2f} + reading the bag {r["read_s"]:.2f} + metrics '
            f'{r["metrics_s"]:.2f} + figures {r["figures_s"]:.2f}; {r["per_step"]:.2f} '
            f'messages published per control step ({r["steps"]} steps; '
            f'+{r["start_messages"]} parameter events at start), {r["recorded"]} recorded; '
            f'load {r["load"]:.1f}')


def _medians(runs: list[dict[str, Any]]) -> dict[str, float]:
    keys = ('wall_s', 'start_s', 'ros_s', 'read_s', 'metrics_s', 'figures_s', 'per_step')
    return {k: statistics.median(r[k] for r in runs) for k in keys}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--scenario', default=str(ROOT / 'config' / 'vineyard.yaml'))
    parser.add_argument('--against', metavar='REV_OR_PATH',
                        help='another tree (git revision or source directory), run alternately')
    parser.add_argument('--json', metavar='FILE', help='also write every run to FILE')
    args = parser.parse_args()
    domain = int(os.environ.get('ROS_DOMAIN_ID', '73'))
    with tempfile.TemporaryDirectory() as tmp:
        trees = {'this': ROOT}
        if args.against:
            trees = {'other': _tree(args.against, Path(tmp)), 'this': ROOT}
        names = {'this': 'this tree', 'other': args.against}
        runs: dict[str, list[dict[str, Any]]] = {k: [] for k in trees}
        for i in range(args.repeat):
            for label, tree in trees.items():
                r = run_once(tree, args.scenario, domain)
                runs[label].append(r)
                print(describe(f'run {i + 1} {label}', r), flush=True)
    for label, rs in runs.items():
        m = _medians(rs)
        top = ', '.join(f'{t} {n / rs[0]["steps"]:.2f}' for t, n in sorted(
            rs[0]['published'].items(), key=lambda kv: -kv[1]))
        print(f'{label} ({names[label]}): median {m["wall_s"]:.2f} s wall (start '
              f'{m["start_s"]:.2f}, ROS run + recording {m["ros_s"]:.2f}, reading '
              f'{m["read_s"]:.2f}, metrics {m["metrics_s"]:.2f}, figures {m["figures_s"]:.2f}), '
              f'{m["per_step"]:.2f} messages per control step (per topic: {top})')
    this = _medians(runs['this'])
    print(f'targets: demo <= 6 s on a quiet machine: {this["wall_s"]:.2f} s; messages per '
          f'control step <= 6: {this["per_step"]:.2f}')
    if 'other' in runs:
        other = _medians(runs['other'])
        print(f'paired: this / other = {this["wall_s"] / other["wall_s"]:.3f} (target <= 0.75; '
              f'ROS run + recording {this["ros_s"] / other["ros_s"]:.3f}); messages per step '
              f'{other["per_step"]:.2f} -> {this["per_step"]:.2f}')
    if args.json:
        Path(args.json).write_text(json.dumps(runs, indent=2, default=str) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
