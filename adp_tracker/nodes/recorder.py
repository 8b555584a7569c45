"""`recorder` node: raw (CDR) subscriptions → incremental rosbag2 MCAP bag (bag.BagWriter).

Each message is written as received, stamped with the node clock (sim time with
``use_sim_time``), into MCAP chunks that are written out when they reach
``storage_chunk_size_bytes`` or are ``flush_period_s`` old (steady wall clock): a crash loses
at most that last chunk. ``close()`` (idempotent, also called by ``destroy_node``) finishes the
bag with its summary and ``metadata.yaml``. ``main()`` closes the bag on SIGINT and SIGTERM.

The command: a ``topics`` entry naming a command topic (``cmd_vel``, ``ackermann_cmd``) without
a type records the topic and type of ``command_type`` (the controller's and the simulator's).
`/diagnostics` about once a second of wall time: messages written, dropped, bytes, per topic.
"""

from __future__ import annotations

from collections.abc import Callable
import copy
from datetime import datetime
import importlib
from pathlib import Path
import signal
from typing import Any

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from adp_tracker.bag import BagError, BagWriter, make_qos
from adp_tracker.core import interfaces as itf
from adp_tracker.ros.commands import COMMAND_MSG_TYPES, COMMAND_TOPICS, COMMAND_TYPES
from adp_tracker.ros.diagnostics import (
    ERROR,
    OK,
    DiagnosticsPublisher,
    Status,
    ValueLike,
    status_name,
)
from adp_tracker.ros.param_overrides import warn_unknown_parameters
from adp_tracker.ros.params import Param, declare_params, on_set_validator
from adp_tracker.ros.qos import LATCHED_QOS, RELIABLE_QOS

__all__ = ['ALL_ENTRY', 'DEFAULT_TOPICS', 'FULL_TOPICS', 'PARAMS', 'RecorderNode', 'main',
           'message_class', 'parse_topics', 'resolve_bag_path']

#: what the analysis reads (adp_tracker.bag.run_reader): the state (ground truth, else the
#: odometry), the path, the commands, the steering angle, the slip and the critic weights
#: (both at the publishers' monitor_rate_hz), and the status changes
DEFAULT_TOPICS = (
    itf.TOPIC_ODOM, itf.TOPIC_GROUND_TRUTH, itf.TOPIC_CMD_VEL, itf.TOPIC_REFERENCE_PATH,
    itf.TOPIC_JOINT_STATES, itf.TOPIC_CRITIC_WEIGHTS, itf.TOPIC_CONTROLLER_STATUS,
    itf.TOPIC_SLIP_STATE, itf.TOPIC_TRACKING_ERROR,
)
#: ``topics: [all]``: every topic the nodes publish for a run (a study's full set; the
#: monitoring topics at the publishers' monitor_rate_hz, 0 there for every step)
FULL_TOPICS = DEFAULT_TOPICS + (
    itf.TOPIC_CROSS_TRACK_ERROR, itf.TOPIC_CRITIC_CONVERGENCE,
)
#: the ``topics`` entry that stands for :data:`FULL_TOPICS`
ALL_ENTRY = 'all'

PARAMS = (
    Param('topics', DEFAULT_TOPICS,
          "topics to record: names from interfaces.MSG_TYPES, or 'name:pkg/msg/Type' (a "
          "command topic without a type: the one of command_type), 'all' = every topic of a "
          'run (the default: what the analysis reads)', read_only=True),
    Param('command_type', 'twist_stamped', 'the command recorded (as the controller and the '
          'simulator): twist_stamped (TwistStamped on cmd_vel), twist (Twist on cmd_vel), '
          'ackermann (AckermannDriveStamped on ackermann_cmd)', choices=COMMAND_TYPES,
          read_only=True),
    Param('diagnostics_period_s', 1.0, 'wall time between /diagnostics arrays (0 = none)',
          0.0, 60.0, unit='s', read_only=True),
    Param('bag_path', '', "bag directory to create; '' = adp_run_YYYYmmdd_HHMMSS in the cwd",
          read_only=True),
    Param('on_existing', 'error', 'what to do when bag_path exists: refuse, or pick a new '
          'name (<path>_1, _2, ...) and log it', choices=('error', 'rename'), read_only=True),
    Param('storage_chunk_size_bytes', 262144, 'MCAP chunk size: a chunk is written once it '
          'holds this many bytes', min_value=1024, max_value=64 * 2**20, read_only=True,
          unit='bytes'),
    Param('queue_depth', 1000, 'subscription history depth (RELIABLE_QOS/LATCHED_QOS with a '
          'deeper queue, so a busy executor does not drop messages)', min_value=1,
          max_value=100000, read_only=True),
    Param('flush_period_s', 1.0, 'a chunk is written at the latest this long after its '
          'first message (wall time): the most a crash loses', min_value=0.01,
          max_value=60.0, read_only=True, unit='s'),
)


