# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Tests of the parameter dataclass helpers and of the JSON payload codec."""

import dataclasses
import json
import math
import re
from typing import Tuple

import jsonschema
import numpy as np
from omni_mm import msgs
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
    with pytest.raises(ConfigError, match=re.escape('no "/**/other: ros__parameters:" section')):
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
    text = msgs.encode('probe', {'version': 1, 'value': 2.5})
    assert msgs.decode('probe', text) == {'version': 1, 'value': 2.5}


@pytest.mark.parametrize('text, message', [
    ('{"version": 1, "value": 2', 'invalid JSON'),
    ('{"version": 1, "value": NaN}', 'NaN is not allowed'),
    ('{"version": 2, "value": 1}', 'version'),
    ('{"version": 1}', "'value' is a required property"),
    ('{"version": 1, "value": 1, "extra": 0}', 'Additional properties'),
    ('[1, 2]', 'is not of type'),
])
def test_bad_payloads_raise_payload_error(schema_folder, text, message):
    with pytest.raises(msgs.PayloadError, match=message):
        msgs.decode('probe', text)


def test_encode_rejects_nan_and_unknown_kind(schema_folder):
    with pytest.raises(msgs.PayloadError, match='NaN'):
        msgs.encode('probe', {'version': 1, 'value': math.nan})
    with pytest.raises(msgs.PayloadError, match="unknown payload kind 'nope'"):
        msgs.decode('nope', '{}')


# ------------------------------------------------------------------ the compiled fast path
_KINDS = ('assignment', 'behaviour_state', 'detections', 'mission_report', 'perception',
          'reference', 'scenario', 'team_message', 'watchdog_state', 'world_state')
_POOL = (None, True, False, 0, 1, -1, 0.0, 1.0, 2.5, -1e-12, 1e12, -1e12, '', 'a', 'kinematic',
         [], {}, [0.0], [1.0, 2.0], [1.0, 2.0, 3.0], {'a': 1})


def _resolve(root, s):
    while isinstance(s, dict) and '$ref' in s:
        node = root
        for part in s['$ref'][2:].split('/'):
            node = node[part]
        s = node
    return s


def _generate(root, s, rng, depth=0):
    """Return a random instance built to (mostly) satisfy schema ``s``."""
    s = _resolve(root, s)
    if s is True or not isinstance(s, dict):
        return rng.choice(['x', 1.0])
    if 'const' in s:
        return s['const']
    if 'enum' in s:
        return s['enum'][int(rng.integers(len(s['enum'])))]
    for key in ('oneOf', 'anyOf'):
        if key in s:
            return _generate(root, s[key][int(rng.integers(len(s[key])))], rng, depth + 1)
    kinds = s.get('type', 'object' if 'properties' in s else 'number')
    kind = kinds if isinstance(kinds, str) else kinds[int(rng.integers(len(kinds)))]
    if kind == 'object':
        out = {}
        props = s.get('properties', {})
        for name, sub in props.items():
            if name in s.get('required', ()) or (depth < 6 and rng.random() < 0.5):
                out[name] = _generate(root, sub, rng, depth + 1)
        extra = s.get('additionalProperties', True)
        if isinstance(extra, dict) and depth < 6:
            for i in range(int(rng.integers(0, 3))):
                out[f'k{i}'] = _generate(root, extra, rng, depth + 1)
        for rule in s.get('allOf', ()):
            if 'if' in rule and payloads._Compiler(root).build(rule['if'])(out):
                for name, sub in rule.get('then', {}).get('properties', {}).items():
                    if name in out:
                        out[name] = _generate(root, sub, rng, depth + 1)
        return out
    if kind == 'array':
        low = s.get('minItems', 0)
        high = min(s.get('maxItems', low + 3), low + 3)
        return [_generate(root, s.get('items', True), rng, depth + 1)
                for _ in range(int(rng.integers(low, high + 1)))]
    if kind == 'string':
        low = s.get('minLength', 0)
        n = int(rng.integers(max(low, 1), max(low, 1) + 6))
        return ''.join(rng.choice(list('abcxyz'), size=min(n, s.get('maxLength', n))))
    if kind == 'boolean':
        return bool(rng.random() < 0.5)
    if kind == 'null':
        return None
    low = s.get('minimum', s.get('exclusiveMinimum', -5.0))
    high = s.get('maximum', s.get('exclusiveMaximum', low + 10.0))
    value = float(rng.uniform(low, high)) if high > low else float(low)
    if 'exclusiveMinimum' in s and value <= s['exclusiveMinimum']:
        value = s['exclusiveMinimum'] + 0.5
    return int(math.ceil(value)) if kind == 'integer' and value == value else value


def _paths(value, prefix=()):
    yield prefix
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _paths(item, prefix + (key,))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            yield from _paths(item, prefix + (i,))


