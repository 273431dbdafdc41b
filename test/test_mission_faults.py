# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Fault injection and the node-exit policy of the mission runner, without ROS."""

import signal
import sys
import textwrap

from omni_mm.mission.faults import (
    FaultDriver, FaultError, FaultTimeline, Injection, kind_of, parse_injection,
    parse_injections, RespawnPolicy)
from omni_mm.mission.supervisor import ChildSpec, Supervisor
from omni_mm.nodes.mission import EXIT_USAGE, main
import pytest

TARGETS = ['simulator', 'robot1/perception', 'robot2/negotiation']


def test_inject_parses_action_target_time():
    inj = parse_injection('kill:robot2/negotiation@60')
    assert (inj.action, inj.target, inj.at_s, inj.wall_delay_s) == (
        'kill', 'robot2/negotiation', 60.0, 0.0)
    assert inj.signum == signal.SIGKILL
    later = parse_injection('cont:simulator@60.5+3w')
    assert (later.signum, later.at_s, later.wall_delay_s) == (signal.SIGCONT, 60.5, 3.0)
    assert parse_injection('stop:robot1/perception@0').signum == signal.SIGSTOP
    assert parse_injection('term:simulator@1').signum == signal.SIGTERM


@pytest.mark.parametrize('spec, named', [
    ('kil:robot2/negotiation@60', "unknown action 'kil'"),
    ('kill:robot2/negotiation', 'expected ACTION:TARGET@TIME'),
    ('kill:robot2/negotiation@sixty', 'expected ACTION:TARGET@TIME'),
    ('kill:robot2/negotiation@1.2.3', "'1.2.3' is not a number"),
    ('kill:robot2/negotiaton@60', "no node 'robot2/negotiaton'"),
    ('kill:robot3/perception@60', "no node 'robot3/perception'"),
])
def test_inject_errors_name_the_problem(spec, named):
    with pytest.raises(FaultError) as error:
        parse_injections([spec], TARGETS)
    assert named in str(error.value) and spec in str(error.value)


def test_inject_typo_suggests_the_nodes_of_that_kind():
    with pytest.raises(FaultError, match='nodes: robot1/perception, robot2/negotiation'):
        parse_injections(['kill:robot1/negotiation@5'], TARGETS)


def test_injections_sorted_by_time():
    out = parse_injections(['cont:simulator@5+2w', 'stop:simulator@5', 'kill:simulator@1'],
                           TARGETS)
    assert [(i.action, i.at_s) for i in out] == [('kill', 1.0), ('stop', 5.0), ('cont', 5.0)]


def test_mission_rejects_a_bad_inject_before_starting(capsys):
    code = main(['--scenario', 'carry_bar_2robots', '--processes', '--inject',
                 'kill:robot2/negotiaton@60'])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == EXIT_USAGE
    assert len(err) == 1 and err[0].startswith('error: --inject kill:robot2/negotiaton@60')


def test_mission_rejects_a_bad_policy(capsys):
    assert main(['--scenario', 'carry_bar_2robots', '--on-node-exit', 'retry']) == EXIT_USAGE
    assert "'retry'" in capsys.readouterr().err


def test_respawn_policy_is_bounded_with_backoff():
    policy = RespawnPolicy(max_respawns=3, backoff_s=0.5)
    assert [policy.delay_s(n) for n in range(4)] == [0.5, 1.0, 2.0, None]
    assert RespawnPolicy(max_respawns=0).delay_s(0) is None
    with pytest.raises(FaultError):
        RespawnPolicy(max_respawns=-1)
    with pytest.raises(FaultError):
        RespawnPolicy(backoff_s=float('nan'))


def test_kind_of_return_codes():
    assert kind_of(-9) == 'signal SIGKILL'
    assert kind_of(3) == 'exit code 3'
    assert kind_of(None) is None


def _timeline_with_trip():
    timeline = FaultTimeline(['robot1', 'robot2'])
    timeline.partners('robot1', ['robot2'])
    timeline.watchdog_state('robot1', {'stamp_s': 10.0, 'tripped': False, 'faults': []})
    timeline.watchdog_state('robot2', {'stamp_s': 10.0, 'tripped': False, 'faults': []})
    fault = timeline.injected(Injection('kill', 'robot1/perception', 20.0), 123, 5.0, 20.0,
                              'respawn')
    timeline.exited('robot1/perception', 123, -9, 5.1, 20.02, 'respawn')
    timeline.watchdog_state('robot1', {'stamp_s': 20.21, 'tripped': True,
                                       'faults': [{'name': 'stream/perception',
                                                   'reason': 'silent for 0.213 s (limit 0.2 s)'}]})
    timeline.world_estop('robot1', True, 20.24)
    timeline.watchdog_state('robot2', {'stamp_s': 20.3, 'tripped': True,
                                       'faults': [{'name': 'partner/robot1', 'reason': 'x'}]})
    return timeline, fault


