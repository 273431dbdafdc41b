# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Tests of the parameter dataclass helpers and of the JSON payload codec."""

import dataclasses
import json
import math
from typing import Tuple

from omni_mm.io import payloads
from omni_mm.params import ConfigError, from_mapping, load_node_params, load_yaml, param
from omni_mm.params import to_mapping, validate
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
    with pytest.raises(ConfigError, match='no "other: ros__parameters:" section'):
        load_node_params(Example, file, 'other')
    file.write_text('example:\n  ros__parameters:\n    count: -7\n')
    with pytest.raises(ConfigError, match=r'node\.yaml: example\.count: -7'):
        load_node_params(Example, file, 'example')


@pytest.fixture
def schema_folder(tmp_path, monkeypatch):
    (tmp_path / 'probe.schema.json').write_text(json.dumps({
        '$schema': 'https://json-schema.org/draft/2020-12/schema',
        'type': 'object', 'additionalProperties': False,
        'required': ['version', 'value'],
        'properties': {'version': {'const': 1}, 'value': {'type': 'number'}},
    }))
    monkeypatch.setattr(payloads, 'schema_dir', lambda: tmp_path)
    payloads._validator.cache_clear()
    yield tmp_path
    payloads._validator.cache_clear()


def test_payload_round_trip(schema_folder):
    text = payloads.encode('probe', {'version': 1, 'value': 2.5})
    assert payloads.decode('probe', text) == {'version': 1, 'value': 2.5}


@pytest.mark.parametrize('text, message', [
    ('{"version": 1, "value": 2', 'invalid JSON'),
    ('{"version": 1, "value": NaN}', 'NaN is not allowed'),
    ('{"version": 2, "value": 1}', 'version'),
    ('{"version": 1}', "'value' is a required property"),
    ('{"version": 1, "value": 1, "extra": 0}', 'Additional properties'),
    ('[1, 2]', 'is not of type'),
])
def test_bad_payloads_raise_payload_error(schema_folder, text, message):
    with pytest.raises(payloads.PayloadError, match=message):
        payloads.decode('probe', text)


def test_encode_rejects_nan_and_unknown_kind(schema_folder):
    with pytest.raises(payloads.PayloadError, match='NaN'):
        payloads.encode('probe', {'version': 1, 'value': math.nan})
    with pytest.raises(payloads.PayloadError, match="unknown payload kind 'nope'"):
        payloads.decode('nope', '{}')
