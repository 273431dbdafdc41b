# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""The behaviour state machine: transitions as a table, avoidance, search coverage (no ROS)."""

import dataclasses
import importlib.util
import json
import math
from pathlib import Path

import numpy as np
from omni_mm import msgs
from omni_mm.agent.behaviour import (
    ActionSelectionParams, Assignment, BehaviourMachine, PeerSighting, STATES)
from omni_mm.agent.perception import ObjectView, PerceptionParams, PerceptionSnapshot
from omni_mm.agent.search import coverage_waypoints, robot_seed, shrink
from omni_mm.params import ConfigError, load_node_params
from omni_mm.resources import config_path
import pytest

INF = math.inf
SECTORS = 36
REACH = 0.6   # end effector ahead of the platform centre in these synthetic snapshots


def snap(t=0.0, pose=(1.0, 1.0, 0.0), ee=None, ok=True, objects=(), closest=None,
         bearing=None, sectors=None):
    """Return a synthetic perception snapshot (end effector REACH ahead of the platform)."""
    if ee is None:
        ee = (pose[0] + REACH * math.cos(pose[2]), pose[1] + REACH * math.sin(pose[2]))
    return PerceptionSnapshot(
        stamp_s=t, robot='robot1', ok=ok, stale=() if ok else ('odom',),
        ages={'odom': 0.0, 'joint_states': 0.0, 'sonar': 0.0, 'detections': 0.0},
        pose=pose, twist=(0.0, 0.0, 0.0), q_arm=(0.0, 0.0), qd_arm=(0.0, 0.0), ee=ee,
        f_obs=(0.0, 0.0), closest_range_m=closest, closest_bearing_rad=bearing,
        sector_ranges=tuple(sectors) if sectors else (INF,) * SECTORS, free_range_m=1.2,
        objects=tuple(objects))


def bar(taken=(False, False), carriers=2, centre=(5.0, 1.0)):
    """Return a 1.6 m bar along x with its ends as grasp points."""
    ends = ((centre[0] - 0.8, centre[1]), (centre[0] + 0.8, centre[1]))
    return ObjectView(object_id='bar1', pose=(centre[0], centre[1], 0.0), carriers=carriers,
                      grasp_points=ends, taken=taken, age_s=0.0, distance_m=4.0,
                      nearest_free=next((i for i, tk in enumerate(taken) if not tk), None))


END0 = (4.2, 1.0)


def lead_of(m):
    """Return the carrying leader's memory of ``m``."""
    return m.states['carry'].lead


def approach_memory(m):
    """Return the approach's memory of ``m``."""
    return m.states['approach'].mem


def machine(**overrides):
    params = ActionSelectionParams(search_area_m=(0.0, 0.0, 10.0, 10.0), **overrides)
    return BehaviourMachine(params, 'robot1')


def at(m, state, **fields):
    """Force the machine into ``state`` (test set-up), then return it."""
    m.step(0.0, snap())
    m.set_up(state, **fields)
    return m


LEADER = Assignment(object_id='bar1', grasp_index=0, grasp_point=END0, role='leader',
                    partners=('robot2',), goal=(9.0, 9.0), phase='transport')
FOLLOWER = dataclasses.replace(LEADER, role='follower')
GRASP = dataclasses.replace(LEADER, phase='grasp')
RELEASE = dataclasses.replace(LEADER, phase='release')
DONE = dataclasses.replace(LEADER, phase='done')
TAKEN_END = {'object_id': 'bar1', 'grasp_index': 0, 'grasp_point': END0,
             'object_centre': (5.0, 1.0)}

# (case, overrides, start state, memory fields, snapshot kwargs, assignment, expected state,
#  expected mode, grasp request)
TABLE = [
    ('no data waits', {}, 'wait_data', {}, {'ok': False}, None, 'wait_data', 'idle', None),
    ('data -> search', {}, 'wait_data', {}, {}, None, 'search', 'kinematic', None),
    ('goal -> fix target', {'goal_xy': (8.0, 8.0)}, 'wait_data', {}, {}, None,
     'fix_target', 'kinematic', None),
    ('at goal -> done', {'goal_xy': (1.1, 1.0)}, 'fix_target', {}, {}, None, 'done',
     'kinematic', None),
    ('object seen -> approach', {}, 'search', {}, {'objects': [bar()]}, None, 'approach',
     'kinematic', None),
    ('all ends taken: keep searching', {}, 'search', {},
     {'objects': [bar(taken=(True, True))]}, None, 'search', 'kinematic', None),
    ('end reached -> at_end', {}, 'approach', TAKEN_END,
     {'pose': (3.6, 1.0, 0.0), 'objects': [bar()]}, None, 'at_end', 'kinematic', None),
    ('end taken by another -> search', {}, 'approach', TAKEN_END,
     {'objects': [bar(taken=(True, False))]}, None, 'search', 'kinematic', None),
    ('team grasp -> grasp (request)', {}, 'at_end', TAKEN_END,
     {'pose': (3.6, 1.0, 0.0), 'objects': [bar()]}, GRASP, 'grasp', 'kinematic', True),
    ('grasped, leader -> carry', {}, 'grasp', dict(TAKEN_END, grasped=True),
     {'pose': (3.6, 1.0, 0.0), 'objects': [bar()]}, LEADER, 'carry', 'kinematic', None),
    ('grasped, follower -> comply', {}, 'grasp', dict(TAKEN_END, grasped=True),
     {'pose': (3.6, 1.0, 0.0), 'objects': [bar()]}, FOLLOWER, 'comply', 'comply', None),
    ('role switch follower -> leader', {}, 'comply', dict(TAKEN_END, grasped=True),
     {'pose': (3.6, 1.0, 0.0), 'objects': [bar()]}, LEADER, 'carry', 'kinematic', None),
    ('team release -> release (request)', {}, 'carry', dict(TAKEN_END, grasped=True),
     {'pose': (3.6, 1.0, 0.0)}, RELEASE, 'release', 'kinematic', False),
    ('released -> resume search', {}, 'release', dict(TAKEN_END, grasped=False), {}, DONE,
     'search', 'kinematic', None),
    ('assigned while searching -> approach', {}, 'search', {}, {'objects': [bar()]},
     dataclasses.replace(LEADER, phase='approach', grasp_index=1, grasp_point=(5.8, 1.0)),
     'approach', 'kinematic', None),
    ('light object alone -> grasp', {'delivery_goal_xy': (9.0, 9.0)}, 'at_end', TAKEN_END,
     {'pose': (3.6, 1.0, 0.0), 'objects': [bar(carriers=1)]}, None, 'grasp', 'kinematic', True),
    ('lone carry delivered -> release', {'delivery_goal_xy': (5.0, 1.0)}, 'carry',
     dict(TAKEN_END, grasped=True), {'objects': [bar(carriers=1)]}, None, 'release',
     'kinematic', False),
    ('stale while carrying -> wait_data', {}, 'carry', dict(TAKEN_END, grasped=True),
     {'ok': False}, LEADER, 'wait_data', 'idle', None),
    ('dynamic mode selected', {'control_mode': 'dynamic'}, 'wait_data', {}, {}, None,
     'search', 'dynamic', None),
]


@pytest.mark.parametrize('case, overrides, start, memory, view, assignment, state, mode, grasp',
                         TABLE, ids=[row[0] for row in TABLE])
def test_transition_table(case, overrides, start, memory, view, assignment, state, mode,
                          grasp):
    m = at(machine(**overrides), start, **memory)
    decision = m.step(0.1, snap(t=0.1, **view), assignment)
    assert m.state == state, m.m.reason
    assert decision.reference.mode == mode
    assert decision.grasp_request == grasp
    msgs.encode('behaviour_state', decision.state)
    msgs.encode('reference', decision.reference.to_payload(0.1, m.state))


def test_every_state_is_in_the_schema():
    assert set(STATES) == set(msgs.schema('behaviour_state')['properties']['state']['enum'])


def test_announces_once_at_the_end():
    m = machine()
    first = m.step(0.0, snap(objects=[bar()]))
    assert m.state == 'approach' and first.announce is None
    d = m.step(0.1, snap(t=0.1, pose=(3.6, 1.0, 0.0), objects=[bar()]))
    assert m.state == 'at_end'
    assert d.announce['object_id'] == 'bar1' and d.announce['grasp_index'] == 0
    d = m.step(0.2, snap(t=0.2, pose=(3.6, 1.0, 0.0), objects=[bar()]))
    assert d.announce is None


def test_grasp_request_retried_then_result_recorded():
    m = at(machine(grasp_retry_s=1.0), 'grasp', **TAKEN_END)
    view = {'pose': (3.6, 1.0, 0.0), 'objects': [bar()]}
    assert m.step(0.1, snap(t=0.1, **view), GRASP).grasp_request is True
    assert m.step(0.5, snap(t=0.5, **view), GRASP).grasp_request is None
    assert m.step(1.2, snap(t=1.2, **view), GRASP).grasp_request is True
    m.on_grasp_result(1.3, True, True)
    m.step(1.4, snap(t=1.4, **view), LEADER)
    assert m.state == 'carry'


def test_reference_moves_toward_target_and_stays_near_the_end_effector():
    m = machine(goal_xy=(9.0, 1.0), cruise_speed_mps=0.5, lead_max_m=0.3)
    m.step(0.0, snap())
    ref = m.step(1.0, snap(t=1.0)).reference
    ee = np.array(snap().ee)
    lead = np.array(ref.x_d) - ee
    assert lead[0] > 0.0 and abs(lead[1]) < 1e-9
    assert np.linalg.norm(lead) <= 0.3 + 1e-9
    np.testing.assert_allclose(ref.xd_d, (0.5, 0.0), atol=1e-9)


def _stuck(m, t_end, view, assignment=None, dt=0.5):
    t = 0.0
    while t <= t_end:
        m.step(t, snap(t=t, **view), assignment)
        t += dt
    return m


def test_no_progress_goes_around_then_leaves_when_the_way_is_free():
    p = {'goal_xy': (8.0, 1.0), 'progress_window_s': 2.0}
    wall_ahead = {'closest': 0.6, 'bearing': 0.0,
                  'sectors': [0.6 if k in (17, 18, 19) else INF for k in range(SECTORS)]}
    m = _stuck(machine(**p), 3.0, wall_ahead)
    assert m.state == 'avoid' and m.m.avoid.level == 'around'
    # the follow direction is tangent to the wall (perpendicular to the echo bearing)
    direction = m.states['avoid']._follow_direction(snap(**wall_ahead))
    assert abs(direction[0]) < 1e-9 and abs(abs(direction[1]) - 1.0) < 1e-9
    # beside the wall, closer to the goal, the way free: resume
    m.step(4.0, snap(t=4.0, pose=(2.0, 3.0, 0.0)))
    assert m.state == 'fix_target', m.m.reason


