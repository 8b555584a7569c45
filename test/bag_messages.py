"""Test support: rosbags message builders and bag writers for the tests.

`write_run` writes a RunData in this package's own layout (our BagWriter); `write_field_bag`
in a field robot's layout (rosbags' own Writer, sqlite3 or MCAP). Used by the bag, analysis,
replay and recorder tests only (the package itself never builds messages this way).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
import math
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys.stores import ros2_jazzy as jazzy

from adp_tracker.bag import BagWriter
from adp_tracker.bag.cdr import RosbagsMessage, typestore
from adp_tracker.core import interfaces as itf
from adp_tracker.core.rundata import RunData
from adp_tracker.path import VineyardConfig, vineyard_path
from adp_tracker.ros import msgconv

# rosbags' message classes of ROS 2 Jazzy (the typestore's own classes)
Time = jazzy.builtin_interfaces__msg__Time
Point = jazzy.geometry_msgs__msg__Point
Pose = jazzy.geometry_msgs__msg__Pose
PoseStamped = jazzy.geometry_msgs__msg__PoseStamped
PoseWithCovariance = jazzy.geometry_msgs__msg__PoseWithCovariance
Quaternion = jazzy.geometry_msgs__msg__Quaternion
Twist = jazzy.geometry_msgs__msg__Twist
TwistWithCovariance = jazzy.geometry_msgs__msg__TwistWithCovariance
Vector3 = jazzy.geometry_msgs__msg__Vector3
Odometry = jazzy.nav_msgs__msg__Odometry
PathMsg = jazzy.nav_msgs__msg__Path
JointState = jazzy.sensor_msgs__msg__JointState
Float64 = jazzy.std_msgs__msg__Float64
Float64MultiArray = jazzy.std_msgs__msg__Float64MultiArray
Header = jazzy.std_msgs__msg__Header
MultiArrayDimension = jazzy.std_msgs__msg__MultiArrayDimension
MultiArrayLayout = jazzy.std_msgs__msg__MultiArrayLayout
String = jazzy.std_msgs__msg__String
TwistStamped = jazzy.geometry_msgs__msg__TwistStamped
Transform = jazzy.geometry_msgs__msg__Transform
TransformStamped = jazzy.geometry_msgs__msg__TransformStamped
TFMessage = jazzy.tf2_msgs__msg__TFMessage


def stamp(t_s: float) -> Time:
    """``builtin_interfaces/Time`` of ``t_s`` seconds."""
    sec, nanosec = msgconv.s_to_sec_nanosec(t_s)
    return Time(sec=sec, nanosec=nanosec)


def header(t_s: float, frame_id: str = itf.ODOM_FRAME) -> Header:
    """``std_msgs/Header`` stamped ``t_s`` in ``frame_id``."""
    return Header(stamp=stamp(t_s), frame_id=frame_id)


def pose(x: float, y: float, yaw: float) -> Pose:
    """A planar ``geometry_msgs/Pose``."""
    qx, qy, qz, qw = msgconv.yaw_to_quaternion(yaw)
    return Pose(position=Point(x=float(x), y=float(y), z=0.0),
                orientation=Quaternion(x=qx, y=qy, z=qz, w=qw))


def vector3(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> Vector3:
    """``geometry_msgs/Vector3``."""
    return Vector3(x=float(x), y=float(y), z=float(z))


def twist_msg(speed_m_s: float, steer_rate_rad_s: float) -> Twist:
    """``cmd_vel`` as a rosbags message (linear.x = v, angular.z = δ̇)."""
    return Twist(linear=vector3(speed_m_s), angular=vector3(z=steer_rate_rad_s))


def odometry_msg(t_s: float, x_m: float, y_m: float, yaw_rad: float,
                 speed_m_s: float = 0.0, yaw_rate_rad_s: float = 0.0) -> Odometry:
    """``nav_msgs/Odometry`` as a rosbags message."""
    return Odometry(
        header=header(t_s), child_frame_id=itf.BASE_FRAME,
        pose=PoseWithCovariance(pose=pose(x_m, y_m, yaw_rad), covariance=np.zeros(36)),
        twist=TwistWithCovariance(
            twist=Twist(linear=vector3(speed_m_s), angular=vector3(z=yaw_rate_rad_s)),
            covariance=np.zeros(36)))


def joint_state_msg(t_s: float, steer_rad: float) -> JointState:
    """``sensor_msgs/JointState`` with the steering joint's position as a rosbags message."""
    return JointState(header=header(t_s, itf.BASE_FRAME), name=[itf.STEERING_JOINT],
                      position=np.array([float(steer_rad)]), velocity=np.zeros(0),
                      effort=np.zeros(0))


