# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Agent nodes without launch: each alone with a fake peer, then the three with the simulator."""

import json
import math

from builtin_interfaces.msg import Time
from conftest import spin_until
from geometry_msgs.msg import Twist, Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
from omni_mm import msgs
from omni_mm.agent.perception import Joints, Odom, perceive, PerceptionParams, ReactionStore
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState, LaserScan
from std_msgs.msg import Bool, Float64MultiArray, String

pytestmark = pytest.mark.ros

NS = '/robot1'
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _stamp(t: float) -> Time:
    return Time(sec=int(t), nanosec=int(round((t - int(t)) * 1e9)))


def _odom(t: float, x=1.0, y=1.0) -> Odometry:
    msg = Odometry()
    msg.header.stamp = _stamp(t)
    msg.header.frame_id = 'map'
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation.w = 1.0
    return msg


def _joints(t: float) -> JointState:
    msg = JointState()
    msg.header.stamp = _stamp(t)
    msg.name = ['axle_1', 'axle_2', 'axle_3', 'joint_1', 'joint_2']
    msg.position = [0.0, 0.0, 0.0, -0.5, 1.2]
    msg.velocity = [0.0] * 5
    return msg


class Collect:
    """Keep every message received on a topic."""

    def __init__(self, node, cls, topic, qos=10):
        self.msgs = []
        node.create_subscription(cls, topic, self.msgs.append, qos)


class FakeSimulator:
    """
    The peer of one impedance_control node: the simulator's and the watchdog's topics.

    Publishes ``odom``, ``joint_states``, ``reference`` and the latched ``e_stop``; keeps the
    node's ``cmd_vel`` and ``joint_commands``. Both nodes are on ``executor``, and the topics
    are matched both ways before the constructor returns.
    """

    def __init__(self, ros_context, executor, node, name='fake_sim'):
        self.node = Node(name, context=ros_context)
        executor.add_node(node)
        executor.add_node(self.node)
        self.twists = Collect(self.node, Twist, f'{NS}/cmd_vel')
        self.cmds = Collect(self.node, JointState, f'{NS}/joint_commands')
        self.pub_odom = self.node.create_publisher(Odometry, f'{NS}/odom', 10)
        self.pub_js = self.node.create_publisher(JointState, f'{NS}/joint_states', 10)
        self.pub_ref = self.node.create_publisher(String, f'{NS}/reference', 10)
        self.pub_stop = self.node.create_publisher(Bool, f'{NS}/e_stop', LATCHED)
        assert spin_until(executor, lambda: self.pub_js.get_subscription_count() > 0
                          and self.node.count_publishers(f'{NS}/cmd_vel') > 0
                          and self.node.count_publishers(f'{NS}/joint_commands') > 0, 10.0)

    def publish_state(self, t: float) -> None:
        """Publish odometry and joint states stamped ``t`` (the node answers each pair once)."""
        self.pub_odom.publish(_odom(t))
        self.pub_js.publish(_joints(t))


def test_impedance_control_holds_still_when_its_watchdog_goes_silent(ros_context, executor):
    # the dead man's switch: e_stop is renewed at every watchdog check; once heard, no renewal
    # for watchdog_timeout_s holds the robot still until the renewals come back
    from omni_mm.nodes.impedance_control_node import ImpedanceControlNode
    # (wall time here: a budget generous against a busy host, waited out in full below)
    budget_s = 1.0
    node = ImpedanceControlNode(context=ros_context, namespace=NS, parameter_overrides=[
        Parameter('watchdog_timeout_s', value=budget_s)])
    sim = FakeSimulator(ros_context, executor, node, 'fake_watchdog')
    twists = sim.twists
    ee = node.model.end_effector([1.0, 1.0, 0.0, -0.5, 1.2])
    steps = iter(10.0 + 0.02 * k for k in range(100))

    def step(renew: bool):
        if renew:
            sim.pub_stop.publish(Bool(data=False))
            assert spin_until(executor, lambda: node.dead_man.armed, 5.0)
            spin_until(executor, lambda: False, 0.05)
        now = node.get_clock().now().nanoseconds * 1e-9
        sim.pub_ref.publish(String(data=msgs.encode('reference', {
            'version': 1, 'stamp_s': now, 'mode': 'kinematic',
            'x_d': [float(ee[0]) + 0.2, float(ee[1])], 'xd_d': [0.2, 0.0],
            'xdd_d': [0.0, 0.0]})))
        assert spin_until(executor, lambda: node.reference is not None
                          and node.reference.stamp_s == now, 5.0)
        n = len(twists.msgs)
        sim.publish_state(next(steps))
        assert spin_until(executor, lambda: len(twists.msgs) == n + 1, 5.0)
        return twists.msgs[-1].linear.x, node.mode

    assert step(renew=False)[0] > 0.0        # no watchdog heard yet: not held
    assert step(renew=True)[0] > 0.0         # renewed: moving
    spin_until(executor, lambda: False, 1.5 * budget_s)  # over the budget: no renewal
    assert step(renew=False) == (0.0, 'stop')
    assert node.dead_man.lapses == 1
    assert step(renew=True)[0] > 0.0         # the watchdog is back: moving again


