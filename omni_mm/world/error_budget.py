# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Representative world runs for choosing the integration scheme and sub-step by measured error.

Each run builds a small world, drives it with scripted commands for a few seconds and returns
what it did; :func:`compare` measures a candidate ``(integrator, physics_dt_s)`` against a
reference run (RK4 at a fine sub-step). The runs:

- ``free_two_link`` / ``free_three_link``: one robot under the velocity servo, platform and arm
  commands varying in time (the rate limits and the computed torque at work);
- ``carry``: a pair carrying a bar through its grasp springs, moving, turning and pulling
  apart (wrist forces, internal force, the bar a rigid body);
- ``contact``: a robot driven into a pillar and along a wall, and two robots pushed into each
  other (projection, inelastic contact, collision events);
- ``energy``: one frictionless robot with zero torque from a spinning start (the kinetic
  energy must stay constant; :func:`energy_drift`).

Pure core (no ROS); ``bench/bench_simulator.py`` prints the table, the tests check the default
against the tolerances of :data:`TOLERANCE`.
"""

import dataclasses
import math
from typing import Dict, List, Tuple

import numpy as np

from omni_mm.world.params import WorldParams
from omni_mm.world.scenario import parse_scenario
from omni_mm.world.world import load_default_robot_params, World

#: the reference: the classical RK4 at a 0.5 ms sub-step
REFERENCE = ('rk4', 0.0005)
#: the error budget a candidate must meet on every run (max over the run): a tenth of what
#: the agents can tell apart (sonar noise 1 cm, grasp tolerance 0.15 m, goal tolerance 0.3 m),
#: a wrist force well under the force guard's resolution, and no collision gained or lost
TOLERANCE = {
    'position_m': 1e-2,          # platform positions, bar position, end effectors
    'angle_rad': 3e-2,           # platform yaw, joint angles, bar yaw
    'wrist_force_n': 0.5,        # grasp-spring force on each end effector
    'energy_rel': 1e-4,          # relative kinetic-energy drift in 10 s, unservoed, frictionless
}
#: the contact run, after its collisions: a contact is found and projected out at a sub-step,
#: so where a body stands after it depends on that timing (up to the closing speed times the
#: sub-step, 9 mm per contact at 1.8 m/s and 5 ms), not smoothly on the scheme
CONTACT_TOLERANCE = {'position_m': 2e-2, 'angle_rad': 5e-2}
RUNS = ('free_two_link', 'free_three_link', 'carry', 'contact')
DURATION_S = 4.0


def _scenario(robots, objects=(), obstacles=(), size=(10.0, 10.0)):
    radius = load_default_robot_params('two_link').body_radius_m
    data = {'name': 'budget', 'seed': 1, 'time_limit_s': 100.0,
            'world': {'size_m': list(size), 'walls': True, 'obstacles': list(obstacles)},
            'robots': list(robots), 'objects': list(objects),
            'goal': {'position': [9.5, 9.5], 'tolerance_m': 0.1}}
    return parse_scenario(data, 'budget', body_radius_m=radius)


def _params(method: str, dt: float) -> WorldParams:
    return WorldParams(integrator=method, physics_dt_s=dt)


def _record(world: World, out: Dict[str, List]) -> None:
    out.setdefault('q', []).append(np.concatenate([r.q for r in world.robots]))
    out.setdefault('ee', []).append(np.concatenate([r.ee()[:2] for r in world.robots]))
    out.setdefault('f_ee', []).append(np.concatenate([r.f_ee for r in world.robots]))
    out.setdefault('bars', []).append(np.concatenate([b.pose for b in world.bars])
                                      if world.bars else np.zeros(0))


def _finish(world: World, out: Dict[str, List]) -> Dict[str, object]:
    run = {k: np.array(v) for k, v in out.items()}
    run['collisions'] = dict(world.tracker.collisions)
    run['object_collisions'] = dict(world.tracker.object_collisions)
    run['n_arm'] = [r.n_arm for r in world.robots]
    return run


def free_run(method: str, dt: float, arm: str = 'two_link',
             duration_s: float = DURATION_S) -> Dict[str, object]:
    """Return one servoed robot's record under time-varying platform and arm commands."""
    world = World(_scenario([{'id': 'robot1', 'pose': [5.0, 5.0, 0.3], 'arm': arm}]),
                  _params(method, dt))
    n_arm = world.robot('robot1').n_arm
    out: Dict[str, List] = {}
    for k in range(int(round(duration_s / world.params.step_s))):
        t = world.time_s
        world.set_cmd_vel('robot1', (0.5 * math.cos(0.9 * t), 0.4 * math.sin(0.7 * t),
                                     0.8 * math.sin(0.5 * t)))
        arm_cmd = (1.2 * math.sin(1.3 * t), -1.0 * math.cos(0.9 * t), 0.8 * math.sin(t))
        world.set_joint_command('robot1', velocity=arm_cmd[:n_arm])
        world.step()
        _record(world, out)
    return _finish(world, out)


