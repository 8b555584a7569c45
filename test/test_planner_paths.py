"""Paths as planners send them: QoS, de-duplication, frames, timing from arrival, replans.

Nodes in-process (a lockstep simulator, the controller, a probe publishing the paths) and the
pure loop. The planner case: at t = 30 s on the vineyard a nav_msgs/Path in odom without
usable stamps (all zero, or all at the plan time as Nav2 stamps them), starting at the robot:
a 15 m line, a 90° turn of 3 m radius, a 5 m line, to be driven at 0.5 m/s.
"""

import math

from conftest import Probe, make_loop, record_loop_statuses, spin_until
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
import numpy as np
import pytest
from std_msgs.msg import String

from adp_tracker.controllers import ControllerConfig, make_controller
from adp_tracker.core.governor import DEFAULT_COMMAND_LIMITS, JumpCheck, command_limits
from adp_tracker.core.loop import ControlLoop
from adp_tracker.core.statuses import HOLD_STATUSES, STATUS_PATH_FRAME, STATUSES
from adp_tracker.nodes.controller_paths import PATH_QOS_LATCHED, PATH_QOS_VOLATILE
from adp_tracker.path import (
    ArrivalTiming,
    VineyardConfig,
    path_from_arrays,
    path_is_stamped,
    time_from_arrival,
    vineyard_path,
)
from adp_tracker.path.frames import transform_arrays
from adp_tracker.ros.msgconv import s_to_sec_nanosec, stamp_to_s, yaw_to_quaternion
from adp_tracker.ros.qos import RELIABLE_QOS

PLAN_AT_S = 30.0
SPEED_M_S = 0.5


def planner_arrays(x0, y0, th0, spacing_m=0.05):
    """15 m line, 90° left turn of radius 3 m, 5 m line from (x0, y0) heading th0."""
    pts = []
    for s in np.arange(0.0, 15.0, spacing_m):
        pts.append((x0 + s * math.cos(th0), y0 + s * math.sin(th0), th0))
    xa, ya = x0 + 15.0 * math.cos(th0), y0 + 15.0 * math.sin(th0)
    cx, cy = xa - 3.0 * math.sin(th0), ya + 3.0 * math.cos(th0)
    for a in np.arange(0.0, math.pi / 2, spacing_m / 3.0):
        th = th0 + a
        pts.append((cx + 3.0 * math.sin(th), cy - 3.0 * math.cos(th), th))
    th1 = th0 + math.pi / 2
    xb, yb = cx + 3.0 * math.sin(th1), cy - 3.0 * math.cos(th1)
    for s in np.arange(0.0, 5.0 + 1e-9, spacing_m):
        pts.append((xb + s * math.cos(th1), yb + s * math.sin(th1), th1))
    arr = np.array(pts)
    return {'x_m': arr[:, 0], 'y_m': arr[:, 1], 'yaw_rad': arr[:, 2],
            't_s': np.zeros(len(arr))}


def message(arrays, frame='odom', stamp_s=0.0, pose_stamps='zero'):
    """A nav_msgs/Path; ``pose_stamps`` 'zero', 'plan' (all = stamp_s) or 'given'."""
    msg = Path()
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = s_to_sec_nanosec(stamp_s)
    for i in range(len(arrays['x_m'])):
        pose = PoseStamped()
        pose.header.frame_id = frame
        t = {'zero': 0.0, 'plan': stamp_s}.get(pose_stamps, float(arrays['t_s'][i]))
        pose.header.stamp.sec, pose.header.stamp.nanosec = s_to_sec_nanosec(t)
        pose.pose.position.x = float(arrays['x_m'][i])
        pose.pose.position.y = float(arrays['y_m'][i])
        _, _, pose.pose.orientation.z, pose.pose.orientation.w = yaw_to_quaternion(
            float(arrays['yaw_rad'][i]))
        msg.poses.append(pose)
    return msg


