"""Incremental rosbag2 (MCAP) bag writing on public APIs: ``mcap.writer.Writer`` + metadata.yaml.

A bag is a directory ``<path>/`` holding ``<name>.mcap`` and, once closed, ``metadata.yaml``
(rosbag2 format 9, storage ``mcap``, profile ``ros2``, ``ros2msg`` schemas, ``cdr`` messages,
each channel with its ``offered_qos_profiles``): readable by rosbags, by the ``mcap`` package
and by ``ros2 bag``.

Crash guarantee: messages are buffered in one MCAP chunk (uncompressed, with the CRC32 of its
content); the chunk is written and the file flushed to the OS when it holds
``chunk_size_bytes`` or when its oldest message is ``flush_period_s`` old (monotonic wall
clock; checked on every write and by :meth:`BagWriter.maybe_flush` from a timer). A SIGKILL
therefore loses at most the pending chunk; everything before it is read back by
:func:`adp_tracker.bag.read_raw` (the file then has no footer).

How the chunks are closed: ``mcap.writer.Writer.flush()`` is the documented call that
"finishes the chunk in progress, writes everything buffered so far to the output stream, and
flushes the stream"; it is the only way this writer closes a chunk. The Writer's own size
trigger is switched off (``chunk_size`` far above any chunk) because a chunk it closed on size
would be written to the file object but not flushed (it does not flush the stream then), and
nothing in its public API tells when that happened. The writer counts the bytes of the
records in the pending chunk itself (Message: opcode, length, 22 header bytes, the data;
Schema and Channel records measured with mcap's public ``RecordBuilder``), so chunks close at
the same size as before.
"""

from __future__ import annotations

from pathlib import Path
import time
from typing import IO, Final

from mcap.data_stream import RecordBuilder
from mcap.records import Channel, McapRecord, Schema
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer
from rosbags.interfaces import Qos

from adp_tracker.bag.cdr import RosbagsMessage, typestore
from adp_tracker.bag.errors import BagError
from adp_tracker.bag.metadata import (
    METADATA_FILE,
    NO_MESSAGE_START_NS,
    TopicRecord,
    bag_metadata,
    metadata_yaml,
    qos_yaml,
    topic_qos,
)

__all__ = ['DEFAULT_CHUNK_SIZE_BYTES', 'DEFAULT_FLUSH_PERIOD_S', 'MESSAGE_RECORD_OVERHEAD_BYTES',
           'MIN_CHUNK_SIZE_BYTES', 'BagWriter']

DEFAULT_CHUNK_SIZE_BYTES: Final = 256 * 1024
DEFAULT_FLUSH_PERIOD_S: Final = 1.0
MIN_CHUNK_SIZE_BYTES: Final = 1024
MESSAGE_RECORD_OVERHEAD_BYTES: Final = 1 + 8 + 22  # opcode, record length, Message header
_NO_SIZE_TRIGGER: Final = 2**62  # mcap's chunk_size: never reached (see the module docstring)
_PROFILE: Final = 'ros2'


def _schema_encoding(msgdef: str) -> str:
    return 'ros2idl' if msgdef.startswith('=' * 80 + '\nIDL: ') else 'ros2msg'


def _record_bytes(record: McapRecord) -> int:
    """Size of a record in the file [bytes] (opcode and length included)."""
    builder = RecordBuilder()
    record.write(builder)
    return builder.count


