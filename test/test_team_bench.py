# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""The mission benchmark's pure parts: randomised layouts stay valid, failures are classified."""

import importlib.util
import json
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
    ({'success': True, 'robots': {'robot1': {'collisions': 0}},
      'objects': {'bar1': {'collisions': 1}}}, 0, 'delivered+collision'),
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
    rows = [{'family': 'f', 'seed': 1, 'class': 'success', 'sim_time_s': 10.0,
             'max_internal_force_n': 12.0},
            {'family': 'f', 'seed': 2, 'class': 'success', 'sim_time_s': 30.0,
             'max_internal_force_n': 40.0},
            {'family': 'f', 'seed': 3, 'class': 'hung', 'sim_time_s': None,
             'max_internal_force_n': None},
            {'family': 'f', 'seed': 4, 'class': 'delivered+force', 'sim_time_s': 50.0,
             'max_internal_force_n': 101.0}]
    for row, switches in zip(rows, (0, 3, None, 9)):
        row['role_switches'] = switches
    fam = bench.summarise(rows)['f']
    assert fam['success'] == 2 and fam['runs'] == 4
    assert fam['failures'] == {'hung': [3], 'delivered+force': [4]}
    assert fam['mission_time_s']['median'] == 20.0          # clean runs only
    assert fam['max_internal_force_n'] == {'min': 12.0, 'max': 101.0}  # every run's peak
    assert fam['role_switches'] == {'median': 3, 'max': 9}   # every run with a report
    assert bench.summarise(rows[2:3])['f']['max_internal_force_n'] is None
    assert bench.summarise(rows[2:3])['f']['role_switches'] is None
    assert 'no_switch' not in fam
    # where the scenario forces a switch, the clean runs without one are listed apart
    forced = bench.summarise([dict(r, family='leader_blocked') for r in rows])
    assert forced['leader_blocked']['no_switch'] == [1]
    assert forced['leader_blocked']['success'] == 2


def test_a_runs_role_switches_come_from_its_objects_or_else_its_message_counts():
    # the objects' switches (each once) over the messages (with the repeated copies)
    report = {'messages': {'by_kind': {'role_switch': 9}},
              'objects': {'bar1': {'role_switches': 3}, 'bar2': {'role_switches': 1}}}
    assert bench.role_switches(report) == 4
    assert bench.role_switches({'messages': {'by_kind': {'role_switch': 4, 'bid': 9}}}) == 4
    assert bench.role_switches({'messages': {'by_kind': {}}}) == 0
    assert bench.role_switches(None) is None


def test_a_runs_peak_force_is_the_largest_over_its_objects():
    report = {'objects': {'bar1': {'max_internal_force_n': 30.0},
                          'bar2': {'max_internal_force_n': 101.4}}}
    assert bench.peak_force(report) == 101.4
    assert bench.peak_force({'objects': {}}) is None and bench.peak_force(None) is None


def test_the_summary_is_written_after_every_run_and_marked_complete_at_the_end(
        tmp_path, monkeypatch):
    # an interrupted sweep keeps what it measured: summary.json exists from the first run
    mission = tmp_path / 'mission'
    mission.write_text('#!/bin/sh\nexit 0\n')
    mission.chmod(0o755)
    seen = []

    def fake_run(mission_path, scenario, seed, out, *args, **kwargs):
        path = out / 'summary.json'
        seen.append(json.loads(path.read_text())['complete'] if path.exists() else None)
        return {'success': True, 'sim_time_s': 10.0 * seed,
                'objects': {'bar1': {'max_internal_force_n': float(seed)}}}, 0, 0.1

    monkeypatch.setattr(bench, 'run_one', fake_run)
    monkeypatch.setattr(bench.shutil, 'which', lambda name: str(mission))
    code = bench.main(['--families', 'carry_bar_2robots', '--seeds', '3',
                       '--out', str(tmp_path / 'out')])
    assert code == 0
    assert seen == [None, False, False]
    data = json.loads((tmp_path / 'out' / 'summary.json').read_text())
    assert data['complete'] is True and len(data['runs']) == 3
    peaks = data['families']['carry_bar_2robots']['max_internal_force_n']
    assert peaks == {'min': 1.0, 'max': 3.0}


