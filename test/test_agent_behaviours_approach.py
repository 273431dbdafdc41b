# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""The behaviour machine approaching an end, grasping and releasing (no ROS)."""

import dataclasses
import math

from behaviour_helpers import (
    approach_memory, at, bar, END0, FOLLOWER, GRASP, LEADER, machine, REACH, snap, TAKEN_END)
import numpy as np
from omni_mm import msgs
from omni_mm.agent.perception import ObjectView
from omni_mm.resources import config_path
import pytest


@pytest.mark.parametrize('robot_y, side', [(-1.5, -1.0), (3.5, 1.0)])
def test_a_middle_grasp_point_is_approached_across_the_axis_from_the_robots_side(robot_y, side):
    # a three-carrier bar along x: ends (4.2, 1) and (5.8, 1), middle (5, 1); the standoff of
    # the middle point is beside the bar, on the robot's side (it used to be on the bar itself)
    points = ((4.2, 1.0), (5.0, 1.0), (5.8, 1.0))
    view = ObjectView(object_id='bar1', pose=(5.0, 1.0, 0.0), carriers=3, grasp_points=points,
                      taken=(False, False, False), age_s=0.0, distance_m=3.0, nearest_free=1)
    middle = dataclasses.replace(LEADER, grasp_index=1, grasp_point=points[1], role='follower',
                                 partners=('robot2', 'robot3'), phase='approach')
    m = machine()
    pose = (5.3, robot_y, 0.0)
    refs = [m.step(0.1 * k, snap(t=0.1 * k, pose=pose, objects=[view]), middle).reference
            for k in range(3)]
    assert m.state == 'approach'
    target = np.array(refs[-1].base_target)
    assert target[0] == pytest.approx(5.0, abs=1e-9)
    assert side * (target[1] - 1.0) > 0.3            # across the axis, on the robot's side
    # the side is kept even if the robot crosses over during the approach
    crossed = (5.3, 2.0 - robot_y, 0.0)
    m.step(0.4, snap(t=0.4, pose=crossed, objects=[view]), middle)
    later = m.step(0.5, snap(t=0.5, pose=crossed, objects=[view]), middle).reference
    assert np.array(later.base_target) == pytest.approx(target)


@pytest.mark.parametrize('start', [(2.0, 1.2), (2.0, 0.7), (5.0, 3.0), (5.0, -1.0), (8.0, 1.5),
                                   (3.0, 2.5), (7.0, -0.5), (5.68, 2.87), (5.75, -0.85)])
def test_the_way_to_a_far_end_keeps_clear_of_the_object_on_the_floor(start):
    # a bar on the floor from (4.2, 1) to (5.8, 1), the robot going to its +x end from all
    # around (beyond the other end too): every leg before the last keeps approach.clearance_m
    # from the bar, the last (from beside the standoff to the standoff on the axis) stays as
    # far beyond the end as the standoff. (5.68, 2.87) and (5.75, -0.85): the straight way
    # passes the end 0.56 and 0.57 m off, closer than the standoff (0.6 m): it went straight
    # when it passed 0.9 standoff off, 0.19 m between the platform's edge and the bar's
    # (close enough to touch a bar on the floor approaching its end)
    from omni_mm.agent.behaviour.geometry import segment_gap as _segment_gap
    m = machine()
    task = dataclasses.replace(LEADER, phase='approach', grasp_index=1, grasp_point=(5.8, 1.0))
    pose = (start[0], start[1], 0.0)
    m.step(0.0, snap(t=0.0, pose=pose, objects=[bar()]), task)
    m.step(0.1, snap(t=0.1, pose=pose, objects=[bar()]), task)
    assert m.state == 'approach'
    standoff = np.array((5.8 + REACH, 1.0))
    via = approach_memory(m).approach_via or ()
    way = [np.array(start)] + [np.array(v) for v in via] + [standoff]
    ends = (np.array((4.2, 1.0)), np.array((5.8, 1.0)))
    clearance = m.params.approach.clearance_m
    for a, b in zip(way[:-2], way[1:-1]):
        assert _segment_gap(a, b, *ends) >= clearance - 1e-9, (start, way)
    assert _segment_gap(way[-2], way[-1], *ends) >= REACH - 1e-6, (start, way)


