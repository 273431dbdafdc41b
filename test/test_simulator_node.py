# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""The simulator node in-process: lockstep cmd_vel driving vs the model, determinism, services."""

import json
import math

from conftest import spin_until
import numpy as np
import pytest
import yaml

pytestmark = pytest.mark.ros

SCENARIO = {
    'name': 'node_test', 'seed': 3, 'time_limit_s': 60,
    'world': {'size_m': [8.0, 8.0],
              'obstacles': [{'id': 'pillar', 'circle': {'center': [4.5, 2.0], 'radius': 0.4}}]},
    'robots': [{'id': 'robot1', 'pose': [1.0, 2.0, 0.0]}],
    'objects': [{'id': 'bar1', 'pose': [2.0, 5.0, 0.0], 'length_m': 1.2, 'mass_kg': 4.0,
                 'carriers': 2}],
    'goal': {'position': [7.0, 7.0], 'tolerance_m': 0.5},
    'sensors': {'sonar': {'noise_std_m': 0.05}},
}


def _scenario_file(tmp_path, seed):
    data = dict(SCENARIO, seed=seed)
    path = tmp_path / f'node_test_{seed}.yaml'
    path.write_text(yaml.safe_dump(data), encoding='utf-8')
    return path


class _Driver:
    """A trivial lockstep agent: answers every joint_states with cmd_vel + joint_commands."""

    def __init__(self, node, policy):
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import JointState, LaserScan
        from std_msgs.msg import String
        self.node, self.policy = node, policy
        self.odom, self.states, self.front = [], [], None
        self.sent = []
        self.cmd = node.create_publisher(Twist, '/robot1/cmd_vel', 10)
        self.joint = node.create_publisher(JointState, '/robot1/joint_commands', 10)
        node.create_subscription(JointState, '/robot1/joint_states', self._on_js, 10)
        node.create_subscription(Odometry, '/robot1/odom', self.odom.append, 10)
        node.create_subscription(LaserScan, '/robot1/sonar', self._on_sonar, 10)
        node.create_subscription(String, '/sim/world_state',
                                 lambda m: self.states.append(m.data), 10)

    def _on_sonar(self, msg):
        self.front = msg.ranges[0]

    def _on_js(self, msg):
        from omni_mm.nodes import conversions as cv
        twist = self.policy(self.front)
        self.sent.append(twist)
        self.cmd.publish(cv.twist_msg(twist))
        self.joint.publish(cv.joint_state_msg(msg.header.stamp, ['joint_1', 'joint_2'],
                                              velocity=[0.0, 0.0]))


def _sim(ros_context, path, **extra):
    from rclpy.parameter import Parameter
    from omni_mm.nodes.simulator_node import SimulatorNode
    overrides = {'scenario': str(path), 'lockstep': True, 'real_time_factor': 0.0,
                 'world_state_rate_hz': 0.0, 'markers_rate_hz': 5.0, 'lockstep_timeout_s': 5.0}
    overrides.update(extra)
    return SimulatorNode(context=ros_context,
                         parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])


def _run(ros_context, executor, path, policy, steps):
    from rclpy.node import Node
    sim = _sim(ros_context, path)
    client = Node('driver', context=ros_context)
    driver = _Driver(client, policy)
    executor.add_node(sim)
    executor.add_node(client)
    try:
        from omni_mm.nodes import conversions as cv
        t_end = steps * sim.p.step_s - 1e-9

        def done():
            return (driver.odom and cv.to_seconds(driver.odom[-1].header.stamp) >= t_end
                    and driver.states and json.loads(driver.states[-1])['step'] >= steps)
        assert spin_until(executor, done, timeout_s=60.0)
        states = [s for s in driver.states if json.loads(s)['step'] <= steps]
        return sim, driver, states
    finally:
        executor.remove_node(sim)
        executor.remove_node(client)
        sim.destroy_node()
        client.destroy_node()


def test_lockstep_cmd_vel_drives_robot_like_the_model(ros_context, executor, tmp_path):
    from omni_mm.nodes import conversions as cv
    from omni_mm.world.scenario import load_scenario
    from omni_mm.world.world import World
    path = _scenario_file(tmp_path, 3)
    steps = 60
    sim, driver, _ = _run(ros_context, executor, path, lambda front: (0.4, 0.1, 0.2), steps)
    ws = sim.world.world_state()
    assert all(r['lockstep_timeouts'] == 0 for r in ws['robots'])
    # the same commands through the pure World, step by step
    ref = World(load_scenario(path, body_radius_m=0.3), sim.p)
    for twist in driver.sent[:steps]:
        ref.set_cmd_vel('robot1', twist)
        ref.set_joint_command('robot1', velocity=[0.0, 0.0])
        ref.step()
    odom = [m for m in driver.odom
            if abs(cv.to_seconds(m.header.stamp) - steps * sim.p.step_s) < 1e-9]
    assert odom, 'no odom at the final step'
    pose, twist = cv.odometry_to_pose_twist(odom[-1])
    np.testing.assert_allclose(pose, ref.robot('robot1').q[:3], atol=1e-9)
    np.testing.assert_allclose(twist, ref.robot('robot1').twist_body(), atol=1e-9)
    np.testing.assert_allclose(twist, [0.4, 0.1, 0.2], atol=0.02)   # the servo tracks


def _reactive(front):
    d = front if front is not None and math.isfinite(front) else 3.0
    return (min(0.5, 0.2 * d), 0.0, 0.0)


def test_node_lockstep_determinism(ros_context, executor, tmp_path):
    steps = 40
    _, _, a = _run(ros_context, executor, _scenario_file(tmp_path, 3), _reactive, steps)
    _, _, b = _run(ros_context, executor, _scenario_file(tmp_path, 3), _reactive, steps)
    _, _, c = _run(ros_context, executor, _scenario_file(tmp_path, 4), _reactive, steps)
    assert len(a) == steps + 1 and a == b
    assert [json.loads(s)['robots'] for s in a] != [json.loads(s)['robots'] for s in c]


def test_services_grasp_pause_reset_and_markers(ros_context, executor, tmp_path):
    from rclpy.node import Node
    from std_srvs.srv import SetBool, Trigger
    from visualization_msgs.msg import MarkerArray
    sim = _sim(ros_context, _scenario_file(tmp_path, 3), lockstep=False, real_time_factor=0.0)
    client = Node('client', context=ros_context)
    markers = []
    client.create_subscription(MarkerArray, '/sim/markers', markers.append, 5)
    executor.add_node(sim)
    executor.add_node(client)

    def call(srv_type, name, request):
        cli = client.create_client(srv_type, name)
        assert cli.wait_for_service(timeout_sec=5.0)
        future = cli.call_async(request)
        assert spin_until(executor, future.done, timeout_s=5.0)
        return future.result()

    assert spin_until(executor, lambda: markers and sim.world.step_count > 10, timeout_s=10.0)
    namespaces = {m.ns for m in markers[-1].markers}
    assert {'obstacles', 'objects', 'robots', 'arms', 'goal'} <= namespaces
    res = call(SetBool, '/robot1/grasp', SetBool.Request(data=True))
    assert not res.success and 'tolerance' in res.message
    assert call(Trigger, '/sim/pause', Trigger.Request()).success
    paused_at = sim.world.step_count
    spin_until(executor, lambda: False, timeout_s=0.2)
    assert sim.world.step_count == paused_at
    assert call(Trigger, '/sim/reset', Trigger.Request()).success
    assert sim.world.step_count == 0
    assert call(Trigger, '/sim/resume', Trigger.Request()).success
    assert spin_until(executor, lambda: sim.world.step_count > 5, timeout_s=5.0)
