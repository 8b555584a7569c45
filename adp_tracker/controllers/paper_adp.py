"""``paper_adp``: the paper's formulation (Eq. 25–29) literally (ROS-free).

World-frame error e = q − q_d(t) (heading wrapped), g(e) = J(q) (Eq. 1), f = −q̇_d,
Û = −½R⁻¹J(q)ᵀ∇φᵀŴ with no feed-forward, the Eq. 29 parameters, learning online every step;
no actuator limits unless ``paper.apply_limits``. See docs/controller.md.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from adp_tracker.controllers.adp_base import AdpController, critic_config, initial_filters
from adp_tracker.controllers.api import FloatArray
from adp_tracker.controllers.config import ControllerConfig
from adp_tracker.controllers.critic import Critic
from adp_tracker.core.vehicle import ActuatorLimits

if TYPE_CHECKING:
    from adp_tracker.path import Projection, ReferenceSample

__all__ = ['PAPER_Q_DIAG', 'PAPER_R_DIAG', 'PAPER_W0', 'PaperAdpController']

#: Eq. 29's Ŵ(0) = 19·[1,1,1,1,1,1,5,1,5] has 9 entries for 10 basis terms; the missing one is
#: taken as a 1 among the off-diagonal terms, giving 19·[1,1,1,1,1,1,1,5,1,5] (w_e3e3 = w_e4e4
#: = 95): the only reading with a positive definite V̂ whose large entries sit where the
#: paper's converged weights are large (w_e3e3 = 51.3, w_e4e4 = 93). See docs/controller.md.
PAPER_W0: tuple[float, ...] = tuple(19.0 * np.array([1, 1, 1, 1, 1, 1, 1, 5, 1, 5], dtype=float))
PAPER_Q_DIAG = (1.0, 1.0, 1.0, 1.0)
PAPER_R_DIAG = (0.01, 0.01)


class PaperAdpController(AdpController):
    """The paper's formulation (Eq. 25–29): world-frame errors, g = J(q), f = −q̇_d."""

    def __init__(self, config: ControllerConfig | None = None) -> None:
        config = config or ControllerConfig(controller='paper_adp')
        settings = config.critic
        e0, o0 = initial_filters(settings.filter_init, paper_by_default=True)
        critic = Critic(critic_config(settings, PAPER_Q_DIAG, PAPER_R_DIAG),
                        np.array(settings.w0 or PAPER_W0), e0, o0)
        super().__init__(config, critic)
        self._limits = config.model.limits if config.paper.apply_limits else ActuatorLimits()
        self._wheelbase_m = config.model.wheelbase_m
        self._g = np.zeros((4, 2))   # J(q) (Eq. 1)
        self._g[3, 1] = 1.0
        self._e = np.zeros(4)

    def _command(self, t_s: float, q: FloatArray, dt_s: float, ref: ReferenceSample,
                 proj: Projection, errors: FloatArray) -> tuple[float, float, bool]:
        """Eq. 28 command for state ``q``; one adaptive-law step of ``dt_s``."""
        e = self._e
        e[:] = errors[:4]
        g = self._g
        theta, delta = q[2], q[3]
        g[0, 0] = math.cos(theta)
        g[1, 0] = math.sin(theta)
        g[2, 0] = math.tan(delta) / self._wheelbase_m
        u = self.critic.control(e, g)
        v_cmd, rate_cmd = float(u[0]), float(u[1])
        if not (math.isfinite(v_cmd) and math.isfinite(rate_cmd)):
            v_cmd, rate_cmd = 0.0, 0.0
        v, rate, saturated = self._limits.clip_command(v_cmd, rate_cmd, delta, dt_s)
        if self._adapting and dt_s > 0.0:
            u[0], u[1] = v, rate
            e_dot = g @ u - ref.q_dot      # f + g u with f = −q̇_d (Eq. 27)
            self.critic.update(e, e_dot, u, dt_s)
        return v, rate, saturated
