"""rosbag2 (MCAP) writing and reading for the recorder and the offline analysis (ROS-free).

Only rosbags and mcap are used here, never rclpy: ``python -m adp_tracker.analysis`` runs
without a ROS installation.

Writing (:class:`BagWriter`): a rosbag2 directory ``<path>/`` with ``<name>.mcap`` and, on
close, ``metadata.yaml``. Messages are buffered in MCAP chunks; a chunk is written and the
file flushed when it reaches ``chunk_size_bytes`` or when its oldest message is
``flush_period_s`` (wall time) old, so a crash (SIGKILL) loses at most the pending chunk.
Chunks carry a CRC32 of their content so corruption is detected on reading.

Reading (:func:`read_run`): a bag directory (with or without ``metadata.yaml``) or a
``.mcap`` file → :class:`~adp_tracker.rundata.RunData`. Finished bags are read with the
rosbags reader; a file the rosbags reader refuses (unfinished: no footer after a SIGKILL,
truncated, corrupted) is scanned record by record with the ``mcap`` stream reader up to the
first unreadable record (a chunk failing its CRC is skipped). Problems are raised as
:class:`BagError` or, where data could be recovered and ``strict`` is False, reported in
``RunData.warnings``. The fields read_run needs are taken straight from the CDR bytes for the
high-rate types (odometry, joint states, Float64MultiArray, Twist); anything else, or any
message those fast paths cannot parse, goes through the rosbags decoder.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from functools import cache
from io import BytesIO
import math
from pathlib import Path
import struct
import time
from typing import Any
from zlib import crc32

import numpy as np
from rosbags.interfaces import (
    Connection,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import (
    McapWriter,
    PendingChunk,
    write_record,
    write_uint16,
    write_uint32,
    write_uint64,
)
from rosbags.typesys import Stores, get_typestore

from adp_tracker import interfaces as itf
from adp_tracker import msgconv
from adp_tracker.rundata import RunData

ROSBAG_VERSION = 9
DEFAULT_CHUNK_SIZE_BYTES = 256 * 1024
DEFAULT_FLUSH_PERIOD_S = 1.0


class BagError(RuntimeError):
    """A bag cannot be read (or written) as asked; ``partial`` holds what could be recovered."""

    def __init__(self, message: str, partial: RunData | None = None) -> None:
        super().__init__(message)
        self.partial = partial


@cache
def typestore() -> Any:
    """The ROS 2 Jazzy typestore of rosbags (message classes, CDR (de)serialization)."""
    return get_typestore(Stores.ROS2_JAZZY)


def make_qos(reliable: bool = True, transient_local: bool = False, depth: int = 10) -> Qos:
    """A rosbags QoS profile (as stored in the bag's offered_qos_profiles)."""
    zero = QosTime(0, 0)
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=int(depth),
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        deadline=zero,
        lifespan=zero,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=zero,
        avoid_ros_namespace_conventions=False,
    )


def topic_qos(topic: str) -> Qos:
    """The QoS the project publishes ``topic`` with: latched for the reference path."""
    latched = topic.lstrip('/') == itf.TOPIC_REFERENCE_PATH
    return make_qos(reliable=True, transient_local=latched, depth=1 if latched else 10)


# --------------------------------------------------------------------------------- writing