def test_record_failures_keeps_the_recordings_of_the_failed_runs_only(tmp_path, monkeypatch):
    mission = tmp_path / 'mission'
    mission.write_text('#!/bin/sh\nexit 0\n')
    mission.chmod(0o755)
    asked = []

    def fake_run(mission_path, scenario, seed, out, *args):
        record = args[-1]
        asked.append(record)
        record.write_bytes(b'mcap')                # what mission --record would leave
        return {'success': seed != 2, 'outcome': 'time_limit', 'sim_time_s': 10.0}, 0, 0.1

    monkeypatch.setattr(bench, 'run_one', fake_run)
    monkeypatch.setattr(bench.shutil, 'which', lambda name: str(mission))
    out = tmp_path / 'out'
    bench.main(['--families', 'carry_bar_2robots', '--seeds', '3', '--out', str(out),
                '--record', 'failures'])
    assert [p.name for p in asked] == [f'carry_bar_2robots_s{k}.mcap' for k in (1, 2, 3)]
    assert sorted(p.name for p in out.glob('*.mcap')) == ['carry_bar_2robots_s2.mcap']
    asked.clear()

    def no_record(mission_path, scenario, seed, out, *args):
        asked.append(args[-1])
        return {'success': True, 'sim_time_s': 10.0}, 0, 0.1

    monkeypatch.setattr(bench, 'run_one', no_record)
    bench.main(['--families', 'carry_bar_2robots', '--seeds', '1', '--out', str(out)])
    assert asked == [None]                         # the default: no recording


def test_runs_at_once_each_get_their_own_domain_and_the_rows_keep_seed_order(
        tmp_path, monkeypatch):
    # --jobs 3: three missions run at once (the load test), never two on one ROS domain
    import threading
    mission = tmp_path / 'mission'
    mission.write_text('#!/bin/sh\nexit 0\n')
    mission.chmod(0o755)
    lock = threading.Lock()
    running, peak, domains_seen = set(), [0], []
    barrier = threading.Barrier(3, timeout=10.0)

    def fake_run(mission_path, scenario, seed, out, mode, wall_timeout, domain, *args):
        with lock:
            assert domain not in running, f'domain {domain} used by two runs at once'
            running.add(domain)
            domains_seen.append(domain)
            peak[0] = max(peak[0], len(running))
        if seed <= 3:
            barrier.wait()                          # the first three are really concurrent
        with lock:
            running.discard(domain)
        return {'success': True, 'sim_time_s': 10.0 * seed,
                'robots': {'robot1': {'lockstep_timeouts': 1 if seed == 4 else 0},
                           'robot2': {'lockstep_timeouts': 0}}}, 0, 0.1

    monkeypatch.setattr(bench, 'run_one', fake_run)
    monkeypatch.setattr(bench.shutil, 'which', lambda name: str(mission))
    code = bench.main(['--families', 'carry_bar_2robots', '--seeds', '6', '--jobs', '3',
                       '--domain-id', '170', '--out', str(tmp_path / 'out')])
    assert code == 0
    assert peak[0] == 3 and set(domains_seen) == {170, 171, 172}
    data = json.loads((tmp_path / 'out' / 'summary.json').read_text())
    assert [r['seed'] for r in data['runs']] == [1, 2, 3, 4, 5, 6]
    assert data['families']['carry_bar_2robots']['lockstep_timeouts'] == 1
    assert [r['lockstep_timeouts'] for r in data['runs']] == [0, 0, 0, 1, 0, 0]


def test_more_jobs_than_ros_domains_is_an_error(tmp_path):
    with pytest.raises(SystemExit) as error:
        bench.main(['--families', 'carry_bar_2robots', '--jobs', '4', '--domain-id', '231',
                    '--out', str(tmp_path)])
    assert error.value.code == 2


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


def test_an_unknown_family_is_an_error_naming_it_not_a_sweep_of_bad_layouts(tmp_path, capsys):
    # a short name (three_carrier for three_carrier_object) once ran as 20 'bad_layout' rows
    code = bench.main(['--families', 'carry_bar_2robots,three_carrier', '--seeds', '2',
                       '--dry-run', '--out', str(tmp_path / 'out')])
    assert code == 2
    err = capsys.readouterr().err
    assert 'three_carrier ' in err and 'three_carrier_object' in err
    assert not (tmp_path / 'out' / 'summary.json').exists()
    assert bench.main(['--families', 'carry_bar_2robots', '--seeds', '1', '--dry-run',
                       '--out', str(tmp_path / 'ok')]) == 0
    # nothing ran: the layouts are valid, not successes
    out = capsys.readouterr().out
    assert '1/1   layouts valid' in out and 'success' not in out
    runs = json.loads((tmp_path / 'ok' / 'summary.json').read_text())['runs']
    assert [r['class'] for r in runs] == ['layout_ok']
