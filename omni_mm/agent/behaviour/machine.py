# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The behaviour layer (the thesis' *action* module) as an explicit state machine.

States (``behaviour_state.state``), one object each (:mod:`.state`: enter, step, reference)::

    wait_data --ok--> fix_target (a goal is fixed) | search (no goal)
    search --object with a free end seen--> approach
    approach --end effector at the end--> at_end (announce) --assignment grasp--> grasp
    grasp --grasped, transport, leader--> carry   --object at goal--> release
    grasp --grasped, transport, follower--> comply --phase release--> release
    release --released--> search (resume)       fix_target --at goal--> done
    any moving state --no progress--> avoid (reposition -> around -> safe point) --> back
    any --perception not ok--> wait_data

The transitions are the rules of :data:`TRANSITIONS`, tried in order every tick.

The machine chooses the control mode and produces the end-effector reference that the
impedance controller tracks (the controller's impedance bends it around obstacles: that is the
*reflex*). :meth:`BehaviourMachine.step` is called at a fixed period with the latest perception
snapshot and assignment; it returns a :class:`Decision` (reference, state, requests for the node:
grasp service calls and team announcements).

Pure Python + numpy: time is an argument, no ROS import, no logging.
"""

import math
from typing import Any, Callable, Dict, Optional, Sequence, Tuple

import numpy as np
from omni_mm.agent.behaviour import approach, carry, geometry as geo, grasp, search
from omni_mm.agent.behaviour.approach import ApproachState
from omni_mm.agent.behaviour.avoid import AvoidState
from omni_mm.agent.behaviour.carry import CarryState
from omni_mm.agent.behaviour.comply import ComplyState
from omni_mm.agent.behaviour.docking import Docking
from omni_mm.agent.behaviour.grasp import AtEndState, GraspState, ReleaseState
from omni_mm.agent.behaviour.interface import Assignment, Decision, PeerSighting, ReferenceOut
from omni_mm.agent.behaviour.keep_off import KeepOff
from omni_mm.agent.behaviour.memory import Memory
from omni_mm.agent.behaviour.params import ActionSelectionParams
from omni_mm.agent.behaviour.search import FixTargetState, SearchState
from omni_mm.agent.behaviour.sharing import EchoSharing
from omni_mm.agent.behaviour.state import AVOID_LEVELS, State, STATES, Tick
from omni_mm.agent.behaviour.tracking import Tracking
from omni_mm.agent.local_map import EchoMap, PathKeeper
from omni_mm.agent.perception import ObjectView, PerceptionSnapshot
from omni_mm.agent.search import coverage_waypoints, robot_seed, shrink

Rule = Callable[['BehaviourMachine', float, Tick], None]


class Hold(State):
    """A state that holds still: ``wait_data``, ``done``, ``idle``, ``stopped``."""

    def __init__(self, machine: 'BehaviourMachine', name: str) -> None:
        """Belong to ``machine`` as the state ``name``."""
        super().__init__(machine)
        self.name = name


def start(bm: 'BehaviourMachine', t: float, tick: Tick) -> None:
    """Go from wait_data to fix_target or search: the perception is ok."""
    bm._start_task(t, 'perception ok')


def assigned(bm: 'BehaviourMachine', t: float, tick: Tick) -> None:
    """Go from search, fix_target or done to approach: the team assigns a grasp point."""
    a = tick.assignment
    if tick.team and a.phase != 'release':
        bm._take(t, a.object_id, a.grasp_index, a.grasp_point, tick.percept,
                 'assigned by the team')
        bm._go(t, 'approach', f'assigned {a.object_id}')


def reassigned(bm: 'BehaviourMachine', t: float, tick: Tick) -> None:
    """Go back to approach (from at_end ... comply): the team assigns another point."""
    m, a = bm.m, tick.assignment
    if tick.team:
        if a.object_id != m.object_id or (
                a.grasp_index is not None
                and a.grasp_index != m.grasp_index):
            bm._take(t, a.object_id, a.grasp_index, a.grasp_point, tick.percept, 'reassigned')
            bm._go(t, 'approach', f'reassigned to {a.object_id}')


def refresh(bm: 'BehaviourMachine', t: float, tick: Tick) -> None:
    """Refresh the object taken, as seen now (any state, no transition)."""
    bm._refresh_object(tick.percept)


def team_done(bm: 'BehaviourMachine', t: float, tick: Tick) -> None:
    """Go from approach, at_end or grasp to search: the team is done with the object."""
    m, a = bm.m, tick.assignment
    if not tick.team and m.object_id and a is not None and a.phase == 'done':
        bm._start_task(t, 'team: done')


#: the transition rules, tried in this order every tick: a rule runs when the machine is (by
#: then) in one of its states, so one tick may pass through several states
TRANSITIONS: Tuple[Tuple[Tuple[str, ...], Rule], ...] = (
    (('wait_data',), start),
    (('search', 'fix_target', 'done'), assigned),
    (('search',), search.object_seen),
    (('approach', 'at_end', 'grasp', 'carry', 'comply'), reassigned),
    (STATES, refresh),
    (('approach',), approach.arrived),
    (('at_end',), grasp.left_to_team),
    (('at_end',), grasp.at_end),
    (('grasp',), grasp.grasping),
    (('carry', 'comply'), carry.transport),
    (('release',), grasp.releasing),
    (('approach', 'at_end', 'grasp'), team_done),
)


class BehaviourMachine(Tracking, Docking, EchoSharing, KeepOff):
    """The explicit behaviour state machine of one robot."""

    def __init__(self, params: ActionSelectionParams, robot: str) -> None:
        """Start in ``wait_data``."""
        self.params = params
        self.robot = robot
        self.m = Memory()
        self._now_s = 0.0
        #: objects another team works on (set by the node from the team heartbeats): not
        #: approached alone
        self.claimed: frozenset = frozenset()
        #: the latest heartbeat of every other robot that said where it is (set by the node):
        #: the teams at work are kept off (:meth:`_keep_off_zones`)
        self.peers: Dict[str, PeerSighting] = {}
        #: the states, by name (:class:`~omni_mm.agent.behaviour.state.State`)
        self.states: Dict[str, State] = {state.name: state for state in (
            Hold(self, 'idle'), Hold(self, 'wait_data'), FixTargetState(self),
            SearchState(self), AvoidState(self), ApproachState(self), AtEndState(self),
            GraspState(self), CarryState(self), ComplyState(self), ReleaseState(self),
            Hold(self, 'done'), Hold(self, 'stopped'))}

    # ------------------------------------------------------------------ public
    @property
    def state(self) -> str:
        """Return the current state name."""
        return self.m.state

    def set_params(self, params: ActionSelectionParams) -> None:
        """Replace the parameters (run-time change); a new goal restarts the task."""
        old = self.params
        self.params = params
        restart = old.goal_xy != params.goal_xy or \
            old.search.lane_spacing_m != params.search.lane_spacing_m
        if restart and self.m.state not in ('wait_data',):
            self.m.waypoints = []
            self._go(self.m.since_s, 'wait_data', 'parameters changed')

    def set_up(self, state: str, **memory: Any) -> None:
        """
        Put the machine into ``state`` with the given memory, without entering it.

        For the set-ups of tests and benchmarks. A name of the lead's memory
        (:class:`~omni_mm.agent.behaviour.memory.LeadMemory`) goes to the carry state's, one of
        the approach's (:class:`~omni_mm.agent.behaviour.memory.ApproachMemory`) to the
        approach state's, the others to the machine's
        (:class:`~omni_mm.agent.behaviour.memory.Memory`).

        :raises ValueError: for an unknown state
        :raises AttributeError: for a name of no memory
        """
        if state not in STATES:
            raise ValueError(state)
        owners = (self.states['carry'].lead, self.states['approach'].mem, self.m)
        for key, value in memory.items():
            owner = next((o for o in owners if hasattr(o, key)), None)
            if owner is None:
                raise AttributeError(f'no memory field {key!r}')
            setattr(owner, key, value)
        self.m.state = state

    def on_grasp_result(self, t: float, attach: bool, success: bool) -> None:
        """Record the answer of the ``grasp`` service (attach or release)."""
        if success:
            self.m.grasped = attach

    def step(self, t: float, percept: PerceptionSnapshot,
             assignment: Optional[Assignment] = None) -> Decision:
        """Advance the machine to time ``t`` (s) and return the decision for this tick."""
        m = self.m
        m.aim = None
        if not percept.ok or percept.ee is None:
            if m.state != 'wait_data':
                self._go(t, 'wait_data', 'perception not ok: stale ' + ','.join(percept.stale))
            return self._decide(t, percept, self._hold(percept), None, None)
        tick = self._perceive(t, percept, assignment)
        for states, rule in TRANSITIONS:
            if m.state in states:
                rule(self, t, tick)
        m.echo_map.keep_off(self._keep_off_zones(percept))
        before = m.state
        self.states[m.state].step(t, tick)
        if m.state == 'avoid' and before != 'avoid':
            self.states['avoid'].step(t, tick)   # a stalled state avoids from this tick on
        ref = self.states[m.state].reference(t, tick)
        return self._decide(t, percept, ref, tick.grasp_request, tick.announce)

    def _perceive(self, t: float, percept: PerceptionSnapshot,
                  assignment: Optional[Assignment]) -> Tick:
        """Take in the snapshot: track, echo memory, objects found (announced); the tick."""
        m, p = self.m, self.params
        found = None
        pos = np.array(percept.pose[:2])
        self._now_s = t
        self._remember(t, percept)
        if m.echo_map is None:
            m.echo_map = EchoMap(p.search_area_m, p.map.resolution_m, p.map.inflate_m,
                                 p.map.memory_s, clearance_m=p.map.clearance_m,
                                 clearance_cost=p.map.clearance_cost)
        if m.keeper is None:
            m.keeper = PathKeeper(p.map.replan_period_s, p.map.path_switch_ratio)
        m.keeper.period_s, m.keeper.switch_ratio = p.map.replan_period_s, p.map.path_switch_ratio
        if p.map.forget_keep_m >= 0.0:
            # what was seen free is forgotten first (another robot passed), then the echoes
            m.echo_map.forget(percept.free_rays, p.map.forget_keep_m)
            if m.partner_map is not None:
                m.partner_map.forget(percept.free_rays, p.map.forget_keep_m)
        mapped = self._map_echoes(percept)
        m.echo_map.add(t, mapped)
        self._collect_shared(percept, mapped)
        if m.ee_offset_base is None:
            yaw = percept.pose[2]
            c, s = math.cos(-yaw), math.sin(-yaw)
            d = np.array(percept.ee) - pos
            m.ee_offset_base = np.array([c * d[0] - s * d[1], s * d[0] + c * d[1]])
        for obj in percept.objects:
            if obj.object_id not in m.found:
                m.found.append(obj.object_id)
                if p.announce == 'found' and obj.object_id not in m.announced:
                    found = self._announcement(t, obj, obj.nearest_free, percept)
                    m.announced.add(obj.object_id)

        team = assignment is not None and assignment.object_id is not None \
            and assignment.phase not in ('idle', 'done')
        if assignment is not None and assignment.phase == 'done' and assignment.object_id:
            m.finished.add(assignment.object_id)
        return Tick(percept, assignment, team, pos, announce=found)

    # ------------------------------------------------------------------ transitions
    def _go(self, t: float, state: str, reason: str) -> None:
        m = self.m
        if state not in STATES:
            raise ValueError(state)
        prev = m.state
        m.state, m.since_s, m.reason = state, t, reason
        m.progress.reset(t)
        m.at_target = False
        if state in ('approach', 'fix_target', 'search', 'carry', 'wait_data') or (
                prev == 'comply' and state != 'comply'):
            # (leaving comply: its reference was the anchor where complying started, far
            # behind; a follower releasing held there and drove its arm back toward it)
            m.ref_xy = None
        if state == 'grasp':
            m.took_over = False     # a new transport
        m.release_back = None
        if state not in ('carry', 'comply'):
            m.carry_yaw = None
        if state == 'comply':
            m.ref_xy = None   # the comply anchor: the end effector when complying starts
        self.states[state].enter(t, prev)

    def _start_task(self, t: float, reason: str) -> None:
        m, p = self.m, self.params
        m.object_id = m.grasp_index = m.grasp_point = m.object_centre = None
        if len(p.goal_xy) == 2:
            self._go(t, 'fix_target', reason + ': fix the target')
            return
        if not m.waypoints:
            m.waypoints = coverage_waypoints(shrink(p.search_area_m, p.search.margin_m),
                                             p.search.lane_spacing_m,
                                             robot_seed(p.seed, self.robot))
            m.waypoint = self._nearest_waypoint()
        m.waypoint_since_s = t
        self._go(t, 'search', reason + ': search')

    def _nearest_waypoint(self) -> int:
        if not self.m.track:
            return 0
        x, y = self.m.track[-1][1:3]
        d = [math.hypot(w[0] - x, w[1] - y) for w in self.m.waypoints]
        return int(np.argmin(d))

    def _take(self, t: float, object_id: str, index: Optional[int],
              point: Optional[Sequence[float]], percept: PerceptionSnapshot,
              reason: str) -> None:
        m = self.m
        m.object_id, m.grasp_index = object_id, index
        m.grasp_point = None if point is None else (float(point[0]), float(point[1]))
        obj = self._object(percept, object_id)
        if obj is not None:
            m.object_centre = (obj.pose[0], obj.pose[1])
            self._object_geometry(obj)
            if m.grasp_point is None and index is not None and index < len(obj.grasp_points):
                m.grasp_point = tuple(obj.grasp_points[index])

    def _object_geometry(self, obj: ObjectView) -> None:
        """Keep the object's axis and whether the grasp point is an end or between them."""
        m = self.m
        pts = obj.grasp_points
        axis = geo.unit(np.array(pts[-1], dtype=float) - np.array(pts[0], dtype=float)) \
            if len(pts) >= 2 else np.zeros(2)
        m.object_axis = (float(axis[0]), float(axis[1])) if axis.any() else None
        m.object_length_m = float(np.linalg.norm(np.array(pts[-1], dtype=float)
                                                 - np.array(pts[0], dtype=float))) \
            if len(pts) >= 2 else 0.0
        m.grasp_interior = m.grasp_index is not None and 0 < m.grasp_index < len(pts) - 1

    def _refresh_object(self, percept: PerceptionSnapshot) -> None:
        m = self.m
        if m.object_id is None:
            return
        obj = self._object(percept, m.object_id)
        if obj is None:
            return
        m.object_centre = (obj.pose[0], obj.pose[1])
        self._object_geometry(obj)
        if m.grasp_index is not None and m.grasp_index < len(obj.grasp_points):
            if m.state in ('approach', 'at_end', 'grasp') or m.grasp_point is None:
                m.grasp_point = tuple(obj.grasp_points[m.grasp_index])

    @staticmethod
    def _object(percept: PerceptionSnapshot, object_id: Optional[str]) -> Optional[ObjectView]:
        for obj in percept.objects:
            if obj.object_id == object_id:
                return obj
        return None

    def _object_to_take(self, percept: PerceptionSnapshot) -> Optional[ObjectView]:
        best = None
        for obj in percept.objects:
            if obj.object_id in self.m.finished or obj.nearest_free is None or \
                    obj.object_id in self.claimed:
                continue
            if best is None or obj.distance_m < best.distance_m:
                best = obj
        return best

    def _end_taken(self, percept: PerceptionSnapshot) -> bool:
        obj = self._object(percept, self.m.object_id)
        i = self.m.grasp_index
        return (obj is not None and i is not None and i < len(obj.taken) and obj.taken[i]
                and not self.m.grasped and self.m.state == 'approach')

    def _ee_at_end(self, percept: PerceptionSnapshot, slack: float = 1.0) -> bool:
        return self._ee_close(percept, self.params.grasp.tolerance_m * slack)

    def _ee_close(self, percept: PerceptionSnapshot, distance_m: float) -> bool:
        gp = self.m.grasp_point
        return gp is not None and percept.ee is not None and math.hypot(
            percept.ee[0] - gp[0], percept.ee[1] - gp[1]) <= distance_m

    def _lone_carry(self, percept: PerceptionSnapshot) -> bool:
        obj = self._object(percept, self.m.object_id)
        return (obj is not None and obj.carriers <= 1
                and len(self.params.delivery_goal_xy) == 2)

    def _delivery_goal(self, assignment: Optional[Assignment]) -> Optional[np.ndarray]:
        if assignment is not None and assignment.goal is not None:
            return np.array(assignment.goal)
        if len(self.params.delivery_goal_xy) == 2:
            return np.array(self.params.delivery_goal_xy)
        return None

    def _delivered(self, percept: PerceptionSnapshot) -> bool:
        goal = self._delivery_goal(None)
        c = self.m.object_centre
        return (goal is not None and c is not None
                and math.hypot(c[0] - goal[0], c[1] - goal[1]) <= self.params.goal_tolerance_m)

    def _base_target(self, percept: PerceptionSnapshot,
                     assignment: Optional[Assignment]) -> Optional[np.ndarray]:
        """Return where the platform should go in the current moving state."""
        return self.states[self.m.state].base_target(percept, assignment)

    def _remember(self, t: float, percept: PerceptionSnapshot) -> None:
        m, p = self.m, self.params
        x, y = percept.pose[:2]
        clearance = percept.closest_range_m if percept.closest_range_m is not None else math.inf
        if not m.track or math.hypot(x - m.track[-1][1], y - m.track[-1][2]) >= \
                p.avoid.history_spacing_m:
            m.track.append((t, x, y, clearance))
        while m.track and t - m.track[0][0] > p.avoid.history_s:
            m.track.popleft()

    # ------------------------------------------------------------------ output
    def _announcement(self, t: float, obj: ObjectView, index: Optional[int],
                      percept: PerceptionSnapshot) -> Dict[str, Any]:
        return {'object_id': obj.object_id, 'pose': [float(v) for v in obj.pose],
                'carriers': int(obj.carriers),
                'grasp_points': [[float(a), float(b)] for a, b in obj.grasp_points],
                'taken': [bool(v) for v in obj.taken], 'grasp_index': index,
                'finder_pose': [float(v) for v in percept.pose], 'stamp_s': float(t)}

    def _decide(self, t: float, percept: PerceptionSnapshot, ref: ReferenceOut,
                grasp_request: Optional[bool], announce: Optional[Dict[str, Any]]) -> Decision:
        m = self.m
        lead = self.states['carry'].lead if m.state == 'carry' else None
        target = ref.base_target
        if m.state in ('at_end', 'grasp', 'approach') and m.grasp_point is not None:
            target = m.grasp_point
        state = {
            'version': 1, 'stamp_s': float(t), 'robot': self.robot, 'state': m.state,
            'since_s': float(m.since_s), 'mode': ref.mode,
            'target': None if target is None else [float(target[0]), float(target[1])],
            'object_id': m.object_id, 'grasp_index': m.grasp_index, 'grasped': m.grasped,
            'at_target': m.state in ('at_end', 'grasp', 'done') or m.at_target,
            'progress_ok': m.state != 'avoid' and not (lead and lead.carry_stalled),
            'reason': m.reason,
            'avoid_level': AVOID_LEVELS[m.avoid.level] if m.state == 'avoid' else 0,
            'waypoint': m.waypoint if m.state == 'search' else None,
            'objects_found': list(m.found),
            'aim': None if m.aim is None else [m.aim[0], m.aim[1]],
        }
        return Decision(reference=ref, state=state, grasp_request=grasp_request,
                        announce=announce)
