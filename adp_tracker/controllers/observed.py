"""The slip observer and its crab feed-forward for any controller that wants them (ROS-free).

:class:`ObservedController` adds to :class:`~adp_tracker.controllers.base.ControllerBase` the
same :class:`~adp_tracker.controllers.slip_observer.SlipObserver` ``robust_adp`` uses
(configured by ``robust.*``), fed with the odometry every step and with the command actually
applied. Without the observer (``slip_compensation='none'``) every hook is a no-op and
:func:`crab_feed_forward` gives the plain reference (v_d, ψ = 0, δ = atan(L·κ)).

Crab feed-forward under a body-frame velocity slip (d_fwd, d_left): the body velocity
(v_x, d_left) of magnitude v_d along the path, v_x = sqrt(v_d² − d_left²) (at least 0.2·v_d),
crab angle ψ_ff = −atan2(d_left, v_x) of the body relative to the path, steering
δ_ff = atan(L·κ·|V|/v_x) and, in a turn, v_x ≥ |κ·d_left| / sqrt(tan²(δ_m)/L² − κ²) so that
the turn stays within the steering margin (the robust formulation's feed-forward).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import TYPE_CHECKING

from adp_tracker.controllers.api import FloatArray
from adp_tracker.controllers.base import ControllerBase
from adp_tracker.controllers.config import ControllerConfig
from adp_tracker.controllers.slip_observer import SlipObserver

if TYPE_CHECKING:
    from adp_tracker.path import ReferencePath

__all__ = ['CrabFeedForward', 'ObservedController', 'crab_feed_forward']

_PSI_MAX_RAD = 1.3          # largest crab angle asked for (~75 deg), as robust_adp
_TURN_STEER_MAX_RAD = 1.5   # the turn-speed floor never assumes more steering than this


@dataclass(frozen=True, slots=True)
class CrabFeedForward:
    """What holding the path needs under the estimated slip.

    ``speed_m_s``: forward speed command (forward slip removed) [m/s]; ``crab_rad``: body
    heading relative to the path tangent [rad]; ``steer_rad`` [rad]; ``steer_rate_rad_s``:
    the reference steering rate less the steering-rate slip [rad/s]; ``speed_floor_m_s``:
    the slowest command that still makes the turn (-inf: no floor).
    """

    speed_m_s: float
    crab_rad: float
    steer_rad: float
    steer_rate_rad_s: float
    speed_floor_m_s: float = -math.inf


def crab_feed_forward(speed_m_s: float, curvature_1_m: float, steer_rate_rad_s: float,
                      wheelbase_m: float, turn_tan_max_1_m: float,
                      observer: SlipObserver | None) -> CrabFeedForward:
    """The feed-forward for reference speed v_d [m/s], curvature κ [1/m], rate δ̇_d [rad/s].

    ``turn_tan_max_1_m`` is tan(δ_margin)/L, the largest yaw rate per speed a turn may use;
    ``observer`` None (or no slip estimated yet) gives the plain reference.
    """
    v_d, kappa = speed_m_s, curvature_1_m
    if observer is None:
        return CrabFeedForward(v_d, 0.0, math.atan(wheelbase_m * kappa), steer_rate_rad_s)
    d_fwd, d_left = observer.slip_forward_m_s, observer.slip_left_m_s
    rate = steer_rate_rad_s - observer.slip_steer_rate_rad_s
    vx = math.sqrt(max(v_d * v_d - d_left * d_left, 0.04 * v_d * v_d))
    floor = -math.inf
    if v_d > 0.0 and kappa != 0.0 and d_left != 0.0:
        den = turn_tan_max_1_m * turn_tan_max_1_m - kappa * kappa
        if den > 0.0:
            floor = abs(kappa * d_left) / math.sqrt(den)
            vx = max(vx, floor)
    if v_d <= 0.0:
        return CrabFeedForward(0.0, 0.0, math.atan(wheelbase_m * kappa), rate, floor - d_fwd)
    crab = min(max(-math.atan2(d_left, vx), -_PSI_MAX_RAD), _PSI_MAX_RAD)
    steer = math.atan(wheelbase_m * kappa * math.hypot(vx, d_left) / vx)
    return CrabFeedForward(vx - d_fwd, crab, steer, rate, floor - d_fwd)


class ObservedController(ControllerBase):
    """ControllerBase plus the slip observer (``observer``, None when not used).

    A subclass calls :meth:`_applied` with the command it returns, and
    :meth:`_feed_forward` for the crab feed-forward.
    """

    def __init__(self, config: ControllerConfig, slip_compensation: str) -> None:
        super().__init__(config)
        model = config.model
        self._limits = model.limits
        self._wheelbase_m = model.wheelbase_m
        self.observer: SlipObserver | None = (
            SlipObserver(config.robust, model.limits.steer_rate_max_rad_s,
                         odometry=config.estimator)
            if slip_compensation == 'observer' else None)
        turn_steer_rad = min(config.robust.turn_steer_margin * model.limits.steer_max_rad,
                             _TURN_STEER_MAX_RAD)
        self._turn_tan_max_1_m = math.tan(turn_steer_rad) / model.wheelbase_m
        self._moving_ff: CrabFeedForward | None = None

    @property
    def slip_forward_m_s(self) -> float:
        """Estimated forward velocity slip (body frame) [m/s]; 0 without the observer."""
        return 0.0 if self.observer is None else self.observer.slip_forward_m_s

    @property
    def slip_left_m_s(self) -> float:
        """Estimated leftward velocity slip (body frame) [m/s]; 0 without the observer."""
        return 0.0 if self.observer is None else self.observer.slip_left_m_s

    @property
    def slip_steer_rate_rad_s(self) -> float:
        """Estimated steering-rate disturbance [rad/s]; 0 without the observer."""
        return 0.0 if self.observer is None else self.observer.slip_steer_rate_rad_s

    def command_applied(self, speed_m_s: float, steer_rate_rad_s: float) -> None:
        """Tell the observer the command actually sent (non-finite values are ignored)."""
        super().command_applied(speed_m_s, steer_rate_rad_s)
        if self.observer is not None:
            self.observer.command_applied(speed_m_s, steer_rate_rad_s)

    def _applied(self, speed_m_s: float, steer_rate_rad_s: float) -> None:
        """The command this step returns: the observer predicts with it."""
        if self.observer is not None:
            self.observer.last_speed_m_s = speed_m_s
            self.observer.last_steer_rate_rad_s = steer_rate_rad_s

    def _feed_forward(self, speed_m_s: float, curvature_1_m: float,
                      steer_rate_rad_s: float = 0.0) -> CrabFeedForward:
        """:func:`crab_feed_forward` with this controller's model and observer."""
        return crab_feed_forward(speed_m_s, curvature_1_m, steer_rate_rad_s, self._wheelbase_m,
                                 self._turn_tan_max_1_m, self.observer)

    def _schedule_speed(self, ref_speed_m_s: float, curvature_1_m: float, along_m: float,
                        speed_gain_1_s: float, steer_rate_rad_s: float = 0.0
                        ) -> tuple[CrabFeedForward, float]:
        """The feed-forward and the speed v = v_ff − k_v·e_along (at least the turn's floor).

        ``along_m``: the along-track error (negative: behind the schedule) [m]. Where the
        schedule stands (v_d = 0: the path's end, a hold) and the robot has not arrived
        (farther behind than ``finish.tolerance_m``) the feed-forward is the schedule's last
        moving step's, speed and crab: the robot closes its lag as it drove.
        """
        crab = self._feed_forward(ref_speed_m_s, curvature_1_m, steer_rate_rad_s)
        moving = self._moving_ff
        if ref_speed_m_s > 0.0:
            self._moving_ff = crab
        elif moving is not None and -along_m > self.config.finish.tolerance_m:
            held = replace(moving, steer_rate_rad_s=crab.steer_rate_rad_s)
            return held, max(held.speed_m_s, held.speed_floor_m_s)
        return crab, max(crab.speed_m_s - speed_gain_1_s * along_m, crab.speed_floor_m_s)

    def _observe(self, q: FloatArray, dt_s: float) -> None:
        # the observer is a filter of the odometry itself: it takes the measurement (on the
        # estimator's pose its own lag would add to the estimator's)
        if self.observer is not None:
            x, y, theta, delta = self._measured.tolist()
            self.observer.update(x, y, theta, delta, dt_s)

    def _on_finished(self) -> None:
        self._applied(0.0, 0.0)

    def set_path(self, path: ReferencePath) -> None:
        """Track ``path`` from now on (the last moving feed-forward was another path's)."""
        super().set_path(path)
        self._moving_ff = None

    def _reset_state(self) -> None:
        self._moving_ff = None
        if self.observer is not None:
            self.observer.reset()
