"""recorder node: round trip of every topic type, parameters, and recorder subprocesses.

The subprocesses are stopped by SIGINT/SIGTERM (clean bag) or SIGKILL (readable up to the last
chunk).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
import signal
import subprocess
import sys

from bag_messages import twist_msg
from conftest import spin_until
import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from nav_msgs.msg import Path as PathMsg  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64, String  # noqa: E402

from adp_tracker.bag import BagError, iter_messages, read_raw, read_run, typestore  # noqa: E402
from adp_tracker.bag.writer import MESSAGE_RECORD_OVERHEAD_BYTES  # noqa: E402
from adp_tracker.controllers.learning import CONVERGENCE_LABELS  # noqa: E402
from adp_tracker.core import interfaces as itf  # noqa: E402
from adp_tracker.nodes.recorder import RecorderNode, parse_topics, resolve_bag_path  # noqa: E402
from adp_tracker.ros.messages import labelled_array  # noqa: E402
from adp_tracker.ros.qos import LATCHED_QOS, RELIABLE_QOS  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
TWIST_TOPIC = '/' + itf.TOPIC_CMD_VEL


def stamp(t_s: float) -> Time:
    return Time(sec=int(t_s), nanosec=int(round((t_s % 1.0) * 1e9)))


def rclpy_messages() -> dict[str, object]:
    """One distinctive rclpy message per topic of interfaces.MSG_TYPES."""
    twist = TwistStamped()   # the default command_type
    twist.header.stamp, twist.header.frame_id = stamp(3.25), 'base_link'
    twist.twist.linear.x, twist.twist.angular.z = 0.45, -0.3
    odom = Odometry()
    odom.header.stamp, odom.header.frame_id, odom.child_frame_id = stamp(3.25), 'odom', 'base'
    odom.pose.pose.position.x, odom.pose.pose.position.y = 1.5, -2.0
    odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = math.sin(0.35), math.cos(0.35)
    odom.pose.covariance[0] = 0.01
    odom.twist.twist.linear.x = 0.5
    gt = Odometry()
    gt.header.stamp = stamp(3.25)
    gt.pose.pose.position.x = 1.49
    joints = JointState()
    joints.header.stamp, joints.name, joints.position = stamp(3.25), [itf.STEERING_JOINT], [0.12]
    path = PathMsg()
    path.header.frame_id = 'odom'
    for i in range(3):
        pose = PoseStamped()
        pose.header.stamp = stamp(1.0 + 0.5 * i)
        pose.pose.position.x, pose.pose.position.y = 0.1 * i, 0.5 * i
        pose.pose.orientation.w = 1.0
        path.poses.append(pose)
    pose = PoseStamped()
    pose.header.stamp = stamp(3.0)
    pose.pose.position.x = 4.0
    return {
        itf.TOPIC_CMD_VEL: twist,
        itf.TOPIC_ODOM: odom,
        itf.TOPIC_GROUND_TRUTH: gt,
        itf.TOPIC_JOINT_STATES: joints,
        itf.TOPIC_SLIP_STATE: labelled_array(itf.SLIP_STATE_LABELS, [1.0, 0.1, -0.2, 0.0, 0.0]),
        itf.TOPIC_REFERENCE_PATH: path,
        itf.TOPIC_REFERENCE_POSE: pose,
        itf.TOPIC_CRITIC_WEIGHTS: labelled_array([f'w{i}' for i in range(10)], range(10)),
        itf.TOPIC_TRACKING_ERROR: labelled_array(itf.TRACKING_ERROR_LABELS,
                                                 np.linspace(-1.0, 1.0, 7)),
        itf.TOPIC_CROSS_TRACK_ERROR: Float64(data=-0.042),
        itf.TOPIC_CONTROLLER_STATUS: String(data='tracking'),
        itf.TOPIC_CRITIC_CONVERGENCE: labelled_array(CONVERGENCE_LABELS, range(7)),
    }


def assert_same(ros_msg: object, bag_msg: object, where: str) -> None:
    """Every field of an rclpy message equals the rosbags message read back from the bag."""
    if hasattr(ros_msg, 'get_fields_and_field_types'):
        for name in ros_msg.get_fields_and_field_types():
            assert_same(getattr(ros_msg, name), getattr(bag_msg, name), f'{where}.{name}')
    elif isinstance(ros_msg, list) and ros_msg and hasattr(ros_msg[0],
                                                           'get_fields_and_field_types'):
        assert len(ros_msg) == len(bag_msg), where
        for i, (a, b) in enumerate(zip(ros_msg, bag_msg, strict=True)):
            assert_same(a, b, f'{where}[{i}]')
    elif isinstance(ros_msg, (list, tuple)) and all(isinstance(x, str) for x in ros_msg):
        assert list(ros_msg) == list(bag_msg), where
    elif isinstance(ros_msg, str | int | float | bool):
        assert ros_msg == bag_msg, f'{where}: {ros_msg!r} != {bag_msg!r}'
    else:  # array.array / numpy arrays
        np.testing.assert_array_equal(np.asarray(ros_msg), np.asarray(bag_msg), err_msg=where)


def classes() -> dict[str, type]:
    return {topic: type(msg) for topic, msg in rclpy_messages().items()}


def recorder(ros_context: object, bag: Path, **params: object) -> RecorderNode:
    overrides = [Parameter('bag_path', value=str(bag))]
    overrides += [Parameter(name, value=value) for name, value in params.items()]
    return RecorderNode(context=ros_context, parameter_overrides=overrides)


def test_round_trip_every_message_type(ros_context, executor, tmp_path: Path) -> None:
    msgs = rclpy_messages()
    topics = list(itf.MSG_TYPES)
    node = recorder(ros_context, tmp_path / 'all', topics=topics)
    pub_node = Node('publisher', context=ros_context)
    executor.add_node(node)
    executor.add_node(pub_node)
    pubs = {topic: pub_node.create_publisher(
        type(msg), topic, LATCHED_QOS if topic == itf.TOPIC_REFERENCE_PATH else RELIABLE_QOS)
        for topic, msg in msgs.items()}
    assert spin_until(executor, lambda: all(p.get_subscription_count() for p in pubs.values()),
                      10.0)
    for topic, msg in msgs.items():
        pubs[topic].publish(msg)
    assert spin_until(executor, lambda: node.message_count == len(msgs), 10.0), \
        node.message_counts
    node.close()
    node.close()                                    # idempotent
    assert (tmp_path / 'all' / 'metadata.yaml').is_file()
    read = {topic: msg for topic, _, msg in iter_messages(tmp_path / 'all')}
    assert set(read) == set(msgs)
    for topic, msg in msgs.items():
        assert read[topic].__msgtype__ == itf.MSG_TYPES[topic]
        assert_same(msg, read[topic], topic)


def test_latched_path_published_before_the_recorder(ros_context, executor,
                                                    tmp_path: Path) -> None:
    pub_node = Node('reference', context=ros_context)
    executor.add_node(pub_node)
    pub = pub_node.create_publisher(PathMsg, itf.TOPIC_REFERENCE_PATH, LATCHED_QOS)
    pub.publish(rclpy_messages()[itf.TOPIC_REFERENCE_PATH])
    node = recorder(ros_context, tmp_path / 'late', topics=[itf.TOPIC_REFERENCE_PATH])
    executor.add_node(node)
    assert spin_until(executor, lambda: node.message_count == 1, 10.0)
    node.destroy_node()                             # closes the bag
    executor.remove_node(node)
    (topic, _, msg), = list(iter_messages(tmp_path / 'late'))
    assert topic == itf.TOPIC_REFERENCE_PATH and len(msg.poses) == 3


def test_log_time_is_the_node_clock(ros_context, executor, tmp_path: Path) -> None:
    node = recorder(ros_context, tmp_path / 'sim', topics=[itf.TOPIC_CMD_VEL],
                    use_sim_time=True, command_type='twist')
    pub_node = Node('clock', context=ros_context)
    executor.add_node(node)
    executor.add_node(pub_node)
    clock_pub = pub_node.create_publisher(Clock, '/clock', 10)
    twist_pub = pub_node.create_publisher(Twist, itf.TOPIC_CMD_VEL, RELIABLE_QOS)
    sim_ns = 42 * 10**9 + 500

    def clock_set() -> bool:
        clock_pub.publish(Clock(clock=Time(sec=42, nanosec=500)))
        return node.get_clock().now().nanoseconds == sim_ns

    assert spin_until(executor, clock_set, 10.0)
    assert spin_until(executor, lambda: twist_pub.get_subscription_count() > 0, 10.0)
    twist_pub.publish(Twist())
    assert spin_until(executor, lambda: node.message_count == 1, 10.0)
    node.close()
    (_, t_ns, _), = list(iter_messages(tmp_path / 'sim'))
    assert t_ns == sim_ns


def test_existing_bag_path_refused_or_renamed(ros_context, tmp_path: Path) -> None:
    taken = tmp_path / 'taken'
    taken.mkdir()
    with pytest.raises(BagError, match='exists'):
        recorder(ros_context, taken, topics=[itf.TOPIC_CMD_VEL])
    (tmp_path / 'taken_1').mkdir()
    node = recorder(ros_context, taken, topics=[itf.TOPIC_CMD_VEL], on_existing='rename')
    try:
        assert node.bag_path == tmp_path / 'taken_2'
        assert (tmp_path / 'taken_2').is_dir()
    finally:
        node.destroy_node()
    assert (tmp_path / 'taken_2' / 'metadata.yaml').is_file()


def test_bad_parameters_are_refused(ros_context, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match='no known message type'):
        recorder(ros_context, tmp_path / 'a', topics=['mystery'])
    with pytest.raises(ValueError, match='not found'):
        recorder(ros_context, tmp_path / 'b', topics=['x:nope_msgs/msg/Nothing'])
    with pytest.raises(ValueError, match='on_existing'):
        recorder(ros_context, tmp_path / 'c', on_existing='clobber')
    assert not (tmp_path / 'a').exists() and not (tmp_path / 'b').exists()
    assert parse_topics(['odom', 'x:std_msgs/msg/String']) == {
        'odom': 'nav_msgs/msg/Odometry', 'x': 'std_msgs/msg/String'}


def test_topic_listed_twice_is_recorded_once(ros_context, tmp_path: Path) -> None:
    node = recorder(ros_context, tmp_path / 'dup', topics=['odom', '/odom', 'cmd_vel'])
    try:
        assert sorted(node.message_counts) == ['/cmd_vel', '/odom']
        assert node.count_subscribers('/odom') == 1
    finally:
        node.destroy_node()


def test_default_bag_name_is_timestamped(tmp_path: Path) -> None:
    from datetime import datetime

    name = resolve_bag_path('', 'error', now=datetime(2026, 12, 12, 13, 45, 7))
    assert str(name) == 'adp_run_20261212_134507'


# ------------------------------------------------------------------------- subprocesses


def start_recorder(ros_context, bag: Path, *params: str) -> subprocess.Popen:
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_context.get_domain_id()),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONPATH=str(REPO))
    cmd = [sys.executable, '-m', 'adp_tracker.nodes.recorder', '--ros-args',
           '-p', f'bag_path:={bag}', '-p', 'use_sim_time:=false',
           '-p', f"topics:=['{itf.TOPIC_CMD_VEL}', '{itf.TOPIC_ODOM}']",
           '-p', 'command_type:=twist']
    for param in params:
        cmd += ['-p', param]
    return subprocess.Popen(cmd, env=env, cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def on_disk(bag: Path) -> int:
    """cmd_vel messages readable from the bag's files right now."""
    try:
        raw = read_raw(bag, [itf.TOPIC_CMD_VEL])
    except BagError:
        return 0
    return len(raw.topics.get(itf.TOPIC_CMD_VEL, []))


