"""The command governor, the odometry plausibility check and their parameters (no ROS)."""

from __future__ import annotations

import math
import random

import pytest

from adp_tracker.core.governor import (
    CLIP_NAMES,
    DEFAULT_COMMAND_LIMITS,
    LIMIT_PARAMETERS,
    ROBOT_PARAMETERS,
    SAFETY_PARAMETERS,
    CommandGovernor,
    FrameCheck,
    JumpCheck,
    OdometryGate,
    command_limits,
    limits_from_values,
    safety_settings,
)

LIMITS = command_limits(speed_min_m_s=-0.5, speed_max_m_s=1.0, steer_max_rad=0.6,
                       steer_rate_max_rad_s=1.0, accel_max_m_s2=2.0)


def parameter_values(**changes: object) -> dict[str, object]:
    """Every safety parameter at its default, plus the limits, with ``changes``."""
    values: dict[str, object] = {p.name: p.default for p in SAFETY_PARAMETERS}
    values.update({name: getattr(DEFAULT_COMMAND_LIMITS, key)
                   for key, name in LIMIT_PARAMETERS.items()})
    values.update(changes)
    return values


@pytest.mark.parametrize('changes, match', [
    ({'speed_max_m_s': math.inf}, 'speed_max_m_s: must be a finite number'),
    ({'speed_min_m_s': math.nan}, 'speed_min_m_s: must be a finite number'),
    ({'speed_min_m_s': 2.0, 'speed_max_m_s': 3.0}, r'speed_min_m_s: must be <= 0'),
    ({'speed_min_m_s': -1000.0, 'speed_max_m_s': -5.0}, r'speed_max_m_s: must be >= 0'),
    ({'speed_min_m_s': 0.0, 'speed_max_m_s': 0.0}, 'speed_min_m_s: must be below'),
    ({'steer_max_rad': math.pi / 2}, r'steer_max_rad: must be in \(0, pi/2\)'),
    ({'steer_rate_max_rad_s': 0.0}, 'steer_rate_max_rad_s: must be > 0'),
    ({'accel_max_m_s2': -1.0}, 'accel_max_m_s2: must be > 0'),
    ({'accel_max_m_s2': True}, 'accel_max_m_s2: must be a finite number'),
])
def test_limits_are_refused_with_the_reason(changes, match):
    with pytest.raises(ValueError, match=match):
        command_limits(**{**DEFAULT_COMMAND_LIMITS.as_dict(), **changes})


def test_limits_must_lie_within_what_the_robot_declares():
    robot = command_limits(speed_min_m_s=-1.0, speed_max_m_s=2.0)
    command_limits(speed_min_m_s=-1.0, speed_max_m_s=2.0).check_within(robot)
    with pytest.raises(ValueError, match=r'^speed_min_m_s: -1000.0 is below what the robot'):
        command_limits(speed_min_m_s=-1000.0).check_within(robot)
    with pytest.raises(ValueError, match=r'^a\.max: 3.0 is above .* \(b\.max = 2.0\)'):
        command_limits(speed_max_m_s=3.0).check_within(
            robot, {'speed_max_m_s': 'a.max'}, {'speed_max_m_s': 'b.max'})
    with pytest.raises(ValueError, match='accel_max_m_s2'):
        command_limits(accel_max_m_s2=100.0).check_within(robot)


def test_limits_from_values_name_the_parameter():
    names = {key: f'p.{key}' for key in DEFAULT_COMMAND_LIMITS.as_dict()}
    values = {f'p.{k}': v for k, v in DEFAULT_COMMAND_LIMITS.as_dict().items()}
    assert limits_from_values(values, names) == DEFAULT_COMMAND_LIMITS
    with pytest.raises(ValueError, match=r'^p\.speed_max_m_s: must be a finite number'):
        limits_from_values({**values, 'p.speed_max_m_s': 'fast'}, names)


def test_non_finite_commands_become_zero_even_unbounded():
    for limits in (LIMITS, None):
        gov = CommandGovernor(limits)
        for bad in ((math.nan, 0.1), (0.1, math.inf), (-math.inf, math.nan)):
            cmd = gov.govern(*bad, 0.0, 0.02)
            assert (cmd.speed_m_s, cmd.steer_rate_rad_s) == (0.0, 0.0)
            assert cmd.clipped[0] == 'non_finite'
        assert gov.counts['non_finite'] == 3 and gov.n_limited == 3


def test_unbounded_passes_finite_commands_unchanged():
    cmd = CommandGovernor(None).govern(-362.0, 347.0, 0.0, 0.02)
    assert (cmd.speed_m_s, cmd.steer_rate_rad_s, cmd.limited) == (-362.0, 347.0, False)


