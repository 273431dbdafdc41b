# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""World step: servo, energy and momentum, collisions, actuator safety, carrying, determinism."""

import dataclasses
import json
import math

import numpy as np
from omni_mm import msgs
from omni_mm.world.error_budget import TOLERANCE
from omni_mm.world.params import WorldParams
from omni_mm.world.scenario import parse_scenario
from omni_mm.world.world import load_default_robot_params, World
import pytest

RP = load_default_robot_params('two_link')


def scenario(robots, objects=(), obstacles=(), size=(10.0, 10.0), walls=True, seed=1,
             goal=(9.0, 9.0), tol=0.5, events=(), sensors=None):
    data = {'name': 'test', 'seed': seed, 'time_limit_s': 100.0,
            'world': {'size_m': list(size), 'walls': walls, 'obstacles': list(obstacles)},
            'robots': [{'id': f'robot{i + 1}', 'pose': list(p)} for i, p in enumerate(robots)],
            'objects': list(objects), 'goal': {'position': list(goal), 'tolerance_m': tol},
            'events': list(events)}
    if sensors:
        data['sensors'] = sensors
    return parse_scenario(data, 'test', body_radius_m=RP.body_radius_m)


def run(world, steps, cmds=None):
    for _ in range(steps):
        for rid, twist in (cmds or {}).items():
            world.set_cmd_vel(rid, twist)
            world.set_joint_command(rid, velocity=np.zeros(2))
        world.step()


def speed(world, rid='robot1'):
    return float(np.linalg.norm(world.robot(rid).qd[:2]))


def test_velocity_servo_tracks_cmd_vel_in_base_link():
    w = World(scenario([(2.0, 2.0, math.pi / 2)]), WorldParams())
    run(w, 100, {'robot1': (0.5, 0.0, 0.0)})
    r = w.robot('robot1')
    np.testing.assert_allclose(r.twist_body(), [0.5, 0.0, 0.0], atol=1e-3)
    # facing +y: body x is world y; ramp 1.5 m/s^2 then 0.5 m/s for the rest of 2 s
    assert r.q[1] - 2.0 == pytest.approx(0.5 * 2.0 - 0.5 * 0.5 ** 2 / 1.5, abs=0.02)
    assert abs(r.q[0] - 2.0) < 1e-3
    assert np.all(np.abs(r.tau[:3]) <= RP.limits.max_axle_torque_nm + 1e-12)
    assert w.world_state()['robots'][0]['distance_m'] == pytest.approx(r.q[1] - 2.0, abs=1e-3)


def test_servo_torque_is_the_computed_torque_of_the_matrix_model():
    """The servo torque B^-1 (M qdd + n + D qd), qdd = K (ref - qd) + a_ref, is the matrix one."""
    p = WorldParams()
    w = World(scenario([(5.0, 5.0, 0.3)]), p)
    r = w.robot('robot1')
    m = r.model
    rng = np.random.default_rng(3)
    gain = np.array([p.servo_gain_platform_per_s] * 3 + [p.servo_gain_arm_per_s] * r.n_arm)
    for _ in range(100):
        r.q = rng.uniform(-3.0, 3.0, r.n_dof)
        r.qd = rng.uniform(-1.0, 1.0, r.n_dof)
        r.ref = rng.uniform(-1.0, 1.0, r.n_dof)
        ref_acc = rng.uniform(-2.0, 2.0, r.n_dof)
        qdd = gain * (r.ref - r.qd) + ref_acc
        generalized = (m.mass_matrix(r.q) @ qdd + m.nonlinear_terms(r.q, r.qd)
                       + m.friction_matrix() @ r.qd)
        expected = np.linalg.solve(m.input_matrix(r.q), generalized)
        np.testing.assert_allclose(w._servo(r, ref_acc.tolist()), expected, rtol=1e-12,
                                   atol=1e-10)


def test_ramp_and_saturation_clip_like_numpy():
    p = WorldParams()
    w = World(scenario([(5.0, 5.0, 0.0)]), p)
    r = w.robot('robot1')
    lim = r.limits
    rng = np.random.default_rng(4)
    dt = p.physics_dt_s
    for _ in range(100):
        scale = rng.choice([1e-4, 1.0])          # inside the rate limits, or clipped
        r.ref = rng.uniform(-scale, scale, r.n_dof)
        des = rng.uniform(-scale, scale, r.n_dof)
        delta = des - r.ref
        step = np.empty_like(delta)
        lin = math.hypot(delta[0], delta[1])
        step[:2] = delta[:2] * min(1.0, p.max_linear_accel_mps2 * dt / lin)
        a, j = p.max_angular_accel_radps2 * dt, p.max_joint_accel_radps2 * dt
        step[2] = np.clip(delta[2], -a, a)
        step[3:] = np.clip(delta[3:], -j, j)
        expected_ref = r.ref + step
        assert w._ramp(r, des, dt) == (step / dt).tolist()
        assert r.ref.tolist() == expected_ref.tolist()
        tau = rng.normal(scale=30.0, size=r.n_dof)
        expected = np.concatenate([
            np.clip(tau[:3], -lim.max_axle_torque_nm, lim.max_axle_torque_nm),
            np.clip(tau[3:], -lim.max_joint_torque_nm, lim.max_joint_torque_nm)])
        assert w._saturate(r, tau).tolist() == expected.tolist()


