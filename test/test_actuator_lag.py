"""Actuator dynamics of the simulator against their analytic step responses (no ROS).

Steering: the commanded rate r drives a setpoint, the wheel follows with time constant τ and
gain g: δ(t) = δ0 + g·r·(t − τ(1 − e^{−t/τ})), δ̇(t) = g·r·(1 − e^{−t/τ}). Speed: the wheel
speed follows a step command v with time constant τ: v(t) = v(1 − e^{−t/τ}), so a robot
heading +x is at x(t) = v·(t − τ(1 − e^{−t/τ})).
"""

import math

import numpy as np
import pytest

from adp_tracker.core.vehicle import ActuatorLimits
from sim_node.model import (
    SIM_PARAMETER_DEFAULTS,
    SimConfig,
    Simulator,
    SlipConfig,
    sim_config_from_params,
)

#: RK4 at 1 ms on these smooth responses: errors ~1e-13; the bound leaves room for round-off
ATOL = 1e-9
TIMES = (0.01, 0.05, 0.1, 0.2, 0.35, 0.5, 0.8)


def sampled(sim, command, times):
    """(t, δ, δ̇ reported, x, wheel speed) at each of ``times`` under a held command."""
    out, t_prev = [], 0.0
    for t in times:
        sim.advance(*command, t - t_prev)
        t_prev = t
        out.append((sim.t_s, sim.state[3], sim.rates()[3], sim.state[0],
                    sim.actuator_state[1]))
    return np.array(out)


@pytest.mark.parametrize('tau, gain', [(0.1, 1.0), (0.25, 1.0), (0.1, 0.8), (0.05, 1.3)])
def test_steering_lag_follows_the_ramp_response(tau, gain):
    delta0, rate = 0.05, 0.4
    sim = Simulator(SimConfig(initial_state=(0.0, 0.0, 0.0, delta0), steer_lag_s=tau,
                              steer_gain=gain))
    got = sampled(sim, (0.0, rate), TIMES)
    t = got[:, 0]
    decay = 1.0 - np.exp(-t / tau)
    np.testing.assert_allclose(got[:, 1], delta0 + gain * rate * (t - tau * decay), atol=ATOL)
    # the odometry twist and joint_states report the wheel's actual rate, not the command
    np.testing.assert_allclose(got[:, 2], gain * rate * decay, atol=ATOL)
    assert sim.actuator_state[0] == pytest.approx(delta0 / gain + rate * t[-1], abs=1e-12)


@pytest.mark.parametrize('gain', [0.7, 1.0, 1.25])
def test_steering_gain_without_lag_scales_the_rate(gain):
    sim = Simulator(SimConfig(initial_state=(0.0, 0.0, 0.0, 0.0), steer_gain=gain))
    got = sampled(sim, (0.0, 0.3), TIMES)
    np.testing.assert_allclose(got[:, 1], gain * 0.3 * got[:, 0], atol=1e-12)
    np.testing.assert_allclose(got[:, 2], gain * 0.3, atol=1e-12)


@pytest.mark.parametrize('tau', [0.05, 0.3])
def test_speed_lag_follows_the_step_response(tau):
    v = 0.8
    sim = Simulator(SimConfig(initial_state=(0.0, 0.0, 0.0, 0.0), speed_lag_s=tau))
    got = sampled(sim, (v, 0.0), TIMES)
    t = got[:, 0]
    decay = 1.0 - np.exp(-t / tau)
    np.testing.assert_allclose(got[:, 4], v * decay, atol=ATOL)
    np.testing.assert_allclose(got[:, 3], v * (t - tau * decay), atol=ATOL)
    assert sim.rates()[0] == pytest.approx(v * decay[-1], abs=ATOL)  # odometry twist


def test_lateral_slip_uses_the_lagging_wheel_speed():
    # slip scales with the wheel's actual speed: right after a step command it is still slow
    tau, v, ref = 0.3, 0.5, 0.1
    slip = SlipConfig(model='lateral', amplitude=0.2, start_s=0.0, ref_speed_m_s=ref)
    sim = Simulator(SimConfig(initial_state=(0.0, 0.0, 0.0, 0.0), speed_lag_s=tau, slip=slip))
    sim.advance(v, 0.0, 0.02)
    wheel = sim.actuator_state[1]
    assert wheel == pytest.approx(v * (1.0 - math.exp(-0.02 / tau)), abs=ATOL)
    assert sim.slip_now()[2] == pytest.approx(-0.2 * wheel / ref, abs=ATOL)


def test_the_setpoint_does_not_wind_up_at_the_steering_stop():
    limits = ActuatorLimits(steer_max_rad=0.5, steer_rate_max_rad_s=1.0)
    sim = Simulator(SimConfig(limits=limits, initial_state=(0.0, 0.0, 0.0, 0.0),
                              steer_lag_s=0.1, steer_gain=1.0))
    sim.advance(0.0, 1.0, 2.0)  # 2 rad of commanded travel: the wheel stops at 0.5
    assert sim.state[3] == pytest.approx(0.5) and sim.actuator_state[0] == 0.5
    sim.advance(0.0, -1.0, 0.3)  # back 0.3 rad: the wheel turns back at once
    assert sim.state[3] < 0.35


def test_reset_puts_the_actuators_at_rest():
    sim = Simulator(SimConfig(initial_state=(0.0, 0.0, 0.0, 0.2), steer_lag_s=0.1,
                              steer_gain=0.5, speed_lag_s=0.2))
    sim.advance(1.0, 0.5, 1.0)
    sim.reset()
    assert sim.actuator_state == (0.4, 0.0)  # δ_set = δ(0)/g, standing
    np.testing.assert_array_equal(sim.state, [0.0, 0.0, 0.0, 0.2])
    sim.advance(0.0, 0.0, 0.5)  # at rest and at its setpoint: nothing moves
    np.testing.assert_allclose(sim.state, [0.0, 0.0, 0.0, 0.2], atol=1e-15)


def test_switching_the_lag_on_at_runtime_starts_from_the_wheel_angle():
    sim = Simulator(SimConfig(initial_state=(0.0, 0.0, 0.0, 0.0)))
    sim.advance(0.0, 0.5, 0.4)
    sim.set_config(SimConfig(initial_state=(0.0, 0.0, 0.0, 0.0), steer_gain=0.5,
                             steer_lag_s=0.1))
    sim.advance(0.0, 0.0, 0.5)
    assert sim.state[3] == pytest.approx(0.2, abs=1e-12)


@pytest.mark.parametrize('name, value, match', [
    ('steer_lag_s', -0.1, 'steer_lag_s: must be in'),
    ('steer_lag_s', 0.0005, 'steer_lag_s: 0.0005 s is shorter than physics_dt_s'),
    ('speed_lag_s', math.inf, 'speed_lag_s: must be in'),
    ('speed_lag_s', 1e-4, 'speed_lag_s: .* shorter than physics_dt_s'),
    ('steer_gain', 0.0, 'steer_gain: must be in'),
    ('steer_gain', math.nan, 'steer_gain: must be in'),
])
def test_bad_actuator_parameters_are_refused_with_the_reason(name, value, match):
    with pytest.raises(ValueError, match=match):
        sim_config_from_params(dict(SIM_PARAMETER_DEFAULTS, **{name: value}))


def test_defaults_are_ideal_actuators():
    cfg = sim_config_from_params(SIM_PARAMETER_DEFAULTS)
    assert (cfg.steer_lag_s, cfg.steer_gain, cfg.speed_lag_s) == (0.0, 1.0, 0.0)
    assert cfg.actuator_summary == 'ideal'