def test_speed_is_clipped_then_ramped_and_braking_is_immediate():
    gov = CommandGovernor(LIMITS)
    cmd = gov.govern(306.0, 0.0, 0.0, 0.02)
    # 306 m/s: clipped to 1.0, then at most 2 m/s² × 0.02 s = 0.04 m/s from rest
    assert cmd.speed_m_s == pytest.approx(0.04) and cmd.clipped == ('speed', 'accel')
    speeds = [gov.govern(1.0, 0.0, 0.0, 0.02).speed_m_s for _ in range(30)]
    assert speeds[:3] == pytest.approx([0.08, 0.12, 0.16]) and speeds[-1] == 1.0
    assert gov.govern(0.1, 0.0, 0.0, 0.02).speed_m_s == 0.1  # braking: not limited
    # reversing: brakes to zero at once, then ramps the other way
    assert gov.govern(-0.5, 0.0, 0.0, 0.02).speed_m_s == pytest.approx(-0.04)
    assert gov.stop().speed_m_s == 0.0 and gov.last_speed_m_s == 0.0
    assert gov.govern(-362.0, 0.0, 0.0, 0.5).speed_m_s == -0.5  # 2 m/s² × 0.5 s allows it
    assert gov.counts['accel'] > 0 and gov.n_limited > 0
    gov.reset()
    assert (gov.last_speed_m_s, gov.n_commands, gov.n_limited) == (0.0, 0, 0)
    assert set(gov.counts.values()) == {0}


def test_steering_rate_keeps_the_angle_within_its_limit():
    gov = CommandGovernor(LIMITS)
    cmd = gov.govern(0.0, 347.0, 0.0, 0.02)
    assert cmd.steer_rate_rad_s == 1.0 and cmd.clipped == ('steer_rate',)
    # 0.59 rad: only 0.01 rad left in one 0.02 s period
    cmd = gov.govern(0.0, 1.0, 0.59, 0.02)
    assert cmd.steer_rate_rad_s == pytest.approx(0.5) and cmd.clipped == ('steer_angle',)
    # already beyond the limit: back toward it, never faster than the rate limit
    cmd = gov.govern(0.0, 1.0, 0.7, 0.02)
    assert cmd.steer_rate_rad_s == -1.0 and cmd.clipped == ('steer_angle', 'steer_rate')
    assert gov.govern(0.0, 0.5, math.nan, 0.02).steer_rate_rad_s == 0.0  # angle unknown
    assert gov.govern(0.0, -0.3, 0.0, 0.02).clipped == ()
    with pytest.raises(ValueError, match='period_s'):
        gov.govern(0.0, 0.0, 0.0, 0.0)


def test_every_governed_command_satisfies_the_limits():
    """Seeded random limits and commands, huge and non-finite ones included."""
    rng = random.Random(12)
    extremes = (math.nan, math.inf, -math.inf, 1e308, -1e308, 0.0)
    for _ in range(200):
        limits = command_limits(speed_min_m_s=-rng.uniform(0.0, 3.0),
                                speed_max_m_s=rng.uniform(0.01, 3.0),
                                steer_max_rad=rng.uniform(0.01, 1.5),
                                steer_rate_max_rad_s=rng.uniform(0.01, 5.0),
                                accel_max_m_s2=rng.uniform(0.01, 20.0))
        gov = CommandGovernor(limits)
        steer = rng.uniform(-limits.steer_max_rad, limits.steer_max_rad)
        for _ in range(100):
            period = rng.choice((0.001, 0.02, 0.1, 1.0))
            v = rng.choice(extremes) if rng.random() < 0.2 else rng.gauss(0.0, 10.0)
            rate = rng.choice(extremes) if rng.random() < 0.2 else rng.gauss(0.0, 10.0)
            last = gov.last_speed_m_s
            cmd = gov.govern(v, rate, steer, period)
            assert limits.speed_min_m_s <= cmd.speed_m_s <= limits.speed_max_m_s
            step = limits.accel_max_m_s2 * period * (1 + 1e-12)
            assert min(last, 0.0) - step <= cmd.speed_m_s <= max(last, 0.0) + step
            assert abs(cmd.steer_rate_rad_s) <= limits.steer_rate_max_rad_s
            steer += cmd.steer_rate_rad_s * period
            assert abs(steer) <= limits.steer_max_rad * (1 + 1e-12)
            assert set(cmd.clipped) <= set(CLIP_NAMES)


