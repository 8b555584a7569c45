"""Params-file keys and ``-p`` overrides that name no declared parameter of a node.

rclpy ignores a params-file key no node declares. :func:`override_names` finds the keys the
node's ROS arguments set (``--params-file`` sections whose node key matches the node,
``-p name:=value``) with public APIs only: rclpy has no public accessor for the overrides a
node received, so the arguments are read from ``sys.argv`` (what ``ros2 run`` and
``ros2 launch`` pass) and from the node's own ``cli_args``/``parameter_overrides``. Arguments
given only to ``rclpy.init(args=...)`` of an in-process context are not seen.
:func:`warn_unknown_parameters` is what every node calls at start-up.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
import re
import sys
from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_dict_from_yaml_file
import yaml

__all__ = ['override_names', 'unknown_overrides', 'warn_unknown_parameters']


def _node_key_matches(key: str, node_fqn: str) -> bool:
    """Match a params-file node key as rcl does: ``/**`` any namespaces, ``*`` one token."""
    key = key if key.startswith('/') else '/' + key
    pattern = re.escape(key).replace(r'/\*\*', '(?:/[^/]+)*').replace(r'\*', '[^/]+')
    return re.fullmatch(pattern, node_fqn) is not None


def _ros_arguments(argv: Sequence[str]) -> list[str]:
    """The arguments between each ``--ros-args`` and the next ``--`` (or the end)."""
    out: list[str] = []
    inside = False
    for arg in argv:
        if arg == '--ros-args':
            inside = True
        elif arg == '--':
            inside = False
        elif inside:
            out.append(arg)
    return out


def _file_keys(path: str, node_fqn: str) -> set[str]:
    try:
        with open(path, encoding='utf-8') as stream:
            sections = yaml.safe_load(stream)
        keys = [key for key in sections if _node_key_matches(str(key), node_fqn)]
        return set(parameter_dict_from_yaml_file(path, target_nodes=keys)) if keys else set()
    except (OSError, RuntimeError, TypeError, yaml.YAMLError):
        return set()  # rcl itself reports a file it cannot use


def override_names(node_fqn: str, argv: Sequence[str],
                   parameter_overrides: Iterable[Parameter] = ()) -> set[str]:
    """Parameter names set for the node ``node_fqn`` (e.g. '/sim') by ``argv``'s ROS args."""
    names = {param.name for param in parameter_overrides}
    args = _ros_arguments(argv)
    for flag, value in zip(args, args[1:], strict=False):
        if flag == '--params-file':
            names |= _file_keys(value, node_fqn)
        elif flag in ('-p', '--param') and ':=' in value:
            name = value.split(':=', 1)[0]
            node, _, name = name.rpartition(':')
            if not node or _node_key_matches(node, node_fqn):
                names.add(name)
    return names


def unknown_overrides(node_fqn: str, known: Iterable[str], cli_args: Sequence[str] = (),
                      parameter_overrides: Iterable[Parameter] = (),
                      use_global_arguments: bool = True) -> list[str]:
    """The override names not in ``known`` (sorted), from sys.argv and the node's arguments.

    Every node's own ``use_sim_time``, ``start_type_description_service`` and
    ``qos_overrides.*`` count as known.
    """
    names = override_names(node_fqn, list(cli_args), parameter_overrides)
    if use_global_arguments:
        names |= override_names(node_fqn, sys.argv)
    known_names = set(known) | {'use_sim_time', 'start_type_description_service'}
    return sorted(name for name in names
                  if name not in known_names and not name.startswith('qos_overrides.'))


def warn_unknown_parameters(node: Node, known: Iterable[str],
                            node_kwargs: Mapping[str, Any]) -> list[str]:
    """Warn once about the overrides of ``node`` that name none of ``known``; return them.

    ``node_kwargs``: the keyword arguments the node was created with (``cli_args``,
    ``parameter_overrides``, ``use_global_arguments``).
    """
    unknown = unknown_overrides(
        node.get_fully_qualified_name(), known, node_kwargs.get('cli_args') or (),
        node_kwargs.get('parameter_overrides') or (),
        node_kwargs.get('use_global_arguments', True))
    if unknown:
        node.get_logger().warning(
            f'ignoring unknown parameter(s) {", ".join(unknown)}: the {node.get_name()} '
            'declares no such parameter (misspelt, or meant for another node?)')
    return unknown
