"""One topic of a :class:`~adp_tracker.bag.reader.RawBag` → arrays, for :mod:`.run_reader`.

Each topic is decoded once (:func:`decode_topic`, fast CDR paths of :mod:`.cdr`) into
:class:`Rows` that remember where each message was in the recording (``seq``) and its log
time, so :mod:`.restarts` can hand every message to its run; the ``*_series`` functions then
turn one run's rows into time-sorted arrays. Times: header stamps where the message has them
(a topic whose stamps are all zero uses its log times), else log times through the run's
:class:`LogClock`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import math
from typing import Any, Generic, TypeVar

import numpy as np

from adp_tracker.bag import cdr
from adp_tracker.bag.errors import BagWarning, WarningCode
from adp_tracker.bag.reader import RawBag
from adp_tracker.bag.tf import PoseSamples
from adp_tracker.core.loop_step import REFERENCE_S_LABEL
from adp_tracker.core.rundata import PathVersion
from adp_tracker.ros import msgconv

__all__ = ['CLOCK_OFFSET_TOL_S', 'LogClock', 'Rows', 'commands_series',
           'decode_topic', 'reference_series',
           'path_versions', 'pose_samples', 'sorted_unique', 'stamped_times']

RowT = TypeVar('RowT')
MsgT = TypeVar('MsgT')

CLOCK_OFFSET_TOL_S = 1.0
"""Log times within this of the state stamps [s] are taken as the same clock."""


@dataclass(frozen=True)
class Rows(Generic[RowT]):
    """Decoded rows of one topic in reading order, with reading position and log time [ns]."""

    rows: list[RowT]
    seq: np.ndarray
    log_ns: np.ndarray

    def __len__(self) -> int:
        return len(self.rows)

    def take(self, keep: np.ndarray) -> Rows[RowT]:
        """The rows where ``keep`` is True."""
        idx = np.flatnonzero(keep)
        return Rows([self.rows[i] for i in idx.tolist()], self.seq[idx], self.log_ns[idx])


def decode_topic(raw: RawBag, topic: str | None, decoder: cdr.FieldDecoder[MsgT, RowT],
                 warnings: list[BagWarning]) -> Rows[RowT]:
    """Rows of ``topic`` (empty if None, absent, of another type or unreadable)."""
    empty: Rows[RowT] = Rows([], np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
    if topic is None or not raw.topics.get(topic):
        return empty
    decoded = decoder.decode_rows(raw.topics[topic])
    if decoded.other_type is not None:
        warnings.append(BagWarning(WarningCode.WRONG_TYPE, (
            f'topic {topic}: type {decoded.other_type}, expected {decoder.msgtype}; ignored')))
    if decoded.undecodable:
        warnings.append(BagWarning(WarningCode.UNDECODABLE, (
            f'topic {topic}: {decoded.undecodable} messages could not be deserialized '
            '(skipped)')))
    if not decoded.rows:
        return empty
    seq = np.asarray(raw.seq[topic], dtype=np.int64)[np.asarray(decoded.index, dtype=np.int64)]
    log = np.array([t for t, _ in decoded.rows], dtype=np.int64)
    return Rows([r for _, r in decoded.rows], seq, log)


class LogClock:
    """Log time [ns] → the state's clock [s].

    The identity when the run's log times are within :data:`CLOCK_OFFSET_TOL_S` of its state
    stamps (this package's recorder logs on the node clock; a robot stamps and logs on one
    clock). Otherwise (e.g. ``ros2 bag record`` on wall time of a simulation stamped in sim
    time) the offset stamp − log time is interpolated along the state samples.
    """

    def __init__(self, state_t_s: np.ndarray, state_log_ns: np.ndarray) -> None:
        log_s = state_log_ns / 1e9
        offset = state_t_s - log_s
        self.identity = bool(offset.size == 0 or abs(float(np.median(offset)))
                             <= CLOCK_OFFSET_TOL_S)
        order = np.argsort(log_s, kind='stable')
        self._log_s, self._offset = log_s[order], offset[order]

    def __call__(self, log_ns: np.ndarray) -> np.ndarray:
        log_s = np.asarray(log_ns, dtype=np.int64) / 1e9
        if self.identity:
            return log_s
        return log_s + np.interp(log_s, self._log_s, self._offset)


def stamped_times(stamps_ns: np.ndarray, log_ns: np.ndarray, clock: LogClock) -> np.ndarray:
    """Header stamps [s]; the log times on the state clock when every stamp is zero."""
    stamps_ns = np.asarray(stamps_ns, dtype=np.int64)
    if not np.any(stamps_ns):
        return clock(log_ns)
    return stamps_ns / 1e9


def sorted_unique(t: np.ndarray, *arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    """Sort by time, keep the last sample of equal stamps, drop non-finite times."""
    keep = np.isfinite(t)
    t = t[keep]
    arrays = tuple(a[keep] for a in arrays)
    order = np.argsort(t, kind='stable')
    t = t[order]
    arrays = tuple(a[order] for a in arrays)
    if t.size > 1:
        last = np.append(t[1:] != t[:-1], True)
        t = t[last]
        arrays = tuple(a[last] for a in arrays)
    return (t, *arrays)


def pose_samples(rows: Rows[tuple[int, float, float, float]]) -> PoseSamples:
    """Odometry rows → poses in reading order (stamps, or log times if all stamps are 0)."""
    arr = np.array([r[1:] for r in rows.rows], dtype=float).reshape(-1, 3)
    stamps = np.array([r[0] for r in rows.rows], dtype=np.int64)
    t_s = (stamps if np.any(stamps) else rows.log_ns) / 1e9
    return PoseSamples(t_s, arr[:, 0], arr[:, 1], arr[:, 2], rows.seq, rows.log_ns, False)


def commands_series(rows: Rows[Any], msgtype: str, clock: LogClock, notes: list[str]
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Commands [v m/s, δ̇ rad/s] over time [s] from Twist(Stamped) or Ackermann rows.

    Twist: (linear.x, angular.z) = (v, δ̇), this package's convention. Ackermann: (speed,
    steering_angle_velocity); when every steering_angle_velocity is 0 (the field then means
    "as fast as possible") and the angle varies, δ̇ is the time derivative of the commanded
    steering_angle instead (said in ``notes``).
    """
    if not rows:
        return np.zeros(0), np.zeros((0, 2))
    arr = np.array(rows.rows, dtype=float).reshape(len(rows), -1)
    stamped = msgtype.endswith('Stamped')
    if stamped:
        stamps = np.array([r[0] for r in rows.rows], dtype=np.int64)
        t = stamped_times(stamps, rows.log_ns, clock)
        arr = arr[:, 1:]
    else:
        t = clock(rows.log_ns)
    if msgtype.startswith('ackermann_msgs/'):
        speed, angle, rate = arr[:, 0], arr[:, 1], arr[:, 2]
        t, speed, angle, rate = sorted_unique(t, speed, angle, rate)
        if t.size > 1 and not np.any(rate) and np.ptp(angle) > 0.0:
            rate = np.gradient(angle, t)
            notes.append('commands: steering_angle_velocity is 0 throughout; δ̇ is the rate of '
                         'the commanded steering_angle')
        return t, np.column_stack([speed, rate])
    t, cmd = sorted_unique(t, arr[:, :2])
    return t, cmd


