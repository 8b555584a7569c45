"""The colcon install layout: what `ros2 run adp_tracker <exe>` looks up, via ament_index."""

import os
from pathlib import Path

import pytest

ament_index_python = pytest.importorskip('ament_index_python')
REPO = Path(__file__).resolve().parents[1]
EXECUTABLES = ('sim', 'reference', 'controller', 'recorder', 'analyze', 'demo', 'batch',
               'replay')


@pytest.fixture
def prefix(monkeypatch):
    install = REPO / 'install' / 'adp_tracker'
    if not (install / 'share' / 'adp_tracker' / 'package.xml').exists():
        pytest.fail('no colcon install: run `make build` (the README test command does)')
    monkeypatch.setenv('AMENT_PREFIX_PATH',
                       os.pathsep.join([str(install), os.environ.get('AMENT_PREFIX_PATH', '')]))
    return install


def test_ament_index_finds_the_package(prefix):
    from ament_index_python.packages import get_package_prefix, get_package_share_directory
    assert Path(get_package_prefix('adp_tracker')) == prefix
    share = Path(get_package_share_directory('adp_tracker'))
    assert (share / 'package.xml').is_file()
    for name in ('sim', 'reference', 'controller', 'recorder', 'vineyard', 'paper',
                 'headland', 'orchard'):
        assert (share / 'config' / f'{name}.yaml').is_file(), name
    # the example fields' waypoints sit next to the scenarios that name them
    assert (share / 'config' / 'headland_field.csv').is_file()
    # what `ros2 launch adp_tracker tracking.launch.py` looks up
    assert (share / 'launch' / 'tracking.launch.py').is_file()


@pytest.mark.parametrize('name', EXECUTABLES)
def test_executables_are_where_ros2_run_looks(prefix, name):
    # ros2 run searches <prefix>/lib/<package>/ for an executable file of that name
    from ament_index_python.packages import get_package_prefix
    exe = Path(get_package_prefix('adp_tracker')) / 'lib' / 'adp_tracker' / name
    assert exe.is_file() and os.access(exe, os.X_OK)
    assert 'python' in exe.read_text().splitlines()[0]


def test_installed_sim_starts_and_stops_on_sigint(prefix, tmp_path):
    """The console script runs in the environment `source install/setup.bash` gives."""
    import select
    import signal
    import subprocess
    import time

    site = next((prefix / 'lib').glob('python3*/site-packages'))
    env = dict(os.environ, PYTHONPATH=str(site), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=str(90 + os.getpid() % 10))
    proc = subprocess.Popen([str(prefix / 'lib' / 'adp_tracker' / 'sim')], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        seen, deadline = '', time.monotonic() + 20.0
        while 'odometry' not in seen and time.monotonic() < deadline:
            ready, _, _ = select.select([proc.stdout], [], [], 0.5)
            if ready:
                seen += proc.stdout.readline()
        assert 'odometry' in seen, seen
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=20.0)
        # what the process printed after its start line: a traceback says why it failed
        assert code == 0, (code, seen + proc.stdout.read())
    finally:
        proc.kill()
