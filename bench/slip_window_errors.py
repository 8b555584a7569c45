"""Where a controller's cross-track RMSE during slip comes from on vineyard.yaml (batch runs).

Per controller and seed (ground truth, the slip window [20, 140] s): the RMSE; the share of
its mean square in the slip onset's first 15 s (20-35 s, the first U-turn); the RMS there and
after; the lag autocorrelation of the cross-track error
after 35 s at 0.5 s and 2 s; the speed command at the onset (20.5-21 s); the mean along-track
error (positive: ahead of the schedule) and cross-track error in a few windows; the
steering-rate sign changes per second (docs/controller.md, "Where robust_adp's 1.23 cm ...").

    .venv/bin/python bench/slip_window_errors.py [--controllers robust_adp,mpc]
        [--seeds 0,1,2] [--set controller.critic.q_diag=[4,20,1,0.1] ...]
"""

from __future__ import annotations

import argparse
from pathlib import Path
import statistics
import sys

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from adp_tracker.analysis.metrics import run_errors  # noqa: E402
from adp_tracker.runs.batch import evaluate  # noqa: E402
from adp_tracker.runs.scenario import load_scenario  # noqa: E402

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'vineyard.yaml'
ONSET_S = (20.0, 35.0)
SLIP_S = (20.0, 140.0)
MEAN_WINDOWS_S = ((21.0, 24.0), (27.0, 33.0), (45.0, 52.0))


def _autocorrelation(x: np.ndarray, lag: int) -> float:
    x = x - x.mean()
    return float(np.corrcoef(x[:-lag], x[lag:])[0, 1])


def one_run(controller: str, seed: int, overrides: dict[str, object]) -> dict[str, float]:
    """The figures of one run (lengths in cm)."""
    scenario = load_scenario([CONFIG], {'controller.controller': controller,
                                        'sim.noise_seed': seed, **overrides})
    result = evaluate(scenario)
    run = result.run
    errors = run_errors(run)
    t, cross, along = run.t_s, errors['cross_track'], errors['along_track']
    slip = (t >= SLIP_S[0]) & (t <= SLIP_S[1])
    onset = slip & (t < ONSET_S[1])
    after = slip & (t >= ONSET_S[1])
    dt = float(np.median(np.diff(t)))
    smooth = result.metrics['windows']['during_slip']['smoothness']
    out = {
        'rmse': 100.0 * float(np.sqrt(np.mean(cross[slip] ** 2))),
        'onset_share': float(np.sum(cross[onset] ** 2) / np.sum(cross[slip] ** 2)),
        'rms_onset': 100.0 * float(np.sqrt(np.mean(cross[onset] ** 2))),
        'rms_after': 100.0 * float(np.sqrt(np.mean(cross[after] ** 2))),
        'ac_0.5s': _autocorrelation(cross[after], int(round(0.5 / dt))),
        'ac_2s': _autocorrelation(cross[after], int(round(2.0 / dt))),
        'v_onset': float(np.mean(run.cmd[(t >= 20.5) & (t < 21.0), 0])),
        'flips_per_s': float(smooth['steer_rate_sign_changes_per_s']),
        'dv_p50_m_s': float(smooth['dv_step_p50_m_s']),
    }
    for a, b in MEAN_WINDOWS_S:
        window = (t >= a) & (t < b)
        out[f'along_{a:g}-{b:g}'] = 100.0 * float(np.mean(along[window]))
        out[f'cross_{a:g}-{b:g}'] = 100.0 * float(np.mean(cross[window]))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--controllers', default='robust_adp,mpc')
    parser.add_argument('--seeds', default='0,1,2')
    parser.add_argument('--set', action='append', default=[], metavar='SECTION.KEY=VALUE',
                        help='a scenario override (a YAML value), e.g. '
                        'controller.critic.q_diag=[4,20,1,0.1]')
    args = parser.parse_args()
    overrides = {key: yaml.safe_load(value)
                 for key, value in (item.split('=', 1) for item in args.set)}
    seeds = [int(s) for s in args.seeds.split(',')]
    print(f'vineyard.yaml {overrides or ""}, seeds {seeds}: mean over the seeds '
          '(lengths in cm; along-track > 0: ahead of the schedule)')
    for controller in args.controllers.split(','):
        rows = [one_run(controller, seed, overrides) for seed in seeds]
        means = {key: statistics.fmean(r[key] for r in rows) for key in rows[0]}
        print(f'{controller}: ' + ', '.join(f'{key} {value:.3g}' for key, value in means.items()))


if __name__ == '__main__':
    main()