def _frictionless():
    base = dataclasses.replace(RP.base, wheel_friction_nms=0.0)
    arm = dataclasses.replace(RP.arm, joint_friction_nms=(0.0, 0.0))
    return dataclasses.replace(RP, base=base, arm=arm)


@pytest.mark.parametrize('method, dt, rel', [
    # the default scheme (rk2, 5 ms): within the error budget's energy bound
    (WorldParams().integrator, WorldParams().physics_dt_s, TOLERANCE['energy_rel']),
    # RK4 at 2 ms keeps it to 1e-6 over this second
    ('rk4', 0.002, 1e-6)])
def test_zero_torque_conserves_energy_without_friction(method, dt, rel):
    w = World(scenario([(5.0, 5.0, 0.0)]), WorldParams(integrator=method, physics_dt_s=dt),
              {'two_link': _frictionless()})
    r = w.robot('robot1')
    w.set_joint_command('robot1', effort=np.zeros(5))
    r.qd[:] = [0.1, -0.05, 0.3, 0.8, -0.6]
    e0 = r.model.kinetic_energy(r.q, r.qd)
    for _ in range(50):
        w.set_joint_command('robot1', effort=np.zeros(5))
        w.step()
    assert r.model.kinetic_energy(r.q, r.qd) == pytest.approx(e0, rel=rel)


def test_robot_robot_contact_conserves_momentum_and_counts_both():
    w = World(scenario([(3.0, 5.0, 0.0), (4.0, 5.0, 0.0)]), WorldParams(),
              {'two_link': _frictionless()})
    a, b = w.robot('robot1'), w.robot('robot2')
    a.qd[0], b.qd[0] = 0.6, -0.2
    p0 = a.qd[0] + b.qd[0]
    for _ in range(40):
        for rid in ('robot1', 'robot2'):
            w.set_joint_command(rid, effort=np.zeros(5))
        w.step()
        assert np.linalg.norm(a.q[:2] - b.q[:2]) >= 2 * RP.body_radius_m - 1e-9
    assert a.qd[0] + b.qd[0] == pytest.approx(p0, abs=1e-9)
    assert w.tracker.collisions == {'robot1': 1, 'robot2': 1}


def test_obstacle_collision_counted_once_per_contact_no_interpenetration():
    obstacles = [{'id': 'pillar', 'circle': {'center': [4.0, 2.0], 'radius': 0.5}}]
    w = World(scenario([(2.0, 2.0, 0.0)], obstacles=obstacles), WorldParams())
    run(w, 150, {'robot1': (0.5, 0.0, 0.0)})                # drive in, keep pushing
    r = w.robot('robot1')
    assert np.linalg.norm(r.q[:2] - [4.0, 2.0]) >= 0.8 - 1e-9
    assert w.tracker.collisions['robot1'] == 1
    assert w.tracker.touching('robot1') == ['obstacle:pillar']
    assert np.all(np.abs(r.tau[:3]) <= RP.limits.max_axle_torque_nm + 1e-12)
    run(w, 60, {'robot1': (-0.5, 0.0, 0.0)})                # back off
    run(w, 100, {'robot1': (0.5, 0.0, 0.0)})                # and again
    state = w.world_state()['robots'][0]
    assert state['collisions'] == 2
    assert state['min_clearance_m'] == pytest.approx(0.0, abs=1e-3)


def test_command_timeout_stops_within_one_step():
    p = WorldParams(cmd_timeout_s=0.5)
    w = World(scenario([(2.0, 5.0, 0.0)]), p)
    run(w, 50, {'robot1': (0.6, 0.0, 0.0)})
    t_last = w.time_s - p.step_s                            # receipt of the last command
    v_before = speed(w)
    while w.time_s - t_last <= p.cmd_timeout_s + 1e-9:
        w.step()
        assert not w.robot('robot1').timed_out
    speeds = []
    for _ in range(40):
        w.step()
        speeds.append(speed(w))
    r = w.robot('robot1')
    assert r.timed_out and r.command_timeouts == 1
    assert speeds[0] < v_before - 0.5 * p.max_linear_accel_mps2 * p.step_s  # braking at once
    assert np.all(np.diff(speeds) <= 1e-9)
    assert speeds[-1] < 1e-3                                # stopped at the ramp's rate


