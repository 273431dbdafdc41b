# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
What a robot's action selection knows of the other robots' teams, from ``/team/messages``.

The negotiation node runs the protocol; action selection only listens to it, for two things:
the objects other robots work on or have delivered (*claimed*: not approached alone, see
:attr:`~omni_mm.agent.behaviour.BehaviourMachine.claimed`), and where the others are (their
heartbeats' positions: a team at work is kept off, see
:attr:`~omni_mm.agent.behaviour.BehaviourMachine.peers`). A ``done`` counts only from a robot
whose last heartbeat worked under that call (the call in force); others are dropped and
counted (:attr:`TeamView.dropped`). The signature, membership and replay checks come before,
in the node (:class:`omni_mm.agent.team_auth.TeamGate`). Pure Python, shared by the
action_selection node and the replay of a recorded run (:mod:`omni_mm.mission.replay`), so
both read the messages the same way.
"""

from typing import Dict, Set

from omni_mm.agent.behaviour import BehaviourMachine, PeerSighting
from omni_mm.agent.team_messages import TeamMessage

#: team phases in which a robot's heartbeat claims its object
CLAIMING_STATES = ('approach', 'grasp', 'transport', 'release')
#: a claim not renewed by a heartbeat for this long lapses, s (heartbeats every 0.08 s)
CLAIM_MEMORY_S = 1.0
#: heartbeat positions kept before the silent senders are forgotten (a bound on the memory)
MAX_PEERS = 64


class TeamView:
    """The claims and the peers' positions heard on the team topic, for one robot."""

    def __init__(self, robot: str) -> None:
        """Start having heard nothing; ``robot``'s own messages are ignored."""
        self.robot = robot
        self.seen: Dict[str, float] = {}    # object id -> last claiming heartbeat heard (s)
        self.done: Set[str] = set()         # objects reported delivered
        self.calls: Dict[str, str] = {}     # sender -> the call its last heartbeat worked under
        self.dropped: Dict[str, int] = {}   # reason -> messages not taken

    def on_message(self, now: float, message: TeamMessage, machine: BehaviourMachine) -> None:
        """Take a decoded team message heard at ``now`` (s); update ``machine.peers``."""
        if message.sender == self.robot:
            return
        body = message.body
        if message.kind == 'heartbeat' and body.object_id and body.state in CLAIMING_STATES:
            self.seen[body.object_id] = now
        if message.kind == 'heartbeat':
            if body.cfp_id is not None:
                self.calls[message.sender] = body.cfp_id
            else:
                self.calls.pop(message.sender, None)
            if len(self.calls) > MAX_PEERS:
                self.calls.pop(next(iter(self.calls)))
        elif message.kind == 'done' and body.object_id not in self.done:
            if self.calls.get(message.sender) != body.cfp_id:
                self.dropped['done_not_in_force'] = self.dropped.get('done_not_in_force', 0) + 1
                return
            self.done.add(body.object_id)
        if message.kind == 'heartbeat' and body.position is not None:
            peers = machine.peers
            peers[message.sender] = PeerSighting(
                t_s=now, xy=(float(body.position[0]), float(body.position[1])),
                object_id=body.object_id, state=body.state)
            if len(peers) > MAX_PEERS:   # senders come and go: forget the long silent ones
                for rid in [r for r, s in peers.items() if now - s.t_s > CLAIM_MEMORY_S]:
                    del peers[rid]

    def claimed(self, now: float) -> frozenset:
        """Return the objects claimed at ``now``: heard worked on lately, or delivered."""
        fresh = {o for o, s in self.seen.items() if now - s <= CLAIM_MEMORY_S}
        return frozenset(fresh | self.done)