def test_too_close_repositions_first():
    wall = {'closest': 0.2, 'bearing': 0.0}
    m = _stuck(machine(goal_xy=(8.0, 1.0), progress_window_s=2.0), 3.0, wall)
    assert m.state == 'avoid' and m.m.avoid.level == 'reposition'
    target = np.array(m.m.avoid.target)
    np.testing.assert_allclose(target, (1.0 - m.params.reposition_m, 1.0), atol=1e-9)


def test_local_minimum_ends_at_a_safe_point():
    """Inside a U: going around stalls, so the robot heads to a clear point of its track."""
    m = machine(goal_xy=(8.0, 1.0), progress_window_s=2.0, safe_point_min_m=1.0)
    # the track: open space at x = -2 .. 0 (clearance 3 m), then into the trap at x = 1
    for i, x in enumerate(np.linspace(-2.0, 1.0, 11)):
        m.step(0.1 * i, snap(t=0.1 * i, pose=(float(x), 1.0, 0.0), closest=3.0, bearing=0.0))
    trap = {'closest': 0.6, 'bearing': 0.0,
            'sectors': [0.6 if k in range(12, 25) else INF for k in range(SECTORS)]}
    t = 1.1
    while m.m.avoid.level != 'safe_point' and t < 30.0:
        m.step(t, snap(t=t, **trap))
        t += 0.5
    assert m.m.avoid.level == 'safe_point', m.m.reason
    safe = np.array(m.m.avoid.target)
    assert np.linalg.norm(safe - (1.0, 1.0)) >= 1.0 and safe[0] < 0.1
    m.step(t, snap(t=t, pose=(float(safe[0]), float(safe[1]), 0.0)))
    assert m.state == 'fix_target'


def test_unreachable_search_waypoint_is_skipped():
    m = machine(progress_window_s=1.0, max_avoid_cycles=1, around_timeout_s=1.0,
                safe_point_timeout_s=1.0)
    m.step(0.0, snap())
    first = m.m.waypoint
    t = 0.0
    while m.m.waypoint == first and t < 60.0:
        t += 0.5
        m.step(t, snap(t=t, closest=0.6, bearing=0.0))
    assert m.m.waypoint != first


def test_runtime_goal_change_restarts_the_task():
    m = machine()
    m.step(0.0, snap())
    assert m.state == 'search'
    m.set_params(dataclasses.replace(m.params, goal_xy=(3.0, 3.0)))
    m.step(0.1, snap(t=0.1))
    assert m.state == 'fix_target'


def test_a_search_waypoint_another_robot_stands_on_is_skipped():
    m = machine()
    m.step(0.0, snap(pose=(5.0, 5.0, 0.0)))
    first = m.m.waypoint
    w = np.array(m.m.waypoints[first])
    # an echo 1 m from the waypoint leaves it; one 0.3 m from it (a robot there) skips it
    m.step(0.1, dataclasses.replace(snap(t=0.1, pose=(5.0, 5.0, 0.0)),
                                    echoes=(tuple(w + (1.0, 0.0)),)))
    assert m.m.waypoint == first
    m.step(0.2, dataclasses.replace(snap(t=0.2, pose=(5.0, 5.0, 0.0)),
                                    echoes=(tuple(w + (0.0, 0.3)),)))
    assert m.m.waypoint != first and 'taken' in m.m.reason
    off = machine(waypoint_taken_m=0.0)
    off.step(0.0, snap(pose=(5.0, 5.0, 0.0)))
    first = off.m.waypoint
    off.step(0.1, dataclasses.replace(snap(t=0.1, pose=(5.0, 5.0, 0.0)),
                                      echoes=(tuple(np.array(off.m.waypoints[first])),)))
    assert off.m.waypoint == first


def test_robots_of_one_mission_search_with_their_own_patterns():
    params = ActionSelectionParams(search_area_m=(0.0, 0.0, 10.0, 10.0), seed=3)

    def pattern(robot):
        m = BehaviourMachine(params, robot)
        m.step(0.0, snap(pose=(5.0, 5.0, 0.0)))
        return tuple(m.m.waypoints)

    # one seed for the whole mission, different patterns for its robots (the seed's own
    # pattern is the same for all of them)
    assert pattern('robot1') != pattern('robot2')
    assert pattern('robot1') == pattern('robot1')
    assert robot_seed(3, 'robot1') != robot_seed(3, 'robot2')
    differ = sum(coverage_waypoints((0, 0, 10, 10), 3.0, robot_seed(s, 'robot1'))
                 != coverage_waypoints((0, 0, 10, 10), 3.0, robot_seed(s, 'robot2'))
                 for s in range(1, 21))
    assert differ >= 14


@pytest.mark.parametrize('seed', range(8))
def test_coverage_visits_every_lane(seed):
    area = shrink((0.0, 0.0, 10.0, 8.0), 1.0)
    points = np.array(coverage_waypoints(area, 2.0, seed))
    assert points[:, 0].min() == pytest.approx(1.0) and points[:, 0].max() == pytest.approx(9.0)
    assert points[:, 1].min() == pytest.approx(1.0) and points[:, 1].max() == pytest.approx(7.0)
    # every point of the area is within one lane spacing of the sweep path
    rng = np.random.default_rng(seed)
    probes = rng.uniform((1.0, 1.0), (9.0, 7.0), size=(200, 2))
    seg_a, seg_b = points[:-1], points[1:]
    d = seg_b - seg_a
    tt = np.clip(np.einsum('ijk,jk->ij', probes[:, None] - seg_a, d)
                 / np.einsum('jk,jk->j', d, d), 0.0, 1.0)
    closest = seg_a + tt[..., None] * d
    dist = np.linalg.norm(probes[:, None] - closest, axis=2).min(axis=1)
    assert dist.max() <= 2.0 / 2 + 1e-9


def test_coverage_differs_by_seed_and_rejects_bad_area():
    patterns = {tuple(map(tuple, coverage_waypoints((0, 0, 10, 10), 2.0, s))) for s in range(8)}
    assert len(patterns) > 2
    with pytest.raises(ValueError, match='empty'):
        coverage_waypoints((0, 0, 0, 10), 2.0, 1)


def test_yaml_validates_and_bad_values_named():
    params = load_node_params(ActionSelectionParams, config_path('action_selection.yaml'),
                              'action_selection')
    assert params.period_s > 0
    with pytest.raises(ConfigError, match='goal_xy'):
        ActionSelectionParams(goal_xy=(1.0,))
    with pytest.raises(ConfigError, match='control_mode'):
        ActionSelectionParams(control_mode='fast')


# ------------------------------------------------------------------ planning over the echoes
def _wall(x, y0, y1, step=0.1):
    return [(x, y0 + k * step) for k in range(int(round((y1 - y0) / step)) + 1)]


def test_graded_cost_puts_the_path_in_the_middle_of_a_gap():
    from omni_mm.agent.local_map import EchoMap
    emap = EchoMap((0.0, 0.0, 10.0, 10.0), 0.2, 0.55, 100.0, clearance_m=0.6,
                   clearance_cost=4.0)
    # a wall across x = 5 with a 2 m gap between y = 4 and y = 6
    emap.add(0.0, _wall(5.0, 0.0, 4.0) + _wall(5.0, 6.0, 10.0))
    path = emap.plan(0.0, (2.0, 4.3), (8.0, 4.3))
    crossing = min(path, key=lambda p: abs(p[0] - 5.0))
    assert crossing[1] == pytest.approx(5.0, abs=0.25)     # the middle, not the edge at 4.55
    flat = EchoMap((0.0, 0.0, 10.0, 10.0), 0.2, 0.55, 100.0)
    flat.add(0.0, _wall(5.0, 0.0, 4.0) + _wall(5.0, 6.0, 10.0))
    edge = min(flat.plan(0.0, (2.0, 4.3), (8.0, 4.3)), key=lambda p: abs(p[0] - 5.0))
    assert edge[1] < 4.8     # without the graded cost the path hugs the inflated edge


def test_path_keeper_commits_to_one_side_until_it_is_blocked():
    from omni_mm.agent.local_map import EchoMap, PathKeeper
    emap = EchoMap((0.0, 0.0, 10.0, 10.0), 0.2, 0.55, 100.0, clearance_m=0.6,
                   clearance_cost=4.0)
    emap.add(0.0, [(5.0 + 0.4 * math.cos(a), 5.0 + 0.4 * math.sin(a))
                   for a in np.linspace(0.0, 2.0 * math.pi, 24)])     # a pillar on the line
    keeper = PathKeeper(period_s=1.0, switch_ratio=0.75)
    start, goal = (2.0, 5.0), (8.0, 5.0)
    first = keeper.update(0.0, emap, start, goal)
    assert first is not None
    side = np.sign(min(first, key=lambda p: abs(p[0] - 5.0))[1] - 5.0)
    # moving a little toward the other side: a fresh plan would now pass there, the keeper
    # stays (the other way is not clearly cheaper)
    flipped = (3.0, 5.0 - side * 0.15)
    assert np.sign(min(emap.plan(1.0, flipped, goal), key=lambda p: abs(p[0] - 5.0))[1]
                   - 5.0) == -side
    kept = keeper.update(1.0, emap, flipped, goal)
    assert kept is first and keeper.switches == 0
    assert keeper.update(1.5, emap, flipped, goal) is first      # not replanned before period
    # the kept side gets blocked: a wall from the pillar to the world border on that side
    emap.add(2.0, [(5.0, 5.0 + side * (0.4 + 0.1 * k)) for k in range(50)])
    new = keeper.update(2.0, emap, flipped, goal)
    assert new is not first and keeper.switches == 1
    assert np.sign(min(new, key=lambda p: abs(p[0] - 5.0))[1] - 5.0) == -side


def test_a_straight_free_way_needs_no_path_and_progress_counts_along_the_path():
    from omni_mm.agent.local_map import EchoMap, PathKeeper
    emap = EchoMap((0.0, 0.0, 10.0, 10.0), 0.2, 0.55, 100.0, clearance_m=0.6,
                   clearance_cost=4.0)
    keeper = PathKeeper(period_s=1.0, switch_ratio=0.75)
    assert keeper.update(0.0, emap, (1.0, 1.0), (8.0, 1.0)) is None
    assert keeper.remaining_length((1.0, 1.0)) is None
    emap.add(1.0, _wall(4.0, 0.0, 3.0))
    path = keeper.update(1.0, emap, (1.0, 1.0), (8.0, 1.0))
    assert path is not None
    assert keeper.remaining_length((1.0, 1.0)) > 7.0 + 2.0     # the detour over the wall


