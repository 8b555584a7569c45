"""Two namespaced robots in one ROS domain, each in its own processes (docs/fleets.md).

Each robot is a reference, a controller and a simulator started as separate processes
(``python -m`` with ``--ros-args -r __ns:=/robotN``: no launch, no ros2 CLI needed); robot 2's
simulator follows robot 1's /clock (``clock_mode follow``). Measured from a probe in the same
domain: each robot's ground truth stays within 3 cm (RMS; a U-turn's entry may reach ~3.5
cm) of its own path once it has joined it,
neither controller leaves tracking for stale odometry or a block, the graph shows exactly one
/clock publisher, and the frames and diagnostics carry the robot's prefix. Once in real time,
once in lockstep as fast as possible (the fleet protocol of sim_node/clock_follow.py). The
same through `ros2 launch` is in :func:`test_two_launches_side_by_side` (skipped without
launch_ros and the ros2 CLI).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
import math
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from adp_tracker.analysis.track_errors import polyline_distances_m  # noqa: E402
from adp_tracker.ros.msgconv import stamp_to_s  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
ROBOTS = ('robot1', 'robot2')
#: sim time each run covers [s] (the first row and U-turn), the distance to its path a
#: tracking robot keeps (RMS after joining) [m], the largest excursion allowed (a U-turn's
#: entry, without slip ~3.2 cm for robust_adp alone) [m] and how long the robot must stay
#: within MAX_DISTANCE_M to have joined [s]
END_S = 30.0
MAX_DISTANCE_M = 0.03
MAX_EXCURSION_M = 0.06
JOIN_HOLD_S = 2.0
#: statuses a robot must never show once it tracks (what the other robot's clock caused)
BAD_STATUSES = {'stale_odometry', 'blocked', 'odometry_jump'}
DRIVING_STATUSES = {'tracking', 'saturated', 'clipped'}


def _domain() -> int:
    return 1 + (int(os.environ.get('ROS_DOMAIN_ID', '47')) + 11 * os.getpid()) % 100


def _env(domain: int) -> dict[str, str]:
    path = os.pathsep.join(p for p in (str(REPO), os.environ.get('PYTHONPATH', '')) if p)
    return dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                ROS_DOMAIN_ID=str(domain), PYTHONPATH=path, PYTHONUNBUFFERED='1')


def robot_commands(robot: str, owner: bool, lockstep: bool) -> list[list[str]]:
    """The three processes of ``robot``: ``python -m <module> --ros-args -r __ns:=...``."""
    prefix = f'{robot}/'
    sim = ['slip_model:=none', 'start_min_subscribers:=1', f'frame_prefix:={prefix}',
           f'clock_mode:={"publish" if owner else "follow"}',
           f'clock_followers:={1 if owner else 0}', f'duration_s:={END_S + 1.0}']
    controller = ['use_sim_time:=true', f'frame_prefix:={prefix}']
    if lockstep:  # started by the test once both controllers have their path
        sim += ['lockstep:=true', 'real_time_factor:=0.0', 'lockstep_timeout_s:=2.0',
                'autostart:=false']
        controller += ['control_trigger:=odometry']
    reference = ['use_sim_time:=true', f'frame_prefix:={prefix}']
    out = []
    for module, params in (('adp_tracker.nodes.reference', reference),
                           ('adp_tracker.nodes.controller', controller),
                           ('sim_node.sim', sim)):
        args = [sys.executable, '-m', module, '--ros-args', '-r', f'__ns:=/{robot}']
        for param in params:
            args += ['-p', param]
        out.append(args)
    return out


class Processes:
    """Started in their own session each; SIGINT to the group on exit, then kill."""

    def __init__(self, log_dir: Path, domain: int) -> None:
        self.log_dir, self.domain = log_dir, domain
        self.procs: list[subprocess.Popen[bytes]] = []

    def start(self, args: Sequence[str], name: str) -> None:
        log = open(self.log_dir / f'{name}.log', 'wb')  # noqa: SIM115 - closed with the process
        self.procs.append(subprocess.Popen(list(args), env=_env(self.domain), stdout=log,
                                           stderr=subprocess.STDOUT, start_new_session=True))
        log.close()

    def logs(self) -> str:
        return '\n'.join(f'--- {p.name}\n{p.read_text()[-3000:]}'
                         for p in sorted(self.log_dir.glob('*.log')))

    def stop(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
        for proc in self.procs:
            try:
                proc.wait(timeout=20.0)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()


class FleetProbe:
    """Ground truth, path, statuses and diagnostics of every robot, and the /clock graph."""

    def __init__(self, domain: int) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from nav_msgs.msg import Path as PathMsg
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String

        # deep queues: a probe slower than a lockstep run as fast as possible loses nothing
        deep = QoSProfile(depth=20000, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)

        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node('fleet_probe', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.truth = {r: [] for r in ROBOTS}     # (t, x, y)
        self.frames = {r: set() for r in ROBOTS}  # odometry frame ids
        self.paths: dict[str, np.ndarray] = {}
        self.statuses = {r: [] for r in ROBOTS}
        self.diagnostics: dict[str, dict[str, str]] = {}
        for robot in ROBOTS:
            self.node.create_subscription(Odometry, f'/{robot}/ground_truth/odom',
                                          self._truth(robot), deep)
            self.node.create_subscription(PathMsg, f'/{robot}/reference_path',
                                          self._path(robot), latched)
            self.node.create_subscription(String, f'/{robot}/controller_status',
                                          self._status(robot), latched)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._diag, 50)

    def _truth(self, robot: str):
        def callback(msg) -> None:
            p = msg.pose.pose.position
            self.truth[robot].append((stamp_to_s(msg.header.stamp), p.x, p.y))
            self.frames[robot].add(msg.header.frame_id)
        return callback

    def _path(self, robot: str):
        def callback(msg) -> None:
            self.paths[robot] = np.array([(p.pose.position.x, p.pose.position.y)
                                          for p in msg.poses])
            self.frames[robot].add(msg.header.frame_id)
        return callback

    def _status(self, robot: str):
        def callback(msg) -> None:
            self.statuses[robot].append(msg.data)
        return callback

    def _diag(self, msg) -> None:
        for status in msg.status:
            self.diagnostics[status.name] = {kv.key: kv.value for kv in status.values}

    def spin_until(self, predicate, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.05)
        return True

    def start_once_both_have_paths(self) -> None:
        """Lockstep: start the simulators (follower first) once both controllers track a path.

        Each robot then starts its path at the same step, so the two trajectories of one
        configuration are the same (a path arriving later would delay one robot).
        """
        from std_srvs.srv import Trigger
        have = self.spin_until(lambda: all(self.diagnostics.get(
            f'{r}/controller: controller', {}).get('has_path') == 'true' for r in ROBOTS), 60.0)
        assert have, sorted(self.diagnostics)
        for robot in reversed(ROBOTS):
            client = self.node.create_client(Trigger, f'/{robot}/sim/start')
            assert client.wait_for_service(timeout_sec=30.0)
            future = client.call_async(Trigger.Request())
            assert self.spin_until(future.done, 30.0) and future.result().success

    def sim_time(self, robot: str) -> float:
        return self.truth[robot][-1][0] if self.truth[robot] else -math.inf

    def close(self) -> None:
        self.executor.remove_node(self.node)
        self.node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


def tracking_figures(probe: FleetProbe, robot: str) -> tuple[float, float, float]:
    """(join time [s], RMS and max distance to the path after it [m]).

    Joined: from the first sample after which the robot stays within 3 cm for
    ``JOIN_HOLD_S`` (crossing the path on the approach is not joining it).
    """
    truth = np.array(probe.truth[robot])
    t, dist = truth[:, 0], polyline_distances_m(probe.paths[robot], truth[:, 1:])
    outside_t = t[dist > MAX_DISTANCE_M]
    for i in range(len(t)):
        later = outside_t[outside_t >= t[i]]
        if dist[i] <= MAX_DISTANCE_M and (later.size == 0 or later[0] > t[i] + JOIN_HOLD_S):
            after = dist[i:]
            return float(t[i]), float(np.sqrt(np.mean(after ** 2))), float(np.max(after))
    raise AssertionError(f'{robot} never stayed within {MAX_DISTANCE_M} m of its path for '
                         f'{JOIN_HOLD_S} s: distances {np.round(dist[::50], 3)}')


@pytest.fixture
def fleet(tmp_path) -> Iterator[tuple[Processes, FleetProbe]]:
    domain = _domain()
    procs = Processes(tmp_path, domain)
    probe = FleetProbe(domain)
    try:
        yield procs, probe
    finally:
        procs.stop()
        probe.close()


def _run_and_check(procs: Processes, probe: FleetProbe, timeout_s: float) -> None:
    done = probe.spin_until(lambda: all(probe.sim_time(r) >= END_S for r in ROBOTS)
                            and len(probe.paths) == 2, timeout_s)
    assert done, (f'sim times {[probe.sim_time(r) for r in ROBOTS]}, paths '
                  f'{sorted(probe.paths)}\n{procs.logs()}')
    # the graph: one /clock publisher (robot 1's simulator), though both simulators run
    graph = probe.spin_until(lambda: all(
        probe.node.count_publishers(f'/{r}/odom') == 1 for r in ROBOTS), 30.0)
    assert graph
    clock = probe.node.get_publishers_info_by_topic('/clock')
    assert [(i.node_namespace, i.node_name) for i in clock] == [('/robot1', 'sim')]
    for robot in ROBOTS:
        joined_s, rms_m, worst_m = tracking_figures(probe, robot)
        print(f'{robot}: joined at {joined_s:.2f} s; distance to its path after: RMS '
              f'{rms_m * 100:.2f} cm, max {worst_m * 100:.2f} cm')
        assert rms_m <= MAX_DISTANCE_M and worst_m <= MAX_EXCURSION_M, \
            (robot, joined_s, rms_m, worst_m)
        statuses = probe.statuses[robot]
        # from the first driving status on (the reported status is held 2 s and shows the
        # most significant of them: a robot may report clipped or saturated, never tracking)
        first = next((i for i, st in enumerate(statuses) if st in DRIVING_STATUSES), None)
        after = [] if first is None else statuses[first:]
        assert after and not BAD_STATUSES & set(after), (robot, statuses)
        # the frames carry the prefix; the diagnostics the namespace
        assert probe.frames[robot] == {f'{robot}/odom'}
    assert probe.spin_until(lambda: {f'{r}/{n}' for r in ROBOTS for n in (
        'sim: simulator', 'controller: controller')} <= set(probe.diagnostics), 10.0), \
        sorted(probe.diagnostics)
    for robot in ROBOTS:
        assert probe.diagnostics[f'{robot}/controller: controller'][
            'wrong_frame_messages'] == '0'
    assert probe.diagnostics['robot2/sim: simulator']['clock_mode'] == 'follow'


def test_two_namespaced_robots_share_one_clock_in_real_time(fleet):
    procs, probe = fleet
    for robot in ROBOTS:
        for i, args in enumerate(robot_commands(robot, robot == 'robot1', lockstep=False)):
            procs.start(args, f'{robot}_{i}')
    _run_and_check(procs, probe, timeout_s=END_S + 120.0)


def test_two_namespaced_robots_in_lockstep(fleet):
    procs, probe = fleet
    for robot in ROBOTS:
        for i, args in enumerate(robot_commands(robot, robot == 'robot1', lockstep=True)):
            procs.start(args, f'{robot}_{i}')
    probe.start_once_both_have_paths()
    _run_and_check(procs, probe, timeout_s=300.0)
    # the follower answered every state: never stepped without its own command
    assert probe.spin_until(lambda: 'robot2/sim: simulator' in probe.diagnostics, 10.0)
    follower = probe.diagnostics['robot2/sim: simulator']
    assert follower['clock_catch_ups'] == '0' and follower['clock_jumps'] == '0', follower
    # the two robots run the same configuration: in lockstep, the same trajectory, stamp for
    # stamp (a state stepped without its command, or twice, would part them)
    one, two = (dict((round(t, 6), (x, y)) for t, x, y in probe.truth[r]) for r in ROBOTS)
    common = sorted(set(one) & set(two))
    assert len(common) >= END_S * 50 * 0.9
    np.testing.assert_allclose([one[t] for t in common], [two[t] for t in common], atol=1e-9)


def test_two_launches_side_by_side(fleet):
    """The same with `ros2 launch adp_tracker tracking.launch.py namespace:=robotN`."""
    pytest.importorskip('launch_ros')
    ros2 = shutil.which('ros2')
    if ros2 is None:
        pytest.skip('the ros2 CLI is not installed')
    procs, probe = fleet
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )
        get_package_share_directory('adp_tracker')
    except (ImportError, PackageNotFoundError):
        pytest.skip('adp_tracker is not installed where ros2 launch looks (make build)')
    common = ['sim_params:=' + str(_sim_params(procs.log_dir))]
    procs.start([ros2, 'launch', 'adp_tracker', 'tracking.launch.py', 'namespace:=robot1',
                 'clock_followers:=1', *common], 'launch_robot1')
    procs.start([ros2, 'launch', 'adp_tracker', 'tracking.launch.py', 'namespace:=robot2',
                 'clock:=follow', *common], 'launch_robot2')
    _run_and_check(procs, probe, timeout_s=END_S + 150.0)


def _sim_params(directory: Path) -> Path:
    """config/sim.yaml without the slip (the fleet, not slip rejection, is under test)."""
    text = (REPO / 'config' / 'sim.yaml').read_text()
    assert '    slip_model: lateral' in text
    path = directory / 'sim_no_slip.yaml'
    path.write_text(text.replace('    slip_model: lateral', '    slip_model: none'))
    return path
