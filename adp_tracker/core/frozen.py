"""A cheaper ``__init__`` for the small frozen dataclasses built every control step (ROS-free).

A frozen dataclass's generated ``__init__`` sets each field through ``object.__setattr__``
(the class's own ``__setattr__`` refuses): ~0.09 µs a field, 0.7–1.2 µs for the per-step
answers here. :func:`fast_init` replaces it by one that writes the fields into the instance
``__dict__`` (or through the slots' descriptors for ``slots=True``): the same instance, the
same parameters and defaults, ~0.3–0.6 µs. Everything else of the dataclass stays: frozen
(assignment raises ``FrozenInstanceError``), ``__eq__``, ``__hash__``, ``__repr__``,
``dataclasses.replace`` (which calls the new ``__init__``).

Only for dataclasses without ``__post_init__``, ``InitVar`` or ``default_factory`` fields
(TypeError otherwise).
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

__all__ = ['fast_init']

_T = TypeVar('_T')


def fast_init(cls: type[_T]) -> type[_T]:
    """``cls`` (a frozen dataclass) with the cheaper ``__init__`` (module doc); returns it."""
    if not dataclasses.is_dataclass(cls) or hasattr(cls, '__post_init__'):
        raise TypeError(f'fast_init: {cls.__name__} must be a dataclass without __post_init__')
    fields = [f for f in dataclasses.fields(cls) if f.init]
    if any(f.default_factory is not dataclasses.MISSING for f in fields):
        raise TypeError(f'fast_init: {cls.__name__} has a default_factory field')
    names = [f.name for f in fields]
    scope: dict[str, Any] = {}
    params = []
    for f in fields:
        if f.default is dataclasses.MISSING:
            params.append(f.name)
        else:
            scope[f'_default_{f.name}'] = f.default
            params.append(f'{f.name}=_default_{f.name}')
    if '__slots__' in cls.__dict__:
        for name in names:
            scope[f'_set_{name}'] = cls.__dict__[name].__set__
        body = [f'    _set_{name}(self, {name})' for name in names]
    else:
        body = ['    d = self.__dict__'] + [f'    d[{name!r}] = {name}' for name in names]
    source = f'def __init__(self, {", ".join(params)}):\n' + '\n'.join(body or ['    pass'])
    exec(source, scope)  # noqa: S102 (generated from the dataclass's own field names)
    init = scope['__init__']
    init.__qualname__ = f'{cls.__qualname__}.__init__'
    init.__doc__ = cls.__init__.__doc__
    cls.__init__ = init  # type: ignore[method-assign]
    return cls