def _mutate(value, rng):
    """Return a copy of ``value`` with one random change somewhere."""
    value = json.loads(json.dumps(value))
    paths = list(_paths(value))
    path = paths[int(rng.integers(len(paths)))]
    if not path:
        return _POOL[int(rng.integers(len(_POOL)))]
    parent = value
    for key in path[:-1]:
        parent = parent[key]
    action = int(rng.integers(4))
    if action == 0 and isinstance(parent, dict):
        del parent[path[-1]]
    elif action == 1 and isinstance(parent, dict):
        parent['zz_unknown'] = 1.0
    elif action == 2 and isinstance(parent, list):
        parent.append(parent[path[-1]])
    else:
        parent[path[-1]] = _POOL[int(rng.integers(len(_POOL)))]
    return value


@pytest.mark.parametrize('kind', _KINDS)
def test_fast_path_agrees_with_jsonschema(kind):
    compiled = payloads._validator(kind)
    assert compiled.fast is not None, f'{kind}: a keyword outside the compiled subset'
    rng = np.random.default_rng(7)
    counts = {True: 0, False: 0}
    for _ in range(40):
        sample = _generate(compiled.schema, compiled.schema, rng)
        for instance in [sample] + [_mutate(sample, rng) for _ in range(5)]:
            expected = compiled.validator.is_valid(instance)
            assert compiled.fast(instance) == expected, (kind, instance)
            counts[expected] += 1
    assert counts[True] >= 20 and counts[False] >= 20, counts  # both sides exercised


@pytest.mark.parametrize('schema_doc, good, bad', [
    ({'type': 'integer'}, [1, 1.0, -3], [True, 1.5, '1', None]),
    ({'type': 'number', 'minimum': 0}, [0, 0.0, 2.5], [False, -1, '0']),
    ({'type': 'array'}, [[], [1]], [(1,), {}, 'ab']),
    ({'const': 1}, [1, 1.0], [True, '1', [1]]),
    ({'enum': [0, 'a']}, [0, 0.0, 'a'], [False, 'b']),
    ({'const': [1, True]}, [[1, True], [1.0, True]], [[True, True], [1, 1]]),
    ({'oneOf': [{'type': 'number'}, {'type': 'integer'}]}, [1.5], [1, 'x']),
    ({'if': {'required': ['a']}, 'then': {'required': ['b']}, 'else': {'required': ['c']}},
     [{'a': 1, 'b': 2}, {'c': 1}, 3], [{'a': 1}, {}]),
    ({'not': {'type': 'string'}, 'minProperties': 1}, [{'x': 1}, 4], [{}, 'x']),
    ({'$defs': {'n': {'type': 'array', 'items': {'$ref': '#/$defs/n'}, 'maxItems': 2}},
      '$ref': '#/$defs/n'}, [[], [[], [[]]]], [[1], [[], [], []]]),
    ({'type': 'object', 'properties': {'a': {'type': 'string', 'pattern': '^x+$',
                                             'maxLength': 3}},
      'additionalProperties': {'type': 'null'}}, [{'a': 'xx', 'b': None}],
     [{'a': 'xy'}, {'a': 'xxxx'}, {'b': 0}]),
])
def test_fast_path_keyword_semantics(schema_doc, good, bad):
    fast = payloads.compile_schema(schema_doc)
    reference = jsonschema.Draft202012Validator(schema_doc)
    for instance in good:
        assert fast(instance) and reference.is_valid(instance), instance
    for instance in bad:
        assert not fast(instance) and not reference.is_valid(instance), instance


def test_fast_path_not_compiled_for_unknown_keywords(schema_folder):
    assert payloads.compile_schema({'type': 'number', 'multipleOf': 2}) is None
    assert payloads.compile_schema({'$ref': 'other.json'}) is None
    (schema_folder / 'odd.schema.json').write_text(json.dumps({
        '$schema': 'https://json-schema.org/draft/2020-12/schema',
        'type': 'object', 'properties': {'n': {'type': 'number', 'multipleOf': 2}}}))
    assert payloads._validator('odd').fast is None  # jsonschema alone, still enforced
    assert msgs.decode('odd', '{"n": 4}') == {'n': 4}
    with pytest.raises(msgs.PayloadError, match='n: 3 is not a multiple of 2'):
        msgs.decode('odd', '{"n": 3}')


def test_rejections_keep_jsonschema_messages(schema_folder):
    with pytest.raises(msgs.PayloadError, match=r"probe: value: 'x' is not of type"):
        msgs.encode('probe', {'version': 1, 'value': 'x'})
    with pytest.raises(msgs.PayloadError, match='probe: not JSON'):
        msgs.encode('probe', {'version': 1, 'value': {1, 2}})
