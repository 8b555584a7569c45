"""Raw reading of a bag: its messages as (log time, type, CDR bytes) per topic, and decoded.

A finished bag (a directory with ``metadata.yaml``, sqlite3 or MCAP storage) is read with the
public rosbags ``Reader``, in log-time order. When the chunk index of an MCAP file shows the
recorder's clock going back (a recorder on sim time over a simulator restart), log-time order
would interleave the two runs: the messages are then read in file order, the order the
recorder received them, with the public ``mcap`` reader (``log_time_order=False``, slower),
so :mod:`adp_tracker.bag.restarts` can tell the runs apart. (A sqlite3 bag has no such
index: recorded over a restart with a reset log clock, its runs interleave.)
A bag the Reader refuses, a directory without ``metadata.yaml`` (recording not closed) and a
bare ``.mcap`` file are scanned record by record (:func:`adp_tracker.bag.scan.scan_mcap`), which
recovers what an unfinished, truncated or corrupted file still holds and says what was lost
in :attr:`RawBag.warnings`.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Collection, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
import re

from mcap.reader import make_reader
from rosbags.rosbag2 import Reader

from adp_tracker.bag.cdr import typestore
from adp_tracker.bag.errors import BagError, BagWarning, WarningCode
from adp_tracker.bag.metadata import METADATA_FILE
from adp_tracker.bag.scan import McapScan, scan_mcap

__all__ = ['ORDER_FILE', 'ORDER_LOG_TIME', 'RawBag', 'RawMessage', 'Selector', 'iter_messages',
           'normalize_topic', 'read_raw']

RawMessage = tuple[int, str, bytes]
"""One message: (log time ns, message type, CDR bytes)."""

Selector = Callable[[Mapping[str, str], Mapping[str, int]], Collection[str]]
"""Chooses the topics to read from every topic's type and message count (names without '/')."""

ORDER_FILE = 'file'
"""Messages are in the order they were written (= received by the recorder)."""
ORDER_LOG_TIME = 'log_time'
"""Messages are in log-time order (rosbags' order), which is the recording order as long as
the recorder's clock did not go back."""
LOG_BACK_NS = 1_000_000_000
"""A log clock going back by more than this [ns] needs the file order (a restart)."""


@dataclass
class RawBag:
    """Messages of a bag grouped by topic: ``{topic: [(log_time_ns, msgtype, cdr bytes)]}``.

    Each topic's messages are in :attr:`order`; ``seq[topic][i]`` is the position of message
    ``i`` among all messages read (one counter over every topic, in that order).
    """

    topics: dict[str, list[RawMessage]] = field(default_factory=lambda: defaultdict(list))
    types: dict[str, str] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)  # in the bag, also topics not read
    seq: dict[str, list[int]] = field(default_factory=lambda: defaultdict(list))
    files: list[Path] = field(default_factory=list)
    warnings: list[BagWarning] = field(default_factory=list)
    total_messages: int = 0  # in the bag, on every topic (also those not read)
    order: str = ORDER_FILE
    _next: int = field(default=0, init=False, repr=False)

    def warn(self, code: WarningCode, text: str) -> None:
        """Add a warning."""
        self.warnings.append(BagWarning(code, text))

    def add(self, topic: str, log_time_ns: int, msgtype: str, data: bytes) -> None:
        """Append one message of ``topic`` (the next in reading order)."""
        self.topics[topic].append((log_time_ns, msgtype, data))
        self.seq[topic].append(self._next)
        self._next += 1


def normalize_topic(topic: str) -> str:
    """A topic name without its leading '/' (bags store them either way)."""
    return topic.lstrip('/')


def _natural_key(path: Path) -> list[object]:
    """Sort key of split-bag files: ``bag_2.mcap`` before ``bag_10.mcap``."""
    return [int(part) if part.isdigit() else part for part in re.split(r'(\d+)', path.name)]


def _bag_files(bag_path: Path) -> tuple[list[Path], bool]:
    """The storage files of a bag and whether metadata.yaml exists."""
    if not bag_path.exists():
        raise BagError(f'bag {bag_path} does not exist')
    if bag_path.is_file():
        if bag_path.name == METADATA_FILE:
            return _bag_files(bag_path.parent)
        return [bag_path], False
    has_meta = (bag_path / METADATA_FILE).is_file()
    files = sorted(bag_path.glob('*.mcap'), key=_natural_key)
    if not files:
        db3 = sorted(bag_path.glob('*.db3'), key=_natural_key)
        if db3 and has_meta:
            return db3, True
        if db3:
            raise BagError(f'bag {bag_path}: a sqlite3 bag without {METADATA_FILE} cannot be '
                           'read (`ros2 bag reindex` rebuilds it)')
        raise BagError(f'bag {bag_path}: no .mcap or .db3 file in the directory')
    return files, has_meta


def _is_wanted(topic: str, wanted: set[str] | None) -> bool:
    """``topic`` (normalized) is one of ``wanted``, or ends with '/' + one (a namespace)."""
    if wanted is None or topic in wanted:
        return True
    return any(topic.endswith('/' + w) for w in wanted)


def _wanted(out: RawBag, topics: Sequence[str] | None, select: Selector | None
            ) -> set[str] | None:
    if select is not None:
        return {normalize_topic(t) for t in select(out.types, out.counts)}
    return None if topics is None else {normalize_topic(t) for t in topics}