# -- pure -------------------------------------------------------------------------------------
def test_stamps_all_equal_count_as_unstamped_and_build():
    arrays = planner_arrays(0.0, 0.0, 0.0)
    assert not path_is_stamped(arrays['t_s'])
    arrays['t_s'] = np.full(len(arrays['x_m']), 32.6)   # Nav2: every pose at the plan time
    assert not path_is_stamped(arrays['t_s'])
    path = path_from_arrays(arrays)    # was: "same stamp ... (infinite speed)"
    assert not path.stamped and path.length_m == pytest.approx(15.0 + 1.5 * math.pi + 5.0,
                                                               abs=0.01)
    assert path_is_stamped(np.array([0.0, 0.0, 1.0]))


def test_time_from_arrival_profile():
    path = path_from_arrays(planner_arrays(0.0, 0.0, 0.0))
    timing = ArrivalTiming(accel_m_s2=0.25, lateral_accel_m_s2=0.5)
    timed = time_from_arrival(path, 30.0, 1.0, 0.2, timing)
    assert timed.t_start_s == 30.0 and timed.sample(30.0).s_m == pytest.approx(1.0)
    assert timed.sample(30.0).speed_m_s == pytest.approx(0.2)
    speeds = np.array([timed.sample(t).speed_m_s for t in np.arange(30.0, timed.t_end_s, 0.02)])
    assert speeds.max() == pytest.approx(SPEED_M_S, abs=1e-9)
    assert np.all(np.abs(np.diff(speeds)) <= 0.25 * 0.02 + 1e-9)   # acceleration limit
    assert timed.sample(timed.t_end_s - 0.02).speed_m_s < 0.01      # stops at the end
    # 3 m radius at 0.5 m/s is 0.083 m/s² lateral: a tighter limit slows the turn
    slow = time_from_arrival(path, 0.0, 0.0, 0.0, ArrivalTiming(lateral_accel_m_s2=0.03))
    s_turn = 15.0 + 0.75 * math.pi
    assert slow.sample(slow.sample_s(s_turn).t_s).speed_m_s == pytest.approx(0.3, abs=1e-3)


def test_frames_transform_and_new_status_is_a_hold():
    moved = transform_arrays({'x_m': np.array([1.0]), 'y_m': np.array([0.0]),
                              'yaw_rad': np.array([0.0])}, 2.0, 0.0, math.pi / 2)
    assert moved['x_m'][0] == pytest.approx(2.0) and moved['y_m'][0] == pytest.approx(1.0)
    assert moved['yaw_rad'][0] == pytest.approx(math.pi / 2)
    assert STATUS_PATH_FRAME in STATUSES and STATUS_PATH_FRAME in HOLD_STATUSES


def _loop():
    return ControlLoop(make_controller(ControllerConfig()), DEFAULT_COMMAND_LIMITS, JumpCheck(),
                       period_s=0.02, wheelbase_m=0.8)


def test_loop_times_a_path_from_arrival_and_refuses_with_the_status():
    loop = _loop()
    path = path_from_arrays(planner_arrays(0.0, 0.0, 0.0))
    loop.offer(40.0, 0.0, 0.0, 0.0)
    assert loop.set_path(path, from_arrival=True) == ''
    assert loop.path.t_start_s == 40.0 and loop.path is not path    # from now, not t = 0
    step = loop.step(40.02, np.array([0.0, 0.0, 0.0, 0.0]))
    assert step.speed_m_s < 0.1                                     # no race to catch up
    loop.refuse_path(STATUS_PATH_FRAME, 'frame map: no transform')
    step = loop.step(40.04, np.array([0.0, 0.0, 0.0, 0.0]))
    assert step.held and step.status == STATUS_PATH_FRAME and step.speed_m_s == 0.0
    assert loop.path is None


def test_batch_restarted_mid_run_never_races_the_schedule():
    """A controller that starts 15 m behind the stamped vineyard's schedule (restarted)."""
    path = vineyard_path(VineyardConfig(n_rows=2))
    loop = _loop()
    assert loop.set_path(path) == ''
    q = np.array([0.0, 2.0, math.pi / 2, 0.0])
    speeds = []
    for k in range(1500):
        t = 34.0 + 0.02 * k
        step = loop.step_measured(t, q)
        v, rate = step.speed_m_s, step.steer_rate_rad_s
        q = q + 0.02 * np.array([v * math.cos(q[2]), v * math.sin(q[2]),
                                 v * math.tan(q[3]) / 0.8, rate])
        speeds.append(v)
    assert loop.catching_up
    assert max(speeds) <= 1.2 * SPEED_M_S + 1e-9
    assert max(speeds) > 1.1 * SPEED_M_S       # it does catch up, at the bounded ratio