class _ChunkedMcapWriter(McapWriter):
    """rosbags' MCAP storage with a configurable chunk size, chunk CRCs and time flushing."""

    chunk_size_bytes: int = DEFAULT_CHUNK_SIZE_BYTES
    flush_period_s: float = DEFAULT_FLUSH_PERIOD_S
    _chunk_opened_wall: float | None = None

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        if self._chunk_opened_wall is None:
            self._chunk_opened_wall = time.monotonic()
        self.message_start_time = min(timestamp, self.message_start_time)
        self.message_end_time = max(timestamp, self.message_end_time)
        self.channel_stats[connection.id] += 1
        chunk = self.chunk
        chunk.message_start_time = min(timestamp, chunk.message_start_time)
        chunk.message_end_time = max(timestamp, chunk.message_end_time)
        chunk.msgs[connection.id].append((timestamp, chunk.bio.tell()))
        bio = chunk.bio  # a Message record (opcode 0x05) written in place
        bio.write(b'\x05')
        write_uint64(bio, 22 + len(data))
        write_uint16(bio, connection.id)
        write_uint32(bio, 0)
        write_uint64(bio, timestamp)
        write_uint64(bio, timestamp)
        bio.write(data)
        self.maybe_flush()

    def maybe_flush(self) -> None:
        """Close the pending chunk when it is big or old enough."""
        if not self.chunk.msgs:
            return
        old = (self._chunk_opened_wall is not None
               and time.monotonic() - self._chunk_opened_wall >= self.flush_period_s)
        if old or self.chunk.bio.tell() >= self.chunk_size_bytes:
            self.flush()

    def flush(self) -> None:
        """Write the pending chunk (if it holds messages) and flush the file to the OS."""
        if self.chunk.msgs:
            self.close_chunk()
        self._chunk_opened_wall = None
        self.bio.flush()

    def close_chunk(self) -> None:
        # As rosbags' close_chunk, plus the CRC32 of the uncompressed chunk content.
        raw = self.chunk.bio.getvalue()
        rec = BytesIO()
        write_uint64(rec, self.chunk.message_start_time)
        write_uint64(rec, self.chunk.message_end_time)
        write_uint64(rec, len(raw))
        write_uint32(rec, crc32(raw))
        compressed = self.compressor(raw)
        _write_string(rec, self.compression)
        write_uint64(rec, len(compressed))
        rec.write(compressed)
        chunk_start = self.bio.tell()
        write_record(self.bio, 0x06, rec)
        chunk_end = self.bio.tell()
        offsets: list[tuple[int, int]] = []
        for cid, msgs in self.chunk.msgs.items():
            offsets.append((cid, self.bio.tell()))
            rec = BytesIO()
            write_uint16(rec, cid)
            write_uint32(rec, len(msgs) * 16)
            for ts, offset in msgs:
                write_uint64(rec, ts)
                write_uint64(rec, offset)
            write_record(self.bio, 0x07, rec)
        rec = BytesIO()
        write_uint64(rec, self.chunk.message_start_time)
        write_uint64(rec, self.chunk.message_end_time)
        write_uint64(rec, chunk_start)
        write_uint64(rec, chunk_end - chunk_start)
        write_uint32(rec, len(offsets) * 10)
        for cid, offset in offsets:
            write_uint16(rec, cid)
            write_uint64(rec, offset)
        write_uint64(rec, self.bio.tell() - chunk_end)
        _write_string(rec, self.compression)
        write_uint64(rec, len(compressed))
        write_uint64(rec, len(raw))
        self.chunks.append(rec)
        self.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))


def _write_string(bio: Any, text: str) -> None:
    raw = text.encode()
    write_uint32(bio, len(raw))
    bio.write(raw)


class _Writer(Writer):
    STORAGE_PLUGINS = {StoragePlugin.MCAP: _ChunkedMcapWriter}  # noqa: RUF012


class BagWriter:
    """Incremental rosbag2 MCAP writer of serialized (CDR) messages.

    ``path`` is the bag directory to create; it must not exist (BagError). Topics are added
    with :meth:`add_topic` (message type as in ``interfaces.MSG_TYPES``), messages written
    with :meth:`write` (raw CDR) or :meth:`write_msg` (a rosbags message object).
    :meth:`close` is idempotent and writes the MCAP summary and ``metadata.yaml``.
    """

    def __init__(self, path: str | Path, *, chunk_size_bytes: int = DEFAULT_CHUNK_SIZE_BYTES,
                 flush_period_s: float = DEFAULT_FLUSH_PERIOD_S) -> None:
        if chunk_size_bytes < 1024:
            raise ValueError(f'chunk_size_bytes: must be >= 1024, got {chunk_size_bytes}')
        if not flush_period_s > 0.0:
            raise ValueError(f'flush_period_s: must be > 0, got {flush_period_s}')
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f'bag path {self.path} exists already; not overwriting it')
        self._writer = _Writer(self.path, version=ROSBAG_VERSION,
                               storage_plugin=StoragePlugin.MCAP)
        try:
            self._writer.open()
        except Exception as exc:
            raise BagError(f'cannot create bag {self.path}: {exc}') from exc
        storage = self._writer.storage
        assert isinstance(storage, _ChunkedMcapWriter)
        storage.chunk_size_bytes = int(chunk_size_bytes)
        storage.flush_period_s = float(flush_period_s)
        self._storage = storage
        self._connections: dict[str, Connection] = {}
        self._types: dict[str, str] = {}
        self.message_count = 0
        self.closed = False

    @property
    def mcap_path(self) -> Path:
        """The .mcap file inside the bag directory."""
        return self._storage.path

    def add_topic(self, topic: str, msgtype: str, qos: Qos | None = None) -> None:
        """Register ``topic`` (idempotent for the same type; another type raises BagError)."""
        self._check_open()
        if topic in self._connections:
            if self._types[topic] != msgtype:
                raise BagError(f'topic {topic}: already recorded as {self._types[topic]}, '
                               f'not {msgtype}')
            return
        try:
            conn = self._writer.add_connection(
                topic, msgtype, typestore=typestore(),
                offered_qos_profiles=[qos if qos is not None else topic_qos(topic)])
        except Exception as exc:  # KeyError, rosbags' TypesysError and the like
            raise BagError(f'topic {topic}: unknown message type {msgtype} ({exc})') from exc
        self._connections[topic] = conn
        self._types[topic] = msgtype

    def write(self, topic: str, timestamp_ns: int, data: bytes | memoryview) -> None:
        """Append one serialized message received at ``timestamp_ns`` (log time)."""
        self._check_open()
        conn = self._connections.get(topic)
        if conn is None:
            raise BagError(f'topic {topic}: not added to the bag (call add_topic first)')
        if timestamp_ns < 0:
            raise BagError(f'topic {topic}: negative timestamp {timestamp_ns} ns')
        self._writer.write(conn, int(timestamp_ns), data)
        self.message_count += 1

    def write_msg(self, topic: str, timestamp_ns: int, msg: Any) -> None:
        """Serialize a rosbags message (``typestore().types[...]``) and append it."""
        if topic not in self._connections:
            self.add_topic(topic, msg.__msgtype__)
        self.write(topic, timestamp_ns, typestore().serialize_cdr(msg, msg.__msgtype__))

    def flush(self) -> None:
        """Write the pending chunk now (bounded loss on a crash)."""
        if not self.closed:
            self._storage.flush()

    def maybe_flush(self) -> None:
        """Flush if the pending chunk is older than ``flush_period_s`` (call from a timer)."""
        if not self.closed:
            self._storage.maybe_flush()

    def close(self) -> None:
        """Finish the bag (summary, metadata.yaml); safe to call more than once."""
        if self.closed:
            return
        self.closed = True
        self._writer.close()

    def _check_open(self) -> None:
        if self.closed:
            raise BagError(f'bag {self.path} is closed')

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ------------------------------------------------------------- rosbags message builders


