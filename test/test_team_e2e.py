# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Team scenarios end to end through the real ``mission`` executable, as a user runs them.

Each scenario runs once composed (the default: one ``agent`` process per robot). The outcome is
read from the mission report: success, every object delivered, no collision, the internal force on
every object below :data:`MAX_INTERNAL_FORCE_N`, role switches where the scenario forces them
and none where nothing blocks, the robot not needed released (role ``none``).

The simulator runs with ``step_s`` 0.05 s and ``physics_dt_s`` 0.005 s (``mission
--sim-param``, as the single-robot e2e tests) so that the file fits its wall-time budget on a
2-core host.
"""

import json
import os
from pathlib import Path
import signal
import subprocess
import sys

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.e2e, pytest.mark.slow]

#: the bound on the internal force on a carried object, N (docs/team.md)
MAX_INTERNAL_FORCE_N = 60.0
SIM_PARAMS = ('step_s:=0.05', 'physics_dt_s:=0.005', 'markers_rate_hz:=0.0')


def _installed_dir() -> Path:
    """Return the folder ``ros2 run`` finds the executables in (the venv prefix if unsourced)."""
    from ament_index_python.packages import get_package_prefix
    try:
        return Path(get_package_prefix('omni_mm')) / 'lib' / 'omni_mm'
    except (OSError, LookupError, ValueError):
        return Path(sys.prefix) / 'lib' / 'omni_mm'


def _mission(ros_env, tmp_path: Path, scenario: str, processes: bool, timeout_s: float) -> dict:
    """Run one mission; return its report."""
    report = tmp_path / f'{scenario}.json'
    argv = [str(_installed_dir() / 'mission'), '--scenario', scenario, '--report', str(report),
            '--quiet', '--log-dir', str(tmp_path / 'logs')]
    for item in SIM_PARAMS:
        argv += ['--sim-param', item]
    if processes:
        argv.append('--processes')
    proc = subprocess.Popen(argv, env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGINT)   # the runner stops its children itself
        try:
            out, err = proc.communicate(timeout=20.0)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out, err = proc.communicate(timeout=5.0)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=5.0)
    assert report.is_file(), f'{scenario}: no report (exit {proc.returncode}): {err[-2000:]}'
    data = json.loads(report.read_text())
    print(f'{scenario} ({"processes" if processes else "composed"}): success {data["success"]}'
          f', sim {data["sim_time_s"]:.1f} s, wall {data["wall_time_s"]:.1f} s, collisions '
          f'{ {r: v["collisions"] for r, v in data["robots"].items()} }, internal force '
          f'{ {o: v.get("max_internal_force_n") for o, v in data["objects"].items()} } N, '
          f'role switches {data["messages"]["by_kind"].get("role_switch", 0)}')
    assert proc.returncode == 0, f'{scenario}: exit {proc.returncode}, {data.get("reason")}'
    return data


def _check(data: dict, switch: bool) -> None:
    assert data['success'], data.get('reason')
    for oid, obj in data['objects'].items():
        assert obj['delivered'], f'{oid} not delivered'
        force = obj.get('max_internal_force_n')
        assert force is not None and force < MAX_INTERNAL_FORCE_N, (oid, force)
    for rid, robot in data['robots'].items():
        assert robot['collisions'] == 0, (rid, robot)
    switches = data['messages']['by_kind'].get('role_switch', 0)
    if switch:
        assert switches >= 1
    else:
        assert switches == 0, 'a role switch although nothing blocks the leader'


# (scenario, a role switch is forced, wall-time bound of the run in s). Not here yet (see
# docs/team.md, "End to end"): carry_through_obstacles (delivered without collision, but a
# spurious role switch near the goal and a touch after the release), two_objects,
# leader_blocked (the blocker appears on top of the leader), three_carrier_object.
SCENARIOS = [
    ('carry_bar_2robots', False, 150.0),
    ('three_robots_one_object', False, 150.0),
]


@pytest.mark.parametrize('scenario, switch, timeout_s', SCENARIOS,
                         ids=[s[0] for s in SCENARIOS])
def test_team_scenario_composed(ros_env, tmp_path, scenario, switch, timeout_s):
    # One retry, reported: a watchdog trip (a node delayed by the host's scheduler past its
    # deadline) stops one carrier a fraction of a second before the other and the bar is
    # pulled past the force bound. Seen in 3 of 7 runs before the runner relaxed the watchdog
    # time-outs of fast runs (docs/mission.md); not since. Two failures in a row fail.
    failures = []
    for attempt in range(2):
        folder = tmp_path / f'attempt{attempt}'
        folder.mkdir()
        try:
            data = _mission(ros_env, folder, scenario, False, timeout_s)
            _check(data, switch)
            break
        except AssertionError as error:
            failures.append(f'attempt {attempt}: {error}')
            print(failures[-1])
    else:
        pytest.fail('; '.join(failures))
    if scenario == 'three_robots_one_object':
        carriers = set(data['objects']['bar1']['carriers'])
        extra = set(data['robots']) - carriers
        assert len(carriers) == 2 and len(extra) == 1
        assert all(data['robots'][r]['role'] == 'none' for r in extra)
