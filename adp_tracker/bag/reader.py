"""Raw reading of a bag: its messages as (log time, type, CDR bytes) per topic, and decoded.

A finished bag (a directory with ``metadata.yaml``) is read with the public rosbags
``Reader``. A bag it refuses, a directory without ``metadata.yaml`` (recording not closed) and a
bare ``.mcap`` file are scanned record by record (:func:`adp_tracker.bag.scan.scan_mcap`), which
recovers what an unfinished, truncated or corrupted file still holds and says what was lost
in :attr:`RawBag.warnings`.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from rosbags.rosbag2 import Reader

from adp_tracker.bag.cdr import typestore
from adp_tracker.bag.errors import BagError, BagWarning, WarningCode
from adp_tracker.bag.metadata import METADATA_FILE
from adp_tracker.bag.scan import McapScan, scan_mcap

__all__ = ['RawBag', 'RawMessage', 'iter_messages', 'normalize_topic', 'read_raw']

RawMessage = tuple[int, str, bytes]
"""One message: (log time ns, message type, CDR bytes)."""


@dataclass
class RawBag:
    """Messages of a bag grouped by topic: ``{topic: [(log_time_ns, msgtype, cdr bytes)]}``."""

    topics: dict[str, list[RawMessage]] = field(default_factory=lambda: defaultdict(list))
    types: dict[str, str] = field(default_factory=dict)
    files: list[Path] = field(default_factory=list)
    warnings: list[BagWarning] = field(default_factory=list)
    total_messages: int = 0  # in the bag, on every topic (also those not read)

    def warn(self, code: WarningCode, text: str) -> None:
        """Add a warning."""
        self.warnings.append(BagWarning(code, text))


def normalize_topic(topic: str) -> str:
    """A topic name without its leading '/' (bags store them either way)."""
    return topic.lstrip('/')


def _bag_files(bag_path: Path) -> tuple[list[Path], bool]:
    """The storage files of a bag and whether metadata.yaml exists."""
    if not bag_path.exists():
        raise BagError(f'bag {bag_path} does not exist')
    if bag_path.is_file():
        if bag_path.name == METADATA_FILE:
            return _bag_files(bag_path.parent)
        return [bag_path], False
    has_meta = (bag_path / METADATA_FILE).is_file()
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
    with Reader(bag_dir) as reader:
        conns = [c for c in reader.connections if _is_wanted(normalize_topic(c.topic), wanted)]
        out.total_messages += reader.message_count
        for conn in reader.connections:
            out.types.setdefault(normalize_topic(conn.topic), conn.msgtype)
        for conn, t_ns, raw in reader.messages(connections=conns):
            out.topics[normalize_topic(conn.topic)].append((t_ns, conn.msgtype, bytes(raw)))


def _add_scan(scan: McapScan, wanted: set[str] | None, out: RawBag) -> None:
    """Merge one scanned file into ``out`` (messages of unknown channels are counted)."""
    out.warnings.extend(scan.warnings)
    for topic, msgtype in scan.channels.values():
        out.types.setdefault(topic, msgtype)
    out.total_messages += len(scan.messages)
    lost = 0
    for cid, log_time, data in scan.messages:
        topic, msgtype = scan.channels.get(cid, ('', ''))
        if not topic:
            lost += 1
        elif _is_wanted(topic, wanted):
            out.topics[topic].append((log_time, msgtype, data))
    if lost:
        out.warn(WarningCode.LOST_CHANNEL,
                 f'{scan.file.name}: {lost} messages of unknown channels dropped (their '
                 'channel records were in a damaged part)')


def read_raw(bag_path: str | Path, topics: Sequence[str] | None = None) -> RawBag:
    """All (or the named) topics' raw messages of a bag, tolerant of unfinished files.

    ``topics`` are matched after '/'-stripping, also under a namespace (``ns/odom``).
    """
    bag_path = Path(bag_path)
    files, has_meta = _bag_files(bag_path)
    wanted = None if topics is None else {normalize_topic(t) for t in topics}
    out = RawBag(files=files)
    if has_meta and bag_path.is_dir():
        try:
            _read_with_rosbags(bag_path, wanted, out)
            return out
        except Exception as exc:  # noqa: BLE001 - rosbags refuses it: scan record by record
            out = RawBag(files=files)
            out.warn(WarningCode.ROSBAGS_REFUSED,
                     f'{bag_path}: rosbags could not read the bag ({exc}); scanning the MCAP '
                     'file record by record')
    elif bag_path.is_dir():
        out.warn(WarningCode.NO_METADATA,
                 f'{bag_path}: no {METADATA_FILE} (recording not closed?); reading '
                 f'{", ".join(f.name for f in files)} directly')
    for file in files:
        if file.suffix != '.mcap':
            raise BagError(f'{file}: only MCAP storage is supported without {METADATA_FILE}')
        _add_scan(scan_mcap(file), wanted, out)
    for msgs in out.topics.values():
        msgs.sort(key=lambda m: m[0])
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