# -- nodes ------------------------------------------------------------------------------------
def _truth_recorder(probe):
    truth = []
    probe.node.create_subscription(Odometry, 'ground_truth/odom', truth.append, RELIABLE_QOS)
    return truth


def test_volatile_and_latched_publishers_each_path_once(ros_context, executor):
    probe = Probe(ros_context, executor)
    volatile = probe.node.create_publisher(Path, 'reference_path', PATH_QOS_VOLATILE)
    latched = probe.node.create_publisher(Path, 'reference_path', PATH_QOS_LATCHED)
    first = message(planner_arrays(0.0, 0.0, math.pi / 2))
    latched.publish(first)                      # latched before the controller exists
    sim, controller = make_loop(ros_context, executor)
    assert spin_until(executor, lambda: controller.path is not None, 10.0)
    assert spin_until(executor, lambda: volatile.get_subscription_count() >= 1, 10.0)
    assert controller.path_counts['taken'] == 1
    latched.publish(first)                     # the same message again: not a second path
    second = message(planner_arrays(0.0, 1.0, math.pi / 2), stamp_s=1.0)
    volatile.publish(second)                   # Nav2's /plan QoS
    assert spin_until(executor, lambda: controller.path_counts['taken'] == 2, 10.0)
    assert spin_until(executor, lambda: controller.path_counts['duplicates'] >= 1, 5.0)
    assert controller.path_counts['replans'] == 1
    assert controller.path.geometry.eval(0.0)[1] == pytest.approx(1.0)


def test_path_in_another_frame_is_refused_without_tf2(ros_context, executor):
    probe = Probe(ros_context, executor)
    sim, controller = make_loop(ros_context, executor)
    if controller._tf_buffer is not None:
        pytest.skip('tf2_ros is installed: the path would be transformed')
    probe.path_pub.publish(message(planner_arrays(0.0, 0.0, math.pi / 2), frame='map'))
    assert spin_until(executor, lambda: controller.path_counts['refused'] == 1, 10.0)
    assert spin_until(executor, lambda: STATUS_PATH_FRAME in probe.status and
                      len(probe.cmd) > 20, 20.0)
    assert controller.path is None
    assert all(c.linear.x == 0.0 for c in probe.cmd)
    assert sim.sim.state[1] == pytest.approx(0.0)
    assert 'tf2_ros is not installed' in controller.path_refusal
    assert "frame 'map'" in controller.loop.refusal[1]


class _FakeTransform:
    def __init__(self, x, y):
        from geometry_msgs.msg import TransformStamped
        self.msg = TransformStamped()
        self.msg.transform.translation.x, self.msg.transform.translation.y = x, y
        self.msg.transform.rotation.w = 1.0


class _FakeBuffer:
    """tf2_ros.Buffer's lookup_transform(target, source, time) for map -> odom."""

    offset = (2.0, 0.0)

    def lookup_transform(self, target, source, _time):
        assert (target, source) == ('odom', 'map')
        return _FakeTransform(*self.offset).msg


def test_path_in_another_frame_goes_through_tf(ros_context, executor):
    """Against tf2_ros's public API (a stand-in Buffer: tf2_ros is not installed here)."""
    probe = Probe(ros_context, executor)
    sim, controller = make_loop(ros_context, executor)
    controller._tf2, controller._tf_buffer = object(), _FakeBuffer()
    arrays = planner_arrays(-2.0, 0.0, math.pi / 2)   # in map: the robot's start in odom
    probe.path_pub.publish(message(arrays, frame='map'))
    assert spin_until(executor, lambda: controller.path is not None, 10.0)
    x, y, _, _ = controller.path.point_s(0.0)
    assert (x, y) == (pytest.approx(0.0), pytest.approx(0.0))
    _FakeBuffer.offset = (2.5, 0.0)       # map -> odom moved: the path follows
    try:
        controller._check_transform()
        assert spin_until(executor, lambda: controller.path.point_s(0.0)[0] ==
                          pytest.approx(0.5), 10.0)
    finally:
        _FakeBuffer.offset = (2.0, 0.0)


