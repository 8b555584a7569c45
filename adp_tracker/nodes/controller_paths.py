"""The `controller` node's reference path intake: both durabilities, once each, in odom.

``reference_path`` is subscribed twice, raw: VOLATILE (what Nav2's planner server publishes
on /plan) and TRANSIENT_LOCAL (a latched publisher, the `reference` node; a path latched
before the controller started included). A latched publisher reaches both subscriptions, so a
path is taken once per content (SHA-1 of the serialized bytes, header stamp included): the
same message twice is counted as a duplicate, not as a second path. (The VOLATILE publisher
sees the TRANSIENT_LOCAL subscription as incompatible and may log so; no message is lost.)

A path in another frame than the odometry's (``frame_id``; a path frame '' counts as it) is
transformed into it through TF (``tf2_ros.Buffer.lookup_transform``, the latest transform)
where tf2_ros is installed, and transformed again when that transform moves (checked every
``TF_CHECK_PERIOD_S``). Without tf2_ros, or without the transform, the path is refused:
the loop is left with no path (status ``path_frame_unavailable``, a zero command) and the
reason logged in one line — never used as if it were in the odometry's frame.
"""

from __future__ import annotations

from collections import deque
import gc
import hashlib
import math
import threading
from typing import Any

from nav_msgs.msg import Path
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.time import Time

from adp_tracker.core import governor as gov
from adp_tracker.core import interfaces as itf
from adp_tracker.core.loop import ControlLoop
from adp_tracker.core.statuses import STATUS_PATH_FRAME
from adp_tracker.path import ReferencePath, path_from_arrays
from adp_tracker.path.frames import transform_arrays
from adp_tracker.ros.messages import path_arrays_from_cdr
from adp_tracker.ros.msgconv import quaternion_to_yaw
from adp_tracker.ros.optional import optional_import
from adp_tracker.ros.qos import LATCHED_QOS
from adp_tracker.ros.workers import LatestWorker, ThrottledLog

__all__ = ['PATH_QOS_LATCHED', 'PATH_QOS_VOLATILE', 'TF_CHECK_PERIOD_S', 'PathFrameError',
           'PathIntake']

#: the two subscriptions' QoS: latched (depth 1) and as Nav2 publishes /plan (volatile)
PATH_QOS_LATCHED = LATCHED_QOS
PATH_QOS_VOLATILE = QoSProfile(depth=1, reliability=LATCHED_QOS.reliability,
                               history=LATCHED_QOS.history,
                               durability=DurabilityPolicy.VOLATILE)
#: period of the check whether the transform of a path in another frame moved [s]
TF_CHECK_PERIOD_S = 0.5
#: the transform moved when it did by more than this [m] / [rad]
_MOVED_M, _MOVED_RAD = 0.005, 0.001
_SEEN = 8   # digests of the last paths remembered
#: a path message up to this size [bytes] (about 2000 poses, ~5 ms to build) is built in its
#: callback, so it is taken at the next control step (deterministic in lockstep, where the
#: simulator would otherwise run on while a worker thread waits for the GIL); bigger ones are
#: built off the control callback
INLINE_PATH_BYTES = 200_000


class PathFrameError(ValueError):
    """A path's frame cannot be transformed into the odometry's (the one-line reason)."""


