"""Tests of adp_tracker.path.vineyard: the serpentine's geometry and its time profile."""

from __future__ import annotations

import math

import numpy as np
import pytest

from adp_tracker.path import VineyardConfig, vineyard_path

R_TURN = 2.5


@pytest.fixture(scope='module')
def vineyard():
    return vineyard_path(VineyardConfig())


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