def _stamp(t_s: float) -> Any:
    sec, nanosec = msgconv.s_to_sec_nanosec(t_s)
    return typestore().types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec)


def _header(t_s: float, frame_id: str = itf.ODOM_FRAME) -> Any:
    return typestore().types['std_msgs/msg/Header'](stamp=_stamp(t_s), frame_id=frame_id)


def _pose(x: float, y: float, yaw: float) -> Any:
    t = typestore().types
    qx, qy, qz, qw = msgconv.yaw_to_quaternion(yaw)
    return t['geometry_msgs/msg/Pose'](
        position=t['geometry_msgs/msg/Point'](x=float(x), y=float(y), z=0.0),
        orientation=t['geometry_msgs/msg/Quaternion'](x=qx, y=qy, z=qz, w=qw))


def _vector3(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> Any:
    return typestore().types['geometry_msgs/msg/Vector3'](x=float(x), y=float(y), z=float(z))


def twist_msg(speed_m_s: float, steer_rate_rad_s: float) -> Any:
    """``cmd_vel`` as a rosbags message (linear.x = v, angular.z = δ̇)."""
    return typestore().types['geometry_msgs/msg/Twist'](
        linear=_vector3(speed_m_s), angular=_vector3(z=steer_rate_rad_s))


def odometry_msg(t_s: float, x_m: float, y_m: float, yaw_rad: float,
                 speed_m_s: float = 0.0, yaw_rate_rad_s: float = 0.0) -> Any:
    """``nav_msgs/Odometry`` as a rosbags message."""
    t = typestore().types
    return t['nav_msgs/msg/Odometry'](
        header=_header(t_s), child_frame_id=itf.BASE_FRAME,
        pose=t['geometry_msgs/msg/PoseWithCovariance'](
            pose=_pose(x_m, y_m, yaw_rad), covariance=np.zeros(36)),
        twist=t['geometry_msgs/msg/TwistWithCovariance'](
            twist=t['geometry_msgs/msg/Twist'](
                linear=_vector3(speed_m_s), angular=_vector3(z=yaw_rate_rad_s)),
            covariance=np.zeros(36)))


def joint_state_msg(t_s: float, steer_rad: float) -> Any:
    """``sensor_msgs/JointState`` with the steering joint's position as a rosbags message."""
    return typestore().types['sensor_msgs/msg/JointState'](
        header=_header(t_s, itf.BASE_FRAME), name=[itf.STEERING_JOINT],
        position=np.array([float(steer_rad)]), velocity=np.zeros(0), effort=np.zeros(0))


def labelled_array_msg(labels: Sequence[str], values: Sequence[float]) -> Any:
    """A labelled ``Float64MultiArray`` (as ``rosutil.labelled_array``) as a rosbags message."""
    t = typestore().types
    dim = t['std_msgs/msg/MultiArrayDimension'](
        label=','.join(labels), size=len(values), stride=len(values))
    return t['std_msgs/msg/Float64MultiArray'](
        layout=t['std_msgs/msg/MultiArrayLayout'](dim=[dim], data_offset=0),
        data=np.asarray(values, dtype=float))


def path_msg(t_s: float, arrays: dict[str, np.ndarray]) -> Any:
    """``nav_msgs/Path`` from arrays ``t_s, x_m, y_m, yaw_rad`` (as ``to_arrays`` returns)."""
    t = typestore().types
    poses = [
        t['geometry_msgs/msg/PoseStamped'](header=_header(float(ts)), pose=_pose(x, y, yaw))
        for ts, x, y, yaw in zip(arrays['t_s'], arrays['x_m'], arrays['y_m'],
                                 arrays['yaw_rad'], strict=True)
    ]
    return t['nav_msgs/msg/Path'](header=_header(t_s), poses=poses)


def pose_stamped_msg(t_s: float, x_m: float, y_m: float, yaw_rad: float) -> Any:
    """``geometry_msgs/PoseStamped`` as a rosbags message."""
    return typestore().types['geometry_msgs/msg/PoseStamped'](
        header=_header(t_s), pose=_pose(x_m, y_m, yaw_rad))


def float64_msg(value: float) -> Any:
    """``std_msgs/Float64`` as a rosbags message."""
    return typestore().types['std_msgs/msg/Float64'](data=float(value))


def string_msg(text: str) -> Any:
    """``std_msgs/String`` as a rosbags message."""
    return typestore().types['std_msgs/msg/String'](data=str(text))


def write_run(run: RunData, path: str | Path, *, path_spacing_m: float = 0.05,
              state_topic: str = itf.TOPIC_GROUND_TRUTH) -> Path:
    """Write ``run`` as a bag with the project's topics (for tests and batch archives).

    State samples go to ``state_topic`` (and joint_states), the path (once, at the start)
    to reference_path, slip/weights/commands to their topics; log time = sample time.
    """
    t0 = min([float(a[0]) for a in (run.t_s, run.cmd_t_s, run.slip_t_s, run.weights_t_s)
              if a.size] or [0.0])
    shift = max(0.0, -t0)

    def ns(t_s: float) -> int:
        return int(round((t_s + shift) * 1e9))

    with BagWriter(path) as bag:
        if run.path is not None:
            bag.write_msg(itf.TOPIC_REFERENCE_PATH, ns(t0),
                          path_msg(t0, run.path.to_arrays(path_spacing_m)))
        events: list[tuple[float, int, str, Any]] = []
        for i, t in enumerate(run.t_s):
            x, y, theta, delta = run.q[i]
            events.append((t, 0, state_topic, odometry_msg(t, x, y, theta)))
            if np.isfinite(delta):
                events.append((t, 1, itf.TOPIC_JOINT_STATES, joint_state_msg(t, delta)))
        for t, u in zip(run.cmd_t_s, run.cmd, strict=True):
            events.append((t, 2, itf.TOPIC_CMD_VEL, twist_msg(u[0], u[1])))
        for t, active in zip(run.slip_t_s, run.slip_active, strict=True):
            values = [float(active)] + [0.0] * (len(itf.SLIP_STATE_LABELS) - 1)
            events.append((t, 3, itf.TOPIC_SLIP_STATE,
                           labelled_array_msg(itf.SLIP_STATE_LABELS, values)))
        for t, w in zip(run.weights_t_s, run.weights, strict=True):
            events.append((t, 4, itf.TOPIC_CRITIC_WEIGHTS,
                           labelled_array_msg(run.weight_labels, w)))
        events.sort(key=lambda e: (e[0], e[1]))
        for t, _, topic, msg in events:
            bag.write_msg(topic, ns(t), msg)
    return Path(path)


# --------------------------------------------------------------------------------- reading


@dataclass
class RawBag:
    """Messages of a bag grouped by topic: ``{topic: [(log_time_ns, msgtype, cdr bytes)]}``."""

    topics: dict[str, list[tuple[int, str, bytes]]]
    types: dict[str, str]
    files: list[Path]
    warnings: list[str]
    total_messages: int = 0  # in the bag, on every topic (also those not read)


def _bag_files(bag_path: Path) -> tuple[list[Path], bool]:
    """The storage files of a bag and whether metadata.yaml exists."""
    if not bag_path.exists():
        raise BagError(f'bag {bag_path} does not exist')
    if bag_path.is_file():
        if bag_path.name == 'metadata.yaml':
            return _bag_files(bag_path.parent)
        return [bag_path], False
    has_meta = (bag_path / 'metadata.yaml').is_file()
    files = sorted(bag_path.glob('*.mcap'))
    if not files:
        if sorted(bag_path.glob('*.db3')) and has_meta:
            return sorted(bag_path.glob('*.db3')), True
        raise BagError(f'bag {bag_path}: no .mcap file in the directory')
    return files, has_meta


def _is_wanted(topic: str, wanted: set[str] | None) -> bool:
    """``topic`` (normalized) is one of ``wanted``, or ends with '/' + one (a namespace)."""
    if wanted is None or topic in wanted:
        return True
    return any(topic.endswith('/' + w) for w in wanted)


def _read_with_rosbags(bag_dir: Path, wanted: set[str] | None, out: RawBag) -> None:
    from rosbags.rosbag2 import Reader

    with Reader(bag_dir) as reader:
        conns = [c for c in reader.connections
                 if _is_wanted(_norm(c.topic), wanted)]
        out.total_messages += reader.message_count
        for conn in reader.connections:
            out.types.setdefault(_norm(conn.topic), conn.msgtype)
        for conn, t_ns, raw in reader.messages(connections=conns):
            out.topics[_norm(conn.topic)].append((t_ns, conn.msgtype, bytes(raw)))


def _read_mcap_tolerant(file: Path, wanted: set[str] | None, out: RawBag) -> None:
    """Scan an MCAP file record by record (see :func:`_scan_mcap`) into ``out``."""
    size = file.stat().st_size
    if size == 0:
        raise BagError(f'{file}: the file is empty (0 bytes)')
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str]] = {}
    messages: list[tuple[int, int, bytes]] = []
    try:
        _scan_mcap(file, size, schemas, channels, messages, out.warnings)
    finally:
        for topic_type in channels.values():
            out.types.setdefault(*topic_type)
        lost = 0
        out.total_messages += len(messages)
        for cid, log_time, data in messages:
            topic, msgtype = channels.get(cid, ('', ''))
            if not topic:
                lost += 1
            elif _is_wanted(topic, wanted):
                out.topics[topic].append((log_time, msgtype, data))
        if lost:
            out.warnings.append(f'{file.name}: {lost} messages of unknown channels dropped '
                                '(their channel records were in a damaged part)')


