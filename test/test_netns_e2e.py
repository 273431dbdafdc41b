# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The default mission across network namespaces: real DDS over UDP between test hosts.

The simulator and the runner (``mission --remote-robots``) run in one namespace, each robot's
composed ``agent`` in its own, started with the parameter file that
``python -m omni_mm.mission.agent_facts SCENARIO ROBOT`` prints (test/netns.py builds the
namespaces and tears them down). Shared memory is off (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``):
the nftables counters of every robot's link show the DDS traffic crossing it. nftables rules on
the robots' links lose packets at random (every DDS packet, lockstep included) or partition the
two robots from each other while both still reach the simulator. The outcome is read from the
mission report. Needs root, ``ip`` (iproute2) and ``nft`` (nftables); skipped otherwise.
"""

import json
import os
from pathlib import Path
import re
import subprocess
import sys
import threading
import time
from typing import Callable, List, Optional

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import netns  # noqa: E402  (test/netns.py: the harness)

pytestmark = [pytest.mark.netns, pytest.mark.ros, pytest.mark.e2e, pytest.mark.slow]

SCENARIO = 'carry_bar_2robots'
ROBOTS = ('robot1', 'robot2')
SIM_PARAMS = ('step_s:=0.05', 'physics_dt_s:=0.005', 'markers_rate_hz:=0.0')
#: the agent nodes' shipped parameter files, in the order the runner passes them
AGENT_CONFIGS = ('perception', 'action_selection', 'impedance_control', 'watchdog',
                 'negotiation')
#: the wall-time bound of one mission, s (the test's own limit is a little above)
MISSION_WALL_S = 150.0


@pytest.fixture(scope='module')
def lab_ok() -> None:
    """Skip, saying why, where network namespaces cannot be built."""
    reason = netns.unavailable()
    if reason is not None:
        pytest.skip(f'netns: {reason}')


def _installed_dir() -> Path:
    from ament_index_python.packages import get_package_prefix
    try:
        return Path(get_package_prefix('omni_mm')) / 'lib' / 'omni_mm'
    except (OSError, LookupError, ValueError):
        return Path(sys.prefix) / 'lib' / 'omni_mm'


def _mission_config(folder: Path) -> Path:
    """Return the installed mission parameters with a progress line every second."""
    from omni_mm.resources import config_path
    text = config_path('mission.yaml').read_text()
    text, count = re.subn(r'log_period_s: [0-9.]+', 'log_period_s: 1.0', text)
    assert count == 1
    path = folder / 'mission.yaml'
    path.write_text(text)
    return path


def _agent_argv(folder: Path, robot: str) -> List[str]:
    """Return a remote agent's command line, as docs/mission.md gives it."""
    from omni_mm.resources import config_path
    params = folder / f'{robot}.yaml'
    printed = subprocess.run([sys.executable, '-m', 'omni_mm.mission.agent_facts', SCENARIO,
                              robot], capture_output=True, text=True, timeout=60, check=True)
    params.write_text(printed.stdout)
    argv = [str(_installed_dir() / 'agent'), '--ros-args', '-r', f'__ns:=/{robot}']
    for name in AGENT_CONFIGS:
        argv += ['--params-file', str(config_path(f'{name}.yaml'))]
    return argv + ['--params-file', str(params), '-p', 'use_sim_time:=true']


def _shm_files() -> set:
    try:
        return set(os.listdir('/dev/shm'))
    except OSError:
        return set()


def _run_mission(ros_env, tmp_path: Path, during: Optional[Callable] = None,
                 loss_percent: int = 0) -> tuple:
    """
    Run the mission across namespaces; return ``(report, counters, log)``.

    :param during: called as ``during(lab, line)`` with every progress line of the runner
    :param loss_percent: random loss on every robot's link, each way
    """
    shm_before = _shm_files()
    hosts = ['sim', *ROBOTS]
    report = tmp_path / 'report.json'
    argv = [str(_installed_dir() / 'mission'), '--scenario', SCENARIO, '--remote-robots',
            '--report', str(report), '--log-dir', str(tmp_path / 'logs'),
            '--config', str(_mission_config(tmp_path))]
    for item in SIM_PARAMS:
        argv += ['--sim-param', item]
    lines: List[str] = []
    with netns.NetLab(hosts) as lab:
        if loss_percent:
            for robot in ROBOTS:
                lab.loss(robot, loss_percent)
        env = dict(ros_env)
        runner = subprocess.Popen(
            ['ip', 'netns', 'exec', lab.namespaces['sim'], *argv], env=lab.env(env),
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            start_new_session=True)
        lab.procs.append(runner)
        for robot in ROBOTS:
            lab.popen(robot, _agent_argv(tmp_path, robot), env,
                      tmp_path / 'logs' / f'remote_{robot}.log')

        def read() -> None:
            for line in runner.stdout:
                lines.append(line.rstrip('\n'))
                if during is not None:
                    during(lab, line)
        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        try:
            runner.wait(timeout=MISSION_WALL_S)
        except subprocess.TimeoutExpired:
            pass
        finally:
            netns.NetLab.stop(runner)
            reader.join(timeout=10.0)
            counters = {h: lab.counters(h) for h in hosts}
    leftover = _shm_files() - shm_before
    assert not {f for f in leftover if 'fastrtps' in f or 'fast_datasharing' in f}, leftover
    assert report.is_file(), f'no report (exit {runner.returncode}): {lines[-20:]}'
    data = json.loads(report.read_text())
    print(f'netns {SCENARIO} loss {loss_percent} %: success {data["success"]}, sim '
          f'{data["sim_time_s"]:.1f} s, wall {data["wall_time_s"]:.1f} s, watchdog trips '
          f'{data["watchdog_trips"]}, role switches '
          f'{sum(o["role_switches"] for o in data["objects"].values())}, counters {counters}')
    return data, counters, lines


def _check_completed(data: dict, counters: dict) -> None:
    assert data['success'], (data.get('reason'), data['events'][-10:])
    assert data['outcome'] == 'success', data['outcome']
    assert data['nodes'] and all(n['name'] == 'simulator' for n in data['nodes']), data['nodes']
    for oid, obj in data['objects'].items():
        assert obj['delivered'], f'{oid} not delivered'
        assert sorted(obj['carriers']) == sorted(ROBOTS), (oid, obj['carriers'])
    for rid, robot in data['robots'].items():
        assert robot['collisions'] == 0, (rid, robot)
    for robot in ROBOTS:
        # the DDS traffic of the robot's agent did cross its link (no shared memory)
        assert counters[robot]['tx'] > 1000 and counters[robot]['rx'] > 1000, counters


def test_mission_across_namespaces(lab_ok, ros_env, tmp_path):
    data, counters, _ = _run_mission(ros_env, tmp_path)
    _check_completed(data, counters)
    for robot in ROBOTS:
        assert counters[robot]['rx_dropped'] == 0 and counters[robot]['tx_dropped'] == 0
