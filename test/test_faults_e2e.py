# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Faults injected into a real carry (``mission --processes --inject``), end to end.

One mission per agent node type kills it during the transport of carry_bar_2robots
(respawned); one freezes the watchdog; one freezes a node and the simulator (SIGSTOP, then
SIGCONT); one freezes the simulator for good, one kills it; one keeps the fail-fast policy
(``--on-node-exit fail``). Each fault's detection is checked against its stated budget: the
watchdog's (config/watchdog.yaml), the dead man's switch on a lost watchdog
(``watchdog_timeout_s`` of impedance_control and negotiation), the runner's on a silent
simulator (``world_state_timeout_s``, wall time); and the partner's trip, the recovery and the
force on the object.
"""

import json
import os
from pathlib import Path
import re
import signal
import subprocess
import sys

from omni_mm.agent.negotiation_params import NegotiationParams
from omni_mm.agent.reference import ImpedanceControlParams
from omni_mm.agent.watchdog import WatchdogParams
from omni_mm.params import load_node_params
from omni_mm.resources import config_path, schema_dir
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.e2e, pytest.mark.slow]

#: the bound on the internal force of a carried object the team e2e tests use, N
MAX_INTERNAL_FORCE_N = 100.0
#: the simulator step of these runs (as test_team_e2e): the time a message takes to arrive
STEP_S = 0.05
#: the simulator's world-state period (world_state_rate_hz 10), s
WORLD_STATE_PERIOD_S = 0.1
SIM_PARAMS = (f'step_s:={STEP_S}', 'physics_dt_s:=0.005', 'markers_rate_hz:=0.0')
#: each agent node type and the robot it is killed on, at KILL_AT_S (during the transport:
#: lift at ~31 s, delivery at ~96 s without faults)
KILLS = (('perception', 'robot1'), ('action_selection', 'robot2'),
         ('impedance_control', 'robot1'), ('negotiation', 'robot2'), ('watchdog', 'robot1'))
KILL_AT_S = 60.0


def _budget_s() -> float:
    params = load_node_params(WatchdogParams, config_path('watchdog.yaml'), 'watchdog')
    return params.worst_latency_s


def _mission(ros_env, tmp_path: Path, *extra: str, timeout_s: float = 600.0):
    """Run carry_bar_2robots with ``extra`` options; return (exit code, report)."""
    from omni_mm.nodes.mission import _executable_dir
    report = tmp_path / 'report.json'
    argv = [str(_executable_dir(None) / 'mission'), '--scenario', 'carry_bar_2robots',
            '--processes', '--report', str(report), '--quiet', '--log-dir',
            str(tmp_path / 'logs'), *extra]
    for item in SIM_PARAMS:
        argv += ['--sim-param', item]
    proc = subprocess.Popen(argv, env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        _, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=30.0)
    assert report.is_file(), f'no report (exit {proc.returncode}): {err[-2000:]}'
    data = json.loads(report.read_text())
    import jsonschema
    jsonschema.validate(data, json.loads(
        (schema_dir() / 'mission_report.schema.json').read_text()))
    for fault in data['faults']:
        print(fault['node'], fault['action'], fault['injected_sim_s'], fault['result'],
              'latency', fault['detection_latency_s'],
              [(w['robot'], w['detection_latency_s'], w['silent_s'], w['causes'],
                'told', w['told_sim_s'], w['cleared_sim_s'], w['told_cleared_sim_s'])
               for w in fault['watchdogs']], 'runner', fault.get('runner'), file=sys.stderr)
    print(data['outcome'], data['sim_time_s'], [
        (oid, o['delivered'], o['delivery_time_s'], o['max_internal_force_n'],
         o['max_internal_force_s']) for oid, o in data['objects'].items()], file=sys.stderr)
    return proc.returncode, data


def _force_ok(data):
    for oid, obj in data['objects'].items():
        assert obj['max_internal_force_n'] < MAX_INTERNAL_FORCE_N, (oid, obj)


def _detected(fault, budget_s):
    """Check that the robot's watchdog tripped within its budget, and its partners'."""
    own, *partners = fault['watchdogs']
    assert own['tripped_sim_s'] is not None, fault
    # the watchdog's own latency (from the last message it heard): the stated budget
    assert own['silent_s'] is not None and own['silent_s'] <= budget_s + 1e-6, fault
    # from the signal: the last message may arrive one step after it, and the signal's
    # simulated time is the runner's, that of the last world state it heard (10 Hz)
    assert fault['detection_latency_s'] <= budget_s + STEP_S + WORLD_STATE_PERIOD_S + 1e-6, \
        fault
    assert own['stopped_sim_s'] is not None, fault
    assert partners and all(p['tripped_sim_s'] is not None for p in partners), fault
    assert all(p['stopped_sim_s'] is not None for p in partners), fault


def _lost_watchdog_detected(fault, impedance_log: Path):
    """
    Check the dead man's switches of a robot whose watchdog is killed, and its partner's trip.

    Its impedance controller holds the robot still once no e_stop came for watchdog_timeout_s
    (its log gives the silence it measured); its negotiation tells the team (the report's
    ``told_sim_s``), and the partner's watchdog trips on "partner reports a fault".
    """
    ic = load_node_params(ImpedanceControlParams, config_path('impedance_control.yaml'),
                          'impedance_control')
    ng = load_node_params(NegotiationParams, config_path('negotiation.yaml'), 'negotiation')
    silences = [float(v) for v in re.findall(r'watchdog lost: no e_stop for ([0-9.]+) s',
                                             impedance_log.read_text())]
    print('impedance_control held still after a watchdog silence of', silences,
          file=sys.stderr)
    # the switch is asked at every step (joint_states): its budget plus one step at most
    assert silences and max(silences) <= ic.watchdog_timeout_s + STEP_S + 1e-6, silences
    own, *partners = fault['watchdogs']
    assert own['told_sim_s'] is not None, fault
    # from the signal: the last renewal may arrive a step later, negotiation checks it at its
    # tick, and tells the team at once (blocked) or with its next heartbeat
    told_budget = ng.watchdog_timeout_s + STEP_S + ng.tick_period_s + ng.heartbeat_period_s
    assert fault['detection_latency_s'] <= told_budget + 1e-6, fault
    assert own['told_cleared_sim_s'] is not None, fault
    assert partners and all(p['tripped_sim_s'] is not None for p in partners), fault
    assert all(p['stopped_sim_s'] is not None for p in partners), fault


#: wall time before a killed node is started again in these tests, s. In lockstep the world
#: waits up to the simulator's lockstep_timeout_s (1 s of wall time) for a process that stopped
#: answering, so a node back within about that long is gone for less simulated time than any
#: watchdog budget and nothing can see it (the default backoff, 0.5 s, often is); 3 s makes
#: every kill an outage of simulated time the watchdog must detect
RESPAWN_BACKOFF_S = 3.0


@pytest.mark.parametrize('node, robot', KILLS, ids=[node for node, _ in KILLS])
def test_a_node_killed_mid_carry_is_detected_and_respawned(ros_env, tmp_path, node, robot):
    config = tmp_path / 'mission.yaml'
    config.write_text('mission:\n  ros__parameters:\n'
                      f'    respawn_backoff_s: {RESPAWN_BACKOFF_S}\n')
    # one retry, reported, as the team tests: a respawned node starts with nothing remembered,
    # and the carry it rejoins can end in a loop of role switches (docs/reliability.md); the
    # time limit leaves such a loop time to break (the carry is not what is tested here)
    failures = []
    for attempt in range(2):
        folder = tmp_path / f'attempt{attempt}'
        folder.mkdir()
        try:
            _killed_and_respawned(ros_env, folder, config, node, robot)
            return
        except AssertionError as error:
            failures.append(f'attempt {attempt}: {error}')
            print(failures[-1], file=sys.stderr)
    pytest.fail('; '.join(failures))


def _killed_and_respawned(ros_env, tmp_path, config, node, robot):
    code, data = _mission(ros_env, tmp_path, '--config', str(config),
                          '--inject', f'kill:{robot}/{node}@{KILL_AT_S:g}',
                          '--time-limit', '300')
    assert data['on_node_exit'] == 'respawn'
    [fault] = data['faults']
    assert fault['node'] == f'{robot}/{node}'
    assert fault['exit'] == 'signal SIGKILL' and fault['respawns'] == 1, fault
    assert fault['respawn_pid'] not in (None, fault['pid'])
    assert fault['injected_sim_s'] >= KILL_AT_S
    assert fault['respawned_wall_s'] - fault['exited_wall_s'] >= RESPAWN_BACKOFF_S - 0.1, fault
    if node == 'watchdog':
        _lost_watchdog_detected(fault, tmp_path / 'logs' / f'{robot}.impedance_control.log')
        assert fault['result'] == 'recovered', fault
    else:
        _detected(fault, _budget_s())
        assert fault['result'] == 'recovered', fault
    assert code == 0 and data['success'], data['reason']
    _force_ok(data)


def test_a_frozen_watchdog_stops_its_robot_until_it_resumes(ros_env, tmp_path):
    code, data = _mission(ros_env, tmp_path, '--inject', f'stop:robot1/watchdog@{KILL_AT_S:g}',
                          '--inject', f'cont:robot1/watchdog@{KILL_AT_S + 3:g}',
                          '--time-limit', '200')
    stop, cont = data['faults']
    assert (stop['action'], stop['exit'], cont['result']) == ('stop', None, 'resumed'), stop
    _lost_watchdog_detected(stop, tmp_path / 'logs' / 'robot1.impedance_control.log')
    assert stop['result'] == 'recovered', stop
    assert code == 0 and data['success'], data['reason']
    _force_ok(data)


def _world_state_budget_s() -> float:
    from omni_mm.mission.config import load
    return load().world_state_timeout_s


def _runner_detected(fault, budget_s):
    """Check the runner's wall-clock detection of a frozen simulator."""
    runner = fault['runner']
    assert runner is not None and runner['kind'] == 'no world state', fault
    assert runner['silent_wall_s'] > budget_s, fault
    # from the signal: the budget, plus the runner's poll and the last world state's flight
    assert runner['detection_latency_wall_s'] <= budget_s + 0.5, fault
    # simulated time stops with the simulator (lockstep): no agent's watchdog sees it
    assert all(w['tripped_sim_s'] is None for w in fault['watchdogs']), fault