def labelled_array_msg(labels: Sequence[str],
                       values: Sequence[float] | np.ndarray) -> Float64MultiArray:
    """A labelled ``Float64MultiArray`` (as ``ros.messages.labelled_array``) for rosbags."""
    dim = MultiArrayDimension(label=','.join(labels), size=len(values), stride=len(values))
    return Float64MultiArray(layout=MultiArrayLayout(dim=[dim], data_offset=0),
                             data=np.asarray(values, dtype=float))


def path_msg(t_s: float, arrays: dict[str, np.ndarray]) -> PathMsg:
    """``nav_msgs/Path`` from arrays ``t_s, x_m, y_m, yaw_rad`` (as ``to_arrays`` returns)."""
    poses = [PoseStamped(header=header(float(ts)), pose=pose(x, y, yaw))
             for ts, x, y, yaw in zip(arrays['t_s'], arrays['x_m'], arrays['y_m'],
                                      arrays['yaw_rad'], strict=True)]
    return PathMsg(header=header(t_s), poses=poses)


def twist_stamped_msg(t_s: float, speed_m_s: float, steer_rate_rad_s: float) -> TwistStamped:
    """``cmd_vel`` as the controller publishes it by default (stamp = the odometry it answers)."""
    return TwistStamped(header=header(t_s, itf.BASE_FRAME),
                        twist=twist_msg(speed_m_s, steer_rate_rad_s))


def pose_stamped_msg(t_s: float, x_m: float, y_m: float, yaw_rad: float) -> PoseStamped:
    """``geometry_msgs/PoseStamped`` as a rosbags message."""
    return PoseStamped(header=header(t_s), pose=pose(x_m, y_m, yaw_rad))


def float64_msg(value: float) -> Float64:
    """``std_msgs/Float64`` as a rosbags message."""
    return Float64(data=float(value))


def string_msg(text: str) -> String:
    """``std_msgs/String`` as a rosbags message."""
    return String(data=str(text))


def _run_events(run: RunData, state_topic: str, path_arrays: dict[str, np.ndarray] | None,
                path_spacing_m: float) -> list[tuple[float, int, str, RosbagsMessage]]:
    """(time, order, topic, message) of everything ``run`` holds, in time order."""
    t0 = min([float(a[0]) for a in (run.t_s, run.cmd_t_s, run.slip_t_s, run.weights_t_s)
              if a.size] or [0.0])
    events: list[tuple[float, int, str, RosbagsMessage]] = []
    if path_arrays is not None or run.path is not None:
        arrays = path_arrays if path_arrays is not None else \
            run.path.to_arrays(path_spacing_m)  # type: ignore[union-attr]
        events.append((t0, -1, itf.TOPIC_REFERENCE_PATH, path_msg(t0, arrays)))
    for i, t in enumerate(run.t_s):
        x, y, theta, delta = run.q[i]
        events.append((t, 0, state_topic, odometry_msg(t, x, y, theta)))
        if np.isfinite(delta):
            events.append((t, 1, itf.TOPIC_JOINT_STATES, joint_state_msg(t, delta)))
    for t, u in zip(run.cmd_t_s, run.cmd, strict=True):
        events.append((t, 2, itf.TOPIC_CMD_VEL, twist_stamped_msg(t, u[0], u[1])))
    for t, active in zip(run.slip_t_s, run.slip_active, strict=True):
        values = [float(active)] + [0.0] * (len(itf.SLIP_STATE_LABELS) - 1)
        events.append((t, 3, itf.TOPIC_SLIP_STATE,
                       labelled_array_msg(itf.SLIP_STATE_LABELS, values)))
    for t, w in zip(run.weights_t_s, run.weights, strict=True):
        events.append((t, 4, itf.TOPIC_CRITIC_WEIGHTS, labelled_array_msg(run.weight_labels, w)))
    events.sort(key=lambda e: (e[0], e[1]))
    return events


