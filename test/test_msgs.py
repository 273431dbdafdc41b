# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Tests of the typed payloads (omni_mm.msgs): the contract, decode, encode, the node helper."""

import json
import math
from pathlib import Path

import jsonschema
import msgspec
import numpy as np
from omni_mm import msgs
from omni_mm.msgs import generate
from omni_mm.msgs.behaviour import Reference
from omni_mm.msgs.team import Assignment
import pytest

SCHEMAS = Path(__file__).resolve().parents[1] / 'msg_schemas'
KINDS = sorted(msgs.kinds())
POOL = (None, True, False, 0, 1, -1, 0.5, 2.5, -1e-12, 1e12, -1e12, '', 'a', 'kinematic',
        [], {}, [0.5], [1.5, 2.5], [1.5, 2.5, 3.5], {'a': 1})


def _strict_integers():
    """Return a Draft 2020-12 validator class whose integers have no fraction part (JSON 1)."""
    base = jsonschema.Draft202012Validator
    checker = base.TYPE_CHECKER.redefine(
        'integer', lambda _, x: isinstance(x, int) and not isinstance(x, bool))
    return jsonschema.validators.extend(base, type_checker=checker)


VALIDATOR = _strict_integers()


def _resolve(root, s):
    while isinstance(s, dict) and '$ref' in s:
        s = root['$defs'][s['$ref'].split('/')[-1]]
    return s


def generate_instance(root, s, rng, depth=0):
    """Return a random instance built to satisfy schema ``s`` (a generated payload schema)."""
    s = _resolve(root, s)
    if s is True or not isinstance(s, dict):
        return rng.choice(['x', 1.5])
    if 'enum' in s:
        return s['enum'][int(rng.integers(len(s['enum'])))]
    if 'anyOf' in s:
        return generate_instance(root, s['anyOf'][int(rng.integers(len(s['anyOf'])))], rng,
                                 depth + 1)
    kind = s.get('type', 'object')
    if kind == 'object':
        return {name: generate_instance(root, sub, rng, depth + 1)
                for name, sub in s.get('properties', {}).items()
                if name in s.get('required', ()) or rng.random() < 0.5}
    if kind == 'array':
        prefix = s.get('prefixItems')
        if prefix is not None:
            return [generate_instance(root, sub, rng, depth + 1) for sub in prefix]
        low = s.get('minItems', 0)
        high = min(s.get('maxItems', low + 3), low + 3)
        return [generate_instance(root, s.get('items', True), rng, depth + 1)
                for _ in range(int(rng.integers(low, high + 1)))]
    if kind == 'string':
        low = max(s.get('minLength', 0), 1)
        n = min(int(rng.integers(low, low + 6)), s.get('maxLength', low + 6))
        return ''.join(rng.choice(list('abcxyz'), size=n))
    if kind == 'boolean':
        return bool(rng.random() < 0.5)
    if kind == 'null':
        return None
    low = max(s.get('minimum', s.get('exclusiveMinimum', -5.0)), -5.0)   # sizes of the world
    high = min(s.get('maximum', s.get('exclusiveMaximum', low + 10.0)), low + 10.0)
    value = float(rng.uniform(low, high)) if high > low else float(low)
    if 'exclusiveMinimum' in s and value <= s['exclusiveMinimum']:
        value = s['exclusiveMinimum'] + 0.5
    if kind == 'integer':
        return int(min(math.ceil(value), s.get('maximum', math.inf)))
    return value


def sample(kind, seed=0):
    """Return one valid payload mapping of ``kind``."""
    doc = msgs.schema(kind)
    return generate_instance(doc, doc, np.random.default_rng(seed))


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
        return POOL[int(rng.integers(len(POOL)))]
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
        parent[path[-1]] = POOL[int(rng.integers(len(POOL)))]
    return value


# ------------------------------------------------------------------ the published contract
def test_the_committed_schemas_are_the_generated_ones(tmp_path):
    assert generate.differing(SCHEMAS) == [], 'run: python -m omni_mm.msgs.generate --write'
    generate.write(tmp_path)
    for kind in KINDS:
        assert (tmp_path / f'{kind}.schema.json').read_text() == \
            (SCHEMAS / f'{kind}.schema.json').read_text(), kind
    (tmp_path / 'reference.schema.json').write_text('{}')
    assert generate.differing(tmp_path) == ['reference']
    assert generate.main(['--folder', str(tmp_path), '--check']) == 1


