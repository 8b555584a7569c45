"""Controllers of one's own: ``controller: "package.module:ClassName"`` (ROS-free).

Any importable class that implements :class:`~adp_tracker.controllers.api.TrackingController`
runs in the controller node, the demo and the batch runner, exactly like the built-in ones.
It is constructed with the :class:`~adp_tracker.controllers.config.ControllerConfig` (its
``model`` holds the robot's wheelbase and actuator limits). See docs/plugins.md.
"""

from __future__ import annotations

import importlib
import re
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from adp_tracker.controllers.api import TrackingController
    from adp_tracker.controllers.config import ControllerConfig

__all__ = ['PLUGIN_PATTERN', 'REQUIRED_MEMBERS', 'is_plugin', 'load_plugin', 'make_plugin']

#: ``package.module:ClassName``
PLUGIN_PATTERN = re.compile(r'^[A-Za-z_][\w]*(\.[A-Za-z_][\w]*)*:[A-Za-z_]\w*$')
#: what the node and the batch runner call (TrackingController)
REQUIRED_MEMBERS = ('weight_labels', 'set_path', 'reset', 'set_adaptation', 'step',
                    'command_applied', 'n_weight_resets', 'last_reset_reason')


def is_plugin(name: str) -> bool:
    """Whether ``name`` names a plugin class (``module:Class``) rather than a built-in."""
    return bool(PLUGIN_PATTERN.match(name))


def load_plugin(name: str) -> type:
    """The class ``name`` points at; ValueError with the reason if it cannot be used."""
    if not is_plugin(name):
        raise ValueError(f'controller: {name!r} is not of the form package.module:ClassName')
    module_name, _, class_name = name.partition(':')
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:  # noqa: BLE001 (any import failure is the user's to see)
        raise ValueError(f'controller: cannot import {module_name!r}: '
                         f'{type(exc).__name__}: {exc}') from exc
    cls = getattr(module, class_name, None)
    if not isinstance(cls, type):
        raise ValueError(f'controller: {module_name!r} has no class {class_name!r}')
    missing = [m for m in REQUIRED_MEMBERS if not hasattr(cls, m)]
    if missing:
        raise ValueError(f'controller: {name} does not implement TrackingController '
                         f'(missing: {", ".join(missing)})')
    return cls


def make_plugin(config: ControllerConfig) -> TrackingController:
    """An instance of the plugin class ``config.controller``, built with ``config``."""
    cls = load_plugin(config.controller)
    try:
        controller: TrackingController = cls(config)
    except Exception as exc:  # noqa: BLE001 (a plugin's own refusal, as one line)
        raise ValueError(f'controller: {config.controller}({type(config).__name__}) failed: '
                         f'{type(exc).__name__}: {exc}') from exc
    return controller
