"""The `sim` node's parameters, and the params-file keys that name none of them.

Every parameter has a description and a unit, numbers a range, strings their choices
(``ros2 param describe /sim <name>`` shows them). The simulator's own parameters (the robot,
slip, noise, actuators) take their defaults and allowed values from ``sim_node.model``
(SIM_PARAMETER_DEFAULTS, SIM_PARAMETER_RANGES: what SimConfig and a scenario check); the
node's pacing, topics and frames are declared here.

:func:`override_names` and :func:`unknown_overrides` (the keys a node's ROS arguments set,
and those that name no declared parameter) live in :mod:`adp_tracker.ros.param_overrides`;
re-exported here.
"""

from __future__ import annotations

from dataclasses import replace
import math

from adp_tracker.core import interfaces as itf
from adp_tracker.ros.commands import COMMAND_TYPES
from adp_tracker.ros.param_overrides import override_names, unknown_overrides
from adp_tracker.ros.params import Param
from adp_tracker.ros.rate_gate import MONITOR_RATE_DESCRIPTION
from sim_node.clock_follow import CLOCK_MODES
from sim_node.model import SIM_PARAMETER_DEFAULTS, SIM_PARAMETER_RANGES

__all__ = ['PARAMS', 'TRUTH_FRAME', 'override_names', 'unknown_overrides']

INF = math.inf


def _sim(name: str, description: str, unit: str = '', read_only: bool = False) -> Param:
    """A simulator parameter: default and allowed values from sim_node.model, described."""
    spec = replace(SIM_PARAMETER_RANGES[name], description=description, unit=unit)
    return Param.from_spec(name, SIM_PARAMETER_DEFAULTS[name], spec, read_only=read_only)


