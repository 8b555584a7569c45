"""Shared rclpy plumbing: QoS profiles, declared-and-validated parameters, `main()` runner."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import math
import sys
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

__all__ = ['LATCHED_QOS', 'RELIABLE_QOS', 'Param', 'ParamValue', 'declare_params',
           'labelled_array', 'on_set_validator', 'spin_node']

#: what a parameter holds once read back as plain Python (arrays as tuples, unset as ())
ParamValue = bool | int | float | str | tuple[float, ...] | tuple[str, ...] | list[float]

# Commands and odometry: reliable, keep last 10.
RELIABLE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
# The reference path: latched (late subscribers get the last one).
LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


@dataclass(frozen=True)
class Param:
    """One declared parameter: default, description, and its range or allowed values."""

    name: str
    default: ParamValue
    description: str
    min_value: float | None = None
    max_value: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False
    unit: str = ''

    def descriptor(self) -> ParameterDescriptor:
        """A `ParameterDescriptor` with the range (ints and floats) and allowed values."""
        text = self.description + (f' [{self.unit}]' if self.unit else '')
        desc = ParameterDescriptor(name=self.name, description=text, read_only=self.read_only)
        if self.choices:
            desc.additional_constraints = 'one of: ' + ', '.join(self.choices)
        if self.min_value is not None or self.max_value is not None:
            lo = -math.inf if self.min_value is None else self.min_value
            hi = math.inf if self.max_value is None else self.max_value
            if isinstance(self.default, bool):
                pass
            elif isinstance(self.default, int):
                desc.integer_range = [IntegerRange(
                    from_value=int(max(lo, -(2**62))), to_value=int(min(hi, 2**62)), step=1)]
            elif isinstance(self.default, float):
                desc.floating_point_range = [
                    FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
            if lo != -math.inf or hi != math.inf:
                desc.additional_constraints = (
                    desc.additional_constraints + f' range [{lo}, {hi}]').strip()
        return desc

    def check(self, value: object) -> None:
        """Raise ValueError naming the parameter if ``value`` is not allowed."""
        if self.choices and value not in self.choices:
            raise ValueError(f'{self.name}: {value!r} is not one of {list(self.choices)}')
        if isinstance(value, float) and math.isnan(value):
            raise ValueError(f'{self.name}: NaN is not allowed')
        if isinstance(value, int | float) and not isinstance(value, bool):
            if self.min_value is not None and value < self.min_value:
                raise ValueError(f'{self.name}: {value} is below the minimum {self.min_value}')
            if self.max_value is not None and value > self.max_value:
                raise ValueError(f'{self.name}: {value} is above the maximum {self.max_value}')


def declare_params(node: Node, params: Sequence[Param]) -> dict[str, Any]:
    """Declare ``params`` on ``node`` and return their values.

    rclpy itself refuses wrong types and out-of-range numbers (its ParameterException
    subclasses); this adds the allowed-values check and NaN, raising ValueError with a
    message that names the parameter.
    """
    # values are heterogeneous (numbers, strings, tuples): each node reads its own by name
    values: dict[str, Any] = {}
    for param in params:
        default: ParamValue | None = param.default
        descriptor = param.descriptor()
        if isinstance(default, list | tuple) and not default:
            # an empty list has no ROS type of its own: leave it unset (= "use the default")
            # and dynamically typed, so a list of numbers can be set later
            default, descriptor.dynamic_typing = None, True
        value = node.declare_parameter(param.name, default, descriptor).value
        value = _plain(value)
        param.check(value)
        values[param.name] = value
    return values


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


def labelled_array(labels: Sequence[str], values: Sequence[float]) -> Float64MultiArray:
    """A Float64MultiArray whose single dimension's label lists the entries' names."""
    msg = Float64MultiArray()
    n = len(values)
    msg.layout.dim = [MultiArrayDimension(label=','.join(labels), size=n, stride=n)]
    msg.data = [float(v) for v in values]
    return msg


def spin_node(node_factory: Callable[[], Node], args: list[str] | None = None) -> None:
    """Jazzy `main()`: init, spin until Ctrl-C or external shutdown, then clean up.

    A node that refuses its parameters (ValueError, rclpy's ParameterException) ends the
    process with one line naming the reason and exit status 2, not a traceback.
    """
    rclpy.init(args=args)
    node = None
    try:
        node = node_factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, ParameterException) as exc:
        print(f'error: {type(exc).__name__}: {exc}', file=sys.stderr)
        raise SystemExit(2) from None
    except RuntimeError:
        # rclpy's RCLError (a RuntimeError; not in its public API) after the context went
        # away on Ctrl-C is the normal end; anything while the context is alive is real
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
