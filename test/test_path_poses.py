"""Tests of adp_tracker.path.poses / waypoints / feasibility: rebuilds, bad input, files."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from recorded_paths import recorded_sine

from adp_tracker.core.angles import wrap_angle
from adp_tracker.path import (
    PathError,
    VineyardConfig,
    check_feasible,
    load_waypoints,
    path_from_arrays,
    path_is_stamped,
    vineyard_path,
)

# fixtures `vineyard` (the analytic path) and `rebuilt` (from its poses): conftest.py


def joins(path):
    return [a for a, _, _ in path.curvature_pieces()[1:]]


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


@pytest.mark.parametrize('t_s,stamped', [
    (np.zeros(5), False), (np.arange(5.0), True), (np.arange(5.0) + 100.0, True)])
def test_stamped_by_default_exactly_when_path_is_stamped(t_s, stamped):
    # one rule for the Path message and the builder: any non-zero stamp
    assert path_is_stamped(t_s) is stamped
    assert path_is_stamped(list(t_s)) is stamped
    arrays = {'t_s': t_s, 'x_m': np.linspace(0.0, 1.0, 5), 'y_m': np.zeros(5)}
    assert path_from_arrays(arrays).stamped is stamped


def test_zero_orientations_fall_back_to_tangents():
    y = np.arange(0.0, 3.0, 0.05)
    arrays = {'t_s': np.zeros_like(y), 'x_m': np.zeros_like(y), 'y_m': y,
              'yaw_rad': np.zeros_like(y)}
    path = path_from_arrays(arrays)
    assert any('tangent' in w for w in path.warnings)
    assert path.sample_s(1.0).q[2] == pytest.approx(math.pi / 2, abs=1e-9)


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
    file = Path(__file__).resolve().parents[1] / 'config' / 'waypoints_example.csv'
    path = path_from_arrays(load_waypoints(str(file)))
    assert path.length_m > 5.0
    assert check_feasible(path, 0.6) == []




def _surveyed_sine(seed: int) -> dict[str, np.ndarray]:
    """200 points of y = 0.5·sin x at random x in [0, 8] m, rounded to 0.1 mm (a survey)."""
    x = np.sort(np.random.default_rng(seed).uniform(0.0, 8.0, 200))
    return {'x_m': np.round(x, 4), 'y_m': np.round(0.5 * np.sin(x), 4)}


@pytest.mark.parametrize('seed', [3, 8, 13])
def test_near_repeated_points_are_merged_before_the_spline(seed):
    # points down to 0.08 mm apart, rounded to 0.1 mm: the spline through them had curvature
    # spikes of 53-225 1/m on a path whose true curvature is at most 0.5 1/m
    arrays = _surveyed_sine(seed)
    path = path_from_arrays(arrays)
    s = np.linspace(0.0, path.length_m, 4000)
    kappa = np.array([path.point_s(float(v))[3] for v in s])
    assert np.abs(kappa).max() < 1.0
    assert any('merged' in w and 'closer than 0.01 m' in w for w in path.warnings)
    # the ends stay where the survey put them
    assert path.point_s(0.0)[0] == pytest.approx(arrays['x_m'][0])
    assert path.point_s(path.length_m)[0] == pytest.approx(arrays['x_m'][-1])
    assert path_from_arrays(arrays, min_spacing_m=0.0).warnings == ()


def test_evenly_spaced_points_are_kept_as_they_are():
    arrays = {'x_m': np.linspace(0.0, 2.0, 201), 'y_m': np.zeros(201)}   # 1 cm apart
    assert path_from_arrays(arrays).warnings == ()


@pytest.mark.parametrize('length_m', [0.1207, 0.346, 0.4796, 1.0, 2.5])
@pytest.mark.parametrize('direction_rad', [0.0, 0.7, math.pi, -2.0])
def test_two_points_are_the_straight_line_between_them(length_m, direction_rad):
    # the two-point spline was clamped (zero slope at both ends): its end tangents were a
    # round-off's sign, heading ±π, and e.g. 0 → 0.346 m along x was refused as a cusp
    end = (round(length_m * math.cos(direction_rad), 4),
           round(length_m * math.sin(direction_rad), 4))
    path = path_from_arrays({'x_m': [0.0, end[0]], 'y_m': [0.0, end[1]]})
    assert path.length_m == pytest.approx(math.hypot(*end), abs=1e-9)
    for s in np.linspace(0.0, path.length_m, 7):
        x, y, theta, kappa = path.point_s(float(s))
        assert wrap_angle(theta - math.atan2(end[1], end[0])) == pytest.approx(0.0, abs=1e-9)
        assert kappa == pytest.approx(0.0, abs=1e-9)
        assert -math.sin(theta) * x + math.cos(theta) * y == pytest.approx(0.0, abs=1e-9)


def _curvature_and_error(path) -> tuple[float, float]:
    s = np.linspace(0.0, path.length_m, 3000)
    pts = np.array([path.point_s(float(v)) for v in s])
    return float(np.abs(pts[:, 3]).max()), float(np.abs(pts[:, 1] - 0.5 * np.sin(pts[:, 0])).max())


@pytest.mark.parametrize('noise_m', [0.001, 0.005, 0.02])
def test_a_recorded_drive_is_smoothed_within_its_noise(noise_m):
    # interpolated, 1 / 5 mm of noise at 5 cm spacing gave curvature of 4.4 / 10 1/m (the true
    # curve at most 0.5) and 2 cm was refused as a cusp
    arrays = recorded_sine(noise_m)
    path = path_from_arrays(arrays, noise_m=noise_m)
    kappa_max, error_max = _curvature_and_error(path)
    assert kappa_max < 1.2                       # seeds 0-7: 0.54 / 0.58 / 0.92 1/m
    assert error_max < 0.01 + 3.0 * noise_m      # seeds 0-7: 3.4 / 13 / 56 mm
    if noise_m < 0.02:
        assert _curvature_and_error(path_from_arrays(arrays))[0] > 3.0
    else:
        with pytest.raises(PathError, match='cusps'):
            path_from_arrays(arrays)


def test_smoothing_leaves_exact_and_stamped_paths_alone():
    arrays = recorded_sine(0.0)
    assert _curvature_and_error(path_from_arrays(arrays, noise_m=0.001))[0] < 0.55
    stamped = dict(arrays, t_s=np.arange(arrays['x_m'].size) * 0.1)
    plain = path_from_arrays(stamped)
    smoothed = path_from_arrays(stamped, noise_m=0.01)   # stamps: every pose is kept
    assert smoothed.length_m == plain.length_m
    with pytest.raises(PathError, match='noise_m'):
        path_from_arrays(arrays, noise_m=-0.01)