def _status_recorder(probe, sim):
    """(sim time [s], status) of every controller_status message (published on change)."""
    statuses = []
    probe.node.create_subscription(String, 'controller_status',
                                   lambda m: statuses.append((sim.sim.t_s, m.data)), RELIABLE_QOS)
    return statuses


def _back_and_forth(changes, within_s=2.0):
    """Status changes A -> B -> A within ``within_s`` [s] (the never-delayed ones left out)."""
    from adp_tracker.core.status_hold import IMMEDIATE_STATUSES

    return [changes[k - 2:k + 1] for k in range(2, len(changes))
            if changes[k][1] == changes[k - 2][1] and changes[k][0] - changes[k - 2][0] < within_s
            and not {changes[k][1], changes[k - 1][1]} & IMMEDIATE_STATUSES]


def _distance_to(arrays, x, y):
    return float(np.min(np.hypot(arrays['x_m'] - x, arrays['y_m'] - y)))


@pytest.mark.parametrize('pose_stamps,qos', [('zero', 'latched'), ('plan', 'volatile')])
def test_planner_path_at_30_s_is_driven_at_its_speed(ros_context, executor, pose_stamps, qos):
    probe = Probe(ros_context, executor, n_rows=5)
    truth = _truth_recorder(probe)
    pub = probe.path_pub if qos == 'latched' else probe.node.create_publisher(
        Path, 'reference_path', PATH_QOS_VOLATILE)
    sim, controller = make_loop(ros_context, executor)
    statuses = _status_recorder(probe, sim)
    assert spin_until(executor, lambda: controller.path is not None, 10.0)
    assert spin_until(executor, lambda: sim.sim.t_s >= PLAN_AT_S, timeout_s=120.0)
    x0, y0, th0, _ = sim.sim.state
    arrays = planner_arrays(x0, y0, th0)
    n_status, n_cmd = len(probe.status), len(probe.cmd)
    pub.publish(message(arrays, stamp_s=sim.sim.t_s, pose_stamps=pose_stamps))
    t_plan = sim.sim.t_s
    assert spin_until(executor, lambda: controller.path_counts['replans'] == 1, 20.0)
    # a planner-sized path is taken at the step it arrives (built in its callback): timed from
    # the publish, whatever the machine's load (a worker thread let lockstep run 6 s on)
    assert controller.loop.path.t_start_s - t_plan <= 0.1, (controller.loop.path.t_start_s,
                                                            t_plan)
    assert spin_until(executor, lambda: 'finished' in probe.status[n_status:] or
                      sim.sim.t_s > t_plan + 90.0, timeout_s=300.0)
    t_done = sim.sim.t_s
    assert spin_until(executor, lambda: sim.sim.t_s > t_done + 3.0, timeout_s=60.0)
    t = np.array([stamp_to_s(m.header.stamp) for m in truth])
    xy = np.array([(m.pose.pose.position.x, m.pose.pose.position.y) for m in truth])
    v = np.array([m.twist.twist.linear.x for m in truth])
    after = t >= t_plan + 6.0
    dist = np.array([_distance_to(arrays, x, y) for x, y in xy[after]])
    path = controller.loop.given_path
    s_line = [path.project(x, y).s_m for x, y in xy[after]]
    on_straight = np.array([(3.0 < s < 14.0) or (21.0 < s < 23.0) for s in s_line])
    print(f'planner case ({pose_stamps}, {qos}): speed on the straights '
          f'{v[after][on_straight].min():.3f}..{v[after][on_straight].max():.3f} m/s, '
          f'distance RMS {math.sqrt(np.mean(dist ** 2)) * 100:.2f} cm, '
          f'max {dist.max() * 100:.2f} cm, statuses {probe.status[n_status:]}')
    assert np.all(np.abs(v[after][on_straight] - SPEED_M_S) <= 0.05)
    assert math.sqrt(np.mean(dist ** 2)) <= 0.03 and dist.max() <= 0.12
    assert probe.status[n_status:].count('finished') == 1 and probe.status[-1] == 'finished'
    # joined without a jump: the speed command ramps at arrival_accel_m_s2 (0.25 m/s²)
    # per the stamps the commands answer (a loaded machine's probe may miss one: the change
    # over a gap is a rate over the gap, not a jump)
    window = zip(probe.stamps[n_cmd:n_cmd + 300], probe.cmd[n_cmd:n_cmd + 300], strict=True)
    answered = {ns * 1e-9: c.linear.x for ns, c in window}
    t_cmd = np.array(sorted(answered))
    speeds = np.array([answered[tk] for tk in t_cmd])
    assert t_cmd.size >= 200, t_cmd.size
    assert np.max(np.abs(np.diff(speeds)) / np.diff(t_cmd)) <= 0.25 * (1.0 + 1e-6)
    # reported once on /diagnostics
    values = controller._diagnostics()[0].values
    assert values['paths_replans'] == 1 and values['paths_taken'] == 2
    # no status flapping: was saturated / tracking every few steps, finished / tracking
    assert statuses and not _back_and_forth(statuses), statuses


