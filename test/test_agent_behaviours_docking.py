# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""The carrying leader close to the goal: the place that fits, the docking centre."""

import dataclasses
import importlib.util
import math
from pathlib import Path

from behaviour_helpers import (
    at, carrying_leader, HELD_BAR, lead_of, LEADER, machine, REACH, snap, taking_the_lead)
import numpy as np
from omni_mm.agent.behaviour import CarryParams, DockParams, LeadOutParams
from omni_mm.agent.perception import ObjectView
import pytest


@pytest.mark.parametrize('goal, fits', [((6.0, 8.0), True), ((1.0, 8.0), False)])
def test_the_leaders_place_at_the_goal_turns_until_the_team_fits_inside_the_area(goal, fits):
    # the leader stands 1.4 m from the object centre, its partner as far on the other side;
    # with the goal 1 m from the wall x = 0 the leader's place (-0.4, 8) is outside (margin
    # map.inflate_m), so the place turns about the goal (15 degree steps, nearer side first)
    # until both fit
    m, out = carrying_leader(goal=goal)
    target = np.array(out.reference.base_target)
    offset = target - np.array(goal)
    assert float(np.linalg.norm(offset)) == pytest.approx(1.4, abs=1e-6)
    if fits:
        assert offset == pytest.approx((-1.4, 0.0), abs=1e-6)
        return
    margin = m.params.map.inflate_m
    for place in (target, np.array(goal) - offset):
        assert margin <= place[0] <= 10.0 - margin and margin <= place[1] <= 10.0 - margin
    turn = math.degrees(math.acos(float(offset @ np.array([-1.0, 0.0])) / 1.4))
    assert turn == pytest.approx(75.0, abs=1e-6)     # the smallest 15-degree turn that fits
    assert target[1] < goal[1]                         # on the side of the leader (y = 1)


def _inside(place, margin):
    return bool(margin <= place[0] <= 10.0 - margin and margin <= place[1] <= 10.0 - margin)


def _towing_leader_at(m, t, pos, heading_deg, goal):
    """Step ``m``, the leader at ``pos`` ahead of bar1 (right end), the bar trailing."""
    u = np.array([math.cos(math.radians(heading_deg)), math.sin(math.radians(heading_deg))])
    centre = np.array(pos) - 1.4 * u            # the end effector 0.6 m back, the end 0.8 m on
    ends = (tuple(centre - 0.8 * u), tuple(centre + 0.8 * u))
    view = ObjectView(object_id='bar1', pose=(centre[0], centre[1], math.radians(heading_deg)),
                      carriers=2, grasp_points=ends, taken=(True, True), age_s=0.0,
                      distance_m=1.4, nearest_free=None)
    leader = dataclasses.replace(LEADER, goal=goal, grasp_index=1, grasp_point=ends[1])
    yaw = math.atan2(-u[1], -u[0])               # facing its end effector
    return m.step(t, snap(t=t, pose=(pos[0], pos[1], yaw), objects=[view]), leader)


@pytest.mark.parametrize('keep_deg', [22.5, 0.0])
def test_on_its_way_the_leader_keeps_the_side_of_the_goal_it_chose_to_fit(keep_deg):
    # the goal 1 m from the wall x = 10: the leader's place straight on (offset 1.4 m) is
    # outside, and turns about the goal fit only 70 degrees and more off the x axis, to
    # the north or the south. Its offset 25 degrees up: the smallest turn that fits is +60,
    # north. Then the formation turns as the leader goes (the offset renewed at 2 degrees):
    # the smallest turns that fit are +-75, and the one nearer to the leader, south, would
    # be taken, the next turn back flipping it north again with its planned way (the leader
    # going back and forth). It keeps the north place: the fitting turn nearest it in
    # direction, +90 (7 degrees off it; +75, 8 degrees)
    goal = (9.0, 5.0)
    m = machine(carry=CarryParams(plan=False), dock=DockParams(place_keep_deg=keep_deg))
    at(m, 'carry', object_id='bar1', grasp_index=1, grasp_point=(5.5, 2.6),
       object_centre=(4.7, 2.4), grasped=True)
    first = _towing_leader_at(m, 1.0, (6.0, 3.0), 25.0, goal)
    second = _towing_leader_at(m, 1.1, (6.3, 2.6), 2.0, goal)
    places = [np.array(out.reference.base_target) - np.array(goal) for out in (first, second)]
    margin = m.params.map.inflate_m
    for place in places:
        assert float(np.linalg.norm(place)) == pytest.approx(1.4, abs=1e-6)
        assert _inside(np.array(goal) + place, margin) and \
            _inside(np.array(goal) - place, margin)
    assert math.degrees(math.atan2(places[0][1], places[0][0])) == pytest.approx(85.0, abs=1e-6)
    second_deg = math.degrees(math.atan2(places[1][1], places[1][0]))
    if keep_deg > 0.0:
        assert second_deg == pytest.approx(92.0, abs=1e-6)      # north still: +90 of 2
    else:
        assert second_deg == pytest.approx(-73.0, abs=1e-6)     # flipped south: -75 of 2


