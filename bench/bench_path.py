"""Bench: µs per sample() + project() call on the vineyard path (analytic and rebuilt).

Run: `.venv/bin/python bench/bench_path.py`. Simulates a controller loop at 50 Hz along the
path: the robot is 0.1 m off the reference, the projection keeps its progress hint.
Also prints the build time of the rebuild from the published poses.

`--baselines` also prints the closed-loop numbers of pure pursuit and Stanley (docs/reference.md)
from a small RK4 integration of Eq. 1 (5 ms substeps, command held over 20 ms):
straight row from a 0.5 m offset, the field without slip, and the default scenario
(lateral slip 0.2 m/s from 20 to 140 s, odometry noise 1 cm / 0.2 deg, start
[-0.8, -1.2, 4pi/9, 0]).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
import sys
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from adp_tracker.controllers import (  # noqa: E402
    ControllerConfig,
    TrackingController,
    make_controller,
)
from adp_tracker.path import (  # noqa: E402
    ReferencePath,
    VineyardConfig,
    path_from_arrays,
    vineyard_path,
)


def make_baseline(name: str) -> TrackingController:
    """The baseline ``name`` (pure_pursuit, stanley) with its default gains."""
    return make_controller(ControllerConfig(controller=name))


def loop(path: ReferencePath, n_steps: int,
         dt_s: float = 0.02) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-call times [µs] of sample, project and the pair over ``n_steps`` control steps."""
    rng = np.random.default_rng(0)
    offsets = rng.normal(0.0, 0.1, (n_steps, 2)).tolist()
    t_sample = np.empty(n_steps)
    t_project = np.empty(n_steps)
    hint = None
    clock = time.perf_counter_ns
    for k in range(n_steps):
        t = (k * dt_s) % path.t_end_s
        dx, dy = offsets[k]
        t0 = clock()
        ref = path.sample(t)
        t1 = clock()
        proj = path.project(float(ref.q[0]) + dx, float(ref.q[1]) + dy, float(ref.q[2]), hint)
        t2 = clock()
        hint = proj.s_m if t + dt_s < path.t_end_s else None
        t_sample[k] = (t1 - t0) * 1e-3
        t_project[k] = (t2 - t1) * 1e-3
    return t_sample, t_project, t_sample + t_project


def _rhs(q: np.ndarray, v: float, rate: float, slip: float) -> np.ndarray:
    th, d = q[2], q[3]
    return np.array([v * math.cos(th) + slip * math.sin(th),
                     v * math.sin(th) - slip * math.cos(th), v * math.tan(d) / 0.8, rate])


def closed_loop(ctl, path: ReferencePath, q0, t_end_s, slip_m_s=0.0, slip_s=(20.0, 140.0),
                noise=False, dt_s=0.02, substeps=4, seed=0) -> dict[str, np.ndarray]:
    """Ground-truth time, cross-track and along-track errors and s of a closed-loop run."""
    rng = np.random.default_rng(seed)
    ctl.set_path(path)
    q = np.array(q0, dtype=float)
    h = dt_s / substeps
    out_t, out_ct, out_at, out_s = [], [], [], []
    hint = None
    for k in range(int(round(t_end_s / dt_s))):
        t = k * dt_s
        meas = q.copy()
        if noise:
            meas[:3] += rng.normal(0.0, 1.0, 3) * (0.01, 0.01, math.radians(0.2))
        out = ctl.step(t, meas, dt_s)
        proj = path.project(q[0], q[1], q[2], hint)  # ground truth errors
        hint = proj.s_m
        out_t.append(t)
        out_ct.append(proj.cross_track_m)
        out_at.append(proj.s_m - path.sample(t).s_m)
        out_s.append(proj.s_m)
        slip = slip_m_s if slip_s[0] <= t < slip_s[1] else 0.0
        u = (out.speed_m_s, out.steer_rate_rad_s)
        for _ in range(substeps):
            k1 = _rhs(q, *u, slip)
            k2 = _rhs(q + 0.5 * h * k1, *u, slip)
            k3 = _rhs(q + 0.5 * h * k2, *u, slip)
            k4 = _rhs(q + h * k3, *u, slip)
            q = q + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            q[3] = min(max(q[3], -0.6), 0.6)
        if out.status == 'finished':
            break
    return {'t': np.array(out_t), 'ct': np.array(out_ct), 'at': np.array(out_at),
            's': np.array(out_s)}


