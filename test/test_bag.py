"""adp_tracker.bag: write → read round trips, other readers, damaged and odd bags (no rclpy)."""

from __future__ import annotations

from pathlib import Path
import time

import bag_messages as bm
import numpy as np
import pytest
import yaml

from adp_tracker import bag as bag_pkg
from adp_tracker.bag import (
    DAMAGE_CODES,
    BagError,
    BagWriter,
    WarningCode,
    cdr,
    iter_messages,
    read_raw,
    read_run,
)
from adp_tracker.bag.writer import MESSAGE_RECORD_OVERHEAD_BYTES
from adp_tracker.core import interfaces as itf


def sample_messages() -> dict[str, object]:
    """One distinctive rosbags message per topic of interfaces.MSG_TYPES."""
    arrays = {'t_s': np.array([1.0, 1.5, 2.0]), 'x_m': np.array([0.0, 0.1, 0.2]),
              'y_m': np.array([0.0, 0.5, 1.0]), 'yaw_rad': np.array([1.2, 1.3, 1.4])}
    return {
        itf.TOPIC_CMD_VEL: bm.twist_stamped_msg(3.25, 0.45, -0.3),
        itf.TOPIC_CRITIC_CONVERGENCE: bm.labelled_array_msg(('dw_10s', 'residual_rms'),
                                                            [0.01, 0.2]),
        itf.TOPIC_ODOM: bm.odometry_msg(3.25, 1.5, -2.0, 0.7, 0.5, 0.1),
        itf.TOPIC_GROUND_TRUTH: bm.odometry_msg(3.25, 1.49, -2.01, 0.69),
        itf.TOPIC_JOINT_STATES: bm.joint_state_msg(3.25, 0.123),
        itf.TOPIC_SLIP_STATE: bm.labelled_array_msg(itf.SLIP_STATE_LABELS,
                                                       [1.0, 0.1, -0.2, 0.0, 0.0]),
        itf.TOPIC_REFERENCE_PATH: bm.path_msg(0.5, arrays),
        itf.TOPIC_REFERENCE_POSE: bm.pose_stamped_msg(3.0, 4.0, 5.0, -1.0),
        itf.TOPIC_CRITIC_WEIGHTS: bm.labelled_array_msg(bm.WEIGHT_LABELS, np.arange(10.0)),
        itf.TOPIC_TRACKING_ERROR: bm.labelled_array_msg(itf.TRACKING_ERROR_LABELS,
                                                           np.linspace(-1, 1, 7)),
        itf.TOPIC_CROSS_TRACK_ERROR: bm.float64_msg(-0.042),
        itf.TOPIC_CONTROLLER_STATUS: bm.string_msg('tracking'),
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
    with BagWriter(bag) as writer:
        for i, (topic, msg) in enumerate(msgs.items()):
            writer.add_topic(topic, itf.MSG_TYPES[topic])
            writer.write_msg(topic, 1_000_000 * (i + 1), msg)
    return bag, msgs


def test_round_trip_every_message_type(all_types_bag: tuple[Path, dict]) -> None:
    bag, msgs = all_types_bag
    assert set(msgs) == set(itf.MSG_TYPES)
    read = {topic: (t, msg) for topic, t, msg in iter_messages(bag)}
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
    assert got[itf.TOPIC_CMD_VEL].ros_msg.twist.linear.x == 0.45
    assert got[itf.TOPIC_CMD_VEL].ros_msg.twist.angular.z == -0.3
    odom = got[itf.TOPIC_ODOM].ros_msg
    assert (odom.pose.pose.position.x, odom.header.stamp.sec) == (1.5, 3)
    assert got[itf.TOPIC_JOINT_STATES].ros_msg.name == [itf.STEERING_JOINT]
    assert list(got[itf.TOPIC_CRITIC_WEIGHTS].ros_msg.data) == list(np.arange(10.0))
    assert got[itf.TOPIC_CONTROLLER_STATUS].ros_msg.data == 'tracking'
    assert len(got[itf.TOPIC_REFERENCE_PATH].ros_msg.poses) == 3
    assert got[itf.TOPIC_CMD_VEL].schema.name == 'geometry_msgs/msg/TwistStamped'


def test_read_run_rebuilds_the_run(tmp_path: Path) -> None:
    run = bm.synthetic_run()
    bag = bm.write_run(run, tmp_path / 'run')
    back = read_run(bag)
    assert back.missing == () and back.warnings == ()
    np.testing.assert_allclose(back.t_s, run.t_s, atol=1e-9)
    np.testing.assert_allclose(back.q[:, :2], run.q[:, :2], atol=1e-12)
    np.testing.assert_allclose(back.q[:, 3], run.q[:, 3], atol=1e-12)
    # θ comes back unwrapped (continuous) from the wrapped odometry yaw
    np.testing.assert_allclose(back.q[:, 2], run.q[:, 2], atol=1e-9)
    np.testing.assert_allclose(back.slip_intervals(), run.slip_intervals())
    np.testing.assert_array_equal(back.weights, run.weights)
    assert back.weight_labels == bm.WEIGHT_LABELS
    np.testing.assert_array_equal(back.cmd, run.cmd)
    assert back.path is not None
    assert back.path.length_m == pytest.approx(run.path.length_m, rel=1e-3)
    assert 'ground_truth/odom' in back.source


def test_missing_topics_are_named(tmp_path: Path) -> None:
    bag = tmp_path / 'odom_only'
    with BagWriter(bag) as writer:
        for i in range(20):
            writer.write_msg(itf.TOPIC_ODOM, i * 20_000_000,
                             bm.odometry_msg(i * 0.02, 0.01 * i, 0.0, 0.0))
    run = read_run(bag)
    assert set(run.missing) == {itf.TOPIC_GROUND_TRUTH, itf.TOPIC_JOINT_STATES,
                                itf.TOPIC_REFERENCE_PATH, itf.TOPIC_SLIP_STATE,
                                itf.TOPIC_CRITIC_WEIGHTS, itf.TOPIC_CMD_VEL}
    assert run.t_s.size == 20 and run.path is None and 'state from odom' in run.source
    assert np.all(np.isnan(run.q[:, 3]))                    # no joint states: δ unknown
    np.testing.assert_allclose(run.q[:, 0], 0.01 * np.arange(20))


def test_unordered_and_duplicate_stamps_are_sorted(tmp_path: Path) -> None:
    bag = tmp_path / 'unordered'
    stamps = [0.1, 0.3, 0.2, 0.3, 0.0]
    with BagWriter(bag) as writer:
        for i, t in enumerate(stamps):     # log time in arrival order, header stamps shuffled
            writer.write_msg(itf.TOPIC_GROUND_TRUTH, (i + 1) * 1000,   # 0.5 m/s: no restart
                             bm.odometry_msg(t, 0.5 * t + 0.01 * (i == 3), 0.0, 0.0))
    run = read_run(bag)
    np.testing.assert_allclose(run.t_s, [0.0, 0.1, 0.2, 0.3])
    np.testing.assert_allclose(run.q[:, 0], [0.0, 0.05, 0.1, 0.16])   # last of equal stamps


def test_empty_missing_and_garbage_bags_raise(tmp_path: Path) -> None:
    with pytest.raises(BagError, match='does not exist'):
        read_run(tmp_path / 'nope')
    empty = tmp_path / 'empty'
    with BagWriter(empty) as writer:
        writer.add_topic(itf.TOPIC_ODOM, itf.MSG_TYPES[itf.TOPIC_ODOM])
    with pytest.raises(BagError, match='no messages'):
        read_run(empty)
    zero = tmp_path / 'zero'
    zero.mkdir()
    (zero / 'zero.mcap').write_bytes(b'')
    with pytest.raises(BagError, match='empty'):
        read_run(zero)
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'this is not an mcap file at all' * 10)
    with pytest.raises(BagError, match='not a readable MCAP'):
        read_run(junk)
    nodir = tmp_path / 'nomcap'
    nodir.mkdir()
    with pytest.raises(BagError, match='no .mcap'):
        read_run(nodir)


