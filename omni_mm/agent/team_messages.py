# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The team messages on ``/team/messages``: envelope, per-kind bodies, sequence numbers.

Every message is a JSON envelope ``team_message`` (``msg_schemas/team_message.schema.json``,
version 1) ``{version, kind, sender, receiver, seq, stamp_s, body}`` whose ``body`` schema
depends on ``kind`` (the schema's ``$defs``). Past the boundary a message is a frozen
:class:`TeamMessage` holding one frozen body dataclass per kind.

Duplicates are recognised by :class:`DuplicateFilter` from ``(sender, seq, stamp_s)``: the same
sender and sequence number with the same stamp is a copy; the same sequence number with another
stamp is a restarted sender (its counter began again) and is accepted. Late and reordered
messages are not dropped here: the protocol (:mod:`omni_mm.agent.negotiation`) judges them by
their content (call-for-proposals id, revision, time stamp).

Pure Python: no ROS import here.
"""

from collections import OrderedDict
import dataclasses
from dataclasses import dataclass
from typing import Any, Dict, Mapping, Optional, Tuple, Type, Union

from omni_mm.io import payloads
from omni_mm.io.payloads import PayloadError

VERSION = 1
BROADCAST = '*'
SCHEMA_KIND = 'team_message'

XY = Tuple[float, float]
MAX_WAY_POINTS = 32   # points of a way handed over with the lead (role_switch)


@dataclass(frozen=True)
class ObjectFound:
    """Help request: an object that needs ``carriers`` robots was found."""

    object_id: str
    pose: Tuple[float, float, float]
    grasp_points: Tuple[XY, ...]
    carriers: int


@dataclass(frozen=True)
class CallForProposals:
    """The manager asks every robot to bid on the grasp points of one object."""

    cfp_id: str
    attempt: int
    object_id: str
    pose: Tuple[float, float, float]
    grasp_points: Tuple[XY, ...]
    carriers: int
    goal: Optional[XY]
    deadline_s: float


@dataclass(frozen=True)
class Bid:
    """Cost (path length estimate, m) to reach each grasp point; ``None`` = unreachable."""

    cfp_id: str
    object_id: str
    costs: Tuple[Optional[float], ...]


@dataclass(frozen=True)
class Carrier:
    """One member of a carrying team: robot, its grasp point index and its bid cost (m)."""

    robot: str
    grasp_index: int
    cost: float


@dataclass(frozen=True)
class Award:
    """The manager gives one grasp point and a role to the receiver."""

    cfp_id: str
    object_id: str
    revision: int
    grasp_index: int
    grasp_point: XY
    role: str
    leader: str
    carriers: Tuple[Carrier, ...]
    goal: Optional[XY]


@dataclass(frozen=True)
class Accept:
    """The awarded robot commits to its grasp point (answers one award revision)."""

    cfp_id: str
    object_id: str
    revision: int
    grasp_index: int


@dataclass(frozen=True)
class Reject:
    """A refusal (busy, declined) or a withdrawal (not selected, cancelled, reassigned)."""

    cfp_id: Optional[str]
    object_id: str
    reason: str
    busy_with: Optional[str] = None


@dataclass(frozen=True)
class Ready:
    """The sender is at its grasp point and holds the object."""

    cfp_id: str
    object_id: str
    grasp_index: int


@dataclass(frozen=True)
class StartTransport:
    """The leader starts the transport: followers comply, the leader moves to the goal."""

    cfp_id: str
    object_id: str
    leader: str
    carriers: Tuple[str, ...]
    goal: Optional[XY]


@dataclass(frozen=True)
class Blocked:
    """The sender is blocked (no progress, or a watchdog fault), or no longer (``cleared``)."""

    cfp_id: Optional[str]
    object_id: Optional[str]
    reason: str
    blocked: bool


@dataclass(frozen=True)
class RoleSwitch:
    """The leadership of a carrying team moves from ``old_leader`` to ``new_leader``."""

    cfp_id: str
    object_id: str
    old_leader: str
    new_leader: str
    reason: str
    way: Tuple[XY, ...] = ()    # the old leader's way (world points), for the new leader


@dataclass(frozen=True)
class Done:
    """The leader declares the object delivered: every carrier releases it."""

    cfp_id: str
    object_id: str


@dataclass(frozen=True)
class Heartbeat:
    """Periodic liveness and state of the sender (``cfp_id`` of its task or auction)."""

    cfp_id: Optional[str]
    state: str
    object_id: Optional[str]
    role: str
    blocked: bool
    fault: bool
    position: Optional[XY] = None   # the sender, world frame (m): others keep off its team


Body = Union[ObjectFound, CallForProposals, Bid, Award, Accept, Reject, Ready, StartTransport,
             Blocked, RoleSwitch, Done, Heartbeat]

BODY_TYPES: Dict[str, Type[Any]] = {
    'object_found': ObjectFound,
    'call_for_proposals': CallForProposals,
    'bid': Bid,
    'award': Award,
    'accept': Accept,
    'reject': Reject,
    'ready': Ready,
    'start_transport': StartTransport,
    'blocked': Blocked,
    'role_switch': RoleSwitch,
    'done': Done,
    'heartbeat': Heartbeat,
}
KIND_OF: Dict[Type[Any], str] = {cls: kind for kind, cls in BODY_TYPES.items()}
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


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def to_dict(message: TeamMessage) -> Dict[str, Any]:
    """Return the plain JSON-ready envelope of a message."""
    return {'version': VERSION, 'kind': message.kind, 'sender': message.sender,
            'receiver': message.receiver, 'seq': message.seq,
            'stamp_s': float(message.stamp_s), 'body': _plain(message.body)}


def _tuple(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_tuple(v) for v in value)
    return value


def _body_from(kind: str, data: Mapping[str, Any]) -> Body:
    cls = BODY_TYPES[kind]
    kwargs = {key: _tuple(value) for key, value in data.items()}
    if cls is Award:
        kwargs['carriers'] = tuple(Carrier(**c) for c in data['carriers'])
    return cls(**kwargs)


def from_dict(data: Mapping[str, Any]) -> TeamMessage:
    """
    Build a message from an already validated envelope mapping.

    :raises PayloadError: when the body does not fit its kind
    """
    try:
        body = _body_from(data['kind'], data['body'])
    except (KeyError, TypeError) as error:
        raise PayloadError(f'{SCHEMA_KIND}: bad body: {error}') from None
    return TeamMessage(sender=data['sender'], receiver=data['receiver'], seq=int(data['seq']),
                       stamp_s=float(data['stamp_s']), body=body)


def encode(message: TeamMessage) -> str:
    """
    Validate a message against ``team_message`` and return its JSON text.

    :raises PayloadError: when the message violates the schema
    """
    return payloads.encode(SCHEMA_KIND, to_dict(message))


def decode(text: str) -> TeamMessage:
    """
    Parse and validate the JSON text of a team message.

    :raises PayloadError: for invalid JSON, an unknown kind or version, or a schema violation
    """
    return from_dict(payloads.decode(SCHEMA_KIND, text))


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
