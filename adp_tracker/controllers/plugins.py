"""Controllers of one's own: ``controller: "package.module:ClassName"`` (ROS-free).

Any importable class that implements :class:`~adp_tracker.controllers.api.TrackingController`
runs in the controller node, the demo, the batch runner and replay, exactly like the built-in
ones. It is constructed with the :class:`~adp_tracker.controllers.config.ControllerConfig` (its
``model`` holds the robot's wheelbase and actuator limits). Subclassing
:class:`~adp_tracker.controllers.base.ControllerBase` gives the bookkeeping (projection, no
path, end of path, approach, blocked robot): the plugin implements ``_command`` only.

A plugin's own settings are a frozen dataclass subclass of :class:`PluginSettings` whose fields
are :func:`~adp_tracker.core.settings.setting` fields, named as the class attribute ``Settings``:
they become the dotted settings ``plugin.<field>`` (``config.plugin``), validated, declared as
the controller node's parameters and set in a scenario as ``controller.plugin.<field>``, like
every built-in setting. See docs/plugins.md and
:mod:`adp_tracker.controllers.example_plugin`.
"""

from __future__ import annotations

from dataclasses import dataclass, is_dataclass
import importlib
import re
from typing import TYPE_CHECKING

from adp_tracker.core.settings import CheckedSection

if TYPE_CHECKING:
    from adp_tracker.controllers.api import TrackingController
    from adp_tracker.controllers.config import ControllerConfig

__all__ = ['PLUGIN_PATTERN', 'REQUIRED_MEMBERS', 'PluginSettings', 'is_plugin', 'load_plugin',
           'make_plugin', 'settings_class']

#: ``package.module:ClassName``
PLUGIN_PATTERN = re.compile(r'^[A-Za-z_][\w]*(\.[A-Za-z_][\w]*)*:[A-Za-z_]\w*$')
#: what the node and the batch runner call (TrackingController)
REQUIRED_MEMBERS = ('weight_labels', 'set_path', 'reset', 'set_adaptation', 'step',
                    'command_applied', 'n_weight_resets', 'last_reset_reason')


@dataclass(frozen=True)
class PluginSettings(CheckedSection):
    """A plugin's settings (``config.plugin``): subclass it with ``setting`` fields.

    A frozen dataclass of :func:`~adp_tracker.core.settings.setting` fields; this base has none.
    """


def settings_class(plugin: type) -> type[PluginSettings]:
    """The settings class of ``plugin`` (its ``Settings``; :class:`PluginSettings` if none)."""
    cls = getattr(plugin, 'Settings', PluginSettings)
    if not (isinstance(cls, type) and issubclass(cls, PluginSettings) and is_dataclass(cls)):
        raise ValueError(f'controller: {plugin.__module__}:{plugin.__name__}.Settings must be a '
                         'frozen dataclass subclass of adp_tracker.controllers.PluginSettings')
    return cls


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
