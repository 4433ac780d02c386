"""Declaring node parameters with descriptors and ranges; out-of-range values refused with a clear message."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterValueException, ParameterException
from rclpy.node import Node


@dataclass(frozen=True)
class Param:
    """One parameter: name, default (its type is the parameter's), description with unit, optional [low, high]."""

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()


class ParameterError(ValueError):
    """A parameter value the node refuses."""


def _descriptor(spec: Param) -> ParameterDescriptor:
    description = spec.description + (f" (one of {list(spec.choices)})" if spec.choices else "")
    descriptor = ParameterDescriptor(description=description)
    if spec.low is not None and isinstance(spec.default, float):
        descriptor.floating_point_range = [FloatingPointRange(from_value=spec.low, to_value=spec.high, step=0.0)]
    elif spec.low is not None and isinstance(spec.default, int) and not isinstance(spec.default, bool):
        descriptor.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)]
    return descriptor


def declare_parameters(node: Node, specs: list[Param]) -> dict[str, Any]:
    """Declare every parameter on ``node`` and return their values; raise ParameterError naming the bad one."""
    values: dict[str, Any] = {}
    for spec in specs:
        try:
            value = node.declare_parameter(spec.name, spec.default, _descriptor(spec)).value
        except (InvalidParameterValueException, ParameterException) as error:
            bounds = f" [{spec.low}, {spec.high}]" if spec.low is not None else ""
            raise ParameterError(f"parameter '{spec.name}'{bounds}: {error}") from None
        if spec.choices and value not in spec.choices:
            raise ParameterError(f"parameter '{spec.name}' must be one of {list(spec.choices)}, got {value!r}")
        values[spec.name] = value
    return values