def _is_stamped(t_s: np.ndarray) -> bool:
    """Pose stamps that define q_d(t): some increase (all equal, e.g. Nav2's, do not)."""
    return bool(np.any(np.diff(t_s) > 0.0))


def path_versions(rows: Rows[Any], clock: LogClock, topic: str, *, wheelbase_m: float,
                  speed_m_s: float, build: Callable[..., Any],
                  warnings: list[BagWarning]) -> list[PathVersion]:
    """The distinct paths of one run, each applied from its time on (see RunData).

    A path's time is its header stamp (else its log time on the state clock). Stamped poses
    (increasing stamps) give q_d(t); unstamped ones (all stamps equal, as Nav2 publishes) run
    at ``speed_m_s`` from the path's time. A path equal to the previous one (republished)
    is not a new version. ``build`` is ``adp_tracker.path.path_from_arrays``.
    """
    out: list[PathVersion] = []
    last_key: tuple[bytes, ...] | None = None
    n_msgs = 0
    for i, msg in enumerate(rows.rows):
        if len(msg.poses) < 2:
            continue
        n_msgs += 1
        arrays = msgconv.path_to_arrays(msg)
        stamped = _is_stamped(arrays['t_s'])
        key = tuple(arrays[k].tobytes() for k in (('t_s',) if stamped else ()) + (
            'x_m', 'y_m', 'yaw_rad'))
        if key == last_key:
            continue
        header = msg.header.stamp
        t_msg = (msgconv.stamp_to_s(header) if header.sec or header.nanosec
                 else float(clock(rows.log_ns[i:i + 1])[0]))
        try:
            if stamped:
                path = build(arrays, wheelbase_m=wheelbase_m, speed_m_s=speed_m_s)
            else:
                path = build(arrays, wheelbase_m=wheelbase_m, speed_m_s=speed_m_s,
                             stamped=False, t_start_s=t_msg)
        except ValueError as exc:
            warnings.append(BagWarning(WarningCode.UNUSABLE_PATH, (
                f'/{topic}: path #{n_msgs} at t = {t_msg:.3f} s unusable ({exc}); '
                + ('the previous one stays' if out else 'skipped'))))
            continue
        last_key = key
        t_from = max(t_msg, out[-1].t_from_s) if out else -math.inf
        label = (f'/{topic} #{n_msgs} (t = {t_msg:.3f} s, {len(msg.poses)} poses, '
                 f'{"stamped" if stamped else f"unstamped at {speed_m_s:g} m/s"})')
        out.append(PathVersion(t_from, path, label))
    return out




