# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Encode and decode the JSON payloads carried on ``std_msgs/String`` topics.

One versioned JSON Schema per payload kind lives in ``msg_schemas/<kind>.schema.json``
(``additionalProperties: false``, a required ``version``). :func:`decode` parses and validates,
:func:`encode` validates and serialises; both raise :class:`PayloadError` and nothing else, so a
node callback catches exactly that error, counts and logs the drop, and goes on.

Pure Python (json + jsonschema): no ROS import here.
"""

import functools
import json
import math
from pathlib import Path
from typing import Any, Dict, Mapping, Optional

import jsonschema

from omni_mm.resources import schema_dir


class PayloadError(ValueError):
    """A payload is not valid JSON, or violates its schema, or names an unknown kind."""


@functools.lru_cache(maxsize=None)
def _validator(kind: str, folder: Optional[str] = None) -> jsonschema.protocols.Validator:
    path = Path(folder) if folder else schema_dir()
    file = path / f'{kind}.schema.json'
    try:
        schema = json.loads(file.read_text(encoding='utf-8'))
    except FileNotFoundError:
        raise PayloadError(f'unknown payload kind {kind!r} (no {file.name})') from None
    cls = jsonschema.validators.validator_for(schema)
    cls.check_schema(schema)
    return cls(schema)


def schema(kind: str) -> Dict[str, Any]:
    """Return the JSON Schema of a payload kind."""
    return _validator(kind).schema


def _check(kind: str, data: Any) -> None:
    errors = sorted(_validator(kind).iter_errors(data), key=lambda e: list(e.absolute_path))
    if errors:
        first = errors[0]
        where = '/'.join(str(p) for p in first.absolute_path) or '(root)'
        raise PayloadError(f'{kind}: {where}: {first.message}')


def _finite(value: Any) -> bool:
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, Mapping):
        return all(_finite(v) for v in value.values())
    if isinstance(value, (list, tuple)):
        return all(_finite(v) for v in value)
    return True


def encode(kind: str, data: Mapping[str, Any]) -> str:
    """
    Validate ``data`` against the schema of ``kind`` and return its compact JSON text.

    :raises PayloadError: when the data violates the schema or holds NaN/inf
    """
    if not _finite(data):
        raise PayloadError(f'{kind}: NaN or infinite number in payload')
    _check(kind, data)
    return json.dumps(data, separators=(',', ':'), allow_nan=False)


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
