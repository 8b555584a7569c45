"""core.frozen.fast_init: the per-step frozen dataclasses build the same instances, cheaper."""

from __future__ import annotations

import dataclasses
import math
import pickle

import numpy as np
import pytest

from adp_tracker.core.frozen import fast_init
from adp_tracker.core.governor import GovernedCommand
from adp_tracker.core.loop_step import LoopStep
from adp_tracker.path.reference import Projection, ReferenceSample


@dataclasses.dataclass(frozen=True)
class _Plain:
    a: float
    b: str = 'x'
    c: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True, slots=True)
class _Slotted:
    a: float
    b: float = math.nan


def _as_generated(cls: type) -> type:
    """A twin of ``cls`` with the dataclass's own generated ``__init__``."""
    return dataclasses.dataclass(frozen=True)(type(cls.__name__, (), {
        '__annotations__': {f.name: f.type for f in dataclasses.fields(cls)},
        **{f.name: f.default for f in dataclasses.fields(cls)
           if f.default is not dataclasses.MISSING}}))


@pytest.mark.parametrize('cls, args, kwargs', [
    (_Plain, (1.0,), {}), (_Plain, (1.0, 'y'), {'c': ('z',)}), (_Slotted, (2.0,), {}),
    (_Slotted, (), {'a': 1.0, 'b': 3.0}),
    (LoopStep, (0.5, 0.1, 'tracking'), {}),
    (LoopStep, (0.5, 0.1, 'clipped', None, ('speed',), 'why', 'reset', 1.5), {}),
    (GovernedCommand, (0.5, -0.2), {'clipped': ('accel',)}),
    (Projection, (1.0, 2.0, 3.0, 0.1, 0.0, -0.01, 0.02), {}),
])
def test_same_fields_as_the_generated_init(cls: type, args: tuple, kwargs: dict) -> None:
    fast = fast_init(cls) if cls in (_Plain, _Slotted) else cls
    got = fast(*args, **kwargs)
    twin = _as_generated(cls)(*args, **kwargs)
    assert _same(got, twin)
    assert repr(got).split('(', 1)[1] == repr(twin).split('(', 1)[1]
    assert got == got and _same(got, fast(*args, **kwargs))
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(got, dataclasses.fields(cls)[0].name, 0.0)
    assert _same(dataclasses.replace(got), got)
    assert _same(pickle.loads(pickle.dumps(got)), got)


def _same(a: object, b: object) -> bool:
    """The same field values (NaN equal to NaN)."""
    return all(x == y or (x != x and y != y) for x, y in zip(
        dataclasses.astuple(a), dataclasses.astuple(b), strict=True))


def test_reference_sample_keeps_its_arrays() -> None:
    q, q_dot = np.arange(4.0), np.ones(4)
    ref = ReferenceSample(1.0, 2.0, q, q_dot, 0.5, 0.1)
    assert ref.q is q and ref.q_dot is q_dot and (ref.t_s, ref.speed_m_s) == (1.0, 0.5)
    with pytest.raises(TypeError):
        ReferenceSample(1.0, 2.0, q)    # the required fields stay required


def test_refuses_what_it_cannot_rebuild() -> None:
    @dataclasses.dataclass(frozen=True)
    class Post:
        a: float

        def __post_init__(self) -> None:
            pass

    @dataclasses.dataclass(frozen=True)
    class Factory:
        a: list[float] = dataclasses.field(default_factory=list)

    for cls in (Post, Factory, int):
        with pytest.raises(TypeError):
            fast_init(cls)