def message_class(msgtype: str) -> type:
    """The rclpy message class of ``pkg/msg/Type``."""
    parts = msgtype.split('/')
    if len(parts) != 3 or parts[1] != 'msg':
        raise ValueError(f"topics: message type {msgtype!r} is not of the form 'pkg/msg/Type'")
    try:
        return getattr(importlib.import_module(f'{parts[0]}.msg'), parts[2])
    except (ImportError, AttributeError) as exc:
        raise ValueError(f'topics: message type {msgtype!r} not found ({exc})') from exc


def parse_topics(entries: list[str], command_type: str = 'twist_stamped') -> dict[str, str]:
    """``['odom', 'x:std_msgs/msg/String']`` → ``{topic: msgtype}``; unknown names raise.

    An untyped command topic (``cmd_vel``, ``ackermann_cmd``) becomes the topic and type of
    ``command_type``; ``all`` stands for :data:`FULL_TOPICS`.
    """
    out: dict[str, str] = {}
    expanded = [name for entry in entries for name in (
        FULL_TOPICS if entry.strip() == ALL_ENTRY else (entry,))]
    for entry in expanded:
        name, _, msgtype = entry.partition(':')
        name = name.strip()
        if not name:
            raise ValueError(f'topics: empty topic name in {entry!r}')
        if not msgtype and name.lstrip('/') in COMMAND_TOPICS.values():
            name = ('/' if name.startswith('/') else '') + COMMAND_TOPICS[command_type]
            msgtype = COMMAND_MSG_TYPES[command_type]
        elif not msgtype:
            msgtype = itf.MSG_TYPES.get(name.lstrip('/'), '')
            if not msgtype:
                raise ValueError(f"topics: no known message type for {name!r}; write it as "
                                 f"'{name}:pkg/msg/Type'")
        out[name] = msgtype.strip()
    return out


def resolve_bag_path(bag_path: str, on_existing: str, now: datetime | None = None) -> Path:
    """The bag directory to create (see the ``bag_path``/``on_existing`` parameters)."""
    if not bag_path:
        bag_path = (now or datetime.now()).strftime('adp_run_%Y%m%d_%H%M%S')
    path = Path(bag_path)
    if not path.exists():
        return path
    if on_existing == 'error':
        raise BagError(f'bag_path: {path} exists already; not overwriting it '
                             "(choose another bag_path or set on_existing:=rename)")
    for i in range(1, 10000):
        candidate = path.with_name(f'{path.name}_{i}')
        if not candidate.exists():
            return candidate
    raise BagError(f'bag_path: no free name next to {path}')