def test_vineyard_scenario_completes_and_finished_is_stable(monkeypatch):
    """config/vineyard.yaml runs past its schedule's end (162.8 s): completed, finished once."""
    from adp_tracker.analysis.metrics import completion_metrics
    from adp_tracker.runs.batch import run_scenario
    from adp_tracker.runs.scenario import load_scenario

    statuses = record_loop_statuses(monkeypatch)
    scenario = load_scenario(['config/vineyard.yaml'])
    run = run_scenario(scenario)
    done = completion_metrics(run)
    assert done['completed'] and done['progress'] == pytest.approx(1.0, abs=1e-3)
    changes = [(t, s) for k, (t, s) in enumerate(statuses) if k == 0 or statuses[k - 1][1] != s]
    assert changes[-1][1] == 'finished' and [s for _, s in changes].count('finished') == 1
    assert statuses[-1][0] - changes[-1][0] >= 2.0      # and stays so (no flapping)


def test_a_stamped_path_that_arrives_late_is_caught_up_at_the_ratio(ros_context, executor):
    """A stamped path 7.5 m ahead of the robot: caught up at 1.2 × 0.5 m/s, not at 1 m/s.

    The vineyard stamped from t = 0 published at t = 15 s, as a controller restarted then
    sees it.
    """
    probe = Probe(ros_context, executor)
    sim, controller = make_loop(ros_context, executor)
    assert spin_until(executor, lambda: sim.sim.t_s >= 15.0, timeout_s=120.0)
    late = vineyard_path(VineyardConfig(n_rows=2, t_start_s=0.0))
    n_cmd = len(probe.cmd)
    probe.path_pub.publish(message(late.to_arrays(0.05), pose_stamps='given'))
    assert spin_until(executor, lambda: controller.path is not None, 10.0)
    assert spin_until(executor, lambda: sim.sim.t_s >= 35.0, timeout_s=120.0)
    speeds = [c.linear.x for c in probe.cmd[n_cmd:]]
    assert controller.loop.catching_up
    assert max(speeds) <= 1.2 * SPEED_M_S + 1e-9
    assert max(speeds) > 1.1 * SPEED_M_S


