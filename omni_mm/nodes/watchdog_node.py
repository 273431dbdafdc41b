# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The watchdog node: detects malfunctions, alerts, and blocks the robot.

Watches the streams named by ``streams`` (sensors from the simulator, outputs of the sibling
nodes; ``negotiation``: this robot's own team heartbeats) by the arrival time of their
messages, the team heartbeats of the carrying partners named in ``assignment``, and the
progress of the robot (``odom``) while ``behaviour_state`` says it is commanded to move.
Publishes ``e_stop`` (std_msgs/Bool, reliable, transient local, depth 1: a late subscriber
still gets the latched value; published at every check, so that its absence tells
impedance_control and negotiation that the watchdog is lost, their dead man's switch),
``diagnostics`` (diagnostic_msgs/DiagnosticArray) and
``watchdog_state`` (JSON, for negotiation, which tells the team); serves ``reset``
(std_srvs/Trigger), which clears the trip once no fault is active. The logic is
:class:`omni_mm.agent.watchdog.Watchdog`, timed by the node clock (``use_sim_time`` honoured).

Arrival times rather than QoS deadline/liveliness events: a subscription's requested deadline
is only compatible with a publisher that offers one, and the publishers of this graph use the
default (infinite) deadline and automatic liveliness, so such a subscription would not even
connect. Arrival times work with any publisher, and with simulated time. Team messages pass
:class:`omni_mm.agent.team_auth.TeamGate` first (signature, team, replay window).
"""

import dataclasses
import math
import sys
from typing import Dict, Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Twist, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from omni_mm import msgs
from omni_mm.agent.watchdog import Watchdog, WatchdogParams, WatchdogStatus
from omni_mm.msgs import PayloadError
from omni_mm.nodes import conversions as cv
from omni_mm.nodes import latest
from omni_mm.nodes.agent_params import declare_params
from omni_mm.nodes.cdr import CdrReader
from omni_mm.nodes.interfaces import latched_qos, team_qos, TEAM_TOPIC, watch_qos
from omni_mm.nodes.node_tools import (AgentNodeTools, decode_behaviour, LOG_THROTTLE_S,
                                      robot_id_of)
from omni_mm.nodes.runner import run_nodes
from omni_mm.params import ConfigError
from rclpy.node import Node
from sensor_msgs.msg import JointState, LaserScan
from std_msgs.msg import Bool, Float64MultiArray, String
from std_srvs.srv import Trigger

#: message type of every stream the watchdog can watch (relative names)
STREAM_TYPES = {
    'odom': Odometry, 'joint_states': JointState, 'joint_commands': JointState,
    'sonar': LaserScan, 'detections': String, 'wrist_wrench': WrenchStamped,
    'perception': String, 'behaviour_state': String, 'reference': String,
    'obstacle_force': Vector3Stamped, 'cmd_vel': Twist, 'impedance': Float64MultiArray,
    'negotiation': String,
}
#: streams heard from another subscription: odom and behaviour_state (decoded too), and
#: negotiation = this robot's own heartbeats on the team topic
OWN_SUBSCRIPTION = ('odom', 'behaviour_state', 'negotiation')
#: behaviour states in which the robot is expected to make progress
MOVING_STATES = ('fix_target', 'search', 'approach', 'carry')
LEVELS = {0: DiagnosticStatus.OK, 1: DiagnosticStatus.WARN, 2: DiagnosticStatus.ERROR}


class WatchdogNode(AgentNodeTools, Node):
    """Malfunction detector of one robot (see the module documentation)."""

    def __init__(self, **kwargs) -> None:
        """Declare the parameters, watch the streams, start the check timer."""
        super().__init__('watchdog', **kwargs)
        params = declare_params(self, WatchdogParams)
        unknown = [s for s in params.streams if s not in STREAM_TYPES]
        if unknown:
            raise ConfigError(f'streams: cannot watch {unknown} (known: '
                              f'{", ".join(sorted(STREAM_TYPES))})')
        self.robot = robot_id_of(self, params.robot_id)
        self.params = dataclasses.replace(params, robot_id=self.robot)
        self.core = Watchdog(self.params, now_s=self._now())
        self.dropped: Dict[str, int] = {}
        self.gate = self._team_gate()
        self._last_status: Optional[WatchdogStatus] = None
        self._next_status_s = -math.inf
        self.pub_e_stop = self.create_publisher(Bool, 'e_stop', latched_qos())
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, 'diagnostics', 10)
        self.pub_state = self.create_publisher(String, 'watchdog_state', 10)
        watch = watch_qos()
        for stream in self.params.streams:
            if stream in OWN_SUBSCRIPTION:
                continue  # below: decoded (progress check) or from the team topic
            self.create_subscription(STREAM_TYPES[stream], stream, self._heard_cb(stream),
                                     watch, raw=True)
        # odom comes every simulator step: heard on arrival, its position decoded per check
        reader = CdrReader(Odometry, cv.STAMP_FIELDS + cv.ODOM_FIELDS)
        self.raw_odom = latest.attach(self, Odometry, 'odom', watch, self._heard_odom,
                                      decode=lambda data: cv.odom_in(reader.read(data)))
        self.create_subscription(String, 'behaviour_state', self._on_behaviour, watch)
        self.create_subscription(String, 'assignment', self._on_assignment, latched_qos())
        self.create_subscription(String, TEAM_TOPIC, self._on_team, team_qos())
        self.create_service(Trigger, 'reset', self._on_reset)
        self.create_timer(self.params.check_period_s, self._on_check)
        self._e_stop = False
        self._partners: Optional[tuple] = None
        self._odom_heard_s = -math.inf
        self.get_logger().info(
            f'watching {", ".join(self.params.streams) or "no stream"} of {self.robot}; '
            f'worst detection latency {self.params.worst_latency_s:.3f} s')

    # ------------------------------------------------------------------ inputs
    def _started(self) -> bool:
        """
        Return whether the node clock runs (simulated time heard).

        A watchdog started (or respawned) mid-mission hears messages before its first /clock:
        stamped 0, they would look silent for the whole mission at the first check.
        """
        return self.get_clock().now().nanoseconds > 0

    def _heard_cb(self, stream: str):
        def callback(_msg) -> None:
            if self._started():
                self.core.heard(stream, self._now())
        return callback

    def _heard_odom(self) -> None:
        if not self._started():
            return
        self._odom_heard_s = self._now()
        self.core.heard('odom', self._odom_heard_s)

    def _take_odom(self) -> None:
        try:
            msg = self.raw_odom.take()
        except ValueError as error:
            self._drop('odom', error)
            return
        if msg is None:
            return
        if math.isfinite(msg.x) and math.isfinite(msg.y):
            self.core.odom(msg.x, msg.y, self._odom_heard_s)

    def _on_behaviour(self, msg: String) -> None:
        if not self._started():
            return
        now = self._now()
        self.core.heard('behaviour_state', now)
        data = self._decode('behaviour_state', msg.data, decode_behaviour)
        if data is None:
            return
        # a robot at its target (a carrying leader arriving) stops legitimately
        moving = data.get('state') in MOVING_STATES and data.get('mode', 'kinematic') != \
            'idle' and not data.get('at_target', False)
        self.core.commanded(moving, now)

    def _on_assignment(self, msg: String) -> None:
        data = self._decode('assignment', msg.data)
        if data is None:
            return
        carrying = data['phase'] in ('grasp', 'transport')
        partners = tuple(data['partners']) if carrying else ()
        if self._started():
            self.core.set_partners(partners, self._now())
        else:
            self._partners = partners

    def _on_team(self, msg: String) -> None:
        message = self._admit_team(self.gate, msg.data)
        if message is None:
            return
        if not self._started():
            return
        if message.sender == self.robot:
            if message.kind == 'heartbeat':   # this robot's negotiation is alive
                self.core.heard('negotiation', self._now())
            return
        fault = False
        if message.kind == 'heartbeat':
            fault = message.body.fault
        elif message.kind == 'blocked':
            fault = message.body.reason == 'fault' and message.body.blocked
        else:
            return
        if not self.core.partner_heartbeat(message.sender, fault, self._now(),
                                           stamp_s=message.stamp_s):
            self._drop('team message (stale heartbeat)',
                       ValueError(f'{message.kind} of {message.sender} stamped '
                                  f'{message.stamp_s:.3f} s'))

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        ok, text = self.core.reset(self._now())
        response.success, response.message = ok, text
        self.get_logger().info(f'reset requested: {text}')
        self._on_check()
        return response

    # ------------------------------------------------------------------ verdict
    def _on_check(self) -> None:
        if not self._started():
            return
        if self._partners is not None:   # the latched assignment came before the clock
            self.core.set_partners(self._partners, self._now())
            self._partners = None
        self._take_odom()
        now = self._now()
        status = self.core.check(now)
        last = self._last_status
        changed = last is None or (status.tripped, status.blocked, status.faults) != (
            last.tripped, last.blocked, last.faults)
        # renewed at every check: the heartbeat of the dead man's switches that watch this node
        self.pub_e_stop.publish(Bool(data=status.tripped))
        if status.tripped != self._e_stop:
            self._e_stop = status.tripped
            if status.tripped:
                self.get_logger().error('e-stop tripped: ' + '; '.join(
                    f'{f.name}: {f.reason}' for f in status.trip_causes))
            else:
                self.get_logger().info('e-stop cleared')
        if last is not None and status.blocked != last.blocked:
            self.get_logger().warning('robot blocked: no progress while commanded'
                                      if status.blocked else 'robot progressing again')
        self._last_status = status
        if changed or now >= self._next_status_s:
            self._next_status_s = now + self.params.status_period_s
            self._publish_status(status, now)

    def _publish_status(self, status: WatchdogStatus, now: float) -> None:
        try:
            self.pub_state.publish(String(data=msgs.encode(
                'watchdog_state', status.to_dict(self.robot))))
        except PayloadError as error:
            self.get_logger().error(f'invalid watchdog_state: {error}',
                                    throttle_duration_sec=LOG_THROTTLE_S)
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        for name, level, message in self.core.report(now):
            array.status.append(DiagnosticStatus(
                level=LEVELS[level], name=f'{self.robot}/watchdog/{name}', message=message,
                hardware_id=self.robot,
                values=[KeyValue(key='trips', value=str(self.core.trips))]))
        self.pub_diagnostics.publish(array)


def main(args=None) -> int:
    """Run the watchdog node alone; exit code 2 on bad parameters."""
    return run_nodes(lambda: [WatchdogNode()], args)


if __name__ == '__main__':
    sys.exit(main())
