# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The team messages on ``/team/messages``: envelope, per-kind bodies, sequence numbers.

Every message is a JSON envelope ``team_message`` (``msg_schemas/team_message.schema.json``,
version 1) ``{version, kind, sender, receiver, seq, stamp_s, body}`` whose ``body`` type
depends on ``kind``. The bodies are the frozen structs of :mod:`omni_mm.msgs.team`; past the
boundary a message is a frozen :class:`TeamMessage` holding one of them.

Duplicates are recognised by :class:`DuplicateFilter` from ``(sender, seq, stamp_s)``: the same
sender and sequence number with the same stamp is a copy; the same sequence number with another
stamp is a restarted sender (its counter began again) and is accepted. Late and reordered
messages are not dropped here: the protocol (:mod:`omni_mm.agent.negotiation`) judges them by
their content (call-for-proposals id, revision, time stamp).

Pure Python: no ROS import here.
"""

from collections import OrderedDict
from dataclasses import dataclass
from typing import Dict, Tuple, Union

from omni_mm import msgs
from omni_mm.msgs import PayloadError
from omni_mm.msgs.team import (Accept, Award, Bid, Blocked, BODY_TYPES, CallForProposals,
                               Carrier, Done, ENVELOPES, Heartbeat, KIND_OF, ObjectFound, Ready,
                               Reject, RoleSwitch, StartTransport)

VERSION = 1
BROADCAST = '*'
SCHEMA_KIND = 'team_message'

XY = Tuple[float, float]

__all__ = ['Accept', 'Award', 'Bid', 'Blocked', 'BODY_TYPES', 'CallForProposals', 'Carrier',
           'Done', 'Heartbeat', 'KIND_OF', 'KINDS', 'ObjectFound', 'PayloadError', 'Ready',
           'Reject', 'RoleSwitch', 'StartTransport', 'TeamMessage']

# The bodies are the msgspec structs of omni_mm.msgs.team (frozen): the one definition the
# wire, this module and the negotiation share.
Body = Union[ObjectFound, CallForProposals, Bid, Award, Accept, Reject, Ready, StartTransport,
             Blocked, RoleSwitch, Done, Heartbeat]
KINDS = tuple(BODY_TYPES)


@dataclass(frozen=True)
class TeamMessage:
    """One envelope: who sends what to whom, with a per-sender sequence number and a stamp."""

    sender: str
    receiver: str
    seq: int
    stamp_s: float
    body: Body

    @property
    def kind(self) -> str:
        """Return the kind of the body, e.g. ``award``."""
        return KIND_OF[type(self.body)]

    def is_for(self, robot: str) -> bool:
        """Return whether ``robot`` should read this message (addressed to it or broadcast)."""
        return self.receiver in (BROADCAST, robot)


def to_wire(message: TeamMessage) -> msgs.team.Envelope:
    """Return the wire envelope struct of a message."""
    return ENVELOPES[message.kind](version=VERSION, sender=message.sender,
                                   receiver=message.receiver, seq=message.seq,
                                   stamp_s=float(message.stamp_s), body=message.body)


def from_wire(envelope: msgs.team.Envelope) -> TeamMessage:
    """Return the message of a decoded (validated) wire envelope."""
    return TeamMessage(sender=envelope.sender, receiver=envelope.receiver, seq=envelope.seq,
                       stamp_s=envelope.stamp_s, body=envelope.body)


def encode(message: TeamMessage) -> str:
    """
    Return the JSON text of a message (``team_message``).

    :raises PayloadError: when it holds NaN or an infinity
    """
    return msgs.encode(SCHEMA_KIND, to_wire(message))


def decode(text: str) -> TeamMessage:
    """
    Parse and validate the JSON text of a team message.

    :raises PayloadError: for invalid JSON, an unknown kind or version, or a type violation
    """
    return from_wire(msgs.decode(SCHEMA_KIND, text))


class SequenceCounter:
    """Per-sender sequence numbers: 1, 2, 3, ..."""

    def __init__(self, start: int = 1) -> None:
        """Start counting at ``start`` (≥ 1)."""
        self._next = max(1, int(start))

    def take(self) -> int:
        """Return the next sequence number."""
        value = self._next
        self._next += 1
        return value


class DuplicateFilter:
    """
    Recognise copies of messages already seen, per sender, in a bounded window.

    A message is a duplicate when the same ``(sender, seq)`` was seen with the same ``stamp_s``.
    Sequence numbers are remembered per sender for the last ``window`` messages.
    """

    def __init__(self, window: int = 256) -> None:
        """Remember the last ``window`` sequence numbers of every sender."""
        self._window = max(1, int(window))
        self._seen: Dict[str, 'OrderedDict[int, float]'] = {}

    def is_duplicate(self, sender: str, seq: int, stamp_s: float) -> bool:
        """Return whether this is a copy; otherwise remember it and return ``False``."""
        seen = self._seen.setdefault(sender, OrderedDict())
        if seen.get(seq) == stamp_s:
            return True
        seen[seq] = stamp_s
        seen.move_to_end(seq)
        while len(seen) > self._window:
            seen.popitem(last=False)
        return False
