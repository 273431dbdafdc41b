# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""The mission benchmark's pure parts: randomised layouts stay valid, failures are classified."""

import importlib.util
from pathlib import Path

from omni_mm.world.scenario import load_scenario
from omni_mm.world.world import load_checked_scenario
import pytest

_SPEC = importlib.util.spec_from_file_location(
    'bench_missions', Path(__file__).resolve().parent.parent / 'bench' / 'bench_missions.py')
bench = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(bench)


@pytest.mark.parametrize('family', bench.FAMILIES)
def test_variants_are_valid_and_differ_by_seed(family, tmp_path):
    a = load_checked_scenario(bench.make_variant(family, 1, tmp_path))
    b = load_checked_scenario(bench.make_variant(family, 2, tmp_path))
    again = load_scenario(bench.make_variant(family, 1, tmp_path / '..' / tmp_path.name))
    assert a.robots != b.robots
    assert a.robots == again.robots  # seeded


def test_a_variant_is_one_the_mission_accepts(tmp_path):
    # two_objects seed 13 first drew robot2 over robot1: a layout drawn is checked with the
    # robots' body radius, as the simulator and the mission check it, and redrawn
    for seed in (12, 13):
        load_checked_scenario(bench.make_variant('two_objects', seed, tmp_path))


def _report(**kw):
    base = {'success': False, 'outcome': 'time_limit', 'watchdog_trips': 0,
            'objects': {'bar1': {'delivered': False, 'found_s': 3.0, 'negotiated_s': 4.0,
                                 'max_internal_force_n': 10.0}}}
    base.update(kw)
    return base


@pytest.mark.parametrize('report, code, expected', [
    ({'success': True}, 0, 'success'),
    ({'success': True, 'robots': {'robot1': {'collisions': 1}}}, 0, 'delivered+collision'),
    ({'success': True, 'objects': {'bar1': {'max_internal_force_n': 70.0}}}, 0,
     'delivered+force'),
    (None, None, 'hung'),
    (None, 2, 'bad_input'),
    (None, 1, 'no_report'),
    (_report(outcome='collision'), 1, 'collision'),
    (_report(), 1, 'not_delivered'),
    (_report(objects={'bar1': {'delivered': False, 'found_s': None, 'negotiated_s': None}}),
     1, 'not_found'),
    (_report(objects={'bar1': {'delivered': True}, 'bar2': {'delivered': False,
                                                            'found_s': 1.0,
                                                            'negotiated_s': None}}),
     1, 'not_negotiated'),
    (_report(watchdog_trips=2), 1, 'not_delivered+watchdog'),
    (_report(objects={'bar1': {'delivered': False, 'found_s': 1.0, 'negotiated_s': 2.0,
                               'max_internal_force_n': 99.0}}), 1, 'not_delivered+force'),
])
def test_failures_are_classified(report, code, expected):
    assert bench.classify(report, code, force_bound_n=60.0) == expected


def test_summary_counts_success_and_lists_failing_seeds():
    rows = [{'family': 'f', 'seed': 1, 'class': 'success', 'sim_time_s': 10.0},
            {'family': 'f', 'seed': 2, 'class': 'success', 'sim_time_s': 30.0},
            {'family': 'f', 'seed': 3, 'class': 'hung', 'sim_time_s': None}]
    fam = bench.summarise(rows)['f']
    assert fam['success'] == 2 and fam['runs'] == 3 and fam['failures'] == {'hung': [3]}
    assert fam['mission_time_s']['median'] == 20.0


def test_a_failure_says_what_was_touched_and_when_the_force_peaked():
    report = {'success': True, 'events': [
        {'t_s': 10.9, 'kind': 'collision', 'text': 'robot2 collided with robot:robot3'},
        {'t_s': 12.0, 'kind': 'grasp', 'text': 'robot1 grasped bar1'}],
        'objects': {'bar1': {'max_internal_force_n': 30.0, 'max_internal_force_s': 40.0},
                    'bar2': {'max_internal_force_n': 101.4, 'max_internal_force_s': 150.5}}}
    assert bench.failure_detail(report, 100.0) == (
        'robot2 collided with robot:robot3 at 10.9 s; bar2 101 N at 150.5 s')
    assert bench.failure_detail({'success': True}, 100.0) == ''
    assert bench.failure_detail(None, 100.0) == ''