@pytest.mark.parametrize('offset, passed', [(0.5, False), (0.25, True)])
def test_a_way_point_the_platform_is_held_off_is_passed_once_it_comes_no_nearer(offset,
                                                                                passed):
    # going round the bar on the floor, an obstacle's repulsion holds the platform 0.25 m off
    # the way point (a crate beside the point beside the standoff; without this rule the
    # robot stands there to the time limit): within approach.standoff_reached_m and no nearer
    # for half motion.progress_window_s, the next point is taken. Farther off, it keeps heading
    # there
    m = machine()
    task = dataclasses.replace(LEADER, phase='approach', grasp_index=1, grasp_point=(5.8, 1.0))
    start = (2.0, 1.2, 0.0)
    m.step(0.0, snap(t=0.0, pose=start, objects=[bar()]), task)
    m.step(0.1, snap(t=0.1, pose=start, objects=[bar()]), task)
    route = approach_memory(m).approach_via
    assert route is not None and len(route) == 2
    first = np.array(route[0])
    window = m.params.motion.progress_window_s
    since = m.m.since_s
    pose = (float(first[0] + offset), float(first[1]), 0.0)
    # held 0.6 of the window: past the half, before the avoidance would take over (a new
    # approach plans its way again: since_s tells it did not)
    for k in range(int(round(0.6 * window / 0.1))):
        t = 0.2 + 0.1 * k
        m.step(t, snap(t=t, pose=pose, objects=[bar()]), task)
        if passed and t < 0.2 + 0.45 * window:
            assert approach_memory(m).approach_via == route, t
    assert m.state == 'approach' and m.m.since_s == since
    assert approach_memory(m).approach_via == (route[1:] if passed else route)


def test_progress_round_the_object_on_the_floor_is_measured_along_the_way_points():
    # going round to the far end the end effector does not get nearer the end for a while;
    # the distance left is the way through the way points, so moving along them is progress
    m = machine()
    task = dataclasses.replace(LEADER, phase='approach', grasp_index=1, grasp_point=(5.8, 1.0))
    start = (2.0, 1.2, 0.0)
    m.step(0.0, snap(t=0.0, pose=start, objects=[bar()]), task)
    m.step(0.1, snap(t=0.1, pose=start, objects=[bar()]), task)
    first = np.array(approach_memory(m).approach_via[0])
    left = m.states['avoid']._target_distance(snap(t=0.1, pose=start, objects=[bar()]))
    step = np.array(start[:2]) + 0.5 * (first - np.array(start[:2]))
    moved = (float(step[0]), float(step[1]), 0.0)
    later = m.states['avoid']._target_distance(snap(t=0.2, pose=moved, objects=[bar()]))
    assert left - later == pytest.approx(0.5 * float(np.linalg.norm(first - start[:2])), rel=1e-6)


def test_a_follower_releasing_holds_its_end_effector_where_it_is_not_at_its_comply_anchor():
    # complying, the reference is the anchor where complying started (the admittance moves
    # the controller's reference); at the release the hold is the end effector as it is
    m = machine()
    at(m, 'comply', object_id='bar1', grasp_index=0, grasp_point=(3.6, 1.0),
       object_centre=(4.4, 1.0), grasped=True)
    m.step(1.0, snap(t=1.0, pose=(3.0, 1.0, 0.0), objects=[bar()]), FOLLOWER)
    anchor = np.array(m.m.ref_xy)
    moved = (7.0, 5.0, 0.0)      # carried far from where complying started
    assert m.state == 'comply' and float(np.linalg.norm(anchor - (7.0 + REACH, 5.0))) > 3.0
    out = m.step(2.0, snap(t=2.0, pose=moved, objects=[bar()]),
                 dataclasses.replace(FOLLOWER, phase='release'))
    assert m.state == 'release'
    assert out.reference.x_d == pytest.approx((7.0 + REACH, 5.0))


def test_the_gripper_closes_once_the_end_effector_has_settled_on_its_point():
    # in the grasp phase the end effector 6 cm from its point: no request yet (the grasp
    # spring would pull it in with 90 N); within grasp.close_m: requested; and after
    # grasp.retry_s whatever the gap
    def run(ee_gap, t_end):
        m = machine()
        at(m, 'grasp', **TAKEN_END)
        m.m.since_s = 0.0
        requests = []
        for t in np.arange(0.1, t_end, 0.1):
            ee = (END0[0] - ee_gap, END0[1])
            out = m.step(float(t), snap(t=float(t), pose=(ee[0] - REACH, ee[1], 0.0), ee=ee,
                                        objects=[bar()]), GRASP)
            requests.append(out.grasp_request)
        return requests
    assert True not in run(0.06, 0.9)
    assert run(0.02, 0.3)[0] is True
    assert True in run(0.06, 1.5)


def test_the_obstacle_force_is_off_while_the_end_effector_goes_onto_its_point():
    # far from the end the obstacle force bends the reference (gain 1); on the last stretch
    # (the end effector onto the end, the object masked) and holding there it does not
    # (gain 0), and the payload carries it through the schema to impedance_control
    from omni_mm.agent.reference import reference_from_payload
    m = machine()
    task = dataclasses.replace(LEADER, phase='approach', grasp_index=0, grasp_point=END0)
    far = m.step(0.0, snap(t=0.0, pose=(1.0, 1.0, 0.0), objects=[bar()]), task)
    assert m.state == 'approach' and far.reference.obstacle_gain == 1.0
    near = None
    for k in range(1, 4):
        near = m.step(0.1 * k, snap(t=0.1 * k, pose=(3.45, 1.0, 0.0), objects=[bar()]), task)
    assert approach_memory(m).approach_final and near.reference.obstacle_gain == 0.0
    text = msgs.encode('reference', near.reference.to_payload(0.3, m.state))
    assert reference_from_payload(msgs.decode('reference', text)).obstacle_gain == 0.0