def carry_run(method: str, dt: float, duration_s: float = DURATION_S) -> Dict[str, object]:
    """Return a pair carrying a bar: moving together, turning, then pulling apart."""
    robots = [{'id': 'robot1', 'pose': [3.0, 5.0, 0.0]},
              {'id': 'robot2', 'pose': [5.3, 5.0, math.pi]}]
    probe = World(_scenario(robots), _params(method, dt))
    e1, e2 = probe.robot('robot1').ee(), probe.robot('robot2').ee()
    c, d = (e1 + e2) / 2.0, e2 - e1
    bar = {'id': 'bar1', 'pose': [float(c[0]), float(c[1]), math.atan2(d[1], d[0])],
           'length_m': float(np.linalg.norm(d)), 'mass_kg': 6.0, 'carriers': 2}
    world = World(_scenario(robots, objects=[bar]), _params(method, dt))
    for rid in ('robot1', 'robot2'):
        ok, why = world.grasp(rid, True)
        if not ok:
            raise RuntimeError(f'carry run: {rid} cannot grasp: {why}')
    out: Dict[str, List] = {}
    for k in range(int(round(duration_s / world.params.step_s))):
        t = world.time_s
        if t < 0.6 * duration_s:
            # side by side along +y (body -y / +y: they face each other), swaying along the bar
            vx = 0.25 * math.sin(2.0 * t)
            world.set_cmd_vel('robot1', (vx, 0.3, 0.1 * math.sin(t)))
            world.set_cmd_vel('robot2', (-vx, -0.3, 0.1 * math.sin(t)))
        else:
            # pull apart: the arms straighten and the springs stretch
            world.set_cmd_vel('robot1', (-0.15, 0.0, 0.0))
            world.set_cmd_vel('robot2', (-0.15, 0.0, 0.0))
        for rid in ('robot1', 'robot2'):
            world.set_joint_command(rid, velocity=(0.3 * math.sin(1.5 * t), 0.0))
        world.step()
        _record(world, out)
    return _finish(world, out)


def contact_run(method: str, dt: float, duration_s: float = DURATION_S) -> Dict[str, object]:
    """Return robots driven into a pillar, along a wall, and into each other."""
    robots = [{'id': 'robot1', 'pose': [2.0, 2.0, 0.0]},
              {'id': 'robot2', 'pose': [8.0, 1.0, 0.0]},
              {'id': 'robot3', 'pose': [3.0, 7.0, 0.0]},
              {'id': 'robot4', 'pose': [6.0, 7.0, 0.0]}]
    pillar = [{'id': 'pillar', 'circle': {'center': [3.6, 2.3], 'radius': 0.5}}]
    world = World(_scenario(robots, obstacles=pillar), _params(method, dt))
    out: Dict[str, List] = {}
    for k in range(int(round(duration_s / world.params.step_s))):
        t = world.time_s
        cmds = {'robot1': (0.8, 0.1 * math.sin(3.0 * t), 0.0),     # into the pillar, sliding
                'robot2': (0.3 * math.cos(t), -0.6, 0.5),          # into the wall, along it
                'robot3': (0.9, 0.0, 0.0), 'robot4': (-0.9, 0.05, 0.0)}   # head on
        if 0.5 * duration_s < t <= 0.7 * duration_s:
            cmds['robot3'] = (-0.5, 0.0, 0.0)                      # back off, then again
            cmds['robot4'] = (0.5, 0.0, 0.0)
        for rid, twist in cmds.items():
            world.set_cmd_vel(rid, twist)
            world.set_joint_command(rid, velocity=(0.0, 0.0))
        world.step()
        _record(world, out)
        radii = np.array([r.radius for r in world.robots])
        out.setdefault('penetration', []).append(_max_penetration(world, radii))
    return _finish(world, out)