class BagWriter:
    """Incremental rosbag2 MCAP writer of serialized (CDR) messages.

    ``path`` is the bag directory to create; it must not exist (BagError). Topics are added
    with :meth:`add_topic` (message type as in ``interfaces.MSG_TYPES``), messages written
    with :meth:`write` (raw CDR) or :meth:`write_msg` (a rosbags message object).
    :meth:`close` is idempotent and writes the MCAP summary and ``metadata.yaml``.
    """

    def __init__(self, path: str | Path, *, chunk_size_bytes: int = DEFAULT_CHUNK_SIZE_BYTES,
                 flush_period_s: float = DEFAULT_FLUSH_PERIOD_S) -> None:
        if chunk_size_bytes < MIN_CHUNK_SIZE_BYTES:
            raise ValueError(f'chunk_size_bytes: must be >= {MIN_CHUNK_SIZE_BYTES}, '
                             f'got {chunk_size_bytes}')
        if not flush_period_s > 0.0:
            raise ValueError(f'flush_period_s: must be > 0, got {flush_period_s}')
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f'bag path {self.path} exists already; not overwriting it')
        self.chunk_size_bytes = int(chunk_size_bytes)
        self.flush_period_s = float(flush_period_s)
        try:
            self.path.mkdir(mode=0o755, parents=True)
            self._file: IO[bytes] = self.mcap_path.open('xb')
        except OSError as exc:
            raise BagError(f'cannot create bag {self.path}: {exc}') from exc
        self._mcap = Writer(self._file, chunk_size=_NO_SIZE_TRIGGER,
                            compression=CompressionType.NONE)
        self._mcap.start(profile=_PROFILE, library=f'adp_tracker ({LIBRARY_IDENTIFIER})')
        self._topics: dict[str, TopicRecord] = {}
        self._schema_ids: dict[str, int] = {}
        self._pending_bytes = 0                     # records in the pending chunk
        self._pending_since: float | None = None    # monotonic time of its first message [s]
        self._start_ns = NO_MESSAGE_START_NS
        self._end_ns = 0
        self.message_count = 0
        self.closed = False

    @property
    def mcap_path(self) -> Path:
        """The .mcap file inside the bag directory."""
        return self.path / f'{self.path.name}.mcap'

    def add_topic(self, topic: str, msgtype: str, qos: Qos | None = None) -> None:
        """Register ``topic`` (idempotent for the same type; another type raises BagError)."""
        self._check_open()
        known = self._topics.get(topic)
        if known is not None:
            if known.msgtype != msgtype:
                raise BagError(f'topic {topic}: already recorded as {known.msgtype}, '
                               f'not {msgtype}')
            return
        try:
            msgdef, _ = typestore().generate_msgdef(msgtype, ros_version=2)
            type_hash = typestore().hash_rihs01(msgtype)
        except Exception as exc:  # KeyError, rosbags' TypesysError and the like
            raise BagError(f'topic {topic}: unknown message type {msgtype} ({exc})') from exc
        schema_id = self._schema_ids.get(msgtype)
        if schema_id is None:  # schema and channel records go into the pending chunk
            encoding, data = _schema_encoding(msgdef), msgdef.encode()
            schema_id = self._mcap.register_schema(msgtype, encoding, data)
            self._schema_ids[msgtype] = schema_id
            self._pending_bytes += _record_bytes(Schema(id=schema_id, data=data, encoding=encoding,
                                                       name=msgtype))
        qos = qos if qos is not None else topic_qos(topic)
        metadata = {'offered_qos_profiles': qos_yaml([qos])}
        channel_id = self._mcap.register_channel(topic, 'cdr', schema_id, metadata=metadata)
        self._pending_bytes += _record_bytes(Channel(
            id=channel_id, topic=topic, message_encoding='cdr', metadata=metadata,
            schema_id=schema_id))
        self._topics[topic] = TopicRecord(topic, msgtype, type_hash, qos, channel_id)

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """Append one serialized message received at ``timestamp_ns`` (log time)."""
        self._check_open()
        record = self._topics.get(topic)
        if record is None:
            raise BagError(f'topic {topic}: not added to the bag (call add_topic first)')
        t_ns = int(timestamp_ns)
        if t_ns < 0:
            raise BagError(f'topic {topic}: negative timestamp {t_ns} ns')
        self._mcap.add_message(record.channel_id, log_time=t_ns, data=data, publish_time=t_ns)
        record.message_count += 1
        self.message_count += 1
        if t_ns < self._start_ns:
            self._start_ns = t_ns
        if t_ns > self._end_ns:
            self._end_ns = t_ns
        self._pending_bytes += MESSAGE_RECORD_OVERHEAD_BYTES + len(data)
        now = time.monotonic()
        if self._pending_since is None:
            self._pending_since = now
        if (self._pending_bytes >= self.chunk_size_bytes
                or now - self._pending_since >= self.flush_period_s):
            self.flush()

    def write_msg(self, topic: str, timestamp_ns: int, msg: RosbagsMessage) -> None:
        """Serialize a rosbags message (``typestore().types[...]``) and append it."""
        if topic not in self._topics:
            self.add_topic(topic, msg.__msgtype__)
        self.write(topic, timestamp_ns, bytes(typestore().serialize_cdr(msg, msg.__msgtype__)))

    def flush(self) -> None:
        """Write the pending chunk now and flush the file (bounded loss on a crash)."""
        if self.closed:
            return
        self._mcap.flush()
        if self._pending_since is not None:  # mcap writes no chunk without a message
            self._pending_bytes = 0
            self._pending_since = None

    def maybe_flush(self) -> None:
        """Flush if the pending chunk is full or older than ``flush_period_s``."""
        if self.closed or self._pending_since is None:
            return
        if (self._pending_bytes >= self.chunk_size_bytes
                or time.monotonic() - self._pending_since >= self.flush_period_s):
            self.flush()

    def close(self) -> None:
        """Finish the bag (summary, metadata.yaml); safe to call more than once."""
        if self.closed:
            return
        self.flush()
        self.closed = True
        topics = list(self._topics.values())
        info = bag_metadata(self.mcap_path.name, topics, self._start_ns, self._end_ns)
        self._mcap.add_metadata('rosbag2', {
            'serialized_metadata': metadata_yaml(info, top_level=False)})
        self._mcap.finish()
        self._file.close()
        meta = self.path / METADATA_FILE
        tmp = meta.with_suffix('.yaml.tmp')
        tmp.write_text(metadata_yaml(info), 'utf8')
        tmp.replace(meta)

    def _check_open(self) -> None:
        if self.closed:
            raise BagError(f'bag {self.path} is closed')

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