@pytest.mark.parametrize('heading', [1.54, 2.2, 0.9])
def test_turning_to_the_grasp_heading_beside_a_bar_the_platform_keeps_off_it(heading):
    # closed loop with the whole-body controller (ideal velocity-controlled robot): a robot
    # starting 0.6 m from the axis of a bar on the floor, its arm over the bar, goes round to
    # the end and turns about 1.5 rad to its grasp heading on the way. Its reference is the
    # platform's: the platform turns about its centre, the arm swings around it. Tracking the
    # end effector instead, the platform swung around the end effector over the bar, to 0.36 m
    # from its axis (close enough to graze the bar 2 s after the start)
    from omni_mm.agent.behaviour.geometry import segment_gap as _segment_gap
    from omni_mm.agent.reference import reference_from_payload
    from omni_mm.control import experiments as sc
    from omni_mm.control.params import ControlParams
    from omni_mm.control.pipeline import Reference, WholeBodyController
    model, rp = sc.robot(2)
    controller = WholeBodyController(model, ControlParams.load(config_path('control.yaml')))
    q = np.array([4.77, 0.4, heading, -math.pi / 4.0, math.pi / 2.0])
    controller.reset(q)
    qd = np.zeros(5)
    m = machine()
    task = dataclasses.replace(LEADER, phase='approach', grasp_index=0, grasp_point=END0)
    ends = (np.array((4.2, 1.0)), np.array((5.8, 1.0)))
    nearest, dt = math.inf, 0.05
    for k in range(int(8.0 / dt)):
        t = k * dt
        ee = model.end_effector(q)[:2]
        percept = snap(t=t, pose=tuple(float(v) for v in q[:3]), ee=(float(ee[0]), float(ee[1])),
                       objects=[bar()])
        out = m.step(t, percept, task)
        r = reference_from_payload(out.reference.to_payload(t, m.state))
        ref = Reference(x_d=np.array(r.x_d), xd_d=np.array(r.xd_d), xdd_d=np.array(r.xdd_d),
                        theta_d=r.theta_d,
                        base_offset=None if r.base_offset is None else np.array(r.base_offset))
        step = controller.step(t, q, qd, ref, np.zeros(2), dt, 'kinematic')
        qd = step.qd_cmd
        q = q + qd * dt
        nearest = min(nearest, _segment_gap(q[:2], q[:2], *ends))
    assert m.state == 'approach'
    assert abs(math.remainder(q[2] - 0.0, 2.0 * math.pi)) < 0.3      # turned to the heading
    # never nearer the bar's axis than it started (0.6 m), less the tracking lag
    assert nearest >= 0.55, nearest


def test_a_released_carrier_steps_back_from_the_object_before_it_searches_again():
    # the team's phase may go from release to done (and the team away) in the tick after the
    # release: the carrier still finishes its step back first, or it could drive through the
    # object it has just put down
    m = machine()
    at(m, 'release', object_id='bar1', grasp_index=0, grasp_point=END0,
       object_centre=(5.0, 1.0), grasped=False)
    pose = (END0[0] - REACH, 1.0, 0.0)                       # the end effector on its end
    done = dataclasses.replace(LEADER, phase='done')
    m.step(1.0, snap(t=1.0, pose=pose, objects=[bar()]), done)
    assert m.state == 'release'
    back = m.params.grasp.release_back_m
    assert m.m.release_back[1] == pytest.approx((pose[0] - back, 1.0))   # away from the object
    m.step(1.1, snap(t=1.1, pose=pose, objects=[bar()]), None)   # the team is gone
    assert m.state == 'release'
    stepped = (pose[0] - back, 1.0, 0.0)
    m.step(1.2, snap(t=1.2, pose=stepped, objects=[bar()]), None)
    assert m.state == 'search'
    # and a step back that cannot finish ends after grasp.release_back_s
    m = machine()
    at(m, 'release', object_id='bar1', grasp_index=0, grasp_point=END0,
       object_centre=(5.0, 1.0), grasped=False)
    m.step(1.0, snap(t=1.0, pose=pose, objects=[bar()]), done)
    limit = m.params.grasp.release_back_s
    m.step(1.0 + limit - 0.1, snap(t=1.0 + limit - 0.1, pose=pose, objects=[bar()]), done)
    assert m.state == 'release'
    m.step(1.0 + limit + 0.1, snap(t=1.0 + limit + 0.1, pose=pose, objects=[bar()]), done)
    assert m.state == 'search'
