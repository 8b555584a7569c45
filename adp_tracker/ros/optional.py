"""Import-where-available for the ROS packages that are not on PyPI.

``tf2_msgs``, ``tf2_ros``, ``ackermann_msgs`` and ``launch_ros`` come with every ROS 2 install
but not with the PyPI wheels this package's venv is built from: code that uses them imports
them through :func:`optional_import` and degrades (or refuses the one feature, via
:func:`require`) when they are missing, so the package builds, runs and passes its tests
without them.
"""

from __future__ import annotations

from importlib import import_module
from types import ModuleType

__all__ = ['OptionalModuleError', 'optional_import', 'require']


class OptionalModuleError(ImportError):
    """A feature was asked for whose optional ROS package is not installed."""


def optional_import(name: str) -> ModuleType | None:
    """The module ``name`` (e.g. ``'tf2_msgs.msg'``), or None when it cannot be imported."""
    try:
        return import_module(name)
    except ImportError:  # the package, or a library it loads, is missing
        return None


def require(name: str, feature: str) -> ModuleType:
    """The module ``name``; OptionalModuleError naming ``feature`` and the package if missing."""
    module = optional_import(name)
    if module is None:
        package = name.split('.')[0]
        raise OptionalModuleError(
            f'{feature} needs the ROS package {package}, which is not installed (it is part '
            f'of a ROS 2 Jazzy install: apt install ros-jazzy-{package.replace("_", "-")})')
    return module
