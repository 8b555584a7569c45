"""What the `sim` node publishes each odometry period, and its diagnostics (a mixin).

Once per state: `/clock` (unless it follows another simulator's clock), `joint_states`, `/tf`
(odom → base_link from the odometry, odom → base_link_truth from the ground truth; every frame
name behind ``frame_prefix``), `ground_truth/odom`, `odom`; `slip_state` at ``monitor_rate_hz``
and at each change of the slip's on/off or segment. `/tf`, `ground_truth/odom` and
`slip_state` are built only while someone subscribes to them.
"""

from __future__ import annotations

from collections.abc import Callable
import time
from typing import Any

from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
import numpy as np
from numpy.typing import NDArray
from rclpy.publisher import Publisher
from rosgraph_msgs.msg import Clock as ClockMsg

from adp_tracker.ros.diagnostics import ERROR, OK, WARN, Status, status_name
from adp_tracker.ros.messages import labelled_array
from adp_tracker.ros.msgconv import s_to_sec_nanosec
from adp_tracker.ros.rate_gate import RateGate
from sim_node.messages import (
    SLIP_STATE_LABELS,
    joint_state_message,
    odometry_message,
    planar_covariance,
    transform_message,
)
from sim_node.model import Simulator

__all__ = ['SimOutput', 'prefixed']


def prefixed(prefix: str, frame: str) -> str:
    """``frame`` behind ``prefix`` (``robot1/`` + ``odom``); '' stays '' (no frame)."""
    return prefix + frame if frame else ''


