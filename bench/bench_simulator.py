# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Benchmark the simulator: world steps/s, sonar vectorisation, node real-time factor.

The per-sub-step robot dynamics: ``MobileManipulator.forward_dynamics`` (scalar Schur-complement
solve) vs the matrix form ``solve(mass_matrix(q), B tau - n - D qd)``, and the servo's
``inverse_dynamics`` (scalar) vs ``solve(input_matrix(q), M qdd + n + D qd)``, 2- and 3-link
arms. Steps/s for 1, 4, 16, 64 robots without agents; a pair carrying a bar with its contacts
resolved (``carried_contacts: stop``) vs passed through (``pass``), clear of everything and
pressed against a wall; the sonar ring cast for all robots at once vs one robot at a time; the
real-time factor of the node in lockstep with a trivial controller.

Run: ``.venv/bin/python bench/bench_simulator.py [--quick]``. Ratios are against baselines
measured in the same run (the matrix forms, timed in alternation with the scalar code; 1 robot;
``pass``; the per-robot sonar loop), so they compare across machines.
"""

import argparse
import math
import os
import time

import numpy as np
from omni_mm.control import scenarios as control_scenarios
from omni_mm.world import sensors
from omni_mm.world.params import WorldParams
from omni_mm.world.scenario import parse_scenario
from omni_mm.world.world import World


def grid_scenario(n: int):
    """Return a scenario with n robots on a 2 m grid and two obstacles."""
    side = int(math.ceil(math.sqrt(n)))
    size = 2.0 * side + 2.0
    robots = [{'id': f'robot{i + 1}',
               'pose': [2.0 + 2.0 * (i % side), 2.0 + 2.0 * (i // side), 0.0]}
              for i in range(n)]
    obstacles = [{'circle': {'center': [size - 0.5, size / 2.0], 'radius': 0.3}},
                 {'box': {'center': [size / 2.0, size - 0.5], 'size': [1.0, 0.4]}}]
    return parse_scenario({'name': f'grid{n}', 'seed': 1, 'time_limit_s': 100.0,
                           'world': {'size_m': [size, size], 'obstacles': obstacles},
                           'robots': robots, 'objects': [],
                           'goal': {'position': [1.0, 1.0], 'tolerance_m': 0.5}},
                          f'grid{n}', body_radius_m=0.3)


def dynamics_us(n_links: int, rounds: int, number: int = 200):
    """
    Return best us per call: (forward_dynamics, its matrix form, inverse_dynamics, its form).

    The scalar code and the matrix form alternate in short batches over random states, so a
    burst of load on the machine hits both; the best batch of each is kept.
    """
    mm, _ = control_scenarios.robot(n_links)
    rng = np.random.default_rng(0)
    q, qd, tau = (rng.uniform(-2.0, 2.0, mm.n_dof) for _ in range(3))

    def fd_matrix():
        rhs = mm.input_matrix(q) @ tau - mm.nonlinear_terms(q, qd) - mm.friction_matrix() @ qd
        return np.linalg.solve(mm.mass_matrix(q), rhs)

    def id_matrix():
        gen = mm.mass_matrix(q) @ tau + mm.nonlinear_terms(q, qd) + mm.friction_matrix() @ qd
        return np.linalg.solve(mm.input_matrix(q), gen)

    calls = (lambda: mm.forward_dynamics(q, qd, tau), fd_matrix,
             lambda: mm.inverse_dynamics(q, qd, tau), id_matrix)
    best = [math.inf] * len(calls)
    for _ in range(rounds):
        for i, call in enumerate(calls):
            t0 = time.perf_counter()
            for _ in range(number):
                call()
            best[i] = min(best[i], (time.perf_counter() - t0) / number * 1e6)
    return tuple(best)


def steps_per_second(n: int, steps: int) -> float:
    """Return World steps per second with n robots under constant commands."""
    world = World(grid_scenario(n), WorldParams())
    t0 = time.perf_counter()
    for k in range(steps):
        for i, rid in enumerate(world.robot_ids):
            world.set_cmd_vel(rid, (0.1 * math.cos(k * 0.05 + i), 0.1, 0.2))
            world.set_joint_command(rid, velocity=(0.1, -0.1))
        world.step()
        if k % 5 == 0:                      # sonar 10 Hz, world state 10 Hz at 50 steps/s
            world.sonar()
            world.world_state()
    return steps / (time.perf_counter() - t0)


def carried_steps_per_second(mode: str, pressed: bool, steps: int) -> float:
    """Return World steps per second of a pair carrying a bar, a pillar 2 m off or ahead."""
    robots = [{'id': 'robot1', 'pose': [3.0, 5.0, 0.0]},
              {'id': 'robot2', 'pose': [5.3, 5.0, math.pi]}]
    pillar = [4.15, 5.6] if pressed else [4.15, 3.0]
    data = {'name': 'carried', 'seed': 1, 'time_limit_s': 100.0,
            'world': {'size_m': [10.0, 10.0],
                      'obstacles': [{'circle': {'center': pillar, 'radius': 0.3}}]},
            'robots': robots, 'objects': [],
            'goal': {'position': [9.0, 1.0], 'tolerance_m': 0.5}}
    probe = World(parse_scenario(data, 'carried', body_radius_m=0.3), WorldParams())
    e1, e2 = probe.robot('robot1').ee(), probe.robot('robot2').ee()
    c, d = (e1 + e2) / 2.0, e2 - e1
    data['objects'] = [{'id': 'bar1', 'pose': [float(c[0]), float(c[1]),
                                               math.atan2(d[1], d[0])],
                        'length_m': float(np.linalg.norm(d)), 'mass_kg': 6.0, 'carriers': 2}]
    world = World(parse_scenario(data, 'carried', body_radius_m=0.3),
                  WorldParams(carried_contacts=mode))
    world.grasp('robot1', True)
    world.grasp('robot2', True)
    t0 = time.perf_counter()
    for k in range(steps):
        # side to side along the bar, and (pressed) up into the pillar between the robots
        vx = 0.2 * math.sin(0.02 * k)
        up = 0.15 if pressed else 0.0
        world.set_cmd_vel('robot1', (vx, up, 0.0))
        world.set_cmd_vel('robot2', (-vx, -up, 0.0))
        for rid in ('robot1', 'robot2'):
            world.set_joint_command(rid, velocity=(0.0, 0.0))
        world.step()
    rate = steps / (time.perf_counter() - t0)
    if pressed and mode == 'stop':
        assert world.tracker.object_collisions['bar1'] >= 1, 'the bar never met the pillar'
    return rate


def sonar_vectorisation(n: int, reps: int):
    """Return seconds per ring scan: all robots in one call, and one call per robot."""
    world = World(grid_scenario(n), WorldParams())
    scene, poses, model = world.scene(), np.array([r.q[:3] for r in world.robots]), \
        world.sonar_model
    t0 = time.perf_counter()
    for _ in range(reps):
        sensors.sonar_true_ranges(scene, poses, model)
    vec = (time.perf_counter() - t0) / reps
    t0 = time.perf_counter()
    for _ in range(reps):
        for i in range(n):
            # one robot at a time: the others still seen as bodies
            sensors.sonar_true_ranges(scene, poses[i:i + 1], model)
    loop = (time.perf_counter() - t0) / reps
    return vec, loop


def node_rtf(n: int, sim_seconds: float) -> float:
    """Return sim time / wall time of the node in lockstep with a trivial in-process agent."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from geometry_msgs.msg import Twist
    from sensor_msgs.msg import JointState
    import tempfile
    import yaml
    from omni_mm.nodes.simulator_node import SimulatorNode
    from omni_mm.world import scenario as scen

    sc = grid_scenario(n)
    data = {'name': sc.name, 'seed': 1, 'time_limit_s': 100.0,
            'world': {'size_m': list(sc.size_m)},
            'robots': [{'id': r.id, 'pose': list(r.pose)} for r in sc.robots], 'objects': [],
            'goal': {'position': [1.0, 1.0], 'tolerance_m': 0.5}}
    del scen
    with tempfile.NamedTemporaryFile('w', suffix='.yaml', delete=False) as f:
        yaml.safe_dump(data, f)
        path = f.name
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(os.environ.get('ROS_DOMAIN_ID', '111')))
    try:
        sim = SimulatorNode(context=ctx, parameter_overrides=[
            Parameter('scenario', value=path), Parameter('lockstep', value=True),
            Parameter('real_time_factor', value=0.0), Parameter('markers_rate_hz', value=0.0)])
        agent = Node('trivial_agents', context=ctx)
        for r in sc.robots:
            cmd = agent.create_publisher(Twist, f'/{r.id}/cmd_vel', 10)
            joint = agent.create_publisher(JointState, f'/{r.id}/joint_commands', 10)

            def answer(msg, cmd=cmd, joint=joint):
                t = Twist()
                t.linear.x = 0.2
                cmd.publish(t)
                out = JointState()
                out.header.stamp = msg.header.stamp
                out.velocity = [0.0, 0.0]
                joint.publish(out)
            agent.create_subscription(JointState, f'/{r.id}/joint_states', answer, 10)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(sim)
        ex.add_node(agent)
        deadline = time.monotonic() + 30.0
        while sim.world.step_count < 5 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.01)
        t_sim0, t0 = sim.world.time_s, time.monotonic()
        while sim.world.time_s - t_sim0 < sim_seconds and time.monotonic() < deadline + 60:
            ex.spin_once(timeout_sec=0.01)
        rtf = (sim.world.time_s - t_sim0) / (time.monotonic() - t0)
        timeouts = sum(r.lockstep_timeouts for r in sim.world.robots)
        ex.shutdown()
        sim.destroy_node()
        agent.destroy_node()
        return rtf, timeouts
    finally:
        rclpy.shutdown(context=ctx)
        os.unlink(path)


