# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Perception and reaction module against hand-computed cases (no ROS)."""

import dataclasses
import math

import numpy as np
from omni_mm import msgs
from omni_mm.agent.perception import (
    Detections, echoes_world, free_rays_world, Joints, nearest_free_end, ObjectSeen, Odom,
    perceive, PerceptionParams, ReactionStore, Scan, sector_of, sector_picture,
    snapshot_from_payload)
from omni_mm.params import ConfigError, load_node_params
from omni_mm.resources import config_path
import pytest

INF = math.inf


def linear_law(d0: float = 0.8, k: float = 10.0):
    """Return a hand-checkable law: k (d0 - d) pushing away from each echo, base frame."""
    def law(ranges, bearings):
        f = np.zeros(2)
        for d, b in zip(ranges, bearings):
            if math.isfinite(d) and d < d0:
                f += k * (d0 - d) * -np.array([math.cos(b), math.sin(b)])
        return f
    return law


def scan(stamp=0.0, ranges=(1.0, INF, 0.5, 3.0)):
    """Return a 4-sensor ring at bearings 0, pi/2, pi, 3pi/2 with range_max 2 m."""
    return Scan(stamp_s=stamp, angle_min=0.0, angle_increment=math.pi / 2, ranges=ranges,
                range_min=0.05, range_max=2.0)


ODOM = Odom(stamp_s=0.0, x=1.0, y=2.0, yaw=math.pi / 2)


def test_echoes_in_world_frame():
    pts = echoes_world(ODOM, scan())
    # sensor 0 (bearing 0 -> world pi/2) at 1 m, sensor 2 (pi -> world -pi/2) at 0.5 m;
    # sensor 1 sees nothing, sensor 3 is beyond range_max
    np.testing.assert_allclose(pts, [[1.0, 3.0], [1.0, 1.5]], atol=1e-12)
    pts = echoes_world(ODOM, scan(), ring_radius_m=0.2)
    np.testing.assert_allclose(pts, [[1.0, 3.2], [1.0, 1.3]], atol=1e-12)


def test_free_rays_run_to_the_echo_or_the_range_limit():
    rays = free_rays_world(ODOM, scan(ranges=(1.0, INF, 0.5, 3.0)), ring_radius_m=0.2)
    # sensor 0 (world +y) to its echo, sensor 1 (world -x) without an echo and sensor 3
    # (world +x) beyond range_max both to range_max (2 m), sensor 2 (world -y) to its echo
    np.testing.assert_allclose(rays, [[1.0, 2.2, 1.0, 3.2], [0.8, 2.0, -1.2, 2.0],
                                      [1.0, 1.8, 1.0, 1.3], [1.2, 2.0, 3.2, 2.0]], atol=1e-12)
    # a reading that is not a number, or -inf (too close, REP 117), says nothing
    rays = free_rays_world(ODOM, scan(ranges=(math.nan, -INF, 0.5, INF)))
    np.testing.assert_allclose(rays, [[1.0, 2.0, 1.0, 1.5], [1.0, 2.0, 3.0, 2.0]], atol=1e-12)


def test_a_masked_echo_still_ends_its_free_ray():
    # the bar worked on is masked from the force and the echoes, but what lies behind it is
    # not seen: its ray stops at it
    store = _store()
    _bar_across_echo(store)
    store.set_engaged('bar1')
    snap = perceive(store, 0.0, 'robot1', linear_law())
    assert snap.f_obs == (0.0, 0.0)
    np.testing.assert_allclose(snap.free_rays[2], [1.0, 2.0, 1.0, 1.5], atol=1e-12)
    back = snapshot_from_payload(snap.to_payload())
    assert back.free_rays == snap.free_rays
    assert msgs.decode('perception', msgs.encode('perception', snap.to_payload()))


def test_sector_picture_hand_computed():
    # 4 sectors of pi/2 from -pi: world pi/2 -> sector 3, world -pi/2 -> sector 1
    np.testing.assert_allclose(sector_picture(ODOM, scan(), 4), [INF, 0.5, INF, 1.0])
    np.testing.assert_allclose(sector_picture(ODOM, scan(), 4, 0.2), [INF, 0.7, INF, 1.2])
    assert sector_of(math.pi / 2, 4) == 3
    assert sector_of(-math.pi, 4) == 0
    assert sector_of(math.pi - 1e-9, 4) == 3