def write_runs(runs: Sequence[RunData], path: str | Path, *, path_spacing_m: float = 0.05,
               state_topic: str = itf.TOPIC_GROUND_TRUTH,
               path_arrays: Sequence[dict[str, np.ndarray] | None] | None = None,
               log_clock: str = 'sim', pause_s: float = 2.0) -> Path:
    """Write ``runs`` one after the other into one bag, as a recording over restarts.

    ``log_clock`` 'sim': log time = each run's own time (the recorder on sim time: its clock
    goes back at a restart); 'wall': a clock running on across the runs (``pause_s`` between
    them). ``path_arrays[i]``: the poses of run i's path (None: ``run.path``).
    """
    if log_clock not in ('sim', 'wall'):
        raise ValueError(f'log_clock: sim or wall, got {log_clock!r}')
    with BagWriter(path) as bag:
        offset = 0.0
        for i, run in enumerate(runs):
            arrays = path_arrays[i] if path_arrays is not None else None
            events = _run_events(run, state_topic, arrays, path_spacing_m)
            shift = max(0.0, -events[0][0]) if events else 0.0
            for t, _, topic, msg in events:
                bag.write_msg(topic, int(round((t + shift + offset) * 1e9)), msg)
            if log_clock == 'wall' and events:
                offset += events[-1][0] + shift + pause_s
    return Path(path)


def write_run(run: RunData, path: str | Path, *, path_spacing_m: float = 0.05,
              state_topic: str = itf.TOPIC_GROUND_TRUTH,
              path_arrays: dict[str, np.ndarray] | None = None) -> Path:
    """Write ``run`` as a bag with the project's topics.

    State samples go to ``state_topic`` (and joint_states), the path (once, at the start)
    to reference_path, slip/weights/commands [v, δ̇] to their topics; log time = sample time.
    ``path_arrays`` (the poses the controller was given, e.g. ``batch.reference_arrays``)
    replace ``run.path.to_arrays(path_spacing_m)``.
    """
    return write_runs([run], path, path_spacing_m=path_spacing_m, state_topic=state_topic,
                      path_arrays=[path_arrays])


WEIGHT_LABELS = tuple(f'w{i}' for i in range(1, 11))


def synthetic_run(n: int = 1500, dt: float = 0.02, with_path: bool = True) -> RunData:
    """A run of ``n`` samples every ``dt`` s for bag round trips.

    Near the vineyard path (or a circle without it), slip from 10 s, ten random critic
    weights, commands.
    """
    path = None
    t = np.arange(n) * dt
    if with_path:
        path = vineyard_path(VineyardConfig())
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


def without_extras(run: RunData) -> RunData:
    """``run`` without slip and critic weights (what a field robot does not record)."""
    return replace(run, slip_t_s=np.zeros(0), slip_active=np.zeros(0, dtype=bool),
                   weights_t_s=np.zeros(0), weights=np.zeros((0, 0)), weight_labels=())


def float32_commands(run: RunData) -> RunData:
    """``run`` with commands an AckermannDrive (float32 fields) carries exactly."""
    return replace(run, cmd=run.cmd.astype(np.float32).astype(float))