def test_every_topic_kind_has_a_type_and_the_files_are_untouched():
    assert KINDS == ['assignment', 'behaviour_state', 'detections', 'perception', 'reference',
                     'shared_echoes', 'team_message', 'watchdog_state', 'world_state']
    for name in ('scenario', 'mission_report'):       # files: hand-written, jsonschema
        doc = json.loads((SCHEMAS / f'{name}.schema.json').read_text())
        jsonschema.Draft202012Validator.check_schema(doc)
    with pytest.raises(msgs.PayloadError, match="unknown payload kind 'scenario'"):
        msgs.decode('scenario', '{}')


@pytest.mark.parametrize('kind', KINDS)
def test_the_decoder_agrees_with_the_published_schema(kind):
    doc = msgs.schema(kind)
    VALIDATOR.check_schema(doc)
    validator = VALIDATOR(doc)
    rng = np.random.default_rng(11)
    counts = {True: 0, False: 0}
    for _ in range(40):
        instance = generate_instance(doc, doc, rng)
        for one in [instance] + [_mutate(instance, rng) for _ in range(5)]:
            expected = validator.is_valid(one)
            try:
                msgs.decode(kind, json.dumps(one))
                got = True
            except msgs.PayloadError:
                got = False
            assert got == expected, (kind, one)
            counts[expected] += 1
    assert counts[True] >= 20 and counts[False] >= 20, counts   # both sides exercised


def _given(wire, data):
    """Return ``wire`` with only the keys ``data`` gives, at every depth (defaults written)."""
    if isinstance(wire, dict) and isinstance(data, dict):
        return {k: _given(v, data[k]) for k, v in wire.items() if k in data}
    if isinstance(wire, list) and isinstance(data, list) and len(wire) == len(data):
        return [_given(w, d) for w, d in zip(wire, data)]
    return wire


@pytest.mark.parametrize('kind', KINDS)
def test_round_trip_keeps_the_wire_shape(kind):
    for seed in range(5):
        data = sample(kind, seed)
        text = msgs.encode(kind, data)
        wire, required = json.loads(text), set(msgs.schema(kind).get('required', ()))
        assert _given(wire, data) == json.loads(json.dumps(data))
        assert required <= set(data) and set(wire) - set(data) <= set(wire) - required
        assert msgs.decode(kind, json.dumps(data)) == msgs.decode(kind, text)
        assert msgs.decode_dict(kind, text) == json.loads(text)
        assert msgs.encode(kind, msgs.decode(kind, text)) == text  # the struct encodes back


# ------------------------------------------------------------------ decode: the trust boundary
@pytest.mark.parametrize('text, message', [
    ('', 'Input data was truncated'),
    ('not json', 'malformed'),
    ('[]', 'Expected `object`, got `array`'),
    (b'\xff\xfe{', 'malformed'),
    ('{"version": 1, "stamp_s": NaN}', 'malformed'),
    ('{"version": 2}', r'\$.version'),
    ('{"version": 1, "stamp_s": 1e999, "mode": "idle", "x_d": [0, 0], "xd_d": [0, 0], '
     '"xdd_d": [0, 0]}', r'Number out of range - at `\$.stamp_s`'),
    ('{"version": 1, "stamp_s": 0, "mode": "idle", "x_d": [0, 0], "xd_d": [0, 0], '
     '"xdd_d": [0, 0], "obstacle_gain": 1.5}', r'<= 1.0 - at `\$.obstacle_gain`'),
    ('{"version": 1, "stamp_s": 0, "mode": "idle", "x_d": [0, 0], "xd_d": [0, 0], '
     '"xdd_d": [0, 0], "extra": 1}', 'unknown field `extra`'),
    ('{"version": 1, "stamp_s": 0, "mode": "idle", "x_d": [0], "xd_d": [0, 0], '
     '"xdd_d": [0, 0]}', r'of length 2 - at `\$.x_d`'),
    ('{"version": 1, "stamp_s": 0, "mode": "fly", "x_d": [0, 0], "xd_d": [0, 0], '
     '"xdd_d": [0, 0]}', r"Invalid enum value 'fly' - at `\$.mode`"),
])
def test_decode_names_what_was_wrong(text, message):
    with pytest.raises(msgs.PayloadError, match=message) as error:
        msgs.decode('reference', text)
    assert str(error.value).startswith('reference: ')
    assert error.value.__cause__ is None and isinstance(error.value, ValueError)


