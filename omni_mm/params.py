# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Validated, frozen parameter dataclasses: one source of names, defaults, units and ranges.

Every configurable value of the project is a field of a frozen dataclass declared with
:func:`param`. The same declaration serves the YAML files in ``config/`` (loaded with
:func:`from_mapping`, unknown keys rejected), the ROS parameters of the nodes (declared from
:func:`describe`), and validation (:func:`validate`), so a typo or an out-of-range value is an
error naming the field, the value and the allowed range.

Pure Python: no ROS import here.
"""

import dataclasses
import math
from pathlib import Path
import typing
from typing import Any, Dict, Iterator, Mapping, Optional, Sequence, Tuple, Type, TypeVar

import yaml

T = TypeVar('T')


class ConfigError(ValueError):
    """A configuration value is missing, unknown, mistyped or out of range."""


def param(default: Any, description: str, *, unit: str = '',
          low: Optional[float] = None, high: Optional[float] = None,
          low_open: bool = False, high_open: bool = False,
          choices: Optional[Sequence[Any]] = None, length: Optional[int] = None,
          min_length: Optional[int] = None, dynamic: bool = False) -> Any:
    """
    Declare a dataclass field with documentation and validation metadata.

    :param default: default value (tuples for sequences, so the dataclass stays hashable)
    :param description: one-line meaning, shown by ``ros2 param describe``
    :param unit: SI unit of the value (REP 103), empty when dimensionless
    :param low: lower bound (inclusive unless ``low_open``), applied to every element
    :param high: upper bound (inclusive unless ``high_open``), applied to every element
    :param choices: allowed values for strings
    :param length: exact length for sequences
    :param min_length: minimal length for sequences
    :param dynamic: the value may be changed while a node runs (``ros2 param set``)
    """
    meta = {'description': description, 'unit': unit, 'low': low, 'high': high,
            'low_open': low_open, 'high_open': high_open,
            'choices': tuple(choices) if choices else None, 'length': length,
            'min_length': min_length, 'dynamic': dynamic}
    if isinstance(default, (list, tuple)):
        value = tuple(default)
        return dataclasses.field(default_factory=lambda: value, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _range_text(meta: Mapping[str, Any]) -> str:
    low, high = meta.get('low'), meta.get('high')
    left = '(' if meta.get('low_open') else '['
    right = ')' if meta.get('high_open') else ']'
    return (f'{left}{"-inf" if low is None else low}, '
            f'{"inf" if high is None else high}{right}')


def _check_number(name: str, value: Any, meta: Mapping[str, Any], kind: type) -> Any:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f'{name}: expected a number, got {value!r}')
    if kind is int:
        if isinstance(value, float) and not value.is_integer():
            raise ConfigError(f'{name}: expected an integer, got {value!r}')
        value = int(value)
    else:
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f'{name}: must be finite, got {value!r}')
    low, high = meta.get('low'), meta.get('high')
    if low is not None and (value < low or (meta.get('low_open') and value == low)):
        raise ConfigError(f'{name}: {value!r} is out of range {_range_text(meta)}')
    if high is not None and (value > high or (meta.get('high_open') and value == high)):
        raise ConfigError(f'{name}: {value!r} is out of range {_range_text(meta)}')
    return value


def _element_type(hint: Any) -> Tuple[type, Optional[type]]:
    """Return (outer type, element type) of a field's type hint."""
    origin = typing.get_origin(hint)
    if origin in (tuple, list, Sequence, typing.Sequence):
        args = [a for a in typing.get_args(hint) if a is not Ellipsis]
        return tuple, (args[0] if args else float)
    return hint, None


def check_value(name: str, value: Any, hint: Any, meta: Mapping[str, Any]) -> Any:
    """Validate and normalise one value against its field's type hint and metadata."""
    outer, element = _element_type(hint)
    if element is not None:
        if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
            raise ConfigError(f'{name}: expected a list, got {value!r}')
        if meta.get('length') is not None and len(value) != meta['length']:
            raise ConfigError(f'{name}: expected {meta["length"]} values, got {len(value)}')
        if meta.get('min_length') is not None and len(value) < meta['min_length']:
            raise ConfigError(
                f'{name}: expected at least {meta["min_length"]} values, got {len(value)}')
        return tuple(check_value(f'{name}[{i}]', v, element, meta) for i, v in enumerate(value))
    if outer is bool:
        if not isinstance(value, bool):
            raise ConfigError(f'{name}: expected true or false, got {value!r}')
        return value
    if outer in (int, float):
        return _check_number(name, value, meta, outer)
    if outer is str:
        if not isinstance(value, str):
            raise ConfigError(f'{name}: expected a string, got {value!r}')
        if meta.get('choices') and value not in meta['choices']:
            raise ConfigError(f'{name}: {value!r} is not one of {list(meta["choices"])}')
        return value
    if dataclasses.is_dataclass(outer):
        if isinstance(value, outer):
            return value
        if not isinstance(value, Mapping):
            raise ConfigError(f'{name}: expected a mapping, got {value!r}')
        return from_mapping(outer, value, where=name)
    return value