def reference_series(rows: Rows[tuple[str, np.ndarray]], clock: LogClock,
                     versions: list[PathVersion], t_s: np.ndarray, q: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, str]:
    """(t [s], s_ref [m], how) of the reference point a path-following controller tracked.

    From its ``tracking_error`` rows (labelled arrays): the entry ``reference_s_m`` when the
    controller published it; else (older bags) s_ref = s_state − ``along_track``: the state's
    projection on the path version in force at the sample's time minus the controller's own
    along-track error (so the analysis's along-track error is the controller's, measured on
    its odometry). Empty arrays and '' without usable rows.
    """
    empty = (np.zeros(0), np.zeros(0), '')
    if not rows or not versions or t_s.size == 0:
        return empty
    times = clock(rows.log_ns)
    direct, along = [], []
    for t, (label, values) in zip(times.tolist(), rows.rows, strict=True):
        labels = label.split(',')
        if REFERENCE_S_LABEL in labels and len(labels) == values.size:
            direct.append((t, float(values[labels.index(REFERENCE_S_LABEL)])))
        elif 'along_track' in labels and len(labels) == values.size:
            along.append((t, float(values[labels.index('along_track')])))
    if direct:
        arr = np.array(direct)
        t_ref, s_ref = sorted_unique(arr[:, 0], arr[:, 1])
        return t_ref, s_ref, f'the controller\'s {REFERENCE_S_LABEL}'
    if not along:
        return empty
    starts = np.array([v.t_from_s for v in versions])
    out: list[tuple[float, float]] = []
    hints: dict[int, float | None] = {}
    for t, e_along in sorted(along):
        k = int(np.searchsorted(t_s, t, side='right')) - 1
        if k < 0 or not (np.isfinite(e_along) and np.all(np.isfinite(q[k, :3]))):
            continue
        v = max(int(np.searchsorted(starts, t, side='right')) - 1, 0)
        path = versions[v].path
        try:
            proj = path.project(float(q[k, 0]), float(q[k, 1]), float(q[k, 2]), hints.get(v))
        except ValueError:
            continue
        hints[v] = proj.s_m
        out.append((t, proj.s_m - e_along))
    if not out:
        return empty
    arr = np.array(out)
    t_ref, s_ref = sorted_unique(arr[:, 0], arr[:, 1])
    return t_ref, s_ref, 'the state\'s progress minus the controller\'s along_track'