def test_timeline_times_detection_partner_and_recovery():
    timeline, fault = _timeline_with_trip()
    [entry] = timeline.report()
    assert entry['exit'] == 'signal SIGKILL' and entry['result'] == 'stopped, node stays down'
    assert entry['detection_latency_s'] == pytest.approx(0.21)
    own, partner = entry['watchdogs']
    assert (own['robot'], own['causes'], own['stopped_sim_s'], own['silent_s']) == (
        'robot1', ['stream/perception'], 20.24, 0.213)
    assert (partner['robot'], partner['causes'], partner['detection_latency_s']) == (
        'robot2', ['partner/robot1'], pytest.approx(0.3))
    timeline.respawned(fault, 456, 5.6, 20.1, 1)
    timeline.watchdog_state('robot1', {'stamp_s': 21.0, 'tripped': False, 'faults': []})
    assert timeline.report()[0]['result'] == 'stopped'
    timeline.watchdog_state('robot2', {'stamp_s': 21.1, 'tripped': False, 'faults': []})
    [entry] = timeline.report()
    assert (entry['result'], entry['recovered_sim_s'], entry['respawn_pid']) == (
        'recovered', 21.1, 456)


def test_timeline_without_a_trip_says_not_detected():
    timeline = FaultTimeline(['robot1', 'robot2'])
    timeline.injected(Injection('stop', 'robot1/watchdog', 5.0), 1, 1.0, 5.0, 'respawn')
    [entry] = timeline.report()
    assert entry['result'] == 'not detected' and entry['detection_latency_s'] is None


def test_timeline_a_lost_watchdog_is_detected_by_what_its_robot_tells_the_team():
    from types import SimpleNamespace as Body
    timeline = FaultTimeline(['robot1', 'robot2'])
    timeline.partners('robot1', ['robot2'])
    for robot in ('robot1', 'robot2'):
        timeline.watchdog_state(robot, {'stamp_s': 50.0, 'tripped': False, 'faults': []})
        timeline.team_message(robot, 'heartbeat', Body(fault=False), 59.9)
    timeline.injected(Injection('kill', 'robot1/watchdog', 60.0), 77, 30.0, 60.0, 'respawn')
    timeline.exited('robot1/watchdog', 77, -9, 30.05, 60.0, 'respawn')
    # its robot's negotiation: no e_stop for 0.25 s, a fault (a blocked first, then heartbeats)
    timeline.team_message('robot1', 'blocked', Body(reason='no_progress', blocked=True), 60.1)
    timeline.team_message('robot1', 'heartbeat', Body(fault=False), 60.2)
    timeline.team_message('robot1', 'blocked', Body(reason='fault', blocked=True), 60.31)
    timeline.team_message('robot1', 'heartbeat', Body(fault=True), 60.35)
    timeline.watchdog_state('robot2', {'stamp_s': 60.4, 'tripped': True, 'faults': [
        {'name': 'partner/robot1', 'reason': 'partner reports a fault'}]})
    [entry] = timeline.report()
    assert (entry['detected_sim_s'], entry['detection_latency_s']) == (60.31, pytest.approx(0.31))
    own, partner = entry['watchdogs']
    assert own['tripped_sim_s'] is None and own['told_sim_s'] == 60.31
    assert partner['tripped_sim_s'] == 60.4 and partner['told_sim_s'] is None
    assert entry['result'] == 'stopped, node stays down'
    # a frozen watchdog that resumes trips on its first check: the detection stays the first
    timeline.watchdog_state('robot1', {'stamp_s': 63.05, 'tripped': True, 'faults': [
        {'name': 'stream/odom', 'reason': 'silent for 3.100 s (limit 0.200 s)'}]})
    timeline.watchdog_state('robot1', {'stamp_s': 63.6, 'tripped': False, 'faults': []})
    assert timeline.report()[0]['detected_sim_s'] == 60.31
    # the partner clears, but robot1 still tells a fault: not recovered yet
    timeline.watchdog_state('robot2', {'stamp_s': 63.0, 'tripped': False, 'faults': []})
    assert timeline.report()[0]['recovered_sim_s'] is None
    timeline.team_message('robot1', 'heartbeat', Body(fault=False), 63.5)
    [entry] = timeline.report()
    assert entry['watchdogs'][0]['told_cleared_sim_s'] == 63.5
    assert (entry['result'], entry['recovered_sim_s']) == ('recovered', 63.6)


