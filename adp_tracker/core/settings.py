"""Described, validated settings: the one validation of parameters and scenario keys (ROS-free).

A setting is declared with a :class:`FieldSpec` (description, unit, allowed range or choices):
the controller configuration's dataclass fields through :func:`setting`, the simulator's
parameters in ``sim_node.model``, the nodes' own parameters through ``adp_tracker.ros.params``'s
``Param``. Two functions take a raw value (YAML, a ``--set`` override, a ROS parameter) to a
valid one: :func:`coerce` converts it to the type of the default (an int where a float is
declared, any sequence for a list, ``'.inf'``), :func:`check_value` checks it against the spec;
both raise ValueError with one line naming the field and the reason
(``critic.eta: must be finite and >= 0, got -1.0``). :func:`check_fields` validates a
dataclass (call it from ``__post_init__``); :func:`flatten` and :func:`rebuild` turn a tree of
sections into dotted names (``critic.eta``) and back.

Stdlib only, so every node can import it without the controllers.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import Field, dataclass, field, fields, is_dataclass, replace
import math
import re
from typing import ClassVar, Protocol, TypeGuard, TypeVar

__all__ = ['SPEC_KEY', 'CheckedSection', 'ConfigSection', 'FieldSpec', 'SettingValue', 'Value',
           'check_fields', 'check_value', 'coerce', 'dotted_items', 'flatten', 'leaf_fields',
           'number_text', 'rebuild', 'setting']

#: the value of one leaf setting: a flag, a number, a name or a list of numbers
SettingValue = bool | float | str | tuple[float, ...]
#: any value :func:`coerce` gives: a setting's, an integer, or a list of names
Value = SettingValue | int | tuple[str, ...]
#: the strings read as infinities (YAML spells them ``.inf``; ``--set`` may say ``inf``)
_INFINITIES = {'.inf': math.inf, 'inf': math.inf, '+.inf': math.inf, '+inf': math.inf,
               '-.inf': -math.inf, '-inf': -math.inf}
#: key of the :class:`FieldSpec` in a dataclass field's metadata
SPEC_KEY = 'adp_tracker.setting'

_T = TypeVar('_T')


class ConfigSection(Protocol):
    """Any dataclass instance (a configuration section)."""

    __dataclass_fields__: ClassVar[dict[str, Field[object]]]


_SectionT = TypeVar('_SectionT', bound=ConfigSection)


@dataclass(frozen=True)
class FieldSpec:
    """What a setting means and which values it takes.

    Numbers (and every entry of a list of numbers) must lie within ``min_value`` ..
    ``max_value`` (``min_exclusive``: strictly above the minimum; None or ±inf: unbounded on
    that side), ``finite`` excludes ±inf (NaN is never allowed); ``choices`` lists the allowed
    names of a string setting; ``lengths`` the allowed lengths of a list (e.g. ``(0, 4)``:
    empty = default, or 4).
    """

    description: str
    unit: str = ''
    min_value: float | None = None
    max_value: float | None = None
    min_exclusive: bool = False
    finite: bool = False
    choices: tuple[str, ...] = ()
    lengths: tuple[int, ...] = ()
    #: a string matching this (e.g. a plugin's ``module:Class``) is allowed besides choices
    also_pattern: str = ''

    def range_text(self) -> str:
        """The allowed range in words: '> 0', 'in (0, 1]', '' when unbounded."""
        lo = None if self.min_value in (None, -math.inf) else self.min_value
        hi = None if self.max_value in (None, math.inf) else self.max_value
        if lo is not None and hi is not None:
            return f'in {"(" if self.min_exclusive else "["}{number_text(lo)}, ' \
                f'{number_text(hi)}]'
        if lo is not None:
            return f'{">" if self.min_exclusive else ">="} {number_text(lo)}'
        if hi is not None:
            return f'<= {number_text(hi)}'
        return ''

    @property
    def bounded(self) -> bool:
        """Both bounds finite (so the value is finite without ``finite``)."""
        return all(b is not None and math.isfinite(b) for b in (self.min_value, self.max_value))

    def allows(self, number: float) -> bool:
        """Whether ``number`` is within the range (and finite when required); NaN never is."""
        if math.isnan(number) or (self.finite and not math.isfinite(number)):
            return False
        lo, hi = self.min_value, self.max_value
        if lo is not None and (number < lo or (self.min_exclusive and number == lo)):
            return False
        return hi is None or number <= hi

    def requirement(self) -> str:
        """'must be finite and >= 0' and the like, for error messages."""
        text = ' and '.join(part for part in (
            'finite' if self.finite and not self.bounded else '', self.range_text()) if part)
        return f'must be {text}' if text else 'must be a number (not NaN)'

    def constraints(self, of_list: bool = False) -> str:
        """What ``ros2 param describe`` shows: 'one of: a, b', 'finite and > 0', lengths.

        ``of_list``: the setting is a list of numbers (each entry finite and in the range).
        """
        parts = []
        if self.choices:
            parts.append('one of: ' + ', '.join(self.choices)
                         + (' or package.module:ClassName' if self.also_pattern else ''))
        elif of_list:
            parts.append('entries ' + replace(self, finite=True).requirement()
                         .removeprefix('must be '))
        elif (number := self.requirement().removeprefix('must be ')) != 'a number (not NaN)':
            parts.append(number)
        if self.lengths:
            parts.append(' or '.join(str(n) for n in self.lengths) + ' entries')
        return '; '.join(parts)


def number_text(number: float) -> str:
    """``number`` short ('0.1', '1e-05', '2147483647'), exact if ``:g`` would round it."""
    short = f'{number:g}'
    return short if float(short) == number else repr(number)


def setting(default: _T, description: str, unit: str = '', *, min_value: float | None = None,
            max_value: float | None = None, min_exclusive: bool = False, finite: bool = False,
            choices: tuple[str, ...] = (), lengths: tuple[int, ...] = (),
            also_pattern: str = '') -> _T:
    """A dataclass field with its default and :class:`FieldSpec` (see there for the options)."""
    spec = FieldSpec(description, unit, min_value, max_value, min_exclusive, finite, choices,
                     lengths, also_pattern)
    value: _T = field(default=default, metadata={SPEC_KEY: spec})
    return value


def _is_number(value: object) -> TypeGuard[int | float]:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _is_names(default: object) -> bool:
    """A list-of-names default (a non-empty tuple of strings; empty lists hold numbers)."""
    return isinstance(default, tuple) and bool(default) and all(
        isinstance(v, str) for v in default)


def check_value(name: str, value: object, default: object, spec: FieldSpec) -> None:
    """Raise ValueError starting with ``name`` if ``value`` is not allowed by ``spec``.

    The kind of value is the kind of ``default`` (a flag, an integer, a number, a name, a list
    of numbers or of names); run :func:`coerce` first to accept what converts to it.
    """
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ValueError(f'{name}: must be true or false, got {value!r}')
    elif isinstance(default, str):
        if not isinstance(value, str):
            raise ValueError(f'{name}: must be a string, got {value!r}')
        allowed = not spec.choices or value in spec.choices or bool(
            spec.also_pattern and re.fullmatch(spec.also_pattern, value))
        if not allowed:
            extra = ' or package.module:ClassName' if spec.also_pattern else ''
            raise ValueError(f'{name}: must be one of {list(spec.choices)}{extra}, '
                             f'got {value!r}')
    elif isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f'{name}: must be an integer, got {value!r}')
        if not spec.allows(float(value)):
            raise ValueError(f'{name}: {spec.requirement()}, got {value!r}')
    elif isinstance(default, float):
        if not _is_number(value):
            raise ValueError(f'{name}: must be a number, got {value!r}')
        if not spec.allows(float(value)):
            raise ValueError(f'{name}: {spec.requirement()}, got {value!r}')
    elif _is_names(default):
        if not isinstance(value, tuple) or not all(isinstance(v, str) for v in value):
            raise ValueError(f'{name}: must be a list of strings, got {value!r}')
    elif isinstance(default, tuple):
        if not isinstance(value, tuple) or not all(_is_number(v) for v in value):
            raise ValueError(f'{name}: must be a list of numbers, got {value!r}')
        if spec.lengths and len(value) not in spec.lengths:
            wanted = ' or '.join(str(n) if n else 'none (= default)' for n in spec.lengths)
            raise ValueError(f'{name}: needs {wanted} entries, got {len(value)}')
        entry = replace(spec, finite=True)
        if not all(entry.allows(float(v)) for v in value):
            raise ValueError(f'{name}: entries {entry.requirement()}, got {value!r}')


def check_fields(section: ConfigSection) -> None:
    """Validate every field declared with :func:`setting`; ValueError naming the field."""
    for f in fields(section):
        spec = f.metadata.get(SPEC_KEY)
        if isinstance(spec, FieldSpec):
            check_value(f.name, getattr(section, f.name), f.default, spec)


class CheckedSection:
    """Mixin of a configuration dataclass: its :func:`setting` fields checked on construction."""

    def __post_init__(self) -> None:
        if is_dataclass(self):
            check_fields(self)


def coerce(name: str, value: object, default: Value) -> Value:
    """``value`` as the type of ``default``: ints for floats, any sequence for a tuple.

    A float also takes the strings ``.inf``, ``inf``, ``-.inf``, ``-inf``; an integer takes
    only an int (not a bool, not 2.0). Raises ValueError starting with ``name`` for a value of
    the wrong kind; the range is :func:`check_value`'s.
    """
    if isinstance(default, bool):
        if isinstance(value, bool):
            return value
        raise ValueError(f'{name}: must be true or false, got {value!r}')
    if isinstance(default, int):
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise ValueError(f'{name}: must be an integer, got {value!r}')
    if isinstance(default, float):
        if isinstance(value, str) and value.strip().lower() in _INFINITIES:
            return _INFINITIES[value.strip().lower()]
        if _is_number(value):
            return float(value)
        raise ValueError(f'{name}: must be a number, got {value!r}')
    if isinstance(default, str):
        if isinstance(value, str):
            return value
        raise ValueError(f'{name}: must be a string, got {value!r}')
    items = value.tolist() if hasattr(value, 'tolist') else value
    if _is_names(default):
        if isinstance(items, list | tuple) and all(isinstance(v, str) for v in items):
            return tuple(items)
        raise ValueError(f'{name}: must be a list of strings, got {value!r}')
    if isinstance(items, list | tuple) and all(_is_number(v) for v in items):
        return tuple(float(v) for v in items)
    raise ValueError(f'{name}: must be a list of numbers, got {value!r}')


def leaf_fields(section: ConfigSection, prefix: str = ''
                ) -> Iterator[tuple[str, Field[object], SettingValue]]:
    """(dotted name, field, value) of every leaf setting below ``section``, depth first."""
    for f in fields(section):
        value = getattr(section, f.name)
        if is_dataclass(value) and not isinstance(value, type):
            yield from leaf_fields(value, f'{prefix}{f.name}.')
        else:
            yield f'{prefix}{f.name}', f, value


def flatten(section: ConfigSection) -> dict[str, SettingValue]:
    """Every leaf setting as dotted name → value (``{'critic.eta': 100.0, ...}``)."""
    return {name: value for name, _, value in leaf_fields(section)}


def rebuild(section: _SectionT, values: Mapping[str, object],
            prefix: str = '') -> _SectionT:
    """A copy of ``section`` with the dotted ``values`` replaced (names below ``prefix``).

    Each section is constructed (and so validated) once; a ValueError it raises is prefixed
    with the section's dotted path (``model.limits.speed_min_m_s: ...``).
    """
    changes: dict[str, object] = {}
    for f in fields(section):
        current = getattr(section, f.name)
        name = f'{prefix}{f.name}'
        if is_dataclass(current) and not isinstance(current, type):
            if any(key.startswith(name + '.') for key in values):
                changes[f.name] = rebuild(current, values, name + '.')
        elif name in values:
            changes[f.name] = values[name]
    if not changes:
        return section
    try:
        return replace(section, **changes)
    except ValueError as exc:
        raise ValueError(f'{prefix}{exc}') from exc


def dotted_items(values: Mapping[str, object], prefix: str = '') -> Iterator[tuple[str, object]]:
    """Nested mappings and dotted keys alike as (dotted name, value), in the given order."""
    for key, value in values.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            yield from dotted_items(value, name + '.')
        else:
            yield name, value
