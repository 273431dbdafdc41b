# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Single-robot scenarios end to end: the simulator and the agent's nodes as real processes over DDS.

The executables are started the way ``ros2 run omni_mm <exe>`` resolves them (the package
prefix's ``lib/omni_mm/``), one process per node and without the mission runner; the outcome is
read from ``/sim/world_state``. The composed ``agent`` runs the same scenarios through
``mission`` in ``test_scenarios_e2e.py``. Lockstep with
``real_time_factor 0`` makes the runs as fast as the graph allows.
"""

import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from conftest import spin_until
from omni_mm import msgs
from omni_mm.agent import team_messages
import pytest
from std_msgs.msg import String

pytestmark = [pytest.mark.ros, pytest.mark.e2e]

SIM_ARGS = ['-p', 'lockstep:=true', '-p', 'real_time_factor:=0.0', '-p', 'step_s:=0.05',
            '-p', 'physics_dt_s:=0.005', '-p', 'markers_rate_hz:=0.0']


def _exe(name: str) -> str:
    """Return the executable as ``ros2 run`` finds it (the venv prefix when not sourced)."""
    from ament_index_python.packages import get_package_prefix
    try:
        prefix = Path(get_package_prefix('omni_mm'))
    except (OSError, LookupError, ValueError):
        prefix = Path(sys.prefix)
    return str(prefix / 'lib' / 'omni_mm' / name)


def _start(env, exe: str, *ros_args: str) -> subprocess.Popen:
    return subprocess.Popen([_exe(exe), '--ros-args', *ros_args], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)


def _stop(procs) -> None:
    for proc in procs:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
    for proc in procs:
        try:
            proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=5.0)


def _run(executor, ros_context, ros_env, scenario: str, done, timeout_s, folder: Path):
    """Run one scenario; return (world_state, team messages, wall time)."""
    from omni_mm.mission.agent_facts import agent_parameter_file
    from rclpy.node import Node
    observer = Node('observer', context=ros_context)
    executor.add_node(observer)
    world, team = {}, []
    observer.create_subscription(String, '/sim/world_state', lambda m: world.update(
        msgs.decode_dict('world_state', m.data)), 10)
    observer.create_subscription(String, '/team/messages',
                                 lambda m: team.append(team_messages.decode(m.data)), 10)
    # what the mission runner tells the agent: its robot model, the goal, the search area
    told = agent_parameter_file(folder / 'robot1.yaml', scenario, 'robot1')
    agent_args = ['-r', '__ns:=/robot1', '-p', 'use_sim_time:=true', '--params-file', str(told)]
    procs = []
    start = time.monotonic()
    try:
        for exe in ('perception', 'action_selection', 'impedance_control'):
            procs.append(_start(ros_env, exe, *agent_args))
        procs.append(_start(ros_env, 'simulator', '-p', f'scenario:={scenario}', *SIM_ARGS))
        ok = spin_until(executor, lambda: bool(world) and done(world, team), timeout_s)
        wall = time.monotonic() - start
        failed = [p.args[0] for p in procs if p.poll() is not None]
        assert not failed, f'exited early: {failed}'
        assert ok, f'{scenario}: not done after {timeout_s} s wall, world at ' \
                   f'{world.get("stamp_s")} s: {world.get("robots")}'
    finally:
        _stop(procs)
    print(f'{scenario} (processes): sim '
          f'{world["stamp_s"]:.1f} s, wall {wall:.1f} s')
    return world, team, wall


def _at_goal(world, team) -> bool:
    robot, goal = world['robots'][0], world['goal']
    return math.dist(robot['pose'][:2], goal['position']) <= goal['tolerance_m'] and \
        math.hypot(*robot['twist'][:2]) < 0.05


def _at_end(world, team) -> bool:
    robot = world['robots'][0]
    near = any(math.dist(robot['ee'], p) <= 0.15 for o in world['objects']
               for p in o['grasp_points'])
    return near and any(m.kind == 'object_found' for m in team)


@pytest.mark.parametrize('scenario, done, timeout_s', [
    ('single_avoid_one_obstacle', _at_goal, 60.0),
    ('single_find_object', _at_end, 60.0),
    ('single_u_trap', _at_goal, 90.0),
    ('single_avoid_obstacles', _at_goal, 120.0),
])
def test_single_robot_scenario(executor, ros_context, ros_env, tmp_path, scenario, done,
                               timeout_s):
    # One retry, reported (as the team e2e tests): single_avoid_obstacles with one process per
    # node touched an obstacle once in a full-suite run on a fresh clone (0 of 6 alone, 0 in
    # the suite runs before); two failures in a row fail.
    failures = []
    for attempt in range(2):
        world, team, _ = _run(executor, ros_context, ros_env, scenario, done,
                              timeout_s, tmp_path)
        try:
            _check_single(world, team, done)
            return
        except AssertionError as error:
            failures.append(f'attempt {attempt}: {error!r}')
            print(failures[-1])
    pytest.fail('; '.join(failures))


def _check_single(world, team, done) -> None:
    robot = world['robots'][0]
    assert robot['collisions'] == 0, robot
    assert robot['commands_rejected'] == 0, robot
    assert world['stamp_s'] <= world['time_limit_s']
    if done is _at_end:
        found = [m for m in team if m.kind == 'object_found']
        assert found[0].sender == 'robot1' and found[0].body.object_id == 'bar1'
