"""How much could a better critic gain? The best frozen Riccati critic per learning-suite case.

Upper bound for issue 10: on each case of bench/learning_suite.py (except the poor warm start)
a coordinate descent in log2 steps over the critic's Q/R (cross-track, heading and steering
weights, R; along-track weight fixed) finds the best frozen_adp critic (Riccati warm start of
the scaled Q/R) on the tuning seeds, which is then re-run on as many held-out seeds. For the
wheelbase cases also the oracle critic (Riccati of the true 0.8 m) and the oracle model.
Prints Markdown tables and the mean improvement over the cases. ``--save`` / ``--start``
continue a search with more evaluations (the docs' numbers: the defaults with ``--save s.json``,
then ``--start s.json --max-evals 12``).

    PYTHONPATH=. .venv/bin/python bench/learning_bound.py [--seeds 3] [--jobs 1] [--quick]
        [--max-evals 24] [--cases NAMES] [--save scales.json] [--start scales.json]
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
import json
import math
from pathlib import Path
import statistics
import sys
import time
from typing import Any

from learning_suite import cases

from adp_tracker.controllers import riccati_warm_start
from adp_tracker.controllers.robust_adp import ROBUST_Q_DIAG, ROBUST_R_DIAG
from adp_tracker.runs import sweep as sweeps
from adp_tracker.runs.scenario import Scenario, load_scenario

ROOT = Path(__file__).resolve().parents[1]
SKIP = 'poor warm start (0.2 x Riccati)'
TRUE_WHEELBASE_M = 0.8
#: the searched log2 scales: cross-track, heading, steering weight, R (both entries)
DIMS = ('q_c', 'q_h', 'q_d', 'r')
EXP_MAX = 5.0           # |log2 scale| ≤ this (1/32 … 32)
Point = tuple[float, ...]
Key = tuple[str, str, tuple[int, ...]]
Side = tuple[float, float, int]
RICCATI: Point = (0.0,) * len(DIMS)    # the default Q/R


def weights(point: Point) -> dict[str, list[float]]:
    """The critic overrides of a point (log2 scales of ``DIMS``)."""
    qc, qh, qd, r = (2.0 ** x for x in point)
    q0 = ROBUST_Q_DIAG
    return {'controller.critic.q_diag': [q0[0], q0[1] * qc, q0[2] * qh, q0[3] * qd],
            'controller.critic.r_diag': [ROBUST_R_DIAG[0] * r, ROBUST_R_DIAG[1] * r]}


def describe(point: Point) -> str:
    """Q and R of a point as written in the table."""
    w = weights(point)
    q = '/'.join(f'{v:.3g}' for v in w['controller.critic.q_diag'])
    r = '/'.join(f'{v:.3g}' for v in w['controller.critic.r_diag'])
    return f'Q {q}, R {r}'


class Evaluator:
    """Mean cross-track RMSE during slip of frozen_adp over seeds, cached per configuration."""

    def __init__(self, base: Scenario, jobs: int) -> None:
        self.base, self.jobs = base, jobs
        self.cache: dict[Key, float] = {}
        #: per configuration: largest cross-track max [m], mean along-track RMSE [m], runs lost
        self.side: dict[Key, Side] = {}
        self.n_runs = 0
        self.last_keys: list[Key] = []

    def mean_rmse(self, case: Mapping[str, object], extra: Sequence[Mapping[str, object]],
                  seeds: Sequence[int]) -> list[float]:
        """Mean RMSE [m] for each override set in ``extra`` (on top of ``case``)."""
        keys: list[Key] = [(repr(sorted(case.items())), repr(sorted(e.items())), tuple(seeds))
                           for e in extra]
        todo = [i for i, key in enumerate(keys) if key not in self.cache and key not in keys[:i]]
        specs: list[sweeps.RunSpec] = []
        for i in todo:
            for seed in seeds:
                scenario = self.base.with_overrides({**case, **extra[i],
                                                     'controller.controller': 'frozen_adp',
                                                     'sim.noise_seed': seed})
                specs.append(sweeps.RunSpec(len(specs), {'i': i, 'seed': seed}, scenario))
        results = sweeps.run_specs(specs, jobs=self.jobs)
        self.n_runs += len(results)
        per: dict[int, list[dict[str, Any]]] = {}
        for result in results:
            per.setdefault(result.label['i'], []).append(result.row())
        for i in todo:
            rows = per[i]
            rmse = [float(r['cross_track_rmse_m']) for r in rows]
            self.cache[keys[i]] = statistics.mean(v if math.isfinite(v) else math.inf
                                                  for v in rmse)
            self.side[keys[i]] = (max(float(r['cross_track_max_m']) for r in rows),
                                  statistics.mean(float(r['along_track_rmse_m']) for r in rows),
                                  sum(bool(r['lost']) for r in rows))
        self.last_keys = keys
        return [self.cache[key] for key in keys]


def search(ev: Evaluator, case: Mapping[str, object], seeds: Sequence[int], max_evals: int,
           start: Point = RICCATI) -> tuple[Point, float, float, int]:
    """Coordinate descent (log2 steps 1, then 0.5): best point, its RMSE, Riccati's, evals."""
    x = start
    f0, f = ev.mean_rmse(case, [weights(RICCATI), weights(x)], seeds)
    evals = 1 if x == RICCATI else 2
    for step in (1.0, 0.5):
        moved = True
        while moved and evals < max_evals:
            moved = False
            for d in range(len(DIMS)):
                if evals >= max_evals:
                    break
                trial = [x[:d] + (x[d] + s,) + x[d + 1:] for s in (step, -step)
                         if abs(x[d] + s) <= EXP_MAX]
                values = ev.mean_rmse(case, [weights(p) for p in trial], seeds)
                evals += len(trial)
                best = min(range(len(trial)), key=values.__getitem__)
                if values[best] >= f:
                    continue
                direction = trial[best][d] - x[d]
                x, f, moved = trial[best], values[best], True
                while evals < max_evals and abs(x[d] + direction) <= EXP_MAX:
                    p = x[:d] + (x[d] + direction,) + x[d + 1:]
                    value = ev.mean_rmse(case, [weights(p)], seeds)[0]
                    evals += 1
                    if value >= f:
                        break
                    x, f = p, value
                print(f'  {DIMS[d]} -> {describe(x)}: {100 * f:.3f} cm ({evals} evals)',
                      file=sys.stderr, flush=True)
    return x, f, f0, evals