def test_batch_replan_is_joined_without_a_jump():
    """The planner case in the pure loop: the speed command ramps at 0.25 m/s² into it."""
    loop = _loop()
    assert loop.set_path(vineyard_path(VineyardConfig(n_rows=5))) == ''
    q, dt, log = np.array([-0.8, -1.2, 4 * math.pi / 9, 0.0]), 0.02, []
    for k in range(int(90.0 / dt)):
        t = k * dt
        if k == int(PLAN_AT_S / dt):
            loop.offer(t, *q[:3])
            plan = path_from_arrays(planner_arrays(*q[:3]))
            assert loop.set_path(plan, from_arrival=True) == '' and loop.n_paths == 2
        step = loop.step_measured(t, q)
        v, rate = step.speed_m_s, step.steer_rate_rad_s
        on_plan = plan.project(*q[:3]) if k >= int(PLAN_AT_S / dt) else None
        log.append((t, v, step.status, on_plan and on_plan.cross_track_m,
                    on_plan and on_plan.s_m))
        for _ in range(4):
            q = q + dt / 4 * np.array([v * math.cos(q[2]), v * math.sin(q[2]),
                                       v * math.tan(q[3]) / 0.8, rate])
    t = np.array([e[0] for e in log])
    v = np.array([e[1] for e in log])
    joining = (t >= PLAN_AT_S - 1.0) & (t < PLAN_AT_S + 6.0)
    assert np.max(np.abs(np.diff(v[joining]))) <= 0.25 * dt + 1e-9
    statuses = [e[2] for e in log if e[0] >= PLAN_AT_S]
    changes = [s for k, s in enumerate(statuses) if k == 0 or statuses[k - 1] != s]
    assert changes.count('finished') == 1 and statuses[-1] == 'finished'
    assert abs(plan.project(*q[:2]).s_m - plan.length_m) < 0.15
    # the planner case's targets in batch too (was: the plan driven at 1.0 m/s from t = 0,
    # 5-7 cm off on the straights, 27 cm in the turn)
    after = [e for e in log if e[0] >= PLAN_AT_S + 6.0 and e[3] is not None]
    dist = np.array([abs(e[3]) for e in after])
    assert math.sqrt(np.mean(dist ** 2)) <= 0.03 and dist.max() <= 0.12
    straight = [e[1] for e in after if 3.0 < e[4] < 14.0 or 21.0 < e[4] < 23.0]
    assert straight and all(abs(v - SPEED_M_S) <= 0.05 for v in straight)


@pytest.mark.parametrize('name', ['robust_adp', 'paper_adp', 'frozen_adp', 'pure_pursuit',
                                  'stanley', 'mpc', 'lqr_i', 'rpp'])
@pytest.mark.parametrize('mode', ['time', 'path'])
def test_every_controller_in_both_modes_on_a_late_schedule(name, mode):
    """The 2-row vineyard with the robot at its start 10 s (5 m) late."""
    from adp_tracker.controllers.config import CONTROLLERS
    assert name in CONTROLLERS and len(CONTROLLERS) == 8
    # the literal paper_adp (gains ~1e3, no feed-forward) needs a drive that follows its jumps
    limits = (command_limits(accel_max_m_s2=50.0) if name == 'paper_adp'
              else DEFAULT_COMMAND_LIMITS)
    loop = ControlLoop(make_controller(ControllerConfig(controller=name)), limits, JumpCheck(),
                       period_s=0.02, wheelbase_m=0.8, mode=mode)
    path = vineyard_path(VineyardConfig(n_rows=2))
    assert loop.set_path(path) == ''
    q, dt, speeds, along, statuses = np.array([0.0, 0.0, math.pi / 2, 0.0]), 0.02, [], [], []
    for k in range(int(60.0 / dt)):
        step = loop.step_measured(10.0 + k * dt, q)
        v, rate = step.speed_m_s, step.steer_rate_rad_s
        speeds.append(v)
        statuses.append(step.status)
        if step.output is not None:
            along.append(float(step.output.errors[5]))
        for _ in range(4):
            q = q + dt / 4 * np.array([v * math.cos(q[2]), v * math.sin(q[2]),
                                       v * math.tan(q[3]) / 0.8, rate])
    assert max(speeds) <= 1.2 * SPEED_M_S + 1e-9          # never a race
    s_end = path.project(q[0], q[1]).s_m
    if mode == 'path':
        assert min(along) >= -0.25 - 0.02                  # the reference waits for the robot
        assert loop.delay_s > 5.0
    else:
        assert min(along) < -4.0 and loop.delay_s == 0.0   # the clock runs ahead
    if name == 'paper_adp':     # the literal law, no feed-forward: it moves, then stops
        assert s_end > 5.0 and statuses[-1] == 'blocked'
    else:
        assert statuses[-1] == 'finished' and s_end > path.length_m - 0.15


def test_path_following_refuses_a_position_out_of_range_without_raising():
    loop = ControlLoop(make_controller(ControllerConfig()), DEFAULT_COMMAND_LIMITS, None,
                       period_s=0.02, wheelbase_m=0.8, mode='path')
    assert loop.set_path(vineyard_path(VineyardConfig(n_rows=1))) == ''
    step = loop.step(0.0, np.array([1e12, 0.0, 0.0, 0.0]))   # was: PathError out of step
    assert step.held and step.status == 'stale_odometry'