class PathIntake:
    """Mixin of :class:`~adp_tracker.nodes.controller.ControllerNode`: the path's way in.

    Uses the node's ``loop``, ``_lock``, ``_log``, ``_values``, ``frames``, ``received`` and
    ``config``; counts in ``path_counts`` (received, duplicates, taken, replans, refused).
    """

    loop: ControlLoop
    _lock: threading.RLock
    _log: ThrottledLog
    _values: dict[str, Any]
    frames: gov.FrameCheck
    received: dict[str, int]
    path_worker: LatestWorker[bytes]

    @property
    def odom_frame(self) -> str:
        """The odometry's frame: ``frame_id`` behind ``frame_prefix`` ('' = no check)."""
        frame = str(self._values['frame_id'])
        return str(self._values['frame_prefix']) + frame if frame else ''

    def _setup_paths(self) -> None:
        node: Any = self
        self.path_counts = dict.fromkeys(
            ('received', 'duplicates', 'taken', 'replans', 'refused'), 0)
        self._seen: deque[bytes] = deque(maxlen=_SEEN)
        #: why the last path was refused ('' when the last one was taken)
        self.path_refusal = ''
        self._frame_path: tuple[bytes, str, tuple[float, float, float]] | None = None
        tf2_ros = optional_import('tf2_ros')
        self._tf2 = tf2_ros
        self._tf_buffer = tf2_ros.Buffer() if tf2_ros is not None else None
        self._tf_listener = (tf2_ros.TransformListener(self._tf_buffer, node)
                             if tf2_ros is not None else None)
        quiet = SubscriptionEventCallbacks(incompatible_qos=lambda _event: None)
        node.create_subscription(Path, itf.TOPIC_REFERENCE_PATH, self._on_path,
                                 PATH_QOS_VOLATILE, raw=True)
        node.create_subscription(Path, itf.TOPIC_REFERENCE_PATH, self._on_path,
                                 PATH_QOS_LATCHED, raw=True, event_callbacks=quiet)
        if tf2_ros is not None:
            node.create_timer(TF_CHECK_PERIOD_S, self._check_transform,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _on_path(self, data: bytes) -> None:
        digest = hashlib.sha1(bytes(data), usedforsecurity=False).digest()
        with self._lock:
            self.path_counts['received'] += 1
            if digest in self._seen:   # the same message through the other subscription
                self.path_counts['duplicates'] += 1
                return
            self._seen.append(digest)
            self.received[itf.TOPIC_REFERENCE_PATH] += 1
        if len(data) <= INLINE_PATH_BYTES and self.path_worker.idle:   # (a big one in work:
            try:                                                       # the newer after it)
                self._build_path(bytes(data))
            except Exception as exc:  # noqa: BLE001 (as the worker: the last path kept)
                node: Any = self
                node.get_logger().error(f'reference path refused, keeping the last one: {exc}')
            return
        self.path_worker.submit(data)

    # -- frames -----------------------------------------------------------------------------
    def _transform(self, frame_id: str) -> tuple[float, float, float]:
        """(x, y, yaw) of ``frame_id`` in the odometry frame; PathFrameError why not."""
        target = self.odom_frame
        why = f'reference path in frame {frame_id!r}, odometry in {target!r}'
        if self._tf_buffer is None or self._tf2 is None:
            raise PathFrameError(f'{why}: tf2_ros is not installed, it cannot be transformed '
                                 '(refused; publish the path in the odometry frame)')
        failure = getattr(self._tf2, 'TransformException', Exception)
        try:
            stamped = self._tf_buffer.lookup_transform(target, frame_id, Time())
        except failure as exc:
            raise PathFrameError(f'{why}: no transform ({str(exc).splitlines()[0]}): '
                                 'refused') from None
        tr, rot = stamped.transform.translation, stamped.transform.rotation
        pose = (float(tr.x), float(tr.y), float(quaternion_to_yaw(rot)))
        if not all(map(math.isfinite, pose)):
            raise PathFrameError(f'{why}: the transform is not finite: refused')
        return pose

    def _check_transform(self) -> None:
        """Steady timer: rebuild a path in another frame when its transform moved."""
        with self._lock:
            current = self._frame_path
        if current is None:
            return
        data, frame_id, used = current
        try:
            pose = self._transform(frame_id)
        except PathFrameError:
            return   # keep the last transform until it is back
        dx, dy = pose[0] - used[0], pose[1] - used[1]
        if math.hypot(dx, dy) > _MOVED_M or abs(math.remainder(pose[2] - used[2],
                                                                2.0 * math.pi)) > _MOVED_RAD:
            self.path_worker.submit(data)

    # -- build ------------------------------------------------------------------------------
    def _build_path(self, data: bytes) -> None:
        """Worker: decode, into odom, build, swap in atomically (the old path kept on error)."""
        frame_id, arrays = path_arrays_from_cdr(data)
        target = self.odom_frame
        moved: tuple[bytes, str, tuple[float, float, float]] | None = None
        if frame_id and target and frame_id != target:
            self.frames.first_wrong(itf.TOPIC_REFERENCE_PATH, frame_id)   # counted
            try:
                pose = self._transform(frame_id)
            except PathFrameError as exc:
                with self._lock:
                    self._frame_path = None
                    self.path_counts['refused'] += 1
                    self.path_refusal = str(exc)
                    self.loop.refuse_path(STATUS_PATH_FRAME, f'reference path refused (frame '
                                          f'{frame_id!r}): commanding zero')
                self._log('error', 'path_frame', str(exc))
                return
            arrays = transform_arrays(arrays, *pose)
            moved = (data, frame_id, pose)
        path = path_from_arrays(arrays, wheelbase_m=self.loop.wheelbase_m,
                                speed_m_s=self._values['reference_speed_m_s'])
        gc.freeze()  # its ~10^5 long-lived objects out of the cyclic GC: no later stall
        self._take_path(path, moved, arrays['x_m'].size)

    def _take_path(self, path: ReferencePath,
                   moved: tuple[bytes, str, tuple[float, float, float]] | None,
                   n_poses: int) -> None:
        node: Any = self
        with self._lock:
            replan = self.loop.path is not None
            # refused: the old one kept
            mode = self._values['tracking_mode']
            follow = mode == 'path' or (mode == 'auto' and not path.stamped)
            if problem := self.loop.set_path(path, from_arrival=not path.stamped, follow=follow):
                self._log('error', 'set_path', problem)
                return
            self._frame_path, self.path_refusal = moved, ''
            self.path_counts['taken'] += 1
            self.path_counts['replans'] += replan
            tracked = self.loop.path
        timing = 'from its stamps' if path.stamped else 'from its arrival'
        timing += ', path following' if follow else ''
        node.get_logger().info(
            f'{"replan" if replan else "reference"}: {path.length_m:.2f} m, timed {timing}, '
            f't = {tracked.t_start_s:.2f} .. {tracked.t_end_s:.2f} s ({n_poses} poses)')