def main() -> int:
    """Run every measurement and print it."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='fewer steps (smoke run)')
    args = parser.parse_args()
    step_s = WorldParams().step_s
    print('Robot dynamics per call (scalar code vs the matrix form, alternating batches)')
    for n_links in (2, 3):
        fd, fd_mat, inv, inv_mat = dynamics_us(n_links, 10 if args.quick else 60)
        print(f'  {n_links}-link arm: forward_dynamics {fd:6.2f} us vs {fd_mat:6.2f} us  '
              f'speed-up {fd_mat / fd:4.1f}x; inverse_dynamics (servo) {inv:6.2f} us vs '
              f'{inv_mat:6.2f} us  speed-up {inv_mat / inv:4.1f}x')
    print('World.step (no agents; sonar + world_state at 10 Hz), step 0.02 s, 10 sub-steps')
    base = None
    for n in (1, 4, 16, 64):
        steps = max(10, int((20 if args.quick else 200) / max(1, n // 4)))
        sps = steps_per_second(n, steps)
        base = base or sps
        print(f'  {n:3d} robots: {sps:8.1f} steps/s  rtf {sps * step_s:6.2f}  '
              f'ratio to 1 robot {sps / base:5.3f}  robot-steps/s ratio {n * sps / base:5.2f}')
    print('A pair carrying a bar: its contacts resolved (stop) vs passed through (pass)')
    for pressed in (False, True):
        steps = 150 if args.quick else 500
        passed = carried_steps_per_second('pass', pressed, steps)
        stopped = carried_steps_per_second('stop', pressed, steps)
        where = 'pressed against a pillar' if pressed else 'a pillar 2 m off       '
        print(f'  {where}: stop {stopped:8.1f} steps/s, pass {passed:8.1f} steps/s  '
              f'ratio {stopped / passed:5.3f}')
    print('Sonar ring, all robots in one vectorised call vs one call per robot')
    for n in (4, 16, 64):
        vec, loop = sonar_vectorisation(n, 5 if args.quick else 20)
        print(f'  {n:3d} robots: {vec * 1e3:7.2f} ms vs {loop * 1e3:7.2f} ms  '
              f'speed-up {loop / vec:5.1f}x')
    print('Node in lockstep, rtf 0, trivial in-process controller (one executor)')
    for n in (1, 4):
        rtf, timeouts = node_rtf(n, 2.0 if args.quick else 10.0)
        print(f'  {n:3d} robots: real-time factor {rtf:6.2f} (sim s per wall s), '
              f'lockstep timeouts {timeouts}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
