# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The latest message of a fast topic, deserialised only when a slower loop reads it.

Perception samples at 20 Hz and the watchdog checks at 20 Hz, but ``odom`` and ``joint_states``
arrive at every simulator step (50 Hz). rclpy turns each CDR message into Python objects before
the callback runs — about 40 µs for an ``Odometry`` (its covariances), against about 10 µs for
the same delivery kept raw (``create_subscription(..., raw=True)``). :class:`LatestRaw` is the
callback of such a raw subscription: it keeps the last bytes and when they came, and
:meth:`LatestRaw.take` deserialises them once, when the node's own loop wants them.
"""

from typing import Any, Generic, Optional, Type, TypeVar

from rclpy.serialization import deserialize_message

MsgT = TypeVar('MsgT')


class LatestRaw(Generic[MsgT]):
    """Callback of a raw subscription that keeps only the newest message, undecoded."""

    def __init__(self, msg_type: Type[MsgT], on_arrival=None, decode=None) -> None:
        """
        Keep messages of ``msg_type``.

        :param on_arrival: optional ``f()`` called on every delivery (e.g. a liveness mark)
        :param decode: optional ``f(bytes)`` that reads the bytes instead of rclpy's
            deserialisation (e.g. a :class:`omni_mm.nodes.cdr.CdrReader`); it raises
            ValueError for bad bytes
        """
        self._decode = decode
        self.msg_type = msg_type
        self.count = 0
        self._data: Optional[bytes] = None
        self._msg: Optional[MsgT] = None
        self._fresh = False
        self._on_arrival = on_arrival

    def __call__(self, data: bytes) -> None:
        """Keep ``data`` (the serialised message) as the newest."""
        self._data = data
        self._msg = None
        self._fresh = True
        self.count += 1
        if self._on_arrival is not None:
            self._on_arrival()

    def take(self) -> Optional[MsgT]:
        """
        Return the newest message if it came since the last call, else None.

        :raises ValueError: when the bytes do not deserialise as ``msg_type`` (the message is
            then consumed)
        """
        if not self._fresh:
            return None
        self._fresh = False
        return self.latest()

    def latest(self) -> Optional[MsgT]:
        """Return the newest message (deserialised once), or None before the first."""
        if self._msg is None and self._data is not None:
            try:
                self._msg = self._decode(self._data) if self._decode is not None else \
                    deserialize_message(self._data, self.msg_type)
            except Exception as error:  # rclpy raises several types for bad bytes
                size, self._data = len(self._data), None
                raise ValueError(f'{self.msg_type.__name__}: cannot read {size} bytes: '
                                 f'{error}') from None
        return self._msg


def attach(node: Any, msg_type: Type[MsgT], topic: str, qos: Any,
           on_arrival=None, decode=None) -> LatestRaw[MsgT]:
    """Subscribe ``node`` to ``topic`` raw and return the :class:`LatestRaw` it fills."""
    latest = LatestRaw(msg_type, on_arrival, decode)
    node.create_subscription(msg_type, topic, latest, qos, raw=True)
    return latest
