"""Tests of adp_tracker.path.reference: projection vs brute force, tracking errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from adp_tracker.core.angles import wrap_angle
from adp_tracker.path import path_from_arrays, tracking_errors

# fixtures `vineyard` (the analytic path) and `rebuilt` (from its poses): conftest.py


# ----------------------------------------------------------------------------- projection


def brute_force(path, x, y, s_lo, s_hi):
    """Closest point by dense sampling: every 2 mm, then every 10 µm around the best."""
    def best(ss):
        pts = np.array([path.sample_s(s).q[:2] for s in ss])
        d = np.hypot(pts[:, 0] - x, pts[:, 1] - y)
        i = int(np.argmin(d))
        return ss[i], d[i]

    s0, _ = best(np.append(np.arange(s_lo, s_hi, 2e-3), s_hi))
    return best(np.clip(np.arange(s0 - 3e-3, s0 + 3e-3, 1e-5), s_lo, s_hi))


@pytest.mark.parametrize('which', ['analytic', 'rebuilt'])
def test_projection_agrees_with_brute_force(vineyard, rebuilt, which):
    path = vineyard if which == 'analytic' else rebuilt
    rng = np.random.default_rng(3)
    # points around the path, many near the row ends (s = 10, 17.85, ...)
    ends = [a for a, _, _ in vineyard.curvature_pieces()[1:]]
    s_true = np.concatenate((rng.uniform(0, path.length_m, 25),
                             np.array(ends)[rng.integers(0, len(ends), 25)]
                             + rng.uniform(-0.5, 0.5, 25)))
    for s in np.clip(s_true, 0.0, path.length_m):
        ref = path.sample_s(s)
        off = rng.uniform(-0.8, 0.8)
        x = ref.q[0] - off * math.sin(ref.q[2]) + rng.uniform(-0.2, 0.2)
        y = ref.q[1] + off * math.cos(ref.q[2]) + rng.uniform(-0.2, 0.2)
        hint = s + rng.uniform(-0.5, 0.5)
        proj = path.project(x, y, 0.0, hint)
        lo = max(0.0, min(hint, path.length_m) - path.window_back_m)
        hi = min(path.length_m, max(hint, 0.0) + path.window_ahead_m)
        s_bf, d_bf = brute_force(path, x, y, lo, hi)
        dist = math.hypot(x - proj.x_m, y - proj.y_m)
        assert dist <= d_bf + 1e-6
        assert dist == pytest.approx(abs(proj.cross_track_m), abs=1e-6)
        if d_bf < 2.0:  # well inside the turn radius: unique closest point
            assert proj.s_m == pytest.approx(s_bf, abs=2e-3)


def test_projection_on_a_curved_spline_path_agrees_with_brute_force():
    u = np.arange(0.0, 12.0, 0.05)
    arrays = {'x_m': u, 'y_m': 1.5 * np.sin(u / 1.5)}
    path = path_from_arrays(arrays)
    assert path.geometry.line_arc_runs is None  # varying curvature: the node search is used
    rng = np.random.default_rng(5)
    for s in rng.uniform(0.0, path.length_m, 30):
        ref = path.sample_s(s)
        off = rng.uniform(-0.6, 0.6)
        x = ref.q[0] - off * math.sin(ref.q[2])
        y = ref.q[1] + off * math.cos(ref.q[2])
        hint = s + rng.uniform(-0.5, 0.5)
        proj = path.project(x, y, None, hint)
        lo = max(0.0, min(hint, path.length_m) - path.window_back_m)
        hi = min(path.length_m, max(hint, 0.0) + path.window_ahead_m)
        s_bf, d_bf = brute_force(path, x, y, lo, hi)
        assert math.hypot(x - proj.x_m, y - proj.y_m) <= d_bf + 1e-6
        assert proj.s_m == pytest.approx(s_bf, abs=2e-3)


def test_rebuilt_line_arc_path_projects_on_exact_pieces(rebuilt):
    assert rebuilt.geometry.line_arc_runs is not None
    assert len(rebuilt.geometry.line_arc_runs.segs) == 9


def test_projection_stays_on_the_hinted_row(vineyard):
    # (3.5, 5): 3.5 m right of row 1, 1.5 m left of row 2
    on_row1 = vineyard.project(3.5, 5.0, math.pi / 2, s_hint_m=5.0)
    assert on_row1.s_m == pytest.approx(5.0)
    assert on_row1.cross_track_m == pytest.approx(-3.5)
    global_ = vineyard.project(3.5, 5.0, math.pi / 2)
    assert global_.x_m == pytest.approx(5.0)
    assert global_.cross_track_m == pytest.approx(-1.5)  # row 2 runs along -y: right of it
    assert global_.heading_error_rad == pytest.approx(math.pi)


def test_cross_track_sign_and_heading_error(vineyard):
    proj = vineyard.project(-0.3, 4.0, math.pi / 2 + 0.1, s_hint_m=4.0)
    assert proj.cross_track_m == pytest.approx(0.3)  # left of a +y row = -x side
    assert proj.heading_error_rad == pytest.approx(0.1)
    assert math.isnan(vineyard.project(-0.3, 4.0).heading_error_rad)


def test_tracking_errors_components(vineyard):
    ref = vineyard.sample(8.0)  # s = 4 on row 1
    q = np.array([0.2, 3.9, math.pi / 2 - 0.05 + 2 * math.pi, 0.1])
    proj = vineyard.project(q[0], q[1], q[2], s_hint_m=4.0)
    e = tracking_errors(q, ref, proj)
    np.testing.assert_allclose(e, [0.2, -0.1, -0.05, 0.1, -0.2, -0.1, -0.05], atol=1e-9)


def test_wrap_angle():
    a = np.array([-math.pi, math.pi, 3 * math.pi, 0.5, -7.0])
    w = wrap_angle(a)
    assert np.all(w > -math.pi) and np.all(w <= math.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(0.25) == pytest.approx(0.25)


def test_point_s_is_the_geometry_of_sample_s(vineyard, rebuilt):
    for path in (vineyard, rebuilt):
        for s in np.linspace(-1.0, path.length_m + 1.0, 97):
            ref = path.sample_s(s)
            x, y, th, k = path.point_s(s)
            np.testing.assert_allclose([x, y, th], ref.q[:3], atol=1e-12)
            assert k == ref.curvature_1_m


def test_schedule_s_is_the_samples_arc_length(vineyard, rebuilt):
    """schedule_s(t) (metrics' cheap s_ref) = sample(t).s_m exactly, outside the schedule too."""
    for path in (vineyard, rebuilt):
        times = np.concatenate(([path.t_start_s - 5.0, path.t_start_s, path.t_end_s,
                                 path.t_end_s + 3.0], np.linspace(path.t_start_s, path.t_end_s,
                                                                  997)))
        assert [path.schedule_s(t) for t in times.tolist()] == \
            [path.sample(t).s_m for t in times.tolist()]
    with pytest.raises(ValueError, match='finite'):
        vineyard.schedule_s(math.nan)


# ----------------------------------------------------------------------------- schedule


@pytest.mark.parametrize('which', ['vineyard', 'rebuilt'])
def test_schedule_many_is_the_scalar_schedule_bit_for_bit(which, request):
    # speed knots (analytic) and pose stamps (rebuilt): before, inside, at the knots, after
    path = request.getfixturevalue(which)
    knots = np.asarray(getattr(path.profile, 't', []), dtype=float)
    t = np.concatenate([np.linspace(path.t_start_s - 3.0, path.t_end_s + 3.0, 4001), knots,
                        [path.t_start_s, path.t_end_s, np.nextafter(path.t_end_s, 0.0)]])
    many = path.schedule_many(t)
    one_by_one = np.array([path.schedule_s(tk) for tk in t.tolist()])
    assert many.shape == t.shape
    assert np.array_equal(many, one_by_one)
    assert np.array_equal(np.signbit(many), np.signbit(one_by_one))
    assert many[0] == 0.0 and many[-2] == path.length_m


def test_schedule_many_refuses_a_non_finite_time_as_the_scalar_does(vineyard):
    with pytest.raises(ValueError, match='finite'):
        vineyard.schedule_many(np.array([1.0, math.nan]))