def test_the_echo_memory_forgets_what_a_sonar_axis_has_since_seen_free():
    from omni_mm.agent.local_map import EchoMap
    emap = EchoMap((0.0, 0.0, 10.0, 10.0), 0.2, 0.55, 100.0)
    emap.add(0.0, _wall(4.0, 0.0, 3.0))    # e.g. another robot that was there
    # an axis seen free through the wall at y = 1 (the robot left), one ending on the wall's
    # echo at y = 2.5 (it is still there), one outside the area (ignored)
    emap.forget([(1.0, 1.0, 7.0, 1.0), (1.0, 2.5, 4.0, 2.5), (-5.0, 1.0, -1.0, 1.0)], 0.3)
    seen = emap.seen >= 0.0
    assert not seen[emap.cell((4.0, 1.0))]
    assert seen[emap.cell((4.0, 2.5))] and seen[emap.cell((4.0, 0.8))]
    assert seen.sum() == 15    # the wall's 16 cells less the one on the free axis
    # the machine forgets first, then remembers the present echoes (negative: never forgets)
    for keep, remembered in ((0.3, False), (-1.0, True)):
        m = machine(goal_xy=(8.0, 1.0), map_forget_keep_m=keep)
        m.step(0.0, dataclasses.replace(snap(), echoes=tuple(_wall(4.0, 0.0, 3.0))))
        m.step(0.5, dataclasses.replace(snap(t=0.5), free_rays=((1.3, 1.0, 7.0, 1.0),)))
        emap = m.m.echo_map
        assert bool(emap.seen[emap.cell((4.0, 1.0))] >= 0.0) is remembered
        assert emap.seen[emap.cell((4.0, 2.5))] >= 0.0


def test_forgetting_clears_exactly_the_cells_each_ray_crosses_short_of_its_end():
    # a reference, one ray at a time: samples half a cell apart from the start, up to keep_m
    # short of the end; the map clears them all at once
    from omni_mm.agent.local_map import EchoMap
    rng = np.random.default_rng(7)
    rays = np.column_stack([rng.uniform(-1.0, 11.0, (40, 2)), rng.uniform(-1.0, 11.0, (40, 2))])
    rays[:5, 2:] = rays[:5, :2] + 0.1     # shorter than keep_m: nothing cleared
    emap = EchoMap((0.0, 0.0, 10.0, 10.0), 0.1, 0.55, 100.0)
    emap.add(0.0, [emap.centre((i, j)) for i in range(emap.nx) for j in range(emap.ny)])
    assert (emap.seen == 0.0).all()
    emap.forget(rays, 0.3)
    expected = np.zeros((emap.nx, emap.ny), dtype=bool)
    for x0, y0, x1, y1 in rays:
        length = math.hypot(x1 - x0, y1 - y0)
        for d in np.arange(0.0, length - 0.3, 0.05):
            f = d / length
            i, j = int((x0 + f * (x1 - x0)) / 0.1), int((y0 + f * (y1 - y0)) / 0.1)
            if 0 <= i < emap.nx and 0 <= j < emap.ny:
                expected[i, j] = True
    assert expected.sum() > 500
    np.testing.assert_array_equal(emap.seen == -math.inf, expected)
    emap.forget([], 0.3)     # no rays: nothing happens


def test_keep_off_zones_block_the_cells_near_their_segments_until_replaced():
    from omni_mm.agent.local_map import EchoMap
    emap = EchoMap((0.0, 0.0, 10.0, 10.0), 0.1, 0.55, 100.0, clearance_m=0.6,
                   clearance_cost=4.0)
    emap.keep_off([((3.0, 5.0), (6.0, 5.0), 1.0), ((8.0, 8.0), (8.0, 8.0), 0.5)])
    cx, cy = np.meshgrid(0.05 + 0.1 * np.arange(100), 0.05 + 0.1 * np.arange(100),
                         indexing='ij')
    seg = np.hypot(cx - np.clip(cx, 3.0, 6.0), cy - 5.0) <= 1.0
    disc = np.hypot(cx - 8.0, cy - 8.0) <= 0.5
    np.testing.assert_array_equal(emap.blocked(0.0), seg | disc)     # no echoes: the zones
    cost = emap.cost(0.0)
    assert np.all(cost[seg | disc] == emap.blocked_cost) and np.all(cost[~(seg | disc)] == 1.0)
    assert emap.in_zone((4.5, 5.9)) and not emap.in_zone((4.5, 6.2))
    assert emap.in_zone((8.3, 8.3)) and not emap.in_zone((1.9, 5.0))
    emap.keep_off([])
    assert not emap.blocked(0.0).any() and not emap.in_zone((4.5, 5.0))


def test_closest_on_segment_against_dense_sampling():
    from omni_mm.agent.local_map import closest_on_segment
    assert closest_on_segment((1.0, 2.0), (0.0, 0.0), (4.0, 0.0)) == pytest.approx((0.25, 2.0))
    assert closest_on_segment((-3.0, 4.0), (0.0, 0.0), (4.0, 0.0)) == pytest.approx((0.0, 5.0))
    assert closest_on_segment((7.0, 4.0), (0.0, 0.0), (4.0, 0.0)) == pytest.approx((1.0, 5.0))
    assert closest_on_segment((1.0, 1.0), (2.0, 2.0), (2.0, 2.0)) == pytest.approx(
        (0.0, math.sqrt(2.0)))
    rng = np.random.default_rng(3)
    u = np.linspace(0.0, 1.0, 20001)
    for _ in range(20):
        p, a, b = rng.uniform(-5.0, 5.0, (3, 2))
        pts = a + u[:, None] * (b - a)
        d = np.hypot(*(pts - p).T)
        got_u, got_d = closest_on_segment(p, a, b)
        assert got_d == pytest.approx(d.min(), abs=1e-6)
        assert got_u == pytest.approx(u[np.argmin(d)], abs=1e-3)


def held(centre=(4.5, 1.0), object_id='bar2', age_s=0.0, taken=(True, True)):
    """Return a 1.6 m bar along x that other robots hold."""
    return dataclasses.replace(bar(taken=taken, centre=centre), object_id=object_id,
                               age_s=age_s)


def test_the_way_goes_around_an_object_others_carry():
    # the bar across the straight way to the target, invisible to the sonar (lifted)
    m = machine(goal_xy=(8.0, 1.0))
    m.step(0.0, snap(pose=(1.0, 1.0, 0.0), objects=[held()]))
    assert m.state == 'fix_target'
    path = m.m.keeper.path
    assert path, 'no path around the zone'
    pts = np.array(path)
    gap = np.hypot(pts[:, 0] - np.clip(pts[:, 0], 3.7, 5.3), pts[:, 1] - 1.0)
    assert gap.min() >= m.params.keep_off_m - m.params.map_resolution_m, gap.min()
    # keep_off_m 0, or the robot's own object: straight through, no path
    for m in (machine(goal_xy=(8.0, 1.0), keep_off_m=0.0), machine(goal_xy=(8.0, 1.0))):
        if m.params.keep_off_m > 0.0:
            m.step(0.0, snap(pose=(1.0, 1.0, 0.0)))
            m.m.object_id = 'bar2'
        m.step(0.05, snap(t=0.05, pose=(1.0, 1.0, 0.0), objects=[held()]))
        assert m.m.keeper.path is None


@pytest.mark.parametrize('case, obj, zones', [
    ('held by others', held(), 1),
    ('one end held (a team forming)', held(taken=(True, False)), 1),
    ('nobody holds it', held(taken=(False, False)), 0),
    ('seen too long ago (it moves while carried)', held(age_s=2.5), 0),
])
def test_which_objects_are_kept_off(case, obj, zones):
    m = machine()
    m.step(0.0, snap(pose=(5.0, 5.0, 0.0)))
    assert len(m._keep_off_zones(snap(pose=(5.0, 5.0, 0.0), objects=[obj]))) == zones


def test_a_search_waypoint_where_a_team_carries_is_skipped():
    m = machine()
    m.step(0.0, snap(pose=(5.0, 5.0, 0.0)))
    first = m.m.waypoint
    w = m.m.waypoints[first]
    m.step(0.1, snap(t=0.1, pose=(5.0, 5.0, 0.0), objects=[held(centre=(w[0] + 1.0, w[1]))]))
    assert m.state == 'search'
    assert m.m.waypoint != first and 'taken' in m.m.reason
    # and not where the team no longer is (memory older than keep_off_age_s)
    m = machine()
    m.step(0.0, snap(pose=(5.0, 5.0, 0.0)))
    first = m.m.waypoint
    w = m.m.waypoints[first]
    m.step(0.1, snap(t=0.1, pose=(5.0, 5.0, 0.0),
                     objects=[held(centre=(w[0] + 1.0, w[1]), age_s=3.0)]))
    assert m.m.waypoint == first


def heard(m, t, *carriers, object_id='bar2', state='transport'):
    """Give ``m`` the heartbeat positions of a team (robot2, robot3, ...) heard at ``t``."""
    for i, xy in enumerate(carriers):
        m.peers[f'robot{i + 2}'] = PeerSighting(t_s=t, xy=xy, object_id=object_id,
                                                state=state)


def test_a_team_heard_but_not_seen_is_kept_off_with_the_way_it_goes():
    # two carriers 2 m apart on y = 4, the goal up and to the right: not in the detector's view
    m = machine(delivery_goal_xy=(8.0, 8.0))
    m.step(0.0, snap(pose=(1.0, 1.0, 0.0)))
    heard(m, 0.0, (4.0, 4.0), (6.0, 4.0))
    zones = m._keep_off_zones(snap(pose=(1.0, 1.0, 0.0)))
    r = m.params.keep_off_m
    assert zones[0] == ((4.0, 4.0), (6.0, 4.0), r)
    # the first keep_off_ahead_m of the way from the team's centre toward the goal
    (a, b, radius), = zones[1:]
    assert a == pytest.approx((5.0, 4.0)) and radius == r
    assert b == pytest.approx((5.0 + 0.6 * 3.0, 4.0 + 0.8 * 3.0))
    m.m.echo_map.keep_off(zones)
    assert m.m.echo_map.in_zone((3.0, 4.0)) and m.m.echo_map.in_zone((6.6, 7.8))
    assert not m.m.echo_map.in_zone((8.5, 7.5))       # past the way kept off
    assert not m.m.echo_map.in_zone((1.0, 1.0))