@pytest.mark.parametrize('kind, value, reason', [
    ('twist', (math.nan, 0.0, 0.0), 'not finite'),
    ('twist', (0.0, math.inf, 0.0), 'not finite'),
    ('twist', (1.2, 0.0, 0.0), 'speed'),
    ('twist', (0.0, 0.0, 2.5), 'yaw rate'),
    ('velocity', (0.0, 3.0), 'velocity[1]'),
    ('velocity', (0.0,), '1 velocities'),
    ('effort', (0.0, 0.0, 6.0, 0.0, 0.0), 'effort[2]'),
    ('effort', (0.0, 0.0, 0.0, math.nan, 0.0), 'not finite'),
])
def test_bad_commands_are_rejected_and_robot_holds(kind, value, reason):
    w = World(scenario([(2.0, 5.0, 0.0)]), WorldParams())
    run(w, 40, {'robot1': (0.5, 0.0, 0.0)})
    if kind == 'twist':
        why = w.set_cmd_vel('robot1', value)
    else:
        why = w.set_joint_command('robot1', **{kind: value})
    assert why is not None and reason in why
    for _ in range(40):
        w.step()
    state = w.world_state()['robots'][0]
    assert state['commands_rejected'] == 1 and reason in state['last_rejection']
    assert speed(w) < 1e-3                                  # held still
    assert w.set_cmd_vel('robot1', (0.3, 0.0, 0.0)) is None


def test_estop_stops_whatever_is_commanded():
    w = World(scenario([(2.0, 5.0, 0.0)]), WorldParams())
    run(w, 40, {'robot1': (0.5, 0.0, 0.0)})
    w.set_estop('robot1', True)
    run(w, 40, {'robot1': (0.5, 0.0, 0.0)})
    assert speed(w) < 1e-3
    assert w.grasp('robot1', True) == (False, 'robot1 is e-stopped')
    w.set_estop('robot1', False)
    run(w, 60, {'robot1': (0.5, 0.0, 0.0)})
    assert speed(w) == pytest.approx(0.5, abs=1e-3)


def _pair(goal=(9.0, 9.0), tol=0.5, obstacles=(), params=WorldParams()):
    """Two robots facing each other, a two-carrier bar lying between their end effectors."""
    robots = [(3.0, 5.0, 0.0), (5.3, 5.0, math.pi)]
    probe = World(scenario(robots), WorldParams())
    e1, e2 = probe.robot('robot1').ee(), probe.robot('robot2').ee()
    c, d = (e1 + e2) / 2.0, e2 - e1
    bar = {'id': 'bar1', 'pose': [float(c[0]), float(c[1]), math.atan2(d[1], d[0])],
           'length_m': float(np.linalg.norm(d)), 'mass_kg': 6.0, 'carriers': 2}
    return World(scenario(robots, objects=[bar], goal=goal, tol=tol, obstacles=obstacles),
                 params)


def test_one_robot_cannot_drag_a_two_carrier_bar():
    w = _pair()
    ok, msg = w.grasp('robot1', True)
    assert ok and '1/2' in msg
    bar0 = w.bars[0].pose.copy()
    run(w, 100, {'robot1': (-0.3, 0.0, 0.0)})               # pull away for 2 s
    np.testing.assert_array_equal(w.bars[0].pose, bar0)
    r = w.robot('robot1')
    # held back: the arm straightens (about 0.2 m) and the spring stretches, then it stalls
    assert abs(r.q[0] - 3.0) < 0.4 and speed(w) < 0.01
    assert np.linalg.norm(r.f_ee) > 50.0 and r.f_ee[0] > 0.0
    assert not w.bars[0].lifted


def test_carried_bar_internal_force_rest_and_opposing_pulls():
    w = _pair()
    assert w.grasp('robot1', True)[0] and w.grasp('robot2', True)[0]
    assert w.bars[0].lifted
    run(w, 100, {'robot1': (0.0, 0.0, 0.0), 'robot2': (0.0, 0.0, 0.0)})
    assert w.bars[0].internal_force_n < 1.0
    # both back away (body -x): they pull apart; the velocity-servoed arms yield until they
    # straighten, then the tension builds
    run(w, 80, {'robot1': (-0.2, 0.0, 0.0), 'robot2': (-0.2, 0.0, 0.0)})
    assert w.bars[0].internal_force_n > 30.0
    state = msgs.decode('world_state', json.dumps(w.world_state()))
    assert state.objects[0].internal_force_n > 30.0
    assert state.objects[0].carried_by == ['robot1', 'robot2']


