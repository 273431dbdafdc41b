# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Encode and decode the JSON payloads carried on ``std_msgs/String`` topics.

One versioned JSON Schema per payload kind lives in ``msg_schemas/<kind>.schema.json``
(``additionalProperties: false``, a required ``version``). :func:`decode` parses and validates,
:func:`encode` validates and serialises; both raise :class:`PayloadError` and nothing else, so a
node callback catches exactly that error, counts and logs the drop, and goes on.

Validation has a fast path: each schema is compiled once into plain Python predicates
(:func:`compile_schema`, the keywords the payload schemas use); only a payload the predicate
rejects goes through jsonschema, which words the error (and has the last word). Measured
(``bench/bench_mission.py --payloads``): 17-46x faster than jsonschema per valid payload.

Pure Python (json + jsonschema): no ROS import here.
"""

from collections.abc import Mapping, Sequence
import functools
import json
import numbers
from pathlib import Path
import re
from typing import Any, Callable, Dict, List, NamedTuple, Optional

import jsonschema

from omni_mm.resources import schema_dir


class PayloadError(ValueError):
    """A payload is not valid JSON, or violates its schema, or names an unknown kind."""


# ----------------------------------------------------------------------------- fast path
# A JSON Schema compiled into plain Python predicates, for the keywords the payload schemas use.
# It only answers "valid or not"; an invalid payload is then run through jsonschema for the
# message, and jsonschema stays the authority (a schema with any other keyword is not compiled,
# and a disagreement goes jsonschema's way). test/test_params_payloads.py checks that both agree
# on generated and mutated payloads of every shipped schema.

_Check = Callable[[Any], bool]

#: keywords that never make an instance invalid (no format checker is used)
_ANNOTATIONS = frozenset((
    '$schema', '$id', '$comment', '$defs', 'definitions', 'title', 'description', 'default',
    'examples', 'deprecated', 'readOnly', 'writeOnly', 'format', 'then', 'else'))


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
    'minProperties': 'object', 'items': 'array', 'minItems': 'array', 'maxItems': 'array',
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

    def _k_items(self, v, s):
        if 'prefixItems' in s or not isinstance(v, (bool, dict)):
            raise _Unsupported('prefixItems / array items')
        if v is False:
            return lambda x: not x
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


class _Kind(NamedTuple):
    schema: Dict[str, Any]
    validator: Any  # jsonschema.protocols.Validator: the authority, words the errors
    fast: Optional[_Check]


@functools.lru_cache(maxsize=None)
def _validator(kind: str, folder: Optional[str] = None) -> _Kind:
    path = Path(folder) if folder else schema_dir()
    file = path / f'{kind}.schema.json'
    try:
        schema_doc = json.loads(file.read_text(encoding='utf-8'))
    except FileNotFoundError:
        raise PayloadError(f'unknown payload kind {kind!r} (no {file.name})') from None
    cls = jsonschema.validators.validator_for(schema_doc)
    cls.check_schema(schema_doc)
    fast = compile_schema(schema_doc) if cls is jsonschema.Draft202012Validator else None
    return _Kind(schema_doc, cls(schema_doc), fast)


def schema(kind: str) -> Dict[str, Any]:
    """Return the JSON Schema of a payload kind."""
    return _validator(kind).schema


def _check(kind: str, data: Any) -> None:
    compiled = _validator(kind)
    if compiled.fast is not None and compiled.fast(data):
        return
    errors = sorted(compiled.validator.iter_errors(data), key=lambda e: list(e.absolute_path))
    if errors:
        first = errors[0]
        where = '/'.join(str(p) for p in first.absolute_path) or '(root)'
        raise PayloadError(f'{kind}: {where}: {first.message}')


def encode(kind: str, data: Mapping[str, Any]) -> str:
    """
    Validate ``data`` against the schema of ``kind`` and return its compact JSON text.

    :raises PayloadError: when the data violates the schema, holds NaN/inf or is not JSON
    """
    try:
        text = json.dumps(data, separators=(',', ':'), allow_nan=False)
    except ValueError as error:
        if 'Out of range float' in str(error):
            raise PayloadError(f'{kind}: NaN or infinite number in payload') from None
        raise PayloadError(f'{kind}: not JSON: {error}') from None
    except TypeError as error:
        raise PayloadError(f'{kind}: not JSON: {error}') from None
    _check(kind, data)
    return text


def decode(kind: str, text: str) -> Dict[str, Any]:
    """
    Parse JSON text and validate it against the schema of ``kind``.

    :raises PayloadError: for invalid JSON, NaN/inf, or a schema violation
    """
    def _reject_constant(name: str) -> None:
        raise PayloadError(f'{kind}: {name} is not allowed in payloads')

    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except (json.JSONDecodeError, TypeError) as error:
        raise PayloadError(f'{kind}: invalid JSON: {error}') from None
    _check(kind, data)
    return data
