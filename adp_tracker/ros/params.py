"""Declared, validated node parameters: descriptors with ranges, one check at start and runtime."""

from __future__ import annotations

import array
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
import math
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.node import Node
from rclpy.parameter import Parameter

from adp_tracker.core.settings import FieldSpec, check_value, coerce

__all__ = ['Param', 'ParamValue', 'declare_params', 'on_set_validator']

#: what a parameter holds once read back as plain Python (arrays as tuples, unset as ())
ParamValue = bool | int | float | str | tuple[float, ...] | tuple[str, ...] | list[float]


@dataclass(frozen=True)
class Param:
    """One declared parameter: default, description, and its range or allowed values.

    The allowed values are a :class:`~adp_tracker.core.settings.FieldSpec` (:attr:`spec`), checked
    by :func:`adp_tracker.core.settings.check_value` like every setting and scenario key:
    ``min_value`` .. ``max_value`` (``min_exclusive``: strictly above the minimum; None:
    unbounded), ``finite`` (no ±inf), ``choices`` (and ``also_pattern``) of a string,
    ``lengths`` of a list. An empty list default declares a list of numbers (DOUBLE_ARRAY).
    """

    name: str
    default: ParamValue
    description: str
    min_value: float | None = None
    max_value: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False
    #: a string matching this regular expression is allowed besides ``choices``
    also_pattern: str = ''
    unit: str = ''
    min_exclusive: bool = False
    finite: bool = False
    lengths: tuple[int, ...] = ()

    @classmethod
    def from_spec(cls, name: str, default: ParamValue, spec: FieldSpec, *,
                  read_only: bool = False) -> Param:
        """The parameter of a described setting (its description, unit and allowed values)."""
        return cls(name, default, spec.description, spec.min_value, spec.max_value,
                   spec.choices, read_only, spec.also_pattern, spec.unit, spec.min_exclusive,
                   spec.finite, spec.lengths)

    @property
    def spec(self) -> FieldSpec:
        """The allowed values as a :class:`~adp_tracker.core.settings.FieldSpec`."""
        return FieldSpec(self.description, self.unit, self.min_value, self.max_value,
                         self.min_exclusive, self.finite, self.choices, self.lengths,
                         self.also_pattern)

    @property
    def ros_type(self) -> Parameter.Type:
        """The declared ROS type (an empty list: a list of numbers)."""
        if isinstance(self.default, list | tuple) and not self.default:
            return Parameter.Type.DOUBLE_ARRAY
        return Parameter.Type.from_parameter_value(self.default)

    def descriptor(self) -> ParameterDescriptor:
        """A `ParameterDescriptor`: type, description [unit], constraints and range.

        Every number has a range (±inf where unbounded; inclusive: the exact rule, e.g.
        ``> 0``, is in the constraints text).
        """
        text = self.description + (f' [{self.unit}]' if self.unit else '')
        desc = ParameterDescriptor(name=self.name, type=self.ros_type.value, description=text,
                                   read_only=self.read_only,
                                   additional_constraints=self.spec.constraints(
                                       self.ros_type == Parameter.Type.DOUBLE_ARRAY))
        lo = -math.inf if self.min_value is None else self.min_value
        hi = math.inf if self.max_value is None else self.max_value
        if self.ros_type == Parameter.Type.INTEGER:
            desc.integer_range = [IntegerRange(from_value=int(max(lo, _INT64[0])),
                                               to_value=int(min(hi, _INT64[1])), step=1)]
        elif self.ros_type == Parameter.Type.DOUBLE:
            desc.floating_point_range = [
                FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
        return desc

    def check(self, value: object) -> None:
        """Raise ValueError naming the parameter and the reason if ``value`` is not allowed."""
        check_value(self.name, value, self.default, self.spec)

    def widened(self, value: object) -> int | float | list[float] | None:
        """An integer given for a double (or integers for a list of doubles) as doubles.

        And a whole double (``3.0``) given for an integer as that integer. None when ``value``
        is none of these; an empty list of any type is an empty list of doubles.
        """
        if self.ros_type == Parameter.Type.DOUBLE and _is_int(value):
            return float(value)  # type: ignore[arg-type]  # an int (checked)
        if self.ros_type == Parameter.Type.INTEGER and isinstance(value, float) \
                and value.is_integer():
            return int(value)
        if self.ros_type == Parameter.Type.DOUBLE_ARRAY and isinstance(
                value, list | tuple | array.array) and all(_is_int(v) for v in value):
            return [float(v) for v in value]
        return None


#: the range of a ROS INTEGER parameter (int64) where a bound is not given
_INT64 = (-2**63, 2**63 - 1)


#: the node attribute holding the parameters :func:`declare_params` declared on it (read by
#: its pre-set callback): state of the node, not of this module
_DECLARED_ATTR = '_adp_tracker_declared_params'


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def declare_params(node: Node, params: Sequence[Param]) -> dict[str, Any]:
    """Declare ``params`` on ``node`` and return their values.

    Each is declared with its type and :meth:`Param.descriptor`; an integer given for a double
    parameter (``-p critic.eta:=100``, a params file's ``eta: 100``, ``ros2 param set ... 100``
    at runtime: a pre-set callback) is taken as that double, a whole double for an integer
    (``3.0``) as that integer; a fraction for an integer is refused with a hint (``write 3
    or 4``; at runtime rclpy's own 'Wrong parameter type'). rclpy refuses out-of-range numbers
    (its ParameterException subclasses); a value of another type and one :meth:`Param.check`
    refuses (choices, NaN, exclusive bounds) raise ValueError naming the parameter and why.
    """
    # values are heterogeneous (numbers, strings, tuples): each node reads its own by name
    values: dict[str, Any] = {}
    declared: dict[str, Param] | None = getattr(node, _DECLARED_ATTR, None)
    first = declared is None
    if declared is None:
        declared = {}
        setattr(node, _DECLARED_ATTR, declared)
    for param in params:
        value = _plain(_declare(node, param))
        param.check(value)
        values[param.name] = value
        declared[param.name] = param
    if first:  # one callback per node: rclpy concatenates what each pre-set callback returns
        node.add_pre_set_parameters_callback(lambda changes: _widen(declared, changes))
    return values


def _declare(node: Node, param: Param) -> object:
    """Declare ``param``; its value (an integer override of a double converted)."""
    try:
        if param.default != () and param.default != []:
            return node.declare_parameter(param.name, param.default, param.descriptor()).value
        value = node.declare_parameter(param.name, Parameter.Type.DOUBLE_ARRAY,
                                       param.descriptor()).value
    except InvalidParameterTypeException:
        # a value of another type was given: read it (declared untyped, then undeclared) and
        # declare the double it stands for, or refuse it with the reason
        given = node.declare_parameter(param.name, None,
                                       ParameterDescriptor(dynamic_typing=True)).value
        node.undeclare_parameter(param.name)
        value = param.widened(given)
        if value is None:
            if param.ros_type == Parameter.Type.INTEGER and isinstance(given, float):
                raise ValueError(f'{param.name}: must be a whole number (an integer '
                                 f'parameter), got {given!r}: write {math.floor(given)} or '
                                 f'{math.ceil(given)}') from None
            coerce(param.name, given, _plain(param.default))  # raises with the reason
            raise ValueError(f'{param.name}: must be a {param.ros_type.name.lower()}, '
                             f'got {given!r}') from None
        if value or param.ros_type in (Parameter.Type.DOUBLE, Parameter.Type.INTEGER):
            return node.declare_parameter(param.name, value, param.descriptor(),
                                          ignore_override=True).value
        node.declare_parameter(param.name, Parameter.Type.DOUBLE_ARRAY, param.descriptor(),
                               ignore_override=True)
        value = None
    if value is None:  # rclpy cannot declare an empty typed list: set it once declared
        result = node.set_parameters([Parameter(param.name, Parameter.Type.DOUBLE_ARRAY, [])])
        if not result[0].successful:
            raise ValueError(f'{param.name}: cannot hold its default []: {result[0].reason}')
        value = []
    return value


def _widen(declared: Mapping[str, Param], changes: list[Parameter]) -> list[Parameter]:
    """Pre-set callback: an integer set on a double becomes a double, a whole double an int.

    Anything else of another type is refused by rclpy ('Wrong parameter type').
    """
    out = []
    for change in changes:
        param = declared.get(change.name)
        value = None if param is None or change.type_ == param.ros_type \
            else param.widened(change.value)
        out.append(change if value is None or param is None
                   else Parameter(change.name, param.ros_type, value))
    return out


def _plain(value: object) -> Any:
    """Parameter value as plain Python: arrays become tuples, unset arrays become ()."""
    if value is None:
        return ()
    if isinstance(value, bool | int | float | str):
        return value
    return tuple(value)  # type: ignore[arg-type]  # a list or array.array from rclpy


def on_set_validator(
    node: Node,
    params: Sequence[Param],
    validate: Callable[[dict[str, Any]], None] | None = None,
) -> Callable[[list[Parameter]], SetParametersResult]:
    """A set-parameters callback that checks each value, then the merged set with ``validate``.

    ``validate`` gets every declared value with the proposed changes applied and raises
    ValueError to refuse them; the reason is returned to the caller of set_parameters.
    """
    by_name = {param.name: param for param in params}

    def callback(changes: list[Parameter]) -> SetParametersResult:
        merged = {name: _plain(node.get_parameter(name).value) for name in by_name}
        try:
            for change in changes:
                if change.name in by_name:
                    value = _plain(change.value)
                    by_name[change.name].check(value)
                    merged[change.name] = value
            if validate is not None:
                validate(merged)
        except (ValueError, TypeError) as exc:
            node.get_logger().warning(f'parameter change refused: {exc}')
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    return callback