class RecorderNode(Node):
    """Records the configured topics, unchanged (raw CDR), into a rosbag2 MCAP bag."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('recorder', **kwargs)
        self._writer: BagWriter | None = None
        #: params-file / override keys the node does not declare (warned about, ignored)
        self.unknown_parameters = warn_unknown_parameters(self, (p.name for p in PARAMS),
                                                          kwargs)
        values = declare_params(self, PARAMS)
        self.add_on_set_parameters_callback(on_set_validator(self, PARAMS))
        topics = parse_topics(list(values['topics']), values['command_type'])
        classes = {topic: message_class(msgtype) for topic, msgtype in topics.items()}
        requested = values['bag_path']
        self.bag_path = resolve_bag_path(requested, values['on_existing'])
        if requested and str(self.bag_path) != requested:
            self.get_logger().warning(f'bag_path {requested} exists: recording to '
                                      f'{self.bag_path} instead')
        self._writer = BagWriter(
            self.bag_path, chunk_size_bytes=values['storage_chunk_size_bytes'],
            flush_period_s=values['flush_period_s'])
        self.message_counts: dict[str, int] = {}
        #: bytes of message data written per topic (CDR, as received)
        self.bytes_written: dict[str, int] = {}
        self.dropped = 0
        self.dropped_counts: dict[str, int] = {}
        self._names: dict[str, str] = {}
        try:
            for topic, msgtype in topics.items():
                latched = topic.lstrip('/') == itf.TOPIC_REFERENCE_PATH
                qos = copy.copy(LATCHED_QOS if latched else RELIABLE_QOS)
                if not latched:  # the latched path keeps depth 1: only the last one counts
                    qos.depth = values['queue_depth']
                sub = self.create_subscription(classes[topic], topic,
                                               self._callback_for(topic), qos, raw=True)
                resolved = sub.topic_name  # fully qualified, as rosbag2 records it
                if resolved in self.message_counts:
                    self.destroy_subscription(sub)
                    self.get_logger().warning(f'topics: {topic} listed twice; recorded once')
                    continue
                self._writer.add_topic(resolved, msgtype, make_qos(
                    reliable=True, transient_local=latched, depth=qos.depth))
                self._names[topic] = resolved
                self.message_counts[resolved] = self.bytes_written[resolved] = 0
                self.dropped_counts[resolved] = 0
        except Exception:
            self.close()
            raise
        # Steady (wall) clock on purpose: pending data reaches the disk even when sim time
        # stops; it bounds what a crash loses, it does not pace anything in the run.
        self._flush_timer = self.create_timer(
            values['flush_period_s'], self._flush_if_due,
            clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._last_error = ''
        self.diagnostics = DiagnosticsPublisher(self, self._diagnostics,
                                                values['diagnostics_period_s'])
        self.get_logger().info(f'recording {len(topics)} topics to {self.bag_path}')

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return sum(self.message_counts.values())

    def _callback_for(self, topic: str) -> Callable[[bytes], None]:
        def callback(data: bytes) -> None:
            writer = self._writer
            if writer is None or writer.closed:
                return
            resolved = self._names[topic]
            try:
                writer.write(resolved, max(0, self.get_clock().now().nanoseconds), data)
            except (BagError, OSError) as exc:
                self.dropped += 1
                self.dropped_counts[resolved] += 1
                self._last_error = f'cannot write {resolved} to the bag: {exc}'
                if self.dropped == 1:
                    self.get_logger().error(self._last_error)
                return
            self.message_counts[resolved] += 1
            self.bytes_written[resolved] += len(data)
        return callback

    def _diagnostics(self) -> list[Status]:
        """The recorder's health: written, dropped, bytes, per topic counts."""
        closed = self._writer is None or self._writer.closed
        level, message = OK, ('closed' if closed else 'recording')
        if self.dropped:
            level, message = ERROR, f'{self.dropped} message(s) dropped: {self._last_error}'
        values: dict[str, ValueLike] = {
            'bag_path': str(self.bag_path), 'messages_written': self.message_count,
            'messages_dropped': self.dropped, 'bytes_written': sum(self.bytes_written.values()),
            'topics': len(self.message_counts)}
        for topic, count in self.message_counts.items():
            values[f'{topic} messages'] = count
            values[f'{topic} dropped'] = self.dropped_counts[topic]
        return [Status(name=status_name(self, 'recorder'), level=level, message=message,
                       hardware_id='adp_tracker/recorder', values=values)]

    def _flush_if_due(self) -> None:
        if self._writer is not None:
            try:
                self._writer.maybe_flush()
            except OSError as exc:
                self.get_logger().error(f'cannot flush the bag: {exc}')

    def flush(self) -> None:
        """Write the pending chunk to disk now."""
        if self._writer is not None:
            self._writer.flush()

    def close(self) -> None:
        """Finish the bag (summary, metadata.yaml) and stop recording; idempotent."""
        writer, self._writer = self._writer, None
        if writer is None or writer.closed:
            return
        writer.close()
        try:
            self.get_logger().info(
                f'closed {self.bag_path}: {writer.message_count} messages')
        except Exception:  # noqa: BLE001 - logging after the context is shut down
            pass

    def destroy_node(self) -> None:
        """Close the bag, then destroy the node."""
        self.close()
        if getattr(self, 'diagnostics', None) is not None:
            self.diagnostics.destroy()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """Run the recorder until SIGINT/SIGTERM or shutdown; the bag is closed cleanly."""
    stop = {'signal': 0}

    def on_signal(signum: int, _frame: object) -> None:
        stop['signal'] = signum  # only a flag: never interrupt a write half-way

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    node = None
    try:
        node = RecorderNode()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not stop['signal'] and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (ValueError, BagError) as exc:
        print(f'recorder: {exc}')
        raise SystemExit(2) from exc
    except ExternalShutdownException:
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)


if __name__ == '__main__':
    main()