def test_carried_bar_moves_with_both_and_is_delivered():
    w = _pair(goal=(4.15 + 0.8, 5.0), tol=0.3)
    w.grasp('robot1', True)
    w.grasp('robot2', True)
    x0 = w.bars[0].pose[0]
    run(w, 100, {'robot1': (0.4, 0.0, 0.0), 'robot2': (-0.4, 0.0, 0.0)})   # both toward +x
    bar = w.bars[0]
    # the bar follows the platforms, lagging by the compliance of the velocity-servoed arms
    assert bar.pose[0] - x0 > 0.5
    assert bar.pose[0] - x0 == pytest.approx(w.robot('robot1').q[0] - 3.0, abs=0.15)
    assert bar.internal_force_n < 10.0
    assert bar.delivered and 0.0 < bar.delivery_time_s <= w.time_s
    assert w.grasp('robot1', False)[0] and not bar.lifted


def test_grasp_refused_out_of_reach_and_taken():
    w = _pair()
    w.robot('robot1').q[0] -= 0.5
    ok, msg = w.grasp('robot1', True)
    assert not ok and 'tolerance' in msg
    assert w.grasp('robot2', True)[0]
    ok, msg = w.grasp('robot2', True)       # idempotent: a respawned agent asks again
    assert ok and 'already grasps' in msg and w.robot('robot2').grasp is not None
    assert w.grasp('robot1', False) == (False, 'robot1 is not grasping anything')


def test_scripted_event_adds_and_removes_obstacle():
    events = [{'id': 'wall', 'trigger': {'time_s': 0.5}, 'action': 'add_obstacle',
               'obstacle': {'circle': {'center': [0.0, 0.0], 'radius': 0.3}},
               'relative_to': {'object': 'bar1', 'ahead_m': 1.0}},
              {'id': 'gone', 'trigger': {'time_s': 1.0}, 'action': 'remove_obstacle',
               'target': 'wall'}]
    bar = {'id': 'bar1', 'pose': [5.0, 2.0, 0.0], 'length_m': 1.0, 'mass_kg': 3.0,
           'carriers': 2}
    w = World(scenario([(1.0, 1.0, 0.0)], objects=[bar], goal=(9.0, 2.0), events=events),
              WorldParams())
    run(w, 26)
    assert w.events_fired == ['wall']
    assert w.world_state()['obstacles'][-1]['center'] == pytest.approx([6.0, 2.0])
    run(w, 25)
    assert w.events_fired == ['wall', 'gone'] and w.obstacles == []


def test_relative_event_box_is_placed_and_turned_in_the_object_to_goal_frame():
    # goal straight up from the bar: the frame's x axis is world +y; a wall across it
    events = [{'id': 'door', 'trigger': {'time_s': 0.1}, 'action': 'add_obstacle',
               'obstacle': {'box': {'center': [0.0, 0.5], 'size': [0.2, 3.0], 'yaw': 0.0}},
               'relative_to': {'object': 'bar1', 'ahead_m': 2.0, 'lateral_m': 0.0}}]
    bar = {'id': 'bar1', 'pose': [5.0, 2.0, 0.0], 'length_m': 1.0, 'mass_kg': 3.0,
           'carriers': 2}
    w = World(scenario([(1.0, 1.0, 0.0)], objects=[bar], goal=(5.0, 9.0), events=events),
              WorldParams())
    run(w, 6)
    door = w.obstacles[-1]
    # 2.0 ahead (+y), 0.5 to the left of the frame (-x)
    assert door.center == pytest.approx((4.5, 4.0))
    assert door.yaw == pytest.approx(math.pi / 2)