def test_impedance_control_answers_each_step_once_and_obeys_e_stop(ros_context, executor):
    from omni_mm.nodes.impedance_control_node import ImpedanceControlNode
    node = ImpedanceControlNode(context=ros_context, namespace=NS)
    sim = FakeSimulator(ros_context, executor, node)
    cmds, twists = sim.cmds, sim.twists
    now = node.get_clock().now().nanoseconds * 1e-9
    ee = node.model.end_effector([1.0, 1.0, 0.0, -0.5, 1.2])
    ref = {'version': 1, 'stamp_s': now, 'mode': 'kinematic',
           'x_d': [float(ee[0]) + 0.2, float(ee[1])], 'xd_d': [0.2, 0.0], 'xdd_d': [0.0, 0.0]}
    sim.pub_ref.publish(String(data=msgs.encode('reference', ref)))
    assert spin_until(executor, lambda: node.reference is not None, 5.0)
    for k, t in enumerate((10.0, 10.02, 10.04)):
        sim.publish_state(t)
        assert spin_until(executor, lambda: len(cmds.msgs) == k + 1
                          and len(twists.msgs) == k + 1, 5.0)
    spin_until(executor, lambda: False, 0.2)
    assert [m.header.stamp.nanosec for m in cmds.msgs] == [0, 20000000, 40000000]
    assert len(twists.msgs) == 3
    assert twists.msgs[-1].linear.x > 0.0     # moving toward the reference ahead
    assert list(cmds.msgs[-1].name) == ['joint_1', 'joint_2']
    # e-stop (latched): zero commands while it is set
    sim.pub_stop.publish(Bool(data=True))
    assert spin_until(executor, lambda: node.e_stop, 5.0)
    sim.publish_state(10.06)
    assert spin_until(executor, lambda: len(cmds.msgs) == 4 and len(twists.msgs) == 4, 5.0)
    assert twists.msgs[-1].linear.x == 0.0 and list(cmds.msgs[-1].velocity) == [0.0, 0.0]
    # a malformed echo damper (not a 2x2 matrix, NaN, feeding energy in) is dropped, counted
    # and named; the node keeps answering with the last good one
    sim.pub_stop.publish(Bool(data=False))
    assert spin_until(executor, lambda: not node.e_stop, 5.0)
    pub_damping = sim.node.create_publisher(Float64MultiArray, f'{NS}/obstacle_damping', 10)
    assert spin_until(executor, lambda: pub_damping.get_subscription_count() > 0, 5.0)
    for data in ([1.0, 0.0, 0.0], [math.nan, 0.0, 0.0, 1.0], [-5.0, 0.0, 0.0, 1.0],
                 [25.0, 0.0, 0.0, 0.0]):
        pub_damping.publish(Float64MultiArray(data=data))
    assert spin_until(executor, lambda: node.dropped.get('obstacle_damping', 0) == 3
                      and node.echo_damping[0][0, 0] == 25.0, 5.0)
    sim.publish_state(10.08)
    assert spin_until(executor, lambda: len(cmds.msgs) == 5, 5.0)
    # run-time parameters are validated
    bad = node.set_parameters([Parameter('control.impedance.mass_kg', value=-1.0)])[0]
    assert not bad.successful and 'control.impedance.mass_kg' in bad.reason
    good = node.set_parameters([Parameter('control.impedance.stiffness_n_per_m', value=60.0)])[0]
    assert good.successful and node.params.control.impedance.stiffness_n_per_m == 60.0
    assert node.controller.params.impedance.stiffness_n_per_m == 60.0    # rebuilt with it
    fixed = node.set_parameters([Parameter('control.fuzzy_enabled', value=False)])[0]
    assert fixed.successful and node.controller.params.fuzzy_enabled is False
    # the control laws' other parameters are read-only
    assert not node.set_parameters([Parameter('control.ik.kp_per_s2', value=1.0)])[0].successful


