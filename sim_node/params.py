"""The `sim` node's parameters, and the params-file keys that name none of them.

Every parameter has a description and a unit, numbers a range, strings their choices
(``ros2 param describe /sim <name>`` shows them).

:func:`override_names` and :func:`unknown_overrides` (the keys a node's ROS arguments set,
and those that name no declared parameter) live in :mod:`adp_tracker.param_overrides`;
re-exported here.
"""

from __future__ import annotations

import math

from adp_tracker import interfaces as itf
from adp_tracker.commands import COMMAND_TYPES
from adp_tracker.param_overrides import override_names, unknown_overrides
from adp_tracker.rosutil import Param
from sim_node.model import NOISE_MODELS, SIM_PARAMETER_DEFAULTS, SLIP_MODELS

__all__ = ['PARAMS', 'TRUTH_FRAME', 'override_names', 'unknown_overrides']

INF = math.inf
D = SIM_PARAMETER_DEFAULTS
#: the child frame of the ground truth (`ground_truth/odom` and its transform on /tf)
TRUTH_FRAME = 'base_link_truth'
PARAMS = (
    Param('wheelbase_m', D['wheelbase_m'], 'distance between the axles L', 0.05, 20.0,
          unit='m'),
    Param('physics_dt_s', D['physics_dt_s'], 'RK4 integration step', 1e-5, 0.1, unit='s'),
    Param('odom_rate_hz', 50.0, 'rate of odometry, /clock, /tf and the control period in '
          'lockstep', 1.0, 1000.0, unit='Hz'),
    Param('real_time_factor', 1.0, 'sim seconds per wall second; 0 = as fast as possible',
          0.0, 1000.0, unit='s/s'),
    Param('lockstep', False, 'advance one odometry period only after a command arrived'),
    Param('lockstep_timeout_s', 1.0, 'wall time to wait for a command before republishing',
          0.01, 60.0, unit='s'),
    Param('cmd_timeout_s', 0.5, 'sim time without commands after which the robot stops '
          '(0 = never)', 0.0, 60.0, unit='s'),
    Param('duration_s', 0.0, 'sim time at which the simulation holds (0 = run forever)',
          0.0, INF, unit='s'),
    Param('command_type', 'twist_stamped', 'command message: twist (Twist on cmd_vel, angular.z = '
          'steering RATE, non-standard), twist_stamped (TwistStamped on cmd_vel, stamp = the '
          'odometry stamp answered), ackermann (AckermannDriveStamped on ackermann_cmd)',
          choices=COMMAND_TYPES, read_only=True),
    Param('initial_x_m', D['initial_x_m'], 'initial x of the rear-axle point', -1e6, 1e6,
          unit='m'),
    Param('initial_y_m', D['initial_y_m'], 'initial y of the rear-axle point', -1e6, 1e6,
          unit='m'),
    Param('initial_heading_rad', D['initial_heading_rad'], 'initial heading (yaw, not wrapped)',
          -1e3, 1e3, unit='rad'),
    Param('initial_steer_rad', D['initial_steer_rad'], 'initial steering angle',
          -0.5 * math.pi, 0.5 * math.pi, unit='rad'),
    Param('steer_max_rad', D['steer_max_rad'], 'steering angle limit |δ| (.inf = none)',
          0.0, INF, unit='rad'),
    Param('steer_rate_max_rad_s', D['steer_rate_max_rad_s'],
          'steering rate limit |δ̇| (.inf = none)', 0.0, INF, unit='rad/s'),
    Param('speed_min_m_s', D['speed_min_m_s'], 'lowest speed (-.inf = none)', -INF, INF,
          unit='m/s'),
    Param('speed_max_m_s', D['speed_max_m_s'], 'highest speed (.inf = none)', -INF, INF,
          unit='m/s'),
    Param('slip_model', D['slip_model'], 'wheel slip model', choices=SLIP_MODELS),
    Param('slip_amplitude', D['slip_amplitude'], 'paper: D amplitude; lateral: slip velocity, '
          'positive = to the right of the heading; sideslip: rear slip angle, positive = '
          'lateral velocity to the left', -10.0, 10.0,
          unit='m/s for paper and lateral, rad for sideslip'),
    Param('slip_start_s', D['slip_start_s'], 'slip switches on at this sim time (T1)',
          0.0, INF, unit='s'),
    Param('slip_stop_s', D['slip_stop_s'], 'slip switches off at this sim time (T2, .inf = '
          'never)', 0.0, INF, unit='s'),
    Param('slip_ratio', D['slip_ratio'], 'sideslip: longitudinal slip ratio s, '
          'v_eff = (1-s)v', 0.0, 0.99, unit='1'),
    Param('paper_steer_rate_rad_s', D['paper_steer_rate_rad_s'],
          'paper: the D term on δ̇ (0 = off)', -10.0, 10.0, unit='rad/s'),
    Param('slip_ref_speed_m_s', D['slip_ref_speed_m_s'], 'lateral: slip acts on a rolling '
          'robot, scaled by min(1, |v|/v_ref) of the wheel speed v (a stopped robot is not '
          'pushed; 0 = no scaling, slip at standstill too)', 0.0, 10.0, unit='m/s'),
    Param('slip_profile', D['slip_profile'], "slip time profile, a YAML list of segments "
          "{t0_s, t1_s, model, amplitude, shape: step|ramp|sine, period_s}, e.g. \"[{t0_s: 20, "
          "t1_s: 80, model: lateral, amplitude: 0.2, shape: ramp}]\" (in time order, no "
          "overlap; '' = the one-segment shorthand slip_model/slip_amplitude/slip_start_s/"
          "slip_stop_s)", unit='s, m/s or rad as for slip_amplitude'),
    Param('steer_lag_s', D['steer_lag_s'], 'steering actuator time constant τ: the commanded '
          'rate drives a setpoint that the wheel follows as a first-order lag (0 = ideal; '
          'else >= physics_dt_s)', 0.0, 100.0, unit='s'),
    Param('steer_gain', D['steer_gain'], 'actual steering response / commanded (1 = ideal)',
          0.05, 5.0, unit='1'),
    Param('speed_lag_s', D['speed_lag_s'], 'speed response time constant τ: the wheel speed '
          'follows the command as a first-order lag (0 = ideal; else >= physics_dt_s)',
          0.0, 100.0, unit='s'),
    Param('noise_model', D['noise_model'], 'odometry error: white (independent per sample, '
          'noise_* σ) or drift (random walk driven by the distance travelled, drift_* σ; '
          'keeps odom continuous, REP-105)', choices=NOISE_MODELS, read_only=True),
    Param('noise_position_m', D['noise_position_m'], 'white: odometry position noise σ per '
          'sample', 0.0, 10.0, unit='m'),
    Param('noise_heading_rad', D['noise_heading_rad'], 'white: odometry heading noise σ per '
          'sample', 0.0, 1.0, unit='rad'),
    Param('drift_position_m_per_sqrt_m', D['drift_position_m_per_sqrt_m'], 'drift: position '
          'random walk σ per square root of the distance travelled', 0.0, 1.0, unit='m/√m'),
    Param('drift_heading_rad_per_sqrt_m', D['drift_heading_rad_per_sqrt_m'], 'drift: heading '
          'random walk σ per square root of the distance travelled', 0.0, 1.0,
          unit='rad/√m'),
    Param('noise_seed', D['noise_seed'], 'seed of the odometry noise', 0, 2**31 - 1),
    Param('divergence_limit_m', D['divergence_limit_m'], 'a state farther than this from '
          'the origin counts as diverged: the run holds there', 1.0, INF, unit='m'),
    Param('publish_clock', True, 'publish /clock (the simulator owns sim time)'),
    Param('publish_tf', True, 'broadcast odom → base_link (and the ground truth) on /tf; '
          'needs tf2_msgs (without it: a warning and no /tf)', read_only=True),
    Param('diagnostics_period_s', 1.0, 'wall time between /diagnostics arrays (0 = none)',
          0.0, 60.0, unit='s', read_only=True),
    Param('autostart', True, 'start at once (false: hold at t = 0 until start() is called)'),
    Param('start_min_subscribers', 0, 'hold at t = 0 until odom has this many subscribers '
          'and the command topic a publisher (0 = do not wait)', 0, 100),
    Param('odom_frame', itf.ODOM_FRAME, 'odometry frame id', read_only=True),
    Param('base_frame', itf.BASE_FRAME, 'robot base frame id', read_only=True),
    Param('truth_frame', TRUTH_FRAME, "ground truth's frame id, a child of odom on /tf "
          "('' = no truth transform; ground_truth/odom then names base_frame)",
          read_only=True),
)
