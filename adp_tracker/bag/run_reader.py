"""A recorded bag → one :class:`~adp_tracker.core.rundata.RunData` per run it holds.

Any rosbag2 bag (sqlite3 or MCAP): the topics of each role are named (:class:`TopicMapping`)
or found by type (:func:`~adp_tracker.bag.topics.resolve_topics`); the state comes from
odometry or from /tf (:mod:`.tf`); a bag spanning a restart is split into runs
(:mod:`.restarts`); a path that changed during a run is kept as versions (replans). Every
choice is said in ``RunData.notes``; problems in ``RunData.warnings``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from adp_tracker.bag import cdr
from adp_tracker.bag.errors import BagError, BagWarning, WarningCode, damage_of
from adp_tracker.bag.reader import ORDER_LOG_TIME, RawBag, read_raw
from adp_tracker.bag.restarts import (
    DEFAULT_MAX_SPEED_M_S,
    RESTART_JUMP_M,
    RunSplit,
    find_restarts,
)
from adp_tracker.bag.series import (
    LogClock,
    Rows,
    commands_series,
    decode_topic,
    path_versions,
    pose_samples,
    reference_series,
    sorted_unique,
    stamped_times,
)
from adp_tracker.bag.tf import PoseSamples, TfChain, collect_edges, compose, find_chain
from adp_tracker.bag.topics import ResolvedTopics, TopicMapping, joint_choice, resolve_topics
from adp_tracker.core import interfaces as itf
from adp_tracker.core.rundata import PathVersion, RunData

__all__ = ['BagRuns', 'read_run', 'read_runs']

_CMD_DECODERS: dict[str, cdr.FieldDecoder[Any, Any]] = {
    d.msgtype: d for d in (cdr.TWIST, cdr.TWIST_STAMPED, cdr.ACKERMANN_STAMPED, cdr.ACKERMANN)}


@dataclass(frozen=True)
class BagRuns:
    """The runs of a bag in recording order, the restarts between them, the topics read."""

    runs: tuple[RunData, ...]
    split: RunSplit
    topics: ResolvedTopics


@dataclass
class _Decoded:
    """Every topic of a bag decoded once (all runs together), with notes and warnings."""

    state: PoseSamples
    state_note: str
    chain: TfChain | None
    edges: dict[tuple[str, str], PoseSamples]
    joints: Rows[tuple[int, float]]
    paths: Rows[Any]
    cmd: Rows[Any]
    slip: Rows[tuple[str, np.ndarray]]
    weights: Rows[tuple[str, np.ndarray]]
    notes: list[str]
    warnings: list[BagWarning]
    #: the controller's tracking_error (path following's reference point)
    errors: Rows[tuple[str, np.ndarray]] | None = None


def _prefix(frame: str) -> str:
    """A fleet robot's frame prefix: ``robot1/`` of ``robot1/odom`` ('' for ``odom``)."""
    frame = frame.strip('/')
    return frame[:frame.rindex('/') + 1] if '/' in frame else ''


def _first_frame(raw: RawBag, topic: str | None) -> str:
    """``header.frame_id`` of the first message of ``topic`` ('' if unknown)."""
    msgs = raw.topics.get(topic or '')
    if not msgs:
        return ''
    try:
        msg: Any = cdr.typestore().deserialize_cdr(msgs[0][2], msgs[0][1])
        return str(msg.header.frame_id)
    except Exception:  # noqa: BLE001 - only for a note: an unreadable message says nothing
        return ''


def _state(raw: RawBag, topics: ResolvedTopics, out: _Decoded) -> None:
    """The state samples (odometry, or the /tf chain's driver edge) in reading order."""
    if topics.pose_from_tf is not None:
        msgs: dict[bool, list[tuple[int, int, list[cdr.TransformRow]]]] = {True: [], False: []}
        for topic in topics.tf:
            r = decode_topic(raw, topic, cdr.TF, out.warnings)
            msgs[topic.endswith('tf_static')].extend(
                zip(r.seq.tolist(), r.log_ns.tolist(), r.rows, strict=True))
        out.edges = collect_edges(msgs[False], msgs[True])
        out.chain = find_chain(out.edges, *topics.pose_from_tf)
        out.state = out.edges[out.chain.driver]
        out.state_note = f'/tf {out.chain.describe()}'
        out.notes.insert(0, f'state: /tf {out.chain.describe()} (from '
                            f'{", ".join("/" + t for t in topics.tf)})')
        return
    out.state = pose_samples(decode_topic(raw, topics.state.topic, cdr.ODOMETRY, out.warnings))
    out.state_note = topics.state.topic or ''


