"""Where a run's reference comes from: the vineyard generator, a waypoints file or a bag.

ROS-free. :func:`reference_from_settings` is what the reference node publishes for its
parameters and what the batch runner tracks for a scenario's ``path:`` section, so both use
one rule: ``bag`` (a ``nav_msgs/Path`` recorded in a rosbag2 bag) wins over
``waypoints_file`` (CSV/YAML, :func:`~adp_tracker.path.waypoints.load_waypoints`), which wins
over the vineyard fields. Waypoint stamps are relative to ``t_start_s``; a bag's stamps are
kept as recorded when they start at or after ``t_start_s``, else shifted to start there.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields
from pathlib import Path as FilePath
from typing import Any

import numpy as np
from numpy.typing import NDArray

from adp_tracker.path.errors import PathError
from adp_tracker.path.poses import path_from_arrays
from adp_tracker.path.reference import ReferencePath
from adp_tracker.path.vineyard import VineyardConfig, vineyard_path
from adp_tracker.path.waypoints import load_waypoints
from adp_tracker.ros.msgconv import path_to_arrays

__all__ = ['PATH_SOURCE_KEYS', 'VINEYARD_FIELDS', 'bag_path_arrays', 'reference_from_settings',
           'source_arrays']

VINEYARD_FIELDS = tuple(f.name for f in fields(VineyardConfig))
#: settings that name a path instead of the generator ('' = unused)
PATH_SOURCE_KEYS = ('waypoints_file', 'bag', 'bag_topic')
_DEFAULT = VineyardConfig()


def bag_path_arrays(bag: str, topic: str = '') -> dict[str, NDArray[np.float64]]:
    """Pose arrays (t_s, x_m, y_m, yaw_rad) of the last ``nav_msgs/Path`` in a rosbag2 bag.

    ``topic`` '' takes the one Path topic there is (PathError if there are several or none).
    """
    from adp_tracker.bag import BagError, iter_messages, read_raw  # noqa: PLC0415 (rosbags)

    try:
        types = read_raw(bag).types
        paths = sorted(t for t, msgtype in types.items() if msgtype == 'nav_msgs/msg/Path')
        wanted = [t for t in paths if topic.lstrip('/') == t.lstrip('/')] if topic else paths
        if len(wanted) != 1:
            raise PathError(f'path.bag {bag}: expected one nav_msgs/Path topic'
                            f'{" named " + topic if topic else ""}, found {paths or "none"}')
        messages: list[Any] = [m for _, _, m in iter_messages(bag, wanted)]
    except BagError as exc:
        raise PathError(f'path.bag {bag}: {exc}') from exc
    if not messages:
        raise PathError(f'path.bag {bag}: no message on {wanted[0]}')
    out = path_to_arrays(messages[-1])  # a rosbags nav_msgs/msg/Path (duck-typed)
    n = out['t_s'].size
    if n and not np.any(out['t_s'] != out['t_s'][0]):
        del out['t_s']  # all stamps equal (typically zero): an unstamped path
    return out


def source_arrays(settings: Mapping[str, object]) -> dict[str, NDArray[np.float64]] | None:
    """The pose arrays named by ``bag`` or ``waypoints_file`` (absolute stamps), else None."""
    t_start = float(settings.get('t_start_s', 0.0))  # type: ignore[arg-type]
    bag = str(settings.get('bag', '') or '')
    waypoints = str(settings.get('waypoints_file', '') or '')
    if bag:
        arrays = bag_path_arrays(bag, str(settings.get('bag_topic', '') or ''))
        if 't_s' in arrays and arrays['t_s'][0] < t_start:
            arrays['t_s'] = arrays['t_s'] - arrays['t_s'][0] + t_start
        return arrays
    if waypoints:
        if not FilePath(waypoints).is_file():
            raise PathError(f'waypoints file not found: {waypoints}')
        arrays = load_waypoints(waypoints)
        if 't_s' in arrays:
            arrays['t_s'] = arrays['t_s'] + t_start
        return arrays
    return None


def reference_from_settings(settings: Mapping[str, object], wheelbase_m: float) -> ReferencePath:
    """The reference the settings (reference node parameters / scenario ``path:``) describe.

    ``speed_m_s`` times an unstamped path; PathError/ValueError when the settings are bad.
    """
    t_start = float(settings.get('t_start_s', _DEFAULT.t_start_s))  # type: ignore[arg-type]
    arrays = source_arrays(settings)
    if arrays is not None:
        noise = float(settings.get('waypoints_noise_m', 0.0))  # type: ignore[arg-type]
        return path_from_arrays(arrays, wheelbase_m=wheelbase_m,
                                speed_m_s=float(settings['speed_m_s']),  # type: ignore[arg-type]
                                stamped='t_s' in arrays, t_start_s=t_start, noise_m=noise)
    kwargs: dict[str, object] = {}
    for name in VINEYARD_FIELDS:
        value = settings.get(name, getattr(_DEFAULT, name))
        if isinstance(getattr(_DEFAULT, name), float) and isinstance(value, int | float):
            value = float(value)
        kwargs[name] = value
    return vineyard_path(VineyardConfig(**kwargs), wheelbase_m=wheelbase_m)  # type: ignore[arg-type]
