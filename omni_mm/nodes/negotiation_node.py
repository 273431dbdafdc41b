# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The negotiation node: the thesis' *communication* module and the team's high level.

Subscribes ``/team/messages`` (std_msgs/String, JSON ``team_message``), ``perception`` and
``behaviour_state`` (JSON, from this robot's perception and action_selection) and
``watchdog_state`` (JSON, from this robot's watchdog) and ``e_stop`` (its renewals, one per
watchdog check: a dead man's switch, :class:`omni_mm.agent.watchdog.DeadMansSwitch`; no renewal
for ``watchdog_timeout_s`` is a fault of this robot, told to the team in its heartbeats, until
the watchdog is back); publishes ``/team/messages`` and the
``assignment`` (JSON, reliable, transient local, depth 1: a restarted action_selection gets the
last one). The protocol is :class:`omni_mm.agent.negotiation.Negotiation`; this shell converts
messages, owns the timer, the parameters (one per field of
:class:`~omni_mm.agent.negotiation_params.NegotiationParams`) and the logs. Invalid or unknown
messages are dropped, counted and logged (throttled): never fatal. Team messages are signed and
checked by :class:`omni_mm.agent.team_auth.TeamGate` (key and team from the environment,
``OMNI_MM_TEAM_KEY_FILE``, ``OMNI_MM_TEAM_ROBOTS``); its call ids carry a random run id.
"""

import dataclasses
import secrets
import sys
from typing import Dict, Optional

from omni_mm import msgs
from omni_mm.agent.negotiation import Negotiation
from omni_mm.agent.negotiation_params import NegotiationParams
from omni_mm.agent.negotiation_types import (Assignment, behaviour_from_payload,
                                             sightings_from_perception)
from omni_mm.agent.watchdog import DeadMansSwitch
from omni_mm.msgs import PayloadError
from omni_mm.nodes.agent_params import declare_params
from omni_mm.nodes.interfaces import latched_qos, reliable_qos, team_qos, TEAM_TOPIC
from omni_mm.nodes.node_tools import (AgentNodeTools, decode_behaviour, LOG_THROTTLE_S,
                                      robot_id_of)
from omni_mm.nodes.runner import run_nodes
from rclpy.node import Node
from std_msgs.msg import Bool, String


class NegotiationNode(AgentNodeTools, Node):
    """Team negotiation of one robot (see the module documentation)."""

    def __init__(self, **kwargs) -> None:
        """Declare the parameters, wire the topics and start the protocol timer."""
        super().__init__('negotiation', **kwargs)
        params = declare_params(self, NegotiationParams)
        robot = robot_id_of(self, params.robot_id)
        self.params = dataclasses.replace(params, robot_id=robot)
        self.dropped: Dict[str, int] = {}
        self.gate = self._team_gate(max_age_s=self.params.max_message_age_s)
        # call ids differ from run to run (and from a restart): a recorded done never matches
        self.core = Negotiation(self.params, now_s=self._now(), run_id=secrets.token_hex(4))
        self._published: Optional[Assignment] = None
        self.pub_team = self.create_publisher(String, TEAM_TOPIC, team_qos())
        self.pub_assignment = self.create_publisher(String, 'assignment', latched_qos())
        qos = reliable_qos(10)
        self.create_subscription(String, TEAM_TOPIC, self._on_team, team_qos())
        self.create_subscription(String, 'perception', self._on_perception, qos)
        self.create_subscription(String, 'behaviour_state', self._on_behaviour, qos)
        self.create_subscription(String, 'watchdog_state', self._on_watchdog, qos)
        self.dead_man = DeadMansSwitch(self.params.watchdog_timeout_s)
        self.watchdog_lost = False
        self._verdict = (False, False, False)   # the last watchdog_state: tripped, blocked, own
        self.create_subscription(Bool, 'e_stop', self._on_e_stop, latched_qos())
        self.create_timer(self.params.tick_period_s, self._on_tick)
        self._flush()
        self.get_logger().info(f'negotiation of {robot} on {TEAM_TOPIC}'
                               + (f', goal {self.params.goal}' if self.params.goal else ''))

    # ------------------------------------------------------------------ plumbing
    def _flush(self) -> None:
        """Publish the core's outbox and the assignment if it changed; log its events."""
        for message in self.core.take_outbox():
            try:
                self.pub_team.publish(String(data=self.gate.encode(message)))
            except PayloadError as error:  # a bug of ours: say so, keep running
                self.get_logger().error(f'cannot send {message.kind}: {error}',
                                        throttle_duration_sec=LOG_THROTTLE_S)
        for event in self.core.take_events():   # (out-of-role drops: the first of each kind)
            self.get_logger().info(event)
        assignment = self.core.assignment
        if assignment != self._published:
            try:
                text = msgs.encode('assignment', assignment.to_payload(self._now()))
            except PayloadError as error:
                self.get_logger().error(f'invalid assignment: {error}',
                                        throttle_duration_sec=LOG_THROTTLE_S)
                return
            self.pub_assignment.publish(String(data=text))
            self._published = assignment
            self.get_logger().info(
                f'assignment: phase {assignment.phase}, role {assignment.role}'
                + (f', {assignment.object_id} end {assignment.grasp_index}'
                   if assignment.object_id else ''))

    # ------------------------------------------------------------------ callbacks
    def _on_team(self, msg: String) -> None:
        message = self._admit_team(self.gate, msg.data)
        if message is None:
            return
        self.core.receive(message, self._now())
        self._flush()

    def _on_perception(self, msg: String) -> None:
        data = self._decode('perception', msg.data)
        if data is None:
            return
        sightings, pose = sightings_from_perception(data, self.params.default_carriers)
        self.core.observe(sightings, self._now(), pose=pose)
        self._flush()

    def _on_behaviour(self, msg: String) -> None:
        data = self._decode('behaviour_state', msg.data, decode_behaviour)
        if data is None:
            return
        self.core.behaviour(behaviour_from_payload(data), self._now())
        self._flush()

    def _on_watchdog(self, msg: String) -> None:
        data = self._decode('watchdog_state', msg.data)
        if data is None:
            return
        own_fault = any(not f['name'].startswith('partner/') for f in data['faults'])
        self._verdict = (bool(data['tripped']), bool(data['blocked']), own_fault)
        if self.watchdog_lost:
            return   # the switch decides until the renewals are back
        self.core.watchdog(*self._verdict[:2], self._now(), fault=own_fault)
        self._flush()

    def _on_e_stop(self, _msg: Bool) -> None:
        self.dead_man.heard(self._now() if self.get_clock().now().nanoseconds > 0 else None)

    def _check_watchdog(self, now: float) -> None:
        """Apply the dead man's switch: a lost watchdog is a fault of this robot."""
        silent = self.dead_man.silent_s(now)
        if (silent is not None) == self.watchdog_lost:
            return
        self.watchdog_lost = silent is not None
        if self.watchdog_lost:
            self.get_logger().error(f'watchdog lost: no e_stop for {silent:.3f} s: a fault of '
                                    'this robot, told to the team')
            self.core.watchdog(True, False, now, fault=True)
        else:
            self.get_logger().info('watchdog back: its verdict again')
            self.core.watchdog(*self._verdict[:2], now, fault=self._verdict[2])

    def _on_tick(self) -> None:
        now = self._now()
        self._check_watchdog(now)
        self.core.tick(now)
        self._flush()


def main(args=None) -> int:
    """Run the negotiation node alone; exit code 2 on bad parameters."""
    return run_nodes(lambda: [NegotiationNode()], args)


if __name__ == '__main__':
    sys.exit(main())
