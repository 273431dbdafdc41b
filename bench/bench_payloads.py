# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Benchmark the payload codec: msgspec structs against the JSON Schema path they replaced.

For each payload kind, one payload of realistic size (world_state and detections from the
``carry_bar_2robots`` world, the others generated from their published schema) is decoded and
encoded, in one run, by:

- ``old``: ``json.loads``/``json.dumps(allow_nan=False)`` plus validation of every payload by a
  JSON Schema compiled into Python predicates (a copy of the compiler the package used before
  :mod:`omni_mm.msgs`, kept here only for this comparison, applied to the published schemas);
- ``jsonschema``: ``json.loads`` plus ``jsonschema`` Draft 2020-12 validation;
- ``msgspec``: :func:`omni_mm.msgs.decode` (validating) and :func:`omni_mm.msgs.encode` of the
  typed struct (no validation, the NaN/inf check only); ``from dict``: ``encode`` of the plain
  mapping (converted to the struct first, as for the simulator's and the behaviour state's
  dict-built payloads).

Prints a table (microseconds per payload) and one summary line: the ratio of the summed old
decode + encode time to the summed msgspec time.

Run: ``.venv/bin/python bench/bench_payloads.py [--reps 300]``.
"""

import argparse
from collections.abc import Mapping, Sequence
import json
import numbers
from pathlib import Path
import re
import sys
import time
from typing import Any, Callable, Dict, List, Optional

import jsonschema
from omni_mm import msgs

# ----------------------------------------------------------------------------- the old path
# The predicate compiler of the JSON Schema codec msgspec replaced (two keywords added:
# prefixItems, and discriminator as an annotation, which the generated schemas use).
_Check = Callable[[Any], bool]

#: keywords that never make an instance invalid (no format checker is used)
_ANNOTATIONS = frozenset((
    '$schema', '$id', '$comment', '$defs', 'definitions', 'title', 'description', 'default',
    'examples', 'deprecated', 'readOnly', 'writeOnly', 'format', 'then', 'else',
    'discriminator'))


class _Unsupported(Exception):
    """The schema uses a keyword the fast path does not compile."""


def _is_number(x: Any) -> bool:
    t = type(x)
    if t is float or t is int:
        return True
    return t is not bool and isinstance(x, numbers.Number) and not isinstance(x, bool)


def _is_integer(x: Any) -> bool:
    t = type(x)
    if t is int:
        return True
    if t is float:
        return x.is_integer()
    if isinstance(x, bool):
        return False
    return isinstance(x, int) or (isinstance(x, float) and x.is_integer())


_TYPES: Dict[str, _Check] = {
    'object': lambda x: isinstance(x, dict),
    'array': lambda x: isinstance(x, list),
    'string': lambda x: isinstance(x, str),
    'number': _is_number,
    'integer': _is_integer,
    'boolean': lambda x: isinstance(x, bool),
    'null': lambda x: x is None,
}

#: the instance type a keyword constrains (it ignores instances of other types)
_APPLIES_TO = {
    'properties': 'object', 'additionalProperties': 'object', 'required': 'object',
    'minProperties': 'object', 'items': 'array', 'prefixItems': 'array', 'minItems': 'array',
    'maxItems': 'array',
    'minLength': 'string', 'maxLength': 'string', 'pattern': 'string', 'minimum': 'number',
    'maximum': 'number', 'exclusiveMinimum': 'number', 'exclusiveMaximum': 'number'}


def _unbool(x: Any) -> Any:
    return ('bool', x) if isinstance(x, bool) else x


def _equal(one: Any, two: Any) -> bool:
    """Compare like jsonschema (``True`` is not ``1``, recursively)."""
    if one is two:
        return True
    if isinstance(one, str) or isinstance(two, str):
        return one == two
    if isinstance(one, Sequence) and isinstance(two, Sequence):
        return len(one) == len(two) and all(_equal(a, b) for a, b in zip(one, two))
    if isinstance(one, Mapping) and isinstance(two, Mapping):
        return one.keys() == two.keys() and all(_equal(one[k], two[k]) for k in one)
    return _unbool(one) == _unbool(two)


def _all(checks: Sequence[_Check]) -> _Check:
    """Return the conjunction of predicates (loops, no generator: this is the hot path)."""
    checks = tuple(checks)
    if not checks:
        return lambda x: True
    if len(checks) == 1:
        return checks[0]
    if len(checks) == 2:
        first, second = checks
        return lambda x: first(x) and second(x)

    def conjunction(x: Any) -> bool:
        for check in checks:
            if not check(x):
                return False
        return True
    return conjunction


def _guarded(type_test: _Check, check: _Check) -> _Check:
    return lambda x: not type_test(x) or check(x)


class _Compiler:
    """Compile one schema document (local ``$ref`` only) into a predicate."""

    def __init__(self, root: Any) -> None:
        self.root = root
        self.refs: Dict[str, _Check] = {}

    def ref(self, pointer: str) -> _Check:
        if pointer in self.refs:
            return self.refs[pointer]
        if pointer != '#' and not pointer.startswith('#/'):
            raise _Unsupported(f'$ref {pointer}')
        target = self.root
        for part in pointer[2:].split('/') if pointer != '#' else ():
            part = part.replace('~1', '/').replace('~0', '~')
            try:
                target = target[int(part)] if isinstance(target, list) else target[part]
            except (KeyError, IndexError, ValueError, TypeError):
                raise _Unsupported(f'$ref {pointer}') from None
        compiled: List[_Check] = []
        self.refs[pointer] = lambda x: compiled[0](x)  # recursion: resolved below
        compiled.append(self.build(target))
        self.refs[pointer] = compiled[0]
        return compiled[0]

    def build(self, s: Any, root: bool = False) -> _Check:
        """Return the predicate of one (sub)schema."""
        if s is True:
            return lambda x: True
        if s is False:
            return lambda x: False
        if not isinstance(s, dict):
            raise _Unsupported('schema is not an object')
        if '$id' in s and not root:
            raise _Unsupported('nested $id')
        kind = s.get('type')
        single = kind if isinstance(kind, str) else None
        if single is not None and single not in _TYPES:
            raise _Unsupported(f'type {single}')
        typed: List[_Check] = []  # run after the type test passed
        general: List[_Check] = []
        for key, value in s.items():
            if key in _ANNOTATIONS or key == 'type':
                continue
            make = getattr(self, '_k_' + key.replace('$', ''), None)
            if make is None:
                raise _Unsupported(key)
            check = make(value, s)
            applies = _APPLIES_TO.get(key)
            if applies is None:
                general.append(check)
            elif single is not None:
                if applies == single or (applies == 'number' and single == 'integer'):
                    typed.append(check)
                # else: a keyword of another type, vacuous for an instance of this type
            else:
                general.append(_guarded(_TYPES[applies], check))
        if single is not None:
            type_test = _TYPES[single]
            if typed:
                rest = _all(typed)
                general.insert(0, lambda x: type_test(x) and rest(x))
            else:
                general.insert(0, type_test)
        elif kind is not None:
            general.insert(0, self._k_type(kind, s))
        return _all(general)

    # Each keyword's predicate may assume the instance has the type the keyword applies to
    # (_APPLIES_TO): build() runs it only then.
    def _k_ref(self, v, s):
        return self.ref(v)

    def _k_type(self, v, s):
        try:
            tests = tuple(_TYPES[n] for n in ([v] if isinstance(v, str) else v))
        except KeyError as error:
            raise _Unsupported(f'type {error}') from None

        def any_type(x: Any) -> bool:
            for test in tests:
                if test(x):
                    return True
            return False
        return any_type

    def _k_properties(self, v, s):
        props = tuple((k, self.build(sub)) for k, sub in v.items())

        def properties(x: Any) -> bool:
            for key, check in props:
                if key in x and not check(x[key]):
                    return False
            return True
        return properties

    def _k_additionalProperties(self, v, s):
        if 'patternProperties' in s:
            raise _Unsupported('patternProperties')
        known = frozenset(s.get('properties', {}))
        if v is True or v == {}:
            return lambda x: True
        if v is False:
            return known.issuperset
        sub = self.build(v)

        def additional(x: Any) -> bool:
            for key, item in x.items():
                if key not in known and not sub(item):
                    return False
            return True
        return additional

    def _k_required(self, v, s):
        keys = frozenset(v)
        return lambda x: keys <= x.keys()

    def _k_minProperties(self, v, s):
        return lambda x: len(x) >= v

    def _k_prefixItems(self, v, s):
        subs = tuple(self.build(sub) for sub in v)

        def prefix(x: Any) -> bool:
            for check, item in zip(subs, x):
                if not check(item):
                    return False
            return True
        return prefix

    def _k_items(self, v, s):
        if not isinstance(v, (bool, dict)):
            raise _Unsupported('array items')
        skip = len(s.get('prefixItems', ()))
        if v is False:
            return lambda x: len(x) <= skip
        if skip:
            raise _Unsupported('prefixItems with items')
        sub = self.build(v)

        def items(x: Any) -> bool:
            for item in x:
                if not sub(item):
                    return False
            return True
        return items

    def _k_minItems(self, v, s):
        return lambda x: len(x) >= v

    def _k_maxItems(self, v, s):
        return lambda x: len(x) <= v

    def _k_minLength(self, v, s):
        return lambda x: len(x) >= v

    def _k_maxLength(self, v, s):
        return lambda x: len(x) <= v

    def _k_pattern(self, v, s):
        regex = re.compile(v)
        return lambda x: regex.search(x) is not None

    def _k_minimum(self, v, s):
        return lambda x: x >= v

    def _k_maximum(self, v, s):
        return lambda x: x <= v

    def _k_exclusiveMinimum(self, v, s):
        return lambda x: x > v

    def _k_exclusiveMaximum(self, v, s):
        return lambda x: x < v

    def _k_const(self, v, s):
        if isinstance(v, str):
            return lambda x: x == v
        return lambda x: _equal(x, v)

    def _k_enum(self, v, s):
        values = tuple(v)
        if all(isinstance(e, str) for e in values):
            strings = frozenset(values)
            return lambda x: isinstance(x, str) and x in strings
        return lambda x: any(_equal(x, e) for e in values)

    def _k_allOf(self, v, s):
        return _all([self.build(sub) for sub in v])

    def _k_anyOf(self, v, s):
        subs = tuple(self.build(sub) for sub in v)
        return lambda x: any(c(x) for c in subs)

    def _k_oneOf(self, v, s):
        subs = tuple(self.build(sub) for sub in v)

        def one_of(x: Any) -> bool:
            found = False
            for check in subs:
                if check(x):
                    if found:
                        return False
                    found = True
            return found
        return one_of

    def _k_not(self, v, s):
        sub = self.build(v)
        return lambda x: not sub(x)

    def _k_if(self, v, s):
        cond = self.build(v)
        then = self.build(s.get('then', True))
        other = self.build(s.get('else', True))
        return lambda x: then(x) if cond(x) else other(x)


def compile_schema(schema_doc: Any) -> Optional[_Check]:
    """
    Return a fast ``instance -> bool`` predicate of a JSON Schema, or ``None``.

    ``None`` when the schema uses a keyword outside the compiled subset (then only jsonschema
    validates). The predicate agrees with ``jsonschema`` Draft 2020-12 ``is_valid``.
    """
    try:
        return _Compiler(schema_doc).build(schema_doc, root=True)
    except _Unsupported:
        return None


# ----------------------------------------------------------------------------- the bench
def samples() -> Dict[str, Any]:
    """Return one payload mapping per kind."""
    from omni_mm.world.params import SimulatorParams
    from omni_mm.world.scenario import load_scenario
    from omni_mm.world.world import load_default_robot_params, World
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))
    from test_msgs import sample
    radius = load_default_robot_params('two_link').body_radius_m
    world = World(load_scenario('carry_bar_2robots', body_radius_m=radius), SimulatorParams())
    out = {'world_state': json.loads(msgs.encode('world_state', world.world_state())),
           'detections': json.loads(msgs.encode('detections', world.detections('robot1')))}
    for kind in sorted(msgs.kinds()):
        if kind in out:
            continue
        best = None
        for seed in range(60):
            data = json.loads(msgs.encode(kind, sample(kind, seed)))
            if best is None or len(json.dumps(data)) > len(json.dumps(best)):
                best = data
        out[kind] = best
    return out


def _time(fn: Callable[[], Any], reps: int) -> float:
    """Return the best of 5 mean times of ``fn``, microseconds."""
    best = float('inf')
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(reps):
            fn()
        best = min(best, (time.perf_counter() - t0) / reps * 1e6)
    return best


def main(argv: Optional[List[str]] = None) -> int:
    """Time every codec on every payload kind and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--reps', type=int, default=300)
    opts = parser.parse_args(argv)
    rows = []
    for kind, data in samples().items():
        doc = msgs.schema(kind)
        fast = compile_schema(doc)
        if fast is None:
            raise SystemExit(f'{kind}: the old compiler does not cover the published schema')
        reference = jsonschema.Draft202012Validator(doc)
        text = json.dumps(data, separators=(',', ':'))
        struct = msgs.decode(kind, text)
        assert fast(data) and reference.is_valid(data), kind

        def old_decode():
            got = json.loads(text)
            if not fast(got):
                raise ValueError(kind)

        def old_encode():
            json.dumps(data, separators=(',', ':'), allow_nan=False)
            if not fast(data):
                raise ValueError(kind)

        def js_decode():
            reference.validate(json.loads(text))

        rows.append((kind, len(text), _time(old_decode, opts.reps),
                     _time(js_decode, max(opts.reps // 10, 3)),
                     _time(lambda: msgs.decode(kind, text), opts.reps),
                     _time(old_encode, opts.reps),
                     _time(lambda: msgs.encode(kind, struct), opts.reps),
                     _time(lambda: msgs.encode(kind, data), opts.reps)))
    print(f'{"kind":16} {"bytes":>6} | {"decode us: old":>14} {"jsonschema":>10} '
          f'{"msgspec":>8} {"x":>5} | {"encode us: old":>14} {"msgspec":>8} {"x":>5} '
          f'{"from dict":>9}')
    for kind, size, od, jd, md, oe, me, mm in rows:
        print(f'{kind:16} {size:6d} | {od:14.1f} {jd:10.1f} {md:8.1f} {od / md:5.1f} | '
              f'{oe:14.1f} {me:8.1f} {oe / me:5.1f} {mm:9.1f}')
    old = sum(r[2] + r[5] for r in rows)
    new = sum(r[4] + r[6] for r in rows)
    js = sum(r[3] for r in rows) / sum(r[4] for r in rows)
    print(f'summary: decode + encode of one payload of each kind: old {old:.0f} us, msgspec '
          f'{new:.0f} us: {old / new:.1f}x faster (decode alone: {js:.0f}x faster than '
          f'jsonschema)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