def test_an_event_obstacle_waits_until_no_robot_stands_where_it_appears():
    # a wall due at 0.1 s right across the robot at (6, 2): it does not appear on the robot
    # (which would count as a collision it could not avoid); once the robot has moved off,
    # it appears at the next step, placed anew relative to the object
    events = [{'id': 'wall', 'trigger': {'time_s': 0.1}, 'action': 'add_obstacle',
               'obstacle': {'box': {'center': [0.0, 0.0], 'size': [0.2, 1.0], 'yaw': 0.0}},
               'relative_to': {'object': 'bar1', 'ahead_m': 1.0}}]
    bar = {'id': 'bar1', 'pose': [5.0, 2.0, 0.0], 'length_m': 1.0, 'mass_kg': 3.0,
           'carriers': 2}
    w = World(scenario([(6.0, 2.3, 0.0)], objects=[bar], goal=(9.0, 2.0), events=events),
              WorldParams())
    run(w, 10)
    assert w.events_fired == [] and w.obstacles == []
    assert w.world_state()['robots'][0]['collisions'] == 0
    w.robot('robot1').q[1] = 4.0          # moved away (teleported for the test)
    run(w, 1)
    assert w.events_fired == ['wall']
    assert w.obstacles[-1].center == pytest.approx((6.0, 2.0))
    assert w.world_state()['robots'][0]['collisions'] == 0
    # nor beside a robot (within event_clearance_m), nor across a carried bar
    w = World(scenario([(6.0, 2.3, 0.0)], objects=[bar], goal=(9.0, 2.0), events=events),
              WorldParams())
    robot = w.robot('robot1')
    robot.q[:2] = (6.1 + robot.radius + 0.05, 2.0)    # 5 cm off the wall's face
    run(w, 10)                                        # (due from 0.1 s)
    assert w.time_s > 0.1 and w.events_fired == []
    robot.q[:2] = (6.1 + robot.radius + 0.15, 2.0)    # 15 cm off: it appears
    run(w, 1)
    assert w.events_fired == ['wall']
    long_bar = dict(bar, length_m=2.4)                # from x = 3.8 to 6.2, across x = 6
    w = World(scenario([(8.0, 5.0, 0.0)], objects=[long_bar], goal=(9.0, 2.0), events=events),
              WorldParams())
    w.bars[0].lifted = True                           # test set-up: carried there
    run(w, 10)
    assert w.time_s > 0.1 and w.events_fired == []
    w.bars[0].lifted = False
    run(w, 1)
    assert w.events_fired == ['wall']


def _sonar_driven_run(seed, steps=60):
    """Run a trivial sonar-reactive controller; return the world_state JSON sequence."""
    obstacles = [{'id': 'pillar', 'circle': {'center': [4.5, 5.0], 'radius': 0.4}}]
    w = World(scenario([(2.0, 5.0, 0.0), (2.0, 7.0, 0.0)], obstacles=obstacles, seed=seed,
                       sensors={'sonar': {'noise_std_m': 0.05}}), WorldParams())
    out = []
    for _ in range(steps):
        ranges = w.sonar()
        for i, rid in enumerate(w.robot_ids):
            front = ranges[i, 0] if math.isfinite(ranges[i, 0]) else 3.0
            w.set_cmd_vel(rid, (min(0.5, 0.2 * front), 0.0, 0.0))
        w.step()
        out.append(json.dumps(w.world_state(), sort_keys=True))
    return out


def test_determinism_same_seed_identical_different_seed_differs():
    a, b, c = _sonar_driven_run(1), _sonar_driven_run(1), _sonar_driven_run(2)
    assert a == b
    assert a != c


def test_reset_restores_initial_state():
    w = World(scenario([(2.0, 5.0, 0.0)]), WorldParams())
    first = json.dumps(w.world_state())
    run(w, 20, {'robot1': (0.5, 0.0, 0.0)})
    w.reset()
    assert json.dumps(w.world_state()) == first


