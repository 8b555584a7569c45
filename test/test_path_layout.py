"""The layout of adp_tracker.path: small ROS-free modules, one wrap_angle, one stamp rule."""

from __future__ import annotations

import importlib
from pathlib import Path
import pkgutil
import subprocess
import sys

import pytest

import adp_tracker.core.angles
import adp_tracker.path
import adp_tracker.ros.msgconv

PACKAGE_DIR = Path(adp_tracker.path.__file__).resolve().parent
MODULES = ['adp_tracker.path'] + [f'adp_tracker.path.{m.name}'
                                  for m in pkgutil.iter_modules([str(PACKAGE_DIR)])]


def test_path_is_a_package_of_several_modules():
    assert PACKAGE_DIR.name == 'path' and (PACKAGE_DIR / '__init__.py').is_file()
    assert len(MODULES) >= 6


@pytest.mark.parametrize('name', MODULES)
def test_every_module_is_small_and_declares_its_public_names(name):
    module = importlib.import_module(name)
    assert len(Path(module.__file__).read_text().splitlines()) <= 450
    assert module.__all__, name
    for public in module.__all__:
        assert hasattr(module, public), f'{name}.{public}'


def test_the_public_api_is_reexported():
    for public in ('PathError', 'ReferencePath', 'ReferenceSample', 'Projection',
                   'VineyardConfig', 'vineyard_path', 'path_from_arrays', 'path_is_stamped',
                   'load_waypoints', 'check_feasible', 'tracking_errors'):
        assert public in adp_tracker.path.__all__


def test_one_wrap_angle_and_one_stamp_rule():
    # the re-export is for compatibility only and may go; if present it is the same function
    wrap = adp_tracker.core.angles.wrap_angle
    assert getattr(adp_tracker.path, 'wrap_angle', wrap) is wrap
    for name in MODULES:
        module = importlib.import_module(name)
        assert getattr(module, 'wrap_angle', wrap) is wrap, name
    assert not hasattr(adp_tracker.ros.msgconv, 'path_is_stamped')


def test_importing_the_path_package_loads_no_ros():
    code = ('import sys, adp_tracker.path; '
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'nav_msgs', 'geometry_msgs', 'rosbags', 'scipy')))")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True, cwd=PACKAGE_DIR.parents[1])
    assert out.stdout.strip() == '[]'
