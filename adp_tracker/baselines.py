"""Geometric baselines: pure pursuit and Stanley, behind the TrackingController protocol.

ROS-free. Both compute a desired steering angle δ_des from the path geometry and, because the
input is the steering RATE, servo the steering to it: δ̇ = k_δ·(δ_des − δ), clipped by the
actuator limits. Speed follows the reference time schedule: v = v_d(t) − k_v·(along-track
error), so they keep the same schedule as the ADP controllers (the errors are comparable).

- Pure pursuit (Coulter 1992): aim at the path point ``lookahead`` ahead of the rear-axle
  projection, δ_des = atan(2·L·sin α / l_d). Exact on a circle once on it; it anticipates
  curvature changes (cuts in before a turn, out after it) over about one look-ahead.
- Stanley (Thrun et al. 2006) on the front axle. The reference q_d is the rear axle, so the
  front axle tracks the reference vehicle's front-axle path c(s) = p(s) + L·t(s), whose tangent
  is θ_d + δ_d: δ_des = δ_d − k_ψ·wrap(θ − θ_d) − atan(k·e_f / (k_soft + v)), e_f the signed
  distance of the front axle to c (positive left). With ``curvature_feedforward=False`` it is
  the textbook form on the rear path seen from the front axle (no δ_d; the rear axle then runs
  ~R − sqrt(R² − L²) = 0.13 m inside the 2.5 m turns).

Neither has an integral or slip model: under a constant lateral slip both settle with a
steady offset (see docs/reference.md for the measured numbers).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from adp_tracker.control_api import (
    STATUS_FINISHED,
    STATUS_NO_PATH,
    STATUS_SATURATED,
    STATUS_TRACKING,
    ActuatorLimits,
    ControlOutput,
)
from adp_tracker.path import tracking_errors

if TYPE_CHECKING:
    from adp_tracker.path import ReferencePath

#: the default scenario's actuator limits
DEFAULT_LIMITS = ActuatorLimits(steer_max_rad=0.6, steer_rate_max_rad_s=1.0,
                                speed_min_m_s=0.0, speed_max_m_s=1.0)
_TWO_PI = 2.0 * math.pi


def _wrap(a: float) -> float:
    return math.pi - math.fmod(math.fmod(math.pi - a, _TWO_PI) + _TWO_PI, _TWO_PI)


def _check_nonneg(obj: Any, names: tuple[str, ...], positive: tuple[str, ...]) -> None:
    for name in names + positive:
        value = getattr(obj, name)
        if not isinstance(value, int | float) or isinstance(value, bool) \
                or not math.isfinite(value):
            raise ValueError(f'{name}: must be a finite number, got {value!r}')
        if name in positive and value <= 0.0:
            raise ValueError(f'{name}: must be > 0, got {value}')
        if value < 0.0:
            raise ValueError(f'{name}: must be >= 0, got {value}')
    if not isinstance(obj.limits, ActuatorLimits):
        raise ValueError(f'limits: must be an ActuatorLimits, got {obj.limits!r}')


@dataclass(frozen=True)
class PurePursuitConfig:
    """Pure pursuit: look-ahead l_d = lookahead_m + lookahead_gain_s·v_d [m]; gains in 1/s."""

    wheelbase_m: float = 0.8
    limits: ActuatorLimits = field(default_factory=lambda: DEFAULT_LIMITS)
    lookahead_m: float = 0.8
    lookahead_gain_s: float = 0.0
    steer_gain_1_s: float = 5.0
    speed_gain_1_s: float = 0.5
    finish_tolerance_m: float = 0.1
    finish_timeout_s: float = 10.0

    def __post_init__(self) -> None:
        _check_nonneg(self, ('lookahead_gain_s', 'speed_gain_1_s', 'finish_timeout_s'),
                      ('wheelbase_m', 'lookahead_m', 'steer_gain_1_s', 'finish_tolerance_m'))


@dataclass(frozen=True)
class StanleyConfig:
    """Stanley: cross-track gain [1/s], softening speed [m/s], heading gain [-], servo [1/s]."""

    wheelbase_m: float = 0.8
    limits: ActuatorLimits = field(default_factory=lambda: DEFAULT_LIMITS)
    stanley_gain: float = 2.0
    stanley_softening_m_s: float = 0.1
    heading_gain: float = 1.0
    curvature_feedforward: bool = True  # front-axle reference path with δ_d (see module)
    steer_gain_1_s: float = 5.0
    speed_gain_1_s: float = 0.5
    finish_tolerance_m: float = 0.1
    finish_timeout_s: float = 10.0

    def __post_init__(self) -> None:
        _check_nonneg(self, ('stanley_gain', 'heading_gain', 'speed_gain_1_s',
                             'finish_timeout_s'),
                      ('wheelbase_m', 'stanley_softening_m_s', 'steer_gain_1_s',
                       'finish_tolerance_m'))
        if not isinstance(self.curvature_feedforward, bool):
            raise ValueError('curvature_feedforward: must be a bool')


class _GeometricBase:
    """Shared: path, progress hint, schedule-keeping speed, steering servo, end of path."""

    weight_labels: tuple[str, ...] = ()

    def __init__(self, config: PurePursuitConfig | StanleyConfig) -> None:
        self.config = config
        self._path: ReferencePath | None = None
        self._s_hint: float | None = None
        self._finished = False
        self._v_cmd = 0.0
        #: steps whose command was clipped by the limits / all steps
        self.n_saturated = 0
        self.n_steps = 0

    def set_path(self, path: ReferencePath) -> None:
        """Track ``path`` from now on (progress search restarts at its beginning)."""
        self._path = path
        self._s_hint = None
        self._finished = False

    def reset(self) -> None:
        """Back to the initial state (progress hint cleared)."""
        self._s_hint = None
        self._finished = False
        self._v_cmd = 0.0
        self.n_saturated = 0
        self.n_steps = 0

    def set_adaptation(self, enabled: bool) -> None:
        """No-op: the baselines do not learn."""

    @property
    def weights(self) -> None:
        """No critic."""
        return None

    def _desired_steer(self, q: np.ndarray, proj: Any, ref: Any) -> float:
        raise NotImplementedError

    def step(self, t_s: float, q: np.ndarray, dt_s: float) -> ControlOutput:
        """Command (v, δ̇) for state ``q`` = [x, y, θ, δ] at time ``t_s``; see module doc."""
        q = np.asarray(q, dtype=float)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or not math.isfinite(t_s):
            raise ValueError(f'q: need 4 finite values [x, y, theta, delta], got {q!r}')
        path = self._path
        if path is None:
            return ControlOutput(0.0, 0.0, STATUS_NO_PATH, np.full(7, np.nan))
        cfg = self.config
        x, y, th, delta = float(q[0]), float(q[1]), float(q[2]), float(q[3])
        ref = path.sample(t_s)
        proj = path.project(x, y, th, self._s_hint)
        self._s_hint = proj.s_m
        errors = tracking_errors(q, ref, proj)
        self.n_steps += 1
        if not self._finished and t_s >= path.t_end_s and (
                proj.s_m >= path.length_m - cfg.finish_tolerance_m
                or t_s >= path.t_end_s + cfg.finish_timeout_s):
            self._finished = True
        if self._finished:
            self._v_cmd = 0.0
            return ControlOutput(0.0, 0.0, STATUS_FINISHED, errors)
        v_des = ref.speed_m_s - cfg.speed_gain_1_s * (proj.s_m - ref.s_m)
        lim = cfg.limits
        v_des = min(max(v_des, lim.speed_min_m_s), lim.speed_max_m_s)
        self._v_cmd = v_des
        d_des = self._desired_steer(q, proj, ref)
        d_des = min(max(d_des, -lim.steer_max_rad), lim.steer_max_rad)
        rate = cfg.steer_gain_1_s * (d_des - delta)
        v, rate, clipped = lim.clip_command(v_des, rate, delta, dt_s)
        self.n_saturated += clipped
        return ControlOutput(v, rate, STATUS_SATURATED if clipped else STATUS_TRACKING, errors,
                             saturated=clipped)


class PurePursuitController(_GeometricBase):
    """Pure pursuit on the rear axle with a steering servo (see module docstring)."""

    def __init__(self, config: PurePursuitConfig | None = None) -> None:
        super().__init__(config or PurePursuitConfig())

    def _desired_steer(self, q: np.ndarray, proj: Any, ref: Any) -> float:
        cfg, path = self.config, self._path
        ld = cfg.lookahead_m + cfg.lookahead_gain_s * abs(ref.speed_m_s)
        s_t = proj.s_m + ld
        if s_t <= path.length_m:
            tx, ty, _, _ = path.point_s(s_t)
        else:  # beyond the end: continue straight along the last heading
            ex, ey, eth, _ = path.point_s(path.length_m)
            extra = s_t - path.length_m
            tx = ex + extra * math.cos(eth)
            ty = ey + extra * math.sin(eth)
        x, y, th = float(q[0]), float(q[1]), float(q[2])
        dx, dy = tx - x, ty - y
        c, s = math.cos(th), math.sin(th)
        alpha = math.atan2(-s * dx + c * dy, c * dx + s * dy)
        dist = math.hypot(dx, dy)
        if dist < 1e-9:
            return 0.0
        return math.atan(2.0 * cfg.wheelbase_m * math.sin(alpha) / dist)


class StanleyController(_GeometricBase):
    """Stanley on the front axle with curvature feed-forward and a steering servo."""

    def __init__(self, config: StanleyConfig | None = None) -> None:
        super().__init__(config or StanleyConfig())
        self._s_hint_front: float | None = None

    def set_path(self, path: ReferencePath) -> None:
        """Track ``path`` from now on (both progress searches restart)."""
        super().set_path(path)
        self._s_hint_front = None

    def reset(self) -> None:
        """Back to the initial state."""
        super().reset()
        self._s_hint_front = None

    def _front_path_point(self, s: float) -> tuple[float, float, float, float, float]:
        """Reference front axle at arc length s: c = p + L·t, its tangent angle, θ_d, δ_d."""
        path, wb = self._path, self.config.wheelbase_m
        if s <= path.length_m:
            px, py, th, k = path.point_s(max(s, 0.0))
            dd = math.atan(wb * k)
        else:  # beyond the end: continue straight along the last heading
            px, py, th, _ = path.point_s(path.length_m)
            px += (s - path.length_m) * math.cos(th)
            py += (s - path.length_m) * math.sin(th)
            dd = 0.0
        return px + wb * math.cos(th), py + wb * math.sin(th), th + dd, th, dd

    def _desired_steer(self, q: np.ndarray, proj: Any, ref: Any) -> float:
        cfg = self.config
        x, y, th = float(q[0]), float(q[1]), float(q[2])
        wb = cfg.wheelbase_m
        fx, fy = x + wb * math.cos(th), y + wb * math.sin(th)
        s = self._s_hint_front if self._s_hint_front is not None else proj.s_m
        if cfg.curvature_feedforward:
            # project the front axle on the reference vehicle's front-axle path (Gauss-Newton;
            # |dc/ds| = 1/cos(δ_d) ≥ 1, a few steps from the last solution suffice)
            for _ in range(3):
                cx, cy, tang, _, dd = self._front_path_point(s)
                ds = ((fx - cx) * math.cos(tang) + (fy - cy) * math.sin(tang)) * math.cos(dd)
                s = max(0.0, min(s + ds, proj.s_m + 2.0 * wb + 1.0))
                if abs(ds) < 1e-6:
                    break
            cx, cy, tang, th_d, dd = self._front_path_point(s)
            e_f = -math.sin(tang) * (fx - cx) + math.cos(tang) * (fy - cy)
            psi = _wrap(th - th_d)
            ff = dd
        else:  # classic: the rear path seen from the front axle, no feed-forward
            front = self._path.project(fx, fy, th, s)
            s, e_f, psi, ff = front.s_m, front.cross_track_m, front.heading_error_rad, 0.0
        self._s_hint_front = s
        v = max(self._v_cmd, 0.0)
        return ff - cfg.heading_gain * psi - math.atan(
            cfg.stanley_gain * e_f / (cfg.stanley_softening_m_s + v))


BASELINES: dict[str, tuple[type, type]] = {
    'pure_pursuit': (PurePursuitConfig, PurePursuitController),
    'stanley': (StanleyConfig, StanleyController),
}


def make_baseline(config: Any = None, /, **fields_: Any) -> PurePursuitController | \
        StanleyController:
    """A baseline controller by name, or from a controller config object.

    ``make_baseline('stanley', stanley_gain=2.0)``: fields of :class:`StanleyConfig` /
    :class:`PurePursuitConfig` as keywords. ``make_baseline(cfg)``: any object with
    ``controller`` ('pure_pursuit' | 'stanley'), ``wheelbase_m``, ``limits`` (or the four
    limit fields) and the baseline fields as attributes (e.g. control.ControllerConfig);
    attributes it lacks keep the defaults; keywords override.
    """
    if isinstance(config, str):
        name, source = config, None
    elif config is None:
        name, source = fields_.pop('name', None), None
    else:
        name, source = getattr(config, 'controller', None), config
    if name not in BASELINES:
        raise ValueError(f'controller: {name!r} is not a baseline, one of {sorted(BASELINES)}')
    cfg_cls, ctl_cls = BASELINES[name]
    kwargs: dict[str, Any] = {}
    if source is not None:
        names = [f for f in cfg_cls.__dataclass_fields__ if f != 'limits']
        kwargs = {f: getattr(source, f) for f in names if hasattr(source, f)}
        limits = getattr(source, 'limits', None)
        if limits is None and hasattr(source, 'steer_max_rad'):
            limits = ActuatorLimits(source.steer_max_rad, source.steer_rate_max_rad_s,
                                    source.speed_min_m_s, source.speed_max_m_s)
        if limits is not None:
            kwargs['limits'] = limits
    kwargs.update(fields_)
    unknown = sorted(set(kwargs) - set(cfg_cls.__dataclass_fields__))
    if unknown:
        raise ValueError(f'{name}: unknown field(s) {unknown}')
    return ctl_cls(cfg_cls(**kwargs))