def _rms(a: np.ndarray) -> float:
    return math.sqrt(float(np.mean(a * a))) if a.size else math.nan


def baselines() -> None:
    """Print the closed-loop numbers of the two baselines with their default gains."""
    field = vineyard_path(VineyardConfig())
    turns = [(a, b) for a, b, k in field.curvature_pieces() if k != 0.0]
    row3 = [(a, b) for a, b, k in field.curvature_pieces() if k == 0.0][2]
    line = vineyard_path(VineyardConfig(n_rows=1, row_length_m=40.0))
    q0 = (-0.8, -1.2, 4.0 * math.pi / 9.0, 0.0)
    for name in ('pure_pursuit', 'stanley'):
        r = closed_loop(make_baseline(name), line, (-0.5, 0.0, math.pi / 2, 0.0), 40.0)
        settle = r['t'][np.flatnonzero(np.abs(r['ct']) > 0.01)[-1] + 1]
        print(f'{name}: straight row, 0.5 m offset: |e| < 1 cm after {settle:.2f} s, '
              f'overshoot {max(0.0, -r["ct"].min()) * 100:.1f} cm')
        r = closed_loop(make_baseline(name), field, q0, 175.0)
        late = r['t'] > 15.0
        in_turn = np.zeros_like(late)
        for a, b in turns:
            in_turn |= (r['s'] > a) & (r['s'] < b)
        print(f'{name}: field, no slip, no noise (t > 15 s): cross-track RMSE '
              f'{100 * _rms(r["ct"][late]):.2f} cm, max in U-turns '
              f'{100 * np.abs(r["ct"][late & in_turn]).max():.2f} cm, along-track RMSE '
              f'{100 * _rms(r["at"][late]):.2f} cm')
        r = closed_loop(make_baseline(name), field, q0, 140.0, slip_m_s=0.2, noise=True)
        w = (r['t'] >= 20.0) & (r['t'] < 140.0)
        steady = w & (r['s'] > row3[0] + 5.0) & (r['s'] < row3[1] - 0.5)
        print(f'{name}: default scenario (slip 0.2 m/s 20-140 s, noise): cross-track RMSE '
              f'{100 * _rms(r["ct"][w]):.1f} cm, max {100 * np.abs(r["ct"][w]).max():.1f} cm, '
              f'steady offset on row 3 {100 * r["ct"][steady].mean():.1f} cm, along-track '
              f'RMSE {100 * _rms(r["at"][w]):.1f} cm')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--baselines', action='store_true', help='also the closed-loop numbers')
    args = parser.parse_args()
    analytic = vineyard_path(VineyardConfig())
    arrays = analytic.to_arrays(0.05)
    builds = []
    for _ in range(20):
        t0 = time.perf_counter()
        rebuilt = path_from_arrays(arrays)
        builds.append(time.perf_counter() - t0)
    print(f'rebuild from {len(arrays["t_s"])} stamped poses: median '
          f'{1e3 * np.median(builds):.2f} ms, max {1e3 * max(builds):.2f} ms')
    for label, path in (('analytic', analytic), ('rebuilt (from the Path message)', rebuilt)):
        loop(path, 2000)  # warm up
        ts, tp, both = loop(path, 20000)
        print(f'{label}: sample p50 {np.percentile(ts, 50):.2f} µs, project p50 '
              f'{np.percentile(tp, 50):.2f} µs; sample+project p50 '
              f'{np.percentile(both, 50):.2f} µs, p99 {np.percentile(both, 99):.2f} µs')
    ts = np.linspace(0.0, analytic.t_end_s, 20001)
    err_p = max(math.hypot(*(analytic.sample(t).q[:2] - rebuilt.sample(t).q[:2])) for t in ts)
    err_h = max(abs(analytic.sample(t).q[2] - rebuilt.sample(t).q[2]) for t in ts)
    print(f'rebuild vs analytic over 20001 times: position {err_p:.2e} m, heading '
          f'{err_h:.2e} rad')
    if args.baselines:
        baselines()


if __name__ == '__main__':
    main()
