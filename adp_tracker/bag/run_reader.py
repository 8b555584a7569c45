"""A recorded bag → :class:`~adp_tracker.rundata.RunData`, one small reader per series.

Each ``_read_*`` function turns one topic of a :class:`~adp_tracker.bag.reader.RawBag` into
arrays, names the topic in ``missing`` when it gives nothing, and adds structured warnings to
the RawBag. High-rate topics go through the fast CDR paths of :mod:`adp_tracker.bag.cdr`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

import numpy as np

from adp_tracker import interfaces as itf
from adp_tracker import msgconv
from adp_tracker.bag.cdr import ARRAY, JOINT_STATE, ODOMETRY, PATH, TWIST, FieldDecoder
from adp_tracker.bag.errors import BagError, WarningCode, damage_of
from adp_tracker.bag.reader import RawBag, read_raw
from adp_tracker.rundata import RunData

if TYPE_CHECKING:
    from adp_tracker.path import ReferencePath

__all__ = ['RUN_TOPICS', 'read_run']

RUN_TOPICS = (itf.TOPIC_GROUND_TRUTH, itf.TOPIC_ODOM, itf.TOPIC_JOINT_STATES,
              itf.TOPIC_REFERENCE_PATH, itf.TOPIC_SLIP_STATE, itf.TOPIC_CRITIC_WEIGHTS,
              itf.TOPIC_CMD_VEL)
"""The topics :func:`read_run` reads (others are neither read nor decoded)."""

MsgT = TypeVar('MsgT')
RowT = TypeVar('RowT')
Rows = list[tuple[int, RowT]]  # [(log time ns, row)]


def _find_topic(raw: RawBag, name: str) -> str | None:
    """The bag topic matching ``name`` (exact after '/'-stripping, else a unique suffix)."""
    if raw.topics.get(name):
        return name
    hits = [t for t, msgs in raw.topics.items() if msgs and t.endswith('/' + name)]
    return hits[0] if len(hits) == 1 else None


def _decode(raw: RawBag, name: str, decoder: FieldDecoder[MsgT, RowT]) -> Rows[RowT]:
    """Rows of topic ``name`` (``[]`` if absent, of another type or unreadable)."""
    topic = _find_topic(raw, name)
    if topic is None:
        return []
    decoded = decoder.decode_rows(raw.topics[topic])
    if decoded.other_type is not None:
        raw.warn(WarningCode.WRONG_TYPE, f'topic {topic}: type {decoded.other_type}, expected '
                 f'{decoder.msgtype}; ignored')
    if decoded.undecodable:
        raw.warn(WarningCode.UNDECODABLE, f'topic {topic}: {decoded.undecodable} messages '
                 'could not be deserialized (skipped)')
    return decoded.rows


def _log_times_s(rows: Rows[RowT]) -> np.ndarray:
    return np.array([msgconv.ns_to_s(t) for t, _ in rows], dtype=float)


def _stamp_times_s(stamps_ns: list[int], rows: Rows[RowT]) -> np.ndarray:
    """Header stamps [s] of ``rows``; their log times when every stamp is zero."""
    if not any(stamps_ns):
        stamps_ns = [t_ns for t_ns, _ in rows]
    return np.array([msgconv.ns_to_s(t) for t in stamps_ns], dtype=float)


def _sorted_unique(t: np.ndarray, *arrays: np.ndarray) -> tuple[np.ndarray, ...]:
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


@dataclass(frozen=True)
class _Series:
    """Times [s] and values of one series (empty when its topic gave nothing)."""

    t_s: np.ndarray
    values: np.ndarray


def _read_state(raw: RawBag, missing: list[str]) -> tuple[np.ndarray, np.ndarray, str]:
    """q(t) from ground truth, else odometry: (t_s, q (N, 4) with δ = NaN, state topic)."""
    for topic in (itf.TOPIC_GROUND_TRUTH, itf.TOPIC_ODOM):
        rows = _decode(raw, topic, ODOMETRY)
        if rows:
            t_s, pose = _sorted_unique(_stamp_times_s([r[0] for _, r in rows], rows),
                                       np.array([r[1:] for _, r in rows], dtype=float))
            yaw = pose[:, 2]
            finite = np.isfinite(yaw)
            yaw[finite] = np.unwrap(yaw[finite])
            return t_s, np.column_stack([pose, np.full(t_s.size, np.nan)]), topic
        missing.append(topic)
    return np.zeros(0), np.zeros((0, 4)), ''


def _add_steering(raw: RawBag, t_s: np.ndarray, q: np.ndarray, missing: list[str]) -> None:
    """Fill δ = q[:, 3] from the joint states, interpolated to the state stamps."""
    rows = _decode(raw, itf.TOPIC_JOINT_STATES, JOINT_STATE)
    if not rows:
        missing.append(itf.TOPIC_JOINT_STATES)
        return
    t_delta, delta = _sorted_unique(_stamp_times_s([r[0] for _, r in rows], rows),
                                    np.array([r[1] for _, r in rows]))
    ok = np.isfinite(delta)
    if q.shape[0] and np.any(ok):
        q[:, 3] = np.interp(t_s, t_delta[ok], delta[ok])


def _read_path(raw: RawBag, wheelbase_m: float, speed_m_s: float,
               missing: list[str]) -> ReferencePath | None:
    """The reference from the last recorded path with at least two poses."""
    paths = [m for _, m in _decode(raw, itf.TOPIC_REFERENCE_PATH, PATH) if len(m.poses) >= 2]
    if not paths:
        missing.append(itf.TOPIC_REFERENCE_PATH)
        return None
    from adp_tracker.path import path_from_arrays

    ref_path = None
    try:
        ref_path = path_from_arrays(msgconv.path_to_arrays(paths[-1]),
                                    wheelbase_m=wheelbase_m, speed_m_s=speed_m_s)
    except ValueError as exc:
        raw.warn(WarningCode.UNUSABLE_PATH,
                 f'reference_path: unusable ({exc}); analysing without a path')
    if len(paths) > 1:
        raw.warn(WarningCode.SEVERAL_PATHS,
                 f'reference_path: {len(paths)} paths recorded; the last is used')
    return ref_path


def _read_slip(raw: RawBag, missing: list[str]) -> _Series:
    """Slip on/off over time from the ``active`` entry of slip_state."""
    rows = _decode(raw, itf.TOPIC_SLIP_STATE, ARRAY)
    samples: list[tuple[float, float]] = []
    if rows:
        labels = [label for label in rows[-1][1][0].split(',') if label]
        k = labels.index('active') if 'active' in labels else 0
        samples = [(msgconv.ns_to_s(t), float(r[1][k])) for t, r in rows if len(r[1]) > k]
    if not samples:
        missing.append(itf.TOPIC_SLIP_STATE)
        return _Series(np.zeros(0), np.zeros(0, dtype=bool))
    arr = np.array(samples)
    t_s, active = _sorted_unique(arr[:, 0], arr[:, 1])
    return _Series(t_s, np.nan_to_num(active) > 0.5)


def _read_weights(raw: RawBag, missing: list[str]) -> tuple[_Series, tuple[str, ...]]:
    """Critic weights (K, k) and their labels (from the last message)."""
    rows = _decode(raw, itf.TOPIC_CRITIC_WEIGHTS, ARRAY)
    if not rows:
        missing.append(itf.TOPIC_CRITIC_WEIGHTS)
        return _Series(np.zeros(0), np.zeros((0, 0))), ()
    label, last = rows[-1][1]
    width = last.size
    labels = tuple(x for x in label.split(',') if x)
    if len(labels) != width:
        labels = ()
    kept = [(t, r[1]) for t, r in rows if r[1].size == width]
    if len(kept) < len(rows):
        raw.warn(WarningCode.WEIGHTS_WIDTH, f'critic_weights: {len(rows) - len(kept)} '
                 f'messages with another length than {width} skipped')
    t_s, w = _sorted_unique(_log_times_s(kept),
                            np.array([d for _, d in kept]).reshape(len(kept), width))
    return _Series(t_s, w), labels


def _read_commands(raw: RawBag, missing: list[str]) -> _Series:
    """Commands [v m/s, δ̇ rad/s] from cmd_vel (log time)."""
    rows = _decode(raw, itf.TOPIC_CMD_VEL, TWIST)
    if not rows:
        missing.append(itf.TOPIC_CMD_VEL)
        return _Series(np.zeros(0), np.zeros((0, 2)))
    t_s, cmd = _sorted_unique(_log_times_s(rows), np.array([r for _, r in rows], dtype=float))
    return _Series(t_s, cmd)


def read_run(bag_path: str | Path, *, wheelbase_m: float = 0.8, speed_m_s: float = 0.5,
             strict: bool = False) -> RunData:
    """Read a recorded run into a :class:`RunData`.

    State q(t) from ``ground_truth/odom`` if it has messages, else ``odom`` (header stamps;
    θ unwrapped), δ from ``joint_states`` (``steering_joint``, interpolated to the state
    stamps; NaN without joint states), the reference from the last ``reference_path`` with
    poses (``path.path_from_arrays``, with ``wheelbase_m`` and, for unstamped paths,
    ``speed_m_s``), slip from ``slip_state`` (``active`` entry), weights from
    ``critic_weights`` (labels from the last message), commands from ``cmd_vel``. Unstamped
    topics use the bag's log time (the recorder's clock). Absent topics are listed in
    ``RunData.missing``.

    Raises BagError for a missing/empty/unreadable bag or one without messages; for a
    truncated, corrupted or unfinished file the readable part is returned with
    ``RunData.warnings`` (or, with ``strict``, BagError with ``.partial`` = that RunData and
    ``.warnings`` = the warnings of a code in ``errors.DAMAGE_CODES``).
    """
    raw = read_raw(bag_path, topics=RUN_TOPICS)
    if raw.total_messages == 0:
        problem = '; '.join(map(str, raw.warnings)) or 'no messages'
        raise BagError(f'bag {bag_path} contains no messages ({problem})')
    missing: list[str] = []
    t_s, q, state_topic = _read_state(raw, missing)
    _add_steering(raw, t_s, q, missing)
    ref_path = _read_path(raw, wheelbase_m, speed_m_s, missing)
    slip = _read_slip(raw, missing)
    weights, weight_labels = _read_weights(raw, missing)
    cmd = _read_commands(raw, missing)
    state_note = f'state from {state_topic}' if state_topic else 'no state topic'
    run = RunData(
        t_s=t_s, q=q, path=ref_path, slip_t_s=slip.t_s, slip_active=slip.values,
        weights_t_s=weights.t_s, weights=weights.values, weight_labels=weight_labels,
        cmd_t_s=cmd.t_s, cmd=cmd.values, source=f'bag {bag_path} ({state_note})',
        missing=tuple(missing), warnings=tuple(map(str, raw.warnings)))
    damage = damage_of(raw.warnings)
    if strict and damage:
        raise BagError(f'bag {bag_path}: ' + '; '.join(map(str, damage)), partial=run,
                       warnings=damage)
    return run
