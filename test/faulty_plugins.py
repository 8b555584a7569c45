"""Plugins that break the controller contract, loaded as ``faulty_plugins:Name`` (tests only).

Each wraps the example plugin and spoils one thing of its output (or raises), so the loop's
output check and fault handling can be tested in the batch runner and in the node.
"""

from __future__ import annotations

from dataclasses import replace
import math

import numpy as np

from adp_tracker.controllers import ControlOutput
from adp_tracker.controllers.example_plugin import HeadingPursuit


class FourErrors(HeadingPursuit):
    """Returns 4 error entries instead of 7 (crashed the node's demo with IndexError)."""

    def step(self, t_s: float, q: np.ndarray, dt_s: float) -> ControlOutput:
        out = super().step(t_s, q, dt_s)
        return replace(out, errors=np.asarray(out.errors)[:4])


class NanSpeed(HeadingPursuit):
    """Returns a NaN speed from 1 s on."""

    def step(self, t_s: float, q: np.ndarray, dt_s: float) -> ControlOutput:
        out = super().step(t_s, q, dt_s)
        return replace(out, speed_m_s=math.nan) if t_s >= 1.0 else out


class Raises(HeadingPursuit):
    """Raises a KeyError (a bug, not a refusal) from 1 s on."""

    def step(self, t_s: float, q: np.ndarray, dt_s: float) -> ControlOutput:
        if t_s >= 1.0:
            raise KeyError('a bug in the plugin')
        return super().step(t_s, q, dt_s)


class NotAnOutput(HeadingPursuit):
    """Returns a tuple instead of a ControlOutput."""

    def step(self, t_s: float, q: np.ndarray, dt_s: float) -> ControlOutput:
        out = super().step(t_s, q, dt_s)
        return (out.speed_m_s, out.steer_rate_rad_s)  # type: ignore[return-value]


class UnknownStatus(HeadingPursuit):
    """Returns a status no one knows."""

    def step(self, t_s: float, q: np.ndarray, dt_s: float) -> ControlOutput:
        return replace(super().step(t_s, q, dt_s), status='happy')
