# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Serialise fixed-layout messages fast: a CDR template whose numeric fields are patched in place.

The simulator publishes ``odom``, ``joint_states`` and ``wrist_wrench`` for every robot at every
step. Building the Python message and letting rclpy serialise it costs about 50 µs for an
``Odometry`` (its two 36-element covariances are Python objects); the bytes differ from one step
to the next only in a few numbers. :class:`CdrTemplate` serialises a prototype message once with
rclpy, finds where each varying field lies in the CDR bytes (each field is set to a distinct
sentinel and looked up, so no layout is written here by hand), and then makes each message by
copying the prototype's bytes and packing the new values at those offsets; ``Publisher.publish``
sends the bytes as they are. The wire is the same standard CDR: subscribers, recordings and
``ros2 topic echo`` see ordinary messages. ``test/test_node_cdr.py`` checks byte equality with
rclpy's own serialisation on random values.

A template holds for the prototype's strings and sequence lengths (frame ids, joint names): a
field not listed stays as in the prototype.
"""

import struct
from typing import Any, List, Sequence, Tuple

from rclpy.serialization import serialize_message

#: struct codes of the scalar ROS field types a template can patch (CDR is little-endian here)
_CODES = {'double': 'd', 'float': 'f', 'int32': 'i', 'uint32': 'I', 'int64': 'q',
          'uint64': 'Q'}


def _field_type(msg: Any, path: str) -> Tuple[Any, str, str]:
    """Return ``(parent message, attribute, ROS type)`` of the dotted ``path`` in ``msg``."""
    *parents, leaf = path.split('.')
    node = msg
    for name in parents:
        node = getattr(node, name)
    types = type(node).get_fields_and_field_types()
    if leaf not in types:
        raise ValueError(f'{type(msg).__name__}: no field {path!r}')
    return node, leaf, types[leaf]


class CdrTemplate:
    """
    The CDR bytes of a prototype message with some numeric fields to fill in.

    :param prototype: the message with every constant part set (frame ids, names, and each
        listed sequence at its final length)
    :param fields: dotted paths of the fields to fill: scalars of a type in :data:`_CODES`, or
        ``sequence<double>`` or ``sequence<float>`` fields (filled whole, at the prototype's
        length)
    """

    def __init__(self, prototype: Any, fields: Sequence[str]) -> None:
        """Serialise the prototype and locate every field (raises ValueError if it cannot)."""
        self.type_name = type(prototype).__name__
        self.fields = tuple(fields)
        slots: List[Tuple[Any, str, str, int, bool]] = []
        for path in self.fields:
            parent, leaf, ros_type = _field_type(prototype, path)
            if ros_type in _CODES:
                slots.append((parent, leaf, _CODES[ros_type], 1, False))
            elif ros_type in ('sequence<double>', 'sequence<float>'):
                count = len(getattr(parent, leaf))
                code = 'd' if ros_type == 'sequence<double>' else 'f'
                slots.append((parent, leaf, f'{count}{code}', count, True))
            else:
                raise ValueError(f'{self.type_name}.{path}: cannot patch a {ros_type}')
        # One distinct sentinel per number, so that each lies at exactly one place.
        sentinels = []
        serial = 0
        for parent, leaf, code, count, sequence in slots:
            values = []
            for _ in range(count):
                serial += 1
                values.append(self._sentinel(code[-1], serial))
            sentinels.append(values)
            setattr(parent, leaf, values if sequence else values[0])
        probe = serialize_message(prototype)
        if probe[:2] != b'\x00\x01':
            raise ValueError(f'{self.type_name}: not little-endian CDR ({probe[:4]!r})')
        self._formats: List[struct.Struct] = []
        self._offsets: List[int] = []
        self._counts: List[int] = []
        self._sequence = [slot[4] for slot in slots]
        for path, (_, _, code, count, _), values in zip(self.fields, slots, sentinels):
            packer = struct.Struct('<' + code)
            if count == 0:          # an empty sequence: nothing to fill or read
                self._formats.append(packer)
                self._offsets.append(0)
                self._counts.append(0)
                continue
            pattern = packer.pack(*values)
            offset = probe.find(pattern)
            if offset < 0 or probe.find(pattern, offset + 1) >= 0:
                raise ValueError(f'{self.type_name}.{path}: cannot locate the field')
            self._formats.append(packer)
            self._offsets.append(offset)
            self._counts.append(count)
        self._base = bytes(probe)

    @staticmethod
    def _sentinel(code: str, serial: int):
        if code in 'df':
            return 100.0 + serial * 0.0078125 + 0.00048828125   # exact in float32 and float64
        return 0x5A3C0000 + serial

    def constant_spans(self) -> List[Tuple[int, int]]:
        """Return the ``(start, end)`` byte ranges that no listed field covers."""
        spans, start = [], 0
        slots = sorted((o, p.size) for o, p, c in zip(self._offsets, self._formats, self._counts)
                       if c)
        for offset, size in slots:
            if offset > start:
                spans.append((start, offset))
            start = offset + size
        if start < len(self._base):
            spans.append((start, len(self._base)))
        return spans

    def unpack(self, data: bytes) -> Tuple[Any, ...]:
        """Return the listed fields of ``data`` (bytes of this template's layout), in order."""
        out = []
        for packer, offset, count, sequence in zip(self._formats, self._offsets, self._counts,
                                                   self._sequence):
            values = packer.unpack_from(data, offset) if count else ()
            out.append(values if sequence else values[0])
        return tuple(out)

    def serialize(self, *values) -> bytes:
        """
        Return the message's CDR bytes with ``values`` in the listed fields, in order.

        A scalar field takes a number, a sequence field a sequence of the prototype's length.
        """
        if len(values) != len(self._formats):
            raise ValueError(f'{self.type_name}: {len(values)} values for '
                             f'{len(self._formats)} fields')
        out = bytearray(self._base)
        for packer, offset, count, value in zip(self._formats, self._offsets, self._counts,
                                                values):
            if count == 0:
                if len(value):
                    raise ValueError(f'{self.type_name}: {len(value)} values for a field of 0')
            elif count == 1 and not hasattr(value, '__len__'):
                packer.pack_into(out, offset, value)
            else:
                if len(value) != count:
                    raise ValueError(f'{self.type_name}: {len(value)} values for a field of '
                                     f'{count}')
                packer.pack_into(out, offset, *value)
        return bytes(out)


class CdrReader:
    """
    Read some numeric fields of a message straight from its CDR bytes.

    rclpy builds the whole Python message of every delivery (about 40 µs for an ``Odometry``).
    A reader deserialises the first message of a layout with rclpy, makes a
    :class:`CdrTemplate` of it (the message as prototype: the same strings, sequence lengths and
    constant numbers) and from then on reads the listed fields at their offsets, after checking
    that every other byte equals the prototype's. A message that differs anywhere else (another
    frame id, another joint order, a covariance that changed) goes the slow way again and its
    layout is kept too (the last :data:`LAYOUTS` of them). What is read is exactly what rclpy
    would have given; ``test/test_node_cdr.py`` checks it on random messages.

    :param msg_type: the message class
    :param fields: dotted paths of the fields to read (as for :class:`CdrTemplate`)
    """

    #: layouts kept per reader
    LAYOUTS = 4

    def __init__(self, msg_type: Any, fields: Sequence[str]) -> None:
        """Read ``fields`` of ``msg_type`` messages."""
        self.msg_type = msg_type
        self.fields = tuple(fields)
        self._layouts: List[Tuple[bytes, List[Tuple[int, int]], Any, Any]] = []
        self.slow = 0

    def read(self, data: bytes) -> Tuple[Any, ...]:
        """
        Return the fields' values (a sequence field as a tuple) of the serialised ``data``.

        :raises ValueError: when ``data`` is not a ``msg_type`` message
        """
        return self.read_with_prototype(data)[0]

    def read_with_prototype(self, data: bytes) -> Tuple[Tuple[Any, ...], Any]:
        """
        Return ``(the fields' values, a message of the same layout)``.

        The message is the first one of this layout seen, as rclpy deserialised it: its other
        fields (frame ids, joint names, ...) are those of ``data``; do not modify it.

        :raises ValueError: when ``data`` is not a ``msg_type`` message
        """
        for base, spans, template, prototype in self._layouts:
            if len(data) == len(base) and all(data[a:b] == base[a:b] for a, b in spans):
                return template.unpack(data), prototype
        return self._learn(data)

    def _learn(self, data: bytes) -> Tuple[Tuple[Any, ...], Any]:
        from rclpy.serialization import deserialize_message
        self.slow += 1
        try:
            msg = deserialize_message(data, self.msg_type)
            prototype = deserialize_message(data, self.msg_type)
        except Exception as error:  # rclpy raises several types for bad bytes
            raise ValueError(f'{self.msg_type.__name__}: cannot deserialise {len(data)} bytes: '
                             f'{error}') from None
        values = []
        for path in self.fields:
            parent, leaf, _ = _field_type(msg, path)
            value = getattr(parent, leaf)
            values.append(tuple(float(v) for v in value) if hasattr(value, '__len__')
                          else value)
        try:
            template = CdrTemplate(msg, self.fields)
        except ValueError:
            return tuple(values), prototype     # a layout the sentinels cannot map: no fast path
        if template.serialize(*values) == bytes(data):
            self._layouts.insert(0, (template._base, template.constant_spans(), template,
                                     prototype))
            del self._layouts[self.LAYOUTS:]
        return tuple(values), prototype