def test_perception_publishes_force_away_from_the_echo(ros_context, executor):
    from omni_mm.nodes.perception_node import PerceptionNode
    node = PerceptionNode(context=ros_context, namespace=NS, parameter_overrides=[
        Parameter('echo_damping_mode', value='filter')])
    peer = Node('fake_sim', context=ros_context)
    executor.add_node(node)
    executor.add_node(peer)
    forces = Collect(peer, Vector3Stamped, f'{NS}/obstacle_force')
    dampers = Collect(peer, Float64MultiArray, f'{NS}/obstacle_damping')
    percepts = Collect(peer, String, f'{NS}/perception')
    pubs = {name: peer.create_publisher(cls, f'{NS}/{name}', 10) for name, cls in
            (('odom', Odometry), ('joint_states', JointState), ('sonar', LaserScan))}
    assert spin_until(executor, lambda: all(p.get_subscription_count() for p in pubs.values()),
                      10.0)
    now = node.get_clock().now().nanoseconds * 1e-9
    scan = LaserScan()
    scan.header.stamp = _stamp(now)
    scan.angle_min, scan.angle_increment = 0.0, math.pi / 2
    scan.range_min, scan.range_max = 0.05, 3.0
    scan.ranges = [0.3, math.inf, math.inf, math.inf]   # an echo straight ahead (+x)

    def fresh():
        t = node.get_clock().now().nanoseconds * 1e-9
        pubs['odom'].publish(_odom(t))
        pubs['joint_states'].publish(_joints(t))
        scan.header.stamp = _stamp(t)
        pubs['sonar'].publish(scan)
        return bool(percepts.msgs) and json.loads(percepts.msgs[-1].data)['ages']['sonar'] \
            is not None and forces.msgs[-1].vector.x < 0.0
    assert spin_until(executor, fresh, 10.0)
    data = msgs.decode_dict('perception', percepts.msgs[-1].data)
    assert data['robot'] == 'robot1' and data['ok']
    assert abs(forces.msgs[-1].vector.y) < 1e-9 and forces.msgs[-1].header.frame_id == 'map'
    assert data['closest_range_m'] == pytest.approx(0.3)
    # the echo damper along the echo's axis (x), for the impedance filter, N s/m (mode filter)
    assert spin_until(executor, lambda: bool(dampers.msgs), 5.0)
    c = node.params.echo_damping_ns_per_m
    np.testing.assert_allclose(list(dampers.msgs[-1].data), [c, 0.0, 0.0, 0.0], atol=1e-9)
    assert [d.size for d in dampers.msgs[-1].layout.dim] == [2, 2]


def _percept_payload(t: float):
    store = ReactionStore(PerceptionParams())
    store.update('odom', t, Odom(stamp_s=t, x=1.0, y=1.0, yaw=0.0))
    store.update('joint_states', t, Joints(stamp_s=t, position=(0.0, 1.0), velocity=(0, 0)))
    return perceive(store, t, 'robot1', None, ee_of=lambda q: (q[0] + 0.6, q[1])).to_payload()


def _action_selection_fed(ros_context, executor, peer_name, topic, qos):
    """
    Return an action_selection node (target (5, 1)), a peer node and its publisher on ``topic``.

    Both nodes are on ``executor``; the publisher is matched before this returns.
    """
    from omni_mm.nodes.action_selection_node import ActionSelectionNode
    node = ActionSelectionNode(context=ros_context, namespace=NS, parameter_overrides=[
        Parameter('goal_xy', value=[5.0, 1.0])])
    peer = Node(peer_name, context=ros_context)
    executor.add_node(node)
    executor.add_node(peer)
    pub = peer.create_publisher(String, topic, qos)
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0, 10.0)
    return node, peer, pub