@pytest.mark.parametrize('case, setup, zones', [
    ('a carrying team, this robot without a task', lambda m: None, 2),
    ('the team stands at its object (grasp): no way yet',
     lambda m: heard(m, 0.0, (4.0, 4.0), (6.0, 4.0), state='grasp'), 1),
    ('a team on its way to the ends (approach)',
     lambda m: heard(m, 0.0, (4.0, 4.0), (6.0, 4.0), state='approach'), 0),
    ('heard too long ago', lambda m: heard(m, -2.5, (4.0, 4.0), (6.0, 4.0)), 0),
    ("this robot's own team", lambda m: setattr(m.m, 'object_id', 'bar2'), 0),
    ('this robot carries another object: the team, not its way',
     lambda m: setattr(m.m, 'object_id', 'bar1'), 1),
    ('one carrier heard: a disc about it', lambda m: m.peers.pop('robot3'), 2),
    ('three carriers: every pair, and the way',
     lambda m: heard(m, 0.0, (4.0, 4.0), (6.0, 4.0), (5.0, 5.0)), 4),
    ('keep_off_ahead_m 0: the team only',
     lambda m: setattr(m, 'params', dataclasses.replace(m.params, keep_off_ahead_m=0.0)), 1),
    ('keep_off_m 0: nothing',
     lambda m: setattr(m, 'params', dataclasses.replace(m.params, keep_off_m=0.0)), 0),
])
def test_which_teams_heard_are_kept_off(case, setup, zones):
    m = machine(delivery_goal_xy=(8.0, 8.0))
    m.step(0.0, snap(pose=(1.0, 1.0, 0.0)))
    heard(m, 0.0, (4.0, 4.0), (6.0, 4.0))
    setup(m)
    assert len(m._keep_off_zones(snap(pose=(1.0, 1.0, 0.0)))) == zones, case


def test_the_way_goes_around_a_team_heard_but_not_seen():
    # the carriers' platforms across the straight way to the target, no object in view
    m = machine(goal_xy=(8.0, 1.0))
    heard(m, 0.0, (4.5, 0.2), (4.5, 1.8), state='grasp')
    m.step(0.0, snap(pose=(1.0, 1.0, 0.0)))
    assert m.state == 'fix_target'
    path = m.m.keeper.path
    assert path, 'no path around the team'
    pts = np.array(path)
    gap = np.hypot(pts[:, 0] - 4.5, pts[:, 1] - np.clip(pts[:, 1], 0.2, 1.8))
    assert gap.min() >= m.params.keep_off_m - m.params.map_resolution_m, gap.min()


def test_platform_led_reference_keeps_the_platform_on_its_way_when_the_heading_turns():
    m = machine(goal_xy=(9.0, 1.0))
    m.step(0.0, snap(pose=(1.0, 1.0, 0.0)))
    assert m.state == 'fix_target'
    # the heading reference turns by 90 degrees (a goal to the left): the end-effector
    # reference swings around the platform, the platform reference stays next to the platform
    m.params = dataclasses.replace(m.params, goal_xy=(1.0, 9.0))
    d = m.step(0.05, snap(t=0.05, pose=(1.0, 1.0, 0.0)))
    x_d, offset = np.array(d.reference.x_d), np.array(d.reference.base_offset)
    base_ref = x_d + offset
    assert np.linalg.norm(base_ref - np.array([1.0, 1.0])) <= m.params.lead_max_m + 1e-9
    assert d.reference.theta_d == pytest.approx(math.pi / 2.0)
    assert x_d[1] - 1.0 == pytest.approx(REACH, abs=0.05)    # the arm points to the new way


def test_speed_drops_near_echoes_but_not_to_zero():
    m = machine(goal_xy=(9.0, 1.0), slow_range_m=0.8, min_speed_ratio=0.4)
    assert m._speed_ratio(snap(closest=None)) == 1.0
    assert m._speed_ratio(snap(closest=0.4)) == pytest.approx(0.5)
    assert m._speed_ratio(snap(closest=0.05)) == pytest.approx(0.4)


def test_echo_damper_opposes_only_the_velocity_across_the_echoes():
    from omni_mm.agent.perception import echo_damping_matrix, Odom, Scan
    # echoes left and right (bearings +-90 deg) at 0.5 m; the platform moves diagonally
    ranges = [math.inf] * 16
    ranges[4] = ranges[12] = 0.5
    scan = Scan(stamp_s=0.0, angle_min=0.0, angle_increment=2.0 * math.pi / 16,
                ranges=tuple(ranges), range_min=0.05, range_max=3.0)
    odom = Odom(stamp_s=0.0, x=0.0, y=0.0, yaw=0.0, vx=0.3, vy=0.2, wz=0.0)
    d = echo_damping_matrix(odom, scan, 25.0, 0.8)
    np.testing.assert_allclose(d, d.T)
    np.testing.assert_allclose(-d @ [0.3, 0.2], [0.0, -2.0 * 25.0 * 0.2], atol=1e-12)
    far = Scan(**{**scan.__dict__, 'ranges': tuple(1.0 if math.isfinite(r) else r
                                                   for r in ranges)})
    np.testing.assert_allclose(echo_damping_matrix(odom, far, 25.0, 0.8), np.zeros((2, 2)))
    np.testing.assert_allclose(echo_damping_matrix(odom, scan, 0.0, 0.8), np.zeros((2, 2)))
    yawed = Odom(stamp_s=0.0, x=0.0, y=0.0, yaw=math.pi / 2.0, vx=0.3, vy=0.2, wz=0.0)
    # turned by 90 degrees: the echoes are now along world x, the velocity (-0.2, 0.3) in map
    np.testing.assert_allclose(-echo_damping_matrix(yawed, scan, 25.0, 0.8) @ [-0.2, 0.3],
                               [2.0 * 25.0 * 0.2, 0.0], atol=1e-12)


def _gap_bench():
    import importlib.util
    from pathlib import Path
    spec = importlib.util.spec_from_file_location(
        'bench_reflex_gap', Path(__file__).resolve().parent.parent / 'bench' /
        'bench_reflex_gap.py')
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    return bench


@pytest.mark.parametrize('dt, gap', [(0.02, (0.9, 0.9)), (0.02, (0.6, 1.2)),
                                     (0.05, (1.05, 1.05)), (0.05, (0.75, 1.1))])
def test_the_echo_damper_in_the_filter_holds_still_between_two_obstacles(dt, gap):
    # the nodes' chain without ROS (bench/bench_reflex_gap.py) at the configured gain: the
    # echo damper integrated by the impedance filter (echo_damping_mode: filter, the default)
    # holds the robot still at the product's step (0.02 s) and the missions' (0.05 s), in even
    # and uneven gaps. Added to F_obs as a force on the measured velocity
    # (echo_damping_mode: force) it swings across the gap at the 1 m/s limit in each of
    # these (a carrier waiting at its standoff between a pillar and its partner swings until
    # it touches the bar)
    bench = _gap_bench()
    c = load_node_params(PerceptionParams, config_path('perception.yaml'),
                         'perception').echo_damping_ns_per_m
    assert c > 0.0
    assert bench.held_in_a_gap(c, dt, gap, duration_s=10.0) < 0.02
    assert bench.held_in_a_gap(c, dt, gap, duration_s=10.0, explicit=True) > 0.5


def test_the_gap_hold_benchmark_rests_out_of_reach_and_rejects_bad_steps():
    bench = _gap_bench()
    # pillars 3 m away: no echo within the damper's range or the law's, the kick dies out
    for explicit in (False, True):
        assert bench.held_in_a_gap(25.0, 0.05, (3.0, 3.0), duration_s=6.0,
                                   explicit=explicit) < 1e-3
    with pytest.raises(ValueError, match='dt'):
        bench.held_in_a_gap(5.0, 0.0, (1.0, 1.0))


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


#: a bar lifted by two carriers, centred at (4.4, 1) along x: ends (3.6, 1) and (5.2, 1)
HELD_BAR = ObjectView(object_id='bar1', pose=(4.4, 1.0, 0.0), carriers=2,
                      grasp_points=((3.6, 1.0), (5.2, 1.0)), taken=(True, True), age_s=0.0,
                      distance_m=1.4, nearest_free=None)


def _carrying_leader(goal, share_way_m=0.0, **memory):
    # this robot holds the left end (3.6, 1) of a bar centred at (4.4, 1): its partner is at +x
    m = machine(carry_plan=False, share_way_m=share_way_m)
    fields = {'object_id': 'bar1', 'grasp_index': 0, 'grasp_point': (3.6, 1.0),
              'object_centre': (4.4, 1.0), 'grasped': True}
    fields.update(memory)
    at(m, 'carry', **fields)
    view = HELD_BAR
    leader = dataclasses.replace(LEADER, goal=goal, grasp_point=(3.6, 1.0))
    out = None
    for k in range(4):
        out = m.step(1.0 + 0.1 * k, snap(t=1.0 + 0.1 * k, pose=(3.0, 1.0, 0.0),
                                         objects=[view]), leader)
    return m, out


def test_a_first_leader_whose_way_goes_back_through_its_partner_holds_and_reports_it():
    m, out = _carrying_leader(goal=(9.0, 1.0))          # the way is through the partner
    assert m.state == 'carry' and out.state['progress_ok'] is False
    assert 'back through the partners' in out.state['reason']
    assert out.reference.xd_d == (0.0, 0.0)
    m, out = _carrying_leader(goal=(-5.0, 1.0))         # the way is away from it: leads
    assert out.state['progress_ok'] is True and out.reference.xd_d[0] < -0.05


def _leading(m, goal, t0=1.0, steps=4, pose=(3.0, 1.0, 0.0), partners=('robot2',),
             **memory):
    """Step ``m``, leading bar1 (left end, partner at +x) toward ``goal``; return the outputs."""
    at(m, 'carry', object_id='bar1', grasp_index=0, grasp_point=(3.6, 1.0),
       object_centre=(4.4, 1.0), grasped=True, **memory)
    leader = dataclasses.replace(LEADER, goal=goal, grasp_point=(3.6, 1.0), partners=partners)
    return [m.step(t0 + 0.1 * k, snap(t=t0 + 0.1 * k, pose=pose, objects=[HELD_BAR]), leader)
            for k in range(steps)]


