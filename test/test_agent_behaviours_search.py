# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""The behaviour machine searching and avoiding: waypoints, echo memory, keep-off."""

import dataclasses
import math

from behaviour_helpers import bar, INF, machine, SECTORS, snap, wall_points
import numpy as np
from omni_mm.agent.behaviour import (
    ActionSelectionParams, AvoidParams, BehaviourMachine, KeepOffParams, MapParams, MotionParams,
    PeerSighting, SearchParams)
from omni_mm.agent.perception import PerceptionParams
from omni_mm.agent.search import coverage_waypoints, robot_seed, shrink
from omni_mm.params import load_node_params, replace_values
from omni_mm.resources import config_path
import pytest


def _stuck(m, t_end, view, assignment=None, dt=0.5):
    t = 0.0
    while t <= t_end:
        m.step(t, snap(t=t, **view), assignment)
        t += dt
    return m


def test_no_progress_goes_around_then_leaves_when_the_way_is_free():
    p = {'goal_xy': (8.0, 1.0), 'motion': MotionParams(progress_window_s=2.0)}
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
    m = _stuck(machine(goal_xy=(8.0, 1.0), motion=MotionParams(progress_window_s=2.0)), 3.0, wall)
    assert m.state == 'avoid' and m.m.avoid.level == 'reposition'
    target = np.array(m.m.avoid.target)
    np.testing.assert_allclose(target, (1.0 - m.params.avoid.reposition_m, 1.0), atol=1e-9)


def test_local_minimum_ends_at_a_safe_point():
    """Inside a U: going around stalls, so the robot heads to a clear point of its track."""
    m = machine(goal_xy=(8.0, 1.0), motion=MotionParams(progress_window_s=2.0),
                avoid=AvoidParams(safe_point_min_m=1.0))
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
    m = machine(motion=MotionParams(progress_window_s=1.0),
                search=SearchParams(max_avoid_cycles=1),
                avoid=AvoidParams(around_timeout_s=1.0, safe_point_timeout_s=1.0))
    m.step(0.0, snap())
    first = m.m.waypoint
    t = 0.0
    while m.m.waypoint == first and t < 60.0:
        t += 0.5
        m.step(t, snap(t=t, closest=0.6, bearing=0.0))
    assert m.m.waypoint != first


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
    off = machine(search=SearchParams(waypoint_taken_m=0.0))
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


def test_graded_cost_puts_the_path_in_the_middle_of_a_gap():
    from omni_mm.agent.local_map import EchoMap
    emap = EchoMap((0.0, 0.0, 10.0, 10.0), 0.2, 0.55, 100.0, clearance_m=0.6,
                   clearance_cost=4.0)
    # a wall across x = 5 with a 2 m gap between y = 4 and y = 6
    emap.add(0.0, wall_points(5.0, 0.0, 4.0) + wall_points(5.0, 6.0, 10.0))
    path = emap.plan(0.0, (2.0, 4.3), (8.0, 4.3))
    crossing = min(path, key=lambda p: abs(p[0] - 5.0))
    assert crossing[1] == pytest.approx(5.0, abs=0.25)     # the middle, not the edge at 4.55
    flat = EchoMap((0.0, 0.0, 10.0, 10.0), 0.2, 0.55, 100.0)
    flat.add(0.0, wall_points(5.0, 0.0, 4.0) + wall_points(5.0, 6.0, 10.0))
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
    emap.add(1.0, wall_points(4.0, 0.0, 3.0))
    path = keeper.update(1.0, emap, (1.0, 1.0), (8.0, 1.0))
    assert path is not None
    assert keeper.remaining_length((1.0, 1.0)) > 7.0 + 2.0     # the detour over the wall


def test_the_echo_memory_forgets_what_a_sonar_axis_has_since_seen_free():
    from omni_mm.agent.local_map import EchoMap
    emap = EchoMap((0.0, 0.0, 10.0, 10.0), 0.2, 0.55, 100.0)
    emap.add(0.0, wall_points(4.0, 0.0, 3.0))    # e.g. another robot that was there
    # an axis seen free through the wall at y = 1 (the robot left), one ending on the wall's
    # echo at y = 2.5 (it is still there), one outside the area (ignored)
    emap.forget([(1.0, 1.0, 7.0, 1.0), (1.0, 2.5, 4.0, 2.5), (-5.0, 1.0, -1.0, 1.0)], 0.3)
    seen = emap.seen >= 0.0
    assert not seen[emap.cell((4.0, 1.0))]
    assert seen[emap.cell((4.0, 2.5))] and seen[emap.cell((4.0, 0.8))]
    assert seen.sum() == 15    # the wall's 16 cells less the one on the free axis
    # the machine forgets first, then remembers the present echoes (negative: never forgets)
    for keep, remembered in ((0.3, False), (-1.0, True)):
        m = machine(goal_xy=(8.0, 1.0), map=MapParams(forget_keep_m=keep))
        m.step(0.0, dataclasses.replace(snap(), echoes=tuple(wall_points(4.0, 0.0, 3.0))))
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
    assert gap.min() >= m.params.keep_off.radius_m - m.params.map.resolution_m, gap.min()
    # keep_off.radius_m 0, or the robot's own object: straight through, no path
    for m in (machine(goal_xy=(8.0, 1.0), keep_off=KeepOffParams(radius_m=0.0)),
              machine(goal_xy=(8.0, 1.0))):
        if m.params.keep_off.radius_m > 0.0:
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
    # and not where the team no longer is (memory older than keep_off.age_s)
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
    r = m.params.keep_off.radius_m
    assert zones[0] == ((4.0, 4.0), (6.0, 4.0), r)
    # the first keep_off.ahead_m of the way from the team's centre toward the goal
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
    ('keep_off.ahead_m 0: the team only',
     lambda m: setattr(m, 'params', replace_values(m.params, {'keep_off.ahead_m': 0.0})), 1),
    ('keep_off.radius_m 0: nothing',
     lambda m: setattr(m, 'params', replace_values(m.params, {'keep_off.radius_m': 0.0})), 0),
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
    assert gap.min() >= m.params.keep_off.radius_m - m.params.map.resolution_m, gap.min()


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