def _max_penetration(world: World, radii: np.ndarray) -> float:
    """Return the deepest overlap of a robot with a static shape or another robot, m."""
    from omni_mm.world import contacts
    pos = np.array([r.q[:2] for r in world.robots])
    d, _ = contacts.static_distances(pos, world._circles, world._boxes, world.scenario.size_m,
                                     world.scenario.walls)
    worst = float((radii[:, None] - d).max()) if d.size else -math.inf
    dist = np.linalg.norm(pos[:, None] - pos[None, :], axis=2)
    pair = radii[:, None] + radii[None, :] - dist
    np.fill_diagonal(pair, -math.inf)
    return max(worst, float(pair.max()))


def energy_drift(method: str, dt: float, duration_s: float = 10.0) -> float:
    """Return the largest |T(t) - T(0)| / T(0) of a frictionless robot under zero torque."""
    rp = load_default_robot_params('two_link')
    base = dataclasses.replace(rp.base, wheel_friction_nms=0.0)
    arm = dataclasses.replace(rp.arm, joint_friction_nms=(0.0, 0.0))
    world = World(_scenario([{'id': 'robot1', 'pose': [5.0, 5.0, 0.0]}]), _params(method, dt),
                  {'two_link': dataclasses.replace(rp, base=base, arm=arm)})
    r = world.robot('robot1')
    world.set_joint_command('robot1', effort=np.zeros(r.n_dof))
    # slow drift of the platform (it stays inside the room), fast spin of the arm
    r.qd[:] = [0.05, -0.03, 0.6, 2.0, -3.0]
    e0 = r.model.kinetic_energy(r.q, r.qd)
    worst = 0.0
    for _ in range(int(round(duration_s / world.params.step_s))):
        world.set_joint_command('robot1', effort=np.zeros(r.n_dof))
        world.step()
        r = world.robot('robot1')
        worst = max(worst, abs(r.model.kinetic_energy(r.q, r.qd) - e0) / e0)
    return worst


def run(name: str, method: str, dt: float) -> Dict[str, object]:
    """Return the record of the representative run ``name`` (one of :data:`RUNS`)."""
    if name == 'free_two_link':
        return free_run(method, dt, 'two_link')
    if name == 'free_three_link':
        return free_run(method, dt, 'three_link')
    if name == 'carry':
        return carry_run(method, dt)
    if name == 'contact':
        return contact_run(method, dt)
    raise ValueError(f'run: expected one of {list(RUNS)}, got {name!r}')