def _store(now=0.0, odom=ODOM, sonar_stamp=0.0, **params):
    store = ReactionStore(PerceptionParams(**params))
    store.update('odom', odom.stamp_s, odom)
    joints = Joints(stamp_s=now, position=(0.1, 0.2), velocity=(0.0, 0.0))
    store.update('joint_states', now, joints)
    store.update('sonar', sonar_stamp, scan(sonar_stamp))
    return store


def test_force_world_frame_and_closest():
    snap = perceive(_store(), 0.0, 'robot1', linear_law(), ee_of=lambda q: q[:2] + 1.0)
    # only the 0.5 m echo (base bearing pi) is inside d0 = 0.8: 10 * 0.3 = 3 N along base +x,
    # i.e. world +y for yaw = pi/2
    np.testing.assert_allclose(snap.f_obs, (0.0, 3.0), atol=1e-12)
    assert snap.closest_range_m == pytest.approx(0.5)
    assert snap.closest_bearing_rad == pytest.approx(-math.pi / 2)
    assert snap.ee == pytest.approx((2.0, 3.0))
    assert snap.ok and snap.stale == ('detections',)
    assert snap.q_arm == (0.1, 0.2)


@pytest.mark.parametrize('mode', ['filter', 'force'])
def test_the_echo_damper_goes_to_the_filter_or_into_the_force(mode):
    # the 0.5 m echo (base bearing pi, world -y for yaw pi/2) is within 0.8 m: D = c e_y e_y^T;
    # the platform moves at 0.2 m/s along base -x, world -y, toward it
    moving = Odom(stamp_s=0.0, x=1.0, y=2.0, yaw=math.pi / 2, vx=-0.2, vy=0.1)
    snap = perceive(_store(odom=moving, echo_damping_ns_per_m=25.0, echo_damping_mode=mode),
                    0.0, 'robot1', linear_law())
    if mode == 'filter':
        np.testing.assert_allclose(snap.f_obs, (0.0, 3.0), atol=1e-12)     # the law alone
        np.testing.assert_allclose(snap.echo_damping, (0.0, 0.0, 25.0), atol=1e-12)
    else:
        np.testing.assert_allclose(snap.f_obs, (0.0, 3.0 + 25.0 * 0.2), atol=1e-12)
        assert snap.echo_damping == (0.0, 0.0, 0.0)
    with pytest.raises(ConfigError, match='echo_damping_mode'):
        PerceptionParams(echo_damping_mode='both')


def test_stale_inputs_and_zero_force():
    params = PerceptionParams()
    now = 10.0
    store = _store(now=now, sonar_stamp=now - params.sonar_max_age_s - 0.1)
    snap = perceive(store, now, 'robot1', linear_law())
    assert 'odom' in snap.stale and 'sonar' in snap.stale
    assert not snap.ok
    assert snap.f_obs == (0.0, 0.0)
    assert snap.ages['joint_states'] == pytest.approx(0.0)
    assert snap.ages['odom'] == pytest.approx(now)
    assert snap.ages['detections'] is None


@pytest.mark.parametrize('position, taken, expected', [
    ((0.0, 0.0), (False, False), 0),
    ((0.0, 0.0), (True, False), 1),
    ((10.0, 0.0), (False, False), 1),
    ((0.0, 0.0), (True, True), None),
])
def test_nearest_free_end(position, taken, expected):
    obj = ObjectSeen(object_id='bar1', pose=(5.0, 0.0, 0.0), carriers=2,
                     grasp_points=((4.0, 0.0), (6.0, 0.0)), taken=taken)
    assert nearest_free_end(position, obj) == expected


