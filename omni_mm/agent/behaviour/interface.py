# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""What the behaviour machine takes in and gives out: assignment, reference, decision."""

from dataclasses import dataclass
from typing import Any, Dict, Optional, Tuple

from omni_mm import msgs


@dataclass(frozen=True)
class Assignment:
    """The team layer's assignment for this robot (``assignment`` payload)."""

    object_id: Optional[str] = None
    grasp_index: Optional[int] = None
    grasp_point: Optional[Tuple[float, float]] = None
    role: str = 'none'
    partners: Tuple[str, ...] = ()
    goal: Optional[Tuple[float, float]] = None
    phase: str = 'idle'
    stamp_s: float = 0.0

    @classmethod
    def from_payload(cls, data: msgs.team.Assignment) -> 'Assignment':
        """Build from a decoded ``assignment`` payload (:class:`omni_mm.msgs.team.Assignment`)."""
        gp, goal = data.grasp_point, data.goal
        return cls(object_id=data.object_id, grasp_index=data.grasp_index,
                   grasp_point=None if gp is None else (float(gp[0]), float(gp[1])),
                   role=data.role, partners=tuple(data.partners),
                   goal=None if goal is None else (float(goal[0]), float(goal[1])),
                   phase=data.phase, stamp_s=float(data.stamp_s))

    def from_partner(self, sender: str, object_id: Optional[str]) -> bool:
        """Return whether ``sender``'s word on ``object_id`` is a partner's on this task."""
        return sender in self.partners and object_id == self.object_id


@dataclass(frozen=True)
class ReferenceOut:
    """What impedance_control tracks: mode and end-effector reference in the world frame."""

    mode: str
    x_d: Tuple[float, float]
    xd_d: Tuple[float, float] = (0.0, 0.0)
    xdd_d: Tuple[float, float] = (0.0, 0.0)
    theta_d: Optional[float] = None
    base_offset: Optional[Tuple[float, float]] = None
    base_target: Optional[Tuple[float, float]] = None
    obstacle_gain: float = 1.0

    def to_payload(self, stamp_s: float, behaviour: str) -> msgs.behaviour.Reference:
        """Return the ``reference`` payload."""
        def xy(v):
            return None if v is None else (float(v[0]), float(v[1]))
        return msgs.behaviour.Reference(
            version=1, stamp_s=float(stamp_s), mode=self.mode, x_d=xy(self.x_d),
            xd_d=xy(self.xd_d), xdd_d=xy(self.xdd_d),
            theta_d=None if self.theta_d is None else float(self.theta_d),
            base_offset=xy(self.base_offset), base_target=xy(self.base_target),
            obstacle_gain=float(self.obstacle_gain), behaviour=behaviour)


@dataclass(frozen=True)
class Decision:
    """The machine's output for one tick."""

    reference: ReferenceOut
    state: Dict[str, Any]
    grasp_request: Optional[bool] = None
    announce: Optional[Dict[str, Any]] = None


@dataclass(frozen=True)
class PeerSighting:
    """Another robot's latest heartbeat that said where it is."""

    t_s: float                  # when it was heard (s)
    xy: Tuple[float, float]     # its position (world, m)
    object_id: Optional[str]    # the object its task is about
    state: str                  # its team phase (negotiation state)
