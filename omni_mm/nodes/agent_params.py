# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Declare a node's ROS parameters from its frozen dataclass, and validate run-time changes.

One ROS parameter per dataclass field, with the field's description and range in the
:class:`rcl_interfaces.msg.ParameterDescriptor`; ``read_only`` unless the field is ``dynamic``.
A ``ros2 param set`` is accepted only when the whole dataclass still validates; the reason of a
refusal names the parameter, the value and the range.
"""

import dataclasses
from typing import Any, Callable, List, Type, TypeVar

from omni_mm.params import ConfigError, fields, to_mapping
from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

T = TypeVar('T')


def _descriptor(f: dataclasses.Field, hint: Any) -> ParameterDescriptor:
    meta = f.metadata
    text = meta.get('description', '')
    if meta.get('unit'):
        text += f' [{meta["unit"]}]'
    if meta.get('choices'):
        text += f' (one of {", ".join(map(str, meta["choices"]))})'
    desc = ParameterDescriptor(description=text, read_only=not meta.get('dynamic', False))
    low, high = meta.get('low'), meta.get('high')
    if hint is float and (low is not None or high is not None):
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(low if low is not None else -1e308),
            to_value=float(high if high is not None else 1e308), step=0.0)]
    elif hint is int and (low is not None or high is not None):
        desc.integer_range = [IntegerRange(
            from_value=int(low if low is not None else -2 ** 62),
            to_value=int(high if high is not None else 2 ** 62), step=0)]
    return desc


def _ros_value(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def _array_type(hint: Any) -> Parameter.Type:
    text = str(hint)
    if 'str' in text:
        return Parameter.Type.STRING_ARRAY
    if 'int' in text:
        return Parameter.Type.INTEGER_ARRAY
    return Parameter.Type.DOUBLE_ARRAY


def declare_dataclass(node: Node, cls: Type[T]) -> T:
    """
    Declare one parameter per field of ``cls`` on ``node`` and return the validated values.

    :raises ConfigError: naming the parameter when a given value is invalid (wrong type, out of
        the descriptor's range, or rejected by the dataclass' validation)
    """
    defaults = cls()
    values = {}
    for f, hint in fields(cls):
        default = getattr(defaults, f.name)
        desc = _descriptor(f, hint)
        try:
            if isinstance(default, tuple) and not default:
                # an empty list has no ROS type: declare the type, keep the default when unset
                value = node.declare_parameter(f.name, _array_type(hint), desc).value
                values[f.name] = default if value is None else tuple(value)
            else:
                values[f.name] = node.declare_parameter(f.name, _ros_value(default), desc).value
        except InvalidParameterValueException as error:
            raise ConfigError(f'{f.name}: {error}') from None
        except InvalidParameterTypeException:
            raise ConfigError(f'{f.name}: expected a {type(_ros_value(default)).__name__} like '
                              f'{_ros_value(default)!r} (write 1.0, not 1, for a float)') from None
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


def on_change(node: Node, cls: Type[T], current: Callable[[], T],
              apply: Callable[[T], None]) -> None:
    """
    Validate run-time parameter changes against ``cls`` and hand the new values to ``apply``.

    :param current: returns the values in force
    :param apply: receives the new, validated values
    """
    names = {f.name for f, _ in fields(cls)}

    def callback(params: List[Parameter]) -> SetParametersResult:
        data = to_mapping(current())
        for p in params:
            if p.name not in names:
                continue
            value = p.value
            data[p.name] = tuple(value) if isinstance(value, (list, tuple)) else value
        try:
            new = cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})
        except (ConfigError, TypeError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        apply(new)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(callback)