def test_action_selection_fixes_a_target_and_validates_parameters(ros_context, executor):
    node, peer, pub = _action_selection_fed(ros_context, executor, 'fake_perception',
                                            f'{NS}/perception', 10)
    refs = Collect(peer, String, f'{NS}/reference')
    states = Collect(peer, String, f'{NS}/behaviour_state')

    def tick():
        pub.publish(String(data=msgs.encode(
            'perception', _percept_payload(node.get_clock().now().nanoseconds * 1e-9))))
        return len(refs.msgs) > 2 and len(states.msgs) > 2
    assert spin_until(executor, tick, 10.0)
    ref = msgs.decode_dict('reference', refs.msgs[-1].data)
    state = msgs.decode_dict('behaviour_state', states.msgs[-1].data)
    assert state['state'] == 'fix_target' and ref['mode'] == 'kinematic'
    assert ref['x_d'][0] > 1.6 - 1e-9 and ref['base_target'] == [5.0, 1.0]
    bad = node.set_parameters([Parameter('goal_xy', value=[1.0])])[0]
    assert not bad.successful and 'goal_xy' in bad.reason
    fixed = node.set_parameters([Parameter('seed', value=3)])[0]
    assert not fixed.successful      # not a run-time parameter
    good = node.set_parameters([Parameter('motion.cruise_speed_mps', value=0.3)])[0]
    assert good.successful and node.machine.params.motion.cruise_speed_mps == 0.3
    # every field is a parameter, a group's by its dotted name (ros2 param list)
    from omni_mm.agent.behaviour import ActionSelectionParams
    from omni_mm.params import leaves
    names = [name for name, _, _ in leaves(ActionSelectionParams)]
    assert 'search.lane_spacing_m' in names and 'carry.speed_mps' in names
    assert all(node.has_parameter(name) for name in names)
    desc = node.describe_parameter('search.lane_spacing_m')
    assert '[m]' in desc.description and desc.floating_point_range[0].from_value == 0.1
    lanes = node.set_parameters([Parameter('search.lane_spacing_m', value=2.0)])[0]
    assert lanes.successful and node.machine.params.search.lane_spacing_m == 2.0
    # within the descriptor's range but not the field's (0 excluded): refused, named
    age = node.set_parameters([Parameter('keep_off.age_s', value=0.0)])[0]
    assert not age.successful and 'keep_off.age_s' in age.reason
    assert node.machine.params.keep_off.age_s == ActionSelectionParams().keep_off.age_s
    assert not node.set_parameters([Parameter('map.resolution_m', value=0.1)])[0].successful


def test_action_selection_keeps_the_heartbeat_positions_of_the_others(ros_context, executor):
    from omni_mm.agent import team_messages as tm
    from omni_mm.nodes.negotiation_node import team_qos
    node, _, pub = _action_selection_fed(ros_context, executor, 'fake_team', '/team/messages',
                                         team_qos())
    seq = iter(range(1, 100))
    now = node.get_clock().now().nanoseconds * 1e-9   # stamps within the replay window

    def send(sender, position, state='transport', text=None):
        body = tm.Heartbeat('robot2/bar1/1', state, 'bar1', 'leader', False, False, position)
        pub.publish(String(data=text or tm.encode(tm.TeamMessage(
            sender=sender, receiver='*', seq=next(seq), stamp_s=now, body=body))))
    send('robot3', None)                      # no position: nothing to keep off
    send('robot1', (7.0, 7.0))                # its own heartbeat (NS is /robot1)
    send('robot4', None, text='{"kind": "heartbeat"')      # malformed: dropped
    nan = json.loads(tm.encode(tm.TeamMessage(sender='robot5', receiver='*', seq=1, stamp_s=now,
                                              body=tm.Heartbeat(None, 'idle', None, 'none',
                                                                False, False, (1.0, 1.0)))))
    nan['body']['position'] = [float('nan'), 1.0]
    send('robot5', None, text=json.dumps(nan))               # NaN: dropped
    send('robot2', (3.0, 4.0))                # last: in order on one reliable publisher
    assert spin_until(executor, lambda: 'robot2' in node.machine.peers, 5.0)
    seen = node.machine.peers['robot2']
    assert seen.xy == (3.0, 4.0) and seen.object_id == 'bar1' and seen.state == 'transport'
    assert set(node.machine.peers) == {'robot2'}