@dataclass(frozen=True)
class FieldLayout:
    """How a field robot's bag names and types things (see :func:`write_field_bag`)."""

    storage: str = 'sqlite3'                     # 'sqlite3' or 'mcap'
    odom_topic: str | None = '/odometry/filtered'  # None: the pose only in /tf
    other_odom_topic: str | None = '/odom'       # wheel odometry next to the filtered one
    path_topic: str = '/plan'
    cmd: str = 'twist_stamped'                   # 'twist_stamped' or 'ackermann'
    cmd_topic: str = '/cmd_vel'
    tf: tuple[str, ...] = ()                     # frames of the pose chain, e.g. map, base_link
    joint_names: tuple[str, ...] = ('rear_left_wheel_joint', 'front_steer_joint',
                                    'rear_right_wheel_joint')
    steer_joint: str = 'front_steer_joint'
    frame: str = itf.ODOM_FRAME                  # frame of the odometry and path headers
    log_offset_s: float = 0.0                    # log time = stamp + this (a wall clock)


NAV2_SQLITE = FieldLayout(log_offset_s=1.7e9)
"""sqlite3, Nav2 names (/odometry/filtered next to /odom, /plan), TwistStamped on /cmd_vel,
logged on a wall clock."""
ACKERMANN_MCAP_TF = FieldLayout(storage='mcap', odom_topic=None, other_odom_topic=None,
                                cmd='ackermann', cmd_topic='/ackermann_cmd',
                                tf=('map', 'base_link'), frame='map')
"""MCAP, AckermannDriveStamped, the pose only in /tf map → base_link."""


def transform(t_s: float, parent: str, child: str, x: float, y: float,
              yaw: float) -> TransformStamped:
    """A planar ``geometry_msgs/TransformStamped``."""
    qx, qy, qz, qw = msgconv.yaw_to_quaternion(yaw)
    return TransformStamped(header=header(t_s, parent), child_frame_id=child,
                            transform=Transform(translation=vector3(x, y),
                                                rotation=Quaternion(x=qx, y=qy, z=qz, w=qw)))


def ackermann_msg(t_s: float, speed: float, angle: float, angle_rate: float) -> Any:
    """``ackermann_msgs/AckermannDriveStamped`` (registered in the project's typestore)."""
    types = typestore().types
    drive = types['ackermann_msgs/msg/AckermannDrive'](
        steering_angle=float(angle), steering_angle_velocity=float(angle_rate),
        speed=float(speed), acceleration=0.0, jerk=0.0)
    return types['ackermann_msgs/msg/AckermannDriveStamped'](header=header(t_s, 'base_link'),
                                                             drive=drive)


def nav2_path_msg(t_s: float, arrays: dict[str, np.ndarray], frame: str) -> PathMsg:
    """A Nav2-style plan: every pose stamped with the plan's time (no time profile)."""
    msg = path_msg(t_s, {**arrays, 't_s': np.full(len(arrays['x_m']), t_s)})
    msg.header.frame_id = frame
    for p in msg.poses:
        p.header.frame_id = frame
    return msg


