"""Record-by-record scan of an MCAP file that may be unfinished, truncated or corrupted.

Only the public ``mcap.stream_reader.StreamReader`` is used. The file is read into memory and
scanned with ``emit_chunks=True``, so each Chunk record comes out whole; the position of the
in-memory stream after each record gives the byte range that was read completely. Each chunk
is then opened by a second StreamReader over just that record's bytes (``skip_magic=True``,
``validate_crcs=True``), which decompresses it and checks its CRC: a chunk failing there is
skipped with a warning and the scan goes on with the next record. The scan stops at the first
record that cannot be framed (a truncated or garbled tail).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Final

from mcap.exceptions import EndOfFile
from mcap.records import Channel, Chunk, Footer, McapRecord, Message, Schema
from mcap.stream_reader import StreamReader

from adp_tracker.bag.errors import BagError, BagWarning, WarningCode

__all__ = ['McapScan', 'scan_mcap']

MAGIC_BYTES: Final = 8


@dataclass
class McapScan:
    """What a scan recovered: channels ``{id: (topic, msgtype)}``, messages, warnings."""

    file: Path
    channels: dict[int, tuple[str, str]] = field(default_factory=dict)
    messages: list[tuple[int, int, bytes]] = field(default_factory=list)  # (channel, ns, cdr)
    warnings: list[BagWarning] = field(default_factory=list)
    schemas: dict[int, str] = field(default_factory=dict)

    def take(self, record: McapRecord) -> None:
        """Keep a Schema, Channel or Message record (others carry nothing we read)."""
        if isinstance(record, Message):
            self.messages.append((record.channel_id, record.log_time, record.data))
        elif isinstance(record, Channel):
            self.channels[record.id] = (record.topic.lstrip('/'),
                                        self.schemas.get(record.schema_id, ''))
        elif isinstance(record, Schema):
            self.schemas[record.id] = record.name

    def warn(self, code: WarningCode, text: str) -> None:
        """Add a warning about this file."""
        self.warnings.append(BagWarning(code, f'{self.file.name}: {text}'))


def _chunk_records(raw_record: bytes, chunk: Chunk) -> list[McapRecord]:
    """The records inside one Chunk record (its bytes as in the file); raises if damaged."""
    reader = StreamReader(BytesIO(raw_record), skip_magic=True, validate_crcs=True,
                          record_size_limit=len(raw_record))
    records: list[McapRecord] = []
    try:
        for record in reader.records:
            records.append(record)
    except EndOfFile:  # the normal end: no record follows the chunk in raw_record
        if not records and chunk.uncompressed_size:
            raise ValueError('chunk content does not parse') from None
    return records


@dataclass(frozen=True)
class _ScanEnd:
    """How a scan ended: footer seen, bytes read whole, the error that stopped it (if any)."""

    finished: bool
    good_bytes: int
    error: Exception | None = None


def _scan_records(data: bytes, scan: McapScan) -> _ScanEnd:
    """Feed every readable record of ``data`` to ``scan`` up to the first unframeable one."""
    buf = BytesIO(data)
    reader = StreamReader(buf, emit_chunks=True, validate_crcs=False,
                          record_size_limit=len(data))
    good = MAGIC_BYTES  # byte offset after the last record read completely
    try:
        for record in reader.records:
            start, good = good, buf.tell()
            if isinstance(record, Chunk):
                try:
                    inner = _chunk_records(data[start:good], record)
                except Exception as exc:  # noqa: BLE001 - CRC, decompression, framing alike
                    scan.warn(WarningCode.CORRUPTED_CHUNK,
                              f'corrupted chunk at bytes {start}-{good} skipped '
                              f'({type(exc).__name__}: {exc})')
                    continue
                for inner_record in inner:
                    scan.take(inner_record)
            else:
                scan.take(record)
                if isinstance(record, Footer):
                    return _ScanEnd(True, good)
    except Exception as exc:  # noqa: BLE001 - McapError, EOF, struct errors alike
        return _ScanEnd(False, good, exc)
    return _ScanEnd(False, good)


def scan_mcap(file: Path) -> McapScan:
    """Scan one MCAP file (see the module docstring); BagError if nothing is readable."""
    data = file.read_bytes()
    size = len(data)
    if size == 0:
        raise BagError(f'{file}: the file is empty (0 bytes)')
    scan = McapScan(file)
    end = _scan_records(data, scan)
    exc, good = end.error, end.good_bytes
    readable = bool(scan.messages or scan.channels)
    if exc is not None and not (isinstance(exc, EndOfFile) and good == size and readable):
        why = f'{type(exc).__name__}: {str(exc) or "unexpected end of file"}'
        if not readable:
            raise BagError(f'{file}: not a readable MCAP file ({why})') from exc
        scan.warn(WarningCode.TRUNCATED,
                  f'truncated or corrupted at byte {good} of {size} ({why}); '
                  f'{len(scan.messages)} messages recovered, the last {size - good} bytes are '
                  'unreadable')
    elif not end.finished:  # a clean end at a record boundary: an unclosed recording
        scan.warn(WarningCode.NO_FOOTER,
                  'the file ends without an MCAP footer (recording not closed, e.g. killed); '
                  f'{len(scan.messages)} messages recovered up to the last complete chunk')
    return scan
