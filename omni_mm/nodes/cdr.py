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
        for path, (_, _, code, count, _), values in zip(self.fields, slots, sentinels):
            packer = struct.Struct('<' + code)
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
            if count == 1 and not hasattr(value, '__len__'):
                packer.pack_into(out, offset, value)
            else:
                if len(value) != count:
                    raise ValueError(f'{self.type_name}: {len(value)} values for a field of '
                                     f'{count}')
                packer.pack_into(out, offset, *value)
        return bytes(out)
