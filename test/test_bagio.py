"""bagio: write → read round trips, mcap-package compatibility, damaged and odd bags (no rclpy)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from adp_tracker import bagio
from adp_tracker import interfaces as itf
from adp_tracker.rundata import RunData

WEIGHT_LABELS = tuple(f'w{i}' for i in range(1, 11))


def sample_messages() -> dict[str, object]:
    """One distinctive rosbags message per topic of interfaces.MSG_TYPES."""
    arrays = {'t_s': np.array([1.0, 1.5, 2.0]), 'x_m': np.array([0.0, 0.1, 0.2]),
              'y_m': np.array([0.0, 0.5, 1.0]), 'yaw_rad': np.array([1.2, 1.3, 1.4])}
    return {
        itf.TOPIC_CMD_VEL: bagio.twist_msg(0.45, -0.3),
        itf.TOPIC_ODOM: bagio.odometry_msg(3.25, 1.5, -2.0, 0.7, 0.5, 0.1),
        itf.TOPIC_GROUND_TRUTH: bagio.odometry_msg(3.25, 1.49, -2.01, 0.69),
        itf.TOPIC_JOINT_STATES: bagio.joint_state_msg(3.25, 0.123),
        itf.TOPIC_SLIP_STATE: bagio.labelled_array_msg(itf.SLIP_STATE_LABELS,
                                                       [1.0, 0.1, -0.2, 0.0, 0.0]),
        itf.TOPIC_REFERENCE_PATH: bagio.path_msg(0.5, arrays),
        itf.TOPIC_REFERENCE_POSE: bagio.pose_stamped_msg(3.0, 4.0, 5.0, -1.0),
        itf.TOPIC_CRITIC_WEIGHTS: bagio.labelled_array_msg(WEIGHT_LABELS, np.arange(10.0)),
        itf.TOPIC_TRACKING_ERROR: bagio.labelled_array_msg(itf.TRACKING_ERROR_LABELS,
                                                           np.linspace(-1, 1, 7)),
        itf.TOPIC_CROSS_TRACK_ERROR: bagio.float64_msg(-0.042),
        itf.TOPIC_CONTROLLER_STATUS: bagio.string_msg('tracking'),
    }


def assert_same(a: object, b: object, where: str = 'msg') -> None:
    """Field-by-field equality of two rosbags messages (arrays compared exactly)."""
    fields = getattr(a, '__dataclass_fields__', None)
    if fields is not None:
        for name in fields:
            assert_same(getattr(a, name), getattr(b, name), f'{where}.{name}')
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=where)
    elif isinstance(a, list):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f'{where}[{i}]')
    else:
        assert a == b, f'{where}: {a!r} != {b!r}'


@pytest.fixture
def all_types_bag(tmp_path: Path) -> tuple[Path, dict[str, object]]:
    msgs = sample_messages()
    bag = tmp_path / 'all'
    with bagio.BagWriter(bag) as writer:
        for i, (topic, msg) in enumerate(msgs.items()):
            writer.add_topic(topic, itf.MSG_TYPES[topic])
            writer.write_msg(topic, 1_000_000 * (i + 1), msg)
    return bag, msgs


def test_round_trip_every_message_type(all_types_bag: tuple[Path, dict]) -> None:
    bag, msgs = all_types_bag
    assert set(msgs) == set(itf.MSG_TYPES)
    read = {topic: (t, msg) for topic, t, msg in bagio.iter_messages(bag)}
    assert set(read) == set(msgs)
    for i, (topic, msg) in enumerate(msgs.items()):
        t_ns, back = read[topic]
        assert t_ns == 1_000_000 * (i + 1)
        assert back.__msgtype__ == itf.MSG_TYPES[topic]
        assert_same(msg, back, topic)


def test_metadata_lists_topics_and_qos(all_types_bag: tuple[Path, dict]) -> None:
    bag, msgs = all_types_bag
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['storage_identifier'] == 'mcap' and meta['message_count'] == len(msgs)
    topics = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    assert set(topics) == set(msgs)
    qos = topics[itf.TOPIC_REFERENCE_PATH]['topic_metadata']['offered_qos_profiles'][0]
    assert (qos['durability'], qos['reliability']) == ('transient_local', 'reliable')
    assert topics[itf.TOPIC_ODOM]['topic_metadata']['offered_qos_profiles'][0][
        'durability'] == 'volatile'


def test_mcap_package_reads_the_same_bag(all_types_bag: tuple[Path, dict]) -> None:
    reader = pytest.importorskip('mcap_ros2.reader')
    bag, msgs = all_types_bag
    got = {m.channel.topic: m for m in reader.read_ros2_messages(str(bag / 'all.mcap'))}
    assert set(got) == set(msgs)
    assert got[itf.TOPIC_CMD_VEL].ros_msg.linear.x == 0.45
    assert got[itf.TOPIC_CMD_VEL].ros_msg.angular.z == -0.3
    odom = got[itf.TOPIC_ODOM].ros_msg
    assert (odom.pose.pose.position.x, odom.header.stamp.sec) == (1.5, 3)
    assert got[itf.TOPIC_JOINT_STATES].ros_msg.name == [itf.STEERING_JOINT]
    assert list(got[itf.TOPIC_CRITIC_WEIGHTS].ros_msg.data) == list(np.arange(10.0))
    assert got[itf.TOPIC_CONTROLLER_STATUS].ros_msg.data == 'tracking'
    assert len(got[itf.TOPIC_REFERENCE_PATH].ros_msg.poses) == 3
    assert got[itf.TOPIC_CMD_VEL].schema.name == 'geometry_msgs/msg/Twist'


def synthetic_run(n: int = 1500, dt: float = 0.02, with_path: bool = True) -> RunData:
    path = None
    t = np.arange(n) * dt
    if with_path:
        path_mod = pytest.importorskip('adp_tracker.path')
        path = path_mod.vineyard_path(path_mod.VineyardConfig())
        q = np.array([path.sample(ti).q for ti in t])
    else:
        q = np.column_stack([np.cos(0.05 * t), np.sin(0.05 * t), 0.05 * t + math.pi / 2,
                             np.zeros_like(t)])
    q = q + np.column_stack([0.02 * np.sin(t), 0.01 * np.cos(t), 0.01 * np.sin(2 * t),
                             np.full_like(t, 0.004)])
    rng = np.random.default_rng(1)
    return RunData(t_s=t, q=q, path=path, slip_t_s=t[::5], slip_active=t[::5] >= 10.0,
                   weights_t_s=t, weights=rng.normal(size=(n, 10)),
                   weight_labels=WEIGHT_LABELS, cmd_t_s=t,
                   cmd=np.column_stack([np.full_like(t, 0.5), 0.1 * np.sin(t)]))


def test_read_run_rebuilds_the_run(tmp_path: Path) -> None:
    run = synthetic_run()
    bag = bagio.write_run(run, tmp_path / 'run')
    back = bagio.read_run(bag)
    assert back.missing == () and back.warnings == ()
    np.testing.assert_allclose(back.t_s, run.t_s, atol=1e-9)
    np.testing.assert_allclose(back.q[:, :2], run.q[:, :2], atol=1e-12)
    np.testing.assert_allclose(back.q[:, 3], run.q[:, 3], atol=1e-12)
    # θ comes back unwrapped (continuous) from the wrapped odometry yaw
    np.testing.assert_allclose(back.q[:, 2], run.q[:, 2], atol=1e-9)
    np.testing.assert_allclose(back.slip_intervals(), run.slip_intervals())
    np.testing.assert_array_equal(back.weights, run.weights)
    assert back.weight_labels == WEIGHT_LABELS
    np.testing.assert_array_equal(back.cmd, run.cmd)
    assert back.path is not None
    assert back.path.length_m == pytest.approx(run.path.length_m, rel=1e-3)
    assert 'ground_truth/odom' in back.source


def test_missing_topics_are_named(tmp_path: Path) -> None:
    bag = tmp_path / 'odom_only'
    with bagio.BagWriter(bag) as writer:
        for i in range(20):
            writer.write_msg(itf.TOPIC_ODOM, i * 20_000_000,
                             bagio.odometry_msg(i * 0.02, 0.01 * i, 0.0, 0.0))
    run = bagio.read_run(bag)
    assert set(run.missing) == {itf.TOPIC_GROUND_TRUTH, itf.TOPIC_JOINT_STATES,
                                itf.TOPIC_REFERENCE_PATH, itf.TOPIC_SLIP_STATE,
                                itf.TOPIC_CRITIC_WEIGHTS, itf.TOPIC_CMD_VEL}
    assert run.t_s.size == 20 and run.path is None and 'state from odom' in run.source
    assert np.all(np.isnan(run.q[:, 3]))                    # no joint states: δ unknown
    np.testing.assert_allclose(run.q[:, 0], 0.01 * np.arange(20))


def test_unordered_and_duplicate_stamps_are_sorted(tmp_path: Path) -> None:
    bag = tmp_path / 'unordered'
    stamps = [0.1, 0.3, 0.2, 0.3, 0.0]
    with bagio.BagWriter(bag) as writer:
        for i, t in enumerate(stamps):     # log time in arrival order, header stamps shuffled
            writer.write_msg(itf.TOPIC_GROUND_TRUTH, (i + 1) * 1000,
                             bagio.odometry_msg(t, 10 * t + (i == 3), 0.0, 0.0))
    run = bagio.read_run(bag)
    np.testing.assert_allclose(run.t_s, [0.0, 0.1, 0.2, 0.3])
    np.testing.assert_allclose(run.q[:, 0], [0.0, 1.0, 2.0, 4.0])   # last of equal stamps


def test_empty_missing_and_garbage_bags_raise(tmp_path: Path) -> None:
    with pytest.raises(bagio.BagError, match='does not exist'):
        bagio.read_run(tmp_path / 'nope')
    empty = tmp_path / 'empty'
    with bagio.BagWriter(empty) as writer:
        writer.add_topic(itf.TOPIC_ODOM, itf.MSG_TYPES[itf.TOPIC_ODOM])
    with pytest.raises(bagio.BagError, match='no messages'):
        bagio.read_run(empty)
    zero = tmp_path / 'zero'
    zero.mkdir()
    (zero / 'zero.mcap').write_bytes(b'')
    with pytest.raises(bagio.BagError, match='empty'):
        bagio.read_run(zero)
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'this is not an mcap file at all' * 10)
    with pytest.raises(bagio.BagError, match='not a readable MCAP'):
        bagio.read_run(junk)
    nodir = tmp_path / 'nomcap'
    nodir.mkdir()
    with pytest.raises(bagio.BagError, match='no .mcap'):
        bagio.read_run(nodir)


def test_writer_refuses_existing_path_and_bad_use(tmp_path: Path) -> None:
    (tmp_path / 'taken').mkdir()
    with pytest.raises(bagio.BagError, match='exists'):
        bagio.BagWriter(tmp_path / 'taken')
    writer = bagio.BagWriter(tmp_path / 'new')
    with pytest.raises(bagio.BagError, match='unknown message type'):
        writer.add_topic('x', 'nope_msgs/msg/Nothing')
    with pytest.raises(bagio.BagError, match='add_topic'):
        writer.write('y', 0, b'')
    writer.add_topic(itf.TOPIC_ODOM, itf.MSG_TYPES[itf.TOPIC_ODOM])
    with pytest.raises(bagio.BagError, match='already recorded'):
        writer.add_topic(itf.TOPIC_ODOM, 'std_msgs/msg/String')
    writer.close()
    writer.close()                                           # idempotent
    with pytest.raises(bagio.BagError, match='closed'):
        writer.write(itf.TOPIC_ODOM, 0, b'')
    with pytest.raises(ValueError, match='chunk_size_bytes'):
        bagio.BagWriter(tmp_path / 'small', chunk_size_bytes=10)


def test_truncated_bag_gives_the_readable_part(tmp_path: Path) -> None:
    bag = bagio.write_run(synthetic_run(), tmp_path / 'cut')
    mcap = bag / 'cut.mcap'
    size = mcap.stat().st_size
    with mcap.open('r+b') as fh:
        fh.truncate(size // 2)
    run = bagio.read_run(bag)
    assert any('truncated' in w for w in run.warnings), run.warnings
    assert 300 < run.t_s.size < 1500                      # about half, from the start
    np.testing.assert_allclose(run.t_s[:10], np.arange(10) * 0.02, atol=1e-9)
    with pytest.raises(bagio.BagError, match='truncated') as info:
        bagio.read_run(bag, strict=True)
    assert info.value.partial is not None and info.value.partial.t_s.size == run.t_s.size


def test_corrupted_chunk_is_detected(tmp_path: Path) -> None:
    bag = bagio.write_run(synthetic_run(), tmp_path / 'bad')
    mcap = bag / 'bad.mcap'
    data = bytearray(mcap.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 64] = bytes(b ^ 0xFF for b in data[mid:mid + 64])   # flip 64 bytes
    mcap.write_bytes(bytes(data))
    run = bagio.read_run(bag)
    assert any('corrupted chunk' in w for w in run.warnings), run.warnings
    assert 0 < run.t_s.size < 1500
    # the damaged chunk is skipped, the chunks after it are read, nothing is invented
    assert run.t_s[-1] == pytest.approx(1499 * 0.02)
    assert np.all(np.isin(np.round(run.t_s / 0.02), np.arange(1500)))
    np.testing.assert_allclose(run.q[:, :2], synthetic_run().q[
        np.round(run.t_s / 0.02).astype(int), :2], atol=1e-12)
    with pytest.raises(bagio.BagError, match='corrupted'):
        bagio.read_run(bag, strict=True)


def test_unclosed_bag_loses_at_most_the_pending_chunk(tmp_path: Path) -> None:
    chunk = 4096
    writer = bagio.BagWriter(tmp_path / 'crash', chunk_size_bytes=chunk, flush_period_s=60.0)
    n = 500
    for i in range(n):
        writer.write_msg(itf.TOPIC_CMD_VEL, i * 20_000_000, bagio.twist_msg(float(i), 0.0))
    record_bytes = 1 + 8 + 22 + len(bagio.typestore().serialize_cdr(
        bagio.twist_msg(0.0, 0.0), 'geometry_msgs/msg/Twist'))
    # no close(): what is on disk now is what a SIGKILL would leave (no footer, no metadata)
    assert not (tmp_path / 'crash' / 'metadata.yaml').exists()
    run = bagio.read_run(tmp_path / 'crash')
    assert any('without an MCAP footer' in w for w in run.warnings), run.warnings
    recovered = run.cmd_t_s.size
    assert n - chunk // record_bytes - 1 <= recovered < n
    np.testing.assert_array_equal(run.cmd[:, 0], np.arange(recovered))   # an exact prefix
    writer.flush()
    assert bagio.read_run(tmp_path / 'crash').cmd_t_s.size == n
    writer.close()
    assert bagio.read_run(tmp_path / 'crash').warnings == ()


def test_reads_a_bare_mcap_file_and_a_dir_without_metadata(tmp_path: Path) -> None:
    bag = bagio.write_run(synthetic_run(n=100, with_path=False), tmp_path / 'bare')
    direct = bagio.read_run(bag / 'bare.mcap')
    assert direct.t_s.size == 100 and direct.warnings == ()
    (bag / 'metadata.yaml').unlink()
    run = bagio.read_run(bag)
    assert run.t_s.size == 100
    assert any('no metadata.yaml' in w for w in run.warnings)
    assert not any('truncated' in w for w in run.warnings)


def test_wrong_message_type_on_a_known_topic_is_ignored(tmp_path: Path) -> None:
    bag = tmp_path / 'wrong'
    with bagio.BagWriter(bag) as writer:
        writer.write_msg(itf.TOPIC_CMD_VEL, 0, bagio.string_msg('not a twist'))
        writer.write_msg(itf.TOPIC_GROUND_TRUTH, 1, bagio.odometry_msg(0.0, 1.0, 2.0, 0.0))
    run = bagio.read_run(bag)
    assert itf.TOPIC_CMD_VEL in run.missing
    assert any('expected geometry_msgs/msg/Twist' in w for w in run.warnings)
    assert run.t_s.size == 1


def test_fast_cdr_paths_equal_rosbags(tmp_path: Path) -> None:
    """read_run's fast field extraction gives exactly what the rosbags decoder gives."""
    ts = bagio.typestore()
    t = ts.types
    for n in range(0, 10):                         # frame ids of every length mod 8
        frame = 'f' * n
        odom = bagio.odometry_msg(12.345678901, -3.25, 7.5, 2.9)
        odom.header.frame_id, odom.child_frame_id = frame, 'c' * (9 - n)
        data = bytes(ts.serialize_cdr(odom, odom.__msgtype__))
        assert bagio._odom_fast(data) == bagio._odom_slow(odom)
        joints = t['sensor_msgs/msg/JointState'](
            header=bagio._header(1.5, frame), name=['w' * n, itf.STEERING_JOINT],
            position=np.array([0.5, -0.25]), velocity=np.zeros(0), effort=np.zeros(0))
        data = bytes(ts.serialize_cdr(joints, joints.__msgtype__))
        assert bagio._joint_fast(data) == bagio._joint_slow(joints) == (1_500_000_000, -0.25)
        arr = bagio.labelled_array_msg(['a' * (n + 1), 'b'], np.arange(float(n)))
        arr.layout.dim.append(t['std_msgs/msg/MultiArrayDimension'](
            label='x' * n, size=1, stride=1))
        data = bytes(ts.serialize_cdr(arr, arr.__msgtype__))
        fast, slow = bagio._array_fast(data), bagio._array_slow(arr)
        assert fast[0] == slow[0] and np.array_equal(fast[1], slow[1])
    tw = bagio.twist_msg(0.7, -0.9)
    assert bagio._twist_fast(bytes(ts.serialize_cdr(tw, tw.__msgtype__))) == (0.7, -0.9)
    with pytest.raises(ValueError):
        bagio._array_fast(b'\x00\x01\x00\x00' + b'\xff' * 12)   # absurd length → slow path


def test_read_run_fast_and_slow_paths_agree(tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    bag = bagio.write_run(synthetic_run(n=300), tmp_path / 'both')
    fast = bagio.read_run(bag)
    monkeypatch.setattr(bagio, '_CDR_LE', b'no')    # every message through rosbags
    slow = bagio.read_run(bag)
    for name in ('t_s', 'q', 'slip_t_s', 'slip_active', 'weights_t_s', 'weights', 'cmd_t_s',
                 'cmd'):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name), err_msg=name)
    assert fast.weight_labels == slow.weight_labels == WEIGHT_LABELS