def _field_events(run: RunData, layout: FieldLayout
                  ) -> list[tuple[float, int, str, str, RosbagsMessage]]:
    """(time, order, topic, type, message) of every state sample and command of ``run``."""
    events: list[tuple[float, int, str, str, RosbagsMessage]] = []
    for i, t in enumerate(run.t_s):
        x, y, theta, delta = (float(v) for v in run.q[i])
        if layout.odom_topic is not None:
            odom = odometry_msg(t, x, y, theta)
            odom.header.frame_id = layout.frame
            events.append((t, 0, layout.odom_topic, 'nav_msgs/msg/Odometry', odom))
        if layout.other_odom_topic is not None:   # a drifting wheel odometry
            events.append((t, 1, layout.other_odom_topic, 'nav_msgs/msg/Odometry',
                           odometry_msg(t, x + 0.01 * t, y, theta)))
        if layout.tf:
            frames = layout.tf
            if len(frames) == 2:
                trs = [transform(t, frames[0], frames[1], x, y, theta)]
            else:   # map → odom (identity) → base_link
                trs = [transform(t, frames[0], frames[1], 0.0, 0.0, 0.0),
                       transform(t, frames[1], frames[2], x, y, theta)]
            events.append((t, 2, '/tf', 'tf2_msgs/msg/TFMessage', TFMessage(transforms=trs)))
        if np.isfinite(delta):
            pos = [0.1 * i if n != layout.steer_joint else delta for n in layout.joint_names]
            js = JointState(header=header(t, itf.BASE_FRAME), name=list(layout.joint_names),
                            position=np.array(pos, dtype=float), velocity=np.zeros(0),
                            effort=np.zeros(0))
            events.append((t, 3, '/joint_states', 'sensor_msgs/msg/JointState', js))
    for t, (v, rate) in zip(run.cmd_t_s, run.cmd, strict=True):
        if layout.cmd == 'ackermann':
            msg: RosbagsMessage = ackermann_msg(t, v, 0.0, rate)
            events.append((t, 4, layout.cmd_topic, msg.__msgtype__, msg))
        else:
            tw = TwistStamped(header=header(t, itf.BASE_FRAME), twist=twist_msg(v, rate))
            events.append((t, 4, layout.cmd_topic, 'geometry_msgs/msg/TwistStamped', tw))
    return events


def write_field_bag(run: RunData, path: str | Path, layout: FieldLayout = NAV2_SQLITE, *,
                    plans: Sequence[tuple[float, dict[str, np.ndarray]]] | None = None,
                    path_spacing_m: float = 0.05) -> Path:
    """Write ``run`` as a field robot would record it, with rosbags' Writer.

    ``plans`` = (publication time, pose arrays) published on ``layout.path_topic`` in the
    Nav2 style (every pose stamped with the plan's time); default: ``run.path`` once at the
    start with its pose stamps (a stamped path, as this package's reference node sends).
    """
    events = _field_events(run, layout)
    t0 = float(run.t_s[0]) if run.t_s.size else 0.0
    if plans is None and run.path is not None:
        msg = path_msg(t0, run.path.to_arrays(path_spacing_m))
        msg.header.frame_id = layout.frame
        events.append((t0, -1, layout.path_topic, 'nav_msgs/msg/Path', msg))
    for t, arrays in plans or ():
        events.append((t, -1, layout.path_topic, 'nav_msgs/msg/Path',
                       nav2_path_msg(t, arrays, layout.frame)))
    if layout.tf:
        static = TFMessage(transforms=[transform(t0, 'base_link', 'laser', 0.3, 0.0, 0.0)])
        events.append((t0, -2, '/tf_static', 'tf2_msgs/msg/TFMessage', static))
    events.sort(key=lambda e: (e[0], e[1]))
    plugin = StoragePlugin.MCAP if layout.storage == 'mcap' else StoragePlugin.SQLITE3
    store = typestore()
    with Writer(Path(path), version=9, storage_plugin=plugin) as writer:
        conns: dict[str, Any] = {}
        for t, _, topic, msgtype, msg in events:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(conns[topic], int(round((t + layout.log_offset_s) * 1e9)),
                         store.serialize_cdr(msg, msgtype))
    return Path(path)


def run_without_rclpy(code: str) -> str:
    """Run ``code`` in a fresh Python where any import of rclpy fails; its stderr.

    The code must succeed (AssertionError with its stderr otherwise) and leave rclpy
    unimported.
    """
    import subprocess
    import sys

    repo = Path(__file__).resolve().parents[1]
    wrapped = ('import sys\n'
               "sys.modules['rclpy'] = None  # any import of rclpy now fails\n"
               + code +
               "\nassert 'rclpy' not in [m for m in sys.modules if sys.modules[m]]\n")
    res = subprocess.run([sys.executable, '-c', wrapped], cwd=repo, capture_output=True,
                         text=True, timeout=120, env={'PATH': '/usr/bin:/bin',
                                                      'PYTHONPATH': str(repo),
                                                      'MPLBACKEND': 'Agg'})
    assert res.returncode == 0, res.stderr
    return res.stderr