def test_three_nodes_with_the_simulator_reach_the_goal(ros_context, executor):
    from omni_mm.nodes.agent import make_nodes
    from omni_mm.nodes.simulator_node import SimulatorNode
    scenario = 'single_avoid_one_obstacle'
    sim = SimulatorNode(context=ros_context, parameter_overrides=[
        Parameter('scenario', value=scenario), Parameter('lockstep', value=True),
        Parameter('real_time_factor', value=0.0), Parameter('step_s', value=0.05),
        Parameter('physics_dt_s', value=0.005), Parameter('markers_rate_hz', value=0.0)])
    from omni_mm.mission.agent_facts import scenario_params
    from omni_mm.agent.behaviour import ActionSelectionParams
    told = scenario_params(ActionSelectionParams(), scenario)   # what the mission tells it
    nodes = make_nodes(context=ros_context, namespace=NS, parameter_overrides=[
        Parameter('use_sim_time', value=True),
        Parameter('goal_xy', value=list(told.goal_xy)),
        Parameter('goal_tolerance_m', value=told.goal_tolerance_m),
        Parameter('search_area_m', value=list(told.search_area_m))])
    for n in [sim] + nodes:
        executor.add_node(n)
    world = {}
    nodes[0].create_subscription(String, '/sim/world_state',
                                 lambda m: world.update(msgs.decode_dict('world_state', m.data)),
                                 10)
    action = nodes[1]
    assert spin_until(executor, lambda: action.machine.state == 'done', 90.0), \
        action.machine.m.reason
    spin_until(executor, lambda: world.get('stamp_s', 0) > sim.world.time_s - 0.5, 5.0)
    robot = world['robots'][0]
    goal = world['goal']
    assert robot['collisions'] == 0
    assert math.dist(robot['pose'][:2], goal['position']) <= goal['tolerance_m']
    assert world['stamp_s'] < world['time_limit_s']


def test_change_log_says_each_change_once_and_the_latest_one_late_rather_than_never():
    from omni_mm.nodes.node_tools import ChangeLog
    log = ChangeLog(0.5)
    assert log.due(0.0, 'holding') == 'holding'
    assert log.due(0.1, 'holding') is None                 # no change: nothing to say
    assert log.due(0.2, 'swinging') is None                # a change within the period waits
    assert log.due(0.3, 'leading') is None
    assert log.due(0.6, 'leading') == 'leading'            # ... and the latest is said after it
    assert log.due(5.0, 'leading') is None                 # said once
    assert log.due(5.1, 'holding') == 'holding'            # the period has long passed
    assert log.due(5.2, 'leading') is None
    assert log.due(5.4, 'holding') is None                 # changed back before it was said
    assert log.due(9.0, 'holding') is None
    log.said(10.0, 'steering')                             # said by a state-change line
    assert log.due(10.1, 'steering') is None
    assert log.due(10.2, 'holding') is None
    assert log.due(10.5, 'holding') == 'holding'
    with pytest.raises(ValueError):
        ChangeLog(float('nan'))
    with pytest.raises(ValueError):
        ChangeLog(-1.0)


def test_every_agent_node_names_its_robot_alike():
    # configured id, else the namespace's last part, else 'robot' (perception and negotiation
    # had their own copies; negotiation's gave '' at the root namespace)
    from omni_mm.nodes.node_tools import robot_id_of

    class Named:
        def __init__(self, namespace):
            self.namespace = namespace

        def get_namespace(self):
            return self.namespace

    assert robot_id_of(Named('/team/robot3'), '') == 'robot3'
    assert robot_id_of(Named('/robot1'), 'robot7') == 'robot7'
    assert robot_id_of(Named('/'), '') == 'robot'


def test_a_scenario_with_objects_gives_the_delivery_goal_and_caps_the_dock_shift():
    # the object centre may dock at most 0.8 of the scenario's goal tolerance (0.6 m) off the
    # goal, so a docked object still counts as delivered; a smaller setting is kept
    from omni_mm.agent.behaviour import ActionSelectionParams, DockParams
    from omni_mm.mission.agent_facts import scenario_params
    out = scenario_params(ActionSelectionParams(), 'three_carrier_object')
    assert out.delivery_goal_xy == (10.0, 10.0) and not out.goal_xy
    assert out.dock.shift_max_m == pytest.approx(0.48)
    kept = scenario_params(ActionSelectionParams(dock=DockParams(shift_max_m=0.2)),
                           'three_carrier_object')
    assert kept.dock.shift_max_m == pytest.approx(0.2)


