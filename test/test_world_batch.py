# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The batched world step against the robot-by-robot scalar model.

Three paths must give one trajectory (to 1e-12 of the state's scale: the rounding of the
closed forms): the batched arrays (``rowwise_below = 0``), the rows advanced one by one
through the scalar model (what a small batch does), and the benchmark's baseline
:class:`ScalarWorld` (the per-robot loop of ``Robot`` objects), on a scenario with both arm
variants, an effort-mode robot, a carried bar and contacts.
"""

import importlib.util
import math
from pathlib import Path

import numpy as np
from omni_mm.world.params import WorldParams
from omni_mm.world.scenario import parse_scenario
from omni_mm.world.world import load_default_robot_params, World
import pytest

_SPEC = importlib.util.spec_from_file_location(
    'bench_simulator', Path(__file__).resolve().parent.parent / 'bench' / 'bench_simulator.py')
bench = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(bench)

RADIUS = load_default_robot_params('two_link').body_radius_m


def _mixed(world_cls, rowwise_below, params=WorldParams()):
    """Return a world of 7 two-link and 6 three-link robots, two of them holding a bar."""
    robots = [{'id': f'robot{i + 1}', 'pose': [1.5 + 1.5 * (i % 5), 1.5 + 1.8 * (i // 5), 0.1 * i],
               'arm': 'three_link' if i % 2 else 'two_link'} for i in range(10)]
    robots += [{'id': 'c1', 'pose': [3.0, 8.0, 0.0]}, {'id': 'c2', 'pose': [5.3, 8.0, math.pi]},
               {'id': 'pusher', 'pose': [8.9, 8.0, 0.0], 'arm': 'three_link'}]
    data = {'name': 'mixed', 'seed': 1, 'time_limit_s': 100.0,
            'world': {'size_m': [10.0, 10.0],
                      'obstacles': [{'id': 'p',
                                     'circle': {'center': [5.25, 2.4], 'radius': 0.3}}]},
            'robots': robots, 'objects': [],
            'goal': {'position': [9.5, 0.5], 'tolerance_m': 0.2}}
    probe = World(parse_scenario(data, 'mixed', body_radius_m=RADIUS), params)
    e1, e2 = probe.robot('c1').ee(), probe.robot('c2').ee()
    c, d = (e1 + e2) / 2.0, e2 - e1
    data['objects'] = [{'id': 'bar', 'pose': [float(c[0]), float(c[1]), math.atan2(d[1], d[0])],
                        'length_m': float(np.linalg.norm(d)), 'mass_kg': 6.0, 'carriers': 2}]
    world = world_cls(parse_scenario(data, 'mixed', body_radius_m=RADIUS), params)
    world.rowwise_below = rowwise_below
    assert world.grasp('c1', True)[0] and world.grasp('c2', True)[0]
    return world


def _drive(world, steps):
    for k in range(steps):
        t = world.time_s
        for i, r in enumerate(world.robots):
            if r.id == 'pusher':
                world.set_joint_command(r.id, effort=[2.0, -1.0, 1.5, 0.5, -0.3, 0.2])
                continue
            # neighbours drive toward each other (contacts), swaying and turning
            world.set_cmd_vel(r.id, (0.9 * (-1) ** i, 0.3 * math.sin(0.7 * t + i), 0.4))
            world.set_joint_command(r.id, velocity=[0.5 * math.sin(t + j) for j in range(r.n_arm)])
        world.step()
    return world


def _state(world):
    return np.concatenate([np.concatenate([r.q, r.qd, r.tau, r.f_ee, r.axles, r.ref])
                           for r in world.robots] + [b.pose for b in world.bars])


def test_batched_rowwise_and_per_robot_loop_agree():
    batched = _drive(_mixed(World, 0), 80)
    rows = _drive(_mixed(World, 10 ** 6), 80)
    loop = _drive(_mixed(bench.ScalarWorld, 0), 80)
    scale = np.abs(_state(batched)).max()        # torques and axle angles of order 10
    for other in (rows, loop):
        np.testing.assert_allclose(_state(batched), _state(other), rtol=0.0,
                                   atol=1e-12 * scale)
        assert batched.tracker.collisions == other.tracker.collisions
    # the run did what it is meant to cover
    assert batched.bars[0].lifted and np.linalg.norm(batched.robot('c1').f_ee) > 0.1
    assert sum(batched.tracker.collisions.values()) > 0
    assert batched.robot('pusher').mode == 'effort'


@pytest.mark.parametrize('rowwise_below', [0, 10 ** 6])
def test_state_set_between_steps_is_taken_and_rows_are_written_back(rowwise_below):
    w = _mixed(World, rowwise_below)
    r = w.robot('robot2')
    r.q = r.q + np.array([0.2, 0.0, 0.0, 0.0, 0.0, 0.0])     # teleported (a three-link arm)
    x = r.q[0]
    w.set_joint_command('robot2', effort=np.zeros(r.n_dof))
    w.step()
    assert w.robot('robot2').q[0] == pytest.approx(x, abs=1e-9)
    assert w.robot('robot2').q.shape == (6,) and w.robot('robot1').qd.shape == (5,)
