# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Declare a node's ROS parameters from its frozen dataclass, and validate run-time changes.

One ROS parameter per dataclass field, with the field's description and range in the
:class:`rcl_interfaces.msg.ParameterDescriptor`; ``read_only`` unless the field is ``dynamic``.
A ``ros2 param set`` is accepted only when the whole dataclass still validates; the reason of a
refusal names the parameter, the value and the range. A dataclass of dataclasses (the robot
model, the control laws) is declared as nested parameters: ``robot.arm.lengths_m``,
``control.obstacle.influence_m`` (:func:`declare_nested`); a node's own dataclass may group
its fields likewise (``search.lane_spacing_m`` of action_selection, :func:`declare_dataclass`).
"""

import dataclasses
from typing import Any, Callable, Collection, Dict, List, Type, TypeVar

from omni_mm.params import ConfigError, fields, from_mapping, leaves, replace_values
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


def _declare_field(node: Node, name: str, f: dataclasses.Field, hint: Any, default: Any) -> Any:
    """Declare one parameter ``name`` for field ``f``; return its value (tuples for lists)."""
    desc = _descriptor(f, hint)
    try:
        if isinstance(default, tuple) and not default:
            # an empty list has no ROS type: declare the type, keep the default when unset
            value = node.declare_parameter(name, _array_type(hint), desc).value
            return default if value is None else tuple(value)
        value = node.declare_parameter(name, _ros_value(default), desc).value
    except InvalidParameterValueException as error:
        raise ConfigError(f'{name}: {error}') from None
    except InvalidParameterTypeException:
        raise ConfigError(f'{name}: expected a {type(_ros_value(default)).__name__} like '
                          f'{_ros_value(default)!r} (write 1.0, not 1, for a float)') from None
    return tuple(value) if isinstance(value, list) else value


def declare_dataclass(node: Node, cls: Type[T]) -> T:
    """
    Declare one parameter per field of ``cls`` on ``node`` and return the validated values.

    A field whose default is a dataclass is a group: its fields are declared as
    ``<group>.<field>`` (``search.lane_spacing_m``), groups within groups likewise.

    :raises ConfigError: naming the parameter when a given value is invalid (wrong type, out of
        the descriptor's range, or rejected by the dataclass' validation)
    """
    return from_mapping(cls, _declare_values(node, cls(), ''))


def _declare_values(node: Node, defaults: Any, prefix: str) -> Dict[str, Any]:
    values: Dict[str, Any] = {}
    for f, hint in fields(type(defaults)):
        name = prefix + f.name
        default = getattr(defaults, f.name)
        if dataclasses.is_dataclass(default):
            values[f.name] = _declare_values(node, default, name + '.')
        else:
            values[f.name] = _declare_field(node, name, f, hint, default)
    return values


def declare_params(node: Node, cls: Type[T]) -> T:
    """
    Declare one ROS parameter per field of ``cls`` (with descriptors) and return it validated.

    :raises ConfigError: naming the parameter, for a value out of range or of the wrong type
    """
    try:
        return declare_dataclass(node, cls)
    except InvalidParameterValueException as error:
        raise ConfigError(str(error)) from None
    except InvalidParameterTypeException as error:
        raise ConfigError(f'{error} (write 1.0, not 1, for a float)') from None


def declare_nested(node: Node, cls: Type[T], prefix: str) -> T:
    """
    Declare a dataclass of dataclasses as nested parameters ``<prefix>.<group>.<field>``.

    The defaults are those of ``cls()``; the values are validated as a whole (a 3-link arm
    needs three masses), and the error names the parameter (``robot.arm.masses_kg: ...``).

    :param prefix: the first part of every name (``robot``)
    :raises ConfigError: naming the parameter when a given value is invalid
    """
    values = _declare_values(node, cls(), prefix + '.')
    return from_mapping(cls, values, where=prefix)


def on_change(node: Node, cls: Type[T], current: Callable[[], T],
              apply: Callable[[T], None]) -> None:
    """
    Validate run-time parameter changes against ``cls`` and hand the new values to ``apply``.

    The parameters are the dotted names of :func:`declare_dataclass` (``search.lane_spacing_m``).
    :param current: returns the values in force
    :param apply: receives the new, validated values
    """
    names = {name for name, _, _ in leaves(cls)}

    def callback(params: List[Parameter]) -> SetParametersResult:
        changes = {p.name: p.value for p in params if p.name in names}
        try:
            new = replace_values(current(), changes)
        except (ConfigError, TypeError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        apply(new)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(callback)


def declare_robot_model(node: Node) -> Any:
    """
    Declare the robot model a node works with (``robot.arm.lengths_m`` ...) and return it.

    The parameters are the fields of :class:`omni_mm.models.params.RobotParams`, read-only;
    their defaults are the 2-link robot. The mission runner gives each robot's agent its own
    model (a 3-link arm: ``robot.arm.lengths_m`` and the other arm lists with 3 values).

    :raises ConfigError: naming the parameter when a value is invalid
    """
    from omni_mm.models.params import RobotParams
    return declare_nested(node, RobotParams, 'robot')


def joint_mismatch(n_arm: int, joint_names: Collection[str]) -> str:
    """
    Return why arm joints received do not fit a model with ``n_arm`` joints ('' if they do).

    :param joint_names: the ``joint_<i>`` names of a joint_states message
    """
    names = sorted(joint_names)
    expected = [f'joint_{i + 1}' for i in range(n_arm)]
    if names == expected:
        return ''
    return (f'robot model mismatch: the model (robot.arm.lengths_m) has {n_arm} arm joints '
            f'({", ".join(expected)}), joint_states has {len(names)} '
            f'({", ".join(names) or "none"}); holding still until robot.* parameters match '
            'the robot')
