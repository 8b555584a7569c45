"""`/diagnostics` for any node: one `diagnostic_msgs/DiagnosticArray` about once a second.

A node hands :class:`DiagnosticsPublisher` a function returning its :class:`Status` list; the
publisher calls it on a *wall-clock* (steady) timer, so health is reported at ~1 Hz of real
time whether sim time runs fast, slow or not at all (a stalled simulation keeps reporting).
The array's header stamp is the node clock's time (sim time under ``use_sim_time``) unless
the node passes its own stamp source (the simulator stamps with the time it simulates).

Status names follow diagnostic_updater's ``'<node>: <what>'``; values are formatted as text
(floats with 6 significant digits, booleans as true/false).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Final

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ['DIAGNOSTICS_QOS', 'ERROR', 'LEVEL_NAMES', 'OK', 'STALE', 'TOPIC_DIAGNOSTICS', 'WARN',
           'DiagnosticsPublisher', 'Status', 'diagnostic_array', 'format_value',
           'status_name']

#: the levels of diagnostic_msgs/DiagnosticStatus
OK: Final = 0
WARN: Final = 1
ERROR: Final = 2
STALE: Final = 3
LEVEL_NAMES: Final = ('OK', 'WARN', 'ERROR', 'STALE')
TOPIC_DIAGNOSTICS: Final = '/diagnostics'
#: as diagnostic_updater publishes: reliable, volatile, keep last 10
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)

ValueLike = bool | int | float | str | None


def format_value(value: ValueLike) -> str:
    """A key/value's text: floats to 6 significant digits, booleans true/false, None ''."""
    if value is None:
        return ''
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return f'{value:.6g}'
    return str(value)


@dataclass(frozen=True)
class Status:
    """One component's health: name, level (OK/WARN/ERROR/STALE), message, key/values."""

    name: str
    level: int = OK
    message: str = ''
    values: Mapping[str, ValueLike] | None = None
    hardware_id: str = ''

    def __post_init__(self) -> None:
        if self.level not in (OK, WARN, ERROR, STALE):
            raise ValueError(f'level: {self.level!r} is not one of 0..3 {LEVEL_NAMES}')

    def to_msg(self) -> DiagnosticStatus:
        """The `diagnostic_msgs/DiagnosticStatus`."""
        return DiagnosticStatus(
            level=bytes([self.level]), name=self.name, message=self.message,
            hardware_id=self.hardware_id,
            values=[KeyValue(key=key, value=format_value(value))
                    for key, value in (self.values or {}).items()])


def diagnostic_array(statuses: Sequence[Status], stamp: Time) -> DiagnosticArray:
    """A `DiagnosticArray` of ``statuses`` stamped ``stamp``."""
    msg = DiagnosticArray(status=[status.to_msg() for status in statuses])
    msg.header.stamp = stamp
    return msg


class DiagnosticsPublisher:
    """Publishes ``collect()`` on `/diagnostics` every ``period_s`` of wall time (0 = never).

    ``stamp`` gives the header stamp (default: the node clock now). :meth:`publish` sends one
    array at once (e.g. on a state change the monitor should see immediately).
    """

    def __init__(self, node: Node, collect: Callable[[], Sequence[Status]],
                 period_s: float = 1.0, stamp: Callable[[], Time] | None = None) -> None:
        if not period_s >= 0.0:
            raise ValueError(f'period_s: must be >= 0, got {period_s}')
        self._node = node
        self._collect = collect
        self._stamp = stamp or (lambda: node.get_clock().now().to_msg())
        self._pub = node.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS, DIAGNOSTICS_QOS)
        #: arrays published so far
        self.published = 0
        self._timer = None
        if period_s > 0.0:
            self._timer = node.create_timer(period_s, self.publish,
                                            clock=Clock(clock_type=ClockType.STEADY_TIME))

    def publish(self) -> None:
        """Collect the statuses and publish them now."""
        self._pub.publish(diagnostic_array(self._collect(), self._stamp()))
        self.published += 1

    def destroy(self) -> None:
        """Stop the timer and remove the publisher (the node stays)."""
        if self._timer is not None:
            self._node.destroy_timer(self._timer)
            self._timer = None
        self._node.destroy_publisher(self._pub)


def status_name(node: Node, what: str) -> str:
    """``'<node>: <what>'`` with the node's namespace: ``robot1/sim: simulator``.

    /diagnostics is one global topic for every robot, so the namespace tells them apart
    (a node in the root namespace keeps diagnostic_updater's ``sim: simulator``).
    """
    return f'{node.get_fully_qualified_name().lstrip("/")}: {what}'
