"""Waypoint paths from smooth curves, sampled, rounded and noisy: what the spline makes of them.

Each trial draws a curve with curvature κ(s) = a·sin(b·s) + c (|κ| ≤ 0.6 1/m, 0.3-30 m long),
takes 2-300 of its points (evenly, at random or in clusters), rounds them to ``--decimals``,
adds ``--noise`` of white noise, gives a share of them noisy yaws (0.02 rad) and builds the
path with ``path_from_arrays`` (``--declare-noise``: with ``noise_m`` set to the noise, or
to half the rounding step). Prints how many were built, how many have a spline curvature
above 3 1/m (anywhere, and away from the ends), how many were refused and why (docs/reference.md).

    .venv/bin/python bench/path_fuzz.py [--trials 150] [--seed 5] [--decimals 6]
        [--noise 0] [--yaw-share 0] [--declare-noise] [--no-merge]
    .venv/bin/python bench/path_fuzz.py --cases   # the named cases of docs/reference.md

``--cases``: a surveyed sine (200 points at random x, rounded to 0.1 mm; seeds 3, 8, 13) and
a recorded one (every 5 cm with 1 / 5 / 20 mm of noise, seeds 0-7): the spline's largest
curvature and distance from the true curve, merged / interpolated / smoothed, and batch runs
of robust_adp and mpc on them (vineyard.yaml's robot and slip, cross-track RMSE during slip).
"""

from __future__ import annotations

import argparse
import collections
from pathlib import Path
import sys

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from adp_tracker.path import PathError, path_from_arrays  # noqa: E402
from adp_tracker.path.poses import MIN_SPACING_M  # noqa: E402

_SAMPLES = 4000        # points of the drawn curve
_KAPPA_SPIKE_1_M = 3.0  # "a spike": five times the curves' largest curvature


