"""Slip profiles: parsing, refusal of bad segments, shapes against their analytic slip (no ROS).

A robot heading +x at a constant speed v ≥ v_ref under lateral slip a(t) drifts to
y(t) = −∫a dt: ramp over [t0, t1]: −a·(t − t0)² / (2(t1 − t0)); sine: −a·P/(2π)·(1 − cos(2π(t −
t0)/P)). RK4 with the amplitude evaluated at each stage time integrates both to round-off;
sampling a(t) only at each step's start would be off by ~a·dt/2 per unit time (≈1e-5 m here).
"""

import math
import re

import numpy as np
import pytest

from sim_node.model import (
    SIM_PARAMETER_DEFAULTS,
    SimConfig,
    Simulator,
    SlipConfig,
    SlipSegment,
    parse_slip_profile,
    sim_config_from_params,
    slip_rates,
)
from sim_node.slip import format_slip_profile

V = 0.5
RAMP = SlipSegment(t0_s=1.0, t1_s=3.0, model='lateral', amplitude=0.2, shape='ramp')
SINE = SlipSegment(t0_s=0.5, t1_s=4.0, model='lateral', amplitude=0.15, shape='sine',
                   period_s=1.3)
SAMPLES = (0.5, 0.77, 1.0, 1.3, 2.01, 2.5, 3.0, 3.4, 3.99)


def analytic_amplitude(seg, t):
    if not seg.t0_s <= t < seg.t1_s:
        return 0.0
    if seg.shape == 'ramp':
        return seg.amplitude * (t - seg.t0_s) / (seg.t1_s - seg.t0_s)
    return seg.amplitude * math.sin(2.0 * math.pi * (t - seg.t0_s) / seg.period_s)


def analytic_drift(seg, t):
    """y(t) = −∫ a dt for a robot heading +x (full slip velocity: v ≥ v_ref)."""
    tau = min(max(t - seg.t0_s, 0.0), seg.t1_s - seg.t0_s)
    if seg.shape == 'ramp':
        return -seg.amplitude * tau ** 2 / (2.0 * (seg.t1_s - seg.t0_s))
    w = 2.0 * math.pi / seg.period_s
    return -seg.amplitude / w * (1.0 - math.cos(w * tau))


@pytest.mark.parametrize('seg', [RAMP, SINE], ids=['ramp', 'sine'])
def test_shapes_match_their_analytic_slip_at_sampled_times(seg):
    sim = Simulator(SimConfig(initial_state=(0.0, 0.0, 0.0, 0.0),
                              slip=SlipConfig(profile=(seg,))))
    t_prev = 0.0
    for t in SAMPLES:
        sim.advance(V, 0.0, t - t_prev)
        t_prev = t
        index, amplitude = sim.slip_segment_now()
        want = analytic_amplitude(seg, sim.t_s)
        assert amplitude == pytest.approx(want, abs=1e-12), t
        assert index == (0 if seg.active(sim.t_s) else -1)
        assert sim.slip_now()[2] == pytest.approx(-want, abs=1e-12)  # ẏ of the K·D term
        assert sim.state[0] == pytest.approx(V * sim.t_s, abs=1e-12)
        assert sim.state[1] == pytest.approx(analytic_drift(seg, sim.t_s), abs=1e-10), t


def test_slip_rates_follow_the_profile_in_time():
    slip = SlipConfig(profile=(RAMP, SlipSegment(3.0, 5.0, 'paper', 0.5)))
    q = (0.0, 0.0, 0.0, 0.0)
    assert slip_rates(slip, 0.5, q, V, 0.8) == (0.0, 0.0, 0.0, 0.0)
    assert slip_rates(slip, 2.0, q, V, 0.8)[1] == pytest.approx(-0.1)
    assert slip_rates(slip, 4.0, q, 0.0, 0.8) == pytest.approx((0.0, 0.5, 0.0, 1.0))  # literal
    assert slip.onset_s == 1.0 and slip.active(2.9) and not slip.active(5.0)


def test_the_shorthand_is_a_one_segment_step_profile():
    shorthand = SlipConfig(model='lateral', amplitude=0.2, start_s=0.3, stop_s=1.7)
    profile = SlipConfig(profile=parse_slip_profile(
        '[{t0_s: 0.3, t1_s: 1.7, model: lateral, amplitude: 0.2, shape: step}]'))
    assert shorthand.segments == profile.segments == (SlipSegment(0.3, 1.7, 'lateral', 0.2),)
    runs = []
    for slip in (shorthand, profile):
        sim = Simulator(SimConfig(initial_state=(0.0, 0.0, 0.3, 0.0), slip=slip))
        states = []
        for k in range(120):
            sim.advance(V, 0.2 * math.sin(0.1 * k), 0.02)
            states.append(sim.state)
        runs.append(np.array(states))
    assert runs[0].tobytes() == runs[1].tobytes()
    assert SlipConfig(model='none').segments == ()


def test_a_profile_replaces_the_shorthand():
    slip = SlipConfig(model='lateral', amplitude=0.9, start_s=0.0, profile=(RAMP,))
    assert slip.segments == (RAMP,) and not slip.active(0.5) and slip.label == 'profile'


