"""One `/clock` for several simulated robots: a simulator that follows another one's clock.

``clock_mode`` ``publish`` (the default) owns `/clock`; ``follow`` publishes none and steps its
robot to the `/clock` another simulator publishes (the *owner*): each clock message at T
advances the state by whole odometry periods up to T and publishes each (a follower that
starts late joins at the owner's time). One owner per domain; a second `/clock` publisher is
reported (log and diagnostics). Every robot then runs on one sim time, so every controller's
staleness check and every bag agree on it.

Lockstep for a fleet (``lockstep`` true on the owner and every follower, the owner's
``clock_followers`` = how many follow it): the owner publishes /clock t_k and its state; a
follower, on /clock t_k, publishes its state at t_k; on its own controller's command for t_k it
integrates to t_k+1 and answers ``ready`` on `/clock_ready` (std_msgs/Header: stamp t_k,
frame_id the follower's node name) and publishes t_k+1 when the clock gets there. The owner
integrates to t_k+1 once its own command for t_k and every follower's ready for t_k are in.
No deadlock: nobody waits for a party that waits for it — a follower waits only for its
controller and the clock, the owner for its controller and the followers — and the one wait
with a timeout, the owner's (``lockstep_timeout_s``), republishes /clock t_k, on which a
follower that has stepped repeats its ready and one that has not republishes its state (its
controller may have missed it). A stopped follower stalls the fleet, as a stopped controller
stalls one robot (the owner's diagnostics say so); a finished one (``duration_s``) answers
every clock at once. The owner holds at t = 0 until ``clock_followers`` followers are up (a
follower creates its `/clock_ready` publisher once its own controller listens: the owner
counts those publishers), so the fleet starts together.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.publisher import Publisher
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Header

from adp_tracker.core import interfaces as itf
from adp_tracker.ros.msgconv import stamp_to_s
from adp_tracker.ros.qos import RELIABLE_QOS
from sim_node.model import Simulator

__all__ = ['CLOCK_MODES', 'ClockFleet', 'MAX_CATCH_UP_STEPS']

CLOCK_MODES = ('publish', 'follow')
#: at most this many odometry periods are stepped for one clock message (a follower that
#: fell further behind jumps to the clock instead)
MAX_CATCH_UP_STEPS = 250
_EPS_S = 1e-6


class ClockFleet:
    """Mixin of :class:`~sim_node.sim.SimNode`: follow a clock, or wait for the followers."""

    sim: Simulator
    _values: dict[str, Any]
    _lockstep: bool
    _period_s: float
    _published_once: bool
    _state_stamp_ns: int
    _waiting_for_command: bool
    finished: bool
    # the node's (sim_node.sim.SimNode)
    _ready: Callable[[], bool]
    _advance: Callable[[], bool]
    _publish: Callable[[], None]
    _step_and_publish: Callable[[], None]
    _owns_clock: Callable[[], bool]

    def _setup_clock(self) -> None:
        node: Any = self
        assert isinstance(node, Node)
        #: clock messages followed; states stepped without their lockstep command because
        #: the clock was ahead; jumps to a clock too far ahead or behind
        self.clock_messages = 0
        self.clock_catch_ups = 0
        self.clock_jumps = 0
        #: followers that answered the current state (owner, lockstep)
        self.ready_from: set[str] = set()
        self._ready_stamp_ns = -1
        self._answer_ns = 0  # follower: the /clock stamp its state answers
        self._stepped = False  # follower, lockstep: at t_k+1, published when the clock is
        self._second_clock_warned = False
        self.ready_pub: Publisher | None = None
        if self.follows_clock:
            # announced (the owner counts the publishers) once this robot's own nodes are up
            self._announce_timer = node.create_timer(
                0.05, self._announce, clock=Clock(clock_type=ClockType.STEADY_TIME))
            node.create_subscription(ClockMsg, itf.TOPIC_CLOCK, self._on_clock, RELIABLE_QOS)
        elif self._values['clock_followers'] > 0:
            node.create_subscription(Header, itf.TOPIC_CLOCK_READY, self._on_ready,
                                     RELIABLE_QOS)

    @property
    def follows_clock(self) -> bool:
        """``clock_mode`` follow: stepped by another simulator's /clock."""
        return bool(self._values['clock_mode'] == 'follow')

    # -- owner ------------------------------------------------------------------------------
    def _followers_up(self) -> bool:
        """The owner's start condition: ``clock_followers`` followers are there."""
        node: Any = self
        need = self._values['clock_followers']
        return bool(need == 0 or node.count_publishers(itf.TOPIC_CLOCK_READY) >= need)

    def _check_one_clock(self) -> None:
        """An owner that sees another /clock publisher says so once (two sim times)."""
        node: Any = self
        if self.follows_clock or self._second_clock_warned or not self._owns_clock():
            return
        if node.count_publishers(itf.TOPIC_CLOCK) > 1:
            #: another /clock publisher was seen (logged once; checked at start and with
            #: every diagnostics array)
            self._second_clock_warned = True
            node.get_logger().error(
                'another node publishes /clock too: the robots get two sim times (set '
                'clock_mode follow on every simulator but one)')

    def followers_pending(self) -> bool:
        """Owner in lockstep: a follower has not answered the current state yet."""
        return (self._lockstep and not self.follows_clock
                and len(self.ready_from) < self._values['clock_followers'])

    def _on_ready(self, msg: Header) -> None:
        if not self._lockstep:
            return
        stamp_ns = msg.stamp.sec * 1_000_000_000 + msg.stamp.nanosec
        if stamp_ns != self._state_stamp_ns:
            return  # an answer to another state
        self.ready_from.add(msg.frame_id)
        self._maybe_step()

    def _maybe_step(self) -> None:
        """Owner, as fast as possible in lockstep: step once everyone answered."""
        if (not self._waiting_for_command and not self.followers_pending()
                and self._values['real_time_factor'] == 0.0 and self._published_once):
            self._step_and_publish()

    def _clock_after_publish(self) -> None:
        if self._state_stamp_ns != self._ready_stamp_ns:  # a new state (not a republish)
            self._ready_stamp_ns = self._state_stamp_ns
            self.ready_from = set()

    # -- follower ---------------------------------------------------------------------------
    def _announce(self) -> None:
        """Steady timer: the `/clock_ready` publisher once this robot is ready to start."""
        node: Any = self
        if self.ready_pub is None and self._ready():
            self.ready_pub = node.create_publisher(Header, itf.TOPIC_CLOCK_READY, RELIABLE_QOS)
            node.destroy_timer(self._announce_timer)

    def _send_ready(self) -> None:
        node: Any = self
        if self.ready_pub is None:
            return
        # the clock's own stamp: the owner compares it with the state it published, exactly
        header = Header(frame_id=node.get_fully_qualified_name())
        header.stamp.sec, header.stamp.nanosec = divmod(self._answer_ns, 1_000_000_000)
        self.ready_pub.publish(header)

    def _follower_command(self) -> None:
        """Follower in lockstep: the command for t_k is in: to t_k+1, then ready."""
        if self._stepped or self.finished:
            return
        self._stepped = self._advance()
        self._send_ready()

    def _on_clock(self, msg: ClockMsg) -> None:
        self.clock_messages += 1
        t_s = stamp_to_s(msg.clock)
        self._answer_ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        if self.finished:
            if self._lockstep:
                self._send_ready()  # a finished robot does not hold the fleet
            return
        if not self._ready():
            return
        if not self._published_once or t_s < self._published_s() - _EPS_S or \
                t_s > self.sim.t_s + MAX_CATCH_UP_STEPS * self._period_s:
            self._jump_to(t_s)
            return
        if self._lockstep:
            self._lockstep_clock(t_s)
            return
        while self.sim.t_s + self._period_s <= t_s + _EPS_S and not self.finished:
            self._step_and_publish()

    def _published_s(self) -> float:
        return self._state_stamp_ns * 1e-9

    def _jump_to(self, t_s: float) -> None:
        """Start (or restart after the clock jumped) at the clock's time."""
        node: Any = self
        if self._published_once:
            self.clock_jumps += 1
            node.get_logger().warning(
                f'clock_mode follow: /clock at {t_s:.3f} s, this robot at {self.sim.t_s:.3f} '
                's: restarting from the initial state at the clock', throttle_duration_sec=5.0)
        self.sim.reset(t_s)
        self._stepped = False
        self._publish()

    def _lockstep_clock(self, t_s: float) -> None:
        if abs(t_s - self._published_s()) < _EPS_S:  # the owner republished t_k
            if self._stepped:
                self._send_ready()
            else:
                self._publish()
            return
        while self._published_s() + _EPS_S < t_s and not self.finished:
            if not self._stepped:  # the clock ran ahead without our command: catch up
                self.clock_catch_ups += 1
                if not self._advance():
                    return
            self._stepped = False
            self._publish()

    def _clock_values(self) -> dict[str, Any]:
        """The fleet's diagnostics values (none for a lone simulator)."""
        node: Any = self
        if not self.follows_clock and self._values['clock_followers'] == 0:
            return {}
        values: dict[str, Any] = {'clock_mode': self._values['clock_mode'],
                                  'clock_publishers': node.count_publishers(itf.TOPIC_CLOCK)}
        if self.follows_clock:
            values.update(clock_messages=self.clock_messages,
                          clock_catch_ups=self.clock_catch_ups, clock_jumps=self.clock_jumps)
        else:
            values.update(clock_followers=self._values['clock_followers'],
                          followers_ready=len(self.ready_from))
        return values
