"""The vectorized projection chain of the analysis equals the one-by-one loop (issue 26).

``analysis.track_errors.path_errors`` solves the progress-hinted projections of a whole run
at once; its numbers must be those of ``path_errors_loop`` (the loop ``run_errors`` ran
before), so every metric stays identical.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from adp_tracker.analysis.metrics import NEAR_PATH_M, run_errors
from adp_tracker.analysis.track_errors import path_errors, path_errors_loop, reference_arrays
from adp_tracker.core.interfaces import TRACKING_ERROR_LABELS
from adp_tracker.core.rundata import RunData
from adp_tracker.path import ReferencePath, path_from_arrays
from adp_tracker.path.geometry import (
    Segment,
    SegmentGeometry,
    closest_many,
    segments_eval_many,
)
from adp_tracker.path.profiles import SpeedProfile


def random_segments(seed: int, n: int = 12) -> ReferencePath:
    """A random line/arc path: lengths 0.5-8 m, curvatures up to 1 /m (a third lines)."""
    rng = np.random.default_rng(seed)
    segs, s0, x, y, th = [], 0.0, 0.0, 0.0, float(rng.uniform(-math.pi, math.pi))
    for _ in range(n):
        ln = float(rng.uniform(0.5, 8.0))
        k = 0.0 if rng.random() < 0.33 else float(rng.uniform(-1.0, 1.0))
        segs.append(Segment(s0, ln, x, y, th, k))
        x, y, th, _, _ = SegmentGeometry([Segment(0.0, ln, x, y, th, k)]).eval(ln)
        s0 += ln
    geo = SegmentGeometry(segs)
    prof = SpeedProfile([0.0, geo.length / 0.5], [0.0, geo.length], [0.5, 0.5], [0.0, 0.0])
    return ReferencePath(geo, prof, 0.8, stamped=False)


def robot_states(path: ReferencePath, seed: int, noise_m: float, n: int = 1500) -> np.ndarray:
    """States along the path: the reference with a wandering lateral offset and yaw noise."""
    rng = np.random.default_rng(seed)
    t = np.linspace(path.t_start_s - 2.0, path.t_end_s + 2.0, n)
    q = np.array([path.sample(tk).q for tk in t])
    offset = noise_m * np.cumsum(rng.normal(0.0, 1.0, (n, 2)), axis=0) / math.sqrt(n)
    q[:, :2] += offset
    q[:, 2] += rng.normal(0.0, 0.05, n)
    return t, q


def compare(path: ReferencePath, t: np.ndarray, q: np.ndarray) -> None:
    refs = [path.sample(tk) if math.isfinite(q[i, 0]) else None for i, tk in enumerate(t)]
    loop = path_errors_loop(path, q, refs, NEAR_PATH_M)
    fast = path_errors(path, q, *reference_arrays(refs), NEAR_PATH_M)
    assert np.array_equal(np.isnan(loop), np.isnan(fast))
    assert np.nanmax(np.abs(loop - fast)) <= 1e-9
    assert np.isfinite(loop[:, 4]).sum() > 0.9 * len(t)


def test_vineyard_run_errors_equal_the_loop(vineyard, rebuilt):
    for path in (vineyard, rebuilt):   # exact pieces, and sampled poses of them
        for seed, noise in ((0, 0.3), (1, 2.0)):
            t, q = robot_states(path, seed, noise)
            compare(path, t, q)


@pytest.mark.parametrize('seed', [0, 1, 2, 3])
def test_random_line_arc_path_errors_equal_the_loop(seed):
    path = random_segments(seed)
    t, q = robot_states(path, seed + 10, 1.5)
    compare(path, t, q)


def test_nonfinite_states_keep_the_hint_as_the_loop_does(vineyard):
    t, q = robot_states(vineyard, 5, 0.5)
    q[100:140, :2] = np.nan
    q[300, 2] = np.nan                      # no heading: the heading error from the path
    q[0:20, 0] += 4.0                       # starts off the path: joins at its start
    compare(vineyard, t, q)


def test_a_curved_spline_path_falls_back_to_the_loop():
    s = np.linspace(0.0, 20.0, 400)
    path = path_from_arrays({'x_m': s, 'y_m': 2.0 * np.sin(0.3 * s)}, headings='tangents')
    assert path.geometry.line_arc_runs is None
    x = np.array([1.0]), np.array([0.5]), np.array([0.0]), np.array([20.0])
    assert closest_many(path.geometry, *x) is None
    t, q = robot_states(path, 7, 0.3, n=300)
    compare(path, t, q)


def test_vectorized_closest_and_eval_equal_the_scalar_ones():
    path = random_segments(9, n=20)
    geo = path.geometry
    rng = np.random.default_rng(4)
    s = rng.uniform(-1.0, geo.length + 1.0, 2000)
    x, y, th, k = segments_eval_many(geo, s)
    scalar = np.array([geo.eval(v)[:4] for v in s])
    assert np.max(np.abs(np.column_stack((x, y, th, k)) - scalar)) <= 1e-9
    px = x + rng.normal(0.0, 1.0, s.size)
    py = y + rng.normal(0.0, 1.0, s.size)
    lo = np.clip(s - 2.0, 0.0, geo.length)
    hi = np.clip(s + 3.0, 0.0, geo.length)
    s_fast, d2_fast = closest_many(geo, px, py, lo, hi)
    ref = np.array([geo.closest(a, b, c, d) for a, b, c, d in
                    zip(px, py, lo, hi, strict=True)])
    assert np.max(np.abs(s_fast - ref[:, 0])) <= 1e-9
    assert np.max(np.abs(d2_fast - ref[:, 1])) <= 1e-9


def test_run_errors_equal_the_loop_with_path_samples(vineyard):
    """run_errors (q_d from the vectorized geometry) = the old per-state loop, exactly."""
    t, q = robot_states(vineyard, 11, 0.8)
    q[50:60, :2] = np.nan
    run = RunData(t_s=t, q=q, path=vineyard)
    refs = [vineyard.sample(tk) if math.isfinite(q[i, 0]) else None for i, tk in enumerate(t)]
    loop = path_errors_loop(vineyard, q, refs, NEAR_PATH_M)
    fast = run_errors(run)
    assert list(fast) == list(TRACKING_ERROR_LABELS)
    got = np.column_stack([fast[name] for name in TRACKING_ERROR_LABELS])
    assert np.array_equal(np.isnan(loop), np.isnan(got))
    assert np.nanmax(np.abs(loop - got)) <= 1e-9


def test_q_at_many_is_sample_s(vineyard, rebuilt):
    for path in (vineyard, rebuilt):
        s = np.linspace(-1.0, path.length_m + 1.0, 777)
        many = path.q_at_many(s)
        one = np.array([path.sample_s(v).q for v in s])
        assert np.max(np.abs(many - one)) <= 1e-9
