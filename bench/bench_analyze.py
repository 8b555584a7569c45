"""`analyze` of a 140 s bag with figures: wall and CPU time (target <= 2 s), median of 3.

The bag is written from a 140 s vineyard batch run in our recorder's layout (test builders).

    PYTHONPATH=.:test .venv/bin/python bench/bench_analyze.py
"""

from __future__ import annotations

import contextlib
import io
from pathlib import Path
import statistics
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'test'))

from bag_messages import write_run  # noqa: E402

from adp_tracker.analysis.report import main as analyze  # noqa: E402
from adp_tracker.runs.batch import reference_arrays, run_scenario  # noqa: E402
from adp_tracker.runs.scenario import load_scenario  # noqa: E402


def main() -> None:
    scenario = load_scenario([ROOT / 'config' / 'vineyard.yaml'])
    run = run_scenario(scenario)
    with tempfile.TemporaryDirectory() as tmp:
        bag = write_run(run, Path(tmp) / 'bag', path_arrays=reference_arrays(scenario))
        walls, cpus = [], []
        for i in range(3):
            out = Path(tmp) / f'out{i}'
            t0, c0 = time.perf_counter(), time.process_time()
            with contextlib.redirect_stdout(io.StringIO()):
                analyze([str(bag), '--out', str(out)])
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        figures = len(list((Path(tmp) / 'out0' / 'figures').glob('*.png')))
    print(f'analyze of a 140 s bag ({run.t_s.size} states) with {figures} figures: wall median '
          f'{statistics.median(walls):.2f} s (min {min(walls):.2f}), CPU median '
          f'{statistics.median(cpus):.2f} s; target <= 2 s (interpreter start excluded)')


if __name__ == '__main__':
    main()