def _taking_the_lead(m, goal):
    """
    Make ``m`` bar1's follower at (3, 1), then its leader toward ``goal``, for two ticks.

    Returns the second tick's output and the assignment (a first change of leader: the
    lead-out point is set on the second tick).
    """
    at(m, 'comply', object_id='bar1', grasp_index=0, grasp_point=(3.6, 1.0),
       object_centre=(4.4, 1.0), grasped=True)
    leader = dataclasses.replace(LEADER, goal=goal, grasp_point=(3.6, 1.0))
    m.step(1.0, snap(t=1.0, pose=(3.0, 1.0, 0.0), objects=[HELD_BAR]), leader)
    return m.step(1.1, snap(t=1.1, pose=(3.0, 1.0, 0.0), objects=[HELD_BAR]), leader), leader


def test_a_leader_whose_way_goes_back_at_an_angle_swings_the_team_about_the_far_end():
    # the goal 34 degrees off the way back through the partner (cosine 0.83): the leader moves
    # across the object's axis toward the way's side (+y), turning the object about its far
    # end; it does not hold, nor report blocked, nor push its partner (no motion along +x)
    m = machine(carry_plan=False)
    out = _leading(m, goal=(9.0, 5.0))[-1]
    assert m.state == 'carry' and out.state['progress_ok'] is True
    assert 'swinging' in out.state['reason'] and lead_of(m).swinging
    assert out.reference.xd_d[1] > 0.05
    pos, back, way = np.array([3.0, 1.0]), np.array([1.0, 0.0]), np.array([4.6, 2.6])
    heading = m.states['carry']._swing(1.4, snap(t=1.4, pose=(3.0, 1.0, 0.0)), way, back) - pos
    assert heading[0] == pytest.approx(0.0, abs=1e-12) and heading[1] > 0.0   # across only
    # the goal on the other side: down (the area reaching below, else the arc leaves it)
    for area, swings in (((0.0, -5.0, 10.0, 10.0), True), ((0.0, 0.0, 10.0, 10.0), False)):
        m = BehaviourMachine(ActionSelectionParams(search_area_m=area, carry_plan=False),
                             'robot1')
        below = _leading(m, goal=(9.0, -3.0))[-1]
        assert lead_of(m).swinging is swings and (below.reference.xd_d[1] < -0.05) is swings
    # swing_cos at carry_back_cos: never; straight back: holds (the way through the partner)
    for m, goal in ((machine(carry_plan=False, swing_cos=0.7), (9.0, 5.0)),
                    (machine(carry_plan=False), (9.0, 1.5))):
        out = _leading(m, goal=goal)[-1]
        assert out.state['progress_ok'] is False and out.reference.xd_d == (0.0, 0.0)
        assert 'back through the partners' in out.state['reason']


def _below(**params):
    # the area reaching below the bar too: both sides of its axis have room to swing; the
    # echoes shared
    params.setdefault('share_echoes_s', 1.0)
    return BehaviourMachine(ActionSelectionParams(search_area_m=(0.0, -5.0, 10.0, 10.0),
                                                  **params), 'robot1')


def test_a_leader_whose_way_goes_straight_back_holds_before_and_after_a_switch():
    # the goal straight behind the partner (the way through it, cosine 1): the leader holds
    # and reports blocked (the lead changes hands), with room to swing on both sides, before
    # and after a change of leader, with or without shared echoes
    for m, took_over in ((_below(carry_plan=False), False),
                         (_below(carry_plan=False), True),
                         (_below(carry_plan=False, share_echoes_s=0.0), True)):
        out = _leading(m, goal=(9.0, 1.0), took_over=took_over)[-1]
        assert out.state['progress_ok'] is False and out.reference.xd_d == (0.0, 0.0)
        assert 'back through the partners' in out.state['reason'] and not lead_of(m).swinging


def test_after_a_switch_a_leader_that_cannot_swing_plans_around_its_own_team_before_holding():
    # the way to the goal goes back along the object at an angle (its plan runs beside the
    # bar, through where the partner stands: the team has no echoes) and a wall 1.4 m above
    # the leader is on the swing's arc. Once the lead has changed hands the leader plans
    # again with its team (the object to the far carrier) as echoes, and leads away from
    # the partner (-x) round the wall; before any switch it holds as before (the role switch)
    def lead(took_over, partners=('robot2',), led_out=False, **params):
        m = _below(**params)
        m.step(0.0, snap(pose=(3.0, 1.0, 0.0)))
        m.m.echo_map.add(0.9, [(x, 2.4) for x in np.arange(2.7, 3.41, 0.1)])
        return m, _leading(m, goal=(9.0, 5.0), took_over=took_over, steps=6,
                           partners=partners, led_out=led_out)[-1]

    m, out = lead(True)
    assert lead_of(m).around_team and out.state['progress_ok'] is True
    assert out.state['reason'] == 'leading to the goal (planned around the team)'
    assert out.reference.xd_d[0] < -0.05                 # away from the partner, not into it
    assert all(abs(y - 1.0) > 0.6 or x < 3.0 for x, y in m.m.keeper.path[1:])   # off the team
    # nor in the lead that began with its lead-out: the old leader, still at the pen's
    # mouth, would be pushed back into the pen as the new leader went round it (a stalled
    # lead-out); it holds and the lead goes back to the old leader
    for m, out in (lead(False), lead(True, team_keep_off_m=0.0),
                   lead(True, partners=('robot2', 'robot3')),    # (a pair only)
                   lead(True, led_out=True)):
        assert not lead_of(m).around_team and out.state['progress_ok'] is False
        assert 'back through the partners' in out.state['reason']
    # a new lead (after the role handed over and back) begins without it
    m, _ = lead(True)
    m._go(2.0, 'comply', 'role switched to follower')
    m._go(2.1, 'carry', 'role switched to leader')
    assert not lead_of(m).around_team


def test_a_path_keeper_plans_around_extra_cells_taken_as_echoes():
    from omni_mm.agent.local_map import EchoMap, PathKeeper
    em = EchoMap((0.0, 0.0, 6.0, 6.0), 0.2, 0.4, 100.0)
    keeper = PathKeeper(1.0, 0.75)
    assert keeper.update(0.0, em, (1.0, 3.0), (5.0, 3.0)) is None      # straight: no path
    wall = em.zone_mask([((3.0, 1.5), (3.0, 4.5), 0.1)])
    path = keeper.update(2.0, em, (1.0, 3.0), (5.0, 3.0), wall)
    assert path is not None and min(abs(y - 3.0) for x, y in path if abs(x - 3.0) < 0.2) > 1.5
    assert not em.seen.max() > 0.0                       # the memory itself is untouched
    # given as a callable, the cells are built only when a plan is made (once a period)
    keeper, calls = PathKeeper(1.0, 0.75), []

    def cells():
        calls.append(1)
        return wall
    for t in np.arange(0.0, 3.0, 0.1):
        lazy = keeper.update(float(t), em, (1.0, 3.0), (5.0, 3.0), cells)
    assert len(calls) == 3 and lazy == path


def test_a_swing_needs_its_arc_free_and_stops_when_the_way_does_not_turn():
    # a wall 0.8 m above the leader, on the side it would swing to: it holds
    m = machine(carry_plan=False)
    m.step(0.0, snap(pose=(3.0, 1.0, 0.0)))
    m.m.echo_map.add(0.9, [(x, 1.8) for x in np.arange(2.0, 4.01, 0.1)])
    out = _leading(m, goal=(9.0, 5.0))[-1]
    assert out.state['progress_ok'] is False and not lead_of(m).swinging
    # free, but the robot does not move (something the sonar missed): the way does not turn,
    # and after progress_window_s the swing stops and the leader holds (the lead changes hands)
    m = machine(carry_plan=False)
    window = m.params.progress_window_s
    outs = _leading(m, goal=(9.0, 5.0), steps=int((window + 1.0) / 0.1))
    assert 'swinging' in outs[0].state['reason']
    assert outs[-1].state['progress_ok'] is False and not lead_of(m).swinging
    assert 'back through the partners' in outs[-1].state['reason']


def test_a_leader_does_not_drag_the_object_across_an_obstacle_it_turns_round():
    # the leader (3, 1) leads bar1 (partner at +x, its platform about (5.8, 1)) up toward
    # (3, 9). A wall at x = 4.6 from y = 1.9 up stands beside the object (0.9 m off its axis):
    # leading up now would put the wall between the leader and its partner (the object and
    # the partner's platform, straddle_half_width_m each side, dragged across its end)
    def lead(*walls, partners=('robot2',), **params):
        m = machine(carry_plan=False, **params)
        m.step(0.0, snap(pose=(3.0, 1.0, 0.0)))
        for wall in walls:
            m.m.echo_map.add(0.9, wall)
        return m, _leading(m, goal=(3.0, 9.0), partners=partners)[-1]

    beside = _wall(4.6, 1.9, 3.5)
    m, out = lead()                                     # nothing there: leads up
    assert out.state['progress_ok'] is True and out.reference.xd_d[1] > 0.05
    assert out.state['reason'] == 'leading to the goal'
    m, out = lead(beside)                               # pulls the team straight out first
    assert out.state['progress_ok'] is True
    assert out.reference.xd_d[0] < -0.05 and abs(out.reference.xd_d[1]) < 0.02
    assert 'pulling the team straight out' in out.state['reason']
    m, out = lead(beside, straddle_check_m=0.0)         # the check off: leads up as before
    assert out.reference.xd_d[1] > 0.05 and out.state['reason'] == 'leading to the goal'
    m, out = lead(beside, partners=('robot2', 'robot3'))   # three carriers: no check
    assert out.reference.xd_d[1] > 0.05 and out.state['reason'] == 'leading to the goal'
    m, out = lead(beside, _wall(1.7, 0.2, 2.0))        # no room behind it: leads as before
    assert out.state['progress_ok'] is True and out.reference.xd_d[1] > 0.05
    assert out.state['reason'] == 'leading to the goal'
    m, out = lead(_wall(4.6, 0.4, 3.5))                 # already across the wall: no help here
    assert out.state['progress_ok'] is True and out.reference.xd_d[1] > 0.05
    m, out = lead(beside, straddle_half_width_m=0.0)    # a thin band slips past the wall's end
    assert out.reference.xd_d[1] > 0.05 and out.state['reason'] == 'leading to the goal'
    # the wall seen by the partner only (kept apart from the leader's echo memory, not
    # planned over): the check reads it too, and the leader pulls out first
    m = machine(carry_plan=False)
    _leading(m, goal=(3.0, 9.0), steps=1)
    m.m.team_grasps = HELD_BAR.grasp_points
    assert m.add_shared_echoes(0.9, 'bar1', beside) == len(beside)
    assert not m.m.echo_map.seen.max() > 0.0
    out = _leading(m, goal=(3.0, 9.0))[-1]
    assert 'pulling the team straight out' in out.state['reason']
    assert out.reference.xd_d[0] < -0.05 and abs(out.reference.xd_d[1]) < 0.02
    # ... for partner_echo_memory_s only: 10 s later the leader leads up
    out = _leading(m, goal=(3.0, 9.0), t0=11.0)[-1]
    assert out.reference.xd_d[1] > 0.05 and out.state['reason'] == 'leading to the goal'
    # with hysteresis: 0.9 m further out (wall 2.5 m ahead of the leader, object 1.6 m) the
    # way 1 m ahead is clear, 1.5 m ahead it is not: a leader that was pulling out goes on
    m, _ = lead(beside)
    here = snap(t=2.0, pose=(2.1, 1.0, 0.0), objects=[HELD_BAR])
    way, back = np.array([2.1, 9.0]), np.array([1.0, 0.0])
    assert lead_of(m).straddling
    assert m.states['carry']._straddle(2.0, here, way, back) == pytest.approx((1.1, 1.0))
    lead_of(m).straddling = False
    assert m.states['carry']._straddle(2.0, here, way, back) is None and not lead_of(m).straddling
    with pytest.raises(ConfigError):
        ActionSelectionParams(straddle_check_m=-1.0)


