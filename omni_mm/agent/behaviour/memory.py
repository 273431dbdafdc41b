# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""The machine's mutable memory (kept apart from its parameters)."""

from collections import deque
from dataclasses import dataclass, field
import math
from typing import Deque, Dict, List, Optional, Tuple

import numpy as np
from omni_mm.agent.local_map import EchoMap, PathKeeper


@dataclass
class Progress:
    """Best distance to the current target and when it last improved."""

    best_m: float = math.inf
    since_s: float = 0.0

    def reset(self, t: float) -> None:
        """Forget the best distance: progress counts from ``t``."""
        self.best_m, self.since_s = math.inf, t

    def update(self, t: float, dist: float, min_progress: float) -> None:
        """Take ``dist`` at ``t``: an improvement by ``min_progress`` is progress."""
        if dist < self.best_m - min_progress or math.isinf(self.best_m):
            self.best_m, self.since_s = dist, t

    def stalled(self, t: float, window: float) -> bool:
        """Return whether there was no progress over the last ``window`` s."""
        return t - self.since_s > window


@dataclass
class AvoidMemory:
    """The avoidance episode: level, where stuck, side, sub-target."""

    level: str = 'reflex'
    since_s: float = 0.0
    hit_xy: Tuple[float, float] = (0.0, 0.0)
    hit_dist_m: float = math.inf
    side: int = 1
    target: Optional[Tuple[float, float]] = None
    resume: str = 'search'
    cycles: int = 0


@dataclass
class LeadMemory:
    """
    What a carrying leader keeps of its lead: new each time the machine goes into ``carry``.

    Its sub-state is :attr:`sub_state`: the flags below (at most one of ``lead_out``,
    ``handing_back``, ``swinging``, ``straddling``, ``carry_backward`` acts on a tick's
    reference).
    """

    carry_offset: Optional[np.ndarray] = None
    carry_stalled: bool = False
    carry_backward: bool = False    # the leader's way goes back through its partners: holds
    swing_progress: Progress = field(default_factory=Progress)   # way·back, swinging
    swinging: bool = False          # ... or swings the team about its far end toward the way
    straddling: bool = False        # ... or its way would drag the object across an echo
    around_team: bool = False       # ... plans around its own team (carry.team_keep_off_m)
    lead_out: Optional[Tuple[float, float]] = None   # new leader: straight out to here first
    lead_out_pending: bool = False
    lead_out_progress: Progress = field(default_factory=Progress)   # distance to lead_out
    led_out: bool = False           # this lead began with a lead-out (this robot led out)
    handing_back: bool = False      # ... which ended: it holds for the lead to go back
    parked_since_s: Optional[float] = None   # leader at its place, the object not at the goal
    dock_progress: Progress = field(default_factory=Progress)   # object to goal, docking
    dock_place: Optional[Tuple[float, float]] = None   # unit: its place about the goal

    @property
    def sub_state(self) -> str:
        """Return what the leader did on its last tick, by name."""
        if self.lead_out is not None:
            return 'lead_out'
        if self.handing_back:
            return 'handing_back'
        if self.swinging:
            return 'swinging'
        if self.carry_backward:
            return 'holding'
        if self.straddling:
            return 'straddling'
        return 'leading'


@dataclass
class ApproachMemory:
    """What an approach keeps of its way to the end: new each time it goes into ``approach``."""

    approach_final: bool = False
    approach_via: Optional[Tuple[Tuple[float, float], ...]] = None   # way points, in order
    via_progress: Progress = field(default_factory=Progress)   # distance to the next one
    approach_side: Optional[float] = None   # +1/-1: side of the axis an interior point is


@dataclass
class Memory:
    """Mutable state of the machine (kept apart from its parameters)."""

    state: str = 'wait_data'
    since_s: float = 0.0
    reason: str = 'start'
    waypoints: List[Tuple[float, float]] = field(default_factory=list)
    waypoint: int = 0
    waypoint_since_s: float = 0.0
    object_id: Optional[str] = None
    grasp_index: Optional[int] = None
    grasp_point: Optional[Tuple[float, float]] = None
    object_centre: Optional[Tuple[float, float]] = None
    grasped: bool = False
    last_grasp_request_s: float = -math.inf
    announced: set = field(default_factory=set)
    finished: set = field(default_factory=set)
    found: List[str] = field(default_factory=list)
    ref_xy: Optional[np.ndarray] = None
    base_ref: Optional[np.ndarray] = None
    ref_t: Optional[float] = None
    theta_d: Optional[float] = None
    ee_offset_base: Optional[np.ndarray] = None
    at_target: bool = False
    progress: Progress = field(default_factory=Progress)
    avoid: AvoidMemory = field(default_factory=AvoidMemory)
    track: Deque[Tuple[float, float, float, float]] = field(default_factory=deque)
    carry_yaw: Optional[Tuple[float, float]] = None
    formation_yaw: float = 0.0      # the object's yaw, low-passed, rad
    formation_t: float = 0.0
    swing_refused_s: float = -math.inf   # a swing that stalled: hold until a window later
    took_over: bool = False         # this transport changed leaders once: no more lead-out
    aim: Optional[Tuple[float, float]] = None   # this tick's platform goal (None: none)
    object_length_m: float = 0.0    # first to last grasp point of the object held
    echoes_out: Dict[Tuple[int, int], Tuple[float, float]] = field(default_factory=dict)
    team_grasps: Tuple[Tuple[float, float], ...] = ()   # the held object's grasp points
    # where the object centre docks: (when found, (goal x, goal y, leader's distance), centre)
    dock_fit: Optional[Tuple[float, Tuple[float, float, float], Tuple[float, float]]] = None
    object_axis: Optional[Tuple[float, float]] = None   # unit, first -> last grasp point
    grasp_interior: bool = False    # the grasp point is not an end (objects of N >= 3)
    release_back: Optional[Tuple[float, Tuple[float, float]]] = None
    last_bearing: float = 0.0
    echo_map: Optional[EchoMap] = None
    partner_map: Optional[EchoMap] = None   # the partners' echoes, kept apart (straddle only)
    path: Optional[List[Tuple[float, float]]] = None
    path_t: float = -math.inf
    keeper: Optional[PathKeeper] = None
    path_version: int = 0
