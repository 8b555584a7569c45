"""Fixed-step RK4 of the simulated robot with its actuators, ROS-free.

The integrated state is X = [x, y, θ, δ, δ_set, v]: the robot's q = [x, y, θ, δ] plus two
internal actuator states, the steering setpoint δ_set [rad] (in commanded units) and the wheel
speed v [m/s]. With the command (v_c, δ̇_c) held over the call:

- steering, lag τ_δ > 0: δ̇_set = δ̇_c, δ̇ = (g·δ_set − δ) / τ_δ; ideal (τ_δ = 0): δ̇ = g·δ̇_c
  (g = ``steer_gain``); |δ| ≤ δmax and |δ_set| ≤ δmax / g after every step;
- speed, lag τ_v > 0: v̇ = (v_c − v) / τ_v; ideal (τ_v = 0): v = v_c;
- ẋ = v cos θ, ẏ = v sin θ, θ̇ = v tan δ / L, plus the slip K·D (sim_node.slip) of the segment
  active at the step's start, with its amplitude a(t) at each RK4 stage time.

:func:`integrate` picks a specialised kernel for the common cases (ideal actuators, no slip or
lateral step slip): the same float operations in the same order as the generic path, so the
states are bit-identical (test_model checks it over a run); everything else takes the generic
path. Ideal actuators with g = 1 are the model before actuator dynamics existed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import math
from typing import TYPE_CHECKING

from sim_node.slip import SlipSegment, disturbance, lateral_amplitude

if TYPE_CHECKING:
    from sim_node.model import SimConfig

__all__ = ['integrate', 'rates']

_Rates = tuple[float, float, float, float, float]


def integrate(state: Sequence[float], speed_m_s: float, steer_rate_rad_s: float,
              cfg: SimConfig, t_origin_s: float, first_step: int, n_steps: int,
              fast: bool = True) -> list[float]:
    """X after ``n_steps`` physics steps from step number ``first_step`` (time origin + k·dt).

    The command (v_c, δ̇_c) must already be within the actuator limits. ``fast`` False forces
    the generic path. Non-finite arithmetic may raise ValueError or OverflowError.
    """
    dt = cfg.physics_dt_s
    t_first = t_origin_s + first_step * dt
    t_last = t_origin_s + (first_step + n_steps - 1) * dt
    # step start times are monotonic in k: a segment acts on a contiguous run of steps
    segments = [s for s in cfg.slip.segments if s.t0_s <= t_last and s.t1_s > t_first]
    ideal = cfg.steer_lag_s == 0.0 and cfg.speed_lag_s == 0.0
    lateral_step = len(segments) == 1 and (segments[0].model, segments[0].shape) == (
        'lateral', 'step')
    if not (fast and ideal and (not segments or lateral_step)):
        return _generic(list(state), speed_m_s, steer_rate_rad_s, cfg, t_origin_s, first_step,
                        n_steps, segments)
    x, y, th, de = state[:4]
    v, rate = speed_m_s, cfg.steer_gain * steer_rate_rad_s
    wb, steer_max = cfg.wheelbase_m, cfg.limits.steer_max_rad
    if not segments:
        x, y, th, de = _ideal(x, y, th, de, v, rate, n_steps, dt, wb, steer_max)
        return [x, y, th, de, de / cfg.steer_gain, v]
    seg = segments[0]
    a_eff = lateral_amplitude(cfg.slip, seg.amplitude, v)
    k, runs = 0, []
    if seg.active(t_first) and seg.active(t_last):
        k, runs = n_steps, [(True, n_steps)]
    while k < n_steps:  # runs of steps with the slip off / on
        on = seg.active(t_origin_s + (first_step + k) * dt)
        end = k + 1
        while end < n_steps and seg.active(t_origin_s + (first_step + end) * dt) == on:
            end += 1
        runs.append((on, end - k))
        k = end
    for on, count in runs:
        if on:
            x, y, th, de = _lateral(x, y, th, de, v, rate, a_eff, count, dt, wb, steer_max)
        else:
            x, y, th, de = _ideal(x, y, th, de, v, rate, count, dt, wb, steer_max)
    return [x, y, th, de, de / cfg.steer_gain, v]


def _ideal(x: float, y: float, th: float, de: float, v: float, rate: float, n: int, dt: float,
           wb: float, steer_max: float) -> tuple[float, float, float, float]:
    """RK4 without slip: δ̇ = rate is constant, so the k2 and k3 stages share tan δ."""
    cos, sin, tan = math.cos, math.sin, math.tan
    half, sixth = 0.5 * dt, dt / 6.0
    de_mid, de_end = half * rate, dt * rate
    de_inc = sixth * (rate + 2.0 * rate + 2.0 * rate + rate)
    lo = -steer_max
    w1 = v * tan(de) / wb
    for _ in range(n):
        de4 = de + de_end
        w2 = v * tan(de + de_mid) / wb
        w4 = v * tan(de4) / wb
        th2 = th + half * w1
        th3 = th + half * w2
        th4 = th + dt * w2
        x += sixth * (v * cos(th) + 2.0 * (v * cos(th2)) + 2.0 * (v * cos(th3))
                      + v * cos(th4))
        y += sixth * (v * sin(th) + 2.0 * (v * sin(th2)) + 2.0 * (v * sin(th3))
                      + v * sin(th4))
        w2 = 2.0 * w2   # the k2 and k3 terms of θ are equal: 2·w2 once
        th += sixth * (w1 + w2 + w2 + w4)
        de += de_inc
        de = steer_max if de > steer_max else lo if de < lo else de
        # the next step's first stage: tan of this one's last where δ landed there (nearly
        # always: Δt·δ̇ and the RK4 sum of δ̇ round alike); not at 0 (tan(±0) keeps the sign)
        w1 = w4 if de == de4 and de != 0.0 else v * tan(de) / wb
    return x, y, th, de


def _lateral(x: float, y: float, th: float, de: float, v: float, rate: float, a: float,
             n: int, dt: float, wb: float,
             steer_max: float) -> tuple[float, float, float, float]:
    """RK4 with lateral slip velocity a [m/s] (already scaled by the wheel speed)."""
    cos, sin, tan = math.cos, math.sin, math.tan
    half, sixth = 0.5 * dt, dt / 6.0
    na = -a
    # the generic path adds the zero θ̇ and δ̇ terms of K·D: the same additions here
    r = rate + 0.0
    de_mid, de_end = half * r, dt * r
    de_inc = sixth * (r + 2.0 * r + 2.0 * r + r)
    lo = -steer_max
    w1 = v * tan(de) / wb + 0.0
    for _ in range(n):
        de4 = de + de_end
        w2 = v * tan(de + de_mid) / wb + 0.0
        w4 = v * tan(de4) / wb + 0.0
        # one name a value (a 4-tuple on the left is built and unpacked)
        th2 = th + half * w1
        th3 = th + half * w2
        th4 = th + dt * w2
        c1 = cos(th)
        s1 = sin(th)
        c2 = cos(th2)
        s2 = sin(th2)
        c3 = cos(th3)
        s3 = sin(th3)
        c4 = cos(th4)
        s4 = sin(th4)
        x += sixth * ((v * c1 + a * s1) + 2.0 * (v * c2 + a * s2) + 2.0 * (v * c3 + a * s3)
                      + (v * c4 + a * s4))
        y += sixth * ((v * s1 + na * c1) + 2.0 * (v * s2 + na * c2)
                      + 2.0 * (v * s3 + na * c3) + (v * s4 + na * c4))
        w2 = 2.0 * w2   # the k2 and k3 terms of θ are equal: 2·w2 once
        th += sixth * (w1 + w2 + w2 + w4)
        de += de_inc
        de = steer_max if de > steer_max else lo if de < lo else de
        # the next step's first stage: tan of this one's last where δ landed there (nearly
        # always: Δt·δ̇ and the RK4 sum of δ̇ round alike); not at 0 (tan(±0) keeps the sign)
        w1 = w4 if de == de4 and de != 0.0 else v * tan(de) / wb + 0.0
    return x, y, th, de


def _rhs(cfg: SimConfig, v_cmd: float, rate_cmd: float) -> Callable[..., _Rates]:
    """f(θ, δ, δ_set, v, segment, a) = (ẋ, ẏ, θ̇, δ̇, v̇) for the command (v_c, δ̇_c) held.

    (δ̇_set is the constant δ̇_c with a steering lag, else unused.)
    """
    tau_d, tau_v, gain = cfg.steer_lag_s, cfg.speed_lag_s, cfg.steer_gain
    lag_d, lag_v = tau_d > 0.0, tau_v > 0.0
    rate = gain * rate_cmd
    wb, slip = cfg.wheelbase_m, cfg.slip
    cos, sin, tan = math.cos, math.sin, math.tan

    def f(th: float, de: float, sp: float, vs: float, seg: SlipSegment | None,
          a: float) -> _Rates:
        v = vs if lag_v else v_cmd
        rx, ry, rt = v * cos(th), v * sin(th), v * tan(de) / wb
        rd = (gain * sp - de) / tau_d if lag_d else rate
        if seg is not None:
            sx, sy, st, sd = disturbance(seg.model, a, slip, th, de, v, wb)
            rx, ry, rt, rd = rx + sx, ry + sy, rt + st, rd + sd
        return rx, ry, rt, rd, ((v_cmd - vs) / tau_v if lag_v else 0.0)
    return f


def _generic(xs: list[float], v_cmd: float, rate_cmd: float, cfg: SimConfig,
             origin: float, first: int, n: int, segments: list[SlipSegment]) -> list[float]:
    """RK4 of the whole state X with any slip and actuator dynamics."""
    dt = cfg.physics_dt_s
    half, sixth = 0.5 * dt, dt / 6.0
    lag_d = cfg.steer_lag_s > 0.0
    steer_max = cfg.limits.steer_max_rad
    set_max = steer_max / cfg.steer_gain
    set_rate = rate_cmd if lag_d else 0.0
    sp_mid, sp_end = half * set_rate, dt * set_rate
    sp_inc = sixth * (set_rate + 2.0 * set_rate + 2.0 * set_rate + set_rate)
    f = _rhs(cfg, v_cmd, rate_cmd)
    x, y, th, de, sp, vs = xs
    for k in range(n):
        t = origin + (first + k) * dt
        seg = None
        for candidate in segments:
            if candidate.t0_s <= t < candidate.t1_s:
                seg = candidate
                break
        a1 = a2 = a4 = 0.0
        if seg is not None:
            if seg.shape == 'step':
                a1 = a2 = a4 = seg.amplitude
            else:
                a1, a2 = seg.amplitude_at(t), seg.amplitude_at(t + half)
                a4 = seg.amplitude_at(t + dt)
        x1, y1, t1, d1, v1 = f(th, de, sp, vs, seg, a1)
        x2, y2, t2, d2, v2 = f(th + half * t1, de + half * d1, sp + sp_mid, vs + half * v1,
                               seg, a2)
        x3, y3, t3, d3, v3 = f(th + half * t2, de + half * d2, sp + sp_mid, vs + half * v2,
                               seg, a2)
        x4, y4, t4, d4, v4 = f(th + dt * t3, de + dt * d3, sp + sp_end, vs + dt * v3, seg, a4)
        x += sixth * (x1 + 2.0 * x2 + 2.0 * x3 + x4)
        y += sixth * (y1 + 2.0 * y2 + 2.0 * y3 + y4)
        th += sixth * (t1 + 2.0 * t2 + 2.0 * t3 + t4)
        de += sixth * (d1 + 2.0 * d2 + 2.0 * d3 + d4)
        de = steer_max if de > steer_max else -steer_max if de < -steer_max else de
        vs += sixth * (v1 + 2.0 * v2 + 2.0 * v3 + v4)
        if lag_d:
            sp += sp_inc
            sp = set_max if sp > set_max else -set_max if sp < -set_max else sp
    if not lag_d:
        sp = de / cfg.steer_gain
    if cfg.speed_lag_s == 0.0:
        vs = v_cmd
    return [x, y, th, de, sp, vs]


def rates(state: Sequence[float], speed_m_s: float, steer_rate_rad_s: float, cfg: SimConfig,
          t_s: float) -> tuple[float, float, float, float]:
    """q̇ = [ẋ, ẏ, θ̇, δ̇] at X and time ``t_s`` with the command (v_c, δ̇_c) held."""
    slip = cfg.slip
    i = slip.segment_index(t_s)
    seg = slip.segments[i] if i >= 0 else None
    a = seg.amplitude_at(t_s) if seg is not None else 0.0
    return _rhs(cfg, speed_m_s, steer_rate_rad_s)(state[2], state[3], state[4], state[5],
                                                  seg, a)[:4]
