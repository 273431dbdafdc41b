# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Scenario files that no loader should accept: non-finite numbers, bad bytes, huge documents.

Each hole has a reproduction; then the loader is fuzzed (random YAML documents, random bytes,
mutated valid scenarios): it either returns a scenario or raises one one-line ScenarioError.
The ``mission`` command is run on a few of them: exit code 2, one ``error:`` line.
"""

import copy
import json
import math
import os
from pathlib import Path
import subprocess
import sys
import time

from hypothesis import given, HealthCheck, settings, strategies as st
from omni_mm.resources import schema_dir
from omni_mm.world import scenario as scenario_module
from omni_mm.world.scenario import (
    load_scenario, MAX_FILE_BYTES, MAX_ITEMS, parse_scenario, ScenarioError)
from omni_mm.world.world import load_checked_scenario, load_default_robot_params
import pytest
import yaml

RADIUS = load_default_robot_params('two_link').body_radius_m

GOOD = """name: holes
seed: 1
time_limit_s: 60
world:
  size_m: [10.0, 10.0]
  obstacles:
    - {id: pillar, circle: {center: [5.0, 5.0], radius: 0.5}}
    - {id: crate, box: {center: [8.0, 2.0], size: [1.0, 0.5], yaw: 0.3}}
robots:
  - {id: robot1, pose: [1.0, 1.0, 0.0]}
  - {id: robot2, pose: [1.0, 3.0, 0.0]}
objects:
  - {id: bar1, pose: [6.0, 8.0, 0.0], length_m: 1.6, mass_kg: 6.0, carriers: 2}
goal: {position: [9.0, 9.0], tolerance_m: 0.5}
events:
  - {id: door, trigger: {time_s: 5.0}, action: add_obstacle,
     obstacle: {box: {center: [3.0, 3.0], size: [0.5, 0.5]}}}
