# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Benchmark the simulator: batched vs per-robot world step, sonar, node real-time factor.

The world step: the batched world (every arm variant's robots servoed, saturated and integrated
as one set of arrays, the default scheme) against the per-robot loop through the scalar model
(:class:`ScalarWorld`, kept here as the baseline only) at the same scheme, and against the
per-robot loop at RK4 with a 2 ms sub-step; robot-steps/s and real-time factor for 1 to 64
robots without agents, all measured in alternation in the same run. The per-call robot
dynamics: ``MobileManipulator.forward_dynamics`` (scalar Schur-complement solve) vs the matrix
form and the batched form per robot; a pair carrying a bar with its contacts resolved
(``carried_contacts: stop``) vs passed through (``pass``); the sonar ring cast for all robots
at once vs one robot at a time; the simulator node alone through ``mission --nodes none`` (16
and 64 robots, scenario files generated in a temporary folder) and in lockstep with a trivial
in-process controller.

Run: ``.venv/bin/python bench/bench_simulator.py [--quick] [--no-mission]``. Ratios are against
baselines measured in the same run, so they compare across machines.
"""

import argparse
import json
import math
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

import numpy as np
from omni_mm.control import experiments
from omni_mm.models import integrator
from omni_mm.world import contacts, geometry, sensors
from omni_mm.world.params import WorldParams
from omni_mm.world.scenario import parse_scenario
from omni_mm.world.world import World
import yaml

BATCH_SIZES = (1, 2, 4, 8, 16, 32, 64)


def grid_data(n: int) -> dict:
    """Return the scenario data of n robots on a 2 m grid with two obstacles."""
    side = int(math.ceil(math.sqrt(n)))
    size = 2.0 * side + 2.0
    robots = [{'id': f'robot{i + 1}',
               'pose': [2.0 + 2.0 * (i % side), 2.0 + 2.0 * (i // side), 0.0]}
              for i in range(n)]
    obstacles = [{'id': 'pillar', 'circle': {'center': [size - 0.5, size / 2.0],
                                             'radius': 0.3}},
                 {'id': 'crate', 'box': {'center': [size / 2.0, size - 0.5],
                                         'size': [1.0, 0.4]}}]
    return {'name': f'grid{n}', 'seed': 1, 'time_limit_s': 100.0,
            'world': {'size_m': [size, size], 'obstacles': obstacles},
            'robots': robots, 'objects': [],
            'goal': {'position': [1.0, 1.0], 'tolerance_m': 0.5}}


def grid_scenario(n: int):
    """Return a scenario with n robots on a 2 m grid and two obstacles."""
    return parse_scenario(grid_data(n), f'grid{n}', body_radius_m=0.3)


class ScalarWorld(World):
    """The world integrated one robot at a time through the scalar model (the baseline)."""

    def step(self) -> None:
        """Advance like :meth:`World.step`, each robot through ``integrator.step`` alone."""
        self._fire_events()
        p = self.params
        targets = [self._targets(r) for r in self.robots]
        start = np.array([r.q[:2] for r in self.robots])
        self._budget = self._contact_budget(start) if self.contact_broadphase else None
        self._bar_budget = {
            bar.id: (bar.pose.copy(), contacts.bar_gap(
                bar.pose, bar.spec.length_m, 0.5 * p.bar_thickness_m, self._circles,
                self._boxes, self.scenario.size_m, self.scenario.walls,
                self._clearance_mask) - 1e-9)
            for bar in self.bars if bar.lifted and self.contact_broadphase}
        for _ in range(self.n_sub):
            self._scalar_substep(targets, p.physics_dt_s)
        end = np.array([r.q[:2] for r in self.robots])
        for r, d in zip(self.robots, np.linalg.norm(end - start, axis=1)):
            r.distance_m += float(d)
            r.q[2] = float(geometry.wrap_angle(r.q[2]))
        self.time_s = (self.step_count + 1) * p.step_s
        self.step_count += 1
        self._contacts_update()
        self._object_contacts_update()
        self._check_grasps()
        self._check_delivery()

    def _scalar_substep(self, targets, dt: float) -> None:
        """Advance every robot by one sub-step, one at a time (the bars first)."""
        p = self.params
        ee = {r.id: r.ee() for r in self.robots if r.grasp is not None}
        ee_vel = {r.id: r.ee_velocity() for r in self.robots if r.grasp is not None}
        forces = {}
        for bar in self.bars:
            if bar.holder_count():
                f = bar.spring_forces(ee, ee_vel, p.grasp_stiffness_npm, p.grasp_damping_nspm)
                forces.update(f)
                bar.integrate(f, dt, p.object_damping_nspm)
                if bar.lifted and p.carried_contacts == 'stop' and not self._bar_clear(bar):
                    contacts.resolve_bar(bar.pose, bar.vel, bar.spec.length_m,
                                         0.5 * p.bar_thickness_m, bar.spec.mass_kg,
                                         bar.inertia, self._circles, self._boxes,
                                         self.scenario.size_m, self.scenario.walls,
                                         self._clearance_mask)
        for robot, (des, _) in zip(self.robots, targets):
            tau = robot.effort_cmd if des is None else \
                self._servo(robot, self._ramp(robot, des, dt))
            robot.tau = self._saturate(robot, tau)
            robot.f_ee = forces.get(robot.id, np.zeros(2))
            f_ext = (robot.model.ee_force_to_generalized(robot.q, robot.f_ee)
                     if robot.id in forces else None)
            robot.q, robot.qd = integrator.step(robot.model, robot.q, robot.qd, robot.tau, dt,
                                                f_ext=f_ext, method=p.integrator)
            robot.axle_rates = robot.model.base.wheel_speeds(robot.q[2], robot.qd[:3])
            robot.axles = robot.axles + dt * robot.axle_rates
        pos = np.array([r.q[:2] for r in self.robots])
        if self._budget is not None and contacts.contact_free(self._budget, pos):
            return
        vel = np.array([r.qd[:2] for r in self.robots])
        radii = np.array([r.radius for r in self.robots])
        contacts.resolve(pos, vel, radii, self._circles, self._boxes, self.scenario.size_m,
                         self.scenario.walls)
        for r, pp, vv in zip(self.robots, pos, vel):
            r.q[:2] = pp
            r.qd[:2] = vv


def dynamics_us(n_links: int, rounds: int, number: int = 200):
    """
    Return best us per call: (forward_dynamics, its matrix form, inverse_dynamics, its form).

    The scalar code and the matrix form alternate in short batches over random states, so a
    burst of load on the machine hits both; the best batch of each is kept.
    """
    mm, _ = experiments.robot(n_links)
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


def _drive(world: World, steps: int) -> float:
    """Return the wall seconds of ``steps`` world steps under varying commands, sensors on."""
    t0 = time.perf_counter()
    for k in range(steps):
        for i, rid in enumerate(world.robot_ids):
            world.set_cmd_vel(rid, (0.1 * math.cos(k * 0.05 + i), 0.1, 0.2))
            world.set_joint_command(rid, velocity=(0.1, -0.1))
        world.step()
        if k % 5 == 0:                      # sonar 10 Hz, world state 10 Hz at 50 steps/s
            world.sonar()
            world.world_state()
    return time.perf_counter() - t0


def steps_per_second(n: int, steps: int, rounds: int = 3):
    """
    Return world steps/s with n robots: (batched, per-robot loop, per-robot loop at RK4 2 ms).

    The three alternate for ``rounds`` rounds; the best round of each is kept.
    """
    fine = WorldParams(integrator='rk4', physics_dt_s=0.002)
    makers = (lambda: World(grid_scenario(n), WorldParams()),
              lambda: ScalarWorld(grid_scenario(n), WorldParams()),
              lambda: ScalarWorld(grid_scenario(n), fine))
    best = [math.inf] * len(makers)
    for _ in range(rounds):
        for i, make in enumerate(makers):
            best[i] = min(best[i], _drive(make(), steps) / steps)
    return tuple(1.0 / b for b in best)


def trajectories_agree(n: int, steps: int) -> float:
    """Return the largest |q_batched - q_loop| after ``steps`` steps of n robots, m or rad."""
    a, b = World(grid_scenario(n), WorldParams()), ScalarWorld(grid_scenario(n), WorldParams())
    _drive(a, steps)
    _drive(b, steps)
    return max(float(np.abs(ra.q - rb.q).max()) for ra, rb in zip(a.robots, b.robots))


def batched_dynamics_us(n_links: int, n: int, rounds: int, number: int = 100):
    """Return best us per robot: (forward_dynamics_batch on n robots, scalar per robot)."""
    mm, _ = experiments.robot(n_links)
    rng = np.random.default_rng(0)
    q, qd, tau = (rng.uniform(-2.0, 2.0, (n, mm.n_dof)) for _ in range(3))

    def loop():
        for k in range(n):
            mm.forward_dynamics(q[k], qd[k], tau[k])
    calls = (lambda: mm.forward_dynamics_batch(q, qd, tau), loop)
    best = [math.inf, math.inf]
    for _ in range(rounds):
        for i, call in enumerate(calls):
            t0 = time.perf_counter()
            for _ in range(number):
                call()
            best[i] = min(best[i], (time.perf_counter() - t0) / number / n * 1e6)
    return tuple(best)


def mission_rtf(n: int, sim_s: float, sim_params=()) -> float:
    """Return the real-time factor of ``mission --nodes none`` (the simulator alone), n robots."""
    mission = Path(sys.executable).parent / 'mission'
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f'grid{n}.yaml'
        path.write_text(yaml.safe_dump(grid_data(n)))
        report = Path(tmp) / 'report.json'
        cmd = [str(mission), '--scenario', str(path), '--nodes', 'none', '--time-limit',
               str(sim_s), '--quiet', '--report', str(report), '--log-dir', str(Path(tmp) / 'l')]
        for item in sim_params:
            cmd += ['--sim-param', item]
        subprocess.run(cmd, check=False, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                       timeout=600)
        return float(json.loads(report.read_text())['real_time_factor'])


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


def _simulator_cpu_s(root: int) -> float:
    """Return the CPU seconds of the simulator process below process ``root`` (/proc), or 0."""
    tick = os.sysconf('SC_CLK_TCK')
    parents, stats = {}, {}
    for proc in Path('/proc').iterdir():
        if not proc.name.isdigit():
            continue
        try:
            fields = (proc / 'stat').read_text().rsplit(')', 1)[1].split()
            cmd = (proc / 'cmdline').read_bytes().split(b'\0')
        except OSError:
            continue
        parents[int(proc.name)] = int(fields[1])
        if any(part.endswith(b'omni_mm/simulator') for part in cmd):
            stats[int(proc.name)] = (int(fields[11]) + int(fields[12])) / tick
    for pid, cpu in stats.items():
        ancestor = pid
        while ancestor in parents and ancestor != root:
            ancestor = parents[ancestor]
        if ancestor == root:
            return cpu
    return 0.0


def lockstep_simulator_cpu(sim_s: float, sim_params=()):
    """
    Return (simulator CPU s per simulated s, real-time factor) of a 2-robot mission with agents.

    ``mission --scenario carry_bar_2robots --composed`` in lockstep as fast as possible; the
    simulator's CPU time is read from /proc while it runs (the last reading before it exits).
    """
    mission = Path(sys.executable).parent / 'mission'
    with tempfile.TemporaryDirectory() as tmp:
        report = Path(tmp) / 'report.json'
        cmd = [str(mission), '--scenario', 'carry_bar_2robots', '--composed', '--time-limit',
               str(sim_s), '--quiet', '--report', str(report), '--log-dir', str(Path(tmp) / 'l')]
        for item in sim_params:
            cmd += ['--sim-param', item]
        child = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        cpu = 0.0
        while child.poll() is None:
            cpu = max(cpu, _simulator_cpu_s(child.pid))
            time.sleep(0.2)
        data = json.loads(report.read_text())
        return cpu / float(data['sim_time_s']), float(data['real_time_factor'])


def main() -> int:
    """Run every measurement and print it."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='fewer steps (smoke run)')
    parser.add_argument('--no-mission', action='store_true',
                        help='skip the simulator-alone runs through mission')
    args = parser.parse_args()
    step_s = WorldParams().step_s
    print('Robot dynamics per call (scalar code vs the matrix form, alternating batches)')
    for n_links in (2, 3):
        fd, fd_mat, inv, inv_mat = dynamics_us(n_links, 10 if args.quick else 60)
        print(f'  {n_links}-link arm: forward_dynamics {fd:6.2f} us vs {fd_mat:6.2f} us  '
              f'speed-up {fd_mat / fd:4.1f}x; inverse_dynamics (servo) {inv:6.2f} us vs '
              f'{inv_mat:6.2f} us  speed-up {inv_mat / inv:4.1f}x')
    p = WorldParams()
    print(f'World.step, no agents, sonar + world_state at 10 Hz; step {step_s} s; batched = '
          f'{p.integrator} at {p.physics_dt_s} s (default), loop = per-robot scalar model at '
          f'the same scheme, loop RK4 = per-robot at rk4 0.002 s; robot-steps/s (rtf)')
    ratios = []
    for n in BATCH_SIZES:
        steps = max(5, int((10 if args.quick else 60) * 8 / max(8, n)))
        new, loop, loop_fine = steps_per_second(n, steps, 1 if args.quick else 3)
        ratios.append((n, new / loop, new / loop_fine))
        print(f'  {n:3d} robots: batched {n * new:8.0f} ({new * step_s:6.2f})  loop '
              f'{n * loop:8.0f} ({loop * step_s:6.2f})  loop RK4 {n * loop_fine:8.0f} '
              f'({loop_fine * step_s:6.2f})  batched/loop {new / loop:5.2f}x  '
              f'batched/loop RK4 {new / loop_fine:5.2f}x')
    print('  summary: batched / per-robot loop ' + ', '.join(
        f'{n}: {a:.2f}x' for n, a, _ in ratios) + '; vs the loop at RK4 2 ms ' + ', '.join(
        f'{n}: {b:.2f}x' for n, _, b in ratios))
    print(f'  batched vs loop trajectories, 4 robots 2 s: max |dq| '
          f'{trajectories_agree(4, 100):.1e}')
    print('Forward dynamics per robot: batched call vs the scalar code robot by robot')
    for n_links in (2, 3):
        cells = []
        for n in (1, 16, 64):
            batch, scalar = batched_dynamics_us(n_links, n, 5 if args.quick else 20)
            cells.append(f'{n} robots {batch:6.2f} us vs {scalar:6.2f} us')
        print(f'  {n_links}-link arm: ' + '; '.join(cells))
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
    if not args.no_mission:
        print('The simulator alone: mission --nodes none (no agents: the robots stop), rtf')
        for n in (16, 64):
            sim_s = 10.0 if args.quick else 20.0
            rtf = mission_rtf(n, sim_s)
            rtf_fine = mission_rtf(n, sim_s, ('integrator:=rk4', 'physics_dt_s:=0.002'))
            print(f'  {n:3d} robots: default {rtf:6.2f}, rk4 0.002 s {rtf_fine:6.2f}  '
                  f'ratio {rtf / rtf_fine:5.2f}')
        print('The simulator in a 2-robot lockstep mission with agents (carry_bar_2robots, '
              'composed): its CPU s per simulated s, and the mission rtf')
        sim_s = 10.0 if args.quick else 30.0
        cpu, rtf = lockstep_simulator_cpu(sim_s)
        cpu_fine, rtf_fine = lockstep_simulator_cpu(
            sim_s, ('integrator:=rk4', 'physics_dt_s:=0.002'))
        print(f'  default {cpu:5.3f} CPU s/s (rtf {rtf:4.2f}); rk4 0.002 s {cpu_fine:5.3f} '
              f'(rtf {rtf_fine:4.2f}); ratio {cpu_fine / cpu:4.2f}x')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