def test_echo_cells_grown_by_one_cell_close_a_diagonal_wall():
    # a wall at 45 degrees, one echo per cell: a sampled line could pass between two diagonal
    # neighbours; the grown cells (occupied) do not let it, the inflated map is not needed
    from omni_mm.agent.local_map import EchoMap
    grid = EchoMap((0.0, 0.0, 4.0, 4.0), 0.2, 0.5, 100.0)
    grid.add(0.0, [(1.0 + 0.2 * k + 0.1, 1.0 + 0.2 * k + 0.1) for k in range(10)])
    occ = grid.occupied(0.0)
    assert int(occ.sum()) > 10 and bool(occ[grid.cell((1.1, 1.1))])
    across = ((1.05, 2.95), (3.05, 0.95))       # through the corner two wall cells share
    assert grid.line_free(0.0, *across, grid.seen >= 0.0)              # the raw cells: slips
    assert not grid.line_free(0.0, *across, occ)
    assert grid.line_free(0.0, (0.3, 3.5), (0.3, 0.3), occ)           # beside it
    assert not bool(occ[grid.cell((3.6, 0.4))])
    assert not grid.occupied(200.0).any()                              # forgotten


def test_a_robot_taking_over_the_lead_first_leads_the_team_away_from_its_partners():
    m = machine(carry_plan=False, lead_out_m=2.0)
    out, leader = _taking_the_lead(m, goal=(9.0, 5.0))
    view = HELD_BAR
    assert m.state == 'carry' and lead_of(m).lead_out == pytest.approx((1.0, 1.0))
    assert out.reference.xd_d[0] < -0.05 and 'away from the partners' in m.m.reason
    assert lead_of(m).led_out
    # the lead coming back to it later in the same transport: no second lead-out
    m.step(1.2, snap(t=1.2, pose=(3.0, 1.0, 0.0), objects=[view]),
           dataclasses.replace(leader, role='follower'))
    assert m.state == 'comply'
    m.step(1.3, snap(t=1.3, pose=(3.0, 1.0, 0.0), objects=[view]), leader)
    assert m.state == 'carry' and not lead_of(m).led_out
    m.step(1.4, snap(t=1.4, pose=(3.0, 1.0, 0.0), objects=[view]), leader)
    assert m.state == 'carry' and lead_of(m).lead_out is None


def test_a_new_leader_hands_the_lead_back_once_it_has_led_the_team_out():
    # the lead-out toward (1, 1) reached: the new leader holds and reports blocked (the lead
    # goes back to the old leader)
    m = machine(carry_plan=False, lead_out_m=2.0)
    _, leader = _taking_the_lead(m, goal=(9.0, 9.0))
    assert lead_of(m).lead_out == pytest.approx((1.0, 1.0))
    out = m.step(1.2, snap(t=1.2, pose=(1.1, 1.0, 0.0), ee=(1.1 + REACH, 1.0),
                           objects=[HELD_BAR]), leader)
    assert m.state == 'carry' and lead_of(m).lead_out is None
    assert out.state['progress_ok'] is False and out.reference.xd_d == (0.0, 0.0)
    assert 'the lead goes back' in out.state['reason']
    m._go(1.3, 'comply', 'role switched to follower')
    m._go(1.4, 'carry', 'role switched to leader')
    assert not lead_of(m).handing_back


@pytest.mark.parametrize('turn_deg, expected', [
    (45.0, (3.0 - 1.5 * math.sqrt(2.0), 1.0 + 1.5 * math.sqrt(2.0))),
    (0.0, (0.6, 1.0))])
def test_a_lead_out_toward_the_worlds_edge_turns_into_free_space(turn_deg, expected):
    # the new leader 3 m from the area's left edge, its partner to the east: 3 m straight out
    # is x = 0, outside the area margin (map_inflate_m 0.55): a lead-out straight out would
    # stall against the wall with the old leader still in what blocked it. The smallest turn
    # whose way stays free for 3 m: 45 degrees, away from the bottom edge (y = 1 is 0.45 m
    # inside the margin: turned toward it the way leaves the area at once); not turned, the
    # way as far as it is free (0.2 m samples: x = 0.6)
    m = machine(carry_plan=False, lead_out_m=3.0, lead_out_turn_deg=turn_deg)
    out, _ = _taking_the_lead(m, goal=(9.0, 5.0))
    assert m.state == 'carry' and 'away from the partners' in m.m.reason
    assert lead_of(m).lead_out == pytest.approx(expected)
    assert out.reference.xd_d[0] < -0.05
    assert m._place_free(np.array(lead_of(m).lead_out), m._blocked())
    with pytest.raises(ConfigError, match='lead_out_turn_deg'):
        ActionSelectionParams(lead_out_turn_deg=120.0)


def test_the_state_tells_the_point_the_platform_heads_for():
    # the lead-out point, then the swing point; a holding leader aims where it stands; a
    # machine without data aims nowhere
    m = machine(carry_plan=False, lead_out_m=2.0)
    out, leader = _taking_the_lead(m, goal=(9.0, 5.0))
    assert out.state['aim'] == pytest.approx([1.0, 1.0])
    msgs.encode('behaviour_state', out.state)   # valid against its schema
    lead_of(m).lead_out = None
    out = m.step(1.2, snap(t=1.2, pose=(3.0, 1.0, 0.0), objects=[HELD_BAR]), leader)
    # (the way to the goal goes back at an angle: the swing across the axis, the goal's side)
    assert 'swinging' in out.state['reason'] and out.state['aim'][1] > 1.5
    m, out = _carrying_leader(goal=(9.0, 1.0))   # holds: its way goes through the partner
    assert out.state['progress_ok'] is False and out.state['aim'] == pytest.approx([3.0, 1.0])
    m = machine()
    assert m.step(0.0, snap(t=0.0), None).state['aim'] is not None   # the search's way
    out = m.step(0.1, snap(t=0.1, ok=False), None)                    # no data: holds, no aim
    assert m.state == 'wait_data' and out.state['aim'] is None
    msgs.encode('behaviour_state', out.state)


def test_a_holding_leader_tells_the_way_it_would_take():
    m, out = _carrying_leader(goal=(9.0, 1.0), share_way_m=10.0)   # holds: way through partner
    way = np.array(out.state['way'])
    assert way[0] == pytest.approx((3.0, 1.0)) and way[-1][0] > 3.0
    assert float(np.sum(np.linalg.norm(np.diff(way, axis=0), axis=1))) <= \
        m.params.share_way_m + 1e-6
    msgs.encode('behaviour_state', out.state)   # valid against its schema
    m, out = _carrying_leader(goal=(-5.0, 1.0), share_way_m=10.0)   # leads: nothing to tell
    assert out.state['way'] == []
    m, out = _carrying_leader(goal=(9.0, 1.0), share_way_m=10.0)
    m.set_params(dataclasses.replace(m.params, share_way_m=0.0))
    out = m.step(1.5, snap(t=1.5, pose=(3.0, 1.0, 0.0), objects=[HELD_BAR]),
                 dataclasses.replace(LEADER, goal=(9.0, 1.0), grasp_point=(3.6, 1.0)))
    assert out.state['progress_ok'] is False and out.state['way'] == []


def test_the_way_told_is_the_kept_path_to_that_target_only():
    m = machine(share_way_m=10.0)
    m.step(0.0, snap(pose=(3.0, 1.0, 0.0)))
    m.m.keeper.path = [(3.0, 1.0), (3.0, 4.0), (9.0, 4.0), (9.0, 1.0)]
    m.m.keeper.target = (9.0, 1.0)
    way = m.states['carry']._way_to_share(np.array([3.0, 1.0]), np.array([9.0, 1.0]))
    assert way == ((3.0, 1.0), (3.0, 4.0), (9.0, 4.0), (9.0, 3.0))   # its first 10 m
    # a kept path to another target (left over from the lead-out, say) is not told
    way = m.states['carry']._way_to_share(np.array([3.0, 1.0]), np.array([9.0, 2.0]))
    assert way == ((3.0, 1.0), pytest.approx((9.0, 2.0)))


#: the way the partner at (5.8, 1) would take out of a pen open toward -x: back 2 m, 2 m to
#: the side, then on toward +x round the pen
HANDED_WAY = ((5.8, 1.0), (3.8, 1.0), (3.8, 3.0), (7.0, 3.0))


def _taking_over(way, echoes=(), share_way_m=10.0):
    m = machine(carry_plan=False, lead_out_m=2.0, share_way_m=share_way_m)
    at(m, 'comply', object_id='bar1', grasp_index=0, grasp_point=(3.6, 1.0),
       object_centre=(4.4, 1.0), grasped=True)
    leader = dataclasses.replace(LEADER, goal=(9.0, 5.0), grasp_point=(3.6, 1.0), way=way)
    for t in (1.0, 1.1):
        out = m.step(t, dataclasses.replace(snap(t=t, pose=(3.0, 1.0, 0.0),
                                                 objects=[HELD_BAR]), echoes=echoes), leader)
    return m, out, leader


