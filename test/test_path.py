"""Tests of adp_tracker.path: the vineyard generator, q_d(t), rebuilds, projection, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from adp_tracker.path import (
    PathError,
    VineyardConfig,
    check_feasible,
    load_waypoints,
    path_from_arrays,
    tracking_errors,
    vineyard_path,
    wrap_angle,
)

R_TURN = 2.5


@pytest.fixture(scope='module')
def vineyard():
    return vineyard_path(VineyardConfig())


@pytest.fixture(scope='module')
def rebuilt(vineyard):
    return path_from_arrays(vineyard.to_arrays(0.05))


def joins(path):
    return [a for a, _, _ in path.curvature_pieces()[1:]]


# ----------------------------------------------------------------------------- geometry


def test_rows_and_turns_have_the_paper_dimensions(vineyard):
    pieces = vineyard.curvature_pieces()
    assert len(pieces) == 9
    rows = pieces[0::2]
    turns = pieces[1::2]
    for a, b, k in rows:
        assert k == 0.0
        assert b - a == pytest.approx(10.0)
    for i, (a, b, k) in enumerate(turns):
        assert abs(k) == pytest.approx(1.0 / R_TURN)
        assert b - a == pytest.approx(math.pi * R_TURN)
        # first turn right (clockwise), then alternating
        assert math.copysign(1.0, k) == (-1.0 if i % 2 == 0 else 1.0)
        # every point of the turn is R from its centre
        start = vineyard.sample_s(a)
        th0 = start.q[2]
        cx = start.q[0] - math.sin(th0) / k
        cy = start.q[1] + math.cos(th0) / k
        for s in np.linspace(a, b - 1e-9, 17):
            q = vineyard.sample_s(s).q
            assert math.hypot(q[0] - cx, q[1] - cy) == pytest.approx(R_TURN, abs=1e-12)
            assert vineyard.sample_s(s).curvature_1_m == pytest.approx(k)


def test_rows_run_along_y_and_are_spaced_5_m(vineyard):
    for row, (a, b, _) in enumerate(vineyard.curvature_pieces()[0::2]):
        qa, qb = vineyard.sample_s(a).q, vineyard.sample_s(b - 1e-9).q
        assert qa[0] == pytest.approx(5.0 * row, abs=1e-9)
        assert qb[0] == pytest.approx(5.0 * row, abs=1e-9)
        assert {round(qa[1], 6), round(qb[1], 6)} == {0.0, 10.0}


def test_first_turn_left_mirrors_the_field():
    path = vineyard_path(VineyardConfig(first_turn='left', n_rows=2))
    end = path.sample_s(path.length_m).q
    np.testing.assert_allclose(end[:2], [-5.0, 0.0], atol=1e-9)
    assert end[2] == pytest.approx(math.pi / 2 + math.pi)


@pytest.mark.parametrize('n_rows', [1, 2, 3, 5, 8])
def test_total_length(n_rows):
    path = vineyard_path(VineyardConfig(n_rows=n_rows))
    assert path.length_m == pytest.approx(n_rows * 10.0 + (n_rows - 1) * math.pi * R_TURN)


def test_position_and_heading_continuous_at_every_join(vineyard):
    for s in joins(vineyard):
        before, after = vineyard.sample_s(s - 1e-9), vineyard.sample_s(s + 1e-9)
        np.testing.assert_allclose(before.q[:3], after.q[:3], atol=1e-8)
    # heading is unwrapped: it alternates pi/2, -pi/2 (right turns -pi, left turns +pi)
    ends = [vineyard.sample_s(b - 1e-9).q[2] for _, b, k in vineyard.curvature_pieces()
            if k == 0.0]
    np.testing.assert_allclose(ends, [math.pi / 2, -math.pi / 2] * 2 + [math.pi / 2])


def test_steering_reference_jumps_only_at_joins(vineyard):
    delta_turn = math.atan(0.8 / R_TURN)
    first_join = joins(vineyard)[0]
    assert vineyard.sample_s(first_join - 1e-6).q[3] == 0.0
    # right-continuous: at the join the arc's value
    assert vineyard.sample_s(first_join).q[3] == pytest.approx(-delta_turn)


def test_smaller_turn_diameter_uses_straight_connectors():
    cfg = VineyardConfig(n_rows=3, turn_diameter_m=3.0)
    path = vineyard_path(cfg)
    assert path.length_m == pytest.approx(30.0 + 2 * (math.pi * 1.5 + 2.0))
    for s in joins(path):
        np.testing.assert_allclose(path.sample_s(s - 1e-9).q[:3], path.sample_s(s + 1e-9).q[:3],
                                   atol=1e-8)
    end = path.sample_s(path.length_m).q
    np.testing.assert_allclose(end[:2], [10.0, 10.0], atol=1e-9)


def test_turn_wider_than_the_rows_is_refused():
    with pytest.raises(ValueError, match='turn_diameter_m.*omega'):
        VineyardConfig(turn_diameter_m=6.0)


@pytest.mark.parametrize('field,value,match', [
    ('n_rows', 0, 'n_rows'), ('row_length_m', -1.0, 'row_length_m'),
    ('speed_m_s', math.nan, 'speed_m_s'), ('first_turn', 'up', 'first_turn'),
    ('accel_m_s2', 0.001, 'accel_m_s2'),
])
def test_config_rejects_bad_fields(field, value, match):
    kwargs = {field: value}
    if field == 'accel_m_s2':
        kwargs['turn_speed_m_s'] = 0.2
    with pytest.raises(ValueError, match=match):
        VineyardConfig(**kwargs)


# ----------------------------------------------------------------------------- time


def test_reference_reaches_the_end_of_row_1_at_20_s(vineyard):
    ref = vineyard.sample(20.0)
    np.testing.assert_allclose(ref.q[:2], [0.0, 10.0], atol=1e-9)
    assert ref.s_m == pytest.approx(10.0)
    assert ref.speed_m_s == pytest.approx(0.5)
    assert vineyard.t_end_s == pytest.approx(vineyard.length_m / 0.5)


def test_clamps_at_rest_before_start_and_after_end(vineyard):
    before = vineyard.sample(-3.0)
    assert before.speed_m_s == 0.0 and before.s_m == 0.0
    np.testing.assert_array_equal(before.q_dot, 0.0)
    after = vineyard.sample(vineyard.t_end_s + 5.0)
    assert after.s_m == pytest.approx(vineyard.length_m) and after.speed_m_s == 0.0
    np.testing.assert_array_equal(after.q_dot, 0.0)


def test_q_dot_matches_finite_difference(vineyard):
    h = 1e-5
    js = joins(vineyard)
    for t in np.linspace(0.3, vineyard.t_end_s - 0.3, 401):
        s = vineyard.sample(t).s_m
        if min(abs(s - j) for j in js) < 1e-3:
            continue
        fd = (vineyard.sample(t + h).q - vineyard.sample(t - h).q) / (2 * h)
        np.testing.assert_allclose(vineyard.sample(t).q_dot, fd, atol=1e-6)


def test_slow_down_in_turns_is_continuous_in_speed():
    cfg = VineyardConfig(n_rows=3, turn_speed_m_s=0.3, accel_m_s2=0.2)
    path = vineyard_path(cfg)
    ts = np.arange(0.0, path.t_end_s, 0.01)
    v = np.array([path.sample(t).speed_m_s for t in ts])
    assert np.max(np.abs(np.diff(v))) <= 0.2 * 0.01 + 1e-9
    a, b, _ = path.curvature_pieces()[1]
    assert path.sample_s(0.5 * (a + b)).speed_m_s == pytest.approx(0.3)
    assert path.sample_s(2.0).speed_m_s == pytest.approx(0.5)
    # q_dot still the derivative of q_d inside the ramp
    t_ramp = path.sample_s(a - 0.1).t_s
    h = 1e-5
    fd = (path.sample(t_ramp + h).q - path.sample(t_ramp - h).q) / (2 * h)
    np.testing.assert_allclose(path.sample(t_ramp).q_dot, fd, atol=1e-6)


def test_sample_s_is_the_inverse_of_sample(vineyard):
    for s in np.linspace(0.0, vineyard.length_m - 0.01, 50):
        t = vineyard.sample_s(s).t_s
        assert vineyard.sample(t).s_m == pytest.approx(s, abs=1e-9)


# ----------------------------------------------------------------------------- rebuild


def test_rebuild_from_published_poses_matches_the_analytic_path(vineyard, rebuilt):
    assert rebuilt.stamped
    assert rebuilt.length_m == pytest.approx(vineyard.length_m, abs=1e-6)
    assert rebuilt.t_end_s == pytest.approx(vineyard.t_end_s, abs=1e-9)
    js = joins(vineyard)
    for t in np.linspace(-1.0, vineyard.t_end_s + 1.0, 3001):
        a, b = vineyard.sample(t), rebuilt.sample(t)
        assert math.hypot(a.q[0] - b.q[0], a.q[1] - b.q[1]) < 1e-3
        assert abs(a.q[2] - b.q[2]) < 1e-3
        if min(abs(a.s_m - j) for j in js) > 0.06:
            assert b.q[3] == pytest.approx(a.q[3], abs=1e-6)
            np.testing.assert_allclose(b.q_dot, a.q_dot, atol=1e-6)


def test_rebuild_with_slow_down_follows_the_stamps():
    path = vineyard_path(VineyardConfig(n_rows=2, turn_speed_m_s=0.25))
    rebuilt = path_from_arrays(path.to_arrays(0.05))
    for t in np.linspace(0.0, path.t_end_s, 500):
        a, b = path.sample(t), rebuilt.sample(t)
        assert math.hypot(a.q[0] - b.q[0], a.q[1] - b.q[1]) < 1e-3
        assert b.speed_m_s == pytest.approx(a.speed_m_s, abs=0.02)


def test_unstamped_poses_use_the_speed_profile(vineyard):
    arrays = vineyard.to_arrays(0.05)
    arrays['t_s'] = np.zeros_like(arrays['t_s'])
    path = path_from_arrays(arrays, speed_m_s=0.25)
    assert not path.stamped
    assert path.t_end_s == pytest.approx(vineyard.length_m / 0.25)
    np.testing.assert_allclose(path.sample(40.0).q[:2], [0.0, 10.0], atol=1e-6)


def test_stamped_path_is_parameterized_by_its_stamps():
    arrays = {'t_s': np.array([100.0, 101.0, 105.0]), 'x_m': np.array([0.0, 0.1, 0.3]),
              'y_m': np.zeros(3), 'yaw_rad': np.zeros(3)}
    path = path_from_arrays(arrays)
    assert path.stamped and path.t_start_s == 100.0 and path.t_end_s == 105.0
    # at every stamp the reference is at its pose
    for t, x in zip(arrays['t_s'][:-1], arrays['x_m'][:-1], strict=True):
        assert path.sample(t).q[0] == pytest.approx(x, abs=1e-12)
    assert path.sample(105.0 - 1e-9).q[0] == pytest.approx(0.3, abs=1e-9)
    # monotone in between, speed continuous at the middle stamp and between the secants
    ts = np.linspace(100.0, 105.0 - 1e-6, 2001)
    xs = np.array([path.sample(t).q[0] for t in ts])
    assert np.all(np.diff(xs) >= -1e-15)
    assert path.sample(101.0 - 1e-9).speed_m_s == pytest.approx(path.sample(101.0).speed_m_s)
    assert 0.05 <= path.sample(101.0).speed_m_s <= 0.1


def test_constant_speed_stamps_are_interpolated_exactly():
    t = np.arange(0.0, 2.01, 0.1)
    arrays = {'t_s': t + 3.0, 'x_m': 0.5 * t, 'y_m': np.zeros_like(t), 'yaw_rad': np.zeros_like(t)}
    path = path_from_arrays(arrays)
    for tq in np.linspace(3.0, 4.99, 77):
        assert path.sample(tq).q[0] == pytest.approx(0.5 * (tq - 3.0), abs=1e-12)
        assert path.sample(tq).speed_m_s == pytest.approx(0.5, abs=1e-12)


def test_stamped_repeat_is_a_wait():
    arrays = {'t_s': np.array([1.0, 2.0, 4.0, 5.0]), 'x_m': np.array([0.0, 0.1, 0.1, 0.2]),
              'y_m': np.zeros(4), 'yaw_rad': np.zeros(4)}
    path = path_from_arrays(arrays)
    assert any('repeated' in w for w in path.warnings)
    assert path.sample(3.0).q[0] == pytest.approx(0.1)
    assert path.sample(3.0).speed_m_s == 0.0
    assert 0.1 < path.sample(4.5).q[0] < 0.2


def test_sparse_waypoints_are_splined_with_smooth_curvature():
    radius = 4.0
    ang = np.linspace(0.0, math.pi, 13)  # ~1 m apart, no headings
    arrays = {'x_m': radius * np.cos(ang), 'y_m': radius * np.sin(ang)}
    path = path_from_arrays(arrays)
    assert path.length_m == pytest.approx(math.pi * radius, rel=2e-3)
    mid = [path.sample_s(s) for s in np.linspace(1.0, path.length_m - 1.0, 40)]
    for ref in mid:
        assert ref.curvature_1_m == pytest.approx(1.0 / radius, rel=0.02)
        assert math.hypot(ref.q[0], ref.q[1]) == pytest.approx(radius, abs=2e-3)
        # heading from the tangent: perpendicular to the radius, counter-clockwise
        assert wrap_angle(ref.q[2] - math.atan2(ref.q[1], ref.q[0]) - math.pi / 2) == \
            pytest.approx(0.0, abs=5e-3)


def test_zero_orientations_fall_back_to_tangents():
    y = np.arange(0.0, 3.0, 0.05)
    arrays = {'t_s': np.zeros_like(y), 'x_m': np.zeros_like(y), 'y_m': y,
              'yaw_rad': np.zeros_like(y)}
    path = path_from_arrays(arrays)
    assert any('tangent' in w for w in path.warnings)
    assert path.sample_s(1.0).q[2] == pytest.approx(math.pi / 2, abs=1e-9)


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
    assert path._geo._runs is None  # varying curvature: the node search is used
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
    assert rebuilt._geo._runs is not None
    assert len(rebuilt._geo._runs.segs) == 9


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


# ----------------------------------------------------------------------------- bad input


def line(n=5):
    return {'t_s': np.zeros(n), 'x_m': np.linspace(0, 1, n), 'y_m': np.zeros(n),
            'yaw_rad': np.zeros(n)}


def test_empty_path():
    with pytest.raises(PathError, match='empty'):
        path_from_arrays({'x_m': [], 'y_m': []})


def test_one_pose():
    with pytest.raises(PathError, match='two poses'):
        path_from_arrays({'x_m': [1.0], 'y_m': [2.0]})


def test_nan_pose():
    arrays = line()
    arrays['y_m'][2] = math.nan
    with pytest.raises(PathError, match=r'y_m\[2\] is not finite'):
        path_from_arrays(arrays)


def test_all_poses_coincide():
    with pytest.raises(PathError, match='distinct'):
        path_from_arrays({'x_m': [1.0, 1.0, 1.0], 'y_m': [2.0, 2.0, 2.0]})


def test_repeated_points_are_dropped_with_a_warning():
    arrays = line()
    for key in ('x_m', 'y_m', 'yaw_rad'):
        arrays[key] = np.insert(arrays[key], 2, arrays[key][2])
    arrays['t_s'] = np.zeros(6)
    path = path_from_arrays(arrays)
    assert path.warnings and 'dropped 1 repeated' in path.warnings[0]
    assert path.length_m == pytest.approx(1.0)


def test_stamps_going_backwards():
    arrays = line()
    arrays['t_s'] = np.array([1.0, 2.0, 3.0, 2.5, 4.0])
    with pytest.raises(PathError, match='backwards at pose 3'):
        path_from_arrays(arrays)


def test_equal_stamps_on_different_positions():
    arrays = line()
    arrays['t_s'] = np.array([1.0, 2.0, 2.0, 3.0, 4.0])
    with pytest.raises(PathError, match='same stamp'):
        path_from_arrays(arrays)


def test_cusp_is_refused():
    arrays = {'x_m': np.array([0.0, 0.05, 0.1]), 'y_m': np.zeros(3),
              'yaw_rad': np.array([0.0, 0.0, math.pi])}
    with pytest.raises(PathError):
        path_from_arrays(arrays, headings='poses')


def test_mismatched_lengths_and_bad_speed():
    with pytest.raises(PathError, match='entries'):
        path_from_arrays({'x_m': [0.0, 1.0], 'y_m': [0.0]})
    with pytest.raises(PathError, match='speed_m_s'):
        path_from_arrays(line(), speed_m_s=0.0)


def test_check_feasible(vineyard, rebuilt):
    assert check_feasible(vineyard, 0.6) == []
    warns = check_feasible(vineyard, 0.2)
    assert len(warns) == 4 and 'radius 2.500' in warns[0] and 'delta' in warns[0]
    assert len(check_feasible(rebuilt, 0.2)) == 4
    with pytest.raises(ValueError, match='steer_max_rad'):
        check_feasible(vineyard, 0.0)


# ----------------------------------------------------------------------------- waypoint files


def test_load_waypoints_csv_and_yaml(tmp_path):
    csv = tmp_path / 'w.csv'
    csv.write_text('x_m,y_m,yaw_rad,t_s\n0.0,0.0,0.0,0.0\n1.0,0.0,0.0,2.0\n2.0,0.0,0.0,4.0\n')
    arrays = load_waypoints(str(csv))
    np.testing.assert_allclose(arrays['t_s'], [0.0, 2.0, 4.0])
    path = path_from_arrays(arrays)
    assert path.sample(1.0).q[0] == pytest.approx(0.5)
    yml = tmp_path / 'w.yaml'
    yml.write_text('waypoints:\n  - {x_m: 0.0, y_m: 0.0}\n  - {x_m: 0.0, y_m: 2.0}\n')
    arrays = load_waypoints(str(yml))
    assert set(arrays) == {'x_m', 'y_m'}
    assert path_from_arrays(arrays).sample_s(1.0).q[2] == pytest.approx(math.pi / 2)


def test_load_waypoints_bad_files(tmp_path):
    with pytest.raises(PathError, match='not found'):
        load_waypoints(str(tmp_path / 'missing.csv'))
    bad = tmp_path / 'bad.csv'
    bad.write_text('x,y\n0,0\n')
    with pytest.raises(PathError, match='unknown column'):
        load_waypoints(str(bad))
    bad.write_text('x_m,y_m\n0,0\n1,abc\n')
    with pytest.raises(PathError, match='bad y_m'):
        load_waypoints(str(bad))


def test_example_waypoints_file_builds():
    from pathlib import Path

    file = Path(__file__).resolve().parents[1] / 'config' / 'waypoints_example.csv'
    path = path_from_arrays(load_waypoints(str(file)))
    assert path.length_m > 5.0
    assert check_feasible(path, 0.6) == []


def test_point_s_is_the_geometry_of_sample_s(vineyard, rebuilt):
    for path in (vineyard, rebuilt):
        for s in np.linspace(-1.0, path.length_m + 1.0, 97):
            ref = path.sample_s(s)
            x, y, th, k = path.point_s(s)
            np.testing.assert_allclose([x, y, th], ref.q[:3], atol=1e-12)
            assert k == ref.curvature_1_m