def publish_twists(executor, pub, n: int) -> None:
    for i in range(n):
        msg = Twist()
        msg.linear.x = float(i)
        pub.publish(msg)
        executor.spin_once(timeout_sec=0.0)


def feed(ros_context, executor, proc: subprocess.Popen, n: int) -> object:
    node = Node('feeder', context=ros_context)
    executor.add_node(node)
    # a deep publisher history: a burst must not overwrite samples not yet acknowledged
    pub = node.create_publisher(Twist, itf.TOPIC_CMD_VEL, 1000)
    ok = spin_until(executor, lambda: pub.get_subscription_count() > 0 or proc.poll() is not None,
                    30.0)
    assert ok and proc.poll() is None, 'recorder subprocess did not subscribe'
    publish_twists(executor, pub, n)
    return pub


def stop(proc: subprocess.Popen, sig: int) -> str:
    proc.send_signal(sig)
    try:
        out, _ = proc.communicate(timeout=20.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        pytest.fail(f'recorder did not stop on {sig}: {out}')
    return out


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_subprocess_signal_closes_the_bag(ros_context, executor, tmp_path: Path,
                                          sig: int) -> None:
    bag = tmp_path / 'clean'
    proc = start_recorder(ros_context, bag, 'flush_period_s:=0.05')
    try:
        n = 60
        feed(ros_context, executor, proc, n)
        assert spin_until(executor, lambda: on_disk(bag) == n, 15.0), on_disk(bag)
        out = stop(proc, sig)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, out
    assert 'closed' in out
    assert (bag / 'metadata.yaml').is_file()
    run = read_run(bag)
    assert run.warnings == ()
    np.testing.assert_array_equal(run.cmd[:, 0], np.arange(n))


def test_subprocess_sigkill_leaves_a_readable_bag(ros_context, executor,
                                                  tmp_path: Path) -> None:
    bag = tmp_path / 'killed'
    chunk = 1024
    record = MESSAGE_RECORD_OVERHEAD_BYTES + len(typestore().serialize_cdr(
        twist_msg(0.0, 0.0), 'geometry_msgs/msg/Twist'))
    per_chunk = chunk // record + 1
    proc = start_recorder(ros_context, bag, f'storage_chunk_size_bytes:={chunk}',
                          'flush_period_s:=60.0')
    try:
        n = 300
        feed(ros_context, executor, proc, n)
        # everything but the pending (< 1 chunk) part reaches the disk by size alone
        assert spin_until(executor, lambda: on_disk(bag) >= n - per_chunk, 15.0), on_disk(bag)
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=20.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert not (bag / 'metadata.yaml').exists()
    run = read_run(bag)
    assert any('without an MCAP footer' in w for w in run.warnings), run.warnings
    got = run.cmd_t_s.size
    assert n - per_chunk <= got <= n
    np.testing.assert_array_equal(run.cmd[:, 0], np.arange(got))    # an exact prefix
    assert itf.TOPIC_CMD_VEL not in run.missing


def test_subprocess_refuses_an_existing_bag_path(ros_context, tmp_path: Path) -> None:
    taken = tmp_path / 'taken'
    taken.mkdir()
    proc = start_recorder(ros_context, taken)
    try:
        out, _ = proc.communicate(timeout=30.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 2
    assert 'exists already' in out
    assert list(taken.iterdir()) == []
