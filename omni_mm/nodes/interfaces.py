# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The topic names and QoS profiles of the node graph (the only place they are written).

Absolute names are shared by every robot (the team, the simulator); the per-robot streams
(``odom``, ``joint_states``, ``reference`` ...) are relative names resolved in the robot's
namespace and listed in docs/interfaces.md. Every node takes its profiles from here, so a
publisher and its subscribers cannot drift apart.
"""

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

# ------------------------------------------------------------------------ topic names
#: the team's messages (negotiation, announcements, role switches): every robot, one topic
TEAM_TOPIC = '/team/messages'
#: carriers' own sonar echoes, shared with their partners (``shared_echoes`` payloads)
ECHOES_TOPIC = '/team/echoes'
#: the lockstep participants' reports to the simulator
LOCKSTEP_TOPIC = '/sim/lockstep'
#: simulated time
CLOCK_TOPIC = '/clock'
#: the simulator's world state (``world_state`` payloads)
WORLD_STATE_TOPIC = '/sim/world_state'
#: the simulator's visualisation markers
MARKERS_TOPIC = '/sim/markers'


# ----------------------------------------------------------------------- QoS profiles
def reliable_qos(depth: int) -> QoSProfile:
    """Return a reliable, volatile profile keeping ``depth`` messages: every data stream."""
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def team_qos() -> QoSProfile:
    """Return the QoS of ``/team/messages``: reliable, volatile, depth 50."""
    return reliable_qos(50)


def latched_qos() -> QoSProfile:
    """Return the QoS of state topics (``assignment``, ``e_stop``, ...): the last one kept."""
    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def watch_qos() -> QoSProfile:
    """Return the watchdog's profile: best effort, depth 1 (it only needs arrival times)."""
    return QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


#: a participant's last report is kept for a simulator that joins late
LOCKSTEP_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: the simulator's reader: one history for every participant's reports, so deep enough for
#: all of them to report in the same round
LOCKSTEP_READER_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: as rclpy's own TimeSource subscribes
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