def test_decode_bounds_numbers_strings_and_size():
    good = json.loads(msgs.encode('team_message', sample('team_message', 3)))
    for seq in ('1e400', '9' * 401, '0', '1.0', 'true', '"1"'):
        text = json.dumps(good).replace(f'"seq": {good["seq"]}', f'"seq": {seq}')
        with pytest.raises(msgs.PayloadError, match='seq'):
            msgs.decode('team_message', text)
    with pytest.raises(msgs.PayloadError, match=r'length <= 64 - at `\$.sender`'):
        msgs.decode('team_message', json.dumps(dict(good, sender='r' * 65)))
    with pytest.raises(msgs.PayloadError, match=f'exceeds {msgs.MAX_PAYLOAD_SIZE}'):
        msgs.decode('team_message', ' ' * (msgs.MAX_PAYLOAD_SIZE + 1))
    with pytest.raises(msgs.PayloadError, match='expected str or bytes, got int'):
        msgs.decode('team_message', 7)


@pytest.mark.parametrize('kind', KINDS)
def test_a_deeply_nested_array_is_a_payload_error(kind):
    for text in ('[' * 100_000, '{"version": ' + '[' * 100_000,
                 '{"kind": "done", "body": ' + '[' * 100_000 + ']' * 100_000 + '}',
                 '{"body": ' + '[' * 100_000 + ']' * 100_000 + ', "kind": "done"}'):
        with pytest.raises(msgs.PayloadError):
            msgs.decode(kind, text)


def test_decode_returns_the_struct_and_a_type_may_name_the_kind():
    text = msgs.encode('reference', sample('reference', 1))
    ref = msgs.decode('reference', text)
    assert isinstance(ref, Reference) and msgs.decode(Reference, text) == ref
    assert isinstance(ref.x_d, tuple) and ref.version == 1


# ------------------------------------------------------------------ encode
def test_encode_refuses_nan_and_infinities_anywhere():
    ok = Reference(version=1, stamp_s=1.0, mode='kinematic', x_d=(0.5, 0.5), xd_d=(0.0, 0.0),
                   xdd_d=(0.0, 0.0))
    assert json.loads(msgs.encode('reference', ok))['x_d'] == [0.5, 0.5]
    for bad in (math.nan, math.inf, -math.inf):
        for struct in (msgspec.structs.replace(ok, stamp_s=bad),
                       msgspec.structs.replace(ok, theta_d=bad),
                       msgspec.structs.replace(ok, base_offset=(0.0, bad))):
            with pytest.raises(msgs.PayloadError, match='NaN or infinite'):
                msgs.encode('reference', struct)
        with pytest.raises(msgs.PayloadError):    # a mapping: converted (checked) first
            msgs.encode('reference', dict(msgs.as_dict(ok), stamp_s=bad))
    # the byte pattern of a non-finite double inside a string: a false alarm, then cleared
    named = msgspec.structs.replace(ok, behaviour='\xcb\x7f\xf8')
    assert json.loads(msgs.encode('reference', named))['behaviour'] == '\xcb\x7f\xf8'


def test_encode_takes_the_kinds_struct_or_a_mapping_only():
    with pytest.raises(msgs.PayloadError, match='expected a reference struct or mapping, got '
                                                'Assignment'):
        msgs.encode('reference', Assignment(
            version=1, stamp_s=0.0, robot='r', object_id=None, grasp_index=None,
            grasp_point=None, role='none', partners=(), goal=None, phase='idle'))
    with pytest.raises(msgs.PayloadError, match=r'reference: Object missing required field'):
        msgs.encode('reference', {'version': 1})
    with pytest.raises(msgs.PayloadError, match="unknown payload kind 'nope'"):
        msgs.encode('nope', {})


# ------------------------------------------------------------------ the nodes' decode helper
class _Logger:
    def __init__(self):
        self.lines = []

    def warning(self, text, **_):
        self.lines.append(text)


class _Node:
    """The parts of an rclpy node the AgentNodeTools mixin uses."""

    def __init__(self):
        self.logger = _Logger()

    def get_logger(self):
        return self.logger


def test_the_node_helper_drops_a_100kb_nested_array_counts_it_and_goes_on():
    from omni_mm.nodes.node_tools import AgentNodeTools, decode_behaviour

    class Node(_Node, AgentNodeTools):
        pass

    node = Node()
    nested = '[' * 100_000
    for what in KINDS:
        assert node._decode(what, nested) is None
    assert node._decode('behaviour_state', nested, decode_behaviour) is None
    assert node._decode('reference', nested,
                        lambda text: msgs.decode('reference', text)) is None
    assert node.dropped['behaviour_state'] == 2 and node.dropped['world_state'] == 1
    good = msgs.encode('reference', sample('reference', 2))
    assert node._decode('reference', good) == json.loads(good)     # and it goes on
    assert sum(node.dropped.values()) == len(KINDS) + 2
    assert all(line.startswith('dropped ') for line in node.logger.lines)