def test_a_new_leader_pulls_the_old_leader_along_the_way_it_handed_over():
    # this robot (3, 1) holds the left end; the old leader stands off the right end at
    # (5.8, 1): the team is 2.8 m long
    m, out, leader = _taking_over(HANDED_WAY)
    assert m.state == 'carry' and lead_of(m).lead_out is None and not lead_of(m).lead_out_pending
    assert lead_of(m).shared_way == list(HANDED_WAY)
    assert 'pulling the old leader along its way' in m.m.reason
    assert out.reference.xd_d[0] < -0.05 and abs(out.reference.xd_d[1]) < 1e-6
    assert out.state['progress_ok'] is True
    # the old leader at (3.8, 1.5), on the way's turn to +y: this robot, 2.8 m ahead along
    # it at (3.8, 4.3) and facing back (-y), pulls toward +y (not round the corner: the
    # trailer would cut it)
    turned = m.step(1.2, snap(t=1.2, pose=(3.8, 4.3, -math.pi / 2), ee=(3.8, 4.3 - REACH),
                              objects=[HELD_BAR]), leader)
    assert turned.reference.xd_d[1] > 0.05 and turned.reference.xd_d[1] > 4 * abs(
        turned.reference.xd_d[0])
    assert lead_of(m).shared_way is not None
    # the old leader at the turn to +x: its way turns away from the team's axis (+y) and
    # the handed-over way ends; its own way to the goal (9, 5) is free: it leads
    m.step(1.3, snap(t=1.3, pose=(3.8, 5.8, -math.pi / 2), ee=(3.8, 5.8 - REACH),
                     objects=[HELD_BAR]), leader)
    assert lead_of(m).shared_way is None


def test_a_handed_over_way_ends_where_it_turns_away_from_the_team():
    # pulled along +y, the old leader (2.8 m behind this robot) nears the way's turn to +x at
    # (3.8, 3): the handed-over way ends there, not before
    m, _, leader = _taking_over(HANDED_WAY)
    ended = None
    for k, y in enumerate(np.arange(4.3, 6.2, 0.1)):
        t = 1.2 + 0.1 * k
        m.step(t, snap(t=t, pose=(3.8, float(y), -math.pi / 2), ee=(3.8, float(y) - REACH),
                       objects=[HELD_BAR]), leader)
        if lead_of(m).shared_way is None:
            ended = float(y)
            break
    assert ended is not None and 2.6 <= ended - 2.8 <= 3.1, ended   # the old leader: y


def test_the_assignment_payload_carries_the_way_handed_over():
    from omni_mm.agent.negotiation import Assignment as TeamAssignment
    sent = TeamAssignment(robot='robot1', object_id='bar1', grasp_index=0,
                          grasp_point=(3.6, 1.0), role='leader', leader='robot1',
                          partners=('robot2',), goal=(9.0, 5.0), phase='transport',
                          way=HANDED_WAY)
    text = msgs.encode('assignment', sent.to_payload(1.0))
    got = Assignment.from_payload(msgs.decode('assignment', text))
    assert got.way == HANDED_WAY and got.role == 'leader'
    older = json.loads(text)
    del older['way']                                                  # an older payload
    assert Assignment.from_payload(msgs.decode('assignment', json.dumps(older))).way == ()


def test_a_handed_over_way_ends_where_the_new_leaders_memory_finds_it_blocked_ahead():
    m, _, leader = _taking_over(HANDED_WAY)
    assert lead_of(m).shared_way is not None
    wall = tuple((2.0, 0.4 + 0.1 * k) for k in range(13))      # seen now, 1 m ahead
    m.step(1.2, dataclasses.replace(snap(t=1.2, pose=(3.0, 1.0, 0.0), objects=[HELD_BAR]),
                                    echoes=wall), leader)
    assert lead_of(m).shared_way is None


def test_a_handed_over_way_that_the_new_leaders_memory_finds_blocked_is_not_taken():
    wall = tuple((2.0, 0.4 + 0.1 * k) for k in range(13))      # across y 0.4 .. 1.6 at x = 2
    m, out, _ = _taking_over(HANDED_WAY, echoes=wall)
    assert lead_of(m).shared_way is None and lead_of(m).lead_out is not None   # the lead-out, as before
    assert 'the way handed over is blocked here' in m.m.reason
    m, out, _ = _taking_over(())                                 # nothing handed over
    assert lead_of(m).shared_way is None and lead_of(m).lead_out == pytest.approx((1.0, 1.0))
    m, out, _ = _taking_over(HANDED_WAY, share_way_m=0.0)        # off (the default)
    assert lead_of(m).shared_way is None and lead_of(m).lead_out == pytest.approx((1.0, 1.0))
    # a way that does not start away from this robot is not taken either
    m, out, _ = _taking_over(((5.8, 1.0), (7.8, 1.0)))
    assert lead_of(m).shared_way is None and 'does not start away from this robot' in m.m.reason


@pytest.mark.parametrize('moving', [False, True])
def test_a_lead_out_that_makes_no_progress_ends(moving):
    # the new leader leads out 2 m toward (1, 1); held where it is (a wall in the way) it
    # ends the lead-out after progress_window_s and hands the lead back; moving out it keeps
    # it (no swing: the goal lies 34 degrees off the way back)
    m = machine(carry_plan=False, lead_out_m=2.0, swing_cos=0.7)
    _, leader = _taking_the_lead(m, goal=(9.0, 5.0))
    assert lead_of(m).lead_out == pytest.approx((1.0, 1.0))
    window = m.params.progress_window_s
    reasons = []
    for t in np.arange(1.2, 1.2 + window + 0.5, 0.1):
        x = 3.0 - (0.1 * (t - 1.1) if moving else 0.0)        # 0.1 m/s out, or held
        out = m.step(float(t), snap(t=float(t), pose=(x, 1.0, 0.0), ee=(x + REACH, 1.0),
                                    objects=[HELD_BAR]), leader)
        reasons.append(m.m.reason)
    assert m.state == 'carry'
    if moving:
        assert lead_of(m).lead_out is not None and out.reference.xd_d[0] < 0.0
        return
    # then it hands the lead back: it holds (and the partner will lead)
    assert lead_of(m).lead_out is None and 'away from the partners' in reasons[0]
    assert out.state['progress_ok'] is False and out.reference.xd_d == (0.0, 0.0)
    assert 'the lead goes back' in reasons[-1]


@pytest.mark.parametrize('goal, fits', [((6.0, 8.0), True), ((1.0, 8.0), False)])
def test_the_leaders_place_at_the_goal_turns_until_the_team_fits_inside_the_area(goal, fits):
    # the leader stands 1.4 m from the object centre, its partner as far on the other side;
    # with the goal 1 m from the wall x = 0 the leader's place (-0.4, 8) is outside (margin
    # map_inflate_m), so the place turns about the goal (15 degree steps, nearer side first)
    # until both fit
    m, out = _carrying_leader(goal=goal)
    target = np.array(out.reference.base_target)
    offset = target - np.array(goal)
    assert float(np.linalg.norm(offset)) == pytest.approx(1.4, abs=1e-6)
    if fits:
        assert offset == pytest.approx((-1.4, 0.0), abs=1e-6)
        return
    margin = m.params.map_inflate_m
    for place in (target, np.array(goal) - offset):
        assert margin <= place[0] <= 10.0 - margin and margin <= place[1] <= 10.0 - margin
    turn = math.degrees(math.acos(float(offset @ np.array([-1.0, 0.0])) / 1.4))
    assert turn == pytest.approx(75.0, abs=1e-6)     # the smallest 15-degree turn that fits
    assert target[1] < goal[1]                         # on the side of the leader (y = 1)


def _inside(place, margin):
    return bool(margin <= place[0] <= 10.0 - margin and margin <= place[1] <= 10.0 - margin)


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
    # goal (1.4, 1.5) 1.4 and 1.5 m from two walls (margin map_inflate_m 0.55) no heading fits
    # (a corner a three-carrier team presses into); at (1.6, 1.7) only a band 14 degrees
    # wide does, which 15-degree turns hit or miss as the reach wanders (the target jumps
    # 2.3 m by turns). The object centre docks at the
    # nearest place within dock_shift_max_m where a DOCK_BAND_DEG band fits, and the leader's
    # place turns to fit there; with no shift allowed the place is the old one, outside
    from omni_mm.agent.behaviour import DOCK_BAND_DEG
    goal = np.array(goal)
    m = machine(carry_plan=False, dock_shift_max_m=shift_m)
    at(m, 'carry', object_id='bar1', grasp_index=0, grasp_point=(3.6, 1.0),
       object_centre=(4.4, 1.0), grasped=True)
    leader = dataclasses.replace(LEADER, goal=tuple(goal), grasp_point=(3.6, 1.0))
    for k in range(4):
        out = m.step(1.0 + 0.1 * k, snap(t=1.0 + 0.1 * k, pose=(3.0, 1.0, 0.0),
                                         objects=[HELD_BAR]), leader)
    target = np.array(out.reference.base_target)
    margin = m.params.map_inflate_m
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
    m = machine(carry_plan=False)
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
    # carrier reaches the area's margin (map_inflate_m), the leader turns the bar about the
    # far end and still delivers
    # (the closed loop is bench/bench_docking.py's: the leader's platform moves toward its
    # target at the carry speed, the far end slides along the bar)
    spec = importlib.util.spec_from_file_location(
        'bench_docking', Path(__file__).resolve().parents[1] / 'bench' / 'bench_docking.py')
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    run = bench.towed_docking(goal=(9.95, 10.36), centre=(9.57, 8.37), yaw=0.72)
    assert run.delivered
    assert run.nearest_m >= machine().params.map_inflate_m, run.nearest_m


def test_a_leader_parked_at_its_place_with_the_object_short_of_the_goal_reports_blocked():
    # the goal such that the leader's place is where it stands: no progress to make, but the
    # transport goes on (the object not at the goal): after twice the progress window, blocked
    m, out = _pulling_leader(goal=(4.4, 1.0))
    assert out.state['progress_ok'] is True
    view = HELD_BAR
    leader = dataclasses.replace(LEADER, goal=(4.4, 1.0), grasp_index=1, grasp_point=(5.2, 1.0))
    window = m.params.progress_window_s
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
    # the object 1 m from the goal (inside dock_radius_m), the leader's steer place far from
    # where it stands (it presses toward it, a wall in the way): it never parks, but the object
    # makes no progress for twice the progress window, so the lead must change hands. An
    # object that does come closer (here 0.05 m/s) keeps it leading
    m, out = _pulling_leader(goal=(5.4, 1.0))
    leader = dataclasses.replace(LEADER, goal=(5.4, 1.0), grasp_index=1, grasp_point=(5.2, 1.0))
    window = 2.0 * m.params.progress_window_s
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
    # the object 2 m from the goal (under lead_out_m): leading away would undo the transport
    m = machine(carry_plan=False, lead_out_m=3.0)
    _taking_the_lead(m, goal=(4.4, 3.0))
    assert m.state == 'carry' and lead_of(m).lead_out is None and not lead_of(m).lead_out_pending


