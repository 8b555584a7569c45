"""The rosbag2 side of a bag: QoS profiles and ``metadata.yaml`` (format version 9).

rosbags has public types for a QoS profile (:class:`rosbags.interfaces.Qos`) but no public
function that writes bag metadata, so the metadata is written here as plain YAML in the
documented rosbag2 layout (``rosbag2_bagfile_information``, version 9, storage ``mcap``),
key for key as rosbag2 and rosbags write it. The same QoS text goes into each MCAP channel's
``offered_qos_profiles`` entry, as ``ros2 bag record`` stores it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final, TypedDict

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
import yaml

from adp_tracker.core import interfaces as itf

__all__ = [
    'METADATA_FILE', 'NO_MESSAGE_START_NS', 'ROS_DISTRO', 'ROSBAG_VERSION', 'STORAGE_ID',
    'TopicRecord', 'bag_metadata', 'make_qos', 'metadata_yaml', 'qos_yaml', 'topic_qos',
]

ROSBAG_VERSION: Final = 9
STORAGE_ID: Final = 'mcap'
METADATA_FILE: Final = 'metadata.yaml'
ROS_DISTRO: Final = 'jazzy'
NO_MESSAGE_START_NS: Final = 2**63 - 1
"""``starting_time`` of a bag without messages (as rosbags writes it)."""


class _QosTimeDict(TypedDict):
    sec: int
    nsec: int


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


def _time(t: QosTime) -> _QosTimeDict:
    return {'sec': int(t.sec), 'nsec': int(t.nsec)}


def _qos_dict(qos: Qos) -> dict[str, object]:
    """One profile as rosbag2 v9 writes it (policy names in lower case)."""
    return {
        'history': qos.history.name.lower(),
        'depth': int(qos.depth),
        'reliability': qos.reliability.name.lower(),
        'durability': qos.durability.name.lower(),
        'deadline': _time(qos.deadline),
        'lifespan': _time(qos.lifespan),
        'liveliness': qos.liveliness.name.lower(),
        'liveliness_lease_duration': _time(qos.liveliness_lease_duration),
        'avoid_ros_namespace_conventions': bool(qos.avoid_ros_namespace_conventions),
    }


def _dump(data: object) -> str:
    return yaml.safe_dump(data, default_flow_style=False)


def qos_yaml(profiles: Sequence[Qos]) -> str:
    """The ``offered_qos_profiles`` text of an MCAP channel (a YAML list of profiles)."""
    return _dump([_qos_dict(q) for q in profiles]).strip()


@dataclass
class TopicRecord:
    """A recorded topic as the metadata lists it; ``message_count`` grows while writing."""

    name: str
    msgtype: str
    type_hash: str  # RIHS01 type description hash
    qos: Qos
    channel_id: int
    message_count: int = 0


def bag_metadata(file_name: str, topics: Sequence[TopicRecord], start_ns: int,
                 end_ns: int) -> dict[str, object]:
    """The ``rosbag2_bagfile_information`` mapping of a one-file MCAP bag.

    ``start_ns``/``end_ns``: first and last log time [ns] (``NO_MESSAGE_START_NS`` and 0
    without messages).
    """
    def duration() -> dict[str, int]:  # a new mapping per use: YAML without anchors
        return {'nanoseconds': max(0, end_ns - start_ns)}

    def start() -> dict[str, int]:
        return {'nanoseconds_since_epoch': start_ns}

    count = sum(t.message_count for t in topics)
    return {
        'version': ROSBAG_VERSION,
        'storage_identifier': STORAGE_ID,
        'relative_file_paths': [file_name],
        'duration': duration(),
        'starting_time': start(),
        'message_count': count,
        'topics_with_message_count': [
            {'topic_metadata': {'name': t.name, 'type': t.msgtype,
                                'serialization_format': 'cdr',
                                'offered_qos_profiles': [_qos_dict(t.qos)],
                                'type_description_hash': t.type_hash},
             'message_count': t.message_count}
            for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'files': [{'path': file_name, 'starting_time': start(), 'duration': duration(),
                   'message_count': count}],
        'custom_data': None,
        'ros_distro': ROS_DISTRO,
    }


def metadata_yaml(info: dict[str, object], *, top_level: bool = True) -> str:
    """``metadata.yaml`` text (``top_level``) or the bare mapping, as stored in the MCAP file."""
    if top_level:
        return _dump({'rosbag2_bagfile_information': info})
    return _dump(info).strip()
