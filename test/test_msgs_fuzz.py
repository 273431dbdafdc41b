# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Property-based fuzzing of every payload decoder: any input gives a payload or a PayloadError."""

import json

from hypothesis import given, HealthCheck, settings, strategies as st
from omni_mm import msgs
import pytest
from test_msgs import KINDS, sample

FUZZ = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

#: JSON-like values, with what JSON cannot carry or the payloads bound: huge and non-finite
#: numbers, long strings, deep lists
SCALARS = (st.none() | st.booleans() | st.integers() | st.integers(min_value=10 ** 20)
           | st.floats() | st.text(max_size=80) | st.just('x' * 5000)
           | st.sampled_from([1e308, -1e308, 2 ** 64, -2 ** 63 - 1, 10 ** 401]))
VALUES = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=5)
                      | st.dictionaries(st.text(max_size=12), inner, max_size=5), max_leaves=30)
#: literal tokens spliced into JSON text: what json.dumps would never write
TOKENS = st.sampled_from(['NaN', 'Infinity', '-Infinity', '1e999', '-1e400', '9' * 401,
                          '1' + '0' * 5000, '"' + 'y' * 70000 + '"', '[' * 3000, '{"a":' * 2000,
                          '"\\ud800"', '"\\u0000"', 'null', 'true', '-0', '1.0', '""', '[]',
                          '{}', '0.5e-400', '1E+2'])


def _outcome(kind, text):
    """Decode: a payload (which must re-encode and decode to itself) or a PayloadError."""
    try:
        payload = msgs.decode(kind, text)
    except msgs.PayloadError as error:
        assert str(error).startswith(f'{kind}: ')
        return None
    again = msgs.decode(kind, msgs.encode(kind, payload))
    assert again == payload
    return payload


@pytest.mark.parametrize('kind', KINDS)
@FUZZ
@given(data=st.binary(max_size=2000))
def test_random_bytes(kind, data):
    _outcome(kind, data)


@pytest.mark.parametrize('kind', KINDS)
@FUZZ
@given(text=st.text(max_size=2000))
def test_random_text(kind, text):
    _outcome(kind, text)


@pytest.mark.parametrize('kind', KINDS)
@FUZZ
@given(value=VALUES)
def test_random_json_values(kind, value):
    _outcome(kind, json.dumps(value))                  # NaN/Infinity tokens included


def _paths(value, prefix=()):
    yield prefix
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _paths(item, prefix + (key,))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            yield from _paths(item, prefix + (i,))


@pytest.mark.parametrize('kind', KINDS)
@FUZZ
@given(data=st.data())
def test_a_valid_payload_with_one_field_replaced(kind, data):
    payload = sample(kind, data.draw(st.integers(0, 7), label='seed'))
    paths = [p for p in _paths(payload) if p]
    path = data.draw(st.sampled_from(paths), label='path')
    parent = payload
    for key in path[:-1]:
        parent = parent[key]
    mark = '"@@SPLICE@@"'
    if data.draw(st.booleans(), label='token'):
        parent[path[-1]] = '@@SPLICE@@'
        text = json.dumps(payload).replace(mark, data.draw(TOKENS, label='with'), 1)
    else:
        parent[path[-1]] = data.draw(VALUES, label='with')
        text = json.dumps(payload)
    _outcome(kind, text)


@pytest.mark.parametrize('kind', KINDS)
@settings(max_examples=25, deadline=None)
@given(depth=st.integers(1, 120_000), opener=st.sampled_from(['[', '{"a":', '{"body":']),
       closed=st.booleans())
def test_nesting_of_any_depth(kind, depth, opener, closed):
    text = opener * depth
    if closed:
        text += ('1' + (']' if opener == '[' else '}') * depth)
    assert _outcome(kind, text) is None