def compare(candidate: Dict[str, object], reference: Dict[str, object]) -> Dict[str, float]:
    """
    Return a candidate run's largest errors against the reference run.

    ``position_m`` over platform positions, end effectors and bar positions; ``angle_rad``
    over yaws, joint angles and bar yaws (wrapped); ``wrist_force_n`` over the wrist forces;
    ``collisions_equal`` 1.0 when every robot and object counted the same collisions;
    ``penetration_m`` the candidate's deepest overlap (contact run; 0 elsewhere).
    """
    q, q_ref = candidate['q'], reference['q']
    if not all(np.all(np.isfinite(candidate[k])) for k in ('q', 'ee', 'f_ee', 'bars')):
        return {'position_m': math.inf, 'angle_rad': math.inf, 'wrist_force_n': math.inf,
                'collisions_equal': 0.0, 'penetration_m': math.inf}
    pos_cols, ang_cols = [], []
    col = 0
    for n_arm in candidate['n_arm']:
        pos_cols += [col, col + 1]
        ang_cols += list(range(col + 2, col + 3 + n_arm))
        col += 3 + n_arm
    err_q = q - q_ref
    ang = np.abs(np.arctan2(np.sin(err_q[:, ang_cols]), np.cos(err_q[:, ang_cols])))
    pos = [np.abs(err_q[:, pos_cols]).max(), np.abs(candidate['ee'] - reference['ee']).max()]
    bars, bars_ref = candidate['bars'], reference['bars']
    if bars.size:
        db = bars - bars_ref
        pos.append(np.abs(np.delete(db, np.s_[2::3], axis=1)).max())
        ang = np.append(ang.max(), np.abs(np.arctan2(np.sin(db[:, 2::3]),
                                                     np.cos(db[:, 2::3]))).max())
    equal = (candidate['collisions'] == reference['collisions']
             and candidate['object_collisions'] == reference['object_collisions'])
    pen = candidate.get('penetration')
    return {'position_m': float(max(pos)), 'angle_rad': float(np.max(ang)),
            'wrist_force_n': float(np.abs(candidate['f_ee'] - reference['f_ee']).max()),
            'collisions_equal': 1.0 if equal else 0.0,
            'penetration_m': float(np.max(pen)) if pen is not None else 0.0}


def within(errors: Dict[str, float], name: str) -> bool:
    """
    Return whether the errors of :func:`compare` on run ``name`` meet the budget.

    :data:`TOLERANCE` (:data:`CONTACT_TOLERANCE` for the positions and angles of the contact
    run), the same collisions, and no interpenetration.
    """
    tol = dict(TOLERANCE, **CONTACT_TOLERANCE) if name == 'contact' else TOLERANCE
    return (errors['position_m'] <= tol['position_m']
            and errors['angle_rad'] <= tol['angle_rad']
            and errors['wrist_force_n'] <= tol['wrist_force_n']
            and errors['collisions_equal'] == 1.0 and errors['penetration_m'] <= 1e-9)


def table(candidates: List[Tuple[str, float]]) -> List[Dict[str, object]]:
    """
    Return one row per candidate: its worst errors and its energy drift.

    ``worst`` over the runs without contacts, ``contact`` the contact run's errors, ``runs``
    every run's, ``ok`` whether every run is :func:`within` the budget and the drift too.
    """
    refs = {name: run(name, *REFERENCE) for name in RUNS}
    rows = []
    for method, dt in candidates:
        worst: Dict[str, float] = {}
        per_run = {}
        ok = True
        for name in RUNS:
            try:
                with np.errstate(over='ignore', invalid='ignore'):     # a scheme diverging
                    errors = compare(run(name, method, dt), refs[name])
            except (FloatingPointError, ValueError, np.linalg.LinAlgError) as error:
                errors = {'position_m': math.inf, 'angle_rad': math.inf,
                          'wrist_force_n': math.inf, 'collisions_equal': 0.0,
                          'penetration_m': math.inf, 'failed': str(error)}
            per_run[name] = errors
            ok = ok and within(errors, name)
            if name == 'contact':
                continue
            for key, value in errors.items():
                if key == 'collisions_equal':
                    worst[key] = min(worst.get(key, 1.0), value)
                elif key != 'failed':
                    worst[key] = max(worst.get(key, -math.inf), value)
        drift = energy_drift(method, dt)
        rows.append({'method': method, 'dt': dt, 'worst': worst, 'contact': per_run['contact'],
                     'runs': per_run, 'energy_rel': drift,
                     'ok': ok and drift <= TOLERANCE['energy_rel']})
    return rows