def test_a_frozen_node_and_a_frozen_simulator(ros_env, tmp_path):
    budget_s = _world_state_budget_s()
    frozen_s = budget_s + 2.0
    code, data = _mission(ros_env, tmp_path, '--inject', 'stop:robot2/perception@40',
                          '--inject', 'cont:robot2/perception@43',
                          '--inject', 'stop:simulator@60',
                          '--inject', f'cont:simulator@60+{frozen_s:g}w')
    stop, cont, sim_stop, sim_cont = data['faults']
    assert (stop['action'], cont['action'], cont['result']) == ('stop', 'cont', 'resumed')
    _detected(stop, _budget_s())
    assert stop['result'] == 'recovered' and stop['exit'] is None
    assert sim_stop['node'] == 'simulator' and sim_stop['result'] == 'resumed', sim_stop
    _runner_detected(sim_stop, budget_s)
    assert sim_cont['injected_wall_s'] >= sim_stop['injected_wall_s'] + frozen_s
    assert sim_stop['runner']['resumed_wall_s'] >= sim_cont['injected_wall_s'], sim_stop
    assert code == 0 and data['success'], data['reason']
    _force_ok(data)


def test_a_simulator_frozen_for_good_ends_the_mission_cleanly(ros_env, tmp_path):
    config = tmp_path / 'mission.yaml'
    # the stall ends the mission sooner than the default 30 s (not too soon: a start-up on a
    # busy host holds the simulated time a few seconds too)
    config.write_text('mission:\n  ros__parameters:\n    stall_timeout_s: 15.0\n')
    code, data = _mission(ros_env, tmp_path, '--config', str(config),
                          '--inject', 'stop:simulator@10', timeout_s=300.0)
    assert code == 1 and data['outcome'] == 'stalled', data['reason']
    [fault] = data['faults']
    _runner_detected(fault, _world_state_budget_s())
    assert fault['result'] == 'mission ended' and fault['runner']['resumed_wall_s'] is None
    assert all(n['exit_code'] is not None for n in data['nodes']), data['nodes']


def test_a_dead_simulator_ends_the_mission(ros_env, tmp_path):
    code, data = _mission(ros_env, tmp_path, '--inject', 'kill:simulator@5', timeout_s=300.0)
    assert code == 1 and data['outcome'] == 'node_exited', data['reason']
    [fault] = data['faults']
    assert fault['runner']['kind'] == 'exited' and fault['result'] == 'mission ended', fault
    # seen at the runner's next poll of its children, before any stall would be
    assert fault['runner']['detection_latency_wall_s'] < _world_state_budget_s(), fault


def test_on_node_exit_fail_ends_the_mission(ros_env, tmp_path):
    code, data = _mission(ros_env, tmp_path, '--on-node-exit', 'fail',
                          '--inject', 'kill:robot1/perception@5', timeout_s=200.0)
    assert code == 1 and data['outcome'] == 'node_exited'
    assert data['failure']['node'] == 'robot1/perception'
    assert data['failure']['exit_code'] == -signal.SIGKILL
    [fault] = data['faults']
    assert fault['exit'] == 'signal SIGKILL' and fault['respawn_pid'] is None
