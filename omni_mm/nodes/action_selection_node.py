# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The action_selection node: the behaviour layer of one robot.

Subscribes ``perception`` (JSON), ``assignment`` (JSON, transient local, from negotiation);
publishes ``reference`` (JSON, to impedance_control) and ``behaviour_state`` (JSON) every
``period_s``; calls the ``grasp`` service (std_srvs/SetBool) when the machine asks; announces
objects on ``/team/messages`` (``object_found``). The logic is
:class:`omni_mm.agent.behaviour.BehaviourMachine`; every parameter marked dynamic can be
changed at run time (``ros2 param set``), validated against
:class:`~omni_mm.agent.behaviour.ActionSelectionParams`.
"""

import math
import sys
import time
from typing import Any, Dict, Optional

from omni_mm import msgs
from omni_mm.agent import team_messages as tm
from omni_mm.agent.behaviour import ActionSelectionParams, Assignment, BehaviourMachine
from omni_mm.agent.perception import snapshot_from_payload
from omni_mm.agent.team_view import TeamView
from omni_mm.msgs import PayloadError
from omni_mm.msgs.echoes import SharedEchoes
from omni_mm.nodes.agent_params import declare_dataclass, on_change
from omni_mm.nodes.interfaces import ECHOES_TOPIC, latched_qos, reliable_qos, TEAM_TOPIC
from omni_mm.nodes.node_tools import AgentNodeTools, ChangeLog, robot_id_of
from omni_mm.nodes.runner import run_nodes
from rclpy.node import Node
from std_msgs.msg import String
from std_srvs.srv import SetBool

#: the first sequence number of the announcements (negotiation's own count from 1)
ANNOUNCE_SEQ_BASE = 1 << 40
#: at most one 'carry: <reason>' log line per this wall-clock period, s
CARRY_LOG_PERIOD_S = 0.5


def team_announcement(sender: str, seq: int, stamp_s: float, found: Dict[str, Any]) -> str:
    """
    Return the ``object_found`` team message text for an announcement of the machine.

    Isolated here: the envelope and body belong to the team layer's codec
    (:mod:`omni_mm.agent.team_messages`).
    :raises PayloadError: when the message violates the ``team_message`` schema
    """
    body = tm.ObjectFound(object_id=found['object_id'], pose=tuple(found['pose']),
                          grasp_points=tuple(tuple(p) for p in found['grasp_points']),
                          carriers=int(found['carriers']))
    return tm.encode(tm.TeamMessage(sender=sender, receiver=tm.BROADCAST, seq=seq,
                                    stamp_s=float(stamp_s), body=body))


class ActionSelectionNode(AgentNodeTools, Node):
    """Behaviour layer (the thesis' action module) of one robot."""

    def __init__(self, **kwargs) -> None:
        """Wire subscriptions, publishers, the grasp client and the behaviour timer."""
        super().__init__('action_selection', **kwargs)
        self.params: ActionSelectionParams = declare_dataclass(self, ActionSelectionParams)
        self.robot = robot_id_of(self, self.params.robot_id)
        self.machine = BehaviourMachine(self.params, self.robot)
        self.carry_log = ChangeLog(CARRY_LOG_PERIOD_S)   # 'carry: <reason>' lines, wall s
        on_change(self, ActionSelectionParams, lambda: self.params, self._apply)
        qos = reliable_qos(10)
        latched = latched_qos()
        self.create_subscription(String, 'perception', self._on_perception, qos)
        self.create_subscription(String, 'assignment', self._on_assignment, latched)
        self.create_subscription(String, TEAM_TOPIC, self._on_team, qos)
        self.team = TeamView(self.robot)     # claims and peers heard on TEAM_TOPIC
        self.gate = self._team_gate()        # signature, team, replay window
        self.pub_reference = self.create_publisher(String, 'reference', qos)
        self.pub_state = self.create_publisher(String, 'behaviour_state', qos)
        self.pub_team = self.create_publisher(String, TEAM_TOPIC, qos)
        self.pub_echoes = self.create_publisher(String, ECHOES_TOPIC, qos)
        self.create_subscription(String, ECHOES_TOPIC, self._on_echoes, qos)
        self.echoes_sent_s = -math.inf
        self.grasp_client = self.create_client(SetBool, 'grasp')
        self.timer = self.create_timer(self.params.period_s, self._tick)
        self.percept = None
        self.assignment: Optional[Assignment] = None
        self.dropped: Dict[str, int] = {}
        self.seq = ANNOUNCE_SEQ_BASE   # a range of its own: negotiation sends as the robot too
        self.state: Optional[Dict[str, Any]] = None
        self._pending = None

    def _apply(self, params: ActionSelectionParams) -> None:
        self.params = params
        self.machine.set_params(params)
        self.get_logger().info('parameters changed')

    def _on_perception(self, msg: String) -> None:
        percept = self._decode('perception', msg.data,
                               lambda text: snapshot_from_payload(msgs.decode('perception',
                                                                              text)))
        if percept is not None:
            self.percept = percept

    def _on_assignment(self, msg: String) -> None:
        assignment = self._decode('assignment', msg.data, lambda text: Assignment.from_payload(
            msgs.decode('assignment', text)))
        if assignment is not None:
            self.assignment = assignment

    def _on_team(self, msg: String) -> None:
        # Objects other robots work on (their heartbeats) or delivered: not approached alone;
        # where the others are: a team at work is kept off (TeamView)
        message, _ = self.gate.admit(msg.data, self._now())
        if message is None:
            return   # counted and logged by negotiation
        self.team.on_message(self._now(), message, self.machine)

    def _on_echoes(self, msg: String) -> None:
        # a partner's echoes of the object carried together (see BehaviourMachine)
        data = self._decode('shared_echoes', msg.data)
        a = self.assignment
        if data is None or data['sender'] == self.robot or a is None or \
                not a.from_partner(data['sender'], data['object_id']):
            return
        self.machine.add_shared_echoes(self._now(), data['object_id'], data['points'])

    def _share_echoes(self, now: float) -> None:
        period = self.params.carry.share_echoes_s
        if period <= 0.0 or 0.0 <= now - self.echoes_sent_s < period:
            return   # (a clock that went back, a new simulation: sent at once)
        shared = self.machine.take_shared_echoes()
        if shared is None:
            return
        self.echoes_sent_s = now
        try:
            self.pub_echoes.publish(String(data=msgs.encode('shared_echoes', SharedEchoes(
                version=1, sender=self.robot, object_id=shared[0],
                stamp_s=max(0.0, float(now)), points=tuple(tuple(p) for p in shared[1])))))
        except PayloadError as error:
            self.get_logger().error(f'invalid output payload: {error}',
                                    throttle_duration_sec=5.0)

    def _tick(self) -> None:
        if self.percept is None:
            return
        now = self._now()
        before = self.machine.state
        self.machine.claimed = self.team.claimed(now)
        decision = self.machine.step(now, self.percept, self.assignment)
        wall_s = time.monotonic()
        if self.machine.state != before:
            self.get_logger().info(f'{before} -> {self.machine.state}: {self.machine.m.reason}')
            self.carry_log.said(wall_s, self.machine.m.reason)
        elif before == 'carry':
            # how the leader leads (holds, swings, leads out, steers): a line per change, at
            # most one per CARRY_LOG_PERIOD_S, the latest one said late rather than never
            line = self.carry_log.due(wall_s, self.machine.m.reason)
            if line is not None:
                self.get_logger().info(f'carry: {line}')
        try:
            self.pub_reference.publish(String(data=msgs.encode(
                'reference', decision.reference.to_payload(now, self.machine.state))))
            self.pub_state.publish(String(data=msgs.encode('behaviour_state',
                                                           decision.state)))
        except PayloadError as error:
            self.get_logger().error(f'invalid output payload: {error}',
                                    throttle_duration_sec=5.0)
        self.state = decision.state
        self._share_echoes(now)
        if decision.grasp_request is not None:
            self._call_grasp(decision.grasp_request)
        if decision.announce is not None:
            self._announce(now, decision.announce)

    def _call_grasp(self, attach: bool) -> None:
        if self._pending is not None and not self._pending.done():
            return
        if not self.grasp_client.service_is_ready():
            self.get_logger().warning('grasp service not available', throttle_duration_sec=5.0)
            return
        future = self.grasp_client.call_async(SetBool.Request(data=attach))

        def done(fut) -> None:
            result = fut.result()
            ok = bool(result is not None and result.success)
            self.machine.on_grasp_result(self._now(), attach, ok)
            self.get_logger().info(f'grasp({attach}): {"ok" if ok else "refused"} '
                                   f'{result.message if result is not None else ""}')
        future.add_done_callback(done)
        self._pending = future

    def _announce(self, now: float, found: Dict[str, Any]) -> None:
        self.seq += 1
        try:
            text = team_announcement(self.robot, self.seq, now, found)
        except (PayloadError, KeyError, TypeError) as error:
            self.get_logger().error(f'cannot announce {found.get("object_id")}: {error}')
            return
        self.pub_team.publish(String(data=self.gate.sign(text)))
        self.get_logger().info(f'announced {found["object_id"]} on {TEAM_TOPIC}')


def main(args=None) -> int:
    """Run the action_selection node alone."""
    return run_nodes(lambda: [ActionSelectionNode()], args)


if __name__ == '__main__':
    sys.exit(main())
