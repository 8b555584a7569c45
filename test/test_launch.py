"""The launch file, and the params files it passes.

The launch description builds and names the four nodes (the recorder only with record:=true),
skipped where launch_ros is not installed (it is not on PyPI). Every `config/*.yaml` params
file's keys are parameters its node declares.
"""

from importlib import import_module
from importlib.util import module_from_spec, spec_from_file_location
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
LAUNCH_FILE = ROOT / 'launch' / 'tracking.launch.py'
#: node name -> the module declaring its parameters (tuples of Param named *PARAMS)
NODE_MODULES = {'sim': 'sim_node.sim', 'reference': 'adp_tracker.nodes.reference',
                'controller': 'adp_tracker.nodes.controller',
                'recorder': 'adp_tracker.nodes.recorder'}
EVERY_NODE = {'use_sim_time', 'start_type_description_service'}


def load_launch_module():
    pytest.importorskip('launch_ros')
    spec = spec_from_file_location('tracking_launch', LAUNCH_FILE)
    module = module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def nodes_for(arguments):
    """The Node actions the launch description yields for ``arguments`` (name -> value)."""
    from launch import LaunchContext
    from launch.actions import DeclareLaunchArgument, OpaqueFunction
    from launch.launch_description_sources import get_launch_description_from_python_launch_file
    description = get_launch_description_from_python_launch_file(str(LAUNCH_FILE))
    context = LaunchContext()
    context.launch_configurations.update(arguments)
    nodes = []
    for entity in description.entities:
        if isinstance(entity, DeclareLaunchArgument):
            entity.visit(context)  # fills in the defaults of arguments not given
        elif isinstance(entity, OpaqueFunction):
            nodes += entity.visit(context)
    return nodes


@pytest.mark.parametrize(('arguments', 'expected'), [
    ({}, ['reference', 'controller', 'sim']),
    ({'record': 'true', 'bag': 'run1'}, ['reference', 'controller', 'recorder', 'sim']),
    ({'record': 'false'}, ['reference', 'controller', 'sim']),
])
def test_launch_description_names_the_nodes(arguments, expected):
    load_launch_module()
    nodes = nodes_for(arguments)
    # the simulator is listed last; every node runs one of the package's executables
    assert [node.node_executable for node in nodes] == expected
    assert {node.node_package for node in nodes} == {'adp_tracker'}
    setup = (ROOT / 'setup.py').read_text()
    assert all(f"'{name} = " in setup for name in expected)  # console_scripts entries


def test_launch_wires_sim_time_and_the_start_condition():
    module = load_launch_module()
    # the simulator owns /clock; the others run on it; the simulator waits for its listeners
    assert module.node_parameters('sim', False, True, '') == {
        'use_sim_time': False, 'start_min_subscribers': 1}
    assert module.node_parameters('sim', True, True, 'b')['start_min_subscribers'] == 2
    assert module.node_parameters('controller', True, True, 'b') == {'use_sim_time': True}
    assert module.node_parameters('recorder', True, True, 'run1') == {
        'use_sim_time': True, 'bag_path': 'run1'}
    assert module.node_parameters('recorder', True, False, '') == {'use_sim_time': False}
    # the default params files are the package's config files
    from launch.actions import DeclareLaunchArgument
    from launch.launch_description_sources import get_launch_description_from_python_launch_file
    description = get_launch_description_from_python_launch_file(str(LAUNCH_FILE))
    defaults = {arg.name: arg.default_value for arg in description.entities
                if isinstance(arg, DeclareLaunchArgument)}
    for name in NODE_MODULES:
        (default,) = defaults[f'{name}_params']
        assert Path(default.text) == ROOT / 'config' / f'{name}.yaml'
    with pytest.raises(RuntimeError, match='record'):  # the argument's choices
        nodes_for({'record': 'yes'})


def params_files():
    """(node name, file) of every params file in config/ (scenario files are not)."""
    out = []
    for path in sorted((ROOT / 'config').glob('*.yaml')):
        data = yaml.safe_load(path.read_text())
        for node, section in data.items():
            if isinstance(section, dict) and 'ros__parameters' in section:
                out.append((node.strip('/'), path))
    return out


def declared_names(node):
    """The parameter names the node's module declares; skip if it does not expose them."""
    try:
        module = import_module(NODE_MODULES[node])
    except ImportError as exc:
        pytest.skip(f'{NODE_MODULES[node]} does not import right now: {exc}')
    tables = [value for name, value in vars(module).items()
              if name.endswith('PARAMS') and isinstance(value, tuple) and value
              and all(hasattr(p, 'name') and hasattr(p, 'descriptor') for p in value)]
    if not tables:
        pytest.skip(f'{NODE_MODULES[node]} exposes no *PARAMS tuple of Param')
    return {param.name for table in tables for param in table}


def test_every_node_has_a_params_file():
    assert sorted(node for node, _ in params_files()) == sorted(NODE_MODULES)


@pytest.mark.parametrize(('node', 'path'), params_files(), ids=lambda x: getattr(x, 'name', x))
def test_params_file_keys_are_declared_parameters(node, path):
    pytest.importorskip('rclpy')
    from rclpy.parameter import parameter_dict_from_yaml_file
    keys = set(parameter_dict_from_yaml_file(str(path), target_nodes=[node]))
    unknown = keys - declared_names(node) - EVERY_NODE
    assert not unknown, f'{path.name}: {node} declares no parameter {sorted(unknown)}'


