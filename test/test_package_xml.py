"""package.xml declares exactly what the package imports (so `rosdep install` is enough).

The imports of adp_tracker/, sim_node/ and launch/ are collected with ast (top-level package
of every import statement, plus the modules named to optional_import/require/import_module
and 'pkg.msg' strings), mapped to rosdep keys, and compared with the exec_depends both ways.
"""

import ast
from pathlib import Path
import re
import sys
import xml.etree.ElementTree as ET

ROOT = Path(__file__).resolve().parent.parent
SOURCES = ('adp_tracker', 'sim_node', 'launch')
OWN = {'adp_tracker', 'sim_node'}
#: import name -> rosdep key, where they differ (ROS packages are their own key)
ROSDEP_KEYS = {'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
               'matplotlib': 'python3-matplotlib', 'tqdm': 'python3-tqdm'}
#: no rosdep key: installed with pip (requirements.txt), documented in package.xml
PIP_ONLY = {'rosbags', 'mcap', 'mcap_ros2', 'dask', 'osqp'}
#: ROS packages not on PyPI: imported where available (adp_tracker.ros.optional)
OPTIONAL = {'tf2_msgs', 'tf2_ros', 'ackermann_msgs', 'launch', 'launch_ros'}
#: on PyPI, but installed with rclpy (no line of their own in requirements.txt)
WITH_RCLPY = {'builtin_interfaces', 'rcl_interfaces', 'ament_index_python'}
#: 'pkg.msg' (a module name) or 'pkg/msg/Type' (a type name the code imports by name)
_NAMED_MODULE = re.compile(r'^([a-z][a-z0-9_]*)(?:\.(?:msg|srv|action)|/(?:msg|srv|action)/\w+)$')
_IMPORTERS = {'optional_import', 'require', 'import_module'}


def imported_packages():
    """Top-level names the package's sources import -> the files importing them."""
    found: dict[str, set[str]] = {}
    for folder in SOURCES:
        for path in sorted((ROOT / folder).rglob('*.py')):
            rel = str(path.relative_to(ROOT))
            for node in ast.walk(ast.parse(path.read_text(), rel)):
                names = []
                if isinstance(node, ast.Import):
                    names = [alias.name for alias in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                elif (isinstance(node, ast.Call) and node.args
                      and getattr(node.func, 'id', getattr(node.func, 'attr', None))
                      in _IMPORTERS and isinstance(node.args[0], ast.Constant)
                      and isinstance(node.args[0].value, str)):
                    names = [node.args[0].value]
                elif isinstance(node, ast.Constant) and isinstance(node.value, str):
                    match = _NAMED_MODULE.match(node.value)
                    names = [match.group(1)] if match else []
                for name in names:
                    found.setdefault(name.split('.')[0], set()).add(rel)
    return {name: files for name, files in found.items()
            if name not in sys.stdlib_module_names and name not in OWN}


def package_xml():
    parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
    return ET.parse(ROOT / 'package.xml', parser).getroot()


def test_exec_depends_are_the_imports():
    files_of: dict[str, set[str]] = {}  # rosdep key -> the files importing it
    for name, files in imported_packages().items():
        if name not in PIP_ONLY:
            files_of.setdefault(ROSDEP_KEYS.get(name, name), set()).update(files)
    needed = set(files_of)
    declared = {dep.text.strip() for dep in package_xml().iter('exec_depend')}
    missing = {key: sorted(files_of[key]) for key in needed - declared}
    assert not missing, f'imported but not in package.xml: {missing}'
    assert not declared - needed, f'in package.xml but never imported: {declared - needed}'


def test_pip_only_dependencies_are_documented_and_pinned():
    imports = imported_packages()
    comments = ' '.join(c.text for c in package_xml().iter(ET.Comment))
    pins = {name.split('[')[0]: version for name, version in (
        line.split('==') for line in (ROOT / 'requirements.txt').read_text().split()
        if '==' in line)}
    for name in sorted(PIP_ONLY & set(imports)):
        assert f'{name}==' in comments, f'package.xml does not document pip install {name}'
        assert name in pins, f'requirements.txt does not pin {name}'
        assert f'{name}=={pins[name]}' in comments, f'{name}: package.xml and requirements.txt'
    # the ROS packages on PyPI are pinned as ros-jazzy-* wheels
    for name in sorted(set(imports) - PIP_ONLY - OPTIONAL - WITH_RCLPY - set(ROSDEP_KEYS)):
        wheel = 'ros-jazzy-' + name.replace('_', '-')
        assert wheel in pins, f'requirements.txt: {wheel}'


def test_the_collector_sees_lazy_and_optional_imports():
    imports = imported_packages()
    # a lazy import inside a function, and the ones through adp_tracker.ros.optional
    assert 'rclpy' in imports and 'tf2_msgs' in imports and 'ackermann_msgs' in imports
    assert 'launch_ros' in imports and 'launch/tracking.launch.py' in imports['launch_ros']
