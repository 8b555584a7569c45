"""The simulator's messages: odometry with covariances, the steering joint, /tf, slip_state.

Covariances (row-major 6×6 over x, y, z, roll, pitch, yaw): the pose carries the odometry
error's variances (floored at 1e-12 so a filter never sees a singular matrix); the twist is
the model's exact rates, so vx, vy and ωz get the floor; z, roll and pitch (and their rates)
are not estimated by a planar robot: 1e6.
"""

from __future__ import annotations

import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import Odometry
import numpy as np
from numpy.typing import NDArray
from sensor_msgs.msg import JointState

from adp_tracker.core import interfaces as itf
from adp_tracker.ros.msgconv import yaw_to_quaternion

__all__ = ['SLIP_STATE_LABELS', 'UNKNOWN_VARIANCE', 'VARIANCE_FLOOR', 'joint_state_message',
           'odometry_message', 'planar_covariance', 'transform_message']

VARIANCE_FLOOR = 1e-12
UNKNOWN_VARIANCE = 1e6
#: slip_state's entries: on/off and the K·D terms (interfaces), then the active segment's
#: current amplitude a(t) [m/s or rad, 0 when off] and its index in the profile (−1 = none)
SLIP_STATE_LABELS = tuple(dict.fromkeys((*itf.SLIP_STATE_LABELS, 'amplitude', 'segment')))


def planar_covariance(var_xy: float, var_yaw: float) -> list[float]:
    """The 6×6 covariance of a planar estimate: x, y and yaw given, the rest unknown."""
    cov = [0.0] * 36
    var_xy, var_yaw = max(var_xy, VARIANCE_FLOOR), max(var_yaw, VARIANCE_FLOOR)
    cov[0], cov[7], cov[14], cov[21], cov[28], cov[35] = (
        var_xy, var_xy, UNKNOWN_VARIANCE, UNKNOWN_VARIANCE, UNKNOWN_VARIANCE, var_yaw)
    return cov


#: the twist's covariance: the model's exact rates (the floor), the rest unknown
_TWIST_COVARIANCE = np.array(planar_covariance(0.0, 0.0))
_TWIST_COVARIANCE.setflags(write=False)


def odometry_message(stamp: Time, frame_id: str, child_frame_id: str, q: NDArray[np.float64],
                     rates: tuple[float, float, float, float],
                     pose_variances: tuple[float, float], msg: Odometry | None = None,
                     pose_covariance: NDArray[np.float64] | None = None) -> Odometry:
    """Odometry for the pose q = [x, y, θ, δ] and the rates q̇ (twist in the child frame).

    ``pose_variances``: (var x = var y [m²], var θ [rad²]) of the pose. ``msg``: a message
    to fill in again (a publisher's own, every field set; None: a new one).
    ``pose_covariance``: :func:`planar_covariance` of ``pose_variances`` as a float64 array
    when the caller keeps it (None: built here).
    """
    if msg is None:
        msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    msg.pose.pose.position.x = float(q[0])
    msg.pose.pose.position.y = float(q[1])
    qx, qy, qz, qw = yaw_to_quaternion(float(q[2]))
    msg.pose.pose.orientation.x, msg.pose.pose.orientation.y = qx, qy
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = qz, qw
    # float64 arrays: the message's fast path (a list is checked element by element)
    msg.pose.covariance = (np.array(planar_covariance(*pose_variances))
                           if pose_covariance is None else pose_covariance)
    # twist in the body frame (child_frame_id): forward, lateral (slip) and yaw rate
    c, s = math.cos(q[2]), math.sin(q[2])
    msg.twist.twist.linear.x = c * rates[0] + s * rates[1]
    msg.twist.twist.linear.y = -s * rates[0] + c * rates[1]
    msg.twist.twist.angular.z = rates[2]
    msg.twist.covariance = _TWIST_COVARIANCE
    return msg


def joint_state_message(stamp: Time, steer_rad: float, steer_rate_rad_s: float,
                        msg: JointState | None = None) -> JointState:
    """The steering joint: angle δ [rad] and rate δ̇ [rad/s] (into ``msg`` when given)."""
    joint = JointState() if msg is None else msg
    joint.header.stamp = stamp
    joint.name = [itf.STEERING_JOINT]
    joint.position = [float(steer_rad)]
    joint.velocity = [float(steer_rate_rad_s)]
    return joint


def transform_message(stamp: Time, parent: str, child: str, x_m: float, y_m: float,
                      yaw_rad: float) -> TransformStamped:
    """The planar transform parent → child: translation (x, y, 0), rotation yaw about z."""
    msg = TransformStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = parent
    msg.child_frame_id = child
    msg.transform.translation.x = float(x_m)
    msg.transform.translation.y = float(y_m)
    rot = msg.transform.rotation
    rot.x, rot.y, rot.z, rot.w = yaw_to_quaternion(float(yaw_rad))
    return msg
