# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Sonar ring and object detector against hand-computed geometry."""

import math

import numpy as np
from omni_mm.world import geometry, sensors
from omni_mm.world.params import WorldParams
from omni_mm.world.scenario import parse_scenario
from omni_mm.world.world import World
import pytest


def _scene(circles=(), boxes=(), robots=(), size=(10.0, 10.0), walls=False):
    c = (np.array([x[0] for x in circles], dtype=float).reshape(-1, 2),
         np.array([x[1] for x in circles], dtype=float))
    b = (np.array([x[0] for x in boxes], dtype=float).reshape(-1, 2),
         np.array([x[1] for x in boxes], dtype=float).reshape(-1, 2) / 2.0,
         np.array([x[2] for x in boxes], dtype=float))
    return sensors.Scene(size=size, walls=walls, circles=c, boxes=b, occluder_boxes=b,
                         robot_centers=np.array(list(robots), dtype=float).reshape(-1, 2),
                         robot_radii=np.full(len(robots), 0.3))


RING = sensors.SonarModel(count=16, fov_rad=0.35, min_range_m=0.05, max_range_m=3.0,
                          noise_std_m=0.0, mount_radius_m=0.3, rays_per_sensor=5)


def test_sonar_circle_ahead_is_hand_distance():
    scene = _scene(circles=[((4.0, 2.0), 0.5)], robots=[(2.0, 2.0)])
    r = sensors.sonar_true_ranges(scene, np.array([[2.0, 2.0, 0.0]]), RING)[0]
    # centre ray of sensor 0: from (2.3, 2) to the circle's near point x = 3.5
    assert r[0] == pytest.approx(1.2, abs=1e-9)
    assert math.isinf(r[8])  # facing away


def test_sonar_box_face_and_yaw():
    scene = _scene(boxes=[((2.0, 5.0), (2.0, 1.0), 0.0)], robots=[(2.0, 2.0)])
    r = sensors.sonar_true_ranges(scene, np.array([[2.0, 2.0, 0.0]]), RING)[0]
    assert r[4] == pytest.approx(4.5 - 2.3, abs=1e-9)   # bearing pi/2 hits the bottom face
    # the robot turned by pi/2: the same box is now ahead of sensor 0
    r2 = sensors.sonar_true_ranges(scene, np.array([[2.0, 2.0, math.pi / 2]]), RING)[0]
    assert r2[0] == pytest.approx(2.2, abs=1e-9)


def test_sonar_cone_sees_off_axis_echo_within_half_angle_only():
    # a circle (wider than the 0.13 m gap between rays at 1.5 m) at bearing 0.15 rad, inside
    # the 0.175 rad half cone, is seen; the same circle at 0.3 rad is not
    d = 1.5
    inside = ((2.3 + d * math.cos(0.15), 2.0 + d * math.sin(0.15)), 0.1)
    scene = _scene(circles=[inside], robots=[(2.0, 2.0)])
    r = sensors.sonar_true_ranges(scene, np.array([[2.0, 2.0, 0.0]]), RING)[0]
    assert 1.4 - 1e-9 <= r[0] < 1.5
    outside = ((2.3 + d * math.cos(0.3), 2.0 + d * math.sin(0.3)), 0.1)
    r = sensors.sonar_true_ranges(_scene(circles=[outside], robots=[(2.0, 2.0)]),
                                  np.array([[2.0, 2.0, 0.0]]), RING)[0]
    assert math.isinf(r[0])


def test_sonar_limits_walls_other_robot_not_self():
    scene = _scene(robots=[(5.0, 5.0), (6.5, 5.0)], walls=True)
    poses = np.array([[5.0, 5.0, 0.0], [6.5, 5.0, 0.0]])
    true = sensors.sonar_true_ranges(scene, poses, RING)
    # robot1's sensor 0 sees robot2's body: 6.5 - 0.3 - 5.3
    assert true[0, 0] == pytest.approx(0.9, abs=1e-9)
    # robot2's sensor 0 sees the wall at x = 10: 10 - 6.8 = 3.2, beyond max -> inf
    readings = sensors.sonar_readings(true, RING, np.random.default_rng(0))
    assert true[1, 0] == pytest.approx(3.2, abs=1e-9) and math.isinf(readings[1, 0])
    # robot2's sensor 8 faces robot1 (6.2 - 5.3 = 0.9)
    assert true[1, 8] == pytest.approx(0.9, abs=1e-9)
    close = sensors.sonar_readings(np.array([[0.01, 1.0]]), RING, np.random.default_rng(0))
    assert close[0, 0] == RING.min_range_m


def test_sonar_noise_is_seeded_gaussian():
    model = sensors.SonarModel(16, 0.35, 0.05, 3.0, 0.02, 0.3)
    true = np.full((50, 16), 1.0)
    a = sensors.sonar_readings(true, model, np.random.default_rng(3))
    b = sensors.sonar_readings(true, model, np.random.default_rng(3))
    c = sensors.sonar_readings(true, model, np.random.default_rng(4))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.std(a - 1.0) == pytest.approx(0.02, rel=0.1)


DET = sensors.DetectorModel(range_m=4.0, fov_rad=2.0)


@pytest.mark.parametrize('circles, pose, seen', [
    ([], (1.0, 1.0, 0.0), True),                            # clear line of sight
    ([((2.5, 1.0), 0.5)], (1.0, 1.0, 0.0), False),          # pillar hides centre and both ends
    ([((2.5, 1.0), 0.5)], (1.0, 2.0, 0.0), True),           # moved aside: one end visible
    ([], (1.0, 1.0, math.pi), False),                       # behind the robot (out of fov)
    ([], (-2.0, 1.0, 0.0), False),                          # out of range (6 m)
])
def test_detector_range_fov_occlusion(circles, pose, seen):
    scene = _scene(circles=circles)
    obj = {'center': (4.0, 1.0), 'grasp_points': np.array([[4.0, 0.6], [4.0, 1.4]])}
    assert bool(sensors.detect_objects(scene, pose, [obj], DET)) is seen


def test_box_distance_normals_inside_outside():
    d, n = geometry.box_distance(np.array([[3.0, 0.0], [0.9, 0.0], [2.0, 2.0]]),
                                 np.array([[0.0, 0.0]]), np.array([[1.0, 1.0]]), np.array([0.0]))
    np.testing.assert_allclose(d[:, 0], [2.0, -0.1, math.sqrt(2.0)], atol=1e-12)
    np.testing.assert_allclose(n[0, 0], [1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(n[1, 0], [1.0, 0.0], atol=1e-12)


def test_world_detections_payload_marks_taken_points():
    data = {'name': 'det', 'seed': 1, 'time_limit_s': 10, 'world': {'size_m': [10, 10]},
            'robots': [{'id': 'robot1', 'pose': [1.0, 1.0, 0.0]}],
            'objects': [{'id': 'bar1', 'pose': [1.85, 0.95, 1.5708], 'length_m': 1.6,
                         'mass_kg': 6.0, 'carriers': 2}],
            'goal': {'position': [9, 9], 'tolerance_m': 0.5}}
    world = World(parse_scenario(data, 'det', body_radius_m=0.3), WorldParams())
    det = world.detections('robot1')
    assert [o['id'] for o in det['objects']] == ['bar1']
    assert det['objects'][0]['taken'] == [False, False]