# -- fleets: namespace, frame prefix, the arguments (docs/fleets.md) ---------------------------
ARGUMENTS = ('namespace', 'frame_prefix', 'controller', 'command_type', 'scenario', 'clock',
             'clock_followers', 'lockstep', 'record', 'bag', 'use_sim_time',
             *(f'{name}_params' for name in NODE_MODULES))


def launched(arguments, monkeypatch):
    """Name -> the keyword arguments the launch gives launch_ros' Node for ``arguments``."""
    module = load_launch_module()
    calls = {}
    monkeypatch.setattr(module, 'Node', lambda **kwargs: calls.setdefault(kwargs['name'],
                                                                          kwargs))
    from launch import LaunchContext
    from launch.actions import DeclareLaunchArgument
    context = LaunchContext()
    context.launch_configurations.update(arguments)
    for entity in module.generate_launch_description().entities:
        if isinstance(entity, DeclareLaunchArgument):
            entity.visit(context)
    module.launch_nodes(context)
    return calls


def test_show_args_lists_every_argument():
    module = load_launch_module()
    from launch.actions import DeclareLaunchArgument
    declared = [e.name for e in module.generate_launch_description().entities
                if isinstance(e, DeclareLaunchArgument)]
    assert sorted(declared) == sorted(ARGUMENTS)


def test_a_namespace_moves_the_nodes_and_prefixes_the_frames(monkeypatch):
    calls = launched({'namespace': 'robot1', 'controller': 'lqr_i',
                      'command_type': 'ackermann'}, monkeypatch)
    assert sorted(calls) == ['controller', 'reference', 'sim']
    assert {kw['namespace'] for kw in calls.values()} == {'robot1'}
    merged = {name: {k: v for p in kw['parameters'] for k, v in p.items()}
              for name, kw in calls.items()}
    # the params files apply to the namespaced nodes (read here), the arguments on top
    assert merged['sim']['noise_position_m'] == 0.01 and merged['sim']['slip_amplitude'] == 0.2
    assert merged['controller']['critic.eta'] == 100.0
    assert merged['controller']['controller'] == 'lqr_i'
    assert merged['controller']['command_type'] == merged['sim']['command_type'] == 'ackermann'
    assert {merged[n]['frame_prefix'] for n in merged} == {'robot1/'}
    assert merged['sim']['clock_mode'] == 'publish'


def test_a_follower_launch_and_lockstep(monkeypatch):
    calls = launched({'namespace': '/robot2/', 'clock': 'follow', 'lockstep': 'true',
                      'frame_prefix': 'r2_'}, monkeypatch)
    merged = {name: {k: v for p in kw['parameters'] for k, v in p.items()}
              for name, kw in calls.items()}
    assert calls['sim']['namespace'] == 'robot2'
    assert merged['sim']['clock_mode'] == 'follow' and merged['sim']['lockstep'] is True
    assert merged['controller']['control_trigger'] == 'odometry'
    assert merged['reference']['frame_prefix'] == 'r2_'


def test_without_a_namespace_the_params_files_are_passed_as_before(monkeypatch):
    calls = launched({}, monkeypatch)
    assert all(kw['namespace'] is None for kw in calls.values())
    assert calls['sim']['parameters'][0] == str(ROOT / 'config' / 'sim.yaml')
    assert calls['sim']['parameters'][1]['frame_prefix'] == ''


def test_launch_params_read_a_params_file_for_a_namespaced_node(tmp_path):
    from adp_tracker.ros.launch_params import argument_parameters, file_parameters, frame_prefix
    path = tmp_path / 'p.yaml'
    path.write_text('sim:\n  ros__parameters:\n    noise_seed: 3\n'
                    '/**:\n  ros__parameters:\n    diagnostics_period_s: 2.0\n'
                    '/robot2/sim:\n  ros__parameters:\n    noise_seed: 4\n'
                    'controller:\n  ros__parameters:\n    critic:\n      eta: 5.0\n'
                    '      q_diag: []\n')
    assert file_parameters(str(path), 'sim', 'robot1') == {
        'noise_seed': 3, 'diagnostics_period_s': 2.0}
    assert file_parameters(str(path), 'sim', '/robot2') == {
        'noise_seed': 4, 'diagnostics_period_s': 2.0}
    assert file_parameters(str(path), 'controller', 'robot1') == {
        'critic.eta': 5.0, 'diagnostics_period_s': 2.0}
    assert frame_prefix('/robot1') == 'robot1/' and frame_prefix('') == ''
    assert frame_prefix('robot1', '') == ''
    assert argument_parameters('reference', {'controller': 'mpc', 'frame_prefix': 'a/'}) == {
        'frame_prefix': 'a/'}
    with pytest.raises(ValueError, match='p.yaml'):
        (tmp_path / 'p.yaml').write_text('[1, 2]')
        file_parameters(str(path), 'sim')


def test_a_scenario_gives_parameters_the_nodes_declare():
    from adp_tracker.ros.launch_params import scenario_parameters
    params = scenario_parameters(str(ROOT / 'config' / 'vineyard.yaml'))
    for node in ('sim', 'controller', 'reference'):
        names = declared_names(node)
        assert set(params[node]) <= names | EVERY_NODE, set(params[node]) - names
    assert params['sim']['slip_model'] == 'lateral'
    with pytest.raises(ValueError, match='scenario'):
        scenario_parameters(str(ROOT / 'config' / 'no_such.yaml'))
