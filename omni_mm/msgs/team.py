# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The team layer's payloads: ``team_message`` (on ``/team/messages``) and ``assignment``.

``team_message`` is an envelope ``{version, kind, sender, receiver, seq, stamp_s, body, auth}``
(``auth``: the signature, :mod:`omni_mm.agent.team_auth`; absent in an unauthenticated team)
whose body type depends on ``kind``: on the wire one envelope struct per kind, tagged by ``kind``
(:data:`TeamMessageWire`); in the program the frozen body structs below, the ones
:mod:`omni_mm.agent.team_messages` and :mod:`omni_mm.agent.negotiation` build and read.
``assignment`` is what negotiation tells action_selection (:class:`Assignment`, read by
:class:`omni_mm.agent.behaviour.Assignment`).
"""

from typing import Annotated, Literal, Optional, Tuple, Union

import msgspec

from omni_mm.msgs.base import (Auth, CfpId, Count, Float, Id, Index, NonNeg, Part, Payload, Pose,
                               register, UNSET, UnsetType, Version, XY)

MAX_TEAM = 16   # carriers of one object, grasp points, bids
GraspPoints = Annotated[Tuple[XY, ...], msgspec.Meta(min_length=1, max_length=MAX_TEAM)]
Carriers = Annotated[int, msgspec.Meta(ge=1, le=MAX_TEAM)]
Revision = Count
Seq = Annotated[int, msgspec.Meta(ge=1, le=2 ** 53)]
Role = Literal['none', 'leader', 'follower']


class Body(Part, frozen=True):
    """Base of the team message bodies (frozen: past the boundary a message is a value)."""


class ObjectFound(Body, frozen=True):
    """Help request: an object that needs ``carriers`` robots was found."""

    object_id: Id
    pose: Pose
    grasp_points: GraspPoints
    carriers: Carriers


class CallForProposals(Body, frozen=True):
    """The manager asks every robot to bid on the grasp points of one object."""

    cfp_id: CfpId
    attempt: Annotated[int, msgspec.Meta(ge=1, le=2 ** 53)]
    object_id: Id
    pose: Pose
    grasp_points: GraspPoints
    carriers: Carriers
    goal: Optional[XY]
    deadline_s: Float


class Bid(Body, frozen=True):
    """Cost (path length estimate, m) to reach each grasp point; None = unreachable."""

    cfp_id: CfpId
    object_id: Id
    costs: Annotated[Tuple[Optional[NonNeg], ...], msgspec.Meta(min_length=1,
                                                                max_length=MAX_TEAM)]


class Carrier(Part, frozen=True):
    """One member of a carrying team: robot, its grasp point index and its bid cost (m)."""

    robot: Id
    grasp_index: Index
    cost: NonNeg


class Award(Body, frozen=True):
    """The manager gives one grasp point and a role to one robot."""

    cfp_id: CfpId
    object_id: Id
    revision: Revision
    grasp_index: Index
    grasp_point: XY
    role: Literal['leader', 'follower']
    leader: Id
    carriers: Annotated[Tuple[Carrier, ...], msgspec.Meta(min_length=1, max_length=MAX_TEAM)]
    goal: Optional[XY]


class Accept(Body, frozen=True):
    """The awarded robot commits to its grasp point."""

    cfp_id: CfpId
    object_id: Id
    revision: Revision
    grasp_index: Index


class Reject(Body, frozen=True):
    """A refusal (bidder or awardee busy) or a withdrawal (manager)."""

    cfp_id: Optional[CfpId]
    object_id: Id
    reason: Literal['busy', 'not_selected', 'cancelled', 'duplicate_manager', 'reassigned',
                    'declined']
    busy_with: Optional[Id] = None


class Ready(Body, frozen=True):
    """The carrier is at its grasp point and holds the object."""

    cfp_id: CfpId
    object_id: Id
    grasp_index: Index


class StartTransport(Body, frozen=True):
    """The leader starts the transport: followers comply, the leader moves to the goal."""

    cfp_id: CfpId
    object_id: Id
    leader: Id
    carriers: Annotated[Tuple[Id, ...], msgspec.Meta(min_length=1, max_length=MAX_TEAM)]
    goal: Optional[XY]


class Blocked(Body, frozen=True):
    """The sender is blocked (or no longer: ``blocked`` false)."""

    cfp_id: Optional[CfpId]
    object_id: Optional[Id]
    reason: Literal['no_progress', 'fault', 'cleared']
    blocked: bool


class RoleSwitch(Body, frozen=True):
    """The leadership of a carrying team moves to another carrier."""

    cfp_id: CfpId
    object_id: Id
    old_leader: Id
    new_leader: Id
    reason: Annotated[str, msgspec.Meta(max_length=64)]


class Done(Body, frozen=True):
    """The leader declares the object delivered: every carrier releases it."""

    cfp_id: CfpId
    object_id: Id


class Heartbeat(Body, frozen=True):
    """Periodic liveness and state of the sender."""

    cfp_id: Optional[CfpId]
    state: Literal['idle', 'managing', 'bidding', 'approach', 'grasp', 'transport', 'release']
    object_id: Optional[Id]
    role: Role
    blocked: bool
    fault: bool
    #: the sender, world frame (m), from its odometry: others keep off its team; None: unknown
    position: Optional[XY] = None


#: the body type of each message kind
BODY_TYPES = {
    'object_found': ObjectFound, 'call_for_proposals': CallForProposals, 'bid': Bid,
    'award': Award, 'accept': Accept, 'reject': Reject, 'ready': Ready,
    'start_transport': StartTransport, 'blocked': Blocked, 'role_switch': RoleSwitch,
    'done': Done, 'heartbeat': Heartbeat,
}
KIND_OF = {cls: kind for kind, cls in BODY_TYPES.items()}


class Envelope(Payload, tag_field='kind'):
    """The envelope of every team message (one subclass per ``kind``, the tag)."""

    version: Version
    sender: Id
    receiver: Annotated[Id, msgspec.Meta(description="robot id, or '*' for broadcast")]
    seq: Annotated[Seq, msgspec.Meta(description='per-sender sequence number, +1 per message')]
    stamp_s: Annotated[NonNeg, msgspec.Meta(description='sender time (sim time), s')]
    #: HMAC-SHA256 of the text without this field (:mod:`omni_mm.agent.team_auth`)
    auth: Union[Auth, UnsetType] = UNSET


def _envelope(kind: str, body: type) -> type:
    name = ''.join(part.title() for part in kind.split('_')) + 'Message'
    return msgspec.defstruct(name, [('body', body)], bases=(Envelope,), tag=kind,
                             module=__name__, kw_only=True, forbid_unknown_fields=True)


#: one envelope struct per kind, e.g. ``ENVELOPES['award'](version=1, ..., body=Award(...))``
ENVELOPES = {kind: _envelope(kind, body) for kind, body in sorted(BODY_TYPES.items())}
TeamMessageWire = Union[tuple(ENVELOPES.values())]
register('team_message', TeamMessageWire)


class Assignment(Payload):
    """What negotiation tells action_selection (per robot, transient local)."""

    version: Version
    stamp_s: NonNeg
    robot: Id
    object_id: Optional[Id]
    grasp_index: Optional[Index]
    grasp_point: Optional[XY]
    role: Role
    partners: Annotated[Tuple[Id, ...], msgspec.Meta(max_length=MAX_TEAM)]
    goal: Optional[XY]
    phase: Literal['idle', 'approach', 'grasp', 'transport', 'release', 'done']
    leader: Optional[Id] = None


register('assignment', Assignment)