@pytest.mark.parametrize('start', [(2.0, 1.2), (2.0, 0.7), (5.0, 3.0), (5.0, -1.0), (8.0, 1.5),
                                   (3.0, 2.5), (7.0, -0.5), (5.68, 2.87), (5.75, -0.85)])
def test_the_way_to_a_far_end_keeps_clear_of_the_object_on_the_floor(start):
    # a bar on the floor from (4.2, 1) to (5.8, 1), the robot going to its +x end from all
    # around (beyond the other end too): every leg before the last keeps approach_clearance_m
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
    way = [np.array(start)] + [np.array(v) for v in (approach_memory(m).approach_via or ())] + [standoff]
    ends = (np.array((4.2, 1.0)), np.array((5.8, 1.0)))
    clearance = m.params.approach_clearance_m
    for a, b in zip(way[:-2], way[1:-1]):
        assert _segment_gap(a, b, *ends) >= clearance - 1e-9, (start, way)
    assert _segment_gap(way[-2], way[-1], *ends) >= REACH - 1e-6, (start, way)


@pytest.mark.parametrize('offset, passed', [(0.5, False), (0.25, True)])
def test_a_way_point_the_platform_is_held_off_is_passed_once_it_comes_no_nearer(offset,
                                                                                passed):
    # going round the bar on the floor, an obstacle's repulsion holds the platform 0.25 m off
    # the way point (a crate beside the point beside the standoff; without this rule the
    # robot stands there to the time limit): within standoff_reached_m and no nearer
    # for half progress_window_s, the next point is taken. Farther off, it keeps heading there
    m = machine()
    task = dataclasses.replace(LEADER, phase='approach', grasp_index=1, grasp_point=(5.8, 1.0))
    start = (2.0, 1.2, 0.0)
    m.step(0.0, snap(t=0.0, pose=start, objects=[bar()]), task)
    m.step(0.1, snap(t=0.1, pose=start, objects=[bar()]), task)
    route = approach_memory(m).approach_via
    assert route is not None and len(route) == 2
    first = np.array(route[0])
    window = m.params.progress_window_s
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
    # spring would pull it in with 90 N); within grasp_close_m: requested; and after
    # grasp_retry_s whatever the gap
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


def _carrier(name, state, grasp_index, pose, **params):
    params.setdefault('share_echoes_s', 1.0)
    m = BehaviourMachine(ActionSelectionParams(search_area_m=(0.0, 0.0, 10.0, 10.0),
                                               carry_plan=False, **params), name)
    gp = HELD_BAR.grasp_points[grasp_index]
    at(m, state, object_id='bar1', grasp_index=grasp_index, grasp_point=gp,
       object_centre=(4.4, 1.0), grasped=True)
    return m, pose


def _carry_step(m, t, pose, role, echoes=()):
    task = dataclasses.replace(LEADER, role=role, goal=(9.0, 9.0),
                               grasp_index=0 if pose[0] < 4.4 else 1,
                               grasp_point=(3.6, 1.0) if pose[0] < 4.4 else (5.2, 1.0),
                               partners=('robot2',) if role == 'leader' else ('robot1',))
    view = dataclasses.replace(snap(t=t, pose=pose, objects=[HELD_BAR]), echoes=tuple(echoes))
    return m.step(t, view, task)


def test_a_carrier_shares_the_echoes_it_saw_and_its_partner_remembers_them():
    # the leader (left end) sees a wall at x = 7.1 ahead of its partner and, 0.4 m from the
    # partner's grasp point, the partner itself (not remembered, not shared). Its partner
    # (right end, complying) sees nothing: after the message the wall is in its memory of the
    # partners' echoes, and it sends nothing on (only what it saw itself travels)
    wall = [(7.1, round(0.1 + 0.2 * k, 3)) for k in range(10)]   # one per cell
    a, pa = _carrier('robot1', 'carry', 0, (3.0, 1.0, 0.0))
    b, pb = _carrier('robot2', 'comply', 1, (5.8, 1.0, math.pi))
    _carry_step(a, 1.0, pa, 'leader', echoes=wall + [(5.5, 1.3)])
    _carry_step(b, 1.0, pb, 'follower')
    assert a.state == 'carry' and b.state == 'comply'
    shared = a.take_shared_echoes()
    assert shared is not None and shared[0] == 'bar1'
    assert sorted(shared[1]) == sorted(wall)
    assert a.take_shared_echoes() is None            # taken: nothing new since
    assert b.m.partner_map is None
    # a NaN point and one on this robot (within carry_mask_m of its grasp point) are dropped
    added = b.add_shared_echoes(1.1, 'bar1', list(shared[1]) + [(math.nan, 1.0), (5.0, 1.2)])
    assert added == len(wall)
    pm = b.m.partner_map
    assert pm.occupied(1.1)[pm.cell((7.1, 1.1))] and not pm.seen[pm.cell((5.0, 1.2))] > 0.0
    _carry_step(b, 1.2, pb, 'follower')
    assert b.take_shared_echoes() is None


def test_shared_echoes_are_kept_apart_and_forgotten_sooner():
    # the partner's echoes do not enter the echo memory paths are planned over;
    # they are kept apart for partner_echo_memory_s. Only those near this robot's own grasp
    # point are dropped: a wall beside the sender is kept (it is what the straddle check is
    # for), and the sender left its partners out itself
    b, pb = _carrier('robot2', 'comply', 1, (5.8, 1.0, math.pi))
    _carry_step(b, 1.0, pb, 'follower')
    wall = [(7.1, 1.5), (3.3, 1.8), (5.0, 1.3)]   # beyond; 0.86 m from the sender's grasp
    assert b.add_shared_echoes(1.1, 'bar1', wall + [(math.nan, 1.0)]) == 2
    assert not b.m.echo_map.seen.max() > 0.0
    pm = b.m.partner_map
    occ = pm.occupied(1.1)
    assert occ[pm.cell((7.1, 1.5))] and occ[pm.cell((3.3, 1.8))]
    assert not pm.seen[pm.cell((5.0, 1.3))] > 0.0     # 0.33 m from its own grasp point (5.2, 1)
    assert pm.occupied(11.0)[pm.cell((7.1, 1.5))] and not pm.occupied(11.2).any()
    with pytest.raises(ConfigError):
        ActionSelectionParams(partner_echo_memory_s=0.0)


def test_shared_echoes_are_ignored_for_another_object_outside_a_transport_or_when_off():
    wall = [(7.0, 1.0)]
    b, pb = _carrier('robot2', 'comply', 1, (5.8, 1.0, math.pi))
    _carry_step(b, 1.0, pb, 'follower')
    assert b.add_shared_echoes(1.1, 'bar2', wall) == 0
    b.m.state = 'search'
    assert b.add_shared_echoes(1.1, 'bar1', wall) == 0
    off, po = _carrier('robot2', 'comply', 1, (5.8, 1.0, math.pi), share_echoes_s=0.0)
    _carry_step(off, 1.0, po, 'follower', echoes=wall)
    assert off.add_shared_echoes(1.1, 'bar1', wall) == 0
    assert off.take_shared_echoes() is None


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


def test_the_blocked_grid_is_computed_once_per_time_and_change_and_stays_exact():
    # the planner and the checks ask for the inflated occupancy many times a tick: the map
    # keeps it until the time, the memory, the echoes or the zones change
    from omni_mm.agent.local_map import EchoMap

    def fresh(em, t):
        other = EchoMap((0.0, 0.0, 6.0, 6.0), 0.2, 0.4, em.memory_s)
        other.add(0.0, [])
        for i, j in zip(*np.nonzero(em.seen > -math.inf)):
            other.add(float(em.seen[i, j]), [em.centre((i, j))])
        if em._zones is not None:
            other._zones = em._zones
        return other._grown(other.seen >= t - other.memory_s, other._offsets) | (
            other._zones if other._zones is not None else False)

    em = EchoMap((0.0, 0.0, 6.0, 6.0), 0.2, 0.4, 5.0)
    em.add(1.0, [(2.0, 2.0), (2.2, 2.0)])
    first = em.blocked(1.0)
    assert em.blocked(1.0) is first and not first.flags.writeable
    with pytest.raises(ValueError):
        em.seen[0, 0] = 1.0                   # changed through add / forget only
    changes = [lambda: em.add(1.0, [(4.0, 4.0)]),
               lambda: em.forget([(1.0, 2.0, 5.0, 2.0)], 0.3),
               lambda: em.keep_off([((1.0, 5.0), (3.0, 5.0), 0.3)]),
               lambda: setattr(em, 'memory_s', 0.5)]
    for change in changes:
        before = em.blocked(1.0)
        change()
        after = em.blocked(1.0)
        assert after is not before
        np.testing.assert_array_equal(after, fresh(em, 1.0))
    np.testing.assert_array_equal(em.blocked(7.0), fresh(em, 7.0))     # echoes aged out


def test_line_free_checks_every_sample_half_a_cell_apart_but_its_start_cell():
    from omni_mm.agent.local_map import EchoMap
    rng = np.random.default_rng(3)
    em = EchoMap((0.0, 0.0, 6.0, 6.0), 0.2, 0.2, 100.0)
    em.add(0.0, [tuple(v) for v in rng.uniform(0.0, 6.0, (25, 2))])
    grid = em.blocked(0.0)

    def reference(a, b):
        n = max(2, int(math.hypot(b[0] - a[0], b[1] - a[1]) / 0.1) + 1)
        start = em.cell(a)
        cells = [em.cell((a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])))
                 for s in np.linspace(0.0, 1.0, n)]
        return not any(c != start and grid[c] for c in cells)

    answers = []
    for _ in range(300):
        a, b = rng.uniform(-0.5, 6.5, 2), rng.uniform(-0.5, 6.5, 2)
        answers.append(em.line_free(0.0, a, b))
        assert answers[-1] == reference(a, b), (a, b)
    assert any(answers) and not all(answers)
    inside = next(tuple(em.centre(c)) for c in zip(*np.nonzero(grid)))
    assert em.line_free(0.0, inside, inside)            # its own cell is not checked


def test_an_assignment_hears_its_partners_on_its_own_object_only():
    a = dataclasses.replace(LEADER, partners=('robot2',))
    assert a.from_partner('robot2', 'bar1')
    assert not a.from_partner('robot3', 'bar1') and not a.from_partner('robot2', 'bar2')
