"""What can go wrong with a bag: :class:`BagError` (raised) and :class:`BagWarning` (reported).

A warning carries a :class:`WarningCode` next to its text: callers decide on codes (``--strict``
refuses a bag with a code of :data:`DAMAGE_CODES`), the text is only for people and may change.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from adp_tracker.core.rundata import RunData

__all__ = ['DAMAGE_CODES', 'BagError', 'BagWarning', 'WarningCode', 'damage_of']


class WarningCode(StrEnum):
    """Kinds of problems met while reading a bag (the value is a stable identifier)."""

    NO_METADATA = 'no_metadata'          # a bag directory without metadata.yaml
    ROSBAGS_REFUSED = 'rosbags_refused'  # the rosbags reader failed; the file was scanned
    NO_FOOTER = 'no_footer'              # the MCAP file ends without a footer (not closed)
    TRUNCATED = 'truncated'              # the tail of the file is unreadable
    CORRUPTED_CHUNK = 'corrupted_chunk'  # a chunk failing its CRC (or framing) was skipped
    LOST_CHANNEL = 'lost_channel'        # messages whose channel record was in a damaged part
    WRONG_TYPE = 'wrong_type'            # a known topic with another message type: ignored
    UNDECODABLE = 'undecodable'          # messages that could not be deserialized: skipped
    UNUSABLE_PATH = 'unusable_path'      # the recorded reference path cannot be rebuilt
    SEVERAL_PATHS = 'several_paths'      # the path changed during the run: versions (replans)
    WEIGHTS_WIDTH = 'weights_width'      # critic weight messages of another length: skipped
    FRAME_MISMATCH = 'frame_mismatch'    # the path and the state are in different frames
    SEVERAL_RUNS = 'several_runs'        # the bag spans a restart: it holds several runs


DAMAGE_CODES: frozenset[WarningCode] = frozenset(
    {WarningCode.NO_FOOTER, WarningCode.TRUNCATED, WarningCode.CORRUPTED_CHUNK})
"""Codes meaning the file itself is damaged or unfinished (what ``--strict`` refuses)."""


@dataclass(frozen=True)
class BagWarning:
    """One problem met while reading: a :class:`WarningCode` and a text for the report."""

    code: WarningCode
    text: str

    def __str__(self) -> str:
        return self.text


def damage_of(warnings: Iterable[BagWarning]) -> tuple[BagWarning, ...]:
    """The warnings whose code is one of :data:`DAMAGE_CODES`, in order."""
    return tuple(w for w in warnings if w.code in DAMAGE_CODES)


class BagError(RuntimeError):
    """A bag cannot be read (or written) as asked.

    ``partial`` holds what could be recovered (``read_run(strict=True)`` on a damaged bag) and
    ``warnings`` the structured warnings that caused the refusal.
    """

    def __init__(self, message: str, partial: RunData | None = None,
                 warnings: Iterable[BagWarning] = ()) -> None:
        super().__init__(message)
        self.partial = partial
        self.warnings = tuple(warnings)
