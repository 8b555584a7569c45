"""``robust_adp`` (default) and ``frozen_adp``: the path-frame ADP formulation (ROS-free).

Path-frame errors [along-track, cross-track, heading relative to the (crab) reference heading,
steering relative to the feed-forward], reference feed-forward, actuator limits, the critic
warm-started from the discounted Riccati solution of the linearized error model and adapted
by the paper's law every step, an online slip estimate (:class:`SlipObserver`) that sets the
crab and speed the robot needs under slip, and the preview of the path ahead
(:class:`PathPreview`: the critic over the error and the reference exosystem). ``frozen_adp``
is the same with adaptation off (the ablation). See docs/controller.md.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from adp_tracker.controllers.adp_base import (
    N_ERRORS,
    AdpController,
    critic_config,
    initial_filters,
)
from adp_tracker.controllers.api import FloatArray
from adp_tracker.controllers.config import ControllerConfig
from adp_tracker.controllers.critic import Critic
from adp_tracker.controllers.experience import ModelExperience
from adp_tracker.controllers.learning import (
    CONVERGENCE_LABELS,
    MeasuredLearner,
    learning_settings,
)
from adp_tracker.controllers.learning_guard import LearningGuard, guard_settings
from adp_tracker.controllers.preview import (
    PathPreview,
    linearized_error_model,
    preview_settings,
)
from adp_tracker.controllers.slip_observer import SlipObserver
from adp_tracker.controllers.turn_margin import (
    headroom_share,
    slip_beyond_steering,
    speed_floor_m_s,
    turn_tan_max_1_m,
)
from adp_tracker.controllers.warm_start import (
    CRAB_MAX_RAD,
    ROBUST_Q_DIAG,
    ROBUST_R_DIAG,
    OperatingPoint,
    riccati_warm_start,
    speed_room_short,
    warm_start_weights,
)
from adp_tracker.core.angles import wrap_angle
from adp_tracker.core.scalar import clamp

if TYPE_CHECKING:
    from adp_tracker.path import Projection, ReferencePath, ReferenceSample

__all__ = ['ROBUST_Q_DIAG', 'ROBUST_R_DIAG', 'RobustAdpController', 'linearized_error_model',
           'riccati_warm_start']

_DENOM_MIN = 0.1        # floor of 1 − κ·e_c (the along-track rate's denominator)
_CATCH_UP_GAIN_1_S = 1.0   # how fast the robot closes an along-track lag, for the crab [1/s]
_CATCH_UP_DEADBAND_M = 0.25   # ... once it is this far behind the schedule [m]
_BEHIND_SPEED_SHARE = 0.4   # least speed behind a moving schedule, × its (docs: item 11)


class RobustAdpController(AdpController):
    """Path-frame ADP with feed-forward, limits, Riccati warm start and slip compensation.

    ``observer`` holds the slip estimate (also as ``slip_forward_m_s``, ``slip_left_m_s``,
    ``slip_steer_rate_rad_s``). Off the path or stalled, the approach manoeuvre drives.
    """

    uses_approach: ClassVar[bool] = True
    rounds_corners_for_slip: ClassVar[bool] = True

    def __init__(self, config: ControllerConfig | None = None) -> None:
        config = config or ControllerConfig()
        settings = config.critic
        e0, o0 = initial_filters(settings.filter_init, paper_by_default=False)
        w0 = warm_start_weights(config, ROBUST_Q_DIAG, ROBUST_R_DIAG)
        critic = Critic(critic_config(settings, ROBUST_Q_DIAG, ROBUST_R_DIAG,
                                      require_positive_definite=settings.require_positive_definite),
                        w0, e0, o0)
        super().__init__(config, critic)
        learning = learning_settings(config)
        #: the measured-residual law (learning.mode = 'measured'); None: the model's ė
        self.learner = (MeasuredLearner(learning, critic) if learning.mode == 'measured'
                        else None)
        #: the design model's simulated experience (learning.experience_rate_1_s; None: off)
        self.experience = (ModelExperience(critic.config.q_diag, critic.config.r_diag,
                                           critic.config.gamma, learning.experience_rate_1_s,
                                           learning.experience_interval_s)
                           if learning.experience_rate_1_s > 0.0 else None)
        #: judges the learned weights against the warm start (docs/controller.md)
        self.guard = LearningGuard(guard_settings(config), critic)
        #: where the warm start is linearized (path speed, crab)
        self.design = OperatingPoint(config, ROBUST_Q_DIAG, ROBUST_R_DIAG)
        self.design.keep(w0)
        model, robust = config.model, config.robust
        self._limits = model.limits
        self._wheelbase_m = model.wheelbase_m
        self._speed_max_m_s = model.limits.speed_max_m_s
        self._observing = robust.slip_compensation == 'observer'
        self._onset_from_estimator = getattr(robust, 'onset_from_estimator', True)
        self._crab_policy = robust.policy_input_matrix == 'crab'
        self._adapt_when_saturated = settings.adapt_when_saturated
        self._adapt_error_sq_max = settings.adapt_error_norm_max ** 2
        # in a turn under slip the feed-forward takes a share of the steering headroom, less
        # the farther the robot is off the path (turn_margin.headroom_share)
        self._headroom = (robust.turn_headroom_share, robust.turn_headroom_share_off_path,
                          robust.turn_headroom_off_path_m)
        self.observer = SlipObserver(robust, model.limits.steer_rate_max_rad_s,
                                     wheelbase_m=model.wheelbase_m,
                                     steer_max_rad=model.limits.steer_max_rad,
                                     frame=getattr(robust, 'slip_frame', 'body'),
                                     odometry=config.estimator)
        self._g = np.zeros((N_ERRORS, 2))
        self._g[3, 1] = 1.0
        self._e = np.zeros(N_ERRORS)
        self._e_dot = np.zeros(N_ERRORS)
        self._u = np.zeros(2)
        #: the path ahead (docs/controller.md, "Preview"): b of the augmented critic
        self.preview = PathPreview(preview_settings(config), critic.config.q_diag,
                                   critic.config.r_diag, critic.config.gamma,
                                   model.wheelbase_m)
        self._r_inv = 1.0 / np.asarray(critic.config.r_diag, dtype=float)
        self._du_preview = np.zeros(2)
        self._crab_rad = math.nan          # the crab angle of the last step [rad]
        self._crab_rate_rad_s = 0.0        # its rate, smoothed [rad/s] ...
        self._crab_rate_tau_s = preview_settings(config).crab_rate_smoothing_s   # ... over [s]
        self._moving: tuple[float, float, float, float] | None = None   # v, δ, ψ, floor ff
        self._steer_tan_max = (math.tan(min(model.limits.steer_max_rad, 1.5)))
        self._steer_rate_max_rad_s = model.limits.steer_rate_max_rad_s

    # --- slip estimate ----------------------------------------------------------------
    @property
    def slip_forward_m_s(self) -> float:
        """Estimated forward velocity slip (body frame) [m/s]."""
        return self.observer.slip_forward_m_s

    @property
    def slip_left_m_s(self) -> float:
        """Estimated leftward velocity slip (body frame) [m/s]."""
        return self.observer.slip_left_m_s

    @property
    def slip_steer_rate_rad_s(self) -> float:
        """Estimated steering-rate disturbance [rad/s]."""
        return self.observer.slip_steer_rate_rad_s

    def command_applied(self, speed_m_s: float, steer_rate_rad_s: float) -> None:
        """Tell the slip observer the command actually sent when it is not the last output.

        E.g. the node publishes zero on stale odometry; without this the observer would read
        the difference as slip. Non-finite values are ignored.
        """
        self.observer.command_applied(speed_m_s, steer_rate_rad_s)

    def _reset_state(self) -> None:
        self._rebase(self.design.restart())   # the design at no crab, as a fresh start's
        super()._reset_state()
        self.observer.reset()
        self.guard.reset()
        if self.experience is not None:
            self.experience.restart()
        self._du_preview.fill(0.0)
        self._crab_rad, self._crab_rate_rad_s = math.nan, 0.0
        self._moving, self.slip_limit = None, ''

    def set_path(self, path: ReferencePath) -> None:
        """Track ``path`` from now on; the preview reads the path the controller tracks.

        With ``robust.design_speed_from_path`` the Riccati warm start is re-designed at the
        path's top sustained speed (:class:`OperatingPoint`); what was learned stays on it.
        """
        super().set_path(path)
        self._moving = None
        self.preview.set_path(self._path)
        self._rebase(self.design.for_path(path))

    def _rebase(self, w0: FloatArray | None) -> None:
        """A new warm start (None: none); what was learned stays on it, as the checkpoint."""
        if w0 is not None:
            self.guard.rebase(self.critic.rebase_warm_start(w0))

    def _path_swapped(self) -> None:
        self.preview.set_path(self._path)

    def _observe(self, q: FloatArray, dt_s: float) -> None:
        """The slip observer's step; during a slip change the estimator's lateral slip.

        While the pose estimator detects a slip change (a slip onset), the observer takes its
        faster lateral slip estimate (``robust.onset_from_estimator``), which the crab needs
        at once; the forward slip stays the observer's (the estimator's absorbs the drive's
        own errors, a speed lag among them, which are no slip).
        """
        if self._observing:
            x, y, theta, delta = q.tolist()
            observer = self.observer
            observer.update(x, y, theta, delta, dt_s)
            est = self.estimator
            if self._onset_from_estimator and est is not None and est.detecting_slip_change:
                observer.adopt_velocity_slip(observer.slip_forward_m_s, est.slip_left_m_s)

    def _on_finished(self) -> None:
        self.observer.last_speed_m_s = self.observer.last_steer_rate_rad_s = 0.0

    # --- the step, stage by stage -----------------------------------------------------
    def _command(self, t_s: float, q: FloatArray, dt_s: float, ref: ReferenceSample,
                 proj: Projection, errors: FloatArray) -> tuple[float, float, bool]:
        """Feed-forward, path-frame errors, policy, limits, then one adaptive-law step."""
        x, y, theta, delta = q.tolist()
        kappa = proj.curvature_1_m
        observer = self.observer
        d_fwd, d_left = observer.slip_forward_m_s, observer.slip_left_m_s
        v_ff, rate_ff, delta_ff, psi_ff, v_floor = self._feed_forward(
            ref, kappa, d_fwd, d_left, errors.item(5), proj.cross_track_m)
        self.slip_limit = slip_beyond_steering(
            ref.speed_m_s, kappa, d_left, observer.slip_curvature_1_m,
            observer.slip_steer_rate_rad_s, self._steer_tan_max, self._steer_rate_max_rad_s,
            self._wheelbase_m, CRAB_MAX_RAD)
        if self.design.follows_crab:   # no crab design where the speed has no room (last e_s)
            short = speed_room_short(self.critic.weights.item(0) * self._r_inv.item(0)
                                     * self._e.item(0), v_ff, v_floor, self._speed_max_m_s)
            self._rebase(self.design.follow_crab(psi_ff, v_ff + d_fwd, v_floor >= v_ff or short,
                                                 dt_s, d_left, observer.slip_curvature_1_m))
        psi, denom = self._path_frame_errors(x, y, theta, delta, proj, ref.s_m, psi_ff,
                                             delta_ff)
        cos_psi, sin_psi, tan_delta = math.cos(psi), math.sin(psi), math.tan(delta)
        self._input_matrix(cos_psi, sin_psi, denom, tan_delta, kappa)
        self._preview_input(proj.s_m, ref.speed_m_s, kappa, psi_ff, dt_s)
        creep = (_BEHIND_SPEED_SHARE * ref.speed_m_s if self._e.item(0) < 0.0
                 and ref.speed_m_s > 0.0 else v_floor)   # behind a moving schedule
        v_cmd, rate_cmd = self._policy(v_ff, rate_ff, creep if creep > v_floor else v_floor)
        v, rate, saturated = self._limits.clip_command(v_cmd, rate_cmd, delta, dt_s)
        observer.last_speed_m_s, observer.last_steer_rate_rad_s = v, rate
        if (self._adapting and dt_s > 0.0 and (self._adapt_when_saturated or not saturated)
                and self._error_within_adaptation_set()):
            self._learn(v - v_ff, rate - rate_ff, v + d_fwd, d_left, cos_psi, sin_psi, denom,
                        tan_delta, kappa, ref.speed_m_s, dt_s)
        else:
            self.guard.interrupt()
        return v, rate, saturated

    def _feed_forward(self, ref: ReferenceSample, kappa: float, d_fwd: float, d_left: float,
                      along_m: float, cross_m: float) -> tuple[float, float, float, float, float]:
        """Stage 1, the reference feed-forward under the estimated slip (d_fwd, d_left).

        Crab: a body velocity (vx, d_left) of magnitude v_d along the path; in a turn under
        slip vx at least the floor of :func:`speed_floor_m_s` (the steering the turn may
        take derived from κ, δmax and the distance to the path ``cross_m`` [m]), faster
        than the schedule if need be; the steering tan δ = L·(κ·V/vx − c) with the yaw
        slip c. Behind the schedule the crab is set for the faster catching-up speed. Where
        the schedule stands (the path's end, a hold) and the robot is not there yet
        (``finish.tolerance_m``) it is the last moving step's.
        Returns the speed [m/s], steering rate [rad/s], steering angle [rad], crab angle
        [rad] and the lowest speed that still makes the turn [m/s] (-inf: no floor).
        """
        v_d = ref.speed_m_s
        vx_sq = v_d * v_d - d_left * d_left
        floor_sq = 0.04 * v_d * v_d
        vx_ff = math.sqrt(floor_sq if floor_sq > vx_sq else vx_sq)
        vx_floor = -math.inf
        if v_d > 0.0 and kappa != 0.0 and d_left != 0.0:
            tan_1_m = turn_tan_max_1_m(kappa, self._limits.steer_max_rad, self._wheelbase_m,
                                       headroom_share(cross_m, *self._headroom))
            vx_floor = speed_floor_m_s(kappa, d_left, self.observer.slip_curvature_1_m, tan_1_m)
            if vx_floor > vx_ff:
                vx_ff = vx_floor
        rate_ff = ref.q_dot.item(3) - self.observer.slip_steer_rate_rad_s
        if v_d > 0.0:
            # behind the schedule the robot catches up faster (about v_d − e_s/s, as the warm
            # start's along-track gain): the crab for that speed, the slip velocity turns a
            # faster velocity over ground less
            vx = vx_ff
            lag = -along_m - _CATCH_UP_DEADBAND_M
            if lag > 0.0:
                v_up = v_d + _CATCH_UP_GAIN_1_S * lag
                top = self._speed_max_m_s + d_fwd
                if top < v_up:
                    v_up = top
                up_sq = v_up * v_up - d_left * d_left
                vx_up = math.sqrt(0.0 if 0.0 > up_sq else up_sq)
                # ... but not above what it drives (the loop's catch-up cap, the acceleration)
                vx_up = min(vx_up, self.observer.last_speed_m_s + d_fwd)
                if vx_up > vx:
                    vx = vx_up
            v_path = math.sqrt(vx * vx + d_left * d_left)
            psi_ff = clamp(-math.atan2(d_left, vx), -CRAB_MAX_RAD, CRAB_MAX_RAD)
            delta_ff = math.atan(self._wheelbase_m * (kappa * v_path / vx
                                                      - self.observer.slip_curvature_1_m))
            self._moving = (vx_ff - d_fwd, delta_ff, psi_ff, vx_floor - d_fwd)
            return vx_ff - d_fwd, rate_ff, delta_ff, psi_ff, vx_floor - d_fwd
        if self._moving is not None and -along_m > self.config.finish.tolerance_m:   # stands,
            v_ff, delta_ff, psi_ff, v_floor = self._moving   # not there yet: as it drove
            return v_ff, rate_ff, delta_ff, psi_ff, v_floor
        return 0.0, rate_ff, ref.q.item(3), 0.0, vx_floor - d_fwd

    def _path_frame_errors(self, x: float, y: float, theta: float, delta: float,
                           proj: Projection, ref_s_m: float, psi_ff: float, delta_ff: float
                           ) -> tuple[float, float]:
        """Stage 2, e = [along, cross, heading − crab, steering − feed-forward] into ``_e``.

        Returns the heading relative to the path ψ [rad] and the along-track rate's
        denominator 1 − κ·e_c (floored).
        """
        hp = proj.heading_rad
        ch, sh = math.cos(hp), math.sin(hp)
        dx, dy = x - proj.x_m, y - proj.y_m
        psi = wrap_angle(theta - hp)
        e_cross = -sh * dx + ch * dy
        e = self._e
        e[0] = proj.s_m + ch * dx + sh * dy - ref_s_m
        e[1] = e_cross
        e[2] = wrap_angle(psi - psi_ff)
        e[3] = delta - delta_ff
        denom = 1.0 - proj.curvature_1_m * e_cross
        return psi, (_DENOM_MIN if _DENOM_MIN > denom else denom)

    def _input_matrix(self, cos_psi: float, sin_psi: float, denom: float, tan_delta: float,
                      kappa: float) -> None:
        """Stage 3, g(e) of the policy into ``_g``: at ψ ('exact') or at e_ψ ('crab')."""
        if self._crab_policy:
            cos_psi, sin_psi = math.cos(self._e[2]), math.sin(self._e[2])
        g = self._g
        g[0, 0] = cos_psi / denom
        g[1, 0] = sin_psi
        g[2, 0] = tan_delta / self._wheelbase_m - kappa * cos_psi / denom

    def _preview_input(self, s_m: float, speed_m_s: float, kappa: float, crab_rad: float,
                       dt_s: float) -> None:
        """Stage 3b, the augmented critic's preview input −R⁻¹Bᵀb into ``_du_preview``.

        κ₀, what the feed-forward holds now, is the path's curvature ``kappa`` here within
        the steering limit (the crab's share of the feed-forward is no change of the path).
        The crab angle's rate (``preview.crab_rate_smoothing_s``) is the heading reference's
        change the slip estimate is still making (docs/controller.md, "Preview", slip onsets).
        """
        du = self._du_preview
        if not self.preview.enabled:
            self.preview.path_active = False
            return
        rate = 0.0
        if dt_s > 0.0 and math.isfinite(self._crab_rad):
            alpha = dt_s / self._crab_rate_tau_s
            if 1.0 < alpha:
                alpha = 1.0
            rate = self._crab_rate_rad_s + alpha * ((crab_rad - self._crab_rad) / dt_s
                                                    - self._crab_rate_rad_s)
        self._crab_rad = crab_rad
        self._crab_rate_rad_s = rate if math.isfinite(rate) else 0.0
        k_max = self._steer_tan_max / self._wheelbase_m
        kappa0 = kappa if abs(kappa) <= k_max else math.copysign(k_max, kappa)
        b = self.preview.term(s_m, speed_m_s, kappa0, self._crab_rate_rad_s,
                              self.observer.bandwidth_rad_s)
        # the augmented Riccati solution's input −R⁻¹Bᵀb: B of the linear model, the
        # steering rate only (b has no along-track part)
        du[0] = 0.0
        du[1] = -self._r_inv.item(1) * b.item(3)
        if not (math.isfinite(du.item(0)) and math.isfinite(du.item(1))):
            du.fill(0.0)

    def _policy(self, v_ff: float, rate_ff: float, v_floor: float) -> tuple[float, float]:
        """Stage 4, feed-forward + Û over the augmented critic; the speed ≥ ``v_floor`` [m/s]."""
        du = self.critic.control(self._e, self._g)
        v_cmd = v_ff + float(du[0]) + float(self._du_preview[0])
        rate_cmd = rate_ff + float(du[1]) + float(self._du_preview[1])
        if not (math.isfinite(v_cmd) and math.isfinite(rate_cmd)):
            v_cmd, rate_cmd = v_ff, rate_ff
        return (v_floor if v_floor > v_cmd else v_cmd), rate_cmd

    def _error_within_adaptation_set(self) -> bool:
        """‖e‖ ≤ critic.adapt_error_norm_max (the compact set Ω; always with the default inf)."""
        limit = self._adapt_error_sq_max
        return limit == math.inf or float(np.dot(self._e, self._e)) <= limit

    def _learn(self, du_speed: float, du_rate: float, vx: float, d_left: float,
               cos_psi: float, sin_psi: float, denom: float, tan_delta: float, kappa: float,
               v_d: float, dt_s: float) -> None:
        """Stage 6, one adaptive-law step of the augmented critic's e-block Ŵ.

        The e-block of the augmented Riccati equation is the original one (docs/controller.md,
        "Preview"), so the law fits Ŵ to the sample without the preview input u_p:
        (e, ė − B·u_p, u − u_p). learning.mode 'model' (ė from the model): every step;
        'measured' (:class:`MeasuredLearner`, the residual from the observed error increment):
        only while the path ahead is as here (the increment holds the anticipation's effect).
        ``vx`` is the forward speed over ground (command + forward slip) [m/s].
        """
        guard = self.guard
        if self.preview.path_active and self.learner is not None:
            self.learner.interrupt()
            guard.interrupt()
            return
        du_rate -= self._du_preview.item(1)
        u = self._u
        u[0] = du_speed
        u[1] = du_rate
        reverts = guard.n_reverts
        # B = target(e, u): the guard's cost and the law's target alike (the weights' revert
        # in between does not change it)
        cost = self.critic.target(self._e, u) if self.learner is None else None
        guard.sample(self._e, u, dt_s, cost)
        if self.learner is not None and guard.n_reverts != reverts:
            self.learner.forget()          # its memory would pull the weights back
        if not guard.allows:
            if self.learner is not None:
                self.learner.interrupt()
            return
        if self.learner is not None:
            self.learner.sample(self._e, u, dt_s, self.n_steps, kappa)
            self._experience_step(dt_s)
            return
        s_dot = (vx * cos_psi - d_left * sin_psi) / denom
        e_dot = self._e_dot
        e_dot[0] = s_dot - v_d
        e_dot[1] = vx * sin_psi + d_left * cos_psi
        e_dot[2] = vx * (tan_delta / self._wheelbase_m + self.observer.slip_curvature_1_m) \
            - kappa * s_dot
        e_dot[3] = du_rate        # the preview's share taken out above
        self.critic.update(self._e, e_dot, u, dt_s, cost)
        self._experience_step(dt_s)

    def _experience_step(self, dt_s: float) -> None:
        """The weights toward their policy's value on the design model, when due."""
        experience = self.experience
        if experience is not None and experience.due(dt_s):
            w = experience.relax_due(self.critic.weights, *self.design.model())
            if w is not None:
                self.critic.accept_weights(w)

    def convergence(self) -> tuple[tuple[str, ...], tuple[float, ...]]:
        """(labels, values) of the learning's convergence (``critic_convergence`` topic).

        See :meth:`MeasuredLearner.convergence` (with learning.mode 'model' only its counters
        are meaningful, the rest nan), then the learning guard's
        (:meth:`LearningGuard.convergence`).
        """
        if self.learner is not None:
            values = self.learner.convergence()[1]
        else:
            nan = float('nan')
            values = (nan, nan, nan, nan, float(self.critic.n_rejected),
                      float(self.critic.n_resets), nan)
        return CONVERGENCE_LABELS, values + self.guard.convergence()
