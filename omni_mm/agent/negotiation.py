# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The team negotiation protocol (the thesis' *communication* module and high level).

Contract-net style, one :class:`Negotiation` per robot, pure (time is an argument, messages go
in through :meth:`Negotiation.receive` and out through :meth:`Negotiation.take_outbox`):

1. A robot that knows an object nobody handles (seen, announced, or left behind by a team that
   broke up) becomes its *manager*: it broadcasts ``object_found`` and ``call_for_proposals``.
2. Every free robot answers with a ``bid`` (straight-line path length to each grasp point times
   ``cost_detour_factor``); a busy one with ``reject`` (``busy_with`` = what it is busy with).
3. At the deadline (or when every live peer answered) the manager picks the carriers that
   minimise the total cost (ties: robot ids in grasp-point order, so every run picks the same
   team), the leader (grasp point nearest the goal, then cost, then id), ``award`` s each carrier
   and releases the others with ``reject`` (``not_selected``).
4. An awarded robot answers ``accept`` (or ``reject`` when it committed elsewhere meanwhile).
   Awards are resent ``award_retries`` times, ``award_timeout_s`` apart; a robot still silent is
   excluded and its grasp point re-awarded to the best spare bidder (a new ``revision`` goes to
   every carrier), or the round is cancelled and retried.
5. Carriers approach; a carrier that holds its end broadcasts ``ready`` (repeated until the
   transport starts); when all are ready the leader broadcasts ``start_transport``; the leader
   declares ``done`` when its behaviour reports the delivery; everyone releases.
6. A leader blocked longer than ``blocked_switch_s`` broadcasts ``blocked`` and ``role_switch``:
   the live, unblocked follower with the lowest (cost, id) leads; the old leader follows. A new
   leader keeps the lead at least ``switch_hold_s`` (its avoidance manoeuvre may look blocked).

Conflicts, resolved the same way on every robot: two managers for one object (the lower robot
id keeps it; bidders bid only to the lowest-id manager and tell the other ``duplicate_manager``);
two objects competing for too few robots (a round that fails while robots are busy with an object
of lower id is abandoned for ``abandon_cooldown_s``, so the lower object id goes first); a silent
robot (heartbeat time-out ``peer_timeout_s``; award retries then re-award; a carrying team that
loses a member breaks up and the object is negotiated again); duplicated messages (dropped by
:class:`omni_mm.agent.team_messages.DuplicateFilter`); late or reordered ones (ignored by content:
unknown or closed call id, older revision or round, stamp older than ``max_message_age_s``).