def fields(cls: Type[Any]) -> Iterator[Tuple[dataclasses.Field, Any]]:
    """Yield (field, resolved type hint) for every field of a parameter dataclass."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        yield f, hints[f.name]


def validate(obj: T, where: str = '') -> T:
    """
    Check every field of a parameter dataclass instance; return it, normalised.

    Call it from ``__post_init__`` so an instance can never hold an invalid value.
    """
    prefix = f'{where}.' if where else ''
    for f, hint in fields(type(obj)):
        value = check_value(prefix + f.name, getattr(obj, f.name), hint, f.metadata)
        object.__setattr__(obj, f.name, value)
    return obj


def from_mapping(cls: Type[T], data: Optional[Mapping[str, Any]], where: str = '') -> T:
    """
    Build a parameter dataclass from a mapping, rejecting unknown keys.

    Missing keys take their defaults. Nested dataclass fields take nested mappings.
    :raises ConfigError: naming ``where.key`` for an unknown key or an invalid value
    """
    data = dict(data or {})
    if not isinstance(data, dict):
        raise ConfigError(f'{where or cls.__name__}: expected a mapping')
    known = {f.name: (f, hint) for f, hint in fields(cls)}
    prefix = f'{where}.' if where else ''
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ConfigError(f'{prefix}{unknown[0]}: unknown parameter '
                          f'(known: {", ".join(sorted(known))})')
    kwargs = {}
    for key, value in data.items():
        f, hint = known[key]
        kwargs[key] = check_value(prefix + key, value, hint, f.metadata)
    try:
        obj = cls(**kwargs)
    except ConfigError as error:
        raise ConfigError(f'{prefix}{error}' if where and not str(error).startswith(where)
                          else str(error)) from None
    return obj


def to_mapping(obj: Any) -> Dict[str, Any]:
    """Return the plain-data (YAML/JSON ready) form of a parameter dataclass."""
    out = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            value = to_mapping(value)
        elif isinstance(value, tuple):
            value = list(value)
        out[f.name] = value
    return out


def describe(cls: Type[Any]) -> Dict[str, Dict[str, Any]]:
    """Return name -> metadata (description, unit, range, dynamic) for every field."""
    return {f.name: dict(f.metadata) for f, _ in fields(cls)}


def leaves(cls: Type[Any], prefix: str = '') -> Iterator[Tuple[str, dataclasses.Field, Any]]:
    """
    Yield (dotted name, field, type hint) for every value field, groups walked into.

    A field whose type is a dataclass is a group: its fields are ``<group>.<field>``.
    """
    for f, hint in fields(cls):
        if dataclasses.is_dataclass(hint):
            yield from leaves(hint, f'{prefix}{f.name}.')
        else:
            yield prefix + f.name, f, hint


def nest(values: Mapping[str, Any]) -> Dict[str, Any]:
    """Return the nested mapping of dotted names (``{'a.b': 1}`` -> ``{'a': {'b': 1}}``)."""
    out: Dict[str, Any] = {}
    for name, value in values.items():
        *groups, key = name.split('.')
        where = out
        for group in groups:
            where = where.setdefault(group, {})
        where[key] = value
    return out


def replace_values(obj: T, values: Mapping[str, Any]) -> T:
    """
    Return a validated copy of ``obj`` with the values of dotted names replaced.

    ``replace_values(params, {'search.lane_spacing_m': 2.0, 'seed': 3})``; lists become tuples.
    :raises ConfigError: naming the dotted parameter for an unknown name or an invalid value
    """
    data = to_mapping(obj)
    for name, value in values.items():
        *groups, key = name.split('.')
        where = data
        for group in groups:
            where = where.get(group) if isinstance(where, dict) else None
            if not isinstance(where, dict):
                raise ConfigError(f'{name}: unknown parameter (no group {group!r})')
        if key not in where:
            raise ConfigError(f'{name}: unknown parameter')
        if isinstance(where[key], dict):
            raise ConfigError(f'{name}: a group of parameters, not a value ({name}.<field>)')
        where[key] = value
    return from_mapping(type(obj), data)


def parse_assignments(items: Sequence[str], flag: str) -> Dict[str, Any]:
    """
    Return ``{name: value}`` from ``NAME:=VALUE`` command-line items (values read as YAML).

    :param flag: the option they came with, for the messages (``--sim-param``)
    :raises ConfigError: on an item without ``:=`` or a name, or a value that is not YAML
    """
    values: Dict[str, Any] = {}
    for item in items:
        name, sep, text = item.partition(':=')
        if not sep or not name:
            raise ConfigError(f'{flag} {item!r}: expected NAME:=VALUE')
        try:
            values[name] = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ConfigError(f'{flag} {item!r}: the value is not valid YAML') from None
    return values


def load_yaml(path: Path) -> Any:
    """
    Load a YAML file; a syntax error becomes a :class:`ConfigError` naming the file and line.

    :raises ConfigError: when the file is missing or is not valid YAML
    """
    path = Path(path)
    try:
        with open(path, encoding='utf-8') as stream:
            return yaml.safe_load(stream)
    except FileNotFoundError:
        raise ConfigError(f'{path}: no such file') from None
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        where = f':{mark.line + 1}:{mark.column + 1}' if mark else ''
        problem = getattr(error, 'problem', None) or str(error)
        raise ConfigError(f'{path}{where}: invalid YAML: {problem}') from None


def load_node_params(cls: Type[T], path: Path, node: str) -> T:
    """
    Load the ``ros__parameters`` section of ``node`` from a ROS parameter YAML file.

    The section may be keyed ``<node>:`` or, as the shipped files are so that they apply to a
    node in any namespace (``--params-file`` with ``-r __ns:=/robot1``), ``/**/<node>:``.
    """
    data = load_yaml(path) or {}
    section = None
    for key in (f'/**/{node}', node, f'/{node}'):
        try:
            section = data[key]['ros__parameters']
            break
        except (KeyError, TypeError):
            continue
    if section is None:
        raise ConfigError(f'{path}: no "/**/{node}: ros__parameters:" section')
    try:
        return from_mapping(cls, section, where=node)
    except ConfigError as error:
        raise ConfigError(f'{path}: {error}') from None
