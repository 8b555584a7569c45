"""Test support: rosbags message builders for the project's topics and `write_run` (RunData → bag).

Used by the bag, analysis and recorder tests only (the package itself never builds messages
this way).
"""

from __future__ import annotations

from collections.abc import Sequence
import math
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys.stores import ros2_jazzy as jazzy

from adp_tracker import interfaces as itf
from adp_tracker import msgconv
from adp_tracker.bag import BagWriter
from adp_tracker.bag.cdr import RosbagsMessage
from adp_tracker.rundata import RunData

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
    """A labelled ``Float64MultiArray`` (as ``rosutil.labelled_array``) as a rosbags message."""
    dim = MultiArrayDimension(label=','.join(labels), size=len(values), stride=len(values))
    return Float64MultiArray(layout=MultiArrayLayout(dim=[dim], data_offset=0),
                             data=np.asarray(values, dtype=float))


def path_msg(t_s: float, arrays: dict[str, np.ndarray]) -> PathMsg:
    """``nav_msgs/Path`` from arrays ``t_s, x_m, y_m, yaw_rad`` (as ``to_arrays`` returns)."""
    poses = [PoseStamped(header=header(float(ts)), pose=pose(x, y, yaw))
             for ts, x, y, yaw in zip(arrays['t_s'], arrays['x_m'], arrays['y_m'],
                                      arrays['yaw_rad'], strict=True)]
    return PathMsg(header=header(t_s), poses=poses)


def pose_stamped_msg(t_s: float, x_m: float, y_m: float, yaw_rad: float) -> PoseStamped:
    """``geometry_msgs/PoseStamped`` as a rosbags message."""
    return PoseStamped(header=header(t_s), pose=pose(x_m, y_m, yaw_rad))


def float64_msg(value: float) -> Float64:
    """``std_msgs/Float64`` as a rosbags message."""
    return Float64(data=float(value))


def string_msg(text: str) -> String:
    """``std_msgs/String`` as a rosbags message."""
    return String(data=str(text))


def write_run(run: RunData, path: str | Path, *, path_spacing_m: float = 0.05,
              state_topic: str = itf.TOPIC_GROUND_TRUTH) -> Path:
    """Write ``run`` as a bag with the project's topics.

    State samples go to ``state_topic`` (and joint_states), the path (once, at the start)
    to reference_path, slip/weights/commands to their topics; log time = sample time.
    """
    t0 = min([float(a[0]) for a in (run.t_s, run.cmd_t_s, run.slip_t_s, run.weights_t_s)
              if a.size] or [0.0])
    shift = max(0.0, -t0)

    def ns(t_s: float) -> int:
        return int(round((t_s + shift) * 1e9))

    with BagWriter(path) as bag:
        if run.path is not None:
            bag.write_msg(itf.TOPIC_REFERENCE_PATH, ns(t0),
                          path_msg(t0, run.path.to_arrays(path_spacing_m)))
        events: list[tuple[float, int, str, RosbagsMessage]] = []
        for i, t in enumerate(run.t_s):
            x, y, theta, delta = run.q[i]
            events.append((t, 0, state_topic, odometry_msg(t, x, y, theta)))
            if np.isfinite(delta):
                events.append((t, 1, itf.TOPIC_JOINT_STATES, joint_state_msg(t, delta)))
        for t, u in zip(run.cmd_t_s, run.cmd, strict=True):
            events.append((t, 2, itf.TOPIC_CMD_VEL, twist_msg(u[0], u[1])))
        for t, active in zip(run.slip_t_s, run.slip_active, strict=True):
            values = [float(active)] + [0.0] * (len(itf.SLIP_STATE_LABELS) - 1)
            events.append((t, 3, itf.TOPIC_SLIP_STATE,
                           labelled_array_msg(itf.SLIP_STATE_LABELS, values)))
        for t, w in zip(run.weights_t_s, run.weights, strict=True):
            events.append((t, 4, itf.TOPIC_CRITIC_WEIGHTS,
                           labelled_array_msg(run.weight_labels, w)))
        events.sort(key=lambda e: (e[0], e[1]))
        for t, _, topic, msg in events:
            bag.write_msg(topic, ns(t), msg)
    return Path(path)


WEIGHT_LABELS = tuple(f'w{i}' for i in range(1, 11))


def synthetic_run(n: int = 1500, dt: float = 0.02, with_path: bool = True) -> RunData:
    """A run of ``n`` samples every ``dt`` s for bag round trips.

    Near the vineyard path (or a circle without it), slip from 10 s, ten random critic
    weights, commands.
    """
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
