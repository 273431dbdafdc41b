# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The ``shared_echoes`` payload: sonar echoes a carrier saw since its last message.

One point per echo-memory cell (map frame, m), for its partners in the transport of one object
(action_selection -> the partners' action_selection, on ``/team/echoes``): the partners add
them to their echo memory, so the team plans over one picture.
"""

from typing import Annotated, Tuple

import msgspec

from omni_mm.msgs.base import Id, NonNeg, Payload, register, Version, XY

MAX_POINTS = 400


class SharedEchoes(Payload):
    """Echo points a carrier shares with its partners."""

    version: Version
    sender: Id
    object_id: Id
    stamp_s: NonNeg
    points: Annotated[Tuple[XY, ...], msgspec.Meta(max_length=MAX_POINTS)]


register('shared_echoes', SharedEchoes)
