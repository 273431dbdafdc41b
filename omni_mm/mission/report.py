# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
What happened in a mission: the trace of what the runner saw, the verdict and the report.

:class:`MissionTrace` takes the decoded payloads the runner receives (``/sim/world_state``,
``/team/messages``, each robot's ``assignment``, ``behaviour_state``, ``impedance`` and
``e_stop``), keeps the last state, the events (object found, negotiation concluded, grasp, role
switch, lift, delivery, watchdog trip, collision) and a time-sampled history for the picture, and
judges the mission against its success criterion. :func:`build_report` turns it into the report
of ``msg_schemas/mission_report.schema.json`` (⚑ fields of ARCHITECTURE.md).

Pure Python: simulated time comes in the payloads, wall time as an argument.
"""

import dataclasses
import math
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple

REPORT_VERSION = 1

CRITERIA = ('all_delivered', 'goal_reached', 'object_reached')

# Outcomes of a mission; every one but 'success' is a failure (exit code 1).
OUTCOMES = ('success', 'time_limit', 'collision', 'node_exited', 'stalled', 'startup_timeout',
            'interrupted', 'error')

# Order of an object's phases (the mission's phase is that of its least advanced object).
PHASES = ('search', 'negotiate', 'approach', 'grasp', 'transport', 'delivered')


@dataclasses.dataclass(frozen=True)
class ScenarioFacts:
    """What the runner needs to know of a scenario (taken from the validated scenario)."""

    name: str
    source: str
    seed: int
    time_limit_s: float
    robots: Tuple[str, ...]
    objects: Tuple[Tuple[str, int], ...]  # (object id, carriers needed)
    goal: Tuple[float, float]
    goal_tolerance_m: float
    criterion: str
    world_size_m: Tuple[float, float] = (0.0, 0.0)
    obstacles: Tuple[Mapping[str, Any], ...] = ()
    object_poses: Tuple[Tuple[float, float, float], ...] = ()
    object_lengths_m: Tuple[float, ...] = ()
    robot_poses: Tuple[Tuple[float, float, float], ...] = ()


def default_criterion(carriers: Sequence[int], n_robots: int) -> str:
    """
    Return the success criterion a scenario implies.

    Deliver every object; when an object needs more carriers than the scenario has robots (the
    find-object scenario), reach an object end; without objects, every robot reaches the goal.

    :param carriers: the carriers each object needs
    :param n_robots: how many robots the scenario has
    """
    if not carriers:
        return 'goal_reached'
    return 'all_delivered' if max(carriers) <= n_robots else 'object_reached'


# --- tolerant accessors of the world state (lists of {id: ...} or mappings id -> {...}) ---

def _by_id(items: Any) -> Dict[str, Mapping[str, Any]]:
    if isinstance(items, Mapping):
        return {str(k): v for k, v in items.items() if isinstance(v, Mapping)}
    out = {}
    for item in items or ():
        if isinstance(item, Mapping) and 'id' in item:
            out[str(item['id'])] = item
    return out


def _sim_time(ws: Mapping[str, Any]) -> Optional[float]:
    for key in ('sim_time_s', 'stamp_s', 'time_s', 't'):
        value = ws.get(key)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
    return None


def _xy(value: Any) -> Optional[Tuple[float, float]]:
    if isinstance(value, Mapping):
        for keys in (('x', 'y'),):
            if all(k in value for k in keys):
                return float(value['x']), float(value['y'])
        for key in ('position', 'pose', 'xy'):
            if key in value:
                return _xy(value[key])
        return None
    if isinstance(value, (list, tuple)) and len(value) >= 2:
        try:
            return float(value[0]), float(value[1])
        except (TypeError, ValueError):
            return None
    return None


def _number(value: Any) -> Optional[float]:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _norm(value: Any) -> Optional[float]:
    if isinstance(value, (list, tuple)) and value:
        try:
            return float(math.sqrt(sum(float(v) ** 2 for v in value)))
        except (TypeError, ValueError):
            return None
    return _number(value)


def _robot_ids(value: Any) -> List[str]:
    if isinstance(value, str):
        return [value]
    if isinstance(value, (list, tuple)):
        return [str(v) for v in value if isinstance(v, str)]
    return []


@dataclasses.dataclass
class RobotTrack:
    """What is known of one robot."""

    distance_m: float = 0.0
    collisions: int = 0
    min_clearance_m: Optional[float] = None
    role: str = 'none'
    behaviour: Optional[str] = None
    grasping: Optional[str] = None
    estop: bool = False
    watchdog_trips: int = 0
    estop_topic_trips: int = 0
    estop_topic: bool = False
    pose: Optional[Tuple[float, float]] = None
    ee: Optional[Tuple[float, float]] = None
    lockstep_timeouts: Optional[int] = None
    commands_rejected: Optional[int] = None


@dataclasses.dataclass
class ObjectTrack:
    """What is known of one object."""

    carriers_required: int
    delivered: bool = False
    collisions: int = 0             # touches of obstacles and walls while carried
    delivery_time_s: Optional[float] = None
    lifted: bool = False
    found_s: Optional[float] = None
    negotiated_s: Optional[float] = None
    carriers: List[str] = dataclasses.field(default_factory=list)
    accepted: List[str] = dataclasses.field(default_factory=list)
    assigned: List[str] = dataclasses.field(default_factory=list)
    pose: Optional[Tuple[float, float]] = None
    grasp_points: List[Tuple[float, float]] = dataclasses.field(default_factory=list)
    max_internal_force_n: float = 0.0
    #: simulated time of that peak (with the events it says in which phase it came)
    max_internal_force_s: Optional[float] = None
    internal_force_n: Optional[float] = None
    #: leadership changes (a ``role_switch`` repeated for safety counts once)
    role_switches: int = 0
    last_switch: Optional[Tuple[str, str]] = None


class MissionTrace:
    """
    Accumulate what the runner receives during a mission.

    :param facts: the scenario
    :param trace_period_s: simulated time between two samples kept for the picture
    :param reach_tolerance_m: end-effector distance to an object end that counts as reached
    """

    def __init__(self, facts: ScenarioFacts, *, trace_period_s: float = 0.1,
                 reach_tolerance_m: float = 0.15) -> None:
        self.facts = facts
        self.trace_period_s = trace_period_s
        self.reach_tolerance_m = reach_tolerance_m
        self.robots: Dict[str, RobotTrack] = {r: RobotTrack() for r in facts.robots}
        self.objects: Dict[str, ObjectTrack] = {
            o: ObjectTrack(carriers_required=n) for o, n in facts.objects}
        self.sim_time_s: float = 0.0
        self.world_states = 0
        self.bad_payloads: Dict[str, int] = {}
        self.events: List[Dict[str, Any]] = []
        self.messages_by_kind: Dict[str, int] = {}
        self.messages_by_sender: Dict[str, int] = {}
        self._last_seq: Dict[str, int] = {}
        self.dropped = 0
        self.samples: List[Dict[str, Any]] = []
        self.impedance_series: Dict[str, List[Tuple[float, float, float, float]]] = {}
        self.trips: List[Tuple[float, str]] = []
        self._next_sample_s = 0.0
        self._extra_ws: Dict[str, Any] = {}
        #: obstacles that appeared during the run (scripted events), by id, as last seen
        self.scripted_obstacles: Dict[str, Mapping[str, Any]] = {}
        self._static_ids = {ob.get('id') for ob in facts.obstacles}
        #: what the runner's checks dropped (set by the monitor node, team_auth)
        self.auth: Dict[str, Any] = {'authenticated': False, 'key_id': None,
                                     'team_messages_dropped': {}, 'world_states_dropped': {}}

    # --- ingestion ---

    def count_bad(self, topic: str) -> None:
        """Count a payload that could not be decoded."""
        self.bad_payloads[topic] = self.bad_payloads.get(topic, 0) + 1

    def _event(self, kind: str, text: str, *, robot: Optional[str] = None,
               obj: Optional[str] = None, t: Optional[float] = None) -> None:
        self.events.append({'t_s': round(self.sim_time_s if t is None else t, 3), 'kind': kind,
                            'robot': robot, 'object': obj, 'text': text})

    def _robot(self, robot_id: str) -> RobotTrack:
        return self.robots.setdefault(robot_id, RobotTrack())

    def _object(self, object_id: str) -> ObjectTrack:
        return self.objects.setdefault(object_id, ObjectTrack(carriers_required=1))

    def world_state(self, ws: Mapping[str, Any]) -> None:
        """Take one ``/sim/world_state`` payload."""
        t = _sim_time(ws)
        if t is not None:
            self.sim_time_s = max(self.sim_time_s, t)
        self.world_states += 1
        for rid, r in _by_id(ws.get('robots')).items():
            self._world_robot(rid, r)
        for oid, o in _by_id(ws.get('objects')).items():
            self._world_object(oid, o)
        for key in ('step', 'events_fired'):
            if key in ws:
                self._extra_ws[key] = ws[key]
        obstacles = ws.get('obstacles')
        if isinstance(obstacles, list):
            now = set()
            for ob in obstacles:
                if isinstance(ob, Mapping) and ob.get('id') not in self._static_ids:
                    now.add(ob.get('id'))
                    if ob.get('id') not in self.scripted_obstacles:
                        self._event('obstacle', f'obstacle {ob.get("id")} appeared')
                    self.scripted_obstacles[ob.get('id')] = ob
            for oid in [o for o in self.scripted_obstacles if o not in now and
                        not self.scripted_obstacles[o].get('gone')]:
                self.scripted_obstacles[oid] = dict(self.scripted_obstacles[oid], gone=True)
                self._event('obstacle', f'obstacle {oid} removed')
        if self.sim_time_s + 1e-9 >= self._next_sample_s:
            self._sample()
            self._next_sample_s = self.sim_time_s + self.trace_period_s

    def _world_robot(self, rid: str, r: Mapping[str, Any]) -> None:
        track = self._robot(rid)
        track.pose = _xy(r.get('pose')) or track.pose
        track.ee = _xy(r.get('ee', r.get('ee_position'))) or track.ee
        distance = _number(r.get('distance_m'))
        if distance is not None:
            track.distance_m = distance
        self._collisions(track, r, lambda what: f'{rid} collided{what and " with " + what}',
                         robot=rid)
        clearance = _number(r.get('min_clearance_m'))
        if clearance is not None:
            track.min_clearance_m = clearance
        for key in ('lockstep_timeouts', 'commands_rejected'):
            value = _number(r.get(key))
            if value is not None:
                before = getattr(track, key)
                setattr(track, key, int(value))
                if key == 'lockstep_timeouts' and int(value) > (before or 0):
                    # a round went on without this robot's answer: load or a lost agent
                    self._event('lockstep_timeout', f'a lockstep round timed out waiting for '
                                f'{rid} ({int(value)} in all)', robot=rid)
        grasping = r.get('grasping', r.get('grasped'))
        held = None
        if isinstance(grasping, str) and grasping:
            held = grasping
        elif isinstance(grasping, Mapping):
            held = str(grasping.get('object_id', grasping.get('object', ''))) or None
        elif grasping is True:
            held = str(r.get('object_id', r.get('grasped_object', '')) or '?')
        if held and held != track.grasping:
            self._event('grasp', f'{rid} grasped {held}', robot=rid,
                        obj=held if held != '?' else None)
            if held in self.objects and rid not in self.objects[held].carriers:
                self.objects[held].carriers.append(rid)
        elif not held and track.grasping:
            self._event('release', f'{rid} released {track.grasping}', robot=rid,
                        obj=track.grasping if track.grasping != '?' else None)
        track.grasping = held
        estop = r.get('estop', r.get('e_stop'))
        if isinstance(estop, bool):
            if estop and not track.estop:
                track.watchdog_trips += 1
                if not track.estop_topic:
                    self.trips.append((self.sim_time_s, rid))
            track.estop = estop

    def _collisions(self, track: Any, entry: Mapping[str, Any], text: Callable[[str], str],
                    **who: str) -> None:
        """Take a robot's or an object's collision count; say each new one, with what."""
        collisions = entry.get('collisions')
        if isinstance(collisions, (list, tuple)):
            collisions = len(collisions)
        collisions = _number(collisions)
        if collisions is not None and int(collisions) > track.collisions:
            touching = entry.get('touching')
            what = ', '.join(map(str, touching)) if isinstance(touching, list) else ''
            self._event('collision', f'{text(what)} ({int(collisions)} in all)', **who)
            track.collisions = int(collisions)

    def _world_object(self, oid: str, o: Mapping[str, Any]) -> None:
        track = self._object(oid)
        track.pose = _xy(o.get('pose')) or track.pose
        points = o.get('grasp_points') or o.get('ends') or []
        parsed = [p for p in (_xy(p) for p in points) if p is not None]
        if parsed:
            track.grasp_points = parsed
        holders = _robot_ids(o.get('carried_by')) + _robot_ids(o.get('holders'))
        for rid in holders:
            if rid not in track.carriers:
                track.carriers.append(rid)
        force = _norm(o.get('internal_force_n'))
        track.internal_force_n = force
        if force is not None and force > track.max_internal_force_n:
            track.max_internal_force_n = force
            track.max_internal_force_s = self.sim_time_s
        self._collisions(track, o, lambda what: f'{oid} (carried) touched {what or "something"}',
                         obj=oid)
        if o.get('lifted') is True and not track.lifted:
            self._event('lift', f'{oid} lifted', obj=oid)
        if isinstance(o.get('lifted'), bool):
            track.lifted = o['lifted']
        if o.get('delivered') is True and not track.delivered:
            track.delivered = True
            when = _number(o.get('delivery_time_s'))
            track.delivery_time_s = when if when is not None else self.sim_time_s
            self._event('delivery', f'{oid} delivered', obj=oid, t=track.delivery_time_s)

    def team_message(self, msg: Mapping[str, Any]) -> None:
        """Take one ``/team/messages`` envelope."""
        kind = str(msg.get('kind', '?'))
        sender = str(msg.get('sender', '?'))
        self.messages_by_kind[kind] = self.messages_by_kind.get(kind, 0) + 1
        self.messages_by_sender[sender] = self.messages_by_sender.get(sender, 0) + 1
        seq = msg.get('seq')
        if isinstance(seq, int):
            last = self._last_seq.get(sender)
            if last is not None and seq > last + 1:
                self.dropped += seq - last - 1
            if last is None or seq > last:
                self._last_seq[sender] = seq
        body = msg.get('body') if isinstance(msg.get('body'), Mapping) else {}
        oid = body.get('object_id')
        t = _number(msg.get('stamp_s'))
        if not isinstance(oid, str):
            return
        obj = self._object(oid)
        if kind == 'object_found' and obj.found_s is None:
            obj.found_s = t if t is not None else self.sim_time_s
            self._event('found', f'{sender} found {oid}', robot=sender, obj=oid, t=obj.found_s)
        elif kind == 'award':
            if obj.found_s is None:
                obj.found_s = t if t is not None else self.sim_time_s
        elif kind == 'accept':
            if sender not in obj.accepted:
                obj.accepted.append(sender)
            if obj.negotiated_s is None and len(obj.accepted) >= obj.carriers_required:
                self._negotiated(obj, oid, t)
        elif kind == 'start_transport':
            if obj.negotiated_s is None:
                self._negotiated(obj, oid, t)
        elif kind == 'role_switch':
            # the negotiation sends each switch several times (``repeats``): a copy names the
            # same change as the object's last switch (a real one changes the leader again)
            change = (str(body.get('old_leader')), str(body.get('new_leader')))
            if change == obj.last_switch:
                return
            obj.last_switch = change
            obj.role_switches += 1
            self._event('role_switch', f'{oid}: leader {change[0]} -> {change[1]} '
                        f'({body.get("reason", "")})', robot=body.get('new_leader'), obj=oid,
                        t=t)

    def _negotiated(self, obj: ObjectTrack, oid: str, t: Optional[float]) -> None:
        obj.negotiated_s = t if t is not None else self.sim_time_s
        if obj.found_s is None:
            obj.found_s = obj.negotiated_s
        self._event('negotiated', f'negotiation for {oid} concluded', obj=oid, t=obj.negotiated_s)

    def assignment(self, robot_id: str, msg: Mapping[str, Any]) -> None:
        """Take one ``<robot>/assignment`` payload."""
        track = self._robot(robot_id)
        role = str(msg.get('role', 'none'))
        oid = msg.get('object_id')
        if isinstance(oid, str) and robot_id not in self._object(oid).assigned:
            self._object(oid).assigned.append(robot_id)
        if role != track.role:
            if track.role != 'none' and role != 'none':
                self._event('role_switch', f'{robot_id}: {track.role} -> {role}',
                            robot=robot_id, obj=oid if isinstance(oid, str) else None)
            elif role != 'none':
                self._event('role', f'{robot_id} is {role}'
                            + (f' for {oid}' if isinstance(oid, str) else ''),
                            robot=robot_id, obj=oid if isinstance(oid, str) else None)
            track.role = role

    def behaviour_state(self, robot_id: str, msg: Mapping[str, Any]) -> None:
        """Take one ``<robot>/behaviour_state`` payload."""
        track = self._robot(robot_id)
        track.behaviour = str(msg.get('state', track.behaviour))
        for oid in msg.get('objects_found') or ():
            if isinstance(oid, str) and oid in self.objects and self.objects[oid].found_s is None:
                self.objects[oid].found_s = self.sim_time_s
                self._event('found', f'{robot_id} found {oid}', robot=robot_id, obj=oid)

    def impedance(self, robot_id: str, values: Sequence[float]) -> None:
        """Take one ``<robot>/impedance`` message: ``[M_d, B_d, K_d]`` (first three values)."""
        if len(values) < 3:
            return
        series = self.impedance_series.setdefault(robot_id, [])
        sample = (self.sim_time_s, float(values[0]), float(values[1]), float(values[2]))
        if not series or series[-1][1:] != sample[1:] or \
                sample[0] - series[-1][0] >= self.trace_period_s:
            series.append(sample)

    def e_stop(self, robot_id: str, value: bool) -> None:
        """Take one ``<robot>/e_stop`` message (the watchdog's latched stop)."""
        track = self._robot(robot_id)
        if value and not track.estop_topic:
            track.estop_topic_trips += 1
            self.trips.append((self.sim_time_s, robot_id))
            self._event('watchdog', f'{robot_id} watchdog tripped', robot=robot_id)
        track.estop_topic = bool(value)

    def _sample(self) -> None:
        sample: Dict[str, Any] = {'t': self.sim_time_s, 'robots': {}, 'objects': {}}
        for rid, r in self.robots.items():
            if r.pose is not None:
                sample['robots'][rid] = (r.pose, r.ee)
        for oid, o in self.objects.items():
            if o.pose is not None:
                sample['objects'][oid] = (o.pose, o.internal_force_n)
        self.samples.append(sample)

    # --- judging ---

    def phase(self) -> str:
        """Return the mission's phase: that of its least advanced object (or of the robots)."""
        if self.world_states == 0:
            return 'starting'
        if not self.objects:
            return 'at goal' if self.criterion_met() else 'moving'
        phases = []
        for o in self.objects.values():
            if o.delivered:
                phases.append('delivered')
            elif o.lifted:
                phases.append('transport')
            elif o.carriers:
                phases.append('grasp')
            elif o.negotiated_s is not None or o.assigned:
                phases.append('approach')
            elif o.found_s is not None:
                phases.append('negotiate')
            else:
                phases.append('search')
        return min(phases, key=PHASES.index)

    def delivered(self) -> int:
        """Return how many objects are delivered."""
        return sum(1 for o in self.objects.values() if o.delivered)

    def roles(self) -> Dict[str, str]:
        """Return each robot's current role (``none`` before any assignment)."""
        return {rid: r.role for rid, r in self.robots.items()}

    def criterion_met(self) -> bool:
        """Return whether the scenario's success criterion holds now."""
        criterion = self.facts.criterion
        if criterion == 'all_delivered':
            return bool(self.objects) and all(o.delivered for o in self.objects.values())
        if criterion == 'goal_reached':
            gx, gy = self.facts.goal
            poses = [r.pose for r in self.robots.values()]
            return bool(poses) and all(
                p is not None and math.hypot(p[0] - gx, p[1] - gy) <= self.facts.goal_tolerance_m
                for p in poses)
        if criterion == 'object_reached':
            for r in self.robots.values():
                if r.grasping:
                    return True
                if r.ee is None:
                    continue
                for o in self.objects.values():
                    if any(math.hypot(r.ee[0] - p[0], r.ee[1] - p[1]) <= self.reach_tolerance_m
                           for p in o.grasp_points):
                        return True
            return False
        raise ValueError(f'unknown success criterion {criterion!r}')

    def verdict(self, time_limit_s: float, collision_policy: str = 'record'
                ) -> Optional[Tuple[str, str]]:
        """Return ``(outcome, reason)`` once the mission is decided, else ``None``."""
        if self.world_states == 0:
            return None
        if self.criterion_met():
            what = {'all_delivered': f'all {len(self.objects)} objects delivered',
                    'goal_reached': 'every robot reached the goal',
                    'object_reached': 'an object end was reached'}[self.facts.criterion]
            return 'success', f'{what} at t = {self.sim_time_s:.2f} s'
        if collision_policy == 'fail':
            hit = [rid for rid, r in self.robots.items() if r.collisions > 0] + \
                [oid for oid, o in self.objects.items() if o.collisions > 0]
            if hit:
                return 'collision', f'collision of {", ".join(hit)} (collision_policy: fail)'
        if self.sim_time_s >= time_limit_s:
            return 'time_limit', (f'time limit of {time_limit_s:g} s simulated reached with '
                                  f'{self.delivered()}/{len(self.objects)} objects delivered')
        return None


def build_report(trace: MissionTrace, *, outcome: str, reason: str, wall_time_s: float,
                 time_limit_s: float, extra: Optional[Mapping[str, Any]] = None
                 ) -> Dict[str, Any]:
    """
    Return the mission report (``msg_schemas/mission_report.schema.json``).

    :param outcome: one of :data:`OUTCOMES`
    :param reason: one sentence saying what decided the outcome
    :param wall_time_s: wall time from the start of the first process to the verdict
    :param extra: more top-level fields (``mode``, ``nodes``, ``recording``, ...)
    """
    if outcome not in OUTCOMES:
        raise ValueError(f'unknown outcome {outcome!r}')
    facts = trace.facts
    robots = {}
    for rid, r in trace.robots.items():
        robots[rid] = {
            'distance_m': round(r.distance_m, 4), 'collisions': r.collisions,
            'min_clearance_m': None if r.min_clearance_m is None else round(r.min_clearance_m, 4),
            'role': r.role, 'behaviour': r.behaviour,
            'watchdog_trips': max(r.watchdog_trips, r.estop_topic_trips),
        }
        for key in ('lockstep_timeouts', 'commands_rejected'):
            if getattr(r, key) is not None:
                robots[rid][key] = getattr(r, key)
    objects = {}
    for oid, o in trace.objects.items():
        objects[oid] = {
            'delivered': o.delivered,
            'delivery_time_s': None if o.delivery_time_s is None else round(o.delivery_time_s, 3),
            'carriers': list(o.carriers), 'carriers_required': o.carriers_required,
            'found_s': None if o.found_s is None else round(o.found_s, 3),
            'negotiated_s': None if o.negotiated_s is None else round(o.negotiated_s, 3),
            'max_internal_force_n': round(o.max_internal_force_n, 3),
            'max_internal_force_s': (None if o.max_internal_force_s is None
                                     else round(o.max_internal_force_s, 3)),
            'role_switches': o.role_switches,
            'collisions': o.collisions,
        }
    sent = sum(trace.messages_by_kind.values())
    report: Dict[str, Any] = {
        'version': REPORT_VERSION,
        'scenario': facts.name,
        'scenario_file': facts.source,
        'success': outcome == 'success',
        'outcome': outcome,
        'reason': reason,
        'criterion': facts.criterion,
        'sim_time_s': round(trace.sim_time_s, 4),
        'time_limit_s': time_limit_s,
        'wall_time_s': round(wall_time_s, 3),
        'real_time_factor': round(trace.sim_time_s / wall_time_s, 3) if wall_time_s > 0 else None,
        'seed': facts.seed,
        'objects': objects,
        'robots': robots,
        'messages': {'sent': sent, 'dropped': trace.dropped,
                     'by_kind': dict(sorted(trace.messages_by_kind.items())),
                     'by_sender': dict(sorted(trace.messages_by_sender.items()))},
        'watchdog_trips': sum(v['watchdog_trips'] for v in robots.values()),
        'world_states': trace.world_states,
        'bad_payloads': dict(trace.bad_payloads),
        'auth': {'authenticated': bool(trace.auth['authenticated']),
                 'key_id': trace.auth['key_id'],
                 'team_messages_dropped': dict(sorted(
                     trace.auth['team_messages_dropped'].items())),
                 'world_states_dropped': dict(sorted(
                     trace.auth['world_states_dropped'].items()))},
        'events': sorted(trace.events, key=lambda e: e['t_s']),
    }
    if extra:
        report.update(extra)
    return report


def summary_line(report: Mapping[str, Any]) -> str:
    """Return the one-line summary printed at the end of a mission."""
    objects = report['objects']
    done = sum(1 for o in objects.values() if o['delivered'])
    head = 'mission succeeded' if report['success'] else f'mission failed ({report["outcome"]})'
    return (f'{head}: {report["reason"]}; {done}/{len(objects)} objects delivered, '
            f'{report["sim_time_s"]:.1f} s simulated in {report["wall_time_s"]:.1f} s wall, '
            f'{report["messages"]["sent"]} team messages, '
            f'{report["watchdog_trips"]} watchdog trips')
