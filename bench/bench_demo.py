"""End-to-end wall time of the main job: `demo` on vineyard.yaml (170 s of sim time).

Runs the installed console script (what `make demo` and `ros2 run adp_tracker demo` run)
--repeat times and prints the wall time of each run, split into the ROS run with recording
and the analysis with figures. Target (issue 6): <= 10 s in all on this 2-core machine.

    make build && .venv/bin/python bench/bench_demo.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--scenario', default=str(ROOT / 'config' / 'vineyard.yaml'))
    args = parser.parse_args()
    install = ROOT / 'install' / 'adp_tracker'
    exe = install / 'lib' / 'adp_tracker' / 'demo'
    if not exe.exists():
        print('no colcon install: run `make build` first', file=sys.stderr)
        return 2
    site = next((install / 'lib').glob('python3*/site-packages'))
    env = dict(os.environ, PYTHONPATH=str(site), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=os.environ.get('ROS_DOMAIN_ID', '73'))
    totals = []
    for i in range(args.repeat):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            subprocess.run([str(exe), '--scenario', args.scenario, '--out', tmp + '/out'],
                           env=env, check=True, capture_output=True)
            wall = time.perf_counter() - t0
            demo = json.loads(Path(tmp, 'out', 'metrics.json').read_text())['demo']
            msgs = sum(demo['messages'].values())
        totals.append(wall)
        print(f'run {i + 1}: {wall:.2f} s wall for the process (ROS run + recording '
              f'{demo["wall_s_run"]:.2f} s, with analysis and figures '
              f'{demo["wall_s_total"]:.2f} s; {msgs} messages recorded)')
    print(f'demo end to end: median {statistics.median(totals):.2f} s, '
          f'max {max(totals):.2f} s over {len(totals)} runs (target <= 10 s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