"""


def _write(tmp_path, text, name='s.yaml'):
    path = tmp_path / name
    path.write_text(text, encoding='utf-8')
    return path


def _error(path_or_data, source='fuzz.yaml'):
    """Return the ScenarioError text of a file or of plain data."""
    with pytest.raises(ScenarioError) as info:
        if isinstance(path_or_data, Path):
            load_checked_scenario(path_or_data)
        else:
            parse_scenario(path_or_data, source, body_radius_m=RADIUS)
    text = str(info.value)
    assert '\n' not in text and '\r' not in text, text
    return text


def test_the_base_is_valid(tmp_path):
    assert load_checked_scenario(_write(tmp_path, GOOD)).name == 'holes'


NON_FINITE = [
    ('mass_kg: 6.0', 'mass_kg: .nan', 'objects[0].mass_kg: nan is not a finite number'),
    ('mass_kg: 6.0', 'mass_kg: .inf', 'objects[0].mass_kg: inf is not a finite number'),
    ('yaw: 0.3', 'yaw: .nan', 'world.obstacles[1].box.yaw: nan'),
    ('yaw: 0.3', 'yaw: -.inf', 'world.obstacles[1].box.yaw: -inf'),
    ('radius: 0.5', 'radius: .NaN', 'world.obstacles[0].circle.radius: nan'),
    ('time_limit_s: 60', 'time_limit_s: .inf', 'time_limit_s: inf'),
    ('time_limit_s: 60', 'time_limit_s: 1.0e+999', 'time_limit_s: inf'),
    ('pose: [1.0, 3.0, 0.0]', 'pose: [1.0, .nan, 0.0]', 'robots[1].pose[1]: nan'),
    ('time_s: 5.0', 'time_s: .inf', 'events[0].trigger.time_s: inf'),
    ('seed: 1', 'seed: 1.0e+999', 'seed: inf'),
]


@pytest.mark.parametrize('old, new, message', NON_FINITE, ids=[c[1] for c in NON_FINITE])
def test_a_non_finite_number_is_rejected_naming_its_field(tmp_path, old, new, message):
    assert old in GOOD
    text = _error(_write(tmp_path, GOOD.replace(old, new, 1)))
    assert text.startswith(str(tmp_path / 's.yaml') + ': ') and message in text, text


def test_huge_numbers_and_non_string_keys_are_rejected(tmp_path):
    text = _error(_write(tmp_path, GOOD.replace('mass_kg: 6.0', 'mass_kg: ' + '9' * 400)))
    assert 'objects[0].mass_kg:' in text and 'out of range' in text and len(text) < 200, text
    text = _error(_write(tmp_path, GOOD.replace('length_m: 1.6', 'length_m: 1.0e+12')))
    assert 'objects[0].length_m: 1000000000000.0 is out of range (at most 2147483647' in text, text
    text = _error(_write(tmp_path, GOOD.replace('seed: 1', 'seed: 4294967296')))
    assert 'seed: 4294967296 is out of range (at most 2147483647 in magnitude)' in text, text
    assert load_checked_scenario(_write(tmp_path, GOOD.replace(
        'seed: 1', 'seed: 2147483647'))).seed == 2 ** 31 - 1
    text = _error(_write(tmp_path, GOOD + '1: one\n'))
    assert '(root): key 1 is not a string' in text, text
    text = _error(_write(tmp_path, GOOD + 'on: true\n'))   # YAML 1.1: `on` is True
    assert '(root): key True is not a string' in text, text


def test_an_unreadable_file_is_one_line(tmp_path):
    bad = tmp_path / 'latin1.yaml'
    bad.write_bytes(GOOD.replace('holes', 'h\xf4les').encode('latin-1'))
    text = _error(bad)
    assert text == f'{bad}: not UTF-8 text (byte 0xf4 at offset 7)', text
    assert _error(tmp_path) == f'{tmp_path}: is a directory, not a scenario file'
    fifo = tmp_path / 'fifo.yaml'
    os.mkfifo(fifo)
    assert _error(fifo) == f'{fifo}: is not a regular file'   # and never blocks reading it
    assert _error(tmp_path / 'none.yaml').endswith('none.yaml: no such file')
    text = _error(_write(tmp_path, 'name: [\n' * 2000))
    assert 'invalid YAML' in text or 'nested' in text, text
    text = _error(_write(tmp_path, GOOD + '\x07bell: 1\n'))
    assert 'invalid YAML' in text, text
    text = _error(_write(tmp_path, GOOD + '---\nname: second\n'))
    assert 'invalid YAML' in text, text


def test_sizes_are_bounded_before_anything_expensive(tmp_path):
    big = _write(tmp_path, GOOD + '#' * MAX_FILE_BYTES + '\n', 'big.yaml')
    assert 'more than the 1048576' in _error(big)
    data = yaml.safe_load(GOOD)
    for key, item, limit in (
            ('robots', {'id': 'r', 'pose': [1.0, 1.0, 0.0]}, MAX_ITEMS['robots']),
            ('objects', data['objects'][0], MAX_ITEMS['objects']),
            ('events', data['events'][0], MAX_ITEMS['events'])):
        many = copy.deepcopy(data)
        many[key] = [item] * (limit + 1)
        assert f'{key}: {limit + 1} items, at most {limit}' in _error(many)
    # 90,000 obstacles: refused at once (the schema and the geometry never see them)
    many = copy.deepcopy(data)
    many['world']['obstacles'] = [{'circle': {'center': [9.9, 0.1], 'radius': 0.01}}] * 90000
    start = time.perf_counter()
    assert 'world.obstacles: 90000 items, at most 2000' in _error(many)
    assert time.perf_counter() - start < 1.0
    # a "billion laughs" document: aliases are counted each time they are used
    laughs = 'a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n' + ''.join(
        f'a{i}: &a{i} [{", ".join([f"*a{i - 1}"] * 10)}]\n' for i in range(1, 9))
    start = time.perf_counter()
    assert 'more than 200000 values' in _error(_write(tmp_path, laughs))
    assert time.perf_counter() - start < 2.0
    deep = copy.deepcopy(data)
    deep['description'] = [[[[[[[[[[[[[['x']]]]]]]]]]]]]]
    assert 'description' + '[0]' * 11 + ': nested deeper than 12 levels' in _error(deep)
    cyclic = _write(tmp_path, GOOD + 'loop: &loop [*loop]\n')
    assert 'nested deeper' in _error(cyclic)


def test_the_largest_allowed_world_validates_quickly(tmp_path):
    data = yaml.safe_load(GOOD)
    data['world']['size_m'] = [100.0, 100.0]
    data['world']['obstacles'] = [
        {'circle': {'center': [50.0 + 0.02 * (i % 40), 50.0 + 0.02 * (i // 40)],
                    'radius': 0.01}} for i in range(MAX_ITEMS['world.obstacles'])]
    data['robots'] = [{'id': f'r{i}', 'pose': [1.0 + 1.0 * (i % 16), 1.0 + 1.0 * (i // 16),
                                               0.0]} for i in range(MAX_ITEMS['robots'])]
    data['objects'] = [{'id': f'b{i}', 'pose': [10.0 + 2.0 * (i % 8), 20.0 + 1.0 * (i // 8),
                                                0.0], 'length_m': 1.0, 'mass_kg': 1.0,
                        'carriers': 1} for i in range(MAX_ITEMS['objects'])]
    data['goal']['position'] = [90.0, 90.0]
    path = _write(tmp_path, yaml.safe_dump(data), 'largest.yaml')
    assert path.stat().st_size <= MAX_FILE_BYTES
    start = time.perf_counter()
    sc = load_checked_scenario(path)
    assert time.perf_counter() - start < 5.0 and len(sc.obstacles) == 2000


def test_the_schema_states_the_same_bounds():
    schema = json.loads((schema_dir() / 'scenario.schema.json').read_text())
    props = schema['properties']
    assert props['robots']['maxItems'] == MAX_ITEMS['robots']
    assert props['objects']['maxItems'] == MAX_ITEMS['objects']
    assert props['events']['maxItems'] == MAX_ITEMS['events']
    assert props['world']['properties']['obstacles']['maxItems'] == \
        MAX_ITEMS['world.obstacles']


@pytest.mark.parametrize('goal, message', [
    ([5.1, 5.0], 'goal.position: [5.1, 5.0] is inside obstacle world.obstacles[0] (circle'),
    ([8.2, 2.0], 'goal.position: [8.2, 2.0] is inside obstacle world.obstacles[1] (box'),
])
def test_a_goal_inside_an_obstacle_is_rejected(tmp_path, goal, message):
    data = yaml.safe_load(GOOD)
    data['goal']['position'] = goal
    assert message in _error(data)
    data['goal']['position'] = [5.0, 6.0]   # on the pillar's edge, outside it: accepted
    assert parse_scenario(data, 'x', body_radius_m=RADIUS).goal.position == (5.0, 6.0)


def test_crossing_objects_and_event_obstacles_outside_the_world_are_rejected():
    data = yaml.safe_load(GOOD)
    data['objects'].append({'id': 'bar2', 'pose': [6.0, 8.0, 1.57], 'length_m': 1.0,
                            'mass_kg': 2.0, 'carriers': 1})
    assert "objects[1].pose: object 'bar2' lies across object 'bar1' (objects[0])" in \
        _error(data)
    data['objects'][1]['pose'] = [6.0, 7.0, 0.0]   # parallel, 1 m apart: accepted
    assert len(parse_scenario(data, 'x', body_radius_m=RADIUS).objects) == 2
    data['objects'][1]['pose'] = [7.2, 8.0, 0.0]   # the same line, overlapping
    assert 'lies across' in _error(data)
    data['objects'][1]['pose'] = [6.0, 7.0, 0.0]
    data['events'][0]['obstacle']['box']['center'] = [13.0, 3.0]
    assert 'events[0].obstacle: centre [13.0, 3.0] is outside the world' in _error(data)
    data['events'][0]['relative_to'] = {'object': 'bar1', 'ahead_m': 1.0}
    assert parse_scenario(data, 'x', body_radius_m=RADIUS).events[0].relative_to_object == 'bar1'


def test_many_problems_are_cut_to_a_short_line():
    data = yaml.safe_load(GOOD)
    data['robots'] = [{'id': f'r{i}', 'pose': [5.0, 5.0, 0.0]} for i in range(40)]
    text = _error(data)
    assert 'and ' in text and 'more problems' in text and len(text) < 2000, len(text)


# ----------------------------------------------------------------------------------- fuzzing

def _one_line_or_valid(load):
    try:
        sc = load()
    except ScenarioError as error:
        text = str(error)
        assert text and '\n' not in text and '\r' not in text, text
        assert len(text) < 3000, len(text)
        return None
    assert all(math.isfinite(v) for r in sc.robots for v in r.pose)
    assert all(math.isfinite(o.mass_kg) for o in sc.objects)
    assert math.isfinite(sc.time_limit_s)
    return sc


FUZZ = settings(max_examples=150, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

SCALARS = (st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=20)
           | st.sampled_from(['.nan', '.inf', '-.inf', '1e999', 'robot1', '']))
VALUES = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=5)
                      | st.dictionaries(st.text(max_size=10) | st.integers(), inner,
                                        max_size=5), max_leaves=30)


@FUZZ
@given(VALUES)
def test_fuzz_random_yaml_documents(tmp_path_factory, value):
    path = tmp_path_factory.mktemp('fuzz') / 'doc.yaml'
    path.write_text(yaml.safe_dump(value), encoding='utf-8')
    _one_line_or_valid(lambda: load_checked_scenario(path))


@FUZZ
@given(st.binary(max_size=400) | st.text(max_size=200).map(lambda t: t.encode('utf-8')))
def test_fuzz_random_bytes(tmp_path_factory, raw):
    path = tmp_path_factory.mktemp('fuzz') / 'bytes.yaml'
    path.write_bytes(raw)
    _one_line_or_valid(lambda: load_checked_scenario(path))


def _paths(value, prefix=()):
    """Return every path into a nested value (lists and mappings)."""
    out = [prefix]
    if isinstance(value, dict):
        for key, item in value.items():
            out += _paths(item, prefix + (key,))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            out += _paths(item, prefix + (i,))
    return out


BASE = yaml.safe_load(GOOD)
PATHS = [p for p in _paths(BASE) if p]
REPLACEMENTS = (SCALARS | st.sampled_from([float('nan'), float('inf'), -float('inf'), 1e308,
                                           -1e308, 10 ** 30, -1, 0, [], {}, [1.0] * 9])
                | VALUES)


@st.composite
def mutated(draw):
    data = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(PATHS))
        node = data
        try:
            for part in path[:-1]:
                node = node[part]
            action = draw(st.sampled_from(['replace', 'delete', 'typo', 'unknown']))
            last = path[-1]
            if action == 'replace':
                node[last] = draw(REPLACEMENTS)
            elif action == 'delete':
                del node[last]
            elif isinstance(node, dict) and action == 'typo':
                node[last + draw(st.sampled_from(['_', 's', 'x']))] = node.pop(last)
            elif isinstance(node, dict):
                node[draw(st.text(min_size=1, max_size=8))] = draw(SCALARS)
        except (KeyError, IndexError, TypeError):
            pass   # an earlier mutation removed the path
    return data


@FUZZ
@given(mutated())
def test_fuzz_mutated_valid_scenarios(tmp_path_factory, data):
    _one_line_or_valid(lambda: parse_scenario(data, 'mutated.yaml', body_radius_m=RADIUS))
    path = tmp_path_factory.mktemp('fuzz') / 'mutated.yaml'
    path.write_text(yaml.safe_dump(data, allow_unicode=True), encoding='utf-8')
    _one_line_or_valid(lambda: load_scenario(path, body_radius_m=RADIUS))


def test_the_loader_module_bounds_are_the_documented_ones():
    doc = (Path(__file__).resolve().parents[1] / 'docs' / 'mission.md').read_text()
    assert scenario_module.MAX_FILE_BYTES == 1 << 20 and '1 MiB (1,048,576 bytes)' in doc
    assert f'at most {scenario_module.MAX_MAGNITUDE:,}' in doc
    assert f'nesting at most {scenario_module.MAX_DEPTH} deep' in doc
    assert f'at most {scenario_module.MAX_VALUES:,} values' in doc
    for key, limit in MAX_ITEMS.items():
        assert f'| {key.split(".")[-1]} | at most {limit:,}' in doc, (key, limit)


# ------------------------------------------------------------------------ the mission command

@pytest.mark.parametrize('case', ['nan', 'latin1', 'directory', 'too_many_robots',
                                  'goal_in_obstacle', 'billion_laughs'])
def test_mission_exits_2_with_one_error_line(tmp_path, case):
    path = tmp_path / f'{case}.yaml'
    if case == 'nan':
        path.write_text(GOOD.replace('mass_kg: 6.0', 'mass_kg: .nan'))
    elif case == 'latin1':
        path.write_bytes(GOOD.replace('holes', 'h\xf4les').encode('latin-1'))
    elif case == 'directory':
        path.mkdir()
    elif case == 'too_many_robots':
        data = yaml.safe_load(GOOD)
        data['robots'] = [{'id': f'r{i}', 'pose': [1.0, 1.0, 0.0]} for i in range(200)]
        path.write_text(yaml.safe_dump(data))
    elif case == 'goal_in_obstacle':
        path.write_text(GOOD.replace('position: [9.0, 9.0]', 'position: [5.0, 5.0]'))
    else:
        path.write_text('a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n' + ''.join(
            f'a{i}: &a{i} [{", ".join([f"*a{i - 1}"] * 10)}]\n' for i in range(1, 9)))
    proc = subprocess.run([sys.executable, '-m', 'omni_mm.nodes.mission', '--scenario',
                           str(path), '--report', str(tmp_path / 'r.json')],
                          capture_output=True, text=True, timeout=60)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and lines[0].startswith(f'error: {path}'), proc.stderr
    assert 'Traceback' not in proc.stderr + proc.stdout
    assert not (tmp_path / 'r.json').exists()
