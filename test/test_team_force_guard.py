# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The carrying leader's internal-force guard in closed loop with the world's physics.

Two robots hold a bar and both lead, pulling their ends apart at carrying speed (what two
robots that both believe they lead would do, e.g. during a role switch whose messages cross).
Without the guard the grasp springs stretch until the internal force passes the stated 60 N
bound, held there only by the actuators' torque limits; with it both stand still below it.
"""

import dataclasses
import math

import numpy as np
from omni_mm.control.params import ControlParams, ForceGuardParams
from omni_mm.control.pipeline import Reference, WholeBodyController
from omni_mm.world.params import WorldParams
from omni_mm.world.scenario import parse_scenario
from omni_mm.world.world import load_default_robot_params, World

BOUND_N = 60.0     # the internal-force target of docs/team.md (the e2e bound is 100 N)


def _pair() -> World:
    rp = load_default_robot_params('two_link')
    robots = [(3.0, 5.0, 0.0), (5.3, 5.0, math.pi)]

    def scenario(objects):
        return parse_scenario({
            'name': 'guard', 'seed': 1, 'time_limit_s': 100.0,
            'world': {'size_m': [10.0, 10.0], 'obstacles': []},
            'robots': [{'id': f'robot{i + 1}', 'pose': list(p)} for i, p in enumerate(robots)],
            'objects': objects, 'goal': {'position': [9.0, 9.0], 'tolerance_m': 0.5}},
            'guard', body_radius_m=rp.body_radius_m)

    probe = World(scenario([]), WorldParams())
    e1, e2 = probe.robot('robot1').ee(), probe.robot('robot2').ee()
    c, d = (e1 + e2) / 2.0, e2 - e1
    bar = {'id': 'bar1', 'pose': [float(c[0]), float(c[1]), math.atan2(d[1], d[0])],
           'length_m': float(np.linalg.norm(d)), 'mass_kg': 6.0, 'carriers': 2}
    world = World(scenario([bar]), WorldParams())
    assert world.grasp('robot1', True)[0] and world.grasp('robot2', True)[0]
    return world


def _pull_apart(guard: ForceGuardParams, seconds: float = 6.0):
    world = _pair()
    dt = WorldParams().step_s
    control = dataclasses.replace(ControlParams.load(), force_guard=guard)
    loops = {}
    for rid, v in (('robot1', np.array([-0.15, 0.0])), ('robot2', np.array([0.15, 0.0]))):
        robot = world.robot(rid)
        ctl = WholeBodyController(robot.model, control)
        ctl.reset(robot.q)
        loops[rid] = [ctl, v, robot.ee().copy()]
    forces = []
    for k in range(int(seconds / dt)):
        for rid, loop in loops.items():
            ctl, v, x = loop
            robot = world.robot(rid)
            loop[2] = x = x + v * dt
            out = ctl.step(k * dt, robot.q, robot.qd, Reference(x, v, np.zeros(2)),
                           np.zeros(2), dt, f_wrist=robot.f_ee.copy())
            world.set_cmd_vel(rid, out.twist_base)
            world.set_joint_command(rid, velocity=out.joint_velocities)
        world.step()
        forces.append(world.bars[0].internal_force_n)
    return np.array(forces), world


def test_without_the_guard_the_carriers_overstretch_the_bar():
    forces, world = _pull_apart(ForceGuardParams(enabled=False))
    assert forces.max() > BOUND_N
    assert world.bars[0].lifted       # the grasps hold: the force is the springs' stretch


def test_with_the_guard_the_force_stays_bounded_and_the_carriers_stop():
    guard = ForceGuardParams()
    forces, world = _pull_apart(guard)
    assert forces.max() < 0.8 * BOUND_N
    assert forces.max() > guard.start_n     # the guard let the force build to its range
    for rid in ('robot1', 'robot2'):
        assert float(np.linalg.norm(world.robot(rid).qd[:2])) < 0.01   # still, not hunting
    assert np.ptp(forces[-50:]) < 1.0
