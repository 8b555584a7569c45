"""The robust critic's warm starts (``critic.warm_start``), ROS-free.

'riccati': the discounted LQR of the linearized path-frame error model at the design speed
and the controller's wheelbase; 'scaled': that times ``critic.warm_start_scale`` (a poor
start: 0.5, 0.2); 'wrong_model': the Riccati solution of another robot
(``critic.warm_start_design_speed_m_s``, ``critic.warm_start_wheelbase_m``: a critic designed
for the wrong machine); 'zero'; 'identity' (V̂ = ‖e‖²). An explicit ``critic.w0`` wins.

The design speed of 'riccati' and 'scaled' is the path's top sustained speed
(:func:`path_design_speed_m_s`, ``robust.design_speed_from_path``) once a path is known,
``robust.design_speed_m_s`` before (or always, with the option off).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg

from adp_tracker.controllers.api import FloatArray
from adp_tracker.controllers.critic import basis_size, weights_from_quadratic_form
from adp_tracker.controllers.lqr_design import riccati_fast
from adp_tracker.controllers.preview import linearized_error_model
from adp_tracker.core.scalar import clamp

if TYPE_CHECKING:
    from adp_tracker.controllers.config import ControllerConfig
    from adp_tracker.path.reference import ReferencePath

__all__ = ['CRAB_MAX_RAD', 'DESIGN_PERCENTILE', 'DESIGN_SPEED_QUANTUM_M_S', 'ROBUST_Q_DIAG',
           'ROBUST_R_DIAG', 'OperatingPoint', 'path_design_speed_m_s', 'riccati_warm_start',
           'riccati_weights', 'speed_designed', 'speed_room_short', 'warm_start_weights']

#: robust formulation defaults: errors [along m, cross m, heading rad, steering rad],
#: inputs [speed deviation m/s, steering-rate deviation rad/s]
ROBUST_Q_DIAG = (1.0, 20.0, 1.0, 0.1)
ROBUST_R_DIAG = (1.0, 0.5)

#: design speeds are rounded to this [m/s] (a path's speed noise re-solves nothing)
DESIGN_SPEED_QUANTUM_M_S = 0.01
#: the design speed is this percentile of the moving schedule speed over time (50: the median,
#: the rule before 2026-12-25, which designed for slow turns that take most of the time)
DESIGN_PERCENTILE = 95.0
_SPEED_SAMPLES = 2000      # schedule samples a path's design speed is taken from
_MOVING_M_S = 1e-3         # slower than this is a wait, not a speed [m/s]
#: the largest crab angle the slip feed-forward asks for (~75 deg) [rad]
CRAB_MAX_RAD = 1.3
_CRAB_STEP_RAD = 0.02      # the crab design's grid: a design per this much crab [rad]
_SOLVED_MAX = 1024         # crabbed designs kept (grid nodes x design speeds)
_LEVER_NODES = 4           # the lever's grid: design_crab_lever x 0, 1/4, ..., 1
_SHARE_FLOOR_M_S = 0.05    # a lateral slip below this counts less, by (|d| / it)² [m/s]
_SHARE_TAU_S = 5.0         # the slip's moments are followed over this [s]
_SPEED_HEADROOM_M_S = 0.05   # the speed acts across the path this far below the top speed


def riccati_weights(design_speed_m_s: float, wheelbase_m: float, q_diag: tuple[float, ...],
                    r_diag: tuple[float, ...], gamma_1_s: float, crab_rad: float = 0.0,
                    lever: float = 1.0, fast: bool = False) -> FloatArray:
    """Critic weights of the discounted LQR of the linearized error model.

    Straight path at ``design_speed_m_s``: ė_s = u₁, ė_c = v·e_ψ, ė_ψ = v/L·e_δ, ė_δ = u₂;
    crabbed by ``crab_rad`` (the speed's lever across the path ``lever``·sin ψ₀) as
    :func:`~adp_tracker.controllers.preview.linearized_error_model`.
    Discount γ enters as A − γ/2·I; P maps to W by W_ii = P_ii, W_ij = 2P_ij. ``fast``: by
    :func:`~adp_tracker.controllers.lqr_design.riccati_fast` (a design inside a step).
    """
    a_mat, b_mat = linearized_error_model(design_speed_m_s, wheelbase_m, crab_rad, lever)
    n = a_mat.shape[0]
    shifted = a_mat - 0.5 * gamma_1_s * np.eye(n)
    if fast:
        p = riccati_fast(shifted, b_mat, np.diag(q_diag), r_diag)
    else:
        p = np.asarray(scipy.linalg.solve_continuous_are(shifted, b_mat, np.diag(q_diag),
                                                         np.diag(r_diag)), dtype=float)
    return weights_from_quadratic_form(0.5 * (p + p.T))


def path_design_speed_m_s(path: ReferencePath,
                          percentile: float = DESIGN_PERCENTILE) -> float | None:
    """The fastest speed ``path``'s schedule keeps up [m/s]; None if it never moves.

    The ``percentile`` (:data:`DESIGN_PERCENTILE`, 95) of the schedule's speed over equal time
    steps while moving (waits left out), rounded to :data:`DESIGN_SPEED_QUANTUM_M_S`: rows at
    0.5 m/s with turns at 0.1 m/s are designed at 0.5 m/s even where the turns take most of
    the time. A critic designed slower than the robot drives is unstable there (the
    couplings v·e_ψ, v/L·e_δ outgrow its gains), one designed faster only a little stiff in
    the slow parts.
    """
    t0_s, t1_s = path.t_start_s, path.t_end_s
    if not (math.isfinite(t0_s) and math.isfinite(t1_s) and t1_s > t0_s):
        return None
    t_s = np.linspace(t0_s, t1_s, _SPEED_SAMPLES + 1)
    speed = np.diff(path.schedule_many(t_s)) / np.diff(t_s)
    moving = speed[speed > _MOVING_M_S]
    if moving.size == 0:
        return None
    quanta = round(float(np.percentile(moving, percentile)) / DESIGN_SPEED_QUANTUM_M_S)
    return round(max(quanta, 1) * DESIGN_SPEED_QUANTUM_M_S, 9)


def speed_designed(config: ControllerConfig) -> bool:
    """Whether the warm start depends on the design speed (riccati, scaled; no explicit w0)."""
    critic = config.critic
    return not critic.w0 and critic.warm_start in ('riccati', 'scaled')


def warm_start_weights(config: ControllerConfig, q_diag: tuple[float, ...],
                       r_diag: tuple[float, ...], design_speed_m_s: float | None = None,
                       crab_rad: float = 0.0, fast: bool = False,
                       lever: float | None = None) -> FloatArray:
    """Ŵ(0) of ``robust_adp`` by ``critic.warm_start`` (``critic.w0`` if given).

    ``design_speed_m_s``, ``crab_rad`` and ``lever``: the operating point of 'riccati' and
    'scaled' (default ``robust.design_speed_m_s``, no crab, ``robust.design_crab_lever``);
    ``fast``: as :func:`riccati_weights`.
    """
    critic = config.critic
    if critic.w0:
        return np.array(critic.w0, dtype=float)
    q = critic.q_diag or q_diag
    r = critic.r_diag or r_diag
    kind = critic.warm_start
    n = len(q)
    if kind == 'zero':
        return np.zeros(basis_size(n))
    if kind == 'identity':
        return weights_from_quadratic_form(np.eye(n))
    if kind == 'wrong_model':
        return riccati_weights(critic.warm_start_design_speed_m_s,
                               critic.warm_start_wheelbase_m, q, r, critic.gamma)
    speed = config.robust.design_speed_m_s if design_speed_m_s is None else design_speed_m_s
    w = riccati_weights(speed, config.model.wheelbase_m, q, r, critic.gamma, crab_rad,
                        config.robust.design_crab_lever if lever is None else lever, fast)
    return critic.warm_start_scale * w if kind == 'scaled' else w


def speed_room_short(along_speed_m_s: float, speed_ff_m_s: float, speed_floor_m_s: float,
                     speed_max_m_s: float) -> bool:
    """Whether the law's along-track speed correction exceeds the room its speed has.

    ``along_speed_m_s``: what the critic's along-track gain asks for the along-track error
    (> 0: slower, the robot is ahead); the room is from the feed-forward speed down to its
    floor (at least 0) or up to the top speed [m/s]. Beyond it the speed cannot act across
    the path as the crabbed design assumes (docs/controller.md, "The warm start at the crab").
    """
    if along_speed_m_s > 0.0:
        return along_speed_m_s > speed_ff_m_s - max(speed_floor_m_s, 0.0)
    return -along_speed_m_s > speed_max_m_s - speed_ff_m_s


class OperatingPoint:
    """Where ``robust_adp``'s Riccati warm start is linearized: path speed and crab angle.

    ``speed_m_s``: ``robust.design_speed_m_s``, then the path's top sustained speed
    (``robust.design_speed_from_path``, :meth:`for_path`); ``crab_rad``: 0, or the crab the
    slip feed-forward holds (``robust.design_for_crab``, :meth:`follow_crab`). Both answer the
    new warm start when the point moved (None when not); the caller rebases the critic on it.
    """

    def __init__(self, config: ControllerConfig, q_diag: tuple[float, ...],
                 r_diag: tuple[float, ...]) -> None:
        self.config = config
        self._q, self._r = q_diag, r_diag
        robust = config.robust
        designed = speed_designed(config)
        self.speed_m_s = robust.design_speed_m_s
        self.crab_rad = 0.0
        self.from_path = robust.design_speed_from_path and designed
        self._speed_from_path = robust.design_speed_from_path
        #: the speed the design model (:meth:`model`) is linearized at: the path's typical
        #: speed also where the warm start is no Riccati design (wrong_model, w0, ...) [m/s]
        self.model_speed_m_s = robust.design_speed_m_s
        #: the crab is followed (``robust.design_for_crab``): by the design model always, by
        #: the warm start where it is a Riccati design (:attr:`for_crab`)
        self.follows_crab = robust.design_for_crab
        self.for_crab = robust.design_for_crab and designed
        self._crab_rate_rad_s = robust.design_crab_rate_rad_s
        self._speed_max_m_s = config.model.limits.speed_max_m_s
        self._follow_rad = 0.0    # the rate-limited crab; the design is at its grid node
        self._lever = robust.design_crab_lever
        self._lever_from_slip = robust.design_lever_from_slip
        self._wheelbase_m = config.model.wheelbase_m
        #: the share of the lateral slip that is a slip angle (0: a slip velocity), followed
        self.angle_share = 0.0
        self._moments = [0.0, 0.0, 0.0]   # followed d_a·d, d², d_a² [m²/s²]
        self._lever_node = _LEVER_NODES   # the design's lever: design_crab_lever x node / 4
        self._solved: dict[tuple[float, int, int], FloatArray] = {}
        self._models: dict[tuple[float, float, int], tuple[FloatArray, FloatArray]] = {}

    @property
    def lever(self) -> float:
        """The speed's lever across the path the crabbed design assumes (× sin ψ₀)."""
        return self._lever_of(self._lever_node)

    def _lever_of(self, lever_node: int) -> float:
        """``design_crab_lever`` × ``lever_node`` / 4 (the lever's grid)."""
        return self._lever * lever_node / _LEVER_NODES

    def _lever_key(self, crabbed: bool) -> int:
        """The lever node of a design: no crab is one design at any lever (× sin ψ₀)."""
        return self._lever_node if crabbed else _LEVER_NODES

    def _key(self, speed_m_s: float, node: int) -> tuple[float, int, int]:
        """The design's key: speed, crab node, lever node (:meth:`_lever_key`)."""
        return speed_m_s, node, self._lever_key(node != 0)

    def _move_to(self, speed_m_s: float, crab_rad: float) -> FloatArray:
        """The point moved to (speed [m/s], crab [rad]); the warm start there.

        Crabbed designs are solved inside a step (``fast``), once per grid node and speed (the
        crab is a multiple of :data:`_CRAB_STEP_RAD`): a crab visited again costs none.
        """
        self.speed_m_s, self.crab_rad = speed_m_s, crab_rad
        if not self.for_crab:
            return warm_start_weights(self.config, self._q, self._r, speed_m_s, crab_rad)
        key = self._key(speed_m_s, round(crab_rad / _CRAB_STEP_RAD))
        w = self._solved.get(key)
        if w is None:
            self._make_room(1)
            w = self._solved[key] = self._solve(key)
        return w.copy()

    def _make_room(self, n: int) -> None:
        """Room for ``n`` more designs: those of other design speeds go first.

        One speed holds at most 1 + 130 × 5 designs (no crab is one at every lever), so the
        current speed's grid and its first design are never dropped for a new node.
        """
        if len(self._solved) + n > _SOLVED_MAX:
            speed = self.speed_m_s
            self._solved = {k: w for k, w in self._solved.items() if k[0] == speed}
            if len(self._solved) + n > _SOLVED_MAX:
                self._solved.clear()

    def _solve(self, key: tuple[float, int, int]) -> FloatArray:
        """The warm start of design ``key`` (no crab: by scipy, as the first design)."""
        return warm_start_weights(self.config, self._q, self._r, key[0], key[1] * _CRAB_STEP_RAD,
                                  fast=key[1] != 0, lever=self._lever_of(key[2]))

    def keep(self, w0: FloatArray) -> None:
        """``w0`` (k,) is the warm start at this point: a return to it costs no solution."""
        if self.for_crab:
            self._solved[self._key(self.speed_m_s, round(self.crab_rad / _CRAB_STEP_RAD))] = \
                w0.copy()

    def for_path(self, path: ReferencePath) -> FloatArray | None:
        """The warm start at ``path``'s design speed, if that is another one.

        Where the warm start follows the crab, every node of the crab grid at the design speed
        and the current lever is solved here, at the path's arrival (131 nodes, ~12 ms once
        per design speed), not in the steps that first reach one; another lever's nodes
        (:meth:`_follow_share`) are solved in the steps that reach them.
        """
        speed = path_design_speed_m_s(path) if self._speed_from_path else None
        w0 = None
        if speed is not None:
            self.model_speed_m_s = speed
            if self.from_path and speed != self.speed_m_s:
                w0 = self._move_to(speed, self.crab_rad)
        if self.for_crab:
            self._solve_grid()
        return w0

    def _solve_grid(self) -> None:
        """Solve each crab node at the design speed not solved yet (up to :data:`CRAB_MAX_RAD`)."""
        last = round(CRAB_MAX_RAD / _CRAB_STEP_RAD)
        keys = [self._key(self.speed_m_s, node) for node in range(-last, last + 1)]
        missing = [key for key in keys if key not in self._solved]
        self._make_room(len(missing))
        for key in missing:
            self._solved[key] = self._solve(key)

    def model(self) -> tuple[FloatArray, FloatArray]:
        """(A, B) of the linearized error model at this point (cached; do not modify).

        The same objects for the same point: a crab visited again is the same model to the
        learning's :class:`~adp_tracker.controllers.experience.ModelExperience` too.
        """
        key = (self.model_speed_m_s, self.crab_rad, self._lever_key(self.crab_rad != 0.0))
        model = self._models.get(key)
        if model is None:
            if len(self._models) >= _SOLVED_MAX:
                self._models.clear()
            model = self._models[key] = linearized_error_model(
                key[0], self.config.model.wheelbase_m, key[1], self._lever_of(key[2]))
        return model

    def restart(self) -> FloatArray | None:
        """Back to no crab (a reset); the warm start there if it moved (None otherwise)."""
        self._follow_rad = self.angle_share = 0.0
        self._moments = [0.0, 0.0, 0.0]
        self._lever_node = _LEVER_NODES
        if self.crab_rad == 0.0:
            return None
        if not self.for_crab:
            self.crab_rad = 0.0
            return None
        return self._move_to(self.speed_m_s, 0.0)

    def follow_crab(self, crab_rad: float, vx_m_s: float, floored: bool, dt_s: float,
                    slip_left_m_s: float = 0.0, slip_curvature_1_m: float = 0.0
                    ) -> FloatArray | None:
        """One period ``dt_s`` [s] toward the feed-forward's crab ``crab_rad`` [rad].

        The followed crab moves at most ``robust.design_crab_rate_rad_s`` fast, and back
        toward no crab while the speed cannot act across the path (``floored``: held at a
        turn's speed floor, or the body speed ``vx_m_s`` within :data:`_SPEED_HEADROOM_M_S` of
        the top speed): the crabbed design steers across the path with the speed too. The
        design takes the followed crab's node on a :data:`_CRAB_STEP_RAD` grid once it is a
        step away (0.75 of one: a crab on a node's edge does not flip the design). With
        ``robust.design_lever_from_slip`` the design's lever follows the share of the lateral
        slip ``slip_left_m_s`` [m/s] that the yaw slip ``slip_curvature_1_m`` [1/m] tells is
        a slip angle (:meth:`_follow_share`). Returns the new warm start where it is a
        Riccati design (None otherwise, or unmoved).
        """
        if floored or vx_m_s >= self._speed_max_m_s - _SPEED_HEADROOM_M_S:
            crab_rad = 0.0
        if not dt_s > 0.0 or not math.isfinite(crab_rad):
            return None
        step = self._crab_rate_rad_s * dt_s
        self._follow_rad += clamp(crab_rad - self._follow_rad, -step, step)
        lever_moved = self._lever_from_slip and self._follow_share(
            vx_m_s, slip_left_m_s, slip_curvature_1_m, dt_s) and self.crab_rad != 0.0
        node_rad = self.crab_rad
        if abs(self._follow_rad - self.crab_rad) >= 0.75 * _CRAB_STEP_RAD:
            node_rad = round(self._follow_rad / _CRAB_STEP_RAD) * _CRAB_STEP_RAD
        elif not lever_moved:
            return None
        if not self.for_crab:           # the design model follows; the warm start stays
            self.crab_rad = node_rad
            return None
        return self._move_to(self.speed_m_s, node_rad)

    def _follow_share(self, vx_m_s: float, slip_left_m_s: float, slip_curvature_1_m: float,
                      dt_s: float) -> bool:
        """One period toward the slip angle's share of the lateral slip; True: lever moved.

        A rear-axle slip angle β moves the robot sideways at d = v·tan β and turns it by
        −tan β / L per metre (the front wheels roll), so the yaw slip c makes a lateral slip
        d_a = −c·L·v_x of that kind. Its share of the estimated d is
        ⟨d_a·d⟩ / max(⟨d²⟩, ⟨d_a²⟩, floor²) within [0, 1], the moments ⟨·⟩ followed over
        :data:`_SHARE_TAU_S`: a yaw slip that swings against the lateral one (a speed lag's
        onset transient) averages out, one larger than the lateral slip's is another error (a
        steering gain), not a slip angle, and a slip below :data:`_SHARE_FLOOR_M_S` counts by
        (|d| / floor)² only. The speed's lever is that of the rest, the slip velocity:
        ``design_crab_lever`` × (1 − share), on a grid of quarters (a quarter's 0.75 away:
        noise does not flip it).
        """
        d = slip_left_m_s
        d_angle = -slip_curvature_1_m * self._wheelbase_m * vx_m_s
        if not (math.isfinite(d) and math.isfinite(d_angle)):
            return False
        alpha = min(1.0, dt_s / _SHARE_TAU_S)
        m = self._moments
        m[0] += alpha * (d_angle * d - m[0])
        m[1] += alpha * (d * d - m[1])
        m[2] += alpha * (d_angle * d_angle - m[2])
        self.angle_share = clamp(m[0] / max(m[1], m[2], _SHARE_FLOOR_M_S ** 2), 0.0, 1.0)
        target = (1.0 - self.angle_share) * _LEVER_NODES
        if abs(target - self._lever_node) < 0.75:
            return False
        self._lever_node = round(target)
        return True


def riccati_warm_start(config: ControllerConfig) -> FloatArray:
    """Critic weights from the discounted LQR of the linearized path-frame error model.

    Straight path at ``robust.design_speed_m_s``: ė_s = u₁, ė_c = v·e_ψ, ė_ψ = v/L·e_δ,
    ė_δ = u₂. Discount γ enters as A − γ/2·I; P maps to W by W_ii = P_ii, W_ij = 2P_ij.
    """
    return riccati_weights(config.robust.design_speed_m_s, config.model.wheelbase_m,
                           config.critic.q_diag or ROBUST_Q_DIAG,
                           config.critic.r_diag or ROBUST_R_DIAG, config.critic.gamma)
