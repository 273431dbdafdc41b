# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The machinery every payload family shares: base structs, field types, one decode and encode.

The base structs, the constrained field types, the kind registry, and the one decode and encode
path.

A payload kind is one :class:`Payload` subclass (or a union of them, ``team_message``)
registered under its kind name with :func:`register`. :func:`decode` is the trust boundary: it
checks the size of the text, then one cached :class:`msgspec.json.Decoder` per type parses
and validates it (types, ranges, lengths, no unknown field); it raises :class:`PayloadError`
and nothing else, whatever the input. :func:`encode` serialises a typed struct without
validating it again, and refuses NaN and infinities (JSON has none; msgspec would write
``null``).

Pure Python (msgspec): no ROS import here.
"""

import json
import re
from typing import Annotated, Any, Dict, Literal, Mapping, Tuple, Union

import msgspec


class PayloadError(ValueError):
    """A payload is not valid JSON, violates its type, is too large, or names an unknown kind."""


#: the longest payload text :func:`decode` reads, in characters (str) or bytes
MAX_PAYLOAD_SIZE = 1 << 20

# ------------------------------------------------------------------------ field types
#: every float of a payload: finite (msgspec rejects JSON numbers out of the double range;
#: these bounds make the schema say it)
Float = Annotated[float, msgspec.Meta(ge=-1e300, le=1e300)]
NonNeg = Annotated[float, msgspec.Meta(ge=0.0, le=1e300)]
Positive = Annotated[float, msgspec.Meta(gt=0.0, le=1e300)]
Unit = Annotated[float, msgspec.Meta(ge=0.0, le=1.0)]
#: integers: counters, indices, sequence numbers (JSON-safe range)
Count = Annotated[int, msgspec.Meta(ge=0, le=2 ** 53)]
Index = Annotated[int, msgspec.Meta(ge=0, le=1 << 16)]
#: robot and object ids (the team protocol's bound), longer names and free text
Id = Annotated[str, msgspec.Meta(min_length=1, max_length=64)]
CfpId = Annotated[str, msgspec.Meta(min_length=1, max_length=200)]
Name = Annotated[str, msgspec.Meta(max_length=256)]
Text = Annotated[str, msgspec.Meta(max_length=4096)]
XY = Tuple[Float, Float]
Pose = Tuple[Float, Float, Float]
Version = Literal[1]
#: a payload's signature: hex HMAC-SHA256 of its text without this field (team_auth)
Auth = Annotated[str, msgspec.Meta(min_length=64, max_length=64, description=(
    'hex HMAC-SHA256 of the payload text without this field, put last'))]

UNSET = msgspec.UNSET
UnsetType = msgspec.UnsetType


class Payload(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """Base of the top-level payload structs: keyword fields, no unknown field on the wire."""


class Part(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """Base of the nested objects of a payload."""


# ------------------------------------------------------------------------ registry
_KINDS: Dict[str, Any] = {}
_DECODERS: Dict[Any, msgspec.json.Decoder] = {}
_ENCODER = msgspec.json.Encoder()
_PLAIN = msgspec.json.Decoder()
_PROBE = msgspec.msgpack.Encoder()
#: a non-finite double in msgpack: 0xcb, then an exponent of all ones (7ff or fff)
_NON_FINITE = re.compile(rb'\xcb[\x7f\xff][\xf0-\xff]')


def register(kind: str, tp: Any) -> Any:
    """Register ``tp`` (a struct or a union of structs) as the type of payload ``kind``."""
    if kind in _KINDS and _KINDS[kind] is not tp:
        raise ValueError(f'payload kind {kind!r} registered twice')
    _KINDS[kind] = tp
    return tp


def kinds() -> Dict[str, Any]:
    """Return the registered payload kinds and their types."""
    return dict(_KINDS)


def type_of(kind_or_type: Any) -> Any:
    """Return the type of a payload kind name (a type is returned as it is)."""
    if isinstance(kind_or_type, str):
        try:
            return _KINDS[kind_or_type]
        except KeyError:
            raise PayloadError(f'unknown payload kind {kind_or_type!r}') from None
    return kind_or_type


def _name(tp: Any) -> str:
    for kind, known in _KINDS.items():
        if known is tp:
            return kind
    return getattr(tp, '__name__', str(tp))


def _decoder(tp: Any) -> msgspec.json.Decoder:
    decoder = _DECODERS.get(tp)
    if decoder is None:
        decoder = _DECODERS[tp] = msgspec.json.Decoder(tp)
    return decoder


def decode(kind_or_type: Any, text: Union[str, bytes]) -> Any:
    """
    Parse and validate payload text into its typed struct.

    :param kind_or_type: a kind name (``'reference'``) or a registered type
    :param text: the payload text (``std_msgs/String.data``) or its UTF-8 bytes
    :raises PayloadError: for anything else than a valid payload of that kind, and only that
    """
    tp = type_of(kind_or_type)
    try:
        size = len(text)
    except TypeError:
        raise PayloadError(f'{_name(tp)}: expected str or bytes, got '
                           f'{type(text).__name__}') from None
    if size > MAX_PAYLOAD_SIZE:
        raise PayloadError(f'{_name(tp)}: payload of {size} exceeds {MAX_PAYLOAD_SIZE}')
    try:
        return _decoder(tp).decode(text)
    except (msgspec.DecodeError, TypeError) as error:
        raise PayloadError(f'{_name(tp)}: {error}') from None
    except Exception as error:  # a decoder fault must not escape the boundary either
        raise PayloadError(f'{_name(tp)}: undecodable: {type(error).__name__}: '
                           f'{error}') from None


def decode_dict(kind_or_type: Any, text: Union[str, bytes]) -> Dict[str, Any]:
    """
    Validate payload text like :func:`decode`, and return it as plain JSON values.

    For readers written against the mapping shape of a payload: dicts and lists exactly as on
    the wire (an absent optional field stays absent), parsed once more after validation.

    :raises PayloadError: as :func:`decode`
    """
    decode(kind_or_type, text)
    return _PLAIN.decode(text)


def as_dict(payload: Any) -> Dict[str, Any]:
    """Return a payload struct as builtin values (dicts; tuples stay tuples; unset left out)."""
    return msgspec.to_builtins(payload)


def _check_finite(kind: str, payload: Any) -> None:
    """Raise PayloadError when ``payload`` holds a NaN or an infinity."""
    try:
        probe = _PROBE.encode(payload)
    except (TypeError, ValueError, OverflowError) as error:
        raise PayloadError(f'{kind}: not encodable: {error}') from None
    if _NON_FINITE.search(probe) is None:
        return  # the usual case: no float with the exponent of NaN/inf, nothing to walk
    try:  # maybe a false match in other bytes: the exact check
        json.dumps(msgspec.to_builtins(payload), allow_nan=False)
    except ValueError:
        raise PayloadError(f'{kind}: NaN or infinite number in payload') from None


def encode(kind_or_type: Any, payload: Any) -> str:
    """
    Return the compact JSON text of a payload.

    A struct of the kind's type is serialised as it is (typed: no validation again); a
    mapping (a producer that builds plain dicts) is converted to the kind's type first, which
    checks it. Either way NaN and infinities are refused: they never reach the wire.

    :raises PayloadError: for NaN/inf, a mapping that does not fit the kind, or an object
        that is not of the kind's type
    """
    tp = type_of(kind_or_type)
    kind = _name(tp)
    if isinstance(payload, Mapping):
        try:
            payload = msgspec.convert(payload, tp)
        except (msgspec.ValidationError, TypeError, ValueError) as error:
            raise PayloadError(f'{kind}: {error}') from None
    elif not _is_instance(payload, tp):
        raise PayloadError(f'{kind}: expected a {kind} struct or mapping, got '
                           f'{type(payload).__name__}')
    _check_finite(kind, payload)
    try:
        return _ENCODER.encode(payload).decode('utf-8')
    except (TypeError, ValueError, OverflowError) as error:
        raise PayloadError(f'{kind}: not encodable: {error}') from None


def _is_instance(payload: Any, tp: Any) -> bool:
    members = getattr(tp, '__args__', None)
    if members is not None and getattr(tp, '__origin__', None) is Union:
        return isinstance(payload, members)
    return isinstance(payload, tp)


DIALECT = 'https://json-schema.org/draft/2020-12/schema'


def schema(kind: str) -> Dict[str, Any]:
    """Return the JSON Schema document of payload ``kind`` (generated from its type)."""
    tp = type_of(kind)
    generated = msgspec.json.schema(tp)
    defs = generated.pop('$defs', {})
    ref = generated.get('$ref', '')
    if ref.startswith('#/$defs/'):
        root = dict(defs.pop(ref[len('#/$defs/'):]))
    else:
        root = generated
    doc: Dict[str, Any] = {'$schema': DIALECT, '$id': f'omni_mm/{kind}.schema.json',
                           'title': kind}
    doc.update(root)
    doc['title'] = kind
    if defs:
        doc['$defs'] = defs
    return doc