def _widest_band_deg(centre, reach, margin):
    # the widest run of headings (0.5 degree steps) where both places fit in the 10 m area
    h = np.radians(np.arange(0.0, 360.0, 0.5))
    u = reach * np.stack([np.cos(h), np.sin(h)], axis=1)
    ok = np.array([_inside(centre + v, margin) and _inside(centre - v, margin) for v in u])
    if ok.all():
        return 360.0
    run, best = 0, 0
    for flag in np.concatenate([ok, ok]):
        run = run + 1 if flag else 0
        best = max(best, run)
    return 0.5 * (best - 1) if best else -1.0


@pytest.mark.parametrize('goal, shift_m', [((1.4, 1.5), 0.5), ((1.6, 1.7), 0.5),
                                           ((1.4, 1.5), 0.0)])
def test_where_the_team_fits_around_the_goal_in_no_wide_band_the_object_docks_beside_it(
        goal, shift_m):
    # the leader 1.4 m from the object centre, its partner as far on the other side. With the
    # goal (1.4, 1.5) 1.4 and 1.5 m from two walls (margin map.inflate_m 0.55) no heading fits
    # (a corner a three-carrier team presses into); at (1.6, 1.7) only a band 14 degrees
    # wide does, which 15-degree turns hit or miss as the reach wanders (the target jumps
    # 2.3 m by turns). The object centre docks at the
    # nearest place within dock.shift_max_m where a DOCK_BAND_DEG band fits, and the leader's
    # place turns to fit there; with no shift allowed the place is the old one, outside
    from omni_mm.agent.behaviour import DOCK_BAND_DEG
    goal = np.array(goal)
    m = machine(carry=CarryParams(plan=False), dock=DockParams(shift_max_m=shift_m))
    at(m, 'carry', object_id='bar1', grasp_index=0, grasp_point=(3.6, 1.0),
       object_centre=(4.4, 1.0), grasped=True)
    leader = dataclasses.replace(LEADER, goal=tuple(goal), grasp_point=(3.6, 1.0))
    for k in range(4):
        out = m.step(1.0 + 0.1 * k, snap(t=1.0 + 0.1 * k, pose=(3.0, 1.0, 0.0),
                                         objects=[HELD_BAR]), leader)
    target = np.array(out.reference.base_target)
    margin = m.params.map.inflate_m
    assert _widest_band_deg(goal, 1.4, margin) < DOCK_BAND_DEG
    if shift_m == 0.0:
        assert target == pytest.approx(goal + (-1.4, 0.0), abs=1e-6)
        assert not _inside(target, margin)
        return
    dock = np.array(m.m.dock_fit[2])
    shift = float(np.linalg.norm(dock - goal))
    assert float(np.linalg.norm(target - dock)) == pytest.approx(1.4, abs=1e-6)
    assert _inside(target, margin) and _inside(2.0 * dock - target, margin)
    assert _widest_band_deg(dock, 1.4, margin) >= DOCK_BAND_DEG
    # the first ring (0.1 m apart) that fits: none of the ring inside it does
    inner = shift - 0.1
    assert 0.0 < shift <= shift_m + 1e-9
    assert all(_widest_band_deg(goal + inner * np.array((math.cos(a), math.sin(a))), 1.4,
                                margin) < DOCK_BAND_DEG + 2.5
               for a in np.arange(16) * math.pi / 8.0)


def _pulling_leader(goal, steps=4, pose=(5.8, 1.0, 0.0)):
    # this robot holds the right end (5.2, 1) of a bar centred at (4.4, 1): it pulls toward +x
    m = machine(carry=CarryParams(plan=False))
    at(m, 'carry', object_id='bar1', grasp_index=1, grasp_point=(5.2, 1.0),
       object_centre=(4.4, 1.0), grasped=True)
    view = HELD_BAR
    leader = dataclasses.replace(LEADER, goal=goal, grasp_index=1, grasp_point=(5.2, 1.0))
    ee = (pose[0] - REACH, pose[1])
    outs = [m.step(1.0 + 0.1 * k, snap(t=1.0 + 0.1 * k, pose=pose, ee=ee, objects=[view]),
                   leader) for k in range(steps)]
    return m, outs[-1]


