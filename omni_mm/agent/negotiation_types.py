# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The values the team negotiation protocol reads, writes and keeps.

What goes in (:class:`Sighting` from ``perception``, :class:`BehaviourInput` from
``behaviour_state``, with their payload readers), what comes out (:class:`Assignment`, the
``assignment`` payload), and the records :class:`omni_mm.agent.negotiation.Negotiation` keeps
per object, peer, auction, open bid, task and repeated message. Pure Python.
"""

from dataclasses import dataclass, field
import math
from typing import Dict, List, Mapping, Optional, Set, Tuple

from omni_mm import msgs
from omni_mm.agent.team_messages import Carrier

XY = Tuple[float, float]
PHASES = ('idle', 'approach', 'grasp', 'transport', 'release', 'done')
ROLES = ('none', 'leader', 'follower')


@dataclass(frozen=True)
class Sighting:
    """An object seen by this robot's perception (world frame ``map``)."""

    object_id: str
    pose: Tuple[float, float, float]
    grasp_points: Tuple[XY, ...]
    carriers: int


@dataclass(frozen=True)
class BehaviourInput:
    """What negotiation needs from ``behaviour_state``."""

    state: str = 'idle'
    object_id: Optional[str] = None
    at_end: bool = False
    grasped: bool = False
    blocked: bool = False
    delivered: bool = False


@dataclass(frozen=True)
class Assignment:
    """What action_selection must do (payload ``assignment``)."""

    robot: str
    object_id: Optional[str] = None
    grasp_index: Optional[int] = None
    grasp_point: Optional[XY] = None
    role: str = 'none'
    leader: Optional[str] = None
    partners: Tuple[str, ...] = ()
    goal: Optional[XY] = None
    phase: str = 'idle'

    def to_payload(self, stamp_s: float) -> msgs.team.Assignment:
        """Return the ``assignment`` payload (:class:`omni_mm.agent.behaviour.Assignment`)."""
        return msgs.team.Assignment(
            version=1, stamp_s=float(max(stamp_s, 0.0)), robot=self.robot,
            object_id=self.object_id, grasp_index=self.grasp_index,
            grasp_point=tuple(self.grasp_point) if self.grasp_point else None,
            role=self.role, leader=self.leader, partners=tuple(self.partners),
            goal=tuple(self.goal) if self.goal else None, phase=self.phase)


def sightings_from_perception(data: Mapping[str, object], default_carriers: int = 2
                              ) -> Tuple[List[Sighting], Optional[Tuple[float, float, float]]]:
    """
    Return the objects seen and the robot pose from a decoded ``perception`` payload.

    Read defensively: an object without an id or grasp points is skipped.
    """
    pose = data.get('pose')
    pose_t = (float(pose[0]), float(pose[1]), float(pose[2])) if (
        isinstance(pose, (list, tuple)) and len(pose) >= 3) else None
    out = []
    for obj in data.get('objects') or ():
        try:
            points = tuple((float(p[0]), float(p[1])) for p in obj['grasp_points'])
            opose = obj.get('pose') or (0.0, 0.0, 0.0)
            if not points or not obj['id']:
                continue
            out.append(Sighting(str(obj['id']), (float(opose[0]), float(opose[1]),
                                                 float(opose[2])), points,
                                int(obj.get('carriers') or default_carriers)))
        except (KeyError, TypeError, ValueError, IndexError):
            continue
    return out, pose_t


def behaviour_from_payload(data: Mapping[str, object]) -> BehaviourInput:
    """
    Return what negotiation needs from a decoded ``behaviour_state`` payload.

    ``at_end``: the state is ``at_end`` or ``grasp``; ``blocked``: ``progress_ok`` is false (or
    ``blocked`` true, if the payload has it); ``delivered``: ``delivered`` when present.
    """
    state = str(data.get('state', 'idle'))
    object_id = data.get('object_id')
    blocked = bool(data.get('blocked', False)) or data.get('progress_ok', True) is False
    return BehaviourInput(state=state, object_id=str(object_id) if object_id else None,
                          at_end=state in ('at_end', 'grasp'),
                          grasped=bool(data.get('grasped', False)), blocked=blocked,
                          delivered=bool(data.get('delivered', False)))


# ------------------------------------------------------------------ the protocol's records
@dataclass
class KnownObject:
    """An object this robot knows of (seen, or announced by another robot)."""

    pose: Tuple[float, float, float]
    grasp_points: Tuple[XY, ...]
    carriers: int


@dataclass
class Peer:
    """What this robot last heard from another robot (heartbeat time, state, fault)."""

    last_s: float
    state: str = 'idle'
    object_id: Optional[str] = None
    blocked: bool = False
    fault: bool = False


@dataclass
class Auction:
    """The auction this robot manages: its round, bids, carriers and awards."""

    object_id: str
    cfp_id: str
    attempt: int
    state: str  # 'collecting' | 'waiting' | 'awarding'
    deadline_s: float
    retry_at_s: float = 0.0
    bids: Dict[str, Tuple[Optional[float], ...]] = field(default_factory=dict)
    responded: Set[str] = field(default_factory=set)
    busy_with: Set[str] = field(default_factory=set)
    excluded: Set[str] = field(default_factory=set)
    carriers: Tuple[Carrier, ...] = ()
    leader: str = ''
    revision: int = 0
    accepted: Set[str] = field(default_factory=set)
    sent_s: Dict[str, float] = field(default_factory=dict)
    tries: Dict[str, int] = field(default_factory=dict)

    @property
    def awards(self) -> Dict[str, int]:
        """Return the grasp index awarded to each carrier."""
        return {c.robot: c.grasp_index for c in self.carriers}


@dataclass
class OpenBid:
    """The bid this robot sent and waits an answer for until ``expires_s``."""

    cfp_id: str
    object_id: str
    manager: str
    attempt: int
    expires_s: float


@dataclass
class Task:
    """This robot's part in a team: its call, grasp point, role, partners and phase."""

    cfp_id: str
    object_id: str
    manager: str
    revision: int
    grasp_index: int
    grasp_point: XY
    role: str
    leader: str
    carriers: Tuple[Carrier, ...]
    goal: Optional[XY]
    phase: str
    since_s: float
    started_s: float
    ready: Set[str] = field(default_factory=set)
    partner_seen_s: Dict[str, float] = field(default_factory=dict)
    last_ready_s: float = -math.inf
    blocked_since_s: Optional[float] = None
    switched_s: float = -math.inf


@dataclass
class Repeat:
    """A message sent again ``left`` more times, next at ``next_s``."""

    receiver: str
    body: object
    left: int
    next_s: float