def test_action_selection_drops_bad_shared_echoes_and_ignores_strangers(ros_context, executor):
    # /team/echoes: a malformed payload and one with a NaN are dropped (counted); a valid one
    # from a robot that is no partner (no transport here) changes nothing; the node goes on
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    node, _, pub = _action_selection_fed(ros_context, executor, 'fake_partner', '/team/echoes',
                                         qos)
    good = {'version': 1, 'sender': 'robot2', 'object_id': 'bar1', 'stamp_s': 1.0,
            'points': [[7.0, 1.0]]}
    nan = dict(good, points=[[float('nan'), 1.0]])
    for text in ('{"version": 1, "sender"', json.dumps(nan),
                 json.dumps(dict(good, points=[[7.0]])), json.dumps(good)):
        pub.publish(String(data=text))
    assert spin_until(executor, lambda: node.dropped.get('shared_echoes', 0) >= 3, 5.0)
    assert node.dropped['shared_echoes'] == 3
    assert node.machine.m.echo_map is None      # no transport, no perception: nothing taken


def test_the_robot_model_comes_from_read_only_nested_parameters(ros_context, tmp_path):
    # defaults: the 2-link robot; the mission's file for mixed_arms' robot1: the 3-link arm,
    # which both model-using nodes then drive (joint_3 in the commands)
    from omni_mm.mission.agent_facts import agent_parameter_file
    from omni_mm.models.params import RobotParams
    from omni_mm.nodes.impedance_control_node import ImpedanceControlNode
    from omni_mm.nodes.perception_node import PerceptionNode
    node = PerceptionNode(context=ros_context, namespace=NS)
    assert node.model.n_arm == 2
    assert tuple(node.get_parameter('robot.arm.lengths_m').value) == RobotParams().arm.lengths_m
    names = node.list_parameters([], 0).names     # what `ros2 param list` shows
    assert {'robot.arm.lengths_m', 'robot.base.wheel_radius_m', 'robot.sonar.mount_radius_m',
            'control.obstacle.influence_m', 'control.vfh.n_sectors'} <= set(names)
    desc = node.describe_parameter('robot.arm.lengths_m')
    assert desc.read_only and 'link lengths' in desc.description and '[m]' in desc.description
    node.destroy_node()
    told = agent_parameter_file(tmp_path / 'robot1.yaml', 'mixed_arms', 'robot1')
    args = ['--ros-args', '--params-file', str(told)]
    for cls in (PerceptionNode, ImpedanceControlNode):
        node = cls(context=ros_context, namespace=NS, cli_args=args)
        assert node.model.n_arm == 3, cls.__name__
        assert list(node.get_parameter('robot.arm.lengths_m').value) == [0.3, 0.25, 0.15]
        assert not node.has_parameter('robot_params_file')
        node.destroy_node()
    node = ImpedanceControlNode(context=ros_context, namespace=NS, cli_args=args)
    assert node.joint_names == ('joint_1', 'joint_2', 'joint_3')
    assert node.describe_parameter('control.ik.method').read_only
    assert not node.describe_parameter('control.fuzzy_enabled').read_only   # one name, dynamic
    assert not node.has_parameter('fuzzy_enabled') and not node.has_parameter('impedance_mass_kg')
    node.destroy_node()


def test_an_inconsistent_robot_model_is_an_error_naming_the_parameter(ros_context):
    from omni_mm.nodes.perception_node import PerceptionNode
    from omni_mm.params import ConfigError
    with pytest.raises(ConfigError, match=r'robot\.arm\.masses_kg: expected 3 values'):
        PerceptionNode(context=ros_context, namespace=NS, parameter_overrides=[
            Parameter('robot.arm.lengths_m', value=[0.3, 0.25, 0.15])])
    with pytest.raises(ConfigError, match=r'robot\.base\.mass_kg'):
        PerceptionNode(context=ros_context, namespace=NS, parameter_overrides=[
            Parameter('robot.base.mass_kg', value=-1.0)])