def test_timeline_a_frozen_simulator_is_detected_by_the_runner_and_resumes():
    timeline = FaultTimeline(['robot1', 'robot2'])
    timeline.injected(Injection('stop', 'simulator', 60.0), 11, 30.0, 60.0, 'respawn')
    timeline.simulator_stalled(33.02, 60.05, 3.02)
    [entry] = timeline.report()
    runner = entry['runner']
    assert (runner['kind'], runner['detected_wall_s'], runner['silent_wall_s']) == (
        'no world state', 33.02, 3.02)
    assert runner['detection_latency_wall_s'] == pytest.approx(3.02)
    assert entry['detected_sim_s'] == 60.05 and entry['result'] == 'mission ended'
    assert entry['detection_latency_s'] is None    # simulated time stopped: wall only
    timeline.injected(Injection('cont', 'simulator', 60.05), 11, 35.0, 60.05, 'respawn')
    timeline.simulator_resumed(35.1, 60.1)
    timeline.watchdog_state('robot1', {'stamp_s': 60.3, 'tripped': True, 'faults': []})
    timeline.watchdog_state('robot1', {'stamp_s': 61.0, 'tripped': False, 'faults': []})
    timeline.watchdog_state('robot2', {'stamp_s': 85.0, 'tripped': True, 'faults': []})
    stop, cont = timeline.report()
    assert (stop['result'], stop['runner']['resumed_wall_s']) == ('resumed', 35.1)
    assert cont['runner'] is None and cont['result'] == 'resumed'
    # a trip just after the simulated time moves again is the stall's; a much later one not
    views = {v['robot']: v['tripped_sim_s'] for v in stop['watchdogs']}
    assert views == {'robot1': 60.3, 'robot2': None}


def test_timeline_a_stall_nobody_injected_and_a_dead_simulator():
    timeline = FaultTimeline(['robot1'])
    timeline.simulator_stalled(12.0, 7.5, 3.1)
    [entry] = timeline.report()
    assert (entry['node'], entry['action'], entry['result']) == ('simulator', 'stall',
                                                                 'mission ended')
    assert entry['runner']['detection_latency_wall_s'] is None
    timeline.simulator_resumed(13.0, 7.6)
    timeline.injected(Injection('kill', 'simulator', 9.0), 12, 14.0, 9.0, 'respawn')
    timeline.exited('simulator', 12, -9, 14.05, 9.0, 'respawn')
    stall, kill = timeline.report()
    assert stall['result'] == 'resumed'
    assert (kill['runner']['kind'], kill['runner']['detection_latency_wall_s']) == (
        'exited', pytest.approx(0.05))
    assert kill['result'] == 'mission ended'
    # an agent node's fault has no runner view
    timeline.injected(Injection('kill', 'robot1/perception', 10.0), 5, 15.0, 10.0, 'respawn')
    assert timeline.report()[-1]['runner'] is None


def test_the_world_state_budget_is_validated():
    from omni_mm.mission.config import load, MissionParams
    from omni_mm.params import ConfigError
    params = load()
    assert 0.0 < params.world_state_timeout_s < params.stall_timeout_s
    with pytest.raises(ConfigError, match='world_state_timeout_s'):
        MissionParams(world_state_timeout_s=30.0, stall_timeout_s=30.0)
    for bad in (0.0, -1.0, float('nan')):
        with pytest.raises(ConfigError, match='world_state_timeout_s'):
            MissionParams(world_state_timeout_s=bad)


def test_mission_rejects_a_world_state_budget_over_the_stall(tmp_path, capsys):
    config = tmp_path / 'mission.yaml'
    config.write_text('mission:\n  ros__parameters:\n    world_state_timeout_s: 40.0\n')
    assert main(['--scenario', 'carry_bar_2robots', '--config', str(config)]) == EXIT_USAGE
    [line] = capsys.readouterr().err.strip().splitlines()
    assert 'world_state_timeout_s' in line and 'stall_timeout_s' in line


