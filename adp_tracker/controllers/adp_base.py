"""What the two ADP formulations share: the critic, its configuration, adaptation on/off."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from adp_tracker.controllers.api import FloatArray
from adp_tracker.controllers.base import ControllerBase
from adp_tracker.controllers.config import ControllerConfig, CriticSettings
from adp_tracker.controllers.critic import Critic, CriticConfig, weight_labels

__all__ = ['N_ERRORS', 'AdpController', 'critic_config', 'initial_filters']

#: the ADP error vector has 4 entries, the critic 10 weights
N_ERRORS = 4


def critic_config(settings: CriticSettings, q_default: tuple[float, ...],
                  r_default: tuple[float, ...], *,
                  require_positive_definite: bool = False) -> CriticConfig:
    """The critic's configuration from the ``critic`` section, with the formulation's Q, R."""
    return CriticConfig(
        gamma=settings.gamma, attenuation=settings.attenuation or None, eta=settings.eta,
        xi=settings.xi, q_diag=settings.q_diag or q_default, r_diag=settings.r_diag or r_default,
        bound_mode=settings.bound_mode, bound_coeff=settings.bound_coeff,
        weight_norm_max=settings.weight_norm_max, normalization=settings.normalization,
        normalization_floor_m=settings.normalization_floor_m,
        require_positive_definite=require_positive_definite)


def initial_filters(filter_init: str, paper_by_default: bool
                    ) -> tuple[FloatArray | None, FloatArray | None]:
    """E(0), O(0): I and 1 for 'paper' (Eq. 29; 'default' too if ``paper_by_default``), else 0."""
    n_weights = N_ERRORS * (N_ERRORS + 1) // 2
    if filter_init == 'paper' or (filter_init == 'default' and paper_by_default):
        return np.eye(n_weights), np.ones(n_weights)
    return None, None


class AdpController(ControllerBase):
    """A controller with a critic: weights in the output, adaptation that can be frozen.

    No approach manoeuvre unless the formulation asks for it (``paper_adp`` stays literal).
    """

    uses_approach: ClassVar[bool] = False

    def __init__(self, config: ControllerConfig, critic: Critic) -> None:
        super().__init__(config)
        self.critic = critic
        self.weight_labels = weight_labels(N_ERRORS)
        self._adapting = config.critic.adaptation_enabled and config.controller != 'frozen_adp'

    def set_adaptation(self, enabled: bool) -> None:
        """Freeze (False) or resume (True) online learning of the critic."""
        self._adapting = bool(enabled)

    @property
    def adapting(self) -> bool:
        """Whether the critic learns at each step."""
        return self._adapting

    @property
    def weights(self) -> FloatArray:
        """Current critic weights (a copy)."""
        return self.critic.weights.copy()

    @property
    def n_weight_resets(self) -> int:
        """Safety resets of the critic weights so far (non-finite or norm > weight_norm_max)."""
        return self.critic.n_resets

    @property
    def n_rejected_updates(self) -> int:
        """Critic updates skipped because V̂ would not be positive definite (robust only)."""
        return self.critic.n_rejected

    @property
    def last_reset_reason(self) -> str:
        """Why the weights were last reset ('' if never)."""
        return self.critic.last_reset_reason

    def _reset_state(self) -> None:
        self.critic.reset()