def test_contact_broadphase_changes_nothing():
    # Robots driven into a pillar, a box, a floor bar, a wall and each other: skipping the
    # contact resolution of sub-steps where nothing can touch gives bit-identical trajectories.
    obstacles = [{'id': 'pillar', 'circle': {'center': [4.0, 2.0], 'radius': 0.5}},
                 {'id': 'crate', 'box': {'center': [2.0, 7.5], 'size': [1.0, 0.6], 'yaw': 0.4}}]
    objects = [{'id': 'bar1', 'pose': [7.0, 7.0, 0.3], 'length_m': 1.5, 'mass_kg': 4.0,
                'carriers': 2}]
    cmds = {'robot1': (0.5, 0.0, 0.1), 'robot2': (0.05, 0.5, 0.0), 'robot3': (0.1, 0.5, 0.0),
            'robot4': (0.0, -0.5, 0.2), 'robot5': (-0.5, 0.1, 0.0)}
    worlds = []
    for broadphase in (True, False):
        w = World(scenario([(3.0, 2.0, 0.0), (2.0, 6.5, 0.0), (6.0, 5.0, 0.0), (6.0, 5.9, 0.0),
                            (0.6, 4.0, 0.0)], objects=objects, obstacles=obstacles),
                  WorldParams())
        w.contact_broadphase = broadphase
        for k in range(160):
            run(w, 1, {rid: v if (k // 40) % 2 == 0 else tuple(-x for x in v)
                       for rid, v in cmds.items()})
        worlds.append(w)
    fast, slow = worlds
    for a, b in zip(fast.robots, slow.robots):
        np.testing.assert_array_equal(a.q, b.q)
        np.testing.assert_array_equal(a.qd, b.qd)
    assert fast.tracker.collisions == slow.tracker.collisions
    assert min(slow.tracker.collisions.values()) >= 1  # every robot made a contact


def test_a_bar_put_down_against_its_carrier_is_no_collision_but_driving_into_it_is():
    w = _pair()
    assert w.grasp('robot1', True)[0] and w.grasp('robot2', True)[0]
    # test set-up: the lifted bar swung across robot2's footprint (lifted bars touch nothing)
    r2 = w.robot('robot2')
    w.bars[0].pose[:] = (r2.q[0], r2.q[1], math.pi / 2)
    assert w.grasp('robot1', False)[0] and w.grasp('robot2', False)[0]
    w.step()
    assert 'object:bar1' in w.tracker.touching('robot2')
    assert w.tracker.collisions['robot2'] == 0
    # robot2 faces -x; the contact resolver put it on one side of the bar: away is that side
    away = math.copysign(1.0, r2.q[0] - w.bars[0].pose[0])
    run(w, 100, {'robot2': (-0.4 * away, 0.0, 0.0)})     # backs off the bar
    assert w.tracker.touching('robot2') == []
    run(w, 150, {'robot2': (0.4 * away, 0.0, 0.0)})      # and drives back into it
    assert w.tracker.collisions['robot2'] == 1


def test_touching_the_bar_just_let_go_is_handling_within_the_release_grace():
    # a carrier stepping back from the bar it has just put down may touch it again within
    # release_grace_s (still handling it); a touch after that counts
    w = _pair()
    grace = w.params.release_grace_s
    dt = w.params.step_s
    assert w.grasp('robot1', True)[0] and w.grasp('robot2', True)[0]
    r2 = w.robot('robot2')
    w.bars[0].pose[:] = (r2.q[0], r2.q[1], math.pi / 2)
    assert w.grasp('robot1', False)[0] and w.grasp('robot2', False)[0]
    w.step()
    away = math.copysign(1.0, r2.q[0] - w.bars[0].pose[0])
    released = w.time_s
    for _ in range(int(grace / dt)):                          # off it
        run(w, 1, {'robot2': (-0.4 * away, 0.0, 0.0)})
        if not w.tracker.touching('robot2'):
            break
    assert w.tracker.touching('robot2') == []
    for _ in range(int(grace / dt)):                          # and back against it at once
        run(w, 1, {'robot2': (0.4 * away, 0.0, 0.0)})
        if w.tracker.touching('robot2'):
            break
    assert 'object:bar1' in w.tracker.touching('robot2')
    assert w.time_s - released <= grace
    assert w.tracker.collisions['robot2'] == 0
    run(w, int(1.5 * grace / dt), {'robot2': (-0.4 * away, 0.0, 0.0)})
    run(w, int(2.0 * grace / dt), {'robot2': (0.4 * away, 0.0, 0.0)})   # much later: counts
    assert w.tracker.collisions['robot2'] == 1


def test_a_carried_bar_passing_through_an_obstacle_or_a_wall_is_counted_once_per_contact():
    # lifted bars are not stopped by anything (a rigid body moved by its holders' springs);
    # their touches are counted per object, rising edges, and reported in world_state
    pillar = {'id': 'pillar', 'circle': {'center': [4.15, 8.0], 'radius': 0.3}}
    w = _pair(obstacles=[pillar])
    assert w.grasp('robot1', True)[0] and w.grasp('robot2', True)[0] and w.bars[0].lifted
    home = w.bars[0].pose.copy()
    w._object_contacts_update()
    assert w.tracker.object_collisions == {'bar1': 0}
    w.bars[0].pose[:] = (4.15, 8.0, math.pi / 2)       # test set-up: swung across the pillar
    w._object_contacts_update()
    w._object_contacts_update()                         # still touching: the same contact
    assert w.tracker.object_collisions['bar1'] == 1
    assert w.tracker.object_touching('bar1') == ['obstacle:pillar']
    state = w.world_state()
    msgs.encode('world_state', state)               # valid against its schema
    assert state['objects'][0]['collisions'] == 1
    assert state['objects'][0]['touching'] == ['obstacle:pillar']
    w.bars[0].pose[:] = home
    w._object_contacts_update()
    assert w.tracker.object_touching('bar1') == []
    w.bars[0].pose[:] = (4.15, 9.5, math.pi / 2)        # across the top wall (y = 10)
    w._object_contacts_update()
    assert w.tracker.object_collisions['bar1'] == 2
    assert w.tracker.object_touching('bar1') == ['wall:top']
    # a robot's collisions are unchanged by its bar's
    assert w.tracker.collisions == {'robot1': 0, 'robot2': 0}


NO_CIRCLES = (np.zeros((0, 2)), np.zeros(0))
NO_BOXES = (np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0))


def _kinetic(vel, mass, inertia):
    return 0.5 * mass * float(vel[:2] @ vel[:2]) + 0.5 * inertia * vel[2] ** 2


