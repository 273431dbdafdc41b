# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The mission runner's ROS node: watch the mission and, on request, record every topic.

It subscribes to ``/sim/world_state``, ``/team/messages`` and each robot's ``assignment``,
``behaviour_state``, ``impedance`` and ``e_stop``, and feeds the decoded payloads to a
:class:`omni_mm.mission.report.MissionTrace`. With the mission's key it takes only world states
the simulator signed, in time order (:class:`omni_mm.agent.team_auth.WorldStateGate`), and
team messages of the team signed with it (:class:`~omni_mm.agent.team_auth.TeamGate`): a
forged "delivered" cannot end a mission; what it drops is counted in the report (``auth``).

With a recorder it also looks for new topics every ``discovery_period_s`` and subscribes to each
one *raw* (serialized CDR, exactly as received), with a QoS compatible with its publishers,
writing every message to the MCAP file.
"""

import importlib
import os
from pathlib import Path
import time
from typing import Dict, List, Optional

from omni_mm.agent import team_auth
from omni_mm.agent.team_messages import to_wire
from omni_mm.mission.faults import FaultTimeline
from omni_mm.mission.recorder import McapRecorder, RecorderError
from omni_mm.mission.report import MissionTrace
from omni_mm.msgs import as_dict, decode_dict, PayloadError
from omni_mm.nodes.interfaces import latched_qos, reliable_qos, TEAM_TOPIC, WORLD_STATE_TOPIC
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Bool, Float64MultiArray, String
from std_srvs.srv import Trigger


def share_dirs() -> List[Path]:
    """Return the ``share`` folders of every ament prefix (where ``.msg`` files live)."""
    dirs = []
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix and (Path(prefix) / 'share').is_dir():
            dirs.append(Path(prefix) / 'share')
    try:
        import rclpy
        venv_share = Path(rclpy.__file__).resolve().parents[4] / 'share'
        if venv_share.is_dir() and venv_share not in dirs:
            dirs.append(venv_share)
    except (ImportError, IndexError):
        pass
    return dirs


def message_class(type_name: str):
    """
    Return the Python class of ``pkg/msg/Name``.

    :raises RecorderError: when the type's package is not importable
    """
    parts = type_name.split('/')
    if len(parts) != 3:
        raise RecorderError(f'not a message type name: {type_name!r}')
    try:
        return getattr(importlib.import_module(f'{parts[0]}.{parts[1]}'), parts[2])
    except (ImportError, AttributeError) as error:
        raise RecorderError(f'cannot import {type_name}: {error}') from None


class MissionMonitorNode(Node):
    """
    Watch a mission (and record it).

    :param trace: where the decoded payloads go
    :param recorder: MCAP writer, ``None`` for no recording
    :param discovery_period_s: wall time between two looks for new topics
    :param record_depth: history depth of the recording subscriptions
    :param key: the mission's team key (``None``: world states and team messages unchecked)
    """

    def __init__(self, trace: MissionTrace, *, recorder: Optional[McapRecorder] = None,
                 discovery_period_s: float = 0.5, record_depth: int = 1000,
                 key: Optional[team_auth.TeamKey] = None,
                 faults: Optional[FaultTimeline] = None, **kwargs) -> None:
        super().__init__('mission', **kwargs)
        self.trace = trace
        self.faults = faults
        self.world_gate = team_auth.WorldStateGate(key)
        # the runner's clock is the simulated time of the world states: a wide window ahead
        self.team_gate = team_auth.TeamGate(key, trace.facts.robots, max_age_s=5.0,
                                            max_ahead_s=5.0)
        trace.auth = {'authenticated': key is not None,
                      'key_id': key.key_id if key is not None else None,
                      'team_messages_dropped': self.team_gate.dropped,
                      'world_states_dropped': self.world_gate.dropped}
        self.recorder = recorder
        self.record_depth = record_depth
        self.recording = recorder is not None
        self.unrecordable: Dict[str, str] = {}
        self._raw_subs: Dict[str, object] = {}
        self.wall_last_world_state: Optional[float] = None
        reliable = reliable_qos(100)
        latched = latched_qos()
        self._world_sub = self.create_subscription(String, WORLD_STATE_TOPIC,
                                                   self._on_world_state, reliable)
        self._resume = self.create_client(Trigger, '/sim/resume')
        self.create_subscription(String, TEAM_TOPIC, self._on_team, reliable)
        for rid in trace.facts.robots:
            self.create_subscription(String, f'/{rid}/assignment',
                                     lambda m, r=rid: self._on_payload(r, 'assignment', m),
                                     reliable)
            self.create_subscription(String, f'/{rid}/behaviour_state',
                                     lambda m, r=rid: self._on_payload(r, 'behaviour_state', m),
                                     reliable)
            self.create_subscription(Float64MultiArray, f'/{rid}/impedance',
                                     lambda m, r=rid: trace.impedance(r, list(m.data)), reliable)
            self.create_subscription(Bool, f'/{rid}/e_stop',
                                     lambda m, r=rid: trace.e_stop(r, bool(m.data)), latched)
            if faults is not None:
                self.create_subscription(String, f'/{rid}/watchdog_state',
                                         lambda m, r=rid: self._on_watchdog(r, m), reliable)
        if recorder is not None:
            self.create_timer(discovery_period_s, self.discover)

    def simulator_heard(self) -> bool:
        """
        Return whether the runner hears the simulator: every subscription it needs is matched.

        The world state; when recording, every topic the simulator publishes too (the
        recording subscriptions come with discovery, :meth:`discover`).
        """
        if self._world_sub.get_publisher_count() == 0:
            return False
        if self.recorder is None or not self.recording:
            return True
        topics = [t for t, _ in self.get_topic_names_and_types()
                  if t not in self.unrecordable and any(
                      i.node_name == 'simulator' for i in self.get_publishers_info_by_topic(t))]
        return bool(topics) and all(
            t in self._raw_subs and self._raw_subs[t].get_publisher_count() > 0 for t in topics)

    def resume_simulator(self) -> bool:
        """Ask the simulator to resume (``/sim/resume``); return whether the request went out."""
        if not self._resume.service_is_ready():
            return False
        self._resume.call_async(Trigger.Request())
        return True

    def _on_world_state(self, msg: String) -> None:
        # Ground truth from the simulator at every step: signed, in time order, validated
        data, reason = self.world_gate.admit(msg.data)
        if data is None:
            if reason == 'malformed':
                self.trace.count_bad(WORLD_STATE_TOPIC)
            self.get_logger().warning(f'world state dropped: {reason}',
                                      throttle_duration_sec=5.0)
            return
        self.wall_last_world_state = time.monotonic()
        self.trace.world_state(data)
        if self.faults is not None:
            for r in data.get('robots') or ():
                if isinstance(r, dict) and isinstance(r.get('estop'), bool):
                    self.faults.world_estop(str(r.get('id')), r['estop'], self.trace.sim_time_s)

    def _on_watchdog(self, robot_id: str, msg: String) -> None:
        try:
            data = decode_dict('watchdog_state', msg.data)
        except PayloadError:
            self.trace.count_bad(f'/{robot_id}/watchdog_state')
            return
        self.faults.watchdog_state(robot_id, data)

    def _on_team(self, msg: String) -> None:
        message, reason = self.team_gate.admit(msg.data, self.trace.sim_time_s)
        if message is None:
            if reason == 'malformed':
                self.trace.count_bad(TEAM_TOPIC)
            self.get_logger().warning(f'team message dropped: {reason}',
                                      throttle_duration_sec=5.0)
            return
        self.trace.team_message(as_dict(to_wire(message)))
        if self.faults is not None:
            self.faults.team_message(message.sender, message.kind, message.body,
                                     message.stamp_s)

    def _on_payload(self, robot_id: str, kind: str, msg: String) -> None:
        try:
            data = decode_dict(kind, msg.data)
        except PayloadError as error:
            self.trace.count_bad(f'/{robot_id}/{kind}')
            self.get_logger().warning(f'bad {kind} of {robot_id}: {error}',
                                      throttle_duration_sec=5.0)
            return
        getattr(self.trace, kind)(robot_id, data)
        if kind == 'assignment' and self.faults is not None:
            self.faults.partners(robot_id, data.get('partners') or ())

    def _record_qos(self, topic: str) -> QoSProfile:
        infos = self.get_publishers_info_by_topic(topic)
        best_effort = any(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
                          for i in infos)
        latched = bool(infos) and all(
            i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
        return QoSProfile(
            depth=self.record_depth,
            reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else
            ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else
            DurabilityPolicy.VOLATILE)

    def discover(self) -> None:
        """Subscribe (raw) to every topic not yet recorded."""
        if not self.recording or self.recorder is None:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self._raw_subs or topic in self.unrecordable or not types:
                continue
            if not self.get_publishers_info_by_topic(topic):
                continue  # only subscribers so far: QoS unknown, look again later
            type_name = types[0]
            try:
                cls = message_class(type_name)
                self.recorder.add_topic(topic, type_name)
            except RecorderError as error:
                self.unrecordable[topic] = str(error)
                self.get_logger().warning(f'not recording {topic}: {error}')
                continue
            self._raw_subs[topic] = self.create_subscription(
                cls, topic, lambda data, t=topic: self._on_raw(t, data),
                self._record_qos(topic), raw=True)

    def _on_raw(self, topic: str, data: bytes) -> None:
        if self.recording and self.recorder is not None:
            self.recorder.write(topic, data, time.time_ns())

    def stop_recording(self) -> Dict[str, int]:
        """Stop writing, finish the file; return the message count per topic."""
        self.recording = False
        if self.recorder is None:
            return {}
        return self.recorder.close()
