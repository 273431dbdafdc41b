# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""The ROS graph of a running robot is clean: every name is namespaced or deliberately global."""

import os
from pathlib import Path
import signal
import subprocess
import sys

from conftest import spin_until
import pytest

PREFIX = Path(sys.prefix) / 'lib' / 'omni_mm'
GLOBAL_OK = ('/clock', '/rosout', '/parameter_events', '/team/messages', '/team/echoes')


@pytest.mark.ros
def test_simulator_and_agent_make_a_clean_namespaced_graph(executor, ros_context, ros_env,
                                                           tmp_path):
    import rclpy
    from omni_mm.mission.agent_facts import agent_parameter_file
    scenario = 'single_avoid_one_obstacle'
    told = agent_parameter_file(tmp_path / 'robot1.yaml', scenario, 'robot1')
    procs = [
        subprocess.Popen([str(PREFIX / 'simulator'), '--ros-args', '-p', f'scenario:={scenario}'],
                         env=ros_env, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT,
                         start_new_session=True),
        subprocess.Popen([str(PREFIX / 'agent'), '--ros-args', '-r', '__ns:=/robot1',
                          '-p', 'use_sim_time:=true', '--params-file', str(told)],
                         env=ros_env, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT,
                         start_new_session=True),
    ]
    node = rclpy.create_node('graph_probe', context=ros_context)
    executor.add_node(node)
    expected = {'/robot1/cmd_vel', '/robot1/joint_commands', '/robot1/odom', '/robot1/sonar',
                '/robot1/obstacle_force', '/robot1/behaviour_state', '/robot1/e_stop',
                '/sim/world_state', '/sim/markers', '/clock'}
    try:
        def topics():
            return {name for name, _ in node.get_topic_names_and_types()}
        assert spin_until(executor, lambda: expected <= topics(), timeout_s=60.0), \
            f'missing topics: {sorted(expected - topics())}'
        stray = sorted(t for t in topics() if not t.startswith(('/robot1/', '/sim/'))
                       and t not in GLOBAL_OK)
        assert not stray, f'stray global topics: {stray}'
        modules = ('perception', 'action_selection', 'impedance_control', 'watchdog',
                   'negotiation')
        wanted = {('/robot1', module) for module in modules}

        def nodes():
            return {(ns, name) for name, ns in node.get_node_names_and_namespaces()}

        def simulator_seen():
            return ('/sim', 'simulator') in nodes() or ('/', 'simulator') in nodes()
        assert spin_until(executor, lambda: wanted <= nodes() and simulator_seen(),
                          timeout_s=30.0), \
            f'missing nodes: {sorted(wanted - nodes())}, simulator seen: {simulator_seen()}'
        services = {name for name, _ in node.get_service_names_and_types()}
        stray_srv = sorted(s for s in services if not s.startswith(('/robot1/', '/sim/'))
                           and not s.startswith('/graph_probe') and not s.startswith('/simulator'))
        assert not stray_srv, f'stray global services: {stray_srv}'
    finally:
        for proc in procs:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
        for proc in procs:
            try:
                proc.wait(timeout=15.0)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
