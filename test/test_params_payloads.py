# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Tests of the parameter dataclass helpers (the payload codec: test_msgs.py)."""

import dataclasses
import re
from typing import Tuple

from omni_mm.params import ConfigError, from_mapping, leaves, load_node_params, load_yaml, nest
from omni_mm.params import param, replace_values, to_mapping, validate
import pytest


@dataclasses.dataclass(frozen=True)
class Inner:
    gain: float = param(1.0, 'a gain', low=0.0, low_open=True)


@dataclasses.dataclass(frozen=True)
class Example:
    rate_hz: float = param(10.0, 'tick rate', unit='Hz', low=0.0, low_open=True, high=1000.0)
    count: int = param(3, 'how many', low=1)
    lengths_m: Tuple[float, ...] = param((0.4, 0.3), 'links', unit='m', low=0.0, min_length=2)
    mode: str = param('kinematic', 'control mode', choices=('kinematic', 'dynamic'))
    enabled: bool = param(True, 'on/off')
    inner: Inner = dataclasses.field(default_factory=Inner)

    def __post_init__(self):
        validate(self)


def test_defaults_and_round_trip():
    example = from_mapping(Example, {})
    assert example == Example()
    assert from_mapping(Example, to_mapping(example)) == example
    assert from_mapping(Example, {'lengths_m': [1, 2, 3]}).lengths_m == (1.0, 2.0, 3.0)


@pytest.mark.parametrize('data, message', [
    ({'rate_hz': 0.0}, 'rate_hz: 0.0 is out of range (0.0, 1000.0]'),
    ({'rate_hz': 2000}, 'rate_hz: 2000.0 is out of range'),
    ({'rate_hz': float('nan')}, 'rate_hz: must be finite'),
    ({'rate_hz': 'fast'}, "rate_hz: expected a number, got 'fast'"),
    ({'rate_hz': True}, 'rate_hz: expected a number, got True'),
    ({'count': 2.5}, 'count: expected an integer'),
    ({'count': 0}, 'count: 0 is out of range [1, inf]'),
    ({'lengths_m': [0.4]}, 'lengths_m: expected at least 2 values, got 1'),
    ({'lengths_m': [0.4, -1.0]}, 'lengths_m[1]: -1.0 is out of range'),
    ({'lengths_m': 0.4}, 'lengths_m: expected a list'),
    ({'mode': 'fuzzy'}, "mode: 'fuzzy' is not one of ['kinematic', 'dynamic']"),
    ({'enabled': 'yes'}, "enabled: expected true or false, got 'yes'"),
    ({'rate_hzz': 5.0}, 'rate_hzz: unknown parameter (known: count, enabled'),
    ({'inner': {'gain': -1.0}}, 'inner.gain: -1.0 is out of range (0.0, inf]'),
    ({'inner': {'gian': 1.0}}, 'inner.gian: unknown parameter'),
])
def test_invalid_values_name_the_field(data, message):
    with pytest.raises(ConfigError) as error:
        from_mapping(Example, data)
    assert message in str(error.value)


def test_a_group_is_walked_into_by_dotted_names():
    names = [name for name, _, _ in leaves(Example)]
    assert names == ['rate_hz', 'count', 'lengths_m', 'mode', 'enabled', 'inner.gain']
    changed = replace_values(Example(), {'inner.gain': 2, 'lengths_m': [1.0, 2.0]})
    assert changed.inner.gain == 2.0 and changed.lengths_m == (1.0, 2.0)
    assert changed.rate_hz == Example().rate_hz and replace_values(changed, {}) == changed
    assert nest({'inner.gain': 2.0, 'count': 4}) == {'inner': {'gain': 2.0}, 'count': 4}


@pytest.mark.parametrize('values, message', [
    ({'inner.gain': 0.0}, 'inner.gain: 0.0 is out of range (0.0, inf]'),
    ({'inner.gains': 1.0}, 'inner.gains: unknown parameter'),
    ({'outer.gain': 1.0}, "outer.gain: unknown parameter (no group 'outer')"),
    ({'inner': 1.0}, 'inner: a group of parameters'),
    ({'count': 0}, 'count: 0 is out of range'),
])
def test_a_dotted_change_is_validated_and_named(values, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        replace_values(Example(), values)


def test_direct_construction_is_validated_too():
    with pytest.raises(ConfigError, match='count'):
        Example(count=-1)


def test_yaml_errors_name_file_and_line(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('a: [1, 2\nb: 3\n')
    with pytest.raises(ConfigError, match=r'bad\.yaml:\d+:\d+: invalid YAML'):
        load_yaml(bad)
    with pytest.raises(ConfigError, match='no such file'):
        load_yaml(tmp_path / 'missing.yaml')


def test_node_section(tmp_path):
    file = tmp_path / 'node.yaml'
    file.write_text('example:\n  ros__parameters:\n    count: 7\n')
    assert load_node_params(Example, file, 'example').count == 7
    with pytest.raises(ConfigError, match=re.escape('no "/**/other: ros__parameters:" section')):
        load_node_params(Example, file, 'other')
    file.write_text('example:\n  ros__parameters:\n    count: -7\n')
    with pytest.raises(ConfigError, match=r'node\.yaml: example\.count: -7'):
        load_node_params(Example, file, 'example')