def _joints(raw: RawBag, topics: ResolvedTopics, out: _Decoded) -> None:
    msgs = raw.topics.get(topics.joints.topic or '')
    if not msgs:
        return
    try:
        first: Any = cdr.typestore().deserialize_cdr(msgs[0][2], msgs[0][1])
        names = [str(n) for n in first.name]
    except Exception:  # noqa: BLE001 - the decoder below counts undecodable messages
        names = []
    joint, why = joint_choice(names, topics.steer_joint)
    out.notes.append(why)
    if joint is not None:
        out.joints = decode_topic(raw, topics.joints.topic, cdr.joint_decoder(joint),
                                  out.warnings)


def _decode_all(raw: RawBag, topics: ResolvedTopics, errors_topic: str | None) -> _Decoded:
    none: Rows[Any] = Rows([], np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
    out = _Decoded(PoseSamples(*(np.zeros(0),) * 4, none.seq, none.log_ns, False), '', None,
                   {}, none, none, none, none, none, topics.notes(), list(topics.warnings))
    _state(raw, topics, out)
    _joints(raw, topics, out)
    out.paths = decode_topic(raw, topics.path.topic, cdr.PATH, out.warnings)
    if topics.cmd.topic is not None:
        out.cmd = decode_topic(raw, topics.cmd.topic, _CMD_DECODERS[topics.cmd.msgtype],
                               out.warnings)
    out.slip = decode_topic(raw, topics.slip, cdr.ARRAY, out.warnings)
    out.weights = decode_topic(raw, topics.weights, cdr.ARRAY, out.warnings)
    out.errors = decode_topic(raw, errors_topic, cdr.ARRAY, out.warnings)
    state_frame = (out.chain.parent if out.chain is not None
                   else _first_frame(raw, topics.state.topic))
    path_frame = _first_frame(raw, topics.path.topic)
    if state_frame and path_frame and state_frame.lstrip('/') != path_frame.lstrip('/'):
        out.warnings.append(BagWarning(WarningCode.FRAME_MISMATCH, (
            f'the path is in frame {path_frame}, the state in {state_frame}: the errors assume '
            f'they coincide (--pose-from-tf {path_frame} {_prefix(path_frame)}{itf.BASE_FRAME} '
            'gives the state in the path frame)')))
    if topics.pose_from_tf is None and topics.state.topic is not None \
            and not topics.ground_truth:
        out.notes.append(f'no ground truth: the odometry /{topics.state.topic} is the state '
                         '(errors are relative to the robot\'s own estimate)')
    elif out.chain is not None:
        out.notes.append(f'no ground truth: the /tf pose {out.chain.describe()} is the state')
    return out


def _run_state(d: _Decoded, split: RunSplit, r: int, notes: list[str]) -> PoseSamples:
    """The state samples of run ``r`` (composed along the /tf chain if there is one)."""
    if d.chain is None:
        return d.state.select(split.assign(d.state.seq, d.state.log_ns) == r)
    edges = {e: s.select(split.assign(s.seq, s.log_ns) == r) for e, s in d.edges.items()}
    pose, dropped = compose(d.chain, edges)
    if dropped:
        notes.append(f'state: {dropped} /tf samples before the first transform of every edge '
                     f'of {d.chain.describe()} were dropped')
    return pose


def _following(rows: Rows[Any] | None, clock: LogClock, versions: list[PathVersion],
               t_s: np.ndarray, q: np.ndarray, mode: str, notes: list[str]
               ) -> tuple[str, np.ndarray, np.ndarray]:
    """The run's tracking mode and the reference it recorded (``mode``: auto, time, path).

    auto: path following when the controller published its reference arc length, or when
    every path version is unstamped (the controller node's default ``tracking_mode`` auto
    follows those); else time.
    """
    t_ref, s_ref, how = (reference_series(rows, clock, versions, t_s, q) if rows
                         else (np.zeros(0), np.zeros(0), ''))
    if mode == 'auto':
        unstamped = bool(versions) and not any(v.path.stamped for v in versions)
        mode = 'path' if how.startswith('the controller') or unstamped else 'time'
    if mode == 'time':
        return 'time', np.zeros(0), np.zeros(0)
    if how:
        notes.append(f'path following: the errors are against the reference point the '
                     f'controller tracked ({how}, /{itf.TOPIC_TRACKING_ERROR})')
    else:
        notes.append(f'path following, but no usable /{itf.TOPIC_TRACKING_ERROR}: the errors '
                     'are against the path\'s clock schedule')
    return 'path', t_ref, s_ref


def _build_run(d: _Decoded, split: RunSplit, r: int, *, wheelbase_m: float, speed_m_s: float,
               source: str, topics: ResolvedTopics, in_force: PathVersion | None,
               tracking_mode: str = 'auto') -> RunData:
    """The RunData of run ``r`` (0-based) of ``split``; ``in_force``: the previous run's path."""
    from adp_tracker.path import path_from_arrays

    def mine(rows: Rows[Any]) -> Rows[Any]:
        return rows.take(split.assign(rows.seq, rows.log_ns) == r)

    notes, warnings, missing = list(d.notes), list(d.warnings), []
    pose = _run_state(d, split, r, notes)
    t_s, x, y, yaw = sorted_unique(pose.t_s, pose.x, pose.y, pose.yaw)
    finite = np.isfinite(yaw)
    yaw[finite] = np.unwrap(yaw[finite])
    q = np.column_stack([x, y, yaw, np.full(t_s.size, np.nan)])
    clock = LogClock(pose.t_s, pose.log_ns)
    if not clock.identity:
        notes.append('log times are not on the state clock: they are mapped to it along the '
                     'state samples')
    joints = mine(d.joints)
    if joints:
        t_j, delta = sorted_unique(
            stamped_times(np.array([j[0] for j in joints.rows]), joints.log_ns, clock),
            np.array([j[1] for j in joints.rows], dtype=float))
        ok = np.isfinite(delta)
        if t_s.size and np.any(ok):
            q[:, 3] = np.interp(t_s, t_j[ok], delta[ok])
    else:
        missing.append(itf.TOPIC_JOINT_STATES)
    versions = path_versions(mine(d.paths), clock, topics.path.topic or '',
                             wheelbase_m=wheelbase_m, speed_m_s=speed_m_s,
                             build=path_from_arrays, warnings=warnings)
    if not versions and in_force is not None:
        versions = [PathVersion(-np.inf, in_force.path, in_force.label)]
        notes.append(f'path: none published in run {r + 1}; the one in force at the end of '
                     f'run {r} is used ({in_force.label})')
    if not versions:
        missing.append(itf.TOPIC_REFERENCE_PATH)
    elif len(versions) > 1:
        warnings.append(BagWarning(WarningCode.SEVERAL_PATHS, (
            f'/{topics.path.topic}: {len(versions)} path versions (replans), each applied from '
            'its time on')))
    mode, ref_t, ref_s = _following(mine(d.errors) if d.errors is not None else None, clock,
                                    versions, t_s, q, tracking_mode, notes)
    cmd_t, cmd = commands_series(mine(d.cmd), topics.cmd.msgtype, clock, notes)
    if not cmd_t.size:
        missing.append(itf.TOPIC_CMD_VEL)
    slip_t, slip_on = _slip(mine(d.slip), clock, missing)
    w_t, w, labels = _weights(mine(d.weights), clock, missing, warnings)
    if not topics.ground_truth:
        missing.insert(0, itf.TOPIC_GROUND_TRUTH)
        if not t_s.size and topics.state.topic is None and d.chain is None:
            missing.insert(1, itf.TOPIC_ODOM)
    if split.n_runs > 1:
        warnings.append(BagWarning(WarningCode.SEVERAL_RUNS, (
            f'the bag holds {split.n_runs} runs ('
            + '; '.join(rs.describe() for rs in split.restarts) + f'): this is run {r + 1}')))
    notes.extend(split.notes)
    state_note = f'state from {d.state_note}' if d.state_note else 'no state topic'
    run_note = f', run {r + 1} of {split.n_runs}' if split.n_runs > 1 else ''
    return RunData(
        t_s=t_s, q=q, path_versions=tuple(versions), slip_t_s=slip_t, slip_active=slip_on,
        weights_t_s=w_t, weights=w, weight_labels=labels, cmd_t_s=cmd_t, cmd=cmd,
        source=f'bag {source} ({state_note}{run_note})', missing=tuple(missing),
        warnings=tuple(map(str, warnings)), ground_truth=topics.ground_truth,
        notes=tuple(notes), tracking_mode=mode, reference_t_s=ref_t, reference_s_m=ref_s)


def _slip(rows: Rows[tuple[str, np.ndarray]], clock: LogClock, missing: list[str]
          ) -> tuple[np.ndarray, np.ndarray]:
    """Slip on/off over time from the ``active`` entry of slip_state."""
    samples: list[tuple[float, float]] = []
    if rows:
        labels = [label for label in rows.rows[-1][0].split(',') if label]
        k = labels.index('active') if 'active' in labels else 0
        times = clock(rows.log_ns)
        samples = [(float(t), float(v[k])) for t, (_, v) in zip(times, rows.rows, strict=True)
                   if len(v) > k]
    if not samples:
        missing.append(itf.TOPIC_SLIP_STATE)
        return np.zeros(0), np.zeros(0, dtype=bool)
    arr = np.array(samples)
    t_s, active = sorted_unique(arr[:, 0], arr[:, 1])
    return t_s, np.nan_to_num(active) > 0.5


def _weights(rows: Rows[tuple[str, np.ndarray]], clock: LogClock, missing: list[str],
             warnings: list[BagWarning]) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    """Critic weights (K, k) over time and their labels (from the last message)."""
    if not rows:
        missing.append(itf.TOPIC_CRITIC_WEIGHTS)
        return np.zeros(0), np.zeros((0, 0)), ()
    label, last = rows.rows[-1]
    width = last.size
    labels = tuple(x for x in label.split(',') if x)
    if len(labels) != width:
        labels = ()
    keep = np.array([r[1].size == width for r in rows.rows])
    if not np.all(keep):
        warnings.append(BagWarning(WarningCode.WEIGHTS_WIDTH, (
            f'critic_weights: {int(np.sum(~keep))} messages with another length than {width} '
            'skipped')))
    kept = rows.take(keep)
    t_s, w = sorted_unique(clock(kept.log_ns),
                           np.array([r[1] for r in kept.rows]).reshape(len(kept), width))
    return t_s, w, labels


def read_runs(bag_path: str | Path, *, mapping: TopicMapping | None = None,
              wheelbase_m: float = 0.8, speed_m_s: float = 0.5, strict: bool = False,
              max_speed_m_s: float = DEFAULT_MAX_SPEED_M_S, restart_jump_m: float = RESTART_JUMP_M,
              split: bool = True, tracking_mode: str = 'auto') -> BagRuns:
    """Read every run of a bag (see the module docstring and docs/analysis.md).

    ``tracking_mode`` (auto, time, path) says how the run's controller advanced its reference
    (auto: path following when its tracking_error carries ``reference_s_m`` or every path
    version is unstamped); in path following the errors are measured against the reference
    point it tracked (``RunData.reference_s_m``).

    ``mapping`` names topics (others are found by type); ``wheelbase_m`` and ``speed_m_s``
    (for unstamped paths) build the reference; ``max_speed_m_s`` bounds the motion between
    two state samples and a jump beyond it of at least ``restart_jump_m`` is a restart
    (:mod:`.restarts`); ``split=False`` reads the bag as one run.

    Raises BagError for a missing/empty/unreadable bag, one without messages, or a named
    topic that is absent or of an unusable type; for a truncated, corrupted or unfinished
    file the readable part is returned with warnings (or, with ``strict``, BagError with
    ``.partial`` = the last run and ``.warnings`` = the damage warnings).
    """
    if tracking_mode not in ('auto', 'time', 'path'):
        raise ValueError(f'tracking_mode: expected auto, time or path, got {tracking_mode!r}')
    chosen: list[ResolvedTopics] = []
    errors_topic: list[str | None] = [None]

    def select(types: Any, counts: Any) -> list[str]:
        chosen.append(resolve_topics(types, counts, mapping))
        errors_topic[0] = next((t for t in types if t.lstrip('/') == itf.TOPIC_TRACKING_ERROR
                                and types[t] == cdr.ARRAY.msgtype), None)
        return chosen[-1].to_read() + ([errors_topic[0]] if errors_topic[0] else [])

    raw = read_raw(bag_path, select=select)
    if raw.total_messages == 0 or not chosen:
        problem = '; '.join(map(str, raw.warnings)) or 'no messages'
        raise BagError(f'bag {bag_path} contains no messages ({problem})')
    topics = chosen[-1]
    decoded = _decode_all(raw, topics, errors_topic[0])
    decoded.warnings[:0] = raw.warnings
    state = decoded.state
    runs_split = RunSplit()
    if split:
        runs_split = find_restarts(state.t_s, state.x, state.y, state.seq, state.log_ns,
                                   max_speed_m_s=max_speed_m_s, restart_jump_m=restart_jump_m)
        if raw.order == ORDER_LOG_TIME and runs_split.notes:
            decoded.notes.append('this storage gives messages in log-time order only')
    built: list[RunData] = []
    for r in range(runs_split.n_runs):
        in_force = built[-1].path_versions[-1] if built and built[-1].path_versions else None
        built.append(_build_run(decoded, runs_split, r, wheelbase_m=wheelbase_m,
                                speed_m_s=speed_m_s, source=str(bag_path), topics=topics,
                                in_force=in_force, tracking_mode=tracking_mode))
    runs = tuple(built)
    damage = damage_of(raw.warnings)
    if strict and damage:
        raise BagError(f'bag {bag_path}: ' + '; '.join(map(str, damage)), partial=runs[-1],
                       warnings=damage)
    return BagRuns(runs, runs_split, topics)


def read_run(bag_path: str | Path, *, mapping: TopicMapping | None = None,
             wheelbase_m: float = 0.8, speed_m_s: float = 0.5, strict: bool = False,
             max_speed_m_s: float = DEFAULT_MAX_SPEED_M_S, restart_jump_m: float = RESTART_JUMP_M,
             split: bool = True, run: int = -1, tracking_mode: str = 'auto') -> RunData:
    """One run of a bag (:func:`read_runs`): the last by default (``run`` indexes the runs).

    For this package's own recorder the state is ``ground_truth/odom`` if it has messages,
    else ``odom`` (header stamps; θ unwrapped), δ from ``joint_states``
    (``steering_joint``, interpolated to the state stamps; NaN without joint states), the
    reference from ``reference_path``, slip from ``slip_state`` (``active`` entry), weights
    from ``critic_weights``, commands from ``cmd_vel``; absent topics in ``missing``.
    """
    runs = read_runs(bag_path, mapping=mapping, wheelbase_m=wheelbase_m, speed_m_s=speed_m_s,
                     strict=strict, max_speed_m_s=max_speed_m_s, restart_jump_m=restart_jump_m,
                     split=split, tracking_mode=tracking_mode).runs
    if not -len(runs) <= run < len(runs):
        raise BagError(f'bag {bag_path}: run {run} does not exist (the bag holds {len(runs)} '
                       f'run{"s" if len(runs) > 1 else ""})')
    return runs[run]