#: the child frame of the ground truth (`ground_truth/odom` and its transform on /tf)
TRUTH_FRAME = 'base_link_truth'
PARAMS = (
    _sim('wheelbase_m', 'distance between the axles L', unit='m'),
    _sim('physics_dt_s', 'RK4 integration step', unit='s'),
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
    _sim('initial_x_m', 'initial x of the rear-axle point', unit='m'),
    _sim('initial_y_m', 'initial y of the rear-axle point', unit='m'),
    _sim('initial_heading_rad', 'initial heading (yaw, not wrapped)', unit='rad'),
    _sim('initial_steer_rad', 'initial steering angle', unit='rad'),
    _sim('steer_max_rad', 'steering angle limit |δ| (.inf = none)', unit='rad'),
    _sim('steer_rate_max_rad_s', 'steering rate limit |δ̇| (.inf = none)', unit='rad/s'),
    _sim('speed_min_m_s', 'lowest speed (-.inf = none)', unit='m/s'),
    _sim('speed_max_m_s', 'highest speed (.inf = none)', unit='m/s'),
    _sim('accel_max_m_s2', 'largest speed-up: |v| grows by at most this per second (braking '
         'is not limited; .inf = none)', unit='m/s^2'),
    _sim('slip_model', 'wheel slip model'),
    _sim('slip_amplitude', 'paper: D amplitude; lateral: slip velocity, positive = to the '
         'right of the heading; sideslip: rear slip angle, positive = lateral velocity to the '
         'left', unit='m/s for paper and lateral, rad for sideslip'),
    _sim('slip_start_s', 'slip switches on at this sim time (T1)', unit='s'),
    _sim('slip_stop_s', 'slip switches off at this sim time (T2, .inf = never)', unit='s'),
    _sim('slip_ratio', 'sideslip: longitudinal slip ratio s, v_eff = (1-s)v', unit='1'),
    _sim('paper_steer_rate_rad_s', 'paper: the D term on δ̇ (0 = off)', unit='rad/s'),
    _sim('slip_ref_speed_m_s', 'lateral: slip acts on a rolling robot, scaled by min(1, '
         '|v|/v_ref) of the wheel speed v (a stopped robot is not pushed; 0 = no scaling, '
         'slip at standstill too)', unit='m/s'),
    _sim('slip_profile', "slip time profile, a YAML list of segments {t0_s, t1_s, model, "
         "amplitude, shape: step|ramp|sine, period_s}, e.g. \"[{t0_s: 20, t1_s: 80, model: "
         "lateral, amplitude: 0.2, shape: ramp}]\" (in time order, no overlap; '' = the "
         "one-segment shorthand slip_model/slip_amplitude/slip_start_s/slip_stop_s)",
         unit='s, m/s or rad as for slip_amplitude'),
    _sim('steer_lag_s', 'steering actuator time constant τ: the commanded rate drives a '
         'setpoint that the wheel follows as a first-order lag (0 = ideal; else >= '
         'physics_dt_s)', unit='s'),
    _sim('steer_gain', 'actual steering response / commanded (1 = ideal)', unit='1'),
    _sim('speed_lag_s', 'speed response time constant τ: the wheel speed follows the command '
         'as a first-order lag (0 = ideal; else >= physics_dt_s)', unit='s'),
    _sim('noise_model', 'odometry error: white (independent per sample, noise_* σ) or drift '
         '(random walk driven by the distance travelled, drift_* σ; keeps odom continuous, '
         'REP-105)', read_only=True),
    _sim('noise_position_m', 'white: odometry position noise σ per sample', unit='m'),
    _sim('noise_heading_rad', 'white: odometry heading noise σ per sample', unit='rad'),
    _sim('drift_position_m_per_sqrt_m', 'drift: position random walk σ per square root of the '
         'distance travelled', unit='m/√m'),
    _sim('drift_heading_rad_per_sqrt_m', 'drift: heading random walk σ per square root of the '
         'distance travelled', unit='rad/√m'),
    _sim('noise_seed', 'seed of the odometry noise'),
    _sim('divergence_limit_m', 'a state farther than this from the origin counts as diverged: '
         'the run holds there', unit='m'),
    Param('publish_clock', True, 'publish /clock (the simulator owns sim time; clock_mode '
          'publish only)'),
    Param('clock_mode', 'publish', 'publish: this simulator owns /clock; follow: it publishes '
          "none and steps its robot to another simulator's /clock (one sim time for a fleet; "
          'sim_node/clock_follow.py)', choices=CLOCK_MODES, read_only=True),
    Param('clock_followers', 0, 'clock_mode publish: how many simulators follow this /clock '
          '(held at t = 0 until they are up; in lockstep each step waits for their answer)',
          0, 100, unit='simulators', read_only=True),
    Param('publish_tf', True, 'broadcast odom → base_link (and the ground truth) on /tf; '
          'needs tf2_msgs (without it: a warning and no /tf)', read_only=True),
    Param('diagnostics_period_s', 1.0, 'wall time between /diagnostics arrays (0 = none)',
          0.0, 60.0, unit='s', read_only=True),
    Param('monitor_rate_hz', 10.0, 'slip_state (also at every change of the slip on/off or '
          'segment): ' + MONITOR_RATE_DESCRIPTION, 0.0, 2000.0, unit='Hz', read_only=True),
    Param('autostart', True, 'start at once (false: hold at t = 0 until start() is called)'),
    Param('start_min_subscribers', 0, 'hold at t = 0 until odom has this many subscribers '
          'and the command topic a publisher (0 = do not wait)', 0, 100),
    Param('odom_frame', itf.ODOM_FRAME, 'odometry frame id', read_only=True),
    Param('base_frame', itf.BASE_FRAME, 'robot base frame id', read_only=True),
    Param('frame_prefix', '', "prepended to odom_frame, base_frame and truth_frame (a fleet's "
          "robot1/: robot1/odom → robot1/base_link on the shared /tf; '' = none)",
          read_only=True),
    Param('truth_frame', TRUTH_FRAME, "ground truth's frame id, a child of odom on /tf "
          "('' = no truth transform; ground_truth/odom then names base_frame)",
          read_only=True),
)