def _scan_mcap(file: Path, size: int, schemas: dict[int, str],
               channels: dict[int, tuple[str, str]], messages: list[tuple[int, int, bytes]],
               warnings: list[str]) -> None:
    """Collect schemas, channels and messages of one MCAP file.

    Chunks failing their CRC are skipped; reading stops at the first unreadable record
    (a warning); BagError if nothing at all is readable.
    """
    from mcap.exceptions import McapError
    from mcap.records import Channel, Chunk, Footer, Message, Schema
    from mcap.stream_reader import StreamReader, breakup_chunk

    def take(record: object) -> None:
        if isinstance(record, Schema):
            schemas[record.id] = record.name
        elif isinstance(record, Channel):
            channels[record.id] = (_norm(record.topic), schemas.get(record.schema_id, ''))
        elif isinstance(record, Message):
            messages.append((record.channel_id, record.log_time, record.data))

    finished = False
    good = 0  # byte offset after the last record read completely
    with file.open('rb') as fh:
        # Chunks are emitted whole and opened here, so a chunk whose content fails its CRC
        # is skipped (and reported) while the chunks after it are still read.
        reader = StreamReader(fh, emit_chunks=True, validate_crcs=False,
                              record_size_limit=size)
        stream = getattr(reader, '_stream', None)
        try:
            for outer in reader.records:
                start, good = good, getattr(stream, 'count', good)
                if isinstance(outer, Chunk):
                    try:
                        inner = breakup_chunk(outer, validate_crc=True)
                    except Exception as exc:  # noqa: BLE001 - CRC, decompression, framing
                        warnings.append(f'{file.name}: corrupted chunk at bytes {start}-{good} '
                                        f'skipped ({type(exc).__name__}: {exc})')
                        continue
                    for record in inner:
                        take(record)
                else:
                    take(outer)
                    finished = finished or isinstance(outer, Footer)
        except Exception as exc:  # noqa: BLE001 - McapError, EOF, struct/zstd errors alike
            n = len(messages)
            if isinstance(exc, McapError) and type(exc).__name__ == 'EndOfFile' \
                    and good == size and (n or channels):
                finished = None  # clean end at a record boundary: an unclosed recording
            elif n == 0 and not channels:
                raise BagError(f'{file}: not a readable MCAP file ({type(exc).__name__}: '
                               f'{exc})') from exc
            else:
                warnings.append(
                    f'{file.name}: truncated or corrupted at byte {good} of {size} '
                    f'({type(exc).__name__}: {exc or "unexpected end of file"}); {n} messages '
                    f'recovered, the last {size - good} bytes are unreadable')
                return
    if not finished:
        warnings.append(
            f'{file.name}: the file ends without an MCAP footer (recording not closed, '
            f'e.g. killed); {len(messages)} messages recovered up to the last complete chunk')