def change(new: float, old: float) -> float:
    """Relative improvement [%] (positive = lower RMSE)."""
    return 100.0 * (old - new) / old


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=3,
                        help='tuning seeds 0..N-1, held-out seeds N..2N-1')
    parser.add_argument('--jobs', type=int, default=1, help='processes (0 = every core)')
    parser.add_argument('--quick', action='store_true', help='40 s runs (a smoke test)')
    parser.add_argument('--max-evals', type=int, default=24,
                        help='configurations tried per case (each on every tuning seed)')
    parser.add_argument('--cases', default='', help='comma-separated subset of the cases')
    parser.add_argument('--save', type=Path, help='write the chosen log2 scales (JSON) here')
    parser.add_argument('--start', type=Path,
                        help='start each case at the scales of a --save file (a continuation)')
    args = parser.parse_args()
    base = load_scenario([ROOT / 'config' / 'vineyard.yaml'],
                         {'duration_s': 40.0} if args.quick else {})
    w0 = [float(w) for w in riccati_warm_start(base.controller_config())]
    suite = {k: v for k, v in cases(w0).items() if k != SKIP
             and (not args.cases or k in args.cases.split(','))}
    tune, held = list(range(args.seeds)), list(range(args.seeds, 2 * args.seeds))
    starts = json.loads(args.start.read_text()) if args.start else {}
    ev = Evaluator(base, args.jobs)
    t0 = time.perf_counter()
    rows: list[tuple[str, float, float, float, float, int]] = []
    chosen: dict[str, Point] = {}
    sides: list[tuple[str, Side, Side]] = []
    for name, case in suite.items():
        print(f'{name}:', file=sys.stderr, flush=True)
        x, f, f0, evals = search(ev, case, tune, args.max_evals,
                                 tuple(float(v) for v in starts.get(name, RICCATI)))
        chosen[name] = x
        h0, h = ev.mean_rmse(case, [weights(RICCATI), weights(x)], held)
        rows.append((name, f0, f, h0, h, evals))
        sides.append((name, ev.side[ev.last_keys[0]], ev.side[ev.last_keys[1]]))
    # the nominal case's critic on every case (held-out seeds): one retuned Q/R for all?
    nominal = chosen.get('nominal')
    shared: dict[str, float] = {}
    if nominal is not None:
        for name, case in suite.items():
            h0 = ev.mean_rmse(case, [weights(RICCATI)], held)[0]
            shared[name] = change(ev.mean_rmse(case, [weights(nominal)], held)[0], h0)
    oracle: list[tuple[str, list[float], list[float]]] = []
    for name, case in suite.items():
        if 'controller.model.wheelbase_m' not in case:
            continue
        true_model = base.with_overrides({'controller.model.wheelbase_m': TRUE_WHEELBASE_M})
        w_true = [float(w) for w in riccati_warm_start(true_model.controller_config())]
        extra: list[dict[str, object]] = [{}, {'controller.critic.w0': w_true},
                                          {'controller.model.wheelbase_m': TRUE_WHEELBASE_M}]
        oracle.append((name, ev.mean_rmse(case, extra, tune), ev.mean_rmse(case, extra, held)))
    wall = time.perf_counter() - t0
    if args.save:
        args.save.write_text(json.dumps({k: list(v) for k, v in chosen.items()}, indent=1))

    print(f'{ev.n_runs} runs ({base.duration_s:g} s each, frozen_adp, tuning seeds {tune}, '
          f'held-out seeds {held}) in {wall:.0f} s')
    print()
    print('| case | frozen (Riccati) RMSE cm | best frozen found cm | improvement % | '
          'held-out improvement % | nominal\'s Q/R held-out % | chosen Q/R | evals |')
    print('|---|---|---|---|---|---|---|---|')
    for name, f0, f, h0, h, evals in rows:
        nom = f'{shared[name]:+.1f}' if name in shared else '–'
        print(f'| {name} | {100 * f0:.2f} | {100 * f:.2f} | {change(f, f0):+.1f} | '
              f'{change(h, h0):+.1f} | {nom} | {describe(chosen[name])} | {evals} |')
    tuned = statistics.mean(change(f, f0) for _, f0, f, _, _, _ in rows)
    held_mean = statistics.mean(change(h, h0) for _, _, _, h0, h, _ in rows)
    print()
    print(f'mean improvement of the best frozen critic over the Riccati one: {tuned:+.1f} % on '
          f'the tuning seeds, {held_mean:+.1f} % on the held-out seeds'
          + (f'; the nominal case\'s Q/R on every case (held-out): '
             f'{statistics.mean(shared.values()):+.1f} %' if shared else ''))
    print()
    print('held-out seeds, Riccati → chosen: cross-track max cm | along-track RMSE cm | lost')
    print()
    print('| case | cross-track max cm | along-track RMSE cm | runs lost |')
    print('|---|---|---|---|')
    for name, s0, s1 in sides:
        print(f'| {name} | {100 * s0[0]:.1f} → {100 * s1[0]:.1f} | '
              f'{100 * s0[1]:.1f} → {100 * s1[1]:.1f} | {s0[2]} → {s1[2]} |')
    if oracle:
        print()
        print('| case | frozen cm (tuning / held-out) | oracle critic cm (W from L = 0.8 m) | '
              'oracle model cm (controller L = 0.8 m) |')
        print('|---|---|---|---|')
        for name, t, ht in oracle:
            print(f'| {name} | {100 * t[0]:.2f} / {100 * ht[0]:.2f} | '
                  f'{100 * t[1]:.2f} / {100 * ht[1]:.2f} ({change(t[1], t[0]):+.1f} / '
                  f'{change(ht[1], ht[0]):+.1f} %) | {100 * t[2]:.2f} / {100 * ht[2]:.2f} '
                  f'({change(t[2], t[0]):+.1f} / {change(ht[2], ht[0]):+.1f} %) |')


if __name__ == '__main__':
    main()
