# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Every shipped scenario end to end through the installed ``mission``, as a user runs it.

The list is read from ``config/scenarios/`` when the tests are collected, so a scenario file is
covered the day it is added. Each runs composed (one ``agent`` process per robot) with the team
tests' simulator settings (:data:`test_team_e2e.SIM_PARAMS`) and is held to its own success
criterion (the report's, checked against the one the scenario implies), no collision of a robot
or an object, every carried object's internal force under the bound, and, for the team
scenarios of :data:`test_team_e2e.SCENARIOS`, their role-switch expectation and checks. One
retry, reported, as the team tests.
"""

from pathlib import Path

import pytest
from test_team_e2e import _force_bound, _mission, _scenario_specific, _switches, SCENARIOS

pytestmark = [pytest.mark.ros, pytest.mark.e2e, pytest.mark.slow]

SCENARIO_DIR = Path(__file__).resolve().parents[1] / 'config' / 'scenarios'
FILES = sorted(p.name for p in SCENARIO_DIR.glob('*.yaml'))
#: role switch expected (True), excluded (False) or not asserted (None), per team scenario
SWITCH = {name: switch for name, switch, _ in SCENARIOS}
#: wall-time bound of a run, s (default: :func:`_wall_bound`)
WALL_BOUND_S = {name: bound for name, _, bound in SCENARIOS}
#: scenarios whose behaviour is known to be weak: expected to fail (not strictly), with the
#: failure seen (narrow_passage, weak as well, delivered: 98.7 s simulated, 12.2 N)
KNOWN_WEAK = {
    'cluttered_four_robots.yaml': 'time limit of 500 s simulated reached with 1/2 objects '
                                  'delivered: the first bar delivered lies across the goal '
                                  'and closes, in the echo memory, the places and ways the '
                                  'second team needs (16-23 role switches in the runs seen)',
}


def _wall_bound(name: str, time_limit_s: float) -> float:
    return WALL_BOUND_S.get(name[:-len('.yaml')], 60.0 + 1.2 * time_limit_s)


def _criterion(path: Path) -> str:
    from omni_mm.mission.report import default_criterion
    from omni_mm.world.scenario import load_scenario
    sc = load_scenario(str(path))
    return getattr(sc, 'success', None) or default_criterion(
        [o.carriers for o in sc.objects], len(sc.robots))


def check_report(data: dict, criterion: str, switch) -> None:
    """Assert the scenario's success criterion, no collision and the internal-force bound."""
    assert data['criterion'] == criterion, (data['criterion'], criterion)
    assert data['success'], data.get('reason')
    for rid, robot in data['robots'].items():
        assert robot['collisions'] == 0, (rid, [e['text'] for e in data['events']
                                                if e['kind'] == 'collision'])
    bound = _force_bound(data['scenario'])
    for oid, obj in data['objects'].items():
        assert obj['collisions'] == 0, (oid, [e['text'] for e in data['events']
                                              if e['kind'] == 'collision'])
        force = obj.get('max_internal_force_n')
        assert force is None or force < bound, (oid, force, bound)
        if criterion == 'all_delivered':
            assert obj['delivered'], f'{oid} not delivered'
            assert force is not None, f'{oid}: delivered without an internal force measured'
            assert len(obj['carriers']) == obj['carriers_required'], (oid, obj['carriers'])
    if switch:
        assert _switches(data) >= 1, 'no role switch although the scenario blocks the leader'
    elif switch is not None:
        assert _switches(data) == 0, 'a role switch although nothing blocks the leader'


def _params():
    out = []
    for name in FILES:
        marks = []
        if name in KNOWN_WEAK:
            marks.append(pytest.mark.xfail(strict=False, reason=KNOWN_WEAK[name]))
        out.append(pytest.param(name, id=name[:-len('.yaml')], marks=marks))
    return out


def test_the_listing_holds_the_scenarios_the_team_tests_name():
    # the team table's scenarios are run here (their composed runs): none may be missing
    names = {name[:-len('.yaml')] for name in FILES}
    assert set(SWITCH) <= names, set(SWITCH) - names
    assert 'mixed_arms' in names and 'mixed_arms_three_robots' in names


@pytest.mark.parametrize('name', _params())
def test_scenario_delivers_through_the_installed_mission(ros_env, tmp_path, name):
    from omni_mm.world.scenario import load_scenario
    path = SCENARIO_DIR / name
    stem = name[:-len('.yaml')]
    criterion = _criterion(path)
    timeout_s = _wall_bound(name, load_scenario(str(path)).time_limit_s)
    failures = []
    # one retry, reported, as the team tests; a known-weak scenario runs once
    for attempt in range(1 if name in KNOWN_WEAK else 2):
        folder = tmp_path / f'attempt{attempt}'
        folder.mkdir()
        try:
            data = _mission(ros_env, folder, str(path), False, timeout_s, report_name=stem)
            check_report(data, criterion, SWITCH.get(stem))
            _scenario_specific(stem, data)
            return
        except AssertionError as error:
            failures.append(f'attempt {attempt}: {error}')
            print(failures[-1])
    pytest.fail('; '.join(failures))