def _norm(topic: str) -> str:
    return topic.lstrip('/')


def read_raw(bag_path: str | Path, topics: Sequence[str] | None = None) -> RawBag:
    """All (or the named) topics' raw messages of a bag, tolerant of unfinished files."""
    bag_path = Path(bag_path)
    files, has_meta = _bag_files(bag_path)
    wanted = None if topics is None else {_norm(t) for t in topics}
    out = RawBag(defaultdict(list), {}, files, [])
    if has_meta and bag_path.is_dir():
        try:
            _read_with_rosbags(bag_path, wanted, out)
            return out
        except Exception as exc:  # rosbags refuses it: fall back to a record-by-record scan
            out.topics.clear()
            out.types.clear()
            out.warnings.append(f'{bag_path}: rosbags could not read the bag ({exc}); '
                                'scanning the MCAP file record by record')
    elif bag_path.is_dir():
        out.warnings.append(f'{bag_path}: no metadata.yaml (recording not closed?); reading '
                            f'{", ".join(f.name for f in files)} directly')
    for file in files:
        if file.suffix != '.mcap':
            raise BagError(f'{file}: only MCAP storage is supported without metadata.yaml')
        _read_mcap_tolerant(file, wanted, out)
    for msgs in out.topics.values():
        msgs.sort(key=lambda m: m[0])
    return out