def test_joint_states_that_do_not_fit_the_model_are_named_and_held(ros_context, executor):
    # a 2-link model fed a 3-link robot's joints: perception keeps them out of its snapshot,
    # impedance_control answers with zero rates for the joints the robot has; no traceback
    from omni_mm.nodes.agent_params import joint_mismatch
    from omni_mm.nodes.impedance_control_node import ImpedanceControlNode
    from omni_mm.nodes.perception_node import PerceptionNode
    text = joint_mismatch(2, ['joint_1', 'joint_2', 'joint_3'])
    assert 'has 2 arm joints' in text and 'joint_states has 3' in text and 'joint_3' in text
    assert joint_mismatch(2, ['joint_2', 'joint_1']) == ''
    three = JointState(name=['axle_1', 'axle_2', 'axle_3', 'joint_1', 'joint_2', 'joint_3'],
                       position=[0.0, 0.0, 0.0, 0.0, 1.5, -1.5], velocity=[0.0] * 6)
    three.header.stamp = _stamp(10.0)
    perception = PerceptionNode(context=ros_context, namespace=NS)
    perception.raw_joints(serialize_message(three))
    perception._tick()      # the snapshot says joint_states are missing, nothing raised
    assert perception.store.latest('joint_states') is None
    assert not perception.last.ok
    perception.destroy_node()
    node = ImpedanceControlNode(context=ros_context, namespace=NS)
    sent = []
    node.pub_joints.publish = sent.append
    node._on_odom_raw(serialize_message(_odom(10.0)))
    node._on_joints_raw(serialize_message(three))
    assert len(sent) == 1 and list(sent[0].name) == ['joint_1', 'joint_2', 'joint_3']
    assert list(sent[0].velocity) == [0.0, 0.0, 0.0] and node.answered == 1
    node.destroy_node()


def test_arm_joint_state_reads_the_arm_by_name_and_takes_no_velocity_as_still():
    # the one arm-joint parser of perception and impedance_control: by name in any order,
    # the velocity zero when the message carries none (or not one per name), a missing
    # joint or positions that do not match the names an error naming what is wrong
    from omni_mm.nodes import conversions as cv
    shuffled = JointState(name=['joint_2', 'axle_1', 'joint_1'], position=[2.0, 9.0, 1.0],
                          velocity=[0.2, 9.0, 0.1])
    position, velocity = cv.arm_joint_state(shuffled, ['joint_1', 'joint_2'])
    assert position.tolist() == [1.0, 2.0] and velocity.tolist() == [0.1, 0.2]
    still = JointState(name=['joint_1', 'joint_2'], position=[1.0, 2.0], velocity=[0.5])
    assert cv.arm_joint_state(still, ['joint_1', 'joint_2'])[1].tolist() == [0.0, 0.0]
    with pytest.raises(ValueError, match="missing joint 'joint_3'"):
        cv.arm_joint_state(shuffled, ['joint_1', 'joint_3'])
    with pytest.raises(ValueError, match='position: 1 values for 2 names'):
        cv.arm_joint_state(JointState(name=['joint_1', 'joint_2'], position=[1.0]),
                           ['joint_1', 'joint_2'])
    with pytest.raises(ValueError, match='position: no values'):
        cv.arm_joint_state(JointState(name=['joint_1']), ['joint_1'])


def test_the_3_link_wrist_heading_follows_the_platform_and_yields_to_a_load():
    from omni_mm.agent.reference import with_wrist_heading
    x, xd, xdd = with_wrist_heading((1.0, 2.0), (0.1, 0.0), (0.0, 0.0), (0.5, 0.2, 0.1), 0.3,
                                    0.0)
    assert x == pytest.approx((1.0, 2.0, 0.8)) and xd[2] == 0.2 and xdd[2] == 0.1
    held, _, _ = with_wrist_heading((1.0, 2.0), (0, 0), (0, 0), None, 0.3, -1.0)
    assert held[2] == pytest.approx(-0.7)                 # no yaw reference: the yaw held
    wrapped, _, _ = with_wrist_heading((0, 0), (0, 0), (0, 0), 3.1, 0.1, 0.0,
                                       phi_now_rad=-3.1)   # 3.2 rad is -3.08 rad, 0.02 off
    assert wrapped[2] == pytest.approx(3.2 - 2.0 * math.pi)
    bounded, _, _ = with_wrist_heading((0, 0), (0, 0), (0, 0), 1.0, 0.0, 0.0,
                                       phi_now_rad=0.2, max_error_rad=0.05)
    assert bounded[2] == pytest.approx(0.25)               # pulled 0.8 rad off: 0.05 back
