"""The fast CDR readers (bag.cdr, plain_cdr) give what the rosbags decoder gives (no rclpy)."""

from __future__ import annotations

from pathlib import Path

import bag_messages as bm
import numpy as np
import pytest

from adp_tracker.bag import cdr, read_run
from adp_tracker.core import interfaces as itf
from adp_tracker.core import plain_cdr
from adp_tracker.ros import msgconv


def serialize(msg: cdr.RosbagsMessage, little_endian: bool = True) -> bytes:
    return bytes(cdr.typestore().serialize_cdr(msg, msg.__msgtype__,
                                               little_endian=little_endian))


def test_fast_cdr_paths_equal_rosbags() -> None:
    """read_run's fast field extraction gives exactly what the rosbags decoder gives."""
    for n in range(0, 10):                         # frame ids of every length mod 8
        frame = 'f' * n
        odom = bm.odometry_msg(12.345678901, -3.25, 7.5, 2.9)
        odom.header.frame_id, odom.child_frame_id = frame, 'c' * (9 - n)
        assert cdr.odom_from_cdr(serialize(odom)) == cdr.odom_from_msg(odom)
        joints = bm.JointState(
            header=bm.header(1.5, frame), name=['w' * n, itf.STEERING_JOINT],
            position=np.array([0.5, -0.25]), velocity=np.zeros(0), effort=np.zeros(0))
        assert cdr.joint_from_cdr(serialize(joints)) == cdr.joint_from_msg(joints) \
            == (1_500_000_000, -0.25)
        arr = bm.labelled_array_msg(['a' * (n + 1), 'b'], np.arange(float(n)))
        arr.layout.dim.append(bm.MultiArrayDimension(label='x' * n, size=1, stride=1))
        fast, slow = cdr.array_from_cdr(serialize(arr)), cdr.array_from_msg(arr)
        assert fast[0] == slow[0] and np.array_equal(fast[1], slow[1])
    tw = bm.twist_msg(0.7, -0.9)
    assert cdr.twist_from_cdr(serialize(tw)) == cdr.twist_from_msg(tw) == (0.7, -0.9)
    with pytest.raises(ValueError):
        cdr.array_from_cdr(b'\x00\x01\x00\x00' + b'\xff' * 12)   # absurd length → slow path


def test_decoders_fall_back_to_rosbags() -> None:
    """Big-endian CDR and bytes the fast path refuses give the rosbags result."""
    cases = [(cdr.ODOMETRY, bm.odometry_msg(3.5, 1.0, -2.0, -3.0)),
             (cdr.JOINT_STATE, bm.joint_state_msg(2.25, -0.125)),
             (cdr.ARRAY, bm.labelled_array_msg(itf.SLIP_STATE_LABELS, [1.0, 2.0, 3.0, 4.0, 5.0])),
             (cdr.TWIST, bm.twist_msg(0.25, 0.5))]
    for decoder, msg in cases:
        little, big = serialize(msg), serialize(msg, little_endian=False)
        assert big[:2] != cdr.CDR_LE
        fast, slow = decoder.decode(little), decoder.decode(big)
        assert repr(fast) == repr(slow), decoder.msgtype
    path = bm.path_msg(0.0, {'t_s': np.array([0.0, 1.0]), 'x_m': np.array([0.0, 1.0]),
                             'y_m': np.zeros(2), 'yaw_rad': np.zeros(2)})
    assert len(cdr.PATH.decode(serialize(path)).poses) == 2
    with pytest.raises(Exception):  # noqa: B017 - whatever rosbags raises on garbage
        cdr.TWIST.decode(b'\x00\x01\x00\x00' + b'\x00' * 8)


def test_read_run_fast_and_slow_paths_agree(tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    bag = bm.write_run(bm.synthetic_run(n=300), tmp_path / 'both')
    fast = read_run(bag)
    monkeypatch.setattr(cdr, 'CDR_LE', b'no')    # every message through rosbags
    slow = read_run(bag)
    for name in ('t_s', 'q', 'slip_t_s', 'slip_active', 'weights_t_s', 'weights', 'cmd_t_s',
                 'cmd'):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name), err_msg=name)
    assert fast.weight_labels == slow.weight_labels == bm.WEIGHT_LABELS