def iter_messages(bag_path: str | Path, topics: Sequence[str] | None = None
                  ) -> Iterator[tuple[str, int, Any]]:
    """Deserialized messages ``(topic, log_time_ns, msg)`` in log-time order."""
    raw = read_raw(bag_path, topics)
    merged = sorted((t, topic, mt, data) for topic, msgs in raw.topics.items()
                    for t, mt, data in msgs)
    ts = typestore()
    for t, topic, msgtype, data in merged:
        yield topic, t, ts.deserialize_cdr(data, msgtype)


def _find_topic(raw: RawBag, name: str) -> str | None:
    """The bag topic matching ``name`` (exact after '/'-stripping, else a unique suffix)."""
    if raw.topics.get(name):
        return name
    hits = [t for t, msgs in raw.topics.items() if msgs and t.endswith('/' + name)]
    return hits[0] if len(hits) == 1 else None


def _deserialize(raw: RawBag, name: str, expected: str) -> tuple[list[tuple[int, Any]], str]:
    """``[(log_ns, msg)]`` of topic ``name`` ('' reason) or ``[]`` and why it is unusable."""
    return _decode(raw, name, expected, None, lambda msg: msg)


# Fast paths: the few fields read_run needs, straight from little-endian CDR (XCDR1; the
# alignment of a field is relative to the payload after the 4-byte encapsulation header).
# Any message they cannot handle goes through rosbags (the slow path gives the same tuple).
_CDR_LE = b'\x00\x01'


def _al(p: int, n: int) -> int:
    return (p + n - 1) & -n


def _skip_string(d: bytes, p: int) -> tuple[int, str]:
    """Payload offset after the string at (aligned) ``p``, and the string."""
    p = _al(p, 4)
    (n,) = struct.unpack_from('<I', d, 4 + p)
    if n == 0 or 4 + p + 4 + n > len(d):
        raise ValueError('bad string length')
    return p + 4 + n, d[8 + p:8 + p + n - 1].decode()


def _odom_fast(d: bytes) -> tuple[int, float, float, float]:
    sec, nsec = struct.unpack_from('<iI', d, 4)
    p, _ = _skip_string(d, 8)                       # header.frame_id
    p, _ = _skip_string(d, p)                       # child_frame_id
    x, y, _, qx, qy, qz, qw = struct.unpack_from('<7d', d, 4 + _al(p, 8))
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return sec * 1_000_000_000 + nsec, x, y, yaw


def _odom_slow(m: Any) -> tuple[int, float, float, float]:
    st = m.header.stamp
    return (int(st.sec) * 1_000_000_000 + int(st.nanosec), float(m.pose.pose.position.x),
            float(m.pose.pose.position.y), msgconv.quaternion_to_yaw(m.pose.pose.orientation))


def _joint_fast(d: bytes) -> tuple[int, float]:
    sec, nsec = struct.unpack_from('<iI', d, 4)
    p, _ = _skip_string(d, 8)
    p = _al(p, 4)
    (count,) = struct.unpack_from('<I', d, 4 + p)
    p += 4
    names = []
    for _ in range(count):
        p, name = _skip_string(d, p)
        names.append(name)
    p = _al(p, 4)
    (n_pos,) = struct.unpack_from('<I', d, 4 + p)
    pos = struct.unpack_from(f'<{n_pos}d', d, 4 + _al(p + 4, 8)) if n_pos else ()
    return sec * 1_000_000_000 + nsec, _steer_of(names, pos)