def test_yaml_string_and_list_give_the_same_profile_and_format_round_trips():
    text = ("[{t0_s: 1, t1_s: 3, model: lateral, amplitude: 0.2, shape: ramp},"
            " {t0_s: 10, t1_s: 20, model: lateral, amplitude: -0.1, shape: sine, period_s: 4},"
            " {t0_s: 20, t1_s: .inf, model: sideslip, amplitude: 0.1}]")
    listed = [dict(t0_s=1.0, t1_s=3.0, model='lateral', amplitude=0.2, shape='ramp'),
              dict(t0_s=10, t1_s=20, model='lateral', amplitude=-0.1, shape='sine',
                   period_s=4),
              dict(t0_s=20.0, model='sideslip', amplitude=0.1)]
    segments = parse_slip_profile(text)
    assert parse_slip_profile(listed) == segments
    assert segments[2].t1_s == math.inf and segments[2].shape == 'step'
    assert parse_slip_profile(format_slip_profile(segments)) == segments
    assert parse_slip_profile('') == parse_slip_profile([]) == () and format_slip_profile(()) == ''
    # YAML 1.1 reads 2e-1 and inf as strings: numbers all the same
    assert parse_slip_profile('[{t0_s: 1, t1_s: inf, model: lateral, amplitude: 2e-1}]') == (
        SlipSegment(1.0, math.inf, 'lateral', 0.2),)
    for value in (text, listed):  # the node's string and a scenario's YAML list
        cfg = sim_config_from_params(dict(SIM_PARAMETER_DEFAULTS, slip_profile=value))
        assert cfg.slip.segments == segments


@pytest.mark.parametrize('value, message', [
    ('[{t0_s: 1, t1_s: 2, amplitude: 0.2}]', 'slip_profile[0].model: missing'),
    ('[{t0_s: 1, t1_s: 2, model: mud, amplitude: 0.2}]', "slip_profile[0].model: 'mud' is not"),
    ('[{t0_s: 1, t1_s: 2, model: none, amplitude: 0.2}]', "slip_profile[0].model: 'none'"),
    ('[{t0_s: 1, t1_s: 2, model: lateral, amplitude: 0.2, shape: saw}]',
     "slip_profile[0].shape: 'saw' is not one of"),
    ('[{t0_s: 0, t1_s: 9, model: lateral, amplitude: 0.2},'
     ' {t0_s: 10, t1_s: 20, model: lateral, amplitude: 0.1, shape: sine}]',
     'slip_profile[1].period_s: must be > 0 for shape sine'),
    ('[{t0_s: 5, model: lateral, amplitude: 0.2, shape: ramp}]',
     'slip_profile[0].t1_s: a ramp needs a finite end'),
    ('[{t0_s: 5, t1_s: 5, model: lateral, amplitude: 0.2}]',
     'slip_profile[0].t1_s: 5.0 must be after t0_s 5.0'),
    ('[{t0_s: 1, t1_s: 2, model: lateral, amplitude: high}]',
     "slip_profile[0].amplitude: must be a number, got 'high'"),
    ('[{t0_s: 1, t1_s: 2, model: sideslip, amplitude: 2.0}]',
     'slip_profile[0].amplitude: slip angle must be < pi/2'),
    ('[{t0_s: 1, t1_s: 2, model: lateral, amplitude: 0.2, speed: 3}]',
     'slip_profile[0].speed: unknown key'),
    ('[{t0_s: 0, t1_s: 10, model: lateral, amplitude: 0.2},'
     ' {t0_s: 5, t1_s: 20, model: lateral, amplitude: 0.1}]',
     'slip_profile[1].t0_s: 5.0 is before the end of segment 0 (10.0)'),
    ('[3]', 'slip_profile[0]: expected a mapping'),
    ('{t0_s: 1}', 'slip_profile: expected a list of segments'),
    ('[{t0_s: 1', 'slip_profile: not valid YAML'),
])
def test_a_bad_segment_is_refused_with_the_reason(value, message):
    with pytest.raises(ValueError, match=re.escape(message)) as info:
        parse_slip_profile(value)
    assert '\n' not in str(info.value)
    with pytest.raises(ValueError, match='slip_profile'):  # and through the node's parameters
        sim_config_from_params(dict(SIM_PARAMETER_DEFAULTS, slip_profile=value))


def test_a_time_varying_profile_runs_in_the_generic_path_with_lag():
    # ramp + steering lag: no fast kernel applies; the run stays finite and reports a(t)
    sim = Simulator(SimConfig(initial_state=(0.0, 0.0, 0.0, 0.0), steer_lag_s=0.1,
                              slip=SlipConfig(profile=(RAMP,))))
    for _ in range(150):
        sim.advance(V, 0.0, 0.02)
    assert sim.slip_segment_now() == (-1, 0.0) and sim.t_s == pytest.approx(3.0)
    assert sim.state[1] == pytest.approx(analytic_drift(RAMP, 3.0), abs=1e-10)
