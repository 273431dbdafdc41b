# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The ``watchdog_state`` payload: the watchdog's verdict for one robot (watchdog -> negotiation).

Written by :meth:`omni_mm.agent.watchdog.WatchdogStatus.to_dict`, on change and periodically.
"""

from typing import Annotated, List

import msgspec

from omni_mm.msgs.base import Id, NonNeg, Part, Payload, register, Version


class Fault(Part):
    """One fault the watchdog found."""

    name: Annotated[str, msgspec.Meta(max_length=128)]
    reason: Annotated[str, msgspec.Meta(max_length=256)]


class WatchdogState(Payload):
    """The watchdog verdict for one robot."""

    version: Version
    stamp_s: NonNeg
    robot: Id
    tripped: Annotated[bool, msgspec.Meta(description='e_stop is latched true')]
    blocked: Annotated[bool, msgspec.Meta(description='no progress while commanded')]
    faults: Annotated[List[Fault], msgspec.Meta(max_length=64)]


register('watchdog_state', WatchdogState)
