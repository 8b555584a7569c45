"""Topic names, message types and array labels shared by the nodes, recorder and analysis.

ROS-free on purpose: the offline analysis imports it without rclpy.

Command convention (:mod:`adp_tracker.ros.commands`): by default `geometry_msgs/TwistStamped` on
`cmd_vel` (``command_type`` twist_stamped; stamp = the odometry stamp answered) whose
``twist.linear.x`` = forward speed of the rear-axle reference point in m/s and
``twist.angular.z`` = *steering rate* dδ/dt in rad/s (not yaw rate): the paper's input
U = [v, δ̇] (Eq. 1). ``twist`` sends the same as a plain `Twist` (non-standard); ``ackermann``
an `ackermann_msgs/AckermannDriveStamped` on `ackermann_cmd`.

Every topic name is relative (a node's namespace moves it: ``robot1/odom``) except the global
ones every robot shares: `/clock` (one sim time), `/clock_ready`, `/tf` and `/diagnostics`
(whose status names and frame names carry the namespace / frame prefix).
"""

from __future__ import annotations

from typing import Final

__all__ = ['ODOM_FRAME', 'BASE_FRAME', 'STEERING_JOINT', 'TOPIC_CMD_VEL', 'TOPIC_ODOM',
           'TOPIC_GROUND_TRUTH', 'TOPIC_JOINT_STATES', 'TOPIC_SLIP_STATE',
           'TOPIC_CLOCK', 'TOPIC_CLOCK_READY', 'TOPIC_TF', 'TOPIC_REFERENCE_PATH',
           'TOPIC_REFERENCE_POSE',
           'TOPIC_CRITIC_WEIGHTS', 'TOPIC_TRACKING_ERROR', 'TOPIC_CROSS_TRACK_ERROR',
           'TOPIC_CONTROLLER_STATUS', 'TOPIC_CRITIC_CONVERGENCE',
           'MSG_TYPES', 'SLIP_STATE_LABELS',
           'TRACKING_ERROR_LABELS']

ODOM_FRAME: Final = 'odom'
BASE_FRAME: Final = 'base_link'
STEERING_JOINT: Final = 'steering_joint'

# topic -> ROS message type name (as rosbags and rosbag2 spell it)
TOPIC_CMD_VEL: Final = 'cmd_vel'
TOPIC_ODOM: Final = 'odom'
TOPIC_GROUND_TRUTH: Final = 'ground_truth/odom'
TOPIC_JOINT_STATES: Final = 'joint_states'
TOPIC_SLIP_STATE: Final = 'slip_state'
TOPIC_CLOCK: Final = '/clock'
#: global like /clock: followers of a simulator's clock answer each lockstep state here
#: (std_msgs/Header: stamp = the clock answered, frame_id = the follower's node name)
TOPIC_CLOCK_READY: Final = '/clock_ready'
#: global by convention (one transform tree; a robot's frames carry its ``frame_prefix``)
TOPIC_TF: Final = '/tf'
TOPIC_REFERENCE_PATH: Final = 'reference_path'
TOPIC_REFERENCE_POSE: Final = 'reference_pose'
TOPIC_CRITIC_WEIGHTS: Final = 'critic_weights'
TOPIC_TRACKING_ERROR: Final = 'tracking_error'
TOPIC_CROSS_TRACK_ERROR: Final = 'cross_track_error'
TOPIC_CONTROLLER_STATUS: Final = 'controller_status'
#: the critic's convergence (labelled: controllers.learning.CONVERGENCE_LABELS)
TOPIC_CRITIC_CONVERGENCE: Final = 'critic_convergence'

MSG_TYPES: Final[dict[str, str]] = {
    TOPIC_CMD_VEL: 'geometry_msgs/msg/TwistStamped',
    TOPIC_ODOM: 'nav_msgs/msg/Odometry',
    TOPIC_GROUND_TRUTH: 'nav_msgs/msg/Odometry',
    TOPIC_JOINT_STATES: 'sensor_msgs/msg/JointState',
    TOPIC_SLIP_STATE: 'std_msgs/msg/Float64MultiArray',
    TOPIC_REFERENCE_PATH: 'nav_msgs/msg/Path',
    TOPIC_REFERENCE_POSE: 'geometry_msgs/msg/PoseStamped',
    TOPIC_CRITIC_WEIGHTS: 'std_msgs/msg/Float64MultiArray',
    TOPIC_TRACKING_ERROR: 'std_msgs/msg/Float64MultiArray',
    TOPIC_CROSS_TRACK_ERROR: 'std_msgs/msg/Float64',
    TOPIC_CONTROLLER_STATUS: 'std_msgs/msg/String',
    TOPIC_CRITIC_CONVERGENCE: 'std_msgs/msg/Float64MultiArray',
}

# Labels of the Float64MultiArray topics (layout.dim[0].label holds them joined by ',').
SLIP_STATE_LABELS: Final = (
    'active', 'slip_vx_m_s', 'slip_vy_m_s', 'slip_yaw_rate_rad_s', 'slip_steer_rate_rad_s',
    'amplitude', 'segment',
)
TRACKING_ERROR_LABELS: Final = (
    'e_x', 'e_y', 'e_theta', 'e_delta', 'cross_track', 'along_track', 'heading',
)