Who may say what (:meth:`Negotiation.out_of_role`, checked before a message is acted on; the
signature, the team membership and the replay window are checked before, by
:class:`omni_mm.agent.team_auth.TeamGate`): a call id ``manager/object/run/counter`` names its
manager and its object, and every message about a call names the same object; only the manager
of a call calls for proposals and awards it, and an award is only taken for a call this robot
bid on, with the goal that call gave (or from the manager of its own task); only the manager
withdraws a bid (``not_selected``, ``reassigned``) and only the manager or a carrier cancels;
only the sender itself is the old leader of a ``role_switch``, and for this robot's call only
its current leader switches; a ``start_transport`` names its sender as leader; a ``done``
counts only for the call in force for its object (this robot's task and its carriers, the team
it managed, or the call the carriers' heartbeats work under) and from one of its carriers.
Anything else is dropped and counted (``counters['out_of_role']``, by reason in
:attr:`Negotiation.out_of_role_drops`). A heartbeat refreshes its sender from its stamp, not its
arrival: a partner's old heartbeats delivered late do not make it look alive.

This module is the state machine; its parameters are :mod:`.negotiation_params`, the values it
reads, writes and keeps :mod:`.negotiation_types`, and the pure rules it applies (the carriers,
the leader, the call ids) :mod:`.negotiation_rules`.

Pure Python: no ROS import here.
"""

import math
from typing import Dict, List, Optional, Sequence, Set, Tuple

from omni_mm.agent import team_messages as tm
from omni_mm.agent.negotiation_params import NegotiationParams
from omni_mm.agent.negotiation_rules import (best_assignment, cfp_manager, cfp_names, cfp_rank,
                                             choose_leader, choose_new_leader)
from omni_mm.agent.negotiation_types import (Assignment, Auction, BehaviourInput, KnownObject,
                                             OpenBid, Peer, Repeat, Sighting, Task, XY)
from omni_mm.agent.team_messages import (Accept, Award, Bid, Blocked, CallForProposals, Carrier,
                                         Done, Heartbeat, ObjectFound, Ready, Reject, RoleSwitch,
                                         StartTransport, TeamMessage)
from omni_mm.msgs.team import MAX_TEAM
from omni_mm.params import ConfigError

#: a message stamped further ahead of this robot's clock than this (s) is dropped (``future``)
MAX_AHEAD_S = 1.0
#: calls remembered per robot (bids sent, calls heard worked under): a bound on the memory
MAX_CALLS = 256


class Negotiation:
    """
    One robot's negotiation state machine (see the module documentation).

    One class past 600 lines: every handler reads and writes the same tables (objects, peers,
    the auction, the bid, the task), so they stay together, in the order of the protocol steps.
    """

    def __init__(self, params: NegotiationParams, now_s: float = 0.0, run_id: str = '') -> None:
        """
        Start idle at time ``now_s`` (s).

        :param run_id: put in this robot's call ids (``robot/object/run_id/counter``), so that
            they differ from run to run (the node gives a random one); empty: ``robot/object/n``
        :raises ConfigError: when ``params.robot_id`` is empty or ``run_id`` holds a ``/``
        """
        if not params.robot_id:
            raise ConfigError('robot_id: empty (give it, or run the node in a namespace)')
        if '/' in run_id or len(run_id) > 32:
            raise ConfigError(f'run_id: {run_id!r} (at most 32 characters, no /)')
        self.params = params
        self.robot = params.robot_id
        self.run_id = run_id
        self._bids_sent: Dict[str, Tuple[str, Optional[XY]]] = {}   # cfp -> manager, goal
        self._worked_under: Dict[str, Tuple[str, Set[str]]] = {}    # object -> cfp, carriers
        self.out_of_role_drops: Dict[str, int] = {}
        self._stamp_s = now_s   # the stamp of the message being handled (at most now)
        self._seq = tm.SequenceCounter()
        self._dedup = tm.DuplicateFilter(params.dedup_window)
        self._outbox: List[TeamMessage] = []
        self._loopback: List[TeamMessage] = []
        self._events: List[str] = []
        self._objects: Dict[str, KnownObject] = {}
        self._peers: Dict[str, Peer] = {}
        self._claims: Dict[str, float] = {}
        self._cooldown: Dict[str, float] = {}
        self._delivered: Set[str] = set()
        self._dead_cfps: Set[str] = set()
        self._closed_cfps: Dict[str, str] = {}
        self._teams: Dict[str, Tuple[str, ...]] = {}
        self._auction: Optional[Auction] = None
        self._bid: Optional[OpenBid] = None
        self._task: Optional[Task] = None
        self._repeats: List[Repeat] = []
        self._cfp_counter = 0
        self._pose: Optional[Tuple[float, float, float]] = None
        self._behaviour = BehaviourInput()
        self._wd_tripped = False
        self._wd_blocked = False
        self._wd_fault = False
        self._blocked_sent = False
        self._next_heartbeat_s = now_s
        self.role_switches = 0
        self.counters: Dict[str, int] = {
            'received': 0, 'duplicate': 0, 'late': 0, 'future': 0, 'not_for_us': 0,
            'invalid': 0, 'out_of_role': 0, 'sent': 0}

    # ------------------------------------------------------------------ outputs
    def take_outbox(self) -> List[TeamMessage]:
        """Return and clear the messages to publish, in order."""
        out, self._outbox = self._outbox, []
        return out

    def take_events(self) -> List[str]:
        """Return and clear the notable state changes (for the node's log)."""
        out, self._events = self._events, []
        return out

    @property
    def assignment(self) -> Assignment:
        """Return the current assignment of this robot."""
        t = self._task
        if t is None:
            return Assignment(robot=self.robot)
        partners = tuple(sorted(c.robot for c in t.carriers if c.robot != self.robot))
        return Assignment(robot=self.robot, object_id=t.object_id, grasp_index=t.grasp_index,
                          grasp_point=t.grasp_point, role=t.role, leader=t.leader,
                          partners=partners, goal=t.goal, phase=t.phase)

    @property
    def state(self) -> str:
        """Return the protocol state: a task phase, ``managing``, ``bidding`` or ``idle``."""
        if self._task is not None:
            return self._task.phase
        if self._auction is not None:
            return 'managing'
        if self._bid is not None:
            return 'bidding'
        return 'idle'

    @property
    def delivered(self) -> Set[str]:
        """Return the ids of the objects known delivered."""
        return set(self._delivered)

    def alive_peers(self, now_s: float) -> List[str]:
        """Return the robots heard within ``peer_timeout_s``, sorted."""
        return sorted(r for r, p in self._peers.items()
                      if now_s - p.last_s <= self.params.peer_timeout_s)

    # ------------------------------------------------------------------ inputs
    def receive(self, message: TeamMessage, now_s: float) -> bool:
        """Handle one team message; return whether it was used (not dropped)."""
        self.counters['received'] += 1
        if self._dedup.is_duplicate(message.sender, message.seq, message.stamp_s):
            self.counters['duplicate'] += 1
            return False
        if now_s - message.stamp_s > self.params.max_message_age_s:
            self.counters['late'] += 1
            return False
        if message.stamp_s - now_s > MAX_AHEAD_S:
            self.counters['future'] += 1
            return False
        own = message.sender == self.robot
        why = '' if own else self.out_of_role(message)
        if why:
            self.counters['out_of_role'] += 1
            if why not in self.out_of_role_drops:
                self._events.append(f'dropped {message.kind} from {message.sender}: {why}')
            self.out_of_role_drops[why] = self.out_of_role_drops.get(why, 0) + 1
            return False
        heard_s = min(now_s, message.stamp_s)   # a late copy does not make its sender fresh
        self._stamp_s = heard_s
        object_id = getattr(message.body, 'object_id', None)
        if not own and object_id is not None and message.kind not in ('reject', 'done'):
            self._claims[object_id] = now_s
        if own and message.kind != 'object_found':
            return False  # our own messages echoed by the middleware
        if not message.is_for(self.robot):
            if not own:
                self._heard(message.sender, heard_s)
            self.counters['not_for_us'] += 1
            return False
        if not own:
            self._heard(message.sender, heard_s)
        ok = self._dispatch(message, now_s)
        if not ok:
            self.counters['invalid'] += 1
        self._drain(now_s)
        return ok

    def out_of_role(self, message: TeamMessage) -> str:
        """
        Return why ``message`` is not the sender's to send now, or ``''`` when it is.

        The checks of the module documentation, against this robot's state: pure, nothing is
        changed.
        """
        body, sender, kind = message.body, message.sender, message.kind
        cfp = getattr(body, 'cfp_id', None)
        obj = getattr(body, 'object_id', None)
        if cfp is not None and obj is not None and not cfp_names(cfp, obj):
            return f'{kind}: call id {cfp} is not about {obj}'
        t = self._task
        mine = t is not None and cfp is not None and t.cfp_id == cfp
        carriers = {c.robot for c in t.carriers} if t is not None else set()
        if kind in ('call_for_proposals', 'award') and cfp_manager(cfp) != sender:
            return f'{kind} not from the manager of the call'
        if kind == 'award':
            if mine:
                return '' if t.manager == sender else 'award not from the manager of the task'
            if cfp in self._dead_cfps:
                return ''   # a late copy of a withdrawn award: ignored anyway
            bid = self._bids_sent.get(cfp)
            if bid is None:
                return 'award for a call this robot did not bid on'
            if bid[1] != (tuple(body.goal) if body.goal is not None else None):
                return 'award with another goal than its call'
        elif kind == 'reject' and cfp is not None:
            if body.reason in ('not_selected', 'reassigned') and cfp_manager(cfp) != sender:
                return f'reject ({body.reason}) not from the manager of the call'
            bidding = self._bid is not None and self._bid.cfp_id == cfp
            if body.reason == 'cancelled' and cfp_manager(cfp) != sender and (
                    (mine and sender not in carriers) or (bidding and not mine)):
                return 'reject (cancelled) not from the manager or a carrier'
        elif kind == 'role_switch':
            if body.old_leader != sender:
                return 'role_switch not from the old leader'
            if mine and sender != t.leader and t.leader != body.new_leader:
                return 'role_switch not from the current leader'
        elif kind == 'start_transport':
            if body.leader != sender or (mine and sender not in carriers):
                return 'start_transport not from the leader'
        elif kind == 'done':
            return self._done_out_of_role(sender, body, mine, carriers)
        return ''

    def _done_out_of_role(self, sender: str, d: Done, mine: bool, carriers: Set[str]) -> str:
        if d.object_id in self._delivered:
            return ''   # known already (a repeated copy): nothing changes
        if mine:
            return '' if sender in carriers else 'done not from a carrier'
        team = self._teams.get(d.cfp_id)
        if team is not None:
            return '' if sender in team else 'done not from a carrier'
        t = self._task
        if t is not None and t.object_id == d.object_id:
            return 'done for another call than the one in force'
        heard = self._worked_under.get(d.object_id)
        if heard is None or heard[0] != d.cfp_id:
            return 'done for a call not in force'
        return '' if sender in heard[1] else 'done not from a carrier'

    def observe(self, sightings: Sequence[Sighting], now_s: float,
                pose: Optional[Sequence[float]] = None) -> None:
        """Take the objects this robot sees (and its pose [x, y, theta] in map, if given)."""
        if pose is not None:
            self.set_pose(pose)
        for s in sightings:
            if s.grasp_points:
                self._objects[s.object_id] = KnownObject(tuple(s.pose), tuple(s.grasp_points),
                                                         int(s.carriers))
        self._maybe_start_auction(now_s, seen={s.object_id for s in sightings})
        self._drain(now_s)

    def set_pose(self, pose: Sequence[float]) -> None:
        """Set this robot's pose [x, y, theta] (m, rad) in map."""
        self._pose = (float(pose[0]), float(pose[1]), float(pose[2]) if len(pose) > 2 else 0.0)

    def behaviour(self, state: BehaviourInput, now_s: float) -> None:
        """Take this robot's behaviour state (grasped, blocked, delivered)."""
        self._behaviour = state
        self._update_task(now_s)
        self._drain(now_s)

    def watchdog(self, tripped: bool, blocked: bool, now_s: float,
                 fault: Optional[bool] = None) -> None:
        """
        Take this robot's watchdog verdict.

        :param tripped: the e-stop is latched (no new work is taken)
        :param blocked: no progress while commanded
        :param fault: a fault of this robot itself is active (not one of a partner's), told to
            the team in the heartbeats; defaults to ``tripped``
        """
        if tripped and not self._wd_tripped:
            self._events.append('watchdog tripped: declining new work')
        self._wd_tripped = bool(tripped)
        self._wd_blocked = bool(blocked)
        self._wd_fault = bool(tripped if fault is None else fault)
        self._update_task(now_s)
        self._drain(now_s)

    def tick(self, now_s: float) -> None:
        """Advance every time-out, retry and repeat to time ``now_s`` (s)."""
        p = self.params
        if now_s >= self._next_heartbeat_s:
            t = self._task
            cfp_id = t.cfp_id if t else (self._auction.cfp_id if self._auction else None)
            self._send(tm.BROADCAST, Heartbeat(
                cfp_id=cfp_id, state=self.state, object_id=t.object_id if t else (
                    self._auction.object_id if self._auction else None),
                role=t.role if t else 'none', blocked=self._team_blocked(),
                fault=self._wd_fault,
                position=self._position()), now_s)
            self._next_heartbeat_s = now_s + p.heartbeat_period_s
        if self._bid is not None and now_s >= self._bid.expires_s:
            self._bid = None
        self._tick_auction(now_s)
        self._tick_task(now_s)
        for r in list(self._repeats):
            if now_s >= r.next_s:
                self._send(r.receiver, r.body, now_s)
                r.left -= 1
                r.next_s = now_s + p.ready_repeat_s
                if r.left <= 0:
                    self._repeats.remove(r)
        self._maybe_start_auction(now_s)
        self._drain(now_s)

    # ------------------------------------------------------------------ plumbing
    def _send(self, receiver: str, body: object, now_s: float) -> None:
        message = TeamMessage(sender=self.robot, receiver=receiver, seq=self._seq.take(),
                              stamp_s=float(max(now_s, 0.0)), body=body)
        if receiver == self.robot:
            self._loopback.append(message)
            return
        self.counters['sent'] += 1
        self._outbox.append(message)

    def _repeat(self, receiver: str, body: object, now_s: float) -> None:
        self._send(receiver, body, now_s)
        if self.params.repeats > 1:
            self._repeats.append(Repeat(receiver, body, self.params.repeats - 1,
                                        now_s + self.params.ready_repeat_s))

    def _drain(self, now_s: float) -> None:
        while self._loopback:
            message = self._loopback.pop(0)
            self._stamp_s = now_s
            self._dispatch(message, now_s)

    def _heard(self, robot: str, now_s: float) -> None:
        peer = self._peers.get(robot)
        if peer is None:
            self._peers[robot] = Peer(last_s=now_s)
        else:
            peer.last_s = max(peer.last_s, now_s)

    def _alive(self, robot: str, now_s: float) -> bool:
        if robot == self.robot:
            return True
        peer = self._peers.get(robot)
        return peer is not None and now_s - peer.last_s <= self.params.peer_timeout_s

    def _claimed(self, object_id: str, now_s: float) -> bool:
        last = self._claims.get(object_id)
        return last is not None and now_s - last <= self.params.claim_timeout_s

    def _blocked_now(self) -> bool:
        return bool(self._behaviour.blocked or self._wd_blocked or self._wd_tripped)

    def _position(self) -> Optional[XY]:
        # where this robot is, for the heartbeat (mm are enough: others keep off its team)
        if self._pose is None:
            return None
        return (round(self._pose[0], 3), round(self._pose[1], 3))

    def _team_blocked(self) -> bool:
        # Blocked is a transport notion (it moves the lead): a robot slowing down at its end
        # during the approach, or waiting for the grasp, is not blocked.
        t = self._task
        return self._blocked_now() and t is not None and t.phase == 'transport'

    def _costs(self, grasp_points: Sequence[XY]) -> Optional[Tuple[float, ...]]:
        if self._pose is None:
            return None
        x, y = self._pose[0], self._pose[1]
        return tuple(round(self.params.cost_detour_factor * math.hypot(g[0] - x, g[1] - y), 6)
                     for g in grasp_points)

    def _busy_object(self) -> Optional[str]:
        if self._task is not None:
            return self._task.object_id
        if self._auction is not None:
            return self._auction.object_id
        if self._bid is not None:
            return self._bid.object_id
        return None

    def _dispatch(self, m: TeamMessage, now_s: float) -> bool:
        handler = getattr(self, '_on_' + m.kind)
        return handler(m.sender, m.body, now_s) is not False

    # ------------------------------------------------------------------ manager side
    def _maybe_start_auction(self, now_s: float, seen: Set[str] = frozenset()) -> None:
        if (self._task is not None or self._auction is not None or self._bid is not None
                or self._wd_tripped or self._pose is None):
            return
        options = []
        for object_id, obj in self._objects.items():
            if (object_id in self._delivered or self._claimed(object_id, now_s)
                    or now_s < self._cooldown.get(object_id, -math.inf)):
                continue
            costs = self._costs(obj.grasp_points)
            options.append((0 if object_id in seen else 1, min(costs), object_id))
        if options:
            self._start_auction(min(options)[2], now_s)

    def _start_auction(self, object_id: str, now_s: float, round_: int = 1) -> None:
        obj = self._objects[object_id]
        self._cfp_counter += 1
        run = f'{self.run_id}/' if self.run_id else ''
        cfp_id = f'{self.robot}/{object_id}/{run}{self._cfp_counter}'
        a = Auction(object_id=object_id, cfp_id=cfp_id, attempt=round_, state='collecting',
                    deadline_s=now_s + self.params.bid_window_s)
        if self._auction is not None and self._auction.object_id == object_id:
            a.excluded = set(self._auction.excluded)
        self._auction = a
        costs = self._costs(obj.grasp_points)
        if costs is not None and not self._wd_tripped:
            a.bids[self.robot] = costs
        if round_ == 1:
            self._send(tm.BROADCAST, ObjectFound(object_id, obj.pose, obj.grasp_points,
                                                 obj.carriers), now_s)
            self._events.append(f'managing {object_id}: call for proposals')
        self._send(tm.BROADCAST, CallForProposals(
            cfp_id=cfp_id, attempt=round_, object_id=object_id, pose=obj.pose,
            grasp_points=obj.grasp_points, carriers=obj.carriers, goal=self.params.goal,
            deadline_s=a.deadline_s), now_s)

    def _release_bidders(self, a: Auction, reason: str, now_s: float,
                         keep: Set[str] = frozenset()) -> None:
        for robot in sorted(set(a.bids) | set(a.awards) | a.excluded):
            if robot != self.robot and robot not in keep:
                self._send(robot, Reject(a.cfp_id, a.object_id, reason, None), now_s)

    def _end_auction(self, a: Auction, now_s: float, abandon: bool, why: str) -> None:
        """Cancel the current round: retry later, or abandon the object for a while."""
        self._release_bidders(a, 'cancelled', now_s)
        self._closed_cfps[a.cfp_id] = 'cancelled'
        if self._task is not None and self._task.cfp_id == a.cfp_id:
            self._task = None
        if abandon or a.attempt >= self.params.cfp_max_rounds:
            self._auction = None
            self._cooldown[a.object_id] = now_s + self.params.abandon_cooldown_s
            self._events.append(f'auction for {a.object_id} abandoned ({why})')
        else:
            a.state = 'waiting'
            a.carriers = ()
            a.retry_at_s = now_s + self.params.cfp_retry_s

    def _tick_auction(self, now_s: float) -> None:
        a = self._auction
        if a is None:
            return
        if a.state == 'waiting':
            if now_s >= a.retry_at_s:
                self._start_auction(a.object_id, now_s, a.attempt + 1)
            return
        if a.state == 'collecting':
            peers = [r for r in self.alive_peers(now_s) if r not in a.excluded]
            if now_s >= a.deadline_s or (peers and all(r in a.responded for r in peers)):
                self._close_round(a, now_s)
            return
        for robot in sorted(a.awards):
            if robot in a.accepted:
                continue
            if now_s - a.sent_s.get(robot, now_s) >= self.params.award_timeout_s:
                if a.tries.get(robot, 0) < self.params.award_retries:
                    a.tries[robot] = a.tries.get(robot, 0) + 1
                    self._send_award(a, robot, now_s)
                else:
                    self._events.append(f'{robot} silent on award for {a.object_id}')
                    self._reassign(a, robot, now_s)
                    return
        self._maybe_conclude(a, now_s)

    def _close_round(self, a: Auction, now_s: float) -> None:
        obj = self._objects[a.object_id]
        bids = {r: c for r, c in a.bids.items()
                if r not in a.excluded and len(c) == len(obj.grasp_points)}
        team = best_assignment(bids, obj.carriers)
        if team is None:
            higher = a.object_id in a.busy_with or any(o < a.object_id for o in a.busy_with)
            self._end_auction(a, now_s, abandon=higher,
                              why=f'{len(bids)} of {obj.carriers} carriers')
            return
        a.carriers = team
        a.leader = choose_leader(team, obj.grasp_points, self.params.goal)
        a.state = 'awarding'
        a.revision = 0
        chosen = a.awards
        for robot in sorted(a.bids):
            if robot not in chosen and robot != self.robot:
                self._send(robot, Reject(a.cfp_id, a.object_id, 'not_selected', None), now_s)
        for robot in sorted(chosen):
            a.tries[robot] = 0
            self._send_award(a, robot, now_s)
        self._events.append(f'{a.object_id}: awarded ' + ', '.join(
            f'{c.robot}@{c.grasp_index}' for c in team) + f', leader {a.leader}')

    def _send_award(self, a: Auction, robot: str, now_s: float) -> None:
        obj = self._objects[a.object_id]
        gi = a.awards[robot]
        a.sent_s[robot] = now_s
        self._send(robot, Award(
            cfp_id=a.cfp_id, object_id=a.object_id, revision=a.revision, grasp_index=gi,
            grasp_point=tuple(obj.grasp_points[gi]), role='leader' if robot == a.leader
            else 'follower', leader=a.leader, carriers=a.carriers, goal=self.params.goal),
            now_s)

    def _reassign(self, a: Auction, robot: str, now_s: float) -> None:
        """Exclude ``robot`` from the team and give its grasp point to the best spare bidder."""
        obj = self._objects[a.object_id]
        gi = a.awards.get(robot)
        a.excluded.add(robot)
        if robot != self.robot:
            self._send(robot, Reject(a.cfp_id, a.object_id, 'reassigned', None), now_s)
        if gi is None:
            return
        kept = tuple(c for c in a.carriers if c.robot != robot)
        taken = {c.robot for c in kept}
        spare = sorted((costs[gi], r) for r, costs in a.bids.items()
                       if r not in a.excluded and r not in taken
                       and len(costs) == len(obj.grasp_points) and costs[gi] is not None)
        if not spare:
            a.carriers = kept
            self._end_auction(a, now_s, abandon=False, why=f'no robot to replace {robot}')
            return
        cost, new = spare[0]
        a.carriers = tuple(sorted(kept + (Carrier(new, gi, float(cost)),),
                                  key=lambda c: c.grasp_index))
        a.leader = choose_leader(a.carriers, obj.grasp_points, self.params.goal)
        a.revision += 1
        a.accepted = set()
        self._events.append(f'{a.object_id}: grasp point {gi} re-awarded to {new}')
        for r in sorted(a.awards):
            a.tries[r] = 0
            self._send_award(a, r, now_s)

    def _maybe_conclude(self, a: Auction, now_s: float) -> None:
        if a.state == 'awarding' and a.carriers and set(a.awards) <= a.accepted:
            self._closed_cfps[a.cfp_id] = 'concluded'
            self._teams[a.cfp_id] = tuple(sorted(a.awards))
            self._claims[a.object_id] = now_s
            self._auction = None
            self._events.append(f'{a.object_id}: negotiation concluded')

    def _on_bid(self, sender: str, b: Bid, now_s: float) -> bool:
        a = self._auction
        if a is not None and a.cfp_id == b.cfp_id:
            if len(b.costs) != len(self._objects[a.object_id].grasp_points):
                return False
            a.bids[sender] = tuple(b.costs)
            a.responded.add(sender)
            return True
        if b.cfp_id.startswith(self.robot + '/'):
            self._send(sender, Reject(b.cfp_id, b.object_id, 'not_selected', None), now_s)
        return True

    def _on_accept(self, sender: str, acc: Accept, now_s: float) -> bool:
        a = self._auction
        if a is not None and a.cfp_id == acc.cfp_id and a.state == 'awarding':
            if a.awards.get(sender) == acc.grasp_index:
                if acc.revision == a.revision:
                    a.accepted.add(sender)
                self._maybe_conclude(a, now_s)
            elif sender not in a.awards:
                self._send(sender, Reject(acc.cfp_id, acc.object_id, 'reassigned', None), now_s)
            return True
        mine = acc.cfp_id.startswith(self.robot + '/')
        if mine and self._closed_cfps.get(acc.cfp_id) != 'concluded':
            self._send(sender, Reject(acc.cfp_id, acc.object_id, 'cancelled', None), now_s)
        return True

    # ------------------------------------------------------------------ bidder side
    def _on_object_found(self, sender: str, o: ObjectFound, now_s: float) -> bool:
        self._objects[o.object_id] = KnownObject(tuple(o.pose), tuple(o.grasp_points), o.carriers)
        if sender == self.robot:
            self._maybe_start_auction(now_s, seen={o.object_id})
        else:
            self._claims[o.object_id] = now_s
        return True

    def _on_call_for_proposals(self, sender: str, c: CallForProposals, now_s: float) -> bool:
        if c.carriers > len(c.grasp_points):
            return False
        self._objects[c.object_id] = KnownObject(tuple(c.pose), tuple(c.grasp_points), c.carriers)
        self._claims[c.object_id] = now_s

        def refuse(reason: str, busy_with: Optional[str] = None) -> bool:
            self._send(sender, Reject(c.cfp_id, c.object_id, reason, busy_with), now_s)
            return True

        if c.object_id in self._delivered or self._wd_tripped or self._pose is None:
            return refuse('declined')
        a = self._auction
        if a is not None and a.object_id == c.object_id:
            if sender < self.robot:
                self._events.append(f'{sender} manages {c.object_id}: yielding')
                self._end_auction(a, now_s, abandon=True, why=f'{sender} manages it')
            else:
                return refuse('duplicate_manager')
        if self._task is not None:
            return refuse('busy', self._task.object_id)
        a = self._auction
        if a is not None:
            if a.state == 'waiting' and c.object_id < a.object_id:
                self._end_auction(a, now_s, abandon=True, why=f'{c.object_id} goes first')
            else:
                return refuse('busy', a.object_id)
        b = self._bid
        if b is not None and b.cfp_id != c.cfp_id:
            if b.object_id == c.object_id and b.manager == sender:
                if c.attempt < b.attempt:
                    return True  # a late copy of an older round
            elif b.object_id == c.object_id and sender < b.manager:
                self._send(b.manager, Reject(b.cfp_id, b.object_id, 'duplicate_manager', None),
                           now_s)
            elif b.object_id == c.object_id:
                return refuse('duplicate_manager')
            else:
                return refuse('busy', b.object_id)
        costs = self._costs(c.grasp_points)
        self._bid = OpenBid(c.cfp_id, c.object_id, sender, c.attempt,
                            max(c.deadline_s, now_s) + self.params.bid_hold_s)
        self._bids_sent[c.cfp_id] = (sender, tuple(c.goal) if c.goal is not None else None)
        while len(self._bids_sent) > MAX_CALLS:
            del self._bids_sent[next(iter(self._bids_sent))]
        self._send(sender, Bid(c.cfp_id, c.object_id, costs), now_s)
        return True

    def _on_award(self, sender: str, aw: Award, now_s: float) -> bool:
        if aw.grasp_index >= 16 or all(c.robot != self.robot for c in aw.carriers):
            return False
        self._claims[aw.object_id] = now_s
        t = self._task
        if t is not None and t.cfp_id == aw.cfp_id:
            if aw.revision >= t.revision:
                if aw.grasp_index != t.grasp_index and t.phase == 'grasp':
                    t.phase, t.since_s = 'approach', now_s
                t.revision, t.grasp_index = aw.revision, aw.grasp_index
                t.grasp_point, t.role, t.leader = tuple(aw.grasp_point), aw.role, aw.leader
                if tuple(aw.carriers) != t.carriers:
                    t.carriers, t.started_s = tuple(aw.carriers), now_s
                t.goal = aw.goal
            self._send(sender, Accept(aw.cfp_id, aw.object_id, aw.revision, t.grasp_index),
                       now_s)
            return True
        if aw.cfp_id in self._dead_cfps:
            return True  # a late copy of an award that was withdrawn
        if aw.object_id in self._delivered or self._wd_tripped:
            self._send(sender, Reject(aw.cfp_id, aw.object_id, 'declined', None), now_s)
            return True
        a = self._auction
        busy = (t is not None or (a is not None and a.object_id != aw.object_id)
                or (self._bid is not None and self._bid.cfp_id != aw.cfp_id
                    and self._bid.object_id != aw.object_id))
        if busy:
            self._send(sender, Reject(aw.cfp_id, aw.object_id, 'busy', self._busy_object()),
                       now_s)
            return True
        self._bid = None
        self._task = Task(cfp_id=aw.cfp_id, object_id=aw.object_id, manager=sender,
                          revision=aw.revision, grasp_index=aw.grasp_index,
                          grasp_point=tuple(aw.grasp_point), role=aw.role, leader=aw.leader,
                          carriers=tuple(aw.carriers), goal=aw.goal, phase='approach',
                          since_s=now_s, started_s=now_s)
        self._events.append(f'assigned {aw.object_id} grasp point {aw.grasp_index} as {aw.role}')
        self._send(sender, Accept(aw.cfp_id, aw.object_id, aw.revision, aw.grasp_index), now_s)
        return True

    def _on_reject(self, sender: str, r: Reject, now_s: float) -> bool:
        a = self._auction
        if a is not None and a.cfp_id == r.cfp_id:
            if r.reason in ('busy', 'declined', 'duplicate_manager'):
                a.responded.add(sender)
                if r.busy_with:
                    a.busy_with.add(r.busy_with)
                if r.reason == 'duplicate_manager' or r.busy_with == a.object_id:
                    self._end_auction(a, now_s, abandon=True,
                                      why=f'{a.object_id} handled by another robot')
                elif a.state == 'awarding' and sender in a.awards:
                    self._reassign(a, sender, now_s)
            return True
        if r.reason in ('not_selected', 'cancelled', 'reassigned'):
            if r.cfp_id is not None:
                self._dead_cfps.add(r.cfp_id)
            if self._bid is not None and self._bid.cfp_id == r.cfp_id:
                self._bid = None
                if r.reason == 'not_selected':
                    self._claims[r.object_id] = now_s
            t = self._task
            partner = r.reason == 'cancelled' and any(c.robot == sender for c in t.carriers) \
                if t is not None else False
            if t is not None and t.cfp_id == r.cfp_id and (sender == t.manager or partner):
                self._events.append(f'assignment to {t.object_id} withdrawn ({r.reason})')
                self._drop_task(now_s)
        return True

    # ------------------------------------------------------------------ carrying
    def _drop_task(self, now_s: float) -> None:
        t = self._task
        if t is None:
            return
        self._dead_cfps.add(t.cfp_id)
        if t.phase in ('grasp', 'transport') or self._behaviour.grasped:
            t.phase, t.since_s = 'release', now_s
        else:
            self._task = None

    def _on_ready(self, sender: str, r: Ready, now_s: float) -> bool:
        self._claims[r.object_id] = now_s
        t = self._task
        if t is None or t.cfp_id != r.cfp_id:
            return True
        if all(c.robot != sender for c in t.carriers):
            return False
        t.ready.add(sender)
        if t.role == 'leader' and t.phase == 'transport':
            self._send(sender, self._start_body(t), now_s)
        self._update_task(now_s)
        return True

    def _start_body(self, t: Task) -> StartTransport:
        return StartTransport(t.cfp_id, t.object_id, self.robot,
                              tuple(c.robot for c in t.carriers), t.goal)

    def _on_start_transport(self, sender: str, s: StartTransport, now_s: float) -> bool:
        self._claims[s.object_id] = now_s
        t = self._task
        if t is None or t.cfp_id != s.cfp_id:
            return True
        if t.phase == 'grasp':
            t.leader = s.leader
            t.role = 'leader' if s.leader == self.robot else 'follower'
            t.phase, t.since_s = 'transport', now_s
            self._events.append(f'transport of {t.object_id} started by {sender}')
        return True

    def _on_blocked(self, sender: str, b: Blocked, now_s: float) -> bool:
        peer = self._peers[sender]
        peer.blocked = b.blocked
        t = self._task
        if t is not None and b.blocked and any(c.robot == sender for c in t.carriers):
            self._events.append(f'partner {sender} blocked ({b.reason})')
        return True

    def _on_role_switch(self, sender: str, s: RoleSwitch, now_s: float) -> bool:
        self._claims[s.object_id] = now_s
        t = self._task
        if t is None or t.cfp_id != s.cfp_id or t.leader == s.new_leader:
            return True
        if all(c.robot != s.new_leader for c in t.carriers):
            return False
        t.leader = s.new_leader
        t.role = 'leader' if s.new_leader == self.robot else 'follower'
        t.blocked_since_s = None
        t.switched_s = now_s
        self.role_switches += 1
        self._events.append(f'role switch on {t.object_id}: {s.old_leader} -> {s.new_leader}')
        return True

    def _on_done(self, sender: str, d: Done, now_s: float) -> bool:
        self._mark_delivered(d.object_id, now_s)
        return True

    def _mark_delivered(self, object_id: str, now_s: float) -> None:
        if object_id not in self._delivered:
            self._events.append(f'{object_id} delivered')
        self._delivered.add(object_id)
        t = self._task
        if t is not None and t.object_id == object_id and t.phase != 'release':
            t.phase, t.since_s = 'release', now_s
        a = self._auction
        if a is not None and a.object_id == object_id:
            self._release_bidders(a, 'cancelled', now_s)
            self._auction = None
        if self._bid is not None and self._bid.object_id == object_id:
            self._bid = None

    def _on_heartbeat(self, sender: str, h: Heartbeat, now_s: float) -> bool:
        peer = self._peers[sender]
        peer.state, peer.object_id = h.state, h.object_id
        peer.blocked, peer.fault = h.blocked, h.fault
        if h.object_id is not None and h.state != 'idle':
            self._claims[h.object_id] = now_s
        if h.cfp_id is not None and h.object_id is not None and h.state in (
                'approach', 'grasp', 'transport', 'release'):
            heard = self._worked_under.get(h.object_id)
            if heard is None or heard[0] != h.cfp_id:
                heard = self._worked_under[h.object_id] = (h.cfp_id, set())
                while len(self._worked_under) > MAX_CALLS:
                    del self._worked_under[next(iter(self._worked_under))]
            if len(heard[1]) < MAX_TEAM:
                heard[1].add(sender)
        t = self._task
        if t is not None and h.cfp_id == t.cfp_id:
            t.partner_seen_s[sender] = max(t.partner_seen_s.get(sender, -math.inf),
                                           min(now_s, self._stamp_s))
            if h.state == 'release' and t.phase in ('grasp', 'transport'):
                # our copies of done / the break-up were lost: release with the team
                self._events.append(f'{sender} releases {t.object_id}: releasing too')
                t.phase, t.since_s = 'release', now_s
        self._resolve_parallel_teams(sender, h, now_s)
        verdict = self._closed_cfps.get(h.cfp_id) if h.cfp_id else None
        if h.state in ('approach', 'grasp', 'transport') and verdict is not None:
            team = self._teams.get(h.cfp_id, ())
            if verdict == 'cancelled' or sender not in team:
                reason = 'cancelled' if verdict == 'cancelled' else 'reassigned'
                self._send(sender, Reject(h.cfp_id, h.object_id, reason, None), now_s)
        return True

    def _resolve_parallel_teams(self, sender: str, h: Heartbeat, now_s: float) -> None:
        """Two auctions or teams for one object (lost messages): the lower manager id wins."""
        if h.cfp_id is None or h.state not in ('managing', 'approach', 'grasp', 'transport'):
            return
        a, t = self._auction, self._task
        mine = None
        if a is not None and a.object_id == h.object_id:
            mine = a.cfp_id
        elif t is not None and t.object_id == h.object_id and t.phase != 'release':
            mine = t.cfp_id
        if mine is None or mine == h.cfp_id or cfp_rank(mine) < cfp_rank(h.cfp_id):
            return
        self._events.append(f'{h.object_id}: {sender} works under {h.cfp_id}, which wins '
                            f'over {mine}')
        if a is not None and a.cfp_id == mine:
            self._end_auction(a, now_s, abandon=True, why=f'{h.cfp_id} wins')
        if self._task is not None and self._task.cfp_id == mine:
            self._drop_task(now_s)

    def _update_task(self, now_s: float) -> None:
        t = self._task
        blocked = self._team_blocked()
        if blocked != self._blocked_sent and t is not None:
            reason = 'cleared' if not blocked else ('fault' if self._wd_fault
                                                    else 'no_progress')
            self._send(tm.BROADCAST, Blocked(t.cfp_id, t.object_id, reason, blocked), now_s)
            self._blocked_sent = blocked
        elif t is None:
            self._blocked_sent = False
        if t is None:
            return
        b = self._behaviour
        mine = b.object_id in (None, t.object_id)
        holds = b.grasped and mine
        if t.phase == 'approach' and mine and (b.at_end or b.grasped):
            t.phase, t.since_s = 'grasp', now_s
        if t.phase == 'grasp' and holds and self.robot not in t.ready:
            self._send_ready(t, now_s)
        if t.phase == 'grasp' and t.role == 'leader':
            team = {c.robot for c in t.carriers}
            if team <= t.ready:
                t.phase, t.since_s = 'transport', now_s
                self._repeat(tm.BROADCAST, self._start_body(t), now_s)
                self._events.append(f'all {len(team)} carriers ready: transport of '
                                    f'{t.object_id} started')
        if t.phase == 'transport' and t.role == 'leader':
            if b.delivered or self._at_goal(t):
                self._repeat(tm.BROADCAST, Done(t.cfp_id, t.object_id), now_s)
                self._mark_delivered(t.object_id, now_s)
                return
            if blocked:
                if t.blocked_since_s is None:
                    t.blocked_since_s = now_s
                held = now_s - t.switched_s < self.params.switch_hold_s
                if now_s - t.blocked_since_s >= self.params.blocked_switch_s and not held:
                    self._switch_roles(t, now_s)
            else:
                t.blocked_since_s = None
        if t.phase == 'release':
            elapsed = now_s - t.since_s
            if (elapsed >= self.params.release_s and not b.grasped) or (
                    elapsed >= self.params.release_timeout_s):
                self._task = None
                self._events.append(f'released {t.object_id}: idle')

    def _at_goal(self, t: Task) -> bool:
        obj = self._objects.get(t.object_id)
        if t.goal is None or obj is None:
            return False
        distance = math.hypot(obj.pose[0] - t.goal[0], obj.pose[1] - t.goal[1])
        return distance <= self.params.goal_tolerance_m

    def _send_ready(self, t: Task, now_s: float) -> None:
        t.ready.add(self.robot)
        t.last_ready_s = now_s
        self._send(tm.BROADCAST, Ready(t.cfp_id, t.object_id, t.grasp_index), now_s)

    def _switch_roles(self, t: Task, now_s: float) -> None:
        unavailable = {r for r, p in self._peers.items()
                       if p.blocked or p.fault or not self._alive(r, now_s)}
        new = choose_new_leader(t.carriers, self.robot, unavailable)
        t.blocked_since_s = now_s  # try again after another blocked_switch_s
        if new is None:
            self._events.append(f'leader blocked on {t.object_id}: no follower can take over')
            return
        t.leader, t.role = new, 'follower'
        t.switched_s = now_s
        self.role_switches += 1
        self._repeat(tm.BROADCAST, RoleSwitch(t.cfp_id, t.object_id, self.robot, new,
                                              'fault' if self._wd_fault else 'blocked'),
                     now_s)
        self._events.append(f'leader blocked on {t.object_id}: role switch to {new}')

    def _tick_task(self, now_s: float) -> None:
        t = self._task
        if t is None:
            return
        if (t.phase == 'grasp' and self.robot in t.ready
                and now_s - t.last_ready_s >= self.params.ready_repeat_s):
            self._send_ready(t, now_s)
        if t.phase in ('approach', 'grasp', 'transport'):
            timeout = self.params.peer_timeout_s
            lost = sorted(c.robot for c in t.carriers if c.robot != self.robot and (
                now_s - t.partner_seen_s.get(c.robot, t.started_s) > timeout))
            if lost:
                self._events.append(f'lost contact with {", ".join(lost)}: '
                                    f'team for {t.object_id} breaks up')
                self._repeat(tm.BROADCAST, Reject(t.cfp_id, t.object_id, 'cancelled', None),
                             now_s)
                self._drop_task(now_s)
                return
        self._update_task(now_s)