def _curve(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    length = rng.uniform(0.3, 30.0)
    a, b, c = rng.uniform(0.0, 0.4), rng.uniform(0.1, 2.0), rng.uniform(-0.2, 0.2)
    s = np.linspace(0.0, length, _SAMPLES)
    kappa = a * np.sin(b * s) + c
    th = np.concatenate(([0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * np.diff(s))))
    x = np.concatenate(([0.0], np.cumsum(np.cos(th[:-1]) * np.diff(s))))
    y = np.concatenate(([0.0], np.cumsum(np.sin(th[:-1]) * np.diff(s))))
    return x, y, th


def _indices(rng: np.random.Generator) -> np.ndarray:
    n = int(rng.integers(2, 300))
    mode = rng.choice(['even', 'random', 'clustered'])
    if mode == 'even':
        return np.linspace(0, _SAMPLES - 1, n).astype(int)
    if mode == 'random':
        return np.unique(rng.integers(0, _SAMPLES, n))
    centres = rng.integers(0, _SAMPLES, 5).repeat(n // 10 + 1)
    near = centres + rng.integers(0, 3, centres.size)
    return np.unique(np.concatenate((rng.integers(0, _SAMPLES, n // 2), near)).clip(
        0, _SAMPLES - 1))


def _kappa_and_error(path) -> tuple[float, float]:  # noqa: ANN001 (a ReferencePath)
    """Largest |κ| [1/m] and largest |y − 0.5·sin x| [m] along a path of the sine."""
    s = np.linspace(0.0, path.length_m, 3000)
    pts = np.array([path.point_s(float(v)) for v in s])
    return float(np.abs(pts[:, 3]).max()), float(np.abs(pts[:, 1] - 0.5 * np.sin(pts[:, 0])).max())


def _rmse_cm(x: np.ndarray, y: np.ndarray, controller: str, run_s: float,
             **overrides: object) -> str:
    """robust_adp / mpc on the points written as a waypoints file: RMSE during slip [cm]."""
    import tempfile

    from adp_tracker.runs.batch import evaluate
    from adp_tracker.runs.scenario import load_scenario
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / 'path.csv'
        csv.write_text('x_m,y_m\n' + ''.join(f'{a:.4f},{b:.4f}\n'
                                             for a, b in zip(x, y, strict=True)))
        scenario = load_scenario([Path(__file__).resolve().parents[1] / 'config' /
                                  'vineyard.yaml'], {
            'path.waypoints_file': str(csv), 'controller.controller': controller,
            'duration_s': run_s, 'sim.initial_x_m': float(x[0]) - 0.3 * (run_s > 40.0),
            'sim.initial_y_m': 0.2 * (run_s > 40.0), 'sim.initial_heading_rad':
            0.3 if run_s > 40.0 else 0.46, 'sim.slip_start_s': 5.0, 'sim.slip_stop_s': run_s,
            **overrides})
        result = evaluate(scenario, stop_when_lost=True)
    lost = ' (lost)' if result.lost else ''
    return f'{100.0 * result.row()["cross_track_rmse_m"]:.2f}{lost}'


def cases() -> None:
    """The named cases of docs/reference.md (see the module docstring)."""
    print('surveyed sine, 200 points at random x in [0, 8] m, rounded to 0.1 mm:')
    for seed in (3, 8, 13):
        x = np.sort(np.random.default_rng(seed).uniform(0.0, 8.0, 200))
        xr, yr = np.round(x, 4), np.round(0.5 * np.sin(x), 4)
        kept = _kappa_and_error(path_from_arrays({'x_m': xr, 'y_m': yr}, min_spacing_m=0.0))
        merged = _kappa_and_error(path_from_arrays({'x_m': xr, 'y_m': yr}))
        speed = (0.3, 0.5, 1.0)[seed % 3]
        runs = ', '.join(f'{c} {_rmse_cm(xr, yr, c, 60.0, **{"path.speed_m_s": speed})} cm'
                         for c in ('robust_adp', 'mpc'))
        print(f'  seed {seed}: max |kappa| kept {kept[0]:.1f}, merged {merged[0]:.2f} 1/m; '
              f'at {speed} m/s: {runs}')
    print('recorded sine y = 0.5 sin x every 5 cm over 12 m, noisy, seeds 0-7:')
    x = np.arange(0.0, 12.0, 0.05)
    for noise in (0.001, 0.005, 0.02):
        smooth, plain = [], []
        for seed in range(8):
            rng = np.random.default_rng(seed)
            arrays = {'x_m': x + rng.normal(0.0, noise, x.size),
                      'y_m': 0.5 * np.sin(x) + rng.normal(0.0, noise, x.size)}
            smooth.append(_kappa_and_error(path_from_arrays(arrays, noise_m=noise)))
            try:
                plain.append(f'{_kappa_and_error(path_from_arrays(arrays))[0]:.1f}')
            except PathError:
                plain.append('cusp')
        print(f'  {1000 * noise:g} mm: smoothed max |kappa| {max(k for k, _ in smooth):.2f} '
              f'1/m, within {1000 * max(e for _, e in smooth):.1f} mm of the sine; '
              f'interpolated max |kappa| {" ".join(plain)} 1/m')
    rng = np.random.default_rng(0)
    xn, yn = x + rng.normal(0.0, 0.02, x.size), 0.5 * np.sin(x) + rng.normal(0.0, 0.02, x.size)
    for controller in ('robust_adp', 'mpc'):
        noisy = _rmse_cm(xn, yn, controller, 32.0, **{'path.waypoints_noise_m': 0.02})
        exact = _rmse_cm(x, 0.5 * np.sin(x), controller, 32.0)
        print(f'  {controller} at 0.5 m/s: the 20 mm drive smoothed {noisy} cm, the exact sine '
              f'{exact} cm')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--trials', type=int, default=150)
    parser.add_argument('--seed', type=int, default=5)
    parser.add_argument('--decimals', type=int, default=6, help='rounding of the positions')
    parser.add_argument('--noise', type=float, default=0.0, help='position noise [m]')
    parser.add_argument('--yaw-share', type=float, default=0.0,
                        help='share of the paths given yaws (with 0.02 rad of noise)')
    parser.add_argument('--declare-noise', action='store_true',
                        help="build with noise_m = the noise (or half the rounding step)")
    parser.add_argument('--no-merge', action='store_true',
                        help='build with min_spacing_m = 0 (near-repeats kept, as before)')
    parser.add_argument('--cases', action='store_true', help="docs/reference.md's named cases")
    args = parser.parse_args()
    if args.cases:
        cases()
        return
    rng = np.random.default_rng(args.seed)
    counts: collections.Counter[str] = collections.Counter()
    declared = max(args.noise, 0.5 * 10.0 ** -args.decimals) if args.declare_noise else 0.0
    for _ in range(args.trials):
        x, y, th = _curve(rng)
        idx = _indices(rng)
        if idx.size < 2:
            counts['fewer than 2 points'] += 1
            continue
        arrays = {'x_m': np.round(x[idx] + rng.normal(0.0, args.noise, idx.size), args.decimals),
                  'y_m': np.round(y[idx] + rng.normal(0.0, args.noise, idx.size), args.decimals)}
        if rng.random() < args.yaw_share:
            arrays['yaw_rad'] = th[idx] + rng.normal(0.0, 0.02, idx.size)
        try:
            path = path_from_arrays(arrays, noise_m=declared,
                                    min_spacing_m=0.0 if args.no_merge else MIN_SPACING_M)
        except PathError as exc:
            counts['refused: ' + str(exc).split(' between')[0].split(' by ')[0]] += 1
            continue
        s = np.linspace(0.0, path.length_m, 2000)
        kappa = np.abs([path.point_s(float(v))[3] for v in s])
        inner = (s > 0.1 * path.length_m) & (s < 0.9 * path.length_m)
        counts['built'] += 1
        counts[f'|kappa| > {_KAPPA_SPIKE_1_M:g} 1/m'] += int(kappa.max() > _KAPPA_SPIKE_1_M)
        counts['... away from the ends'] += int(kappa[inner].max() > _KAPPA_SPIKE_1_M)
    print(f'{args.trials} curves, seed {args.seed}, positions rounded to {args.decimals} '
          f'decimals, noise {args.noise} m, yaw share {args.yaw_share}, declared noise_m '
          f'{declared:g} m{", near-repeats kept" if args.no_merge else ""}')
    for key, value in counts.items():
        print(f'  {key}: {value}')


if __name__ == '__main__':
    main()