def test_a_lifted_bar_flat_against_a_wall_is_stopped_there_and_slides_along_it():
    from omni_mm.world.contacts import resolve_bar
    mass, length = 6.0, 1.6
    inertia = mass * length ** 2 / 12.0
    # 2 cm from the top wall (y = 10), 3 cm half-width: 1 cm in, closing at 0.5 m/s
    pose, vel = np.array([5.0, 9.98, 0.0]), np.array([0.3, 0.5, 0.0])
    assert resolve_bar(pose, vel, length, 0.03, mass, inertia, NO_CIRCLES, NO_BOXES,
                       (10.0, 10.0), True, np.ones(4, dtype=bool))
    # out along the normal; stopped at its middle: no spin, the slide along the wall kept
    np.testing.assert_allclose(pose, [5.0, 9.97, 0.0], atol=1e-12)
    np.testing.assert_allclose(vel, [0.3, 0.0, 0.0], atol=1e-12)
    # leaving the wall it is not held back; a wall masked off (a bar on the floor) is passed
    vel = np.array([0.3, -0.5, 0.0])
    resolve_bar(pose, vel, length, 0.03, mass, inertia, NO_CIRCLES, NO_BOXES,
                (10.0, 10.0), True, np.ones(4, dtype=bool))
    np.testing.assert_allclose(vel, [0.3, -0.5, 0.0])
    pose, vel = np.array([5.0, 9.98, 0.0]), np.array([0.3, 0.5, 0.0])
    assert not resolve_bar(pose, vel, length, 0.03, mass, inertia, NO_CIRCLES, NO_BOXES,
                           (10.0, 10.0), True, np.zeros(4, dtype=bool))
    np.testing.assert_allclose(vel, [0.3, 0.5, 0.0])


def test_a_lifted_bar_struck_at_one_end_takes_the_inelastic_impulse_of_a_rigid_rod():
    from omni_mm.world.contacts import resolve_bar
    mass, length = 6.0, 1.6
    inertia = mass * length ** 2 / 12.0
    # a crate whose lower left corner is 2 cm above the bar's right end (5.8, 5): only that
    # end is within the 3 cm half-width. Moving up at 0.5 m/s, the impulse j along n = -y
    # at r = (0.8, 0) stops that end: j = v / (1/m + r^2/I), v_y = v - j/m, w = -j r/I
    crate = (np.array([[6.1, 5.32]]), np.array([[0.3, 0.3]]), np.array([0.0]))
    pose, vel = np.array([5.0, 5.0, 0.0]), np.array([0.0, 0.5, 0.0])
    before = _kinetic(vel, mass, inertia)
    assert resolve_bar(pose, vel, length, 0.03, mass, inertia, NO_CIRCLES, crate,
                       (10.0, 10.0), True, np.ones(5, dtype=bool))
    j = 0.5 / (1.0 / mass + 0.8 ** 2 / inertia)
    np.testing.assert_allclose(vel, [0.0, 0.5 - j / mass, -j * 0.8 / inertia], atol=1e-12)
    assert vel[1] + 0.8 * vel[2] == pytest.approx(0.0, abs=1e-12)     # the end's approach
    np.testing.assert_allclose(pose, [5.0, 4.99, 0.0], atol=1e-12)
    # perfectly inelastic: the energy lost is the closing end's, v^2 / 2 over 1/m + r^2/I
    assert before - _kinetic(vel, mass, inertia) == pytest.approx(0.5 * j * 0.5, rel=1e-12)


def test_a_lifted_bar_resolved_against_random_contacts_never_gains_energy_and_ends_outside():
    from omni_mm.world.contacts import axis_points, resolve_bar, static_distances
    rng = np.random.default_rng(7)
    mass, length, hw = 6.0, 1.6, 0.03
    inertia = mass * length ** 2 / 12.0
    pillar = (np.array([[5.0, 5.0]]), np.array([0.3]))
    mask = np.ones(5, dtype=bool)
    touched, worst = 0, -math.inf
    for _ in range(300):
        yaw = rng.uniform(-math.pi, math.pi)
        # the bar's centre placed so a point of its axis lies just inside the pillar's skin
        s = rng.uniform(-0.5, 0.5) * length
        bearing = rng.uniform(-math.pi, math.pi)
        contact = np.array([5.0, 5.0]) + (0.3 + hw - rng.uniform(0.0, 0.01)) * np.array(
            [math.cos(bearing), math.sin(bearing)])
        pose = np.array([*(contact - s * np.array([math.cos(yaw), math.sin(yaw)])), yaw])
        vel = rng.normal(0.0, 0.5, 3)
        before = _kinetic(vel, mass, inertia)
        touched += resolve_bar(pose, vel, length, hw, mass, inertia, pillar, NO_BOXES,
                               (10.0, 10.0), True, mask)
        assert _kinetic(vel, mass, inertia) <= before + 1e-12
        u = np.array([math.cos(pose[2]), math.sin(pose[2])])
        d, _ = static_distances(axis_points(pose[:2] - 0.5 * length * u,
                                            pose[:2] + 0.5 * length * u), pillar, NO_BOXES,
                                (10.0, 10.0), False)
        worst = max(worst, hw - d.min())
    assert touched > 250 and worst <= 1e-9