SLEEPER = textwrap.dedent("""
    import sys, time
    if sys.argv[1] == 'crash':
        sys.exit(3)
    time.sleep(60)
""")


def _driver(tmp_path, policy, respawn=RespawnPolicy(2, 0.0)):
    supervisor = Supervisor(log_dir=tmp_path, sigint_wait_s=1.0, sigterm_wait_s=1.0)
    timeline = FaultTimeline(['robot1'])
    return supervisor, timeline, FaultDriver(supervisor, [], policy, respawn, timeline, 0.0)


def _wait_exit(supervisor, timeout_s=5.0):
    import time
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        exited = supervisor.poll()
        if exited:
            return exited
        time.sleep(0.02)
    raise AssertionError('no child exited')


def test_respawn_restarts_the_same_command_and_gives_up(tmp_path):
    supervisor, timeline, driver = _driver(tmp_path, 'respawn')
    with supervisor:
        supervisor.start(ChildSpec('robot1/crasher', [sys.executable, '-c', SLEEPER, 'crash']))
        for _ in range(2):
            [child] = _wait_exit(supervisor)
            assert driver.exited(child, 1.0, 2.0) is None
            driver.respawn_due(1.0, 2.0)
        [child] = _wait_exit(supervisor)
        assert driver.exited(child, 1.0, 2.0) is None
        driver.respawn_due(1.0, 2.0)
    assert len(supervisor.children) == 3
    assert {tuple(c.spec.argv) for c in supervisor.children} == {
        (sys.executable, '-c', SLEEPER, 'crash')}
    entries = timeline.report()
    assert [e['respawns'] for e in entries] == [1, 2, 0]
    assert [e['gave_up'] for e in entries] == [False, False, True]
    assert all(e['exit'] == 'exit code 3' for e in entries)


def test_continue_records_and_fail_ends(tmp_path):
    for policy, ends in (('continue', False), ('fail', True)):
        supervisor, timeline, driver = _driver(tmp_path / policy, policy)
        with supervisor:
            supervisor.start(ChildSpec('robot1/x', [sys.executable, '-c', SLEEPER, 'crash']))
            [child] = _wait_exit(supervisor)
            reason = driver.exited(child, 1.0, 2.0)
            driver.respawn_due(10.0, 2.0)
        assert (reason is not None) == ends
        assert len(supervisor.children) == 1
        assert timeline.report()[0]['policy'] == policy


def test_simulator_exit_always_ends(tmp_path):
    supervisor, _, driver = _driver(tmp_path, 'respawn')
    with supervisor:
        supervisor.start(ChildSpec('simulator', [sys.executable, '-c', SLEEPER, 'crash']))
        [child] = _wait_exit(supervisor)
        assert 'simulator' in driver.exited(child, 1.0, 2.0)


def test_injection_signals_the_running_child(tmp_path):
    supervisor = Supervisor(log_dir=tmp_path, sigint_wait_s=1.0, sigterm_wait_s=1.0)
    timeline = FaultTimeline(['robot1'])
    injections = parse_injections(['stop:robot1/x@1', 'cont:robot1/x@1+0.2w',
                                   'kill:robot1/x@3'], ['robot1/x'])
    driver = FaultDriver(supervisor, injections, 'continue', RespawnPolicy(), timeline, 0.0)
    with supervisor:
        child = supervisor.start(ChildSpec('robot1/x', [sys.executable, '-c', SLEEPER, 'run']))
        driver.inject(0.0, 0.5)
        assert child.signals == []
        driver.inject(0.0, 1.0)
        assert child.signals == ['SIGSTOP']
        driver.inject(0.1, 1.0)
        assert child.signals == ['SIGSTOP']
        driver.inject(0.25, 1.0)
        assert child.signals == ['SIGSTOP', 'SIGCONT']
        driver.inject(0.3, 3.0)
        [gone] = _wait_exit(supervisor)
        assert gone.returncode == -signal.SIGKILL
        driver.exited(gone, 0.4, 3.0)
    entries = timeline.report()
    assert [e['action'] for e in entries] == ['stop', 'cont', 'kill']
    assert entries[2]['exit'] == 'signal SIGKILL' and entries[0]['exit'] is None