def _joint_slow(m: Any) -> tuple[int, float]:
    st = m.header.stamp
    return int(st.sec) * 1_000_000_000 + int(st.nanosec), _steer_of(list(m.name), m.position)


def _steer_of(names: Sequence[str], position: Sequence[float]) -> float:
    idx = names.index(itf.STEERING_JOINT) if itf.STEERING_JOINT in names else 0
    return float(position[idx]) if len(position) > idx else math.nan


def _array_fast(d: bytes) -> tuple[str, np.ndarray]:
    (n_dim,) = struct.unpack_from('<I', d, 4)
    p, label = 4, ''
    for i in range(n_dim):
        p, text = _skip_string(d, p)
        label = text if i == 0 else label
        p = _al(p, 4) + 8                           # size, stride
    p = _al(p, 4) + 4                               # data_offset
    (count,) = struct.unpack_from('<I', d, 4 + p)
    if count == 0:                                  # no element: no alignment padding either
        return label, np.zeros(0)
    start = 4 + _al(p + 4, 8)
    if start + 8 * count > len(d):
        raise ValueError('bad data length')
    return label, np.frombuffer(d, '<f8', count, start).astype(float)


def _array_slow(m: Any) -> tuple[str, np.ndarray]:
    return (m.layout.dim[0].label if m.layout.dim else '', np.asarray(m.data, dtype=float))


def _twist_fast(d: bytes) -> tuple[float, float]:
    vx, _, _, _, _, wz = struct.unpack_from('<6d', d, 4)
    return vx, wz


def _twist_slow(m: Any) -> tuple[float, float]:
    return float(m.linear.x), float(m.angular.z)


def _decode(raw: RawBag, name: str, expected: str, fast: Any, slow: Any
            ) -> tuple[list[tuple[int, Any]], str]:
    """Rows of topic ``name``: ``([(log_ns, row)], '')`` or ``([], why it is unusable)``.

    ``row`` = ``fast(cdr bytes)`` when it can, else ``slow(rosbags message)``.
    """
    topic = _find_topic(raw, name)
    if topic is None:
        return [], 'absent'
    ts = typestore()
    out: list[tuple[int, Any]] = []
    bad = 0
    for t_ns, msgtype, data in raw.topics[topic]:
        if msgtype != expected:
            raw.warnings.append(f'topic {topic}: type {msgtype}, expected {expected}; ignored')
            return [], 'wrong type'
        if fast is not None and data[:2] == _CDR_LE:
            try:
                out.append((t_ns, fast(data)))
                continue
            except (struct.error, ValueError, UnicodeDecodeError, IndexError):
                pass
        try:
            out.append((t_ns, slow(ts.deserialize_cdr(data, msgtype))))
        except Exception:  # noqa: BLE001 - a corrupted message: skip it, count it
            bad += 1
    if bad:
        raw.warnings.append(f'topic {topic}: {bad} messages could not be deserialized (skipped)')
    return out, '' if out else 'no readable messages'


