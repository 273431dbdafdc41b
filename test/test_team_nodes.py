# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The negotiation and watchdog nodes without launch: one executor, fake peers, bounded waits.

Two negotiation nodes reach an assignment and carry an object through every phase; the watchdog
trips the latched e-stop when a fake sibling goes silent and is reset by its service once the
sibling is back; bad input is dropped and counted, never fatal.
"""

import json
import time

from conftest import spin_until
from omni_mm import msgs
from omni_mm.agent import team_messages as tm
from omni_mm.params import ConfigError
import pytest

pytestmark = pytest.mark.ros

GOAL = (10.0, 0.0)


def _perception(robot, pose, bar_center):
    cx, cy = bar_center
    return msgs.encode('perception', {
        'version': 1, 'stamp_s': 0.0, 'robot': robot, 'ok': True, 'stale': [],
        'ages': {'odom': 0.0, 'joint_states': 0.0, 'sonar': 0.0, 'detections': 0.0},
        'pose': list(pose), 'twist': [0.0, 0.0, 0.0], 'q_arm': [0.0, 0.0],
        'qd_arm': [0.0, 0.0], 'ee': [pose[0], pose[1]], 'f_obs': [0.0, 0.0],
        'closest_range_m': None, 'closest_bearing_rad': None,
        'sectors': {'count': 1, 'ranges_m': [None], 'free_range_m': 3.0},
        'objects': [{'id': 'bar1', 'pose': [cx, cy, 0.0], 'carriers': 2,
                     'grasp_points': [[cx - 0.8, cy], [cx + 0.8, cy]], 'taken': [False, False],
                     'age_s': 0.0, 'distance_m': 1.0, 'nearest_free': 0}]})


def _behaviour(robot, state, object_id=None, grasped=False, progress_ok=True):
    return json.dumps({
        'version': 1, 'stamp_s': 0.0, 'robot': robot, 'state': state, 'since_s': 0.0,
        'mode': 'kinematic', 'target': None, 'object_id': object_id, 'grasp_index': None,
        'grasped': grasped, 'at_target': state == 'at_end', 'progress_ok': progress_ok,
        'reason': 'test'})


class _Peer:
    """A fake robot around a negotiation node: publishes perception and behaviour_state."""

    def __init__(self, node, robot):
        from std_msgs.msg import String
        from omni_mm.nodes.negotiation_node import latched_qos
        self.robot = robot
        self.assignment = None
        self.pub_perception = node.create_publisher(String, f'/{robot}/perception', 10)
        self.pub_behaviour = node.create_publisher(String, f'/{robot}/behaviour_state', 10)
        node.create_subscription(String, f'/{robot}/assignment', self._on_assignment,
                                 latched_qos())

    def _on_assignment(self, msg):
        self.assignment = msgs.decode_dict('assignment', msg.data)

    def publish(self, pose, bar_center, state, grasped=False):
        from std_msgs.msg import String
        self.pub_perception.publish(String(data=_perception(self.robot, pose, bar_center)))
        self.pub_behaviour.publish(String(data=_behaviour(
            self.robot, state, 'bar1' if state != 'search' else None, grasped)))


def _negotiation(ros_context, robot, **params):
    from rclpy.parameter import Parameter
    from omni_mm.nodes.negotiation_node import NegotiationNode
    overrides = [Parameter('goal_xy', value=list(GOAL)), Parameter('goal_set', value=True)]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return NegotiationNode(context=ros_context, namespace=f'/{robot}',
                           parameter_overrides=overrides)


def test_two_negotiation_nodes_carry_an_object_through_every_phase(ros_context, executor):
    from rclpy.node import Node
    from std_msgs.msg import String
    nodes = [_negotiation(ros_context, 'robot1'), _negotiation(ros_context, 'robot2')]
    fake = Node('fake_robots', context=ros_context)
    kinds = set()
    fake.create_subscription(String, '/team/messages',
                             lambda m: kinds.add(tm.decode(m.data).kind), 50)
    peers = {'robot1': _Peer(fake, 'robot1'), 'robot2': _Peer(fake, 'robot2')}
    for node in nodes + [fake]:
        executor.add_node(node)
    poses = {'robot1': (0.0, 1.5, 0.0), 'robot2': (2.0, -1.5, 0.0)}
    bar = [1.0, 0.0]
    states = {'robot1': ('search', False), 'robot2': ('search', False)}

    def feed():
        for robot, peer in peers.items():
            peer.publish(poses[robot], bar, *states[robot])

    fake.create_timer(0.05, feed)

    def phases(*wanted):
        return all(p.assignment is not None and p.assignment['phase'] in wanted
                   for p in peers.values())

    assert spin_until(executor, lambda: phases('approach'), 15.0), [
        p.assignment for p in peers.values()]
    a1, a2 = peers['robot1'].assignment, peers['robot2'].assignment
    assert {a1['grasp_index'], a2['grasp_index']} == {0, 1}
    assert {a1['role'], a2['role']} == {'leader', 'follower'}
    assert a1['partners'] == ['robot2'] and a2['partners'] == ['robot1']
    assert a1['goal'] == list(GOAL) and a1['object_id'] == 'bar1'
    states.update(robot1=('at_end', False), robot2=('at_end', False))
    assert spin_until(executor, lambda: phases('grasp'), 5.0)
    states.update(robot1=('grasp', True), robot2=('grasp', True))
    assert spin_until(executor, lambda: phases('transport'), 5.0)
    bar[:] = [GOAL[0] - 0.2, GOAL[1]]  # the leader brought it to the goal
    assert spin_until(executor, lambda: phases('release'), 5.0)
    states.update(robot1=('release', False), robot2=('release', False))
    assert spin_until(executor, lambda: phases('idle'), 5.0)
    assert peers['robot1'].assignment['role'] == 'none'
    assert {'object_found', 'call_for_proposals', 'bid', 'award', 'accept', 'ready',
            'start_transport', 'done', 'heartbeat'} <= kinds
    assert all(sum(n.dropped.values()) == 0 for n in nodes)


def test_bad_input_is_dropped_counted_and_not_fatal(ros_context, executor):
    from rclpy.node import Node
    from std_msgs.msg import String
    node = _negotiation(ros_context, 'robot1')
    fake = Node('fake', context=ros_context)
    team = fake.create_publisher(String, '/team/messages', 50)
    behaviour = fake.create_publisher(String, '/robot1/behaviour_state', 10)
    perception = fake.create_publisher(String, '/robot1/perception', 10)
    heartbeats = []
    fake.create_subscription(String, '/team/messages', lambda m: heartbeats.append(m.data), 50)
    executor.add_node(node)
    executor.add_node(fake)
    bad = ['not json', json.dumps({'version': 1, 'kind': 'gossip', 'sender': 'x',
                                   'receiver': '*', 'seq': 1, 'stamp_s': 0.0, 'body': {}}),
           json.dumps({'version': 9})]

    def sent_all():
        for text in bad:
            team.publish(String(data=text))
        behaviour.publish(String(data='{"state": 3}'))
        perception.publish(String(data='[]'))
        return (node.dropped.get('team message', 0) >= 3
                and node.dropped.get('behaviour_state', 0) >= 1
                and node.dropped.get('perception', 0) >= 1)

    assert spin_until(executor, sent_all, 10.0), node.dropped
    count = len(heartbeats)
    assert spin_until(executor, lambda: len(heartbeats) > count + 2, 5.0)  # still alive


def test_invalid_parameters_fail_at_start_naming_the_parameter(ros_context):
    with pytest.raises(ConfigError, match='bid_window_s'):
        _negotiation(ros_context, 'robot1', bid_window_s=0.0)
    from rclpy.parameter import Parameter
    from omni_mm.nodes.watchdog_node import WatchdogNode
    with pytest.raises(ConfigError, match='streams'):
        WatchdogNode(context=ros_context, namespace='/robot1', parameter_overrides=[
            Parameter('streams', value=['teleport']),
            Parameter('stream_timeouts_s', value=[0.2])])


def _changes(e_stop, renewals, msg):
    """Keep the changes of the e-stop in ``e_stop``, every message in ``renewals``."""
    renewals.append(msg.data)
    if not e_stop or e_stop[-1] != msg.data:
        e_stop.append(msg.data)


def test_watchdog_trips_on_a_silent_sibling_and_resets_by_service(ros_context, executor):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from std_msgs.msg import Bool, String
    from std_srvs.srv import Trigger
    from omni_mm.nodes.negotiation_node import latched_qos
    from omni_mm.nodes.watchdog_node import WatchdogNode
    watchdog = WatchdogNode(context=ros_context, namespace='/robot1', parameter_overrides=[
        Parameter('streams', value=['perception']), Parameter('auto_reset_s', value=0.0),
        Parameter('stream_timeouts_s', value=[0.2])])
    fake = Node('sibling', context=ros_context)
    pub = fake.create_publisher(String, '/robot1/perception', 10)
    e_stop = []
    errors = []
    renewals = []
    fake.create_subscription(Bool, '/robot1/e_stop', lambda m: _changes(e_stop, renewals, m),
                             latched_qos())
    fake.create_subscription(DiagnosticArray, '/robot1/diagnostics', lambda m: errors.extend(
        s.name for s in m.status if s.level == DiagnosticStatus.ERROR), 10)
    alive = [True]
    fake.create_timer(0.02, lambda: alive[0] and pub.publish(String(data='{}')))
    client = fake.create_client(Trigger, '/robot1/reset')
    executor.add_node(watchdog)
    executor.add_node(fake)
    assert spin_until(executor, lambda: e_stop == [False] and client.service_is_ready(), 10.0)
    spin_until(executor, lambda: False, 1.0)
    assert e_stop == [False]
    # renewed at every check (0.05 s): what the dead man's switches of its robot watch
    assert len(renewals) >= 10
    alive[0] = False
    silent_at = time.monotonic()
    assert spin_until(executor, lambda: e_stop[-1] is True, 5.0)
    latency_s = time.monotonic() - silent_at
    print(f'e-stop latency (wall): {latency_s:.3f} s')  # bound 0.25 s + executor margin
    assert spin_until(executor, lambda: 'robot1/watchdog/stream/perception' in errors, 2.0)

    def call():
        future = client.call_async(Trigger.Request())
        assert spin_until(executor, future.done, 5.0)
        return future.result()

    result = call()
    assert not result.success and 'perception' in result.message
    assert e_stop[-1] is True  # latched: the cause is still there
    alive[0] = True
    spin_until(executor, lambda: False, 0.5)
    assert e_stop[-1] is True  # the sibling is back, but a trip stays until reset
    result = call()
    assert result.success
    assert spin_until(executor, lambda: e_stop[-1] is False, 2.0)
    assert watchdog.core.trips == 1


def test_watchdog_trips_on_a_lost_carrying_partner(ros_context, executor):
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from std_msgs.msg import Bool, String
    from omni_mm.nodes.negotiation_node import latched_qos
    from omni_mm.nodes.watchdog_node import WatchdogNode
    watchdog = WatchdogNode(context=ros_context, namespace='/robot1', parameter_overrides=[
        Parameter('streams', value=['perception']),
        Parameter('stream_timeouts_s', value=[0.2])])
    fake = Node('partner', context=ros_context)
    team = fake.create_publisher(String, '/team/messages', 50)
    assignment = fake.create_publisher(String, '/robot1/assignment', latched_qos())
    e_stop = []
    renewals = []
    fake.create_subscription(Bool, '/robot1/e_stop', lambda m: _changes(e_stop, renewals, m),
                             latched_qos())
    seq = [0]
    alive = [True]

    def beat():
        if alive[0]:
            seq[0] += 1
            team.publish(String(data=tm.encode(tm.TeamMessage(   # stamped now: fresh
                'robot2', '*', seq[0], fake.get_clock().now().nanoseconds * 1e-9,
                tm.Heartbeat('c', 'transport', 'bar1', 'leader', False, False)))))
    fake.create_timer(0.05, beat)
    executor.add_node(watchdog)
    executor.add_node(fake)
    assignment.publish(String(data=msgs.encode('assignment', {
        'version': 1, 'stamp_s': 0.0, 'robot': 'robot1', 'object_id': 'bar1',
        'grasp_index': 0, 'grasp_point': [0.0, 0.0], 'role': 'follower', 'leader': 'robot2',
        'partners': ['robot2'], 'goal': None, 'phase': 'transport'})))
    assert spin_until(executor, lambda: e_stop == [False], 5.0)
    spin_until(executor, lambda: False, 1.0)
    assert e_stop == [False]
    alive[0] = False
    assert spin_until(executor, lambda: e_stop[-1] is True, 5.0)


def test_the_goal_comes_from_the_parameters_the_mission_writes(ros_context, tmp_path):
    # the mission's parameter file for robot1 of carry_bar_2robots: negotiation's goal and
    # tolerance are the scenario's, read from its own parameters only
    from rclpy.parameter import Parameter
    from omni_mm.mission.agent_facts import agent_parameter_file
    from omni_mm.nodes.negotiation_node import NegotiationNode
    from omni_mm.world.scenario import load_scenario
    path = agent_parameter_file(tmp_path / 'robot1.yaml', 'carry_bar_2robots', 'robot1')
    node = NegotiationNode(context=ros_context, namespace='/robot1',
                           cli_args=['--ros-args', '--params-file', str(path)])
    goal = load_scenario('carry_bar_2robots').goal
    assert node.params.goal == tuple(goal.position)
    assert node.params.goal_tolerance_m == goal.tolerance_m and node.params.robot_id == 'robot1'
    assert not node.has_parameter('scenario')
    node.destroy_node()
    with pytest.raises(ConfigError, match='goal_tolerance_m'):
        NegotiationNode(context=ros_context, namespace='/robot1', parameter_overrides=[
            Parameter('goal_tolerance_m', value=-1.0)])
