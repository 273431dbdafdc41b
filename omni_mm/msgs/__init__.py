# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The typed JSON payloads carried on ``std_msgs/String`` topics: one definition per payload.

Each payload kind is a :class:`msgspec.Struct` (or a tagged union of them) in the module of its
family, used by the writer and the reader alike:

============== ============================================ =============================
module         kinds                                        structs
============== ============================================ =============================
``team``       ``team_message``, ``assignment``             ``TeamMessageWire``, bodies,
                                                            ``Assignment``
``perception`` ``perception``                               ``Perception``
``behaviour``  ``reference``, ``behaviour_state``           ``Reference``,
                                                            ``BehaviourState``
``world``      ``world_state``, ``detections``              ``WorldState``, ``Detections``
``watchdog``   ``watchdog_state``                           ``WatchdogState``
``echoes``     ``shared_echoes``                            ``SharedEchoes``
============== ============================================ =============================

:func:`decode` validates at the trust boundary and raises :class:`PayloadError` only;
:func:`encode` serialises without validating a struct again and refuses NaN/inf. The published
contract ``msg_schemas/<kind>.schema.json`` is generated from the structs
(``python -m omni_mm.msgs.generate --write``).
"""

from omni_mm.msgs import behaviour, echoes, perception, team, watchdog, world  # noqa: F401
from omni_mm.msgs.base import (as_dict, decode, decode_dict, encode, kinds, MAX_PAYLOAD_SIZE,
                               PayloadError, schema, type_of)

__all__ = ['as_dict', 'decode', 'decode_dict', 'encode', 'kinds', 'MAX_PAYLOAD_SIZE',
           'PayloadError', 'schema', 'type_of']