def test_a_team_driving_its_bar_into_a_pillar_is_stopped_by_it_and_feels_it():
    # the pair carries its bar (y = 5) up into a pillar centred on it (robots 1.15 m to its
    # sides pass by): the bar stops at the pillar (turning on it, frictionless) and the
    # holders' grasp springs take the push; with carried_contacts: pass it goes through.
    # Counted either way
    pillar = {'id': 'pillar', 'circle': {'center': [4.15, 6.0], 'radius': 0.2}}
    up = {'robot1': (0.0, 0.3, 0.0), 'robot2': (0.0, -0.3, 0.0)}    # robot2 faces -x
    bars = []
    for mode, broadphase in (('stop', True), ('pass', True), ('stop', False)):
        # (the end-to-end tests' steps: a quarter of the sub-steps)
        w = _pair(obstacles=[pillar], params=WorldParams(carried_contacts=mode, step_s=0.05,
                                                         physics_dt_s=0.005))
        w.contact_broadphase = broadphase
        assert w.grasp('robot1', True)[0] and w.grasp('robot2', True)[0]
        deepest, force = math.inf, 0.0
        for _ in range(int(5.0 / w.params.step_s)):
            run(w, 1, up)
            bar = w.bars[0]
            u = np.array([math.cos(bar.pose[2]), math.sin(bar.pose[2])])
            c = np.array([4.15, 6.0]) - bar.pose[:2]
            gap = float(np.linalg.norm(c - np.clip(c @ u, -0.8, 0.8) * u)) - 0.2 - 0.03
            deepest = min(deepest, gap)
            force = max(force, float(np.linalg.norm(w.robot('robot1').f_ee)))
        bars.append(w.bars[0])
        assert w.tracker.object_collisions['bar1'] == 1
        if mode == 'stop':
            # (the axis sampled every 5 cm: the pillar's skin may bulge in between, by
            # 0.2 - sqrt(0.2^2 - 0.025^2) = 1.6 mm)
            assert deepest > -2e-3 and w.bars[0].pose[1] < 5.8
            assert force > 40.0                 # pushing on for 2 s against the pillar
        else:
            assert deepest < -0.1 and w.bars[0].pose[1] > 6.3 and force < 10.0
    # skipping the sub-steps where the bar cannot reach the pillar yet changes nothing
    np.testing.assert_array_equal(bars[0].pose, bars[2].pose)
    np.testing.assert_array_equal(bars[0].vel, bars[2].vel)


def test_a_carried_bar_passes_over_a_bar_on_the_floor_and_a_bar_on_the_floor_touches_nothing():
    from omni_mm.world.contacts import ContactTracker
    tracker = ContactTracker(['robot1'])
    floor = (np.array([[5.0, 5.0]]), np.array([[1.0, 0.02]]), np.array([0.0]))
    nothing = (np.zeros((0, 2)), np.zeros(0))
    across = {'bar1': (np.array([5.0, 4.0]), np.array([5.0, 6.0]))}
    counted = np.array([True])
    tracker.update_objects(across, 0.02, ['object:bar2'], nothing, floor, (10.0, 10.0),
                           False, 0.005, ~counted)
    assert tracker.object_collisions == {'bar1': 0} and tracker.object_touching('bar1') == []
    tracker.update_objects(across, 0.02, ['obstacle:crate'], nothing, floor, (10.0, 10.0),
                           False, 0.005, counted)
    assert tracker.object_collisions == {'bar1': 1}
    tracker.update_objects({}, 0.02, ['obstacle:crate'], nothing, floor, (10.0, 10.0),
                           False, 0.005, counted)                # put down: no longer watched
    assert tracker.object_touching('bar1') == []


def test_touching_the_bar_one_holds_is_handling_not_a_collision():
    w = _pair()
    assert w.grasp('robot1', True)[0] and not w.bars[0].lifted      # 1 of 2 carriers
    r1 = w.robot('robot1')
    # test set-up: the bar on the floor moved against robot1's footprint (its grasp holds)
    w.bars[0].pose[:] = (r1.q[0] + 0.3, r1.q[1], math.pi / 2)
    w._update_bar_boxes()
    w.step()
    assert 'object:bar1' in w.tracker.touching('robot1')
    assert w.tracker.collisions['robot1'] == 0
    run(w, 250, {'robot2': (0.4, 0.0, 0.0)})        # robot2 (facing -x) drives into it
    assert w.tracker.collisions['robot2'] >= 1
