"""Run every benchmark script and put what each prints into docs/benchmarks.md.

Each script's output goes verbatim into its own block of the doc (`<!-- BEGIN name -->`),
so every number there comes from a run anyone can repeat: `make bench`.

    .venv/bin/python bench/run_all.py [--only sim,path] [--no-docs]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import platform
import subprocess
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parent))
from docblock import replace_block  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = {  # block name -> command (relative to the repo)
    'demo': ['bench/bench_demo.py', '--repeat', '3'],
    'sim': ['bench/bench_sim.py'],
    'controller': ['bench/bench_controller.py'],
    'path': ['bench/bench_path.py'],
    'recorder': ['bench/bench_recorder_kill.py'],
    'compare': ['bench/compare_controllers.py', '--write-docs'],  # → docs/comparison.md
    'sweep': ['bench/bench_sweep.py'],
    'analyze': ['bench/bench_analyze.py'],
    'batch_process': ['bench/bench_batch.py', '--repeat', '5'],
    'envelope': ['bench/envelope.py'],
    'large_path': ['bench/bench_large_path.py'],
    'learning': ['bench/learning_suite.py'],
    'learning_measured': ['bench/learning_suite.py', '--mode', 'measured'],
    'learning_paper': ['bench/learning_paper_slip.py'],
    'onset_floor': ['bench/slip_onset_floor.py'],
    'paper_rates': ['bench/learning_paper_slip.py', '--rates',
                    '20,25,40,50,100,125,200,250,500,1000', '--durations', '140', '--mpc',
                    '--jobs', '2'],
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--only', default='', help='comma-separated block names')
    parser.add_argument('--no-docs', action='store_true', help='print only')
    args = parser.parse_args()
    names = args.only.split(',') if args.only else list(SCRIPTS)
    env = dict(os.environ, PYTHONPATH=str(ROOT), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=os.environ.get('ROS_DOMAIN_ID', '74'))
    doc = ROOT / 'docs' / 'benchmarks.md'
    machine = (f'{platform.machine()}, {os.cpu_count()} cores, Python '
               f'{platform.python_version()}, {time.strftime("%Y-%m-%d")}')
    for name in names:
        cmd = [sys.executable, *SCRIPTS[name]]
        print(f'== {name}: {" ".join(SCRIPTS[name])}', flush=True)
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        text = proc.stdout.strip()
        print(text)
        if proc.returncode != 0:
            print(proc.stderr[-3000:], file=sys.stderr)
            return proc.returncode
        if not args.no_docs and name != 'compare':  # compare writes docs/comparison.md
            markdown = name in ('compare', 'learning', 'learning_measured', 'learning_paper',
                                'onset_floor', 'paper_rates')
            body = text if markdown else f'```\n{text}\n```'
            replace_block(doc, name, f'`{" ".join(SCRIPTS[name])}` ({machine}, {wall:.0f} s)'
                          f'\n\n{body}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
