"""The parameters `launch/tracking.launch.py` gives each node (ROS-free, testable without launch).

A params file's section for a node is found by its key (``sim``, ``/sim``, ``/**``,
``/**/sim``, ``/<namespace>/sim``: as rcl matches them) and flattened to dotted names, so a
namespaced node gets it too (rcl matches a key ``sim:`` only to the node ``/sim``, never to
``/robot1/sim``). A scenario file (``config/vineyard.yaml``) gives the sim, controller and
reference their parameters as the demo does (:func:`scenario_parameters`). The launch
arguments then set what they name (:func:`argument_parameters`).
"""

from __future__ import annotations

from collections.abc import Mapping
import re
from typing import Any

import yaml

__all__ = ['argument_parameters', 'file_parameters', 'frame_prefix', 'scenario_parameters']


def _key_matches(key: str, node_fqn: str) -> bool:
    key = key if key.startswith('/') else '/' + key
    pattern = re.escape(key).replace(r'/\*\*', '(?:/[^/]+)*').replace(r'\*', '[^/]+')
    return re.fullmatch(pattern, node_fqn) is not None


def _flatten(mapping: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        if isinstance(value, Mapping):
            out.update(_flatten(value, f'{prefix}{key}.'))
        else:
            out[f'{prefix}{key}'] = value
    return out


def file_parameters(path: str, node: str, namespace: str = '') -> dict[str, Any]:
    """The parameters a params file sets for ``node`` in ``namespace`` ({} for none).

    Sections matching the node with or without the namespace (``sim:`` counts for
    ``/robot1/sim``: the package's files are written for one robot), later ones winning.
    ValueError naming the file when it is not a params file.
    """
    try:
        with open(path, encoding='utf-8') as stream:
            data = yaml.safe_load(stream) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f'{path}: {exc}') from None
    if not isinstance(data, Mapping):
        raise ValueError(f'{path}: not a params file (a mapping node -> ros__parameters)')
    ns = namespace.strip('/')
    names = {f'/{node}', f'/{ns}/{node}'} if ns else {f'/{node}'}
    out: dict[str, Any] = {}
    for key, section in data.items():
        if isinstance(section, Mapping) and any(_key_matches(str(key), n) for n in names):
            out.update(_flatten(section.get('ros__parameters') or {}))
    # launch_ros cannot type an empty list: leave such a parameter at the node's default
    return {k: v for k, v in out.items() if not (isinstance(v, list) and not v)}


def frame_prefix(namespace: str, given: str = 'auto') -> str:
    """``auto``: ``robot1/`` for the namespace robot1 ('' without one); else ``given``."""
    if given != 'auto':
        return given
    ns = namespace.strip('/')
    return f'{ns}/' if ns else ''


def scenario_parameters(path: str) -> dict[str, dict[str, Any]]:
    """sim, controller and reference parameters of a scenario file, as the demo sets them.

    ValueError (the scenario's reason) for a file that is no valid scenario.
    """
    from adp_tracker.runs.batch import robot_parameters
    from adp_tracker.runs.scenario import ScenarioError, load_scenario
    try:
        scenario = load_scenario([path])
    except (ScenarioError, OSError) as exc:
        raise ValueError(f'scenario {path}: {exc}') from None

    def plain(section: Mapping[str, Any]) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in section.items()
                if not (isinstance(v, tuple | list) and not v)}

    return {
        'sim': {**plain(scenario.sim), 'odom_rate_hz': scenario.control_rate_hz,
                'duration_s': scenario.duration_s},
        'controller': {**plain(scenario.controller),
                       'control_rate_hz': scenario.control_rate_hz,
                       'reference_speed_m_s': scenario.path['speed_m_s'],
                       'unbounded_commands': scenario.unbounded_commands,
                       'tracking_mode': scenario.tracking_mode,
                       **robot_parameters(scenario)},
        'reference': {**plain(scenario.path),
                      'wheelbase_m': scenario.vehicle['wheelbase_m']},
    }


def argument_parameters(node: str, arguments: Mapping[str, str]) -> dict[str, Any]:
    """What the launch arguments set on ``node`` (an argument '' sets nothing).

    ``arguments``: controller, command_type, frame_prefix (resolved), clock (publish |
    follow), clock_followers, lockstep (true | false).
    """
    out: dict[str, Any] = {}
    if arguments.get('command_type') and node in ('sim', 'controller', 'recorder'):
        out['command_type'] = arguments['command_type']
    if node in ('sim', 'controller', 'reference'):
        out['frame_prefix'] = arguments.get('frame_prefix', '')
    if node == 'controller' and arguments.get('controller'):
        out['controller'] = arguments['controller']
    lockstep = arguments.get('lockstep') == 'true'
    if node == 'controller' and lockstep:
        out['control_trigger'] = 'odometry'  # one answer per state (deterministic)
    if node == 'sim':
        out['clock_mode'] = arguments.get('clock') or 'publish'
        out['clock_followers'] = int(arguments.get('clock_followers') or 0)
        if lockstep:
            out['lockstep'] = True
    return out