def test_objects_remembered_then_forgotten_and_payload_roundtrip():
    store = _store()
    obj = ObjectSeen(object_id='bar1', pose=(5.0, 2.0, 0.0), carriers=2,
                     grasp_points=((4.0, 2.0), (6.0, 2.0)), taken=(False, False))
    store.update('detections', 0.0, Detections(stamp_s=0.0, objects=(obj,)))
    snap = perceive(store, 0.5, 'robot1', linear_law(),
                    histogram=lambda r, b, yaw: np.arange(8, dtype=float))
    assert [o.object_id for o in snap.objects] == ['bar1']
    view = snap.objects[0]
    assert view.distance_m == pytest.approx(4.0)
    assert view.nearest_free == 0
    assert view.age_s == pytest.approx(0.5)
    text = msgs.encode('perception', snap.to_payload())
    back = snapshot_from_payload(msgs.decode('perception', text))
    assert back.objects == snap.objects
    assert back.sector_ranges == snap.sector_ranges
    assert back.vfh == tuple(range(8))
    later = perceive(store, PerceptionParams().object_memory_s + 1.0, 'robot1', None)
    assert later.objects == ()


def test_unknown_input_rejected():
    with pytest.raises(ValueError, match='unknown input'):
        ReactionStore(PerceptionParams()).update('lidar', 0.0, None)


def test_yaml_validates_and_bad_values_named():
    params = load_node_params(PerceptionParams, config_path('perception.yaml'), 'perception')
    assert params.period_s > 0
    with pytest.raises(ConfigError, match='sectors'):
        PerceptionParams(sectors=2)


def _bar_across_echo(store: ReactionStore, mine: bool = False) -> None:
    # a bar across the 0.5 m echo at world (1.0, 1.5)
    obj = ObjectSeen(object_id='bar1', pose=(1.0, 1.45, 0.0), carriers=2,
                     grasp_points=((0.2, 1.45), (1.8, 1.45)), taken=(False, False), mine=mine)
    store.update('detections', 0.0, Detections(stamp_s=0.0, objects=(obj,)))


@pytest.mark.parametrize('engaged, mine, mode', [
    ('bar1', False, 'engaged'), (None, True, 'engaged'), (None, False, 'all')])
def test_echoes_of_the_object_worked_on_are_not_obstacles(engaged, mine, mode):
    store = _store(mask_objects=mode)
    _bar_across_echo(store, mine)
    store.set_engaged(engaged)
    snap = perceive(store, 0.0, 'robot1', linear_law())
    assert snap.f_obs == (0.0, 0.0)
    assert snap.closest_range_m == pytest.approx(1.0)
    np.testing.assert_allclose(snap.echoes, [[1.0, 3.0]], atol=1e-12)


@pytest.mark.parametrize('state, engaged', [('search', None), ('approach', 'bar2'),
                                            ('release', 'bar1'), ('avoid', 'bar1')])
def test_a_bar_nobody_works_on_is_an_obstacle(state, engaged):
    # a delivered bar on the floor, another object's, the one just let go, or the one whose
    # approach is suspended for an avoidance (going round must not cut through it): keep off
    store = _store()
    _bar_across_echo(store)
    store.set_behaviour(state, engaged)
    snap = perceive(store, 0.0, 'robot1', linear_law())
    np.testing.assert_allclose(snap.f_obs, (0.0, 3.0), atol=1e-12)  # pushed off it (+y)
    assert snap.closest_range_m == pytest.approx(0.5)
    assert [1.0, 1.5] in np.round(np.array(snap.echoes), 9).tolist()


@pytest.mark.parametrize('approach_mask_m, masked', [(0.5, False), (0.9, True), (0.0, True)])
def test_an_object_approached_is_masked_only_near_the_point_approached(approach_mask_m, masked):
    # the echo (1.0, 1.5) is 0.80 m from grasp point 1 (1.8, 1.45): the rest of the bar lying
    # on the floor stays an obstacle while the robot goes to that end (0: the whole bar)
    store = _store(approach_mask_m=approach_mask_m)
    _bar_across_echo(store)
    store.set_behaviour('approach', 'bar1', 1)
    snap = perceive(store, 0.0, 'robot1', linear_law())
    if masked:
        assert snap.f_obs == (0.0, 0.0)
    else:
        np.testing.assert_allclose(snap.f_obs, (0.0, 3.0), atol=1e-12)
    # once held, the whole bar is this robot's, whatever the point
    store.objects['bar1'] = dataclasses.replace(store.objects['bar1'], mine=True)
    assert perceive(store, 0.0, 'robot1', linear_law()).f_obs == (0.0, 0.0)
