"""Every scenario key with its default, unit and description (``batch --list-keys``)."""

from __future__ import annotations

from adp_tracker.controllers import PARAMETER_SPECS
from adp_tracker.runs.scenario import TOP_DEFAULTS, VEHICLE_KEYS, section_defaults

__all__ = ['describe_keys']

#: unit of a key from its name's suffix (the package's naming rule: names say their unit)
_UNIT_SUFFIXES = (('_m_per_sqrt_m', 'm/√m'), ('_rad_per_sqrt_m', 'rad/√m'), ('_m_s2', 'm/s²'),
                  ('_rad_s', 'rad/s'), ('_m_s', 'm/s'), ('_1_s', '1/s'), ('_1_m', '1/m'),
                  ('_hz', 'Hz'), ('_rad', 'rad'), ('_s', 's'), ('_m', 'm'))
#: keys whose unit their name cannot say (as the sim node's parameter descriptions)
_UNITS = {'slip_amplitude': 'm/s (paper, lateral), rad (sideslip)', 'slip_ratio': '1',
          'steer_gain': '1'}


def _unit(key: str) -> str:
    if key in _UNITS:
        return _UNITS[key]
    return next((unit for suffix, unit in _UNIT_SUFFIXES if key.endswith(suffix)), '')


def describe_keys() -> str:
    """Every scenario key (dotted, as ``--set``/``--sweep`` take it) with default and unit."""
    rows = [(k, v, _unit(k), '') for k, v in TOP_DEFAULTS.items()]
    for section, defaults in section_defaults().items():
        for key, default in defaults.items():
            spec = PARAMETER_SPECS.get(key) if section == 'controller' else None
            unit = spec.unit if spec is not None else _unit(key)
            text = spec.summary if spec is not None else ''
            if spec is not None and spec.choices:
                text += f' (one of: {", ".join(spec.choices)})'
            if section == 'controller' and key in {m for _, m in VEHICLE_KEYS.values()}:
                text += ' (default: the vehicle section)'
            rows.append((f'{section}.{key}', default, unit, text))
    rows.append(('analysis.windows.<name>', '[t0_s, t1_s]', 's', 'an extra metrics window'))
    width = max(len(r[0]) for r in rows)
    return '\n'.join(f'{key:<{width}}  {default!s:<20} {unit:<6} {text}'.rstrip()
                     for key, default, unit, text in rows)