def test_field_message_fast_paths_equal_rosbags() -> None:
    """TwistStamped, AckermannDriveStamped, TFMessage and a named joint: fast == rosbags."""
    for n in range(0, 9):                          # frame ids of every length mod 8
        frame = 'f' * n
        tw = bm.TwistStamped(header=bm.header(4.25, frame), twist=bm.twist_msg(0.6, -0.2))
        assert cdr.twist_stamped_from_cdr(serialize(tw)) == cdr.twist_stamped_from_msg(tw) \
            == (4_250_000_000, 0.6, -0.2)
        ack = bm.ackermann_msg(2.5, 0.75, -0.3, 0.125)
        ack.header.frame_id = frame
        fast = cdr.ackermann_stamped_from_cdr(serialize(ack))
        assert fast == cdr.ACKERMANN_STAMPED.decode_slow(serialize(ack))
        assert fast == (2_500_000_000, 0.75, float(np.float32(-0.3)), 0.125)   # float32
        trs = [bm.transform(1.0 + i, 'p' * (n + i), '/c' + 'x' * i, 0.5 * i, -1.0, 0.3 * i)
               for i in range(3)]
        tf = bm.TFMessage(transforms=trs)
        assert cdr.tf_from_cdr(serialize(tf)) == cdr.tf_from_msg(tf)
        assert cdr.tf_from_cdr(serialize(tf))[1][2] == 'cx'          # leading '/' dropped
        joints = bm.JointState(
            header=bm.header(1.5, frame), name=['w' * (n + 1), 'front_steer'],
            position=np.array([0.5, -0.25]), velocity=np.zeros(0), effort=np.zeros(0))
        named = cdr.joint_decoder('front_steer')
        assert named.decode(serialize(joints)) == named.decode_slow(serialize(joints)) \
            == (1_500_000_000, -0.25)
        assert np.isnan(cdr.joint_from_cdr(serialize(joints))[1])     # no steering_joint
    unnamed = bm.JointState(header=bm.header(0.0), name=[], position=np.array([0.1]),
                            velocity=np.zeros(0), effort=np.zeros(0))
    assert cdr.joint_from_cdr(serialize(unnamed)) == (0, 0.1)         # the first position
    for decoder, msg in ((cdr.TWIST_STAMPED, tw), (cdr.ACKERMANN_STAMPED, ack), (cdr.TF, tf)):
        big = serialize(msg, little_endian=False)
        assert repr(decoder.decode(big)) == repr(decoder.decode(serialize(msg)))


def test_ackermann_is_registered_from_its_msg_definition() -> None:
    store = cdr.typestore()
    assert set(cdr.ACKERMANN_DEFINITIONS) <= set(store.types)
    msgdef, _ = store.generate_msgdef('ackermann_msgs/msg/AckermannDriveStamped', ros_version=2)
    assert 'float32 steering_angle_velocity' in msgdef


def path_of(frames: list[str], path_frame: str = 'odom') -> bm.PathMsg:
    """A rosbags nav_msgs/Path whose poses have the header frame ids ``frames``."""
    poses = [bm.PoseStamped(header=bm.header(0.05 * i + 1e-9 * i, frame),
                            pose=bm.pose(0.1 * i - 3.0, np.sin(i), 0.7 * i - 2.0))
             for i, frame in enumerate(frames)]
    return bm.PathMsg(header=bm.header(2.5, path_frame), poses=poses)


def test_path_fast_path_equals_the_decoded_message() -> None:
    """plain_cdr.path_from_cdr (the controller's reference path) == path_to_arrays of rosbags'."""
    cases = [path_of([]), path_of(['odom']), path_of(['odom'] * 50, ''),
             path_of(['o' * (i % 9) for i in range(40)], 'frame_of_odd_length'),  # no stride
             *(path_of(['f' * n] * 7, 'p' * m) for n in range(9) for m in (0, 3, 8))]
    for msg in cases:
        frame, fast = plain_cdr.path_from_cdr(serialize(msg))
        slow = msgconv.path_to_arrays(cdr.PATH.decode(serialize(msg)))
        assert frame == msg.header.frame_id and list(fast) == list(slow)
        for key in slow:
            np.testing.assert_array_equal(fast[key], slow[key], err_msg=key)


def test_path_fast_path_refuses_other_layouts() -> None:
    msg = path_of(['odom'] * 3)
    with pytest.raises(plain_cdr.DECODE_ERRORS):
        plain_cdr.path_from_cdr(serialize(msg, little_endian=False))
    with pytest.raises(plain_cdr.DECODE_ERRORS):
        plain_cdr.path_from_cdr(serialize(msg)[:-60])          # cut in the last pose
    with pytest.raises(plain_cdr.DECODE_ERRORS):
        plain_cdr.path_from_cdr(b'\x00\x01\x00\x00' + b'\xff' * 16)
