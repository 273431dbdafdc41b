# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Scenario files: every shipped one loads; broken ones give one clear message (a table)."""

import copy
from pathlib import Path
import subprocess
import sys

from omni_mm.resources import config_path
from omni_mm.world.params import WorldParams
from omni_mm.world.scenario import load_scenario, ScenarioError
from omni_mm.world.world import load_default_robot_params, World
import pytest
import yaml

RADIUS = load_default_robot_params('two_link').body_radius_m
SHIPPED = sorted(config_path('scenarios').glob('*.yaml'))
THESIS = ['single_find_object', 'single_avoid_one_obstacle', 'single_avoid_obstacles',
          'single_u_trap', 'carry_bar_2robots', 'three_robots_one_object', 'two_objects',
          'carry_through_obstacles', 'leader_blocked', 'three_carrier_object']

GOOD = {
    'name': 'broken', 'seed': 1, 'time_limit_s': 60,
    'world': {'size_m': [10.0, 10.0],
              'obstacles': [{'circle': {'center': [5.0, 5.0], 'radius': 0.5}},
                            {'box': {'center': [8.0, 2.0], 'size': [1.0, 0.5], 'yaw': 0.3}}]},
    'robots': [{'id': 'robot1', 'pose': [1.0, 1.0, 0.0]},
               {'id': 'robot2', 'pose': [1.0, 3.0, 0.0]}],
    'objects': [{'id': 'bar1', 'pose': [6.0, 8.0, 0.0], 'length_m': 1.6, 'mass_kg': 6.0,
                 'carriers': 2}],
    'goal': {'position': [9.0, 9.0], 'tolerance_m': 0.5},
}


def _set(path, value):
    def edit(d):
        keys = path.split('.')
        for k in keys[:-1]:
            d = d[int(k)] if k.isdigit() else d[k]
        last = keys[-1]
        if value is DELETE:
            del d[last]
        else:
            d[int(last) if last.isdigit() else last] = value
    return edit


DELETE = object()

BROKEN = [
    ('unknown top-level key', _set('colour', 'red'), "(root): unknown key 'colour'"),
    ('missing goal', _set('goal', DELETE), "(root): 'goal' is missing"),
    ('missing robot pose', _set('robots.0.pose', DELETE), "robots[0]: 'pose' is missing"),
    ('unknown robot key', _set('robots.1.speed', 2), "robots[1]: unknown key 'speed'"),
    ('seed not an integer', _set('seed', 'one'), "seed: 'one' is not of type 'integer'"),
    ('pose with two numbers', _set('robots.0.pose', [1.0, 1.0]), 'robots[0].pose: [1.0, 1.0]'),
    ('negative radius', _set('world.obstacles.0.circle.radius', -1.0),
     'world.obstacles[0].circle.radius: -1.0 is less than or equal to the minimum of 0'),
    ('circle and box at once', _set('world.obstacles.0.box',
                                    {'center': [1.0, 1.0], 'size': [1.0, 1.0]}),
     'world.obstacles[0]: must give exactly one of box / circle'),
    ('unknown arm', _set('robots.0.arm', 'four_link'), "robots[0].arm: 'four_link' is not one"),
    ('robot inside obstacle', _set('robots.0.pose', [5.1, 5.0, 0.0]),
     "robots[0].pose: robot 'robot1' is inside obstacle world.obstacles[0]"),
    ('robot touching a box', _set('robots.0.pose', [8.0, 2.5, 0.0]),
     "robots[0].pose: robot 'robot1' is overlapping obstacle world.obstacles[1]"),
    ('overlapping robots', _set('robots.1.pose', [1.3, 1.2, 0.0]),
     "robots[1].pose: robot 'robot2' overlaps robot 'robot1'"),
    ('robot outside the world', _set('robots.0.pose', [-1.0, 1.0, 0.0]),
     "robots[0].pose: robot 'robot1' (radius 0.3 m) is not inside the world"),
    ('robot on the bar', _set('robots.1.pose', [6.0, 8.2, 0.0]),
     "robots[1].pose: robot 'robot2' overlaps object 'bar1'"),
    ('object outside the world', _set('objects.0.pose', [9.5, 8.0, 0.0]),
     "objects[0].pose: object 'bar1' reaches outside the world"),
    ('goal outside the world', _set('goal.position', [12.0, 5.0]),
     'goal.position: [12.0, 5.0] is outside the world'),
    ('duplicate id', _set('robots.1.id', 'robot1'), "robots[1].id: duplicate id 'robot1'"),
    ('event on unknown object', _set('events', [{'trigger': {'object_lifted': 'bar9'},
                                                 'action': 'remove_obstacle', 'target': 'x'}]),
     "events[0].trigger.object_lifted: unknown object 'bar9'"),
]


@pytest.mark.parametrize('case, edit, message', BROKEN, ids=[b[0] for b in BROKEN])
def test_broken_scenario_names_file_field_problem(tmp_path, case, edit, message):
    data = copy.deepcopy(GOOD)
    edit(data)
    path = tmp_path / 'broken.yaml'
    path.write_text(yaml.safe_dump(data), encoding='utf-8')
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, body_radius_m=RADIUS)
    text = str(info.value)
    assert text.startswith(str(path) + ': ')
    assert message in text, text


def test_good_table_base_is_valid(tmp_path):
    path = tmp_path / 'good.yaml'
    path.write_text(yaml.safe_dump(GOOD), encoding='utf-8')
    assert load_scenario(path, body_radius_m=RADIUS).name == 'broken'


def test_invalid_yaml_and_missing_file(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text('name: [unclosed\n', encoding='utf-8')
    with pytest.raises(ScenarioError, match='invalid YAML'):
        load_scenario(path)
    with pytest.raises(ScenarioError, match='no such file'):
        load_scenario(tmp_path / 'none.yaml')


def test_every_thesis_scenario_is_shipped():
    names = {p.stem for p in SHIPPED}
    assert set(THESIS) <= names
    assert len(names) >= len(THESIS) + 2


@pytest.mark.parametrize('path', SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_scenario_loads_and_steps(path):
    sc = load_scenario(path, body_radius_m=RADIUS)
    assert sc.name == path.stem
    world = World(sc, WorldParams())
    world.step()
    assert world.tracker.collisions == dict.fromkeys(world.robot_ids, 0)


def test_simulator_exits_2_with_one_line_on_bad_scenario(tmp_path, ros_env):
    data = copy.deepcopy(GOOD)
    data['robots'][0]['pose'] = [5.0, 5.0, 0.0]
    path = tmp_path / 'inside.yaml'
    path.write_text(yaml.safe_dump(data), encoding='utf-8')
    proc = subprocess.run(
        [sys.executable, '-m', 'omni_mm.nodes.simulator_node', '--ros-args', '-p',
         f'scenario:={path}'], env=ros_env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith('error: ' + str(Path(path)))
    assert 'inside obstacle' in lines[0] and 'Traceback' not in proc.stderr
