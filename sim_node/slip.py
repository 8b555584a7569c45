"""Wheel slip of the simulated robot: models, time profiles and the disturbance K·D, ROS-free.

Models (the disturbance added to q̇ = [ẋ, ẏ, θ̇, δ̇], amplitude a):

- ``paper``: the simulation section's D exactly as written: ẋ += a sin θ, ẏ += a cos θ,
  θ̇ += a tan δ / L, δ̇ += ``paper_steer_rate_rad_s`` (docs/paper.md, section 7). Literal: it
  acts at standstill too.
- ``lateral``: slip velocity a [m/s] to the right of the heading, a·[sin θ, −cos θ] (Eq. 3's
  direction; negative a drifts left), on a ROLLING robot: scaled by min(1, |v| / v_ref) with
  v_ref = ``ref_speed_m_s``. Why: a wheel that stands still holds by static friction, so a
  parked robot is not pushed sideways; a rolling tyre generates its side force through a slip
  angle, so its side velocity grows with the wheel speed and, at working speed (≥ v_ref), is
  the stated slip velocity a. v_ref = 0 switches the scaling off (slip at standstill, the
  behaviour before issue 11).
- ``sideslip``: physical slip of the rear axle: slip angle β = a [rad] (lateral velocity
  v_e·tan β, positive = to the left) and longitudinal slip ratio s (v_e = (1 − s)·v); yaw
  rate v_e (tan δ − tan β) / L keeps the front wheels rolling. Proportional to the wheel
  speed v by construction (zero at standstill).

When: either the one-segment shorthand (``model``, ``amplitude``, ``start_s``, ``stop_s``: a
step on [start_s, stop_s)) or a profile of :class:`SlipSegment` in time order, each active on
[t0_s, t1_s) with the shape ``step`` (a), ``ramp`` (0 → a linearly over the segment) or
``sine`` (a·sin(2π(t − t0_s) / period_s)). ``paper_steer_rate_rad_s``, ``slip_ratio`` and
``ref_speed_m_s`` hold for every segment; a shape modulates the amplitude a only.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
import contextlib
from dataclasses import dataclass, field, fields
import math
from typing import Any

import yaml

__all__ = ['SLIP_MODELS', 'SLIP_SHAPES', 'SlipConfig', 'SlipSegment', 'disturbance',
           'format_slip_profile', 'lateral_amplitude', 'parse_slip_profile']

SLIP_MODELS = ('none', 'paper', 'lateral', 'sideslip')
SLIP_SHAPES = ('step', 'ramp', 'sine')
_SEGMENT_KEYS = ('t0_s', 't1_s', 'model', 'amplitude', 'shape', 'period_s')
_REQUIRED_KEYS = ('t0_s', 'model', 'amplitude')
_TWO_PI = 2.0 * math.pi


def _real(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


@dataclass(frozen=True)
class SlipSegment:
    """Slip ``model`` with amplitude a(t) of ``shape`` on [t0_s, t1_s) [s].

    ``amplitude``: m/s for paper and lateral, rad for sideslip; ``period_s``: the sine's
    period [s] (sine only, > 0).
    """

    t0_s: float
    t1_s: float
    model: str
    amplitude: float
    shape: str = 'step'
    period_s: float = 0.0

    def __post_init__(self) -> None:
        if self.model not in SLIP_MODELS[1:]:
            raise ValueError(f'model: {self.model!r} is not one of {list(SLIP_MODELS[1:])}')
        if self.shape not in SLIP_SHAPES:
            raise ValueError(f'shape: {self.shape!r} is not one of {list(SLIP_SHAPES)}')
        for name in ('t0_s', 't1_s', 'amplitude', 'period_s'):
            if not _real(getattr(self, name)):
                raise ValueError(f'{name}: must be a number, got {getattr(self, name)!r}')
            object.__setattr__(self, name, float(getattr(self, name)))
        if not math.isfinite(self.t0_s):
            raise ValueError(f't0_s: must be finite, got {self.t0_s}')
        if not self.t1_s > self.t0_s:  # NaN fails too
            raise ValueError(f't1_s: {self.t1_s} must be after t0_s {self.t0_s}')
        if not math.isfinite(self.amplitude):
            raise ValueError(f'amplitude: must be finite, got {self.amplitude}')
        if self.model == 'sideslip' and abs(self.amplitude) >= 0.5 * math.pi:
            raise ValueError(f'amplitude: slip angle must be < pi/2, got {self.amplitude}')
        if self.shape == 'ramp' and self.t1_s == math.inf:
            raise ValueError('t1_s: a ramp needs a finite end (it reaches amplitude at t1_s)')
        if self.shape == 'sine' and not (math.isfinite(self.period_s) and self.period_s > 0.0):
            raise ValueError(f'period_s: must be > 0 for shape sine, got {self.period_s}')

    def active(self, t_s: float) -> bool:
        """t0_s ≤ t < t1_s."""
        return self.t0_s <= t_s < self.t1_s

    def amplitude_at(self, t_s: float) -> float:
        """a(t) of the shape (not windowed: the caller picks the active segment)."""
        if self.shape == 'step':
            return self.amplitude
        if self.shape == 'ramp':
            fraction = (t_s - self.t0_s) / (self.t1_s - self.t0_s)
            return self.amplitude * min(1.0, max(0.0, fraction))
        return self.amplitude * math.sin(_TWO_PI * (t_s - self.t0_s) / self.period_s)

    def as_dict(self) -> dict[str, float | str]:
        """The segment as a profile entry (``period_s`` only for a sine)."""
        out: dict[str, float | str] = {f.name: getattr(self, f.name) for f in fields(self)}
        if self.shape != 'sine':
            del out['period_s']
        return out


def _segment(index: int, item: object) -> SlipSegment:
    where = f'slip_profile[{index}]'
    if isinstance(item, SlipSegment):
        return item
    if not isinstance(item, Mapping):
        raise ValueError(f'{where}: expected a mapping {{t0_s, t1_s, model, amplitude, shape, '
                         f'period_s}}, got {item!r}')
    unknown = sorted(str(k) for k in item if k not in _SEGMENT_KEYS)
    if unknown:
        raise ValueError(f'{where}.{unknown[0]}: unknown key (known: {", ".join(_SEGMENT_KEYS)})')
    missing = [k for k in _REQUIRED_KEYS if k not in item]
    if missing:
        raise ValueError(f'{where}.{missing[0]}: missing (required: {", ".join(_REQUIRED_KEYS)})')
    values: dict[str, Any] = {'t1_s': math.inf, **item}
    for key in ('t0_s', 't1_s', 'amplitude', 'period_s'):
        text = values.get(key)
        if isinstance(text, str):  # YAML 1.1 reads 2e-1 as a string; .inf spelt as text
            with contextlib.suppress(ValueError):
                values[key] = float(text.strip().lower().replace('.inf', 'inf'))
    try:
        return SlipSegment(**values)
    except ValueError as exc:
        raise ValueError(f'{where}.{exc}') from None


def parse_slip_profile(value: str | Sequence[Mapping[str, Any] | SlipSegment]
                       ) -> tuple[SlipSegment, ...]:
    """Segments from a YAML string (the sim node's parameter) or a list of mappings.

    '' (or an empty list) is no profile. Segments must be in time order without overlap.
    ValueError with one line naming the segment and field, e.g.
    ``slip_profile[1].period_s: must be > 0 for shape sine, got 0.0``.
    """
    items: object = value
    if isinstance(value, str):
        if not value.strip():
            return ()
        try:
            items = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            reason = str(exc).replace('\n', ' ')
            raise ValueError(f'slip_profile: not valid YAML ({reason})') from None
        if items is None:
            return ()
    if not isinstance(items, Sequence) or isinstance(items, str | bytes):
        raise ValueError(f'slip_profile: expected a list of segments, got {items!r}')
    segments = tuple(_segment(i, item) for i, item in enumerate(items))
    for i in range(1, len(segments)):
        if segments[i].t0_s < segments[i - 1].t1_s:
            raise ValueError(f'slip_profile[{i}].t0_s: {segments[i].t0_s} is before the end of '
                             f'segment {i - 1} ({segments[i - 1].t1_s}): segments must be in '
                             'time order and must not overlap')
    return segments


def format_slip_profile(segments: Sequence[SlipSegment]) -> str:
    """The sim node's ``slip_profile`` string for ``segments`` ('' for none); parses back."""
    if not segments:
        return ''
    text: str = yaml.safe_dump([s.as_dict() for s in segments], default_flow_style=True,
                               width=math.inf, sort_keys=False)
    return text.strip()


@dataclass(frozen=True)
class SlipConfig:
    """Which slip acts, how strongly, and when (module docstring).

    Shorthand: ``model`` with ``amplitude`` for ``start_s`` ≤ t < ``stop_s``; a non-empty
    ``profile`` replaces it.
    """

    model: str = 'none'
    amplitude: float = 0.0
    start_s: float = 20.0
    stop_s: float = math.inf
    paper_steer_rate_rad_s: float = 1.0
    slip_ratio: float = 0.0
    #: lateral: full slip velocity from this wheel speed on [m/s] (0 = also at standstill)
    ref_speed_m_s: float = 0.1
    profile: tuple[SlipSegment, ...] = ()
    #: the segments in force: the profile, or the shorthand as one step segment
    segments: tuple[SlipSegment, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.model not in SLIP_MODELS:
            raise ValueError(f'slip_model: {self.model!r} is not one of {list(SLIP_MODELS)}')
        for name, param in (('amplitude', 'slip_amplitude'), ('start_s', 'slip_start_s'),
                            ('paper_steer_rate_rad_s', 'paper_steer_rate_rad_s'),
                            ('slip_ratio', 'slip_ratio')):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f'{param}: must be finite, got {getattr(self, name)}')
        if math.isnan(self.stop_s) or self.stop_s < self.start_s:
            raise ValueError(f'slip_stop_s: {self.stop_s} is before start_s {self.start_s}')
        if not 0.0 <= self.slip_ratio < 1.0:
            raise ValueError(f'slip_ratio: must be in [0, 1), got {self.slip_ratio}')
        if self.model == 'sideslip' and abs(self.amplitude) >= 0.5 * math.pi:
            raise ValueError(f'slip_amplitude: slip angle must be < pi/2, got {self.amplitude}')
        if not (math.isfinite(self.ref_speed_m_s) and self.ref_speed_m_s >= 0.0):
            raise ValueError(f'slip_ref_speed_m_s: must be finite and >= 0, got '
                             f'{self.ref_speed_m_s}')
        profile = parse_slip_profile(self.profile)  # checks items, order and overlap
        object.__setattr__(self, 'profile', profile)  # a YAML string or list given: parsed
        # the shorthand is one step segment; with nothing that acts it is no slip at all (so a
        # run without slip never reports a slip window)
        acts = (self.amplitude != 0.0 or (self.model == 'paper' and self.paper_steer_rate_rad_s)
                or (self.model == 'sideslip' and self.slip_ratio != 0.0))
        if not profile and self.model != 'none' and self.stop_s > self.start_s and acts:
            profile = (SlipSegment(self.start_s, self.stop_s, self.model, self.amplitude),)
        object.__setattr__(self, 'segments', profile)

    def segment_index(self, t_s: float) -> int:
        """Index in :attr:`segments` of the segment active at ``t_s`` (−1 for none)."""
        for i, segment in enumerate(self.segments):
            if segment.active(t_s):
                return i
        return -1

    def active(self, t_s: float) -> bool:
        """Whether a slip segment acts at ``t_s`` (the window H(t − T₁) − H(t − T₂))."""
        return self.segment_index(t_s) >= 0

    @property
    def onset_s(self) -> float:
        """When the first slip starts [s] (inf without slip)."""
        return self.segments[0].t0_s if self.segments else math.inf

    @property
    def label(self) -> str:
        """The model's name for logs: the shorthand's, or ``profile``."""
        return 'profile' if self.profile else self.model


def lateral_amplitude(slip: SlipConfig, amplitude: float, speed_m_s: float) -> float:
    """The lateral slip velocity [m/s] at wheel speed v: a·min(1, |v| / v_ref) (a if v_ref = 0)."""
    ref = slip.ref_speed_m_s
    return amplitude * min(1.0, abs(speed_m_s) / ref) if ref > 0.0 else amplitude


def disturbance(model: str, amplitude: float, slip: SlipConfig, theta: float, delta: float,
                speed_m_s: float, wheelbase_m: float) -> tuple[float, float, float, float]:
    """K·D of ``model`` with amplitude a at heading θ, steering δ, wheel speed v: q̇ terms."""
    a = amplitude
    if model == 'lateral':
        a = lateral_amplitude(slip, a, speed_m_s)
        return a * math.sin(theta), -a * math.cos(theta), 0.0, 0.0
    if model == 'paper':
        return (a * math.sin(theta), a * math.cos(theta), a * math.tan(delta) / wheelbase_m,
                slip.paper_steer_rate_rad_s)
    # sideslip: the difference between the slipping and the ideal rolling motion
    v_eff = (1.0 - slip.slip_ratio) * speed_m_s
    tan_beta = math.tan(a)
    c, s = math.cos(theta), math.sin(theta)
    dx = (v_eff - speed_m_s) * c - v_eff * tan_beta * s
    dy = (v_eff - speed_m_s) * s + v_eff * tan_beta * c
    dtheta = ((v_eff - speed_m_s) * math.tan(delta) - v_eff * tan_beta) / wheelbase_m
    return dx, dy, dtheta, 0.0