def test_writer_refuses_existing_path_and_bad_use(tmp_path: Path) -> None:
    (tmp_path / 'taken').mkdir()
    with pytest.raises(BagError, match='exists'):
        BagWriter(tmp_path / 'taken')
    writer = BagWriter(tmp_path / 'new')
    with pytest.raises(BagError, match='unknown message type'):
        writer.add_topic('x', 'nope_msgs/msg/Nothing')
    with pytest.raises(BagError, match='add_topic'):
        writer.write('y', 0, b'')
    writer.add_topic(itf.TOPIC_ODOM, itf.MSG_TYPES[itf.TOPIC_ODOM])
    with pytest.raises(BagError, match='already recorded'):
        writer.add_topic(itf.TOPIC_ODOM, 'std_msgs/msg/String')
    writer.close()
    writer.close()                                           # idempotent
    with pytest.raises(BagError, match='closed'):
        writer.write(itf.TOPIC_ODOM, 0, b'')
    with pytest.raises(ValueError, match='chunk_size_bytes'):
        BagWriter(tmp_path / 'small', chunk_size_bytes=10)


def test_truncated_bag_gives_the_readable_part(tmp_path: Path) -> None:
    bag = bm.write_run(bm.synthetic_run(), tmp_path / 'cut')
    mcap = bag / 'cut.mcap'
    size = mcap.stat().st_size
    with mcap.open('r+b') as fh:
        fh.truncate(size // 2)
    run = read_run(bag)
    assert any('truncated' in w for w in run.warnings), run.warnings
    assert 300 < run.t_s.size < 1500                      # about half, from the start
    np.testing.assert_allclose(run.t_s[:10], np.arange(10) * 0.02, atol=1e-9)
    with pytest.raises(BagError, match='truncated') as info:
        read_run(bag, strict=True)
    assert info.value.partial is not None and info.value.partial.t_s.size == run.t_s.size
    assert [w.code for w in info.value.warnings] == [WarningCode.TRUNCATED]


def test_corrupted_chunk_is_detected(tmp_path: Path) -> None:
    bag = bm.write_run(bm.synthetic_run(), tmp_path / 'bad')
    mcap = bag / 'bad.mcap'
    data = bytearray(mcap.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 64] = bytes(b ^ 0xFF for b in data[mid:mid + 64])   # flip 64 bytes
    mcap.write_bytes(bytes(data))
    run = read_run(bag)
    assert any('corrupted chunk' in w for w in run.warnings), run.warnings
    assert 0 < run.t_s.size < 1500
    # the damaged chunk is skipped, the chunks after it are read, nothing is invented
    assert run.t_s[-1] == pytest.approx(1499 * 0.02)
    assert np.all(np.isin(np.round(run.t_s / 0.02), np.arange(1500)))
    np.testing.assert_allclose(run.q[:, :2], bm.synthetic_run().q[
        np.round(run.t_s / 0.02).astype(int), :2], atol=1e-12)
    with pytest.raises(BagError, match='corrupted') as info:
        read_run(bag, strict=True)
    assert WarningCode.CORRUPTED_CHUNK in {w.code for w in info.value.warnings}


def test_unclosed_bag_loses_at_most_the_pending_chunk(tmp_path: Path) -> None:
    chunk = 4096
    writer = BagWriter(tmp_path / 'crash', chunk_size_bytes=chunk, flush_period_s=60.0)
    n = 500
    for i in range(n):
        writer.write_msg(itf.TOPIC_CMD_VEL, i * 20_000_000, bm.twist_msg(float(i), 0.0))
    record_bytes = MESSAGE_RECORD_OVERHEAD_BYTES + len(cdr.typestore().serialize_cdr(
        bm.twist_msg(0.0, 0.0), 'geometry_msgs/msg/Twist'))
    # no close(): what is on disk now is what a SIGKILL would leave (no footer, no metadata)
    assert not (tmp_path / 'crash' / 'metadata.yaml').exists()
    run = read_run(tmp_path / 'crash')
    assert any('without an MCAP footer' in w for w in run.warnings), run.warnings
    recovered = run.cmd_t_s.size
    assert n - chunk // record_bytes - 1 <= recovered < n
    np.testing.assert_array_equal(run.cmd[:, 0], np.arange(recovered))   # an exact prefix
    with pytest.raises(BagError, match='footer') as info:
        read_run(tmp_path / 'crash', strict=True)
    assert [w.code for w in info.value.warnings] == [WarningCode.NO_FOOTER]
    writer.flush()
    assert read_run(tmp_path / 'crash').cmd_t_s.size == n
    writer.close()
    assert read_run(tmp_path / 'crash').warnings == ()


def test_reads_a_bare_mcap_file_and_a_dir_without_metadata(tmp_path: Path) -> None:
    bag = bm.write_run(bm.synthetic_run(n=100, with_path=False), tmp_path / 'bare')
    direct = read_run(bag / 'bare.mcap')
    assert direct.t_s.size == 100 and direct.warnings == ()
    (bag / 'metadata.yaml').unlink()
    run = read_run(bag)
    assert run.t_s.size == 100
    assert any('no metadata.yaml' in w for w in run.warnings)
    assert not any('truncated' in w for w in run.warnings)


def test_wrong_message_type_on_a_known_topic_is_ignored(tmp_path: Path) -> None:
    bag = tmp_path / 'wrong'
    with BagWriter(bag) as writer:
        writer.write_msg(itf.TOPIC_CMD_VEL, 0, bm.string_msg('not a twist'))
        writer.write_msg(itf.TOPIC_GROUND_TRUTH, 1, bm.odometry_msg(0.0, 1.0, 2.0, 0.0))
    run = read_run(bag)
    assert itf.TOPIC_CMD_VEL in run.missing
    assert any('expected geometry_msgs/msg/Twist' in w for w in run.warnings)
    assert run.t_s.size == 1


def test_finished_bag_is_read_by_rosbags_and_mcap_with_crcs(tmp_path: Path) -> None:
    from mcap.reader import make_reader
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader
    from rosbags.rosbag2 import Reader

    bag = bm.write_run(bm.synthetic_run(n=400), tmp_path / 'ok')
    with Reader(bag) as reader:
        assert reader.message_count == 4 * 400 + 400 // 5 + 1   # slip every 5th, one path
        assert {c.msgtype for c in reader.connections} >= {'nav_msgs/msg/Odometry'}
    with (bag / 'ok.mcap').open('rb') as fh:
        assert sum(1 for _ in make_reader(fh, validate_crcs=True).iter_messages()) == 1681
    with (bag / 'ok.mcap').open('rb') as fh:
        chunks = [r for r in StreamReader(fh, emit_chunks=True).records if isinstance(r, Chunk)]
    assert len(chunks) > 1 and all(c.uncompressed_crc != 0 for c in chunks)
    assert all(c.compression == '' for c in chunks)


def cmd_vel_on_disk(bag: Path) -> int:
    """cmd_vel messages readable from the bag's files right now (0 if nothing is readable)."""
    try:
        return len(read_raw(bag, [itf.TOPIC_CMD_VEL]).topics.get(itf.TOPIC_CMD_VEL, []))
    except BagError:
        return 0


def test_chunk_is_written_when_its_oldest_message_is_flush_period_old(tmp_path: Path) -> None:
    bag = tmp_path / 'slow'
    writer = BagWriter(bag, flush_period_s=0.05)          # far from a full 256 KiB chunk
    try:
        for i in range(3):
            writer.write_msg(itf.TOPIC_CMD_VEL, i, bm.twist_msg(float(i), 0.0))
        assert cmd_vel_on_disk(bag) == 0                  # pending, younger than 0.05 s
        time.sleep(0.06)
        writer.maybe_flush()                              # as the recorder's timer does
        assert cmd_vel_on_disk(bag) == 3
        raw = read_raw(bag)
        assert {w.code for w in raw.warnings} == {WarningCode.NO_METADATA,
                                                  WarningCode.NO_FOOTER}
        writer.write_msg(itf.TOPIC_CMD_VEL, 3, bm.twist_msg(3.0, 0.0))
        time.sleep(0.06)
        writer.write_msg(itf.TOPIC_CMD_VEL, 4, bm.twist_msg(4.0, 0.0))   # checked on write
        assert cmd_vel_on_disk(bag) == 5
    finally:
        writer.close()
    assert read_run(bag).warnings == ()


def test_strict_decides_on_warning_codes_not_texts(tmp_path: Path) -> None:
    """A sound bag whose warning texts say 'truncated' and 'corrupted' is not refused."""
    bag = tmp_path / 'truncated_copy'
    with BagWriter(bag) as writer:
        writer.write_msg('corrupted/cmd_vel', 0, bm.string_msg('not a twist'))
        writer.write_msg(itf.TOPIC_GROUND_TRUTH, 1, bm.odometry_msg(0.0, 1.0, 2.0, 0.0))
    (bag / 'metadata.yaml').unlink()
    run = read_run(bag, strict=True)      # the old substring matching refused this bag
    assert any('truncated' in w for w in run.warnings)
    assert any('corrupted' in w for w in run.warnings)
    codes = [w.code for w in read_raw(bag).warnings]
    assert codes == [WarningCode.NO_METADATA] and not DAMAGE_CODES & set(codes)


def test_the_bag_package_uses_public_apis_only() -> None:
    """No rosbags storage internals, no private attributes of mcap's reader or writer."""
    sources = Path(bag_pkg.__file__).parent.glob('*.py')
    text = '\n'.join(p.read_text() for p in sources)
    for internal in ('storage_mcap', 'PendingChunk', 'write_record', 'write_uint', '._stream',
                     'breakup_chunk', 'rosbag2.metadata', '_chunk_builder'):
        assert internal not in text, internal


def test_a_bag_rosbags_refuses_is_scanned_instead(tmp_path: Path) -> None:
    bag = bm.write_run(bm.synthetic_run(n=50, with_path=False), tmp_path / 'badmeta')
    (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: [not, a, mapping')
    raw = read_raw(bag)
    assert [w.code for w in raw.warnings] == [WarningCode.ROSBAGS_REFUSED]
    assert raw.total_messages == 4 * 50 + 10
    assert read_run(bag, strict=True).t_s.size == 50         # the file itself is sound


def test_mcap_messages_come_in_recording_order(tmp_path: Path) -> None:
    """A recorder clock that went back (a restarted simulator): the file order is kept."""
    bag = tmp_path / 'order'
    log_s = list(range(10, 30)) + list(range(20))         # written in this order
    with BagWriter(bag, chunk_size_bytes=1024) as writer:  # ~12 twists a chunk
        for i, t in enumerate(log_s):
            writer.write_msg(itf.TOPIC_CMD_VEL, t * 1_000_000_000, bm.twist_msg(float(i), 0.0))
    for path in (bag, bag / 'order.mcap'):        # finished bag (index) and the scan alike
        raw = read_raw(path, [itf.TOPIC_CMD_VEL])
        assert raw.order == 'file'
        assert [m[0] // 1_000_000_000 for m in raw.topics[itf.TOPIC_CMD_VEL]] == log_s
        assert raw.seq[itf.TOPIC_CMD_VEL] == list(range(len(log_s)))
    monotone = bm.write_run(bm.synthetic_run(n=300), tmp_path / 'monotone')
    assert read_raw(monotone).order == 'log_time'          # rosbags' faster reader


def test_sqlite3_bags_and_an_empty_selection(tmp_path: Path) -> None:
    run = bm.without_extras(bm.synthetic_run(n=100))
    bag = bm.write_field_bag(run, tmp_path / 'sq', bm.FieldLayout(log_offset_s=0.0))
    raw = read_raw(bag, ['odometry/filtered'])
    assert raw.order == 'log_time' and list(raw.topics) == ['odometry/filtered']
    assert raw.counts['odometry/filtered'] == 100 and raw.counts['odom'] == 100
    assert read_raw(bag, ['nothing_like_this']).topics == {}   # not every topic
    own = bm.write_run(run, tmp_path / 'own')
    assert read_raw(own, ['nothing_like_this']).topics == {}