def test_jump_check_allows_what_the_limits_allow():
    check, wheelbase = JumpCheck(), 0.8
    assert check.reason((0.0, 0.0, 0.0, 0.0), (0.02, 0.02, 0.0, 0.01), LIMITS, wheelbase) == ''
    reason = check.reason((0.0, 0.0, 0.0, 0.0), (0.02, 50.0, 0.0, 0.0), LIMITS, wheelbase)
    assert reason.startswith('odometry moved 50 m in 0.02 s')
    assert 'turned' in check.reason((0.0, 0.0, 0.0, 0.0), (0.02, 0.0, 0.0, 2.0), LIMITS, 0.8)
    # across ±π is a small turn
    assert check.reason((0.0, 0.0, 0.0, 3.1), (0.02, 0.0, 0.0, -3.1), LIMITS, wheelbase) == ''
    # 50 m are within reach after 2·1 m/s·25 s (+ tolerance); without limits anything goes
    assert check.reason((0.0, 0.0, 0.0, 0.0), (25.0, 50.0, 0.0, 0.0), LIMITS, wheelbase) == ''
    assert check.reason((0.0, 0.0, 0.0, 0.0), (0.0, 1e300, 0.0, 0.0), None, wheelbase) == ''
    with pytest.raises(ValueError, match='speed_factor'):
        JumpCheck(speed_factor=0.5)
    with pytest.raises(ValueError, match='tolerance_m'):
        JumpCheck(tolerance_m=math.inf)


def test_odometry_gate_verdicts():
    gate = OdometryGate(JumpCheck(), time_jump_back_s=1.0)
    assert gate.offer((1.00, 0.0, 0.0, 0.0), LIMITS, 0.8) == 'accept'
    assert gate.offer((1.02, 0.01, 0.0, 0.0), LIMITS, 0.8) == 'accept'
    assert gate.offer((1.01, 0.0, 0.0, 0.0), LIMITS, 0.8) == 'out_of_order'
    assert gate.offer((1.04, 50.0, 0.0, 0.0), LIMITS, 0.8) == 'jump'
    assert gate.rejected.startswith('odometry moved') and gate.n_rejected == 1
    assert gate.last == (1.02, 0.01, 0.0, 0.0)  # the rejected pose is not the reference
    assert gate.offer((1.06, 0.03, 0.0, 0.0), LIMITS, 0.8) == 'accept' and not gate.rejected
    assert gate.offer((0.0, 7.0, 7.0, 1.0), LIMITS, 0.8) == 'restart'
    assert gate.last == (0.0, 7.0, 7.0, 1.0)


def test_frame_check_counts_and_flags_the_first_of_each():
    frames = FrameCheck('odom')
    assert not frames.first_wrong('odom', 'odom')
    assert frames.first_wrong('odom', 'map') and not frames.first_wrong('odom', 'map')
    assert frames.first_wrong('reference_path', 'map')
    assert frames.counts == {'odom': 2, 'reference_path': 1}
    assert not FrameCheck('').first_wrong('odom', 'anything')


def test_safety_settings_from_the_parameters():
    limits, check = safety_settings(parameter_values())
    assert limits == DEFAULT_COMMAND_LIMITS and check == JumpCheck()
    with pytest.raises(ValueError, match=r'^model\.limits\.speed_max_m_s: must be a finite '
                                         r'number, got inf .*unbounded_commands'):
        safety_settings(parameter_values(**{'model.limits.speed_max_m_s': math.inf}))
    with pytest.raises(ValueError, match=r'^model\.limits\.speed_min_m_s: -1000.0 is below '
                                         r'what the robot declares \(robot\.speed_min_m_s'):
        safety_settings(parameter_values(**{'robot.speed_min_m_s': -5.0,
                                            'model.limits.speed_min_m_s': -1000.0}))
    with pytest.raises(ValueError, match=r'^odometry_jump\.speed_factor'):
        safety_settings(parameter_values(**{'odometry_jump.speed_factor': 0.1}))
    # unbounded: no limits at all, whatever they say
    limits, _ = safety_settings(parameter_values(**{
        'unbounded_commands': True, 'model.limits.speed_max_m_s': math.inf}))
    assert limits is None


def test_safety_parameters_are_described_and_cover_the_settings():
    names = [p.name for p in SAFETY_PARAMETERS]
    assert len(names) == len(set(names))
    assert set(ROBOT_PARAMETERS.values()) <= set(names)
    assert all(p.read_only for p in SAFETY_PARAMETERS if p.name.startswith('robot.'))
    for p in SAFETY_PARAMETERS:
        assert p.description and (p.unit or not isinstance(p.default, float)), p.name