def test_close_to_the_goal_the_leader_steers_the_object_like_a_trailer():
    # the leader holds the right end (5.2, 1) of a bar centred at (4.4, 1), its partner's end
    # F = (3.6, 1). With the goal 1.4 m off, it heads beyond the goal on the line from F
    # through the goal, 1.4 m (its distance to the centre) past it
    m, out = _pulling_leader(goal=(5.4, 2.0))
    line = np.array((5.4, 2.0)) - np.array((3.6, 1.0))
    expected = np.array((5.4, 2.0)) + 1.4 * line / np.linalg.norm(line)
    assert out.reference.base_target == pytest.approx(tuple(expected))
    # its rest: the centre on the goal (the target is where it stands)
    m, out = _pulling_leader(goal=(4.4, 1.0))
    assert out.reference.base_target == pytest.approx((5.8, 1.0))


def test_a_steering_leader_pushes_its_object_back_only_as_far_as_the_far_carrier_has_room():
    # a three-carrier team at the role switch: the new leader is the back end, the goal
    # 1.6 m from two walls beyond the far end. Its fitted place at the goal is turned 30
    # degrees, and the way there pushes the bar back along its axis: pushed all the way, the
    # far carrier would go out along the bar to 0.2 m from the wall. The push stops where that
    # carrier reaches the area's margin (map.inflate_m), the leader turns the bar about the
    # far end and still delivers
    # (the closed loop is bench/bench_docking.py's: the leader's platform moves toward its
    # target at the carry speed, the far end slides along the bar)
    spec = importlib.util.spec_from_file_location(
        'bench_docking', Path(__file__).resolve().parents[1] / 'bench' / 'bench_docking.py')
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    run = bench.towed_docking(goal=(9.95, 10.36), centre=(9.57, 8.37), yaw=0.72)
    assert run.delivered
    assert run.nearest_m >= machine().params.map.inflate_m, run.nearest_m


def test_a_leader_parked_at_its_place_with_the_object_short_of_the_goal_reports_blocked():
    # the goal such that the leader's place is where it stands: no progress to make, but the
    # transport goes on (the object not at the goal): after twice the progress window, blocked
    m, out = _pulling_leader(goal=(4.4, 1.0))
    assert out.state['progress_ok'] is True
    view = HELD_BAR
    leader = dataclasses.replace(LEADER, goal=(4.4, 1.0), grasp_index=1, grasp_point=(5.2, 1.0))
    window = m.params.motion.progress_window_s
    for t in np.arange(1.5, 1.5 + 2.0 * window + 1.0, 0.5):
        out = m.step(float(t), snap(t=float(t), pose=(5.8, 1.0, 0.0), ee=(5.2, 1.0),
                                    objects=[view]), leader)
    assert out.state['progress_ok'] is False and m.state == 'carry'


def _steering(m, leader, t, centre, pose):
    view = dataclasses.replace(HELD_BAR, pose=(centre[0], centre[1], 0.0),
                               grasp_points=((centre[0] - 0.8, centre[1]),
                                             (centre[0] + 0.8, centre[1])))
    ee = (pose[0] - REACH, pose[1])
    return m.step(t, snap(t=t, pose=(pose[0], pose[1], 0.0), ee=ee, objects=[view]), leader)


@pytest.mark.parametrize('moving', [False, True])
def test_a_steering_leader_whose_object_comes_no_closer_to_the_goal_reports_blocked(moving):
    # the object 1 m from the goal (inside dock.radius_m), the leader's steer place far from
    # where it stands (it presses toward it, a wall in the way): it never parks, but the object
    # makes no progress for twice the progress window, so the lead must change hands. An
    # object that does come closer (here 0.05 m/s) keeps it leading
    m, out = _pulling_leader(goal=(5.4, 1.0))
    leader = dataclasses.replace(LEADER, goal=(5.4, 1.0), grasp_index=1, grasp_point=(5.2, 1.0))
    window = 2.0 * m.params.motion.progress_window_s
    seen = []
    for t in np.arange(1.5, 1.5 + window + 1.5, 0.25):
        shift = 0.05 * (t - 1.5) if moving else 0.0
        centre = (4.4 + shift, 1.0)
        out = _steering(m, leader, float(t), centre, (5.8 + shift, 1.3))
        seen.append((float(t), out.state['progress_ok']))
        assert m.state == 'carry'
        assert float(np.linalg.norm(np.array(out.reference.base_target)
                                    - np.array((5.8 + shift, 1.3)))) > 0.5   # never parked
    if moving:
        assert all(ok for _, ok in seen)
        return
    assert out.state['progress_ok'] is False and 'no closer to the goal' in out.state['reason']
    first = min(t for t, ok in seen if not ok)
    assert window <= first - 1.0 <= window + 0.5     # stalled since its first steering tick


def test_no_lead_out_for_a_robot_taking_over_the_lead_close_to_the_goal():
    # the object 2 m from the goal (under lead_out.distance_m): leading away would undo the
    # transport
    m = machine(carry=CarryParams(plan=False), lead_out=LeadOutParams(distance_m=3.0))
    taking_the_lead(m, goal=(4.4, 3.0))
    assert m.state == 'carry' and lead_of(m).lead_out is None and not lead_of(m).lead_out_pending