def _read_mcap_in_file_order(file: Path, names: set[str], out: RawBag) -> None:
    """Messages of the channels ``names`` (as stored) of one MCAP file, in file order."""
    with file.open('rb') as fh:
        reader = make_reader(fh, validate_crcs=True)  # a damaged chunk → the scan
        for _, channel, message in reader.iter_messages(topics=names, log_time_order=False):
            topic = normalize_topic(channel.topic)
            out.add(topic, message.log_time, out.types.get(topic, ''), message.data)


def _log_clock_goes_back(files: list[Path]) -> bool:
    """Whether the chunk index shows the recorder's clock going back.

    That is a chunk starting ``LOG_BACK_NS`` before an earlier one (in file order) ended; only
    the file order then tells the messages before and after apart. (A clock going back
    inside the last chunk is not seen: a run of less than one chunk after a restart.)
    """
    latest = None
    for file in files:
        with file.open('rb') as fh:
            summary = make_reader(fh).get_summary()
        if summary is None:
            return True   # no index: let the file-order reader decide
        for chunk in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            if latest is not None and chunk.message_start_time < latest - LOG_BACK_NS:
                return True
            latest = max(latest or 0, chunk.message_end_time)
    return False


def _read_with_rosbags(bag_dir: Path, files: list[Path], topics: Sequence[str] | None,
                       select: Selector | None, out: RawBag) -> None:
    with Reader(bag_dir) as reader:
        out.total_messages += reader.message_count
        for conn in reader.connections:
            name = normalize_topic(conn.topic)
            out.types.setdefault(name, conn.msgtype)
            out.counts[name] = out.counts.get(name, 0) + conn.msgcount
        wanted = _wanted(out, topics, select)
        conns = [c for c in reader.connections if _is_wanted(normalize_topic(c.topic), wanted)]
        if not conns:  # rosbags reads every topic for an empty selection
            return
        if all(f.suffix == '.mcap' for f in files) and not reader.compression_mode \
                and _log_clock_goes_back(files):
            out.order = ORDER_FILE
            for file in files:
                _read_mcap_in_file_order(file, {c.topic for c in conns}, out)
            return
        out.order = ORDER_LOG_TIME
        for conn, t_ns, raw in reader.messages(connections=conns):
            out.add(normalize_topic(conn.topic), t_ns, conn.msgtype, bytes(raw))


def _add_scans(scans: list[McapScan], topics: Sequence[str] | None, select: Selector | None,
               out: RawBag) -> None:
    """Merge scanned files into ``out`` (messages of unknown channels are counted)."""
    for scan in scans:
        out.warnings.extend(scan.warnings)
        for topic, msgtype in scan.channels.values():
            out.types.setdefault(topic, msgtype)
        for cid, _, _ in scan.messages:
            topic = scan.channels.get(cid, ('', ''))[0]
            if topic:
                out.counts[topic] = out.counts.get(topic, 0) + 1
        out.total_messages += len(scan.messages)
    wanted = _wanted(out, topics, select)
    for scan in scans:
        lost = 0
        for cid, log_time, data in scan.messages:
            topic, msgtype = scan.channels.get(cid, ('', ''))
            if not topic:
                lost += 1
            elif _is_wanted(topic, wanted):
                out.add(topic, log_time, msgtype, data)
        if lost:
            out.warn(WarningCode.LOST_CHANNEL,
                     f'{scan.file.name}: {lost} messages of unknown channels dropped (their '
                     'channel records were in a damaged part)')


def read_raw(bag_path: str | Path, topics: Sequence[str] | None = None, *,
             select: Selector | None = None) -> RawBag:
    """All (or the named, or the selected) topics' raw messages, tolerant of unfinished files.

    ``topics`` are matched after '/'-stripping, also under a namespace (``ns/odom``);
    ``select``, if given, chooses the topics instead from every topic's type and count.
    Each topic's messages are in the order of :attr:`RawBag.order`.
    """
    bag_path = Path(bag_path)
    files, has_meta = _bag_files(bag_path)
    out = RawBag(files=files)
    if has_meta and bag_path.is_dir():
        try:
            _read_with_rosbags(bag_path, files, topics, select, out)
            return out
        except BagError:  # the selection refused the bag's topics: not a reading problem
            raise
        except Exception as exc:  # noqa: BLE001 - rosbags refuses it: scan record by record
            out = RawBag(files=files)
            out.warn(WarningCode.ROSBAGS_REFUSED,
                     f'{bag_path}: the bag could not be read through rosbags and its index '
                     f'({exc}); scanning the MCAP file record by record')
    elif bag_path.is_dir():
        out.warn(WarningCode.NO_METADATA,
                 f'{bag_path}: no {METADATA_FILE} (recording not closed?); reading '
                 f'{", ".join(f.name for f in files)} directly')
    for file in files:
        if file.suffix != '.mcap':
            raise BagError(f'{file}: only MCAP storage is supported without {METADATA_FILE}')
    _add_scans([scan_mcap(file) for file in files], topics, select, out)
    return out


def iter_messages(bag_path: str | Path, topics: Sequence[str] | None = None
                  ) -> Iterator[tuple[str, int, object]]:
    """Deserialized messages ``(topic, log_time_ns, rosbags message)`` in log-time order."""
    raw = read_raw(bag_path, topics)
    merged = sorted((t, topic, mt, data) for topic, msgs in raw.topics.items()
                    for t, mt, data in msgs)
    store = typestore()
    for t, topic, msgtype, data in merged:
        yield topic, t, store.deserialize_cdr(data, msgtype)
