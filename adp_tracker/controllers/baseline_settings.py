"""Settings of the comparison controllers ``rpp``, ``lqr_i`` and ``mpc`` (ROS-free).

Sections of :class:`~adp_tracker.controllers.config.ControllerConfig` (``rpp.*``,
``lqr_i.*``, ``mpc.*``); the slip observer they may use is configured by ``robust.*`` (the
same observer, with the same settings, as ``robust_adp``). See docs/comparison.md.
"""

from __future__ import annotations

from dataclasses import dataclass

from adp_tracker.core.settings import CheckedSection, setting

__all__ = ['SLIP_COMPENSATIONS', 'LqrISettings', 'MpcSettings', 'RppSettings']

#: observer = use the slip observer's estimate; none = do without
SLIP_COMPENSATIONS = ('observer', 'none')


@dataclass(frozen=True)
class RppSettings(CheckedSection):
    """Regulated pure pursuit (Nav2-like): l_d = clip(v·lookahead_time_s, min, max)."""

    lookahead_time_s: float = setting(1.5, 'look-ahead time: l_d = |v|·t before the clip', 's',
                                      min_value=0.0, finite=True)
    min_lookahead_m: float = setting(0.6, 'shortest look-ahead distance', 'm', min_value=0.0,
                                     min_exclusive=True, finite=True)
    max_lookahead_m: float = setting(1.5, 'longest look-ahead distance', 'm', min_value=0.0,
                                     min_exclusive=True, finite=True)
    regulated_min_radius_m: float = setting(
        2.0, 'pursuit arcs tighter than this radius scale the speed by radius/this (0 = off)',
        'm', min_value=0.0, finite=True)
    regulated_min_speed_m_s: float = setting(
        0.2, 'the curvature regulation never slows below this', 'm/s', min_value=0.0,
        finite=True)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.min_lookahead_m > self.max_lookahead_m:
            raise ValueError('min_lookahead_m: is above max_lookahead_m')


@dataclass(frozen=True)
class LqrISettings(CheckedSection):
    """LQR with integral action: x = [∫e_c, e_c, e_ψ, e_δ(, r − δ̇_ff)], u = δ̇_c − δ̇_ff."""

    q_diag: tuple[float, ...] = setting(
        (400.0, 400.0, 10.0, 1.0), 'state weights Q: ∫cross-track [1/(m·s)²], cross-track [1/m²], '
        'heading [1/rad²], steering [1/rad²]', '-', min_value=0.0, lengths=(4,))
    r_steer_rate: float = setting(1.0, 'input weight R of the steering rate', 's²/rad²',
                                  min_value=0.0, min_exclusive=True, finite=True)
    integral_max_m_s: float = setting(5.0, 'anti-windup: |∫e_c dt| is clamped to this', 'm·s',
                                      min_value=0.0, finite=True)
    integral_window_m: float = setting(
        0.3, 'anti-windup: integrate only while |e_c| is below this', 'm', min_value=0.0,
        min_exclusive=True)
    speed_gain_1_s: float = setting(0.5, 'along-track gain k_v: v = v_d − k_v·e_along', '1/s',
                                    min_value=0.0, finite=True)
    schedule_step_m_s: float = setting(
        0.05, 'speed spacing of the gain schedule (gains interpolated between)', 'm/s',
        min_value=0.0, min_exclusive=True, finite=True)
    slip_compensation: str = setting(
        'none', "the slip observer's crab feed-forward (observer) or the integral alone (none)",
        choices=SLIP_COMPENSATIONS)
    steer_lag_s: float = setting(
        0.0, "time constant of the steering actuator the design models (the wheel follows the "
        "integrated rate command as a first-order lag; > 0: the 5-state design and its "
        "low-gain schedule for the rate limit; 0 = ideal steering, the 4-state design)",
        's', min_value=0.0, max_value=2.0)


@dataclass(frozen=True)
class MpcSettings(CheckedSection):
    """LTV model predictive control (OSQP) on the path-frame kinematics with slip."""

    horizon_s: float = setting(1.5, 'prediction horizon', 's', min_value=0.0,
                               min_exclusive=True, max_value=10.0)
    step_s: float = setting(0.1, 'prediction step (the horizon has horizon_s/step_s steps)',
                            's', min_value=0.0, min_exclusive=True, max_value=1.0)
    q_diag: tuple[float, ...] = setting(
        (10.0, 200.0, 10.0, 1.0), 'state weights Q: along-track [1/m²], cross-track [1/m²], '
        'heading − crab [1/rad²], steering − feed-forward [1/rad²]', '-', min_value=0.0,
        lengths=(4,))
    r_diag: tuple[float, ...] = setting(
        (1.0, 0.5), 'input weights R: speed − feed-forward [s²/m²], steering rate − '
        'feed-forward [s²/rad²]', '-', min_value=0.0, min_exclusive=True, lengths=(2,))
    terminal_weight: float = setting(5.0, 'terminal state weight = this · Q', '-',
                                     min_value=0.0, finite=True)
    slip_compensation: str = setting(
        'observer', 'slip observer estimate as a known disturbance in the model, or none',
        choices=SLIP_COMPENSATIONS)
    solver_max_iterations: float = setting(
        4000.0, 'OSQP iteration limit per solve (a whole number)', '-', min_value=1.0,
        max_value=1.0e6)
    solver_time_limit_s: float = setting(
        0.015, 'OSQP time limit per solve (0 = none); hit = fall back on the previous plan',
        's', min_value=0.0, finite=True)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.solver_max_iterations != int(self.solver_max_iterations):
            raise ValueError(f'solver_max_iterations: must be a whole number, got '
                             f'{self.solver_max_iterations!r}')
        if not 2 <= round(self.horizon_s / self.step_s) <= 200:
            raise ValueError('horizon_s: must be 2 to 200 prediction steps (horizon_s/step_s)')