def _stamp_times(rows: list[tuple[int, Any]]) -> np.ndarray:
    """Header stamps [s] (row[1][0] in ns); the log time when every stamp is zero."""
    stamps = [r[0] for _, r in rows]
    if not any(stamps):
        stamps = [t_ns for t_ns, _ in rows]
    return np.array([msgconv.ns_to_s(t) for t in stamps], dtype=float)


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
    truncated or corrupted file the readable part is returned with ``RunData.warnings`` (or,
    with ``strict``, BagError with ``.partial`` = that RunData).
    """
    wanted = [itf.TOPIC_GROUND_TRUTH, itf.TOPIC_ODOM, itf.TOPIC_JOINT_STATES,
              itf.TOPIC_REFERENCE_PATH, itf.TOPIC_SLIP_STATE, itf.TOPIC_CRITIC_WEIGHTS,
              itf.TOPIC_CMD_VEL]
    raw = read_raw(bag_path, topics=wanted)   # other topics are neither read nor decoded
    if raw.total_messages == 0:
        problem = ('; '.join(raw.warnings)) if raw.warnings else 'no messages'
        raise BagError(f'bag {bag_path} contains no messages ({problem})')
    missing: list[str] = []
    types = itf.MSG_TYPES
    state_topic = ''
    gt: list[tuple[int, Any]] = []
    for topic in (itf.TOPIC_GROUND_TRUTH, itf.TOPIC_ODOM):
        gt, _ = _decode(raw, topic, types[topic], _odom_fast, _odom_slow)
        if gt:
            state_topic = topic
            break
        missing.append(topic)
    if gt:
        t_s = _stamp_times(gt)
        pose = np.array([r[1:] for _, r in gt], dtype=float)
        t_s, pose = _sorted_unique(t_s, pose)
        yaw = pose[:, 2]
        finite = np.isfinite(yaw)
        yaw[finite] = np.unwrap(yaw[finite])
        q = np.column_stack([pose, np.full(t_s.size, np.nan)])
    else:
        t_s, q = np.zeros(0), np.zeros((0, 4))

    js, _ = _decode(raw, itf.TOPIC_JOINT_STATES, types[itf.TOPIC_JOINT_STATES], _joint_fast,
                    _joint_slow)
    if js:
        dt_arr, d_arr = _sorted_unique(_stamp_times(js), np.array([r[1] for _, r in js]))
        ok = np.isfinite(d_arr)
        if q.shape[0] and np.any(ok):
            q[:, 3] = np.interp(t_s, dt_arr[ok], d_arr[ok])
    else:
        missing.append(itf.TOPIC_JOINT_STATES)

    ref_path = None
    paths, _ = _deserialize(raw, itf.TOPIC_REFERENCE_PATH, types[itf.TOPIC_REFERENCE_PATH])
    paths = [(t, m) for t, m in paths if len(m.poses) >= 2]
    if paths:
        from adp_tracker.path import path_from_arrays

        try:
            ref_path = path_from_arrays(msgconv.path_to_arrays(paths[-1][1]),
                                        wheelbase_m=wheelbase_m, speed_m_s=speed_m_s)
        except ValueError as exc:
            raw.warnings.append(f'reference_path: unusable ({exc}); analysing without a path')
        if len(paths) > 1:
            raw.warnings.append(f'reference_path: {len(paths)} paths recorded; the last is used')
    else:
        missing.append(itf.TOPIC_REFERENCE_PATH)

    slip, _ = _decode(raw, itf.TOPIC_SLIP_STATE, types[itf.TOPIC_SLIP_STATE], _array_fast,
                      _array_slow)
    slip_t, slip_on = np.zeros(0), np.zeros(0, dtype=bool)
    if slip:
        labels = [label for label in slip[-1][1][0].split(',') if label]
        k = labels.index('active') if 'active' in labels else 0
        rows = [(msgconv.ns_to_s(t), float(r[1][k])) for t, r in slip if len(r[1]) > k]
        if rows:
            arr = np.array(rows)
            slip_t, active = _sorted_unique(arr[:, 0], arr[:, 1])
            slip_on = np.nan_to_num(active) > 0.5
    if not slip_t.size:
        missing.append(itf.TOPIC_SLIP_STATE)

    weights_rows, _ = _decode(raw, itf.TOPIC_CRITIC_WEIGHTS, types[itf.TOPIC_CRITIC_WEIGHTS],
                              _array_fast, _array_slow)
    w_t, w, w_labels = np.zeros(0), np.zeros((0, 0)), ()
    if weights_rows:
        label, last = weights_rows[-1][1]
        width = last.size
        w_labels = tuple(x for x in label.split(',') if x)
        if len(w_labels) != width:
            w_labels = ()
        rows = [(t, r[1]) for t, r in weights_rows if r[1].size == width]
        if len(rows) < len(weights_rows):
            raw.warnings.append(f'critic_weights: {len(weights_rows) - len(rows)} messages '
                                f'with another length than {width} skipped')
        w_t, w = _sorted_unique(np.array([msgconv.ns_to_s(t) for t, _ in rows]),
                                np.array([d for _, d in rows]).reshape(len(rows), width))
    else:
        missing.append(itf.TOPIC_CRITIC_WEIGHTS)

    cmds, _ = _decode(raw, itf.TOPIC_CMD_VEL, types[itf.TOPIC_CMD_VEL], _twist_fast,
                      _twist_slow)
    c_t, c = np.zeros(0), np.zeros((0, 2))
    if cmds:
        c_t, c = _sorted_unique(np.array([msgconv.ns_to_s(t) for t, _ in cmds]),
                                np.array([r for _, r in cmds], dtype=float))
    else:
        missing.append(itf.TOPIC_CMD_VEL)

    state_note = f'state from {state_topic}' if state_topic else 'no state topic'
    run = RunData(
        t_s=t_s, q=q, path=ref_path, slip_t_s=slip_t, slip_active=slip_on,
        weights_t_s=w_t, weights=w, weight_labels=w_labels, cmd_t_s=c_t, cmd=c,
        source=f'bag {bag_path} ({state_note})', missing=tuple(missing),
        warnings=tuple(raw.warnings))
    damaged = [w for w in raw.warnings if 'truncated' in w or 'corrupted' in w
               or 'without an MCAP footer' in w]
    if strict and damaged:
        raise BagError(f'bag {bag_path}: ' + '; '.join(damaged), partial=run)
    return run
