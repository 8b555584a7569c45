"""Waypoint files (ROS-free): CSV ``x_m,y_m[,yaw_rad][,t_s]`` or YAML, to pose arrays."""

from __future__ import annotations

import csv
from pathlib import Path as FilePath

import numpy as np
from numpy.typing import NDArray

from adp_tracker.path.errors import PathError

__all__ = ['WAYPOINT_COLUMNS', 'load_waypoints']

#: the columns a waypoints file may have (x_m and y_m required)
WAYPOINT_COLUMNS = ('x_m', 'y_m', 'yaw_rad', 't_s')

#: one waypoint as read: column name -> value (a number in YAML, a string in CSV)
_Row = dict[str, object]


def _yaml_rows(file_path: str, text: str) -> list[_Row]:
    import yaml

    data = yaml.safe_load(text)
    if isinstance(data, dict):
        data = data.get('waypoints')
    if not isinstance(data, list) or not all(isinstance(r, dict) for r in data):
        raise PathError(f'{file_path}: expected a list of {{x_m, y_m, ...}} maps')
    return data


def _csv_rows(file_path: str, text: str) -> list[_Row]:
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith('#')]
    reader = csv.DictReader(lines)
    if reader.fieldnames is None:
        raise PathError(f'{file_path}: empty waypoints file')
    rows = list(reader)
    names = [f.strip() for f in reader.fieldnames]
    unknown = set(names) - set(WAYPOINT_COLUMNS)
    if unknown:
        raise PathError(f'{file_path}: unknown column(s) {sorted(unknown)}; the header is '
                        'x_m,y_m[,yaw_rad][,t_s]')
    return [{k.strip(): v for k, v in r.items()} for r in rows]


def _as_float(value: object) -> float:
    if isinstance(value, str | int | float):
        return float(value)
    raise TypeError(f'{value!r} is not a number')


def load_waypoints(file_path: str) -> dict[str, NDArray[np.float64]]:
    """Waypoints from CSV (header ``x_m,y_m[,yaw_rad][,t_s]``) or YAML (list of such maps).

    YAML may also be a mapping with the list under ``waypoints``. Returns arrays keyed like
    :func:`~adp_tracker.path.path_from_arrays` expects; ``t_s`` as in the file (relative or
    absolute).
    """
    fp = FilePath(file_path)
    if not fp.is_file():
        raise PathError(f'waypoints file not found: {file_path}')
    text = fp.read_text()
    if fp.suffix.lower() in ('.yaml', '.yml'):
        rows = _yaml_rows(file_path, text)
    else:
        rows = _csv_rows(file_path, text)
    if not rows:
        raise PathError(f'{file_path}: no waypoints')
    out: dict[str, NDArray[np.float64]] = {}
    for key in WAYPOINT_COLUMNS:
        present = [key in r and r[key] not in (None, '') for r in rows]
        if key in ('x_m', 'y_m') and not all(present):
            raise PathError(f'{file_path}: every waypoint needs {key}')
        if any(present):
            if not all(present):
                raise PathError(f'{file_path}: {key} is given for some waypoints only')
            try:
                out[key] = np.array([_as_float(r[key]) for r in rows])
            except (TypeError, ValueError) as exc:
                raise PathError(f'{file_path}: bad {key} value: {exc}') from exc
    return out
