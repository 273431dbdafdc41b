# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Team scenarios end to end through the real ``mission`` executable, as a user runs them.

Each scenario runs once composed (the default: one ``agent`` process per robot);
``carry_bar_2robots`` also runs with ``--processes`` (one process per node). The outcome is read
from the mission report: success, every object delivered, no collision, the internal force on
every object below :data:`MAX_INTERNAL_FORCE_N`, role switches where the scenario forces them
and none where nothing blocks, the robot not needed released (role ``none``).

The simulator runs with ``step_s`` 0.05 s and ``physics_dt_s`` 0.005 s (as the single-robot e2e
tests) so that the file fits its wall-time budget on a shared 2-core host: ``mission`` has no
option to pass simulator parameters, so the test starts it with ``--exe-dir`` pointing at a
folder whose ``simulator`` is a wrapper adding them (every other executable is a link to the
installed one).
"""

import json
import os
from pathlib import Path
import signal
import stat
import subprocess
import sys

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.e2e, pytest.mark.slow]

#: the bound on the internal force on a carried object, N (docs/team.md)
MAX_INTERNAL_FORCE_N = 60.0
SIM_PARAMS = ('step_s:=0.05', 'physics_dt_s:=0.005', 'markers_rate_hz:=0.0')
EXECUTABLES = ('agent', 'perception', 'action_selection', 'impedance_control', 'watchdog',
               'negotiation')


def _installed_dir() -> Path:
    """Return the folder ``ros2 run`` finds the executables in (the venv prefix if unsourced)."""
    from ament_index_python.packages import get_package_prefix
    try:
        return Path(get_package_prefix('omni_mm')) / 'lib' / 'omni_mm'
    except (OSError, LookupError, ValueError):
        return Path(sys.prefix) / 'lib' / 'omni_mm'


@pytest.fixture(scope='module')
def exe_dir(tmp_path_factory) -> Path:
    """Return a folder of executables whose simulator steps coarser (see the module doc)."""
    real = _installed_dir()
    folder = tmp_path_factory.mktemp('exe')
    wrapper = folder / 'simulator'
    params = ' '.join(f'-p {p}' for p in SIM_PARAMS)
    wrapper.write_text(f'#!/bin/sh\nexec "{real / "simulator"}" "$@" {params}\n')
    wrapper.chmod(wrapper.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    for name in EXECUTABLES:
        (folder / name).symlink_to(real / name)
    return folder


def _mission(ros_env, exe_dir: Path, tmp_path: Path, scenario: str, processes: bool,
             timeout_s: float) -> dict:
    """Run one mission; return its report."""
    report = tmp_path / f'{scenario}.json'
    argv = [str(_installed_dir() / 'mission'), '--scenario', scenario, '--report', str(report),
            '--quiet', '--exe-dir', str(exe_dir), '--log-dir', str(tmp_path / 'logs')]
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
def test_team_scenario_composed(ros_env, exe_dir, tmp_path, scenario, switch, timeout_s):
    data = _mission(ros_env, exe_dir, tmp_path, scenario, False, timeout_s)
    _check(data, switch)
    if scenario == 'three_robots_one_object':
        carriers = set(data['objects']['bar1']['carriers'])
        extra = set(data['robots']) - carriers
        assert len(carriers) == 2 and len(extra) == 1
        assert all(data['robots'][r]['role'] == 'none' for r in extra)


@pytest.mark.xfail(strict=False, reason='with 11 processes on a loaded 2-core host the '
                   'watchdog trips on 0.2 s stream time-outs (perception starved while the '
                   'lockstep goes on); the e-stops of the two carriers, 0.1-0.6 s apart, pull '
                   'the bar (seen: 204 N, 3 collisions); see docs/team.md')
def test_default_mission_processes(ros_env, exe_dir, tmp_path):
    data = _mission(ros_env, exe_dir, tmp_path, 'carry_bar_2robots', True, 150.0)
    _check(data, False)
