"""The vineyard serpentine (ROS-free): :class:`VineyardConfig` and :func:`vineyard_path`."""

from __future__ import annotations

from dataclasses import dataclass
import math

from adp_tracker.path.geometry import Segment, SegmentGeometry
from adp_tracker.path.profiles import SpeedProfile
from adp_tracker.path.reference import ReferencePath

__all__ = ['VineyardConfig', 'vineyard_path']


@dataclass(frozen=True)
class VineyardConfig:
    """The serpentine field path; defaults = the paper's vineyard (rows along +y from (0, 0)).

    Rows of ``row_length_m`` spaced ``row_spacing_m`` apart, joined by U-turns of
    ``turn_diameter_m``. With a diameter equal to the spacing the turn is a half circle; with a
    smaller diameter it is a quarter circle, a straight connector of (spacing − diameter) and a
    quarter circle; a larger diameter is refused (it would need an omega turn). Turns alternate
    sides, the first one is ``first_turn``. Speed ``speed_m_s`` on rows and ``turn_speed_m_s``
    in turns; the change happens with constant acceleration ``accel_m_s2`` on the row (speed is
    continuous; the ramp ends where the turn begins and starts where it ends).
    """

    n_rows: int = 5
    row_length_m: float = 10.0
    row_spacing_m: float = 5.0
    turn_diameter_m: float = 5.0
    start_x_m: float = 0.0
    start_y_m: float = 0.0
    start_heading_rad: float = math.pi / 2
    first_turn: str = 'right'
    speed_m_s: float = 0.5
    turn_speed_m_s: float = 0.5
    t_start_s: float = 0.0
    accel_m_s2: float = 0.25

    def __post_init__(self) -> None:
        for name in ('row_length_m', 'row_spacing_m', 'turn_diameter_m', 'start_x_m',
                     'start_y_m', 'start_heading_rad', 'speed_m_s', 'turn_speed_m_s',
                     't_start_s', 'accel_m_s2'):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise ValueError(f'{name}: must be a finite number, got {value!r}')
        if not isinstance(self.n_rows, int) or isinstance(self.n_rows, bool) or self.n_rows < 1:
            raise ValueError(f'n_rows: must be an integer >= 1, got {self.n_rows!r}')
        for name in ('row_length_m', 'row_spacing_m', 'turn_diameter_m', 'speed_m_s',
                     'turn_speed_m_s', 'accel_m_s2'):
            if getattr(self, name) <= 0.0:
                raise ValueError(f'{name}: must be > 0, got {getattr(self, name)}')
        if self.first_turn not in ('right', 'left'):
            raise ValueError(f"first_turn: must be 'right' or 'left', got {self.first_turn!r}")
        if self.turn_diameter_m > self.row_spacing_m + 1e-12:
            raise ValueError(
                f'turn_diameter_m: {self.turn_diameter_m} is larger than row_spacing_m '
                f'{self.row_spacing_m}; that needs an omega turn, which is not supported')
        ramp = self.ramp_length_m
        if self.n_rows > 1:
            for i in range(self.n_rows):
                need = ramp * ((i > 0) + (i < self.n_rows - 1))
                if need > self.row_length_m + 1e-12:
                    raise ValueError(
                        f'accel_m_s2: the speed change {self.speed_m_s} -> '
                        f'{self.turn_speed_m_s} m/s needs {ramp:.3f} m per turn, more than '
                        f'the row allows (row_length_m {self.row_length_m})')

    @property
    def ramp_length_m(self) -> float:
        """Distance [m] of each row/turn speed ramp (0 without a slow-down)."""
        return abs(self.speed_m_s ** 2 - self.turn_speed_m_s ** 2) / (2.0 * self.accel_m_s2)


def _field_segments(config: VineyardConfig) -> tuple[list[Segment], list[tuple[float, float]]]:
    """The rows and turns as lines and arcs, and the (s_start, s_end) [m] of every turn."""
    segs: list[Segment] = []
    x, y, th, s = config.start_x_m, config.start_y_m, config.start_heading_rad, 0.0

    def add(length: float, k: float) -> None:
        nonlocal x, y, th, s
        if length <= 0.0:
            return
        segs.append(Segment(s, length, x, y, th, k))
        geo = SegmentGeometry([Segment(0.0, length, x, y, th, k)])
        x, y, th, _, _ = geo.eval(length)
        s += length

    r = 0.5 * config.turn_diameter_m
    connector = config.row_spacing_m - config.turn_diameter_m
    turn_spans: list[tuple[float, float]] = []
    side = -1.0 if config.first_turn == 'right' else 1.0
    for row in range(config.n_rows):
        add(config.row_length_m, 0.0)
        if row == config.n_rows - 1:
            break
        k = side / r
        start = s
        if connector <= 1e-12:
            add(math.pi * r, k)
        else:
            add(0.5 * math.pi * r, k)
            add(connector, 0.0)
            add(0.5 * math.pi * r, k)
        turn_spans.append((start, s))
        side = -side
    return segs, turn_spans


def _speed_profile(config: VineyardConfig, length_m: float,
                   turn_spans: list[tuple[float, float]]) -> SpeedProfile:
    """Rows at ``speed_m_s``, turns at ``turn_speed_m_s``, the ramps on the rows."""
    v_row, v_turn, ramp = config.speed_m_s, config.turn_speed_m_s, config.ramp_length_m
    s_kn, v_kn = [0.0], [v_row]
    for a, b in turn_spans:
        if ramp > 0.0:
            s_kn += [a - ramp, a, b, b + ramp]
            v_kn += [v_row, v_turn, v_turn, v_row]
        else:
            s_kn += [a, b]
            v_kn += [v_row, v_row]
    s_kn.append(length_m)
    v_kn.append(v_row)
    keep_s, keep_v = [s_kn[0]], [v_kn[0]]
    for sk, vk in zip(s_kn[1:], v_kn[1:], strict=True):
        if sk - keep_s[-1] > 1e-12:
            keep_s.append(sk)
            keep_v.append(vk)
    return SpeedProfile.from_speeds(config.t_start_s, keep_s, keep_v)


def vineyard_path(config: VineyardConfig, wheelbase_m: float = 0.8) -> ReferencePath:
    """The analytic serpentine path of ``config`` (exact lines and arcs), wheelbase L [m]."""
    segs, turn_spans = _field_segments(config)
    geo = SegmentGeometry(segs)
    prof = _speed_profile(config, geo.length, turn_spans)
    return ReferencePath(geo, prof, wheelbase_m, stamped=False)