class SimOutput:
    """Mixin of :class:`~sim_node.sim.SimNode`: the messages of one state, the diagnostics.

    Uses the node's ``sim``, ``_values``, the publishers and the lockstep bookkeeping.
    """

    sim: Simulator
    _values: dict[str, Any]
    clock_pub: Publisher | None
    joint_pub: Publisher
    truth_pub: Publisher
    odom_pub: Publisher
    slip_pub: Publisher
    tf_pub: Publisher | None
    _slip_gate: RateGate
    _odom_msgs: dict[bool, Odometry]
    _pose_covariance: dict[bool, tuple[tuple[float, float], NDArray[np.float64]]]
    _joint_msg: Any
    _slip_key: tuple[bool, int] | None
    _tf_message: Any
    _lockstep: bool
    _published_once: bool
    _measurement_t: float
    _measurement: tuple[float, NDArray[np.float64]] | None
    _state_stamp_ns: int
    _last_publish_wall: float
    _waiting_for_command: bool
    published_steps: int
    lockstep_timeouts: int
    lockstep_waits: int
    diverged_at_s: float | None
    finished: bool
    command_type: str
    commands_received: int
    ignored_commands: int
    stale_commands: int
    _window: tuple[float, float, int, bool]
    # sim_node.sim.SimNode's and sim_node.clock_follow.ClockFleet's
    _ready: Callable[[], bool]
    _clock_after_publish: Callable[[], None]
    _clock_values: Callable[[], dict[str, Any]]
    _check_one_clock: Callable[[], None]

    def frame(self, key: str) -> str:
        """The frame parameter ``key`` (``odom_frame``, ...) behind ``frame_prefix``."""
        return prefixed(self._values['frame_prefix'], self._values[key])

    def _stamp(self) -> Time:
        sec, nanosec = s_to_sec_nanosec(self.sim.t_s)
        return Time(sec=sec, nanosec=nanosec)

    def _owns_clock(self) -> bool:
        return bool(self._values['publish_clock']) and self._values['clock_mode'] == 'publish'

    def _publish(self) -> None:
        stamp = self._stamp()
        new_state = not self._published_once or self._measurement_t != self.sim.t_s
        if self._owns_clock() and self.clock_pub is not None:
            self.clock_pub.publish(ClockMsg(clock=stamp))
        q = self.sim.state
        rates = self.sim.rates()
        self.joint_pub.publish(joint_state_message(stamp, q[3], rates[3], self._joint_msg))
        if self._measurement is None or self._measurement[0] != self.sim.t_s:
            # one noise draw per state: a lockstep republish sends the same measurement
            self._measurement = (self.sim.t_s, self.sim.measure())
        odom_q = self._measurement[1]
        # tf2 warns about a repeated stamp; a message nobody subscribes to is not built
        if self.tf_pub is not None and new_state and self.tf_pub.get_subscription_count():
            self.tf_pub.publish(self._transforms(stamp, odom_q, q))
        if self.truth_pub.get_subscription_count():
            self.truth_pub.publish(self._odometry(stamp, q, rates, ground_truth=True))
        self.odom_pub.publish(self._odometry(stamp, odom_q, rates, ground_truth=False))
        self._publish_slip()
        if new_state:
            self.published_steps += 1
            self._measurement_t = self.sim.t_s
        self._published_once = True
        self._state_stamp_ns = stamp.sec * 1_000_000_000 + stamp.nanosec
        self._last_publish_wall = time.monotonic()
        self._waiting_for_command = self._lockstep
        self._clock_after_publish()

    def _publish_slip(self) -> None:
        """slip_state at monitor_rate_hz and at every change of slip on/off or segment."""
        index, amplitude = self.sim.slip_segment_now()
        key = (index >= 0, index)                # (slip active = a segment acts)
        due = self._slip_gate.due(self.sim.t_s)  # the gate sees every stamp
        if (due or key != self._slip_key) and self.slip_pub.get_subscription_count():
            active, *slip = self.sim.slip_now()  # the rates only for a message sent
            self._slip_key = key
            self.slip_pub.publish(labelled_array(
                SLIP_STATE_LABELS, (float(active), *slip, amplitude, float(index))))

    def _odometry(self, stamp: Time, q: NDArray[np.float64],
                  rates: tuple[float, float, float, float], ground_truth: bool) -> Odometry:
        child = self.frame('base_frame')
        if ground_truth:
            child = self.frame('truth_frame') or child
        variances = (0.0, 0.0) if ground_truth else self.sim.odometry_variances()
        kept = self._pose_covariance.get(ground_truth)
        if kept is None or kept[0] != variances:   # (constant but for the drift model)
            cov = np.array(planar_covariance(*variances))
            cov.setflags(write=False)
            kept = self._pose_covariance[ground_truth] = (variances, cov)
        # each publisher's own message, filled in again (publish serializes it at once)
        return odometry_message(stamp, self.frame('odom_frame'), child, q, rates, variances,
                                self._odom_msgs[ground_truth], kept[1])

    def _transforms(self, stamp: Time, odom_q: NDArray[np.float64],
                    truth_q: NDArray[np.float64]) -> object:
        """The TFMessage: odom → base frame (odometry) and odom → truth frame."""
        odom = self.frame('odom_frame')
        transforms = [transform_message(stamp, odom, self.frame('base_frame'),
                                        odom_q[0], odom_q[1], odom_q[2])]
        if self._values['truth_frame']:
            transforms.append(transform_message(stamp, odom, self.frame('truth_frame'),
                                                truth_q[0], truth_q[1], truth_q[2]))
        return self._tf_message(transforms=transforms)

    def _diagnostics(self) -> list[Status]:
        """The simulator's health: pace, slip, lockstep, divergence (one status)."""
        self._check_one_clock()
        wall, sim_t, timeouts = time.monotonic(), self.sim.t_s, self.lockstep_timeouts
        running = self._ready() and not self.finished
        wall0, sim0, timeouts0, was_running = self._window
        self._window = (wall, sim_t, timeouts, running)
        achieved = (sim_t - sim0) / (wall - wall0) if wall > wall0 else 0.0
        target = self._values['real_time_factor']
        level, message = OK, ('running' if running else
                              'finished' if self.finished else 'waiting for start')
        if self.diverged_at_s is not None:
            level, message = ERROR, f'diverged at t = {self.diverged_at_s:.3f} s'
        elif timeouts > timeouts0:
            level, message = WARN, f'lockstep: {timeouts - timeouts0} command timeout(s)'
        elif running and was_running and target > 0.0 and achieved < 0.9 * target \
                and self._values['clock_mode'] == 'publish':
            level, message = WARN, f'real-time factor {achieved:.2f} below the target {target:g}'
        slip = self.sim.config.slip
        segment, amplitude = self.sim.slip_segment_now()
        values = {
            'sim_time_s': sim_t, 'real_time_factor_target': target,
            'real_time_factor_achieved': achieved, 'slip_model': slip.label,
            'slip_active': segment >= 0, 'slip_amplitude': amplitude,
            'lockstep': self._lockstep, 'lockstep_waits': self.lockstep_waits,
            'lockstep_timeouts': timeouts, 'diverged': self.diverged_at_s is not None,
            'diverged_at_s': self.diverged_at_s, 'command_type': self.command_type,
            'commands_received': self.commands_received,
            'commands_ignored_non_finite': self.ignored_commands,
            'commands_stale': self.stale_commands, 'published_steps': self.published_steps,
            'noise_model': self.sim.config.noise_model, 'tf': self.tf_pub is not None,
            **self._clock_values(),
        }
        if self._values['frame_prefix']:
            values['odom_frame'] = self.frame('odom_frame')
        node: Any = self
        return [Status(name=status_name(node, 'simulator'), level=level, message=message,
                       hardware_id='adp_tracker/sim', values=values)]
