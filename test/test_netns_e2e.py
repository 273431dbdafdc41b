# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Two robots carry a bar across network namespaces: real DDS over UDP between test hosts.

The simulator and the runner (``mission --remote-robots``) run in one namespace, each robot's
composed ``agent`` in its own, started with the parameter file that
``python -m omni_mm.mission.agent_facts SCENARIO ROBOT`` prints (test/netns.py builds the
namespaces and tears them down). The scenario is the default mission's robots and bar with a
nearer goal (:data:`SCENARIO_TEXT`). Shared memory is off (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``):
the nftables counters of every robot's link show the DDS traffic crossing it. nftables rules
lose the packets between the robots at random, or partition the two robots from each other
while both still reach the simulator; or every packet between them is delayed 100 ms
(``NetLab.delay``: an NFQUEUE rule and test/netdelay.py). The outcome is read from the mission
report and the recording. Needs root, ``ip`` (iproute2) and ``nft`` (nftables), the delay also
``iptables-legacy``; skipped otherwise.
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

import netns   # test/netns.py: the harness
import pytest

pytestmark = [pytest.mark.netns, pytest.mark.ros, pytest.mark.e2e, pytest.mark.slow,
              pytest.mark.timeout(175)]

#: the default mission's robots and bar, a goal 3 m from the bar (about 60 s simulated, half
#: the default mission's transport), so that a partition's recovery fits the time bound
SCENARIO_TEXT = """name: netns_short_carry
seed: 1
time_limit_s: 300
world:
  size_m: [12.0, 12.0]
  obstacles:
    - {id: pillar, circle: {center: [4.0, 8.0], radius: 0.5}}
robots:
  - {id: robot1, pose: [1.0, 1.0, 0.0]}
  - {id: robot2, pose: [1.0, 3.0, 0.0]}
objects:
  - {id: bar1, pose: [6.0, 3.0, 0.8], length_m: 1.6, mass_kg: 6.0, carriers: 2}
goal: {position: [9.0, 3.5], tolerance_m: 0.5}
"""
ROBOTS = ('robot1', 'robot2')
SIM_PARAMS = ('step_s:=0.05', 'physics_dt_s:=0.005', 'markers_rate_hz:=0.0')
#: the agent nodes' shipped parameter files, in the order the runner passes them
AGENT_CONFIGS = ('perception', 'action_selection', 'impedance_control', 'watchdog',
                 'negotiation')
#: the wall-time bound of one mission, s (the test's own limit is a little above)
MISSION_WALL_S = 140.0
#: every test's own bound is 175 s (pytest.mark.timeout): the mission, set-up and tear-down
#: how late the agents of test (a) start after the runner, wall s
AGENTS_LATE_S = 12.0
#: random loss of the packets between the robots, %
LOSS_PERCENT = 20
#: how long the two robots are cut off from each other, wall s
PARTITION_S = 5.0
#: delay of every packet between the two robots, each way (the team link), ms
TEAM_DELAY_MS = 100.0
#: a progress line of the runner: ``[mission] t =   12.3 / 300 s sim | transport | ...``
PROGRESS = re.compile(r'\[mission\] t = +([0-9.]+) ')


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


def _agent_argv(folder: Path, scenario: Path, robot: str) -> List[str]:
    """Return a remote agent's command line, as docs/mission.md gives it."""
    from omni_mm.resources import config_path
    params = folder / f'{robot}.yaml'
    printed = subprocess.run([sys.executable, '-m', 'omni_mm.mission.agent_facts',
                              str(scenario), robot], capture_output=True, text=True,
                             timeout=60, check=True)
    params.write_text(printed.stdout)
    argv = [str(_installed_dir() / 'agent'), '--ros-args', '-r', f'__ns:=/{robot}']
    for name in AGENT_CONFIGS:
        argv += ['--params-file', str(config_path(f'{name}.yaml'))]
    return argv + ['--params-file', str(params), '-p', 'use_sim_time:=true']


def _run_mission(ros_env, tmp_path: Path, during: Optional[Callable] = None,
                 loss_percent: int = 0, lossy_profile: bool = False,
                 agents_after_s: float = 0.0, delay_ms: float = 0.0,
                 realtime: bool = False) -> tuple:
    """
    Run the mission across namespaces; return ``(report, counters, log)``.

    :param during: called as ``during(lab, line)`` with every progress line of the runner
    :param loss_percent: random loss of every packet between the robots (the team link)
    :param lossy_profile: every process with Fast DDS' profile for lossy networks
        (config/dds/fastdds_lossy_udp.xml)
    :param agents_after_s: start the remote agents this long (wall s) after the runner
    :param delay_ms: delay of every packet between the robots, each way (``counters`` get
        ``delayed``: the packets each robot's delay held)
    :param realtime: ``--realtime`` (simulated time at the wall clock's pace)
    """
    hosts = ['sim', *ROBOTS]
    report = tmp_path / 'report.json'
    scenario = tmp_path / 'netns_short_carry.yaml'
    scenario.write_text(SCENARIO_TEXT)
    argv = [str(_installed_dir() / 'mission'), '--scenario', str(scenario), '--remote-robots',
            '--report', str(report), '--log-dir', str(tmp_path / 'logs'),
            '--record', str(tmp_path / 'run.mcap'),
            '--config', str(_mission_config(tmp_path))]
    if realtime:
        argv.append('--realtime')
    env = dict(ros_env)
    for item in SIM_PARAMS:
        argv += ['--sim-param', item]
    if lossy_profile:
        from omni_mm.resources import config_path
        env['FASTDDS_DEFAULT_PROFILES_FILE'] = str(config_path('dds', 'fastdds_lossy_udp.xml'))
    lines: List[str] = []
    shm: set = set()
    with netns.NetLab(hosts) as lab:
        if loss_percent:
            for robot in ROBOTS:
                lab.loss(robot, loss_percent, peers=[r for r in ROBOTS if r != robot])
        if delay_ms:
            for robot in ROBOTS:
                lab.delay(robot, delay_ms, peers=[r for r in ROBOTS if r != robot])
        runner = subprocess.Popen(
            ['ip', 'netns', 'exec', lab.namespaces['sim'], *argv], env=lab.env(env),
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            start_new_session=True)
        lab.procs.append(runner)
        time.sleep(agents_after_s)
        for robot in ROBOTS:
            lab.popen(robot, _agent_argv(tmp_path, scenario, robot), env,
                      tmp_path / 'logs' / f'remote_{robot}.log')

        def read() -> None:
            for line in runner.stdout:
                lines.append(line.rstrip('\n'))
                if line.startswith('[mission] t ='):
                    shm.update(lab.shm_maps())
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
            for robot in list(lab.delayers):
                counters[robot]['delayed'] = lab.undelay(robot)
    assert not lab.leftovers(), lab.leftovers()
    # UDPv4 only: no process in the namespaces mapped a shared-memory segment
    assert not shm, f'shared memory used across the namespaces: {sorted(shm)[:5]}'
    assert report.is_file(), f'no report (exit {runner.returncode}): {lines[-20:]}'
    data = json.loads(report.read_text())
    print(f'netns {data["scenario"]} loss {loss_percent} %, delay {delay_ms:g} ms, realtime '
          f'{realtime}: rtf {data["real_time_factor"]}, faults {len(data["faults"])}, success '
          f'{data["success"]}, sim '
          f'{data["sim_time_s"]:.1f} s, wall {data["wall_time_s"]:.1f} s, watchdog trips '
          f'{data["watchdog_trips"]}, role switches '
          f'{sum(o["role_switches"] for o in data["objects"].values())}, collisions '
          f'{ {r: v["collisions"] for r, v in data["robots"].items()} }, bar touches '
          f'{ {o: v["collisions"] for o, v in data["objects"].items()} }, internal force '
          f'{ {o: v["max_internal_force_n"] for o, v in data["objects"].items()} } N, '
          f'counters {counters}')
    return data, counters, lines


def _check_completed(data: dict, counters: dict, collisions: bool = True) -> None:
    assert data['success'], (data.get('reason'), data['events'][-10:])
    assert data['outcome'] == 'success', data['outcome']
    assert data['nodes'] and all(n['name'] == 'simulator' for n in data['nodes']), data['nodes']
    for oid, obj in data['objects'].items():
        assert obj['delivered'], f'{oid} not delivered'
        assert sorted(obj['carriers']) == sorted(ROBOTS), (oid, obj['carriers'])
    for rid, robot in data['robots'].items():
        assert not collisions or robot['collisions'] == 0, (rid, robot)
    for robot in ROBOTS:
        # the DDS traffic of the robot's agent did cross its link (no shared memory)
        assert counters[robot]['tx'] > 1000 and counters[robot]['rx'] > 1000, counters


def test_mission_across_namespaces(lab_ok, ros_env, tmp_path):
    # the agents start after the runner's hold_start_s (10 s): it waits for them anyway
    data, counters, _ = _run_mission(ros_env, tmp_path, agents_after_s=AGENTS_LATE_S)
    _check_completed(data, counters)
    # the simulator did not step before the agents came: the mission's figures are as usual
    assert data['timing']['startup_s'] >= AGENTS_LATE_S, data['timing']
    for robot in ROBOTS:
        assert counters[robot]['rx_dropped'] == 0 and counters[robot]['tx_dropped'] == 0


def _assignments(path: Path) -> List[tuple]:
    """Return every recorded ``(robot, assignment dict)`` of the run, in the order recorded."""
    from mcap.reader import make_reader
    from omni_mm.msgs import decode_dict
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import String
    topics = {f'/{r}/assignment': r for r in ROBOTS}
    out = []
    with open(path, 'rb') as stream:
        for _, channel, message in make_reader(stream).iter_messages(topics=list(topics)):
            text = deserialize_message(message.data, String).data
            out.append((topics[channel.topic], decode_dict('assignment', text)))
    return out


def _check_consistent(tmp_path: Path) -> int:
    """
    Check the negotiated assignment as the robots received it; return how many were seen.

    Never two robots on one end of the bar (grasp index) at once; never the bar dropped by a
    robot (its object changing while it has not released it).
    """
    latest: dict = {}
    history = _assignments(tmp_path / 'run.mcap')
    assert history, 'no assignment recorded'
    # in simulated time (the order of reception mixes the robots' messages): the state after
    # every message of one instant
    history.sort(key=lambda item: item[1]['stamp_s'])
    for i, (robot, a) in enumerate(history):
        before = latest.get(robot)
        if before is not None and before['object_id'] is not None:
            assert a['object_id'] == before['object_id'] or \
                before['phase'] in ('release', 'done'), f'{robot} abandoned: {before} -> {a}'
        latest[robot] = a
        if i + 1 < len(history) and history[i + 1][1]['stamp_s'] == a['stamp_s']:
            continue
        held = [(r, x['grasp_index'], x['role']) for r, x in latest.items()
                if x['object_id'] is not None and x['phase'] not in ('release', 'done')]
        ends = [g for _, g, _ in held]
        assert len(ends) == len(set(ends)), f't = {a["stamp_s"]}: two robots on one end: {held}'
        leaders = [r for r, _, role in held if role == 'leader']
        assert len(leaders) <= 1, f't = {a["stamp_s"]}: two leaders: {held}'
    return len(history)


def test_mission_with_random_loss(lab_ok, ros_env, tmp_path):
    data, counters, _ = _run_mission(ros_env, tmp_path, loss_percent=LOSS_PERCENT,
                                     lossy_profile=True)
    # delivered; the carriers' partner watchdogs trip on late heartbeats (0.2 s simulated is
    # ~0.07 s of wall time at the ~3x rate of a fast run), their stops may push the bar into
    # an obstacle: touches are counted, not asserted (docs/network.md)
    _check_completed(data, counters, collisions=False)
    seen = _check_consistent(tmp_path)
    for robot in ROBOTS:
        c = counters[robot]
        # about LOSS_PERCENT % of what each robot received from the other was dropped
        assert c['rx_faulted'] > 1000, c
        share = 100.0 * c['rx_dropped'] / c['rx_faulted']
        assert abs(share - LOSS_PERCENT) < 3.0, (robot, c)
    print(f'assignments seen {seen}')


def test_partition_stops_the_carriers_until_it_heals(lab_ok, ros_env, tmp_path):
    window: dict = {}

    def heal(lab):
        lab.heal('robot1')
        window['heal'] = (window['t'], time.monotonic())

    def during(lab, line):
        match = PROGRESS.match(line)
        if match is None:
            return
        window['t'] = float(match.group(1))
        if 'partition' not in window and ' transport ' in line:
            lab.partition('robot1', ['robot2'])
            window['partition'] = (window['t'], time.monotonic())
            timer = threading.Timer(PARTITION_S, heal, (lab,))
            timer.daemon = True
            timer.start()

    data, counters, lines = _run_mission(ros_env, tmp_path, during=during, lossy_profile=True)
    assert 'partition' in window and 'heal' in window, (window, lines[-10:])
    _check_completed(data, counters)
    start, end = window['partition'][0], window['heal'][0]
    print(f'partition from sim {start:.1f} s to {end:.1f} s ('
          f'{window["heal"][1] - window["partition"][1]:.1f} s wall), dropped '
          f'{counters["robot1"]["rx_dropped"]} in, {counters["robot1"]["tx_dropped"]} out')
    assert counters['robot1']['rx_dropped'] > 0 and counters['robot1']['tx_dropped'] > 0
    for robot in ROBOTS:
        trips = [e['t_s'] for e in data['events']
                 if e['kind'] == 'watchdog' and e['robot'] == robot]
        # stopped by its watchdog when its partner's heartbeat was lost (the progress line
        # lags the partition by up to one line period)
        assert any(start - 1.5 <= t <= end + 1.0 for t in trips), (robot, trips, start, end)
        assert data['robots'][robot]['watchdog_trips'] >= 1
    kinds = [(e['t_s'], e['kind']) for e in data['events'] if e['object'] == 'bar1' or
             e['kind'] in ('lift', 'release')]
    released = [t for t, k in kinds if k == 'release' and start - 1.5 <= t <= end + 1.0]
    lifts = [t for t, k in kinds if k == 'lift']
    # cut off from each other, nobody carries on: no lift until the partition healed
    assert not [t for t in lifts if start + 1.0 < t <= end], (lifts, start, end)
    if released:
        # they put the bar down (the negotiation's partner time-out): lifted again after
        assert any(t > end for t in lifts), (kinds, start, end)
    print(f'partition: bar {"put down and lifted again" if released else "held"}; events '
          f'{kinds}')
    _check_consistent(tmp_path)


ECHO = """
import socket
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(('0.0.0.0', 9999))
while True:
    data, peer = s.recvfrom(100)
    s.sendto(data, peer)
"""
PROBE = """
import socket, sys, time
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.settimeout(5.0)
for _ in range(10):
    t = time.monotonic()
    s.sendto(b'x', (sys.argv[1], 9999))
    s.recvfrom(100)
    print(time.monotonic() - t)
    time.sleep(0.05)
"""


@pytest.fixture(scope='module')
def delay_ok() -> None:
    """Skip, saying why, where the lab cannot delay packets."""
    reason = netns.delay_unavailable()
    if reason is not None:
        pytest.skip(f'netns delay: {reason}')


def _round_trips(lab) -> List[float]:
    result = subprocess.run(['ip', 'netns', 'exec', lab.namespaces['a'], sys.executable, '-c',
                             PROBE, lab.addresses['b']], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    return [float(v) for v in result.stdout.split()]


@pytest.mark.timeout(120)
def test_delay_holds_each_packet_to_a_peer(lab_ok, delay_ok, ros_env):
    with netns.NetLab(['a', 'b']) as lab:
        lab.popen('b', [sys.executable, '-c', ECHO], ros_env, Path(os.devnull))
        time.sleep(1.0)
        plain = _round_trips(lab)
        lab.delay('a', TEAM_DELAY_MS, peers=['b'])
        one_way = _round_trips(lab)
        lab.delay('b', TEAM_DELAY_MS, peers=['a'])
        both = _round_trips(lab)
        held = {h: lab.undelay(h) for h in ('a', 'b')}
        after = _round_trips(lab)
    assert not lab.leftovers()
    print(f'round trips (ms): plain {1e3 * min(plain):.1f}, one way delayed '
          f'{1e3 * min(one_way):.1f}-{1e3 * max(one_way):.1f}, both '
          f'{1e3 * min(both):.1f}-{1e3 * max(both):.1f}, after {1e3 * min(after):.1f}; '
          f'held {held}')
    delay_s = TEAM_DELAY_MS / 1000.0
    # a packet is never early; the echo's own packets are not delayed on the one-way leg
    assert min(one_way) >= delay_s and min(both) >= 2 * delay_s
    assert min(after) < delay_s and min(plain) < delay_s
    assert held['a'] >= 20 and held['b'] >= 10


def test_mission_with_delayed_team_links(lab_ok, delay_ok, ros_env, tmp_path):
    data, counters, _ = _run_mission(ros_env, tmp_path, delay_ms=TEAM_DELAY_MS,
                                     lossy_profile=True, realtime=True)
    for robot in ROBOTS:
        # the team's traffic between the robots went through the delay
        assert counters[robot]['delayed'] > 1000, counters
    trips = {r: v['watchdog_trips'] for r, v in data['robots'].items()}
    print(f'delayed team links {TEAM_DELAY_MS:g} ms: trips {trips}, delayed '
          f'{ {r: counters[r]["delayed"] for r in ROBOTS} }')
    _check_completed(data, counters, collisions=False)


TALKER = """
import sys, time
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node('talker')
pub = node.create_publisher(String, 'chatter', 10)
for i in range(300):
    pub.publish(String(data=str(i)))
    time.sleep(0.1)
"""
LISTENER = """
import sys, time
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node('listener')
got = []
node.create_subscription(String, 'chatter', got.append, 10)
deadline = time.monotonic() + float(sys.argv[1])
while time.monotonic() < deadline and not got:
    rclpy.spin_once(node, timeout_sec=0.1)
print(len(got))
"""


@pytest.mark.timeout(120)
def test_static_peers_discover_where_multicast_is_dropped(lab_ok, ros_env):
    heard = {}
    for peers in ('', f'{netns.SUBNET}.1;{netns.SUBNET}.2'):
        with netns.NetLab(['a', 'b']) as lab:
            for host in ('a', 'b'):
                lab.drop_multicast(host)
            env = lab.env(ros_env)
            if peers:
                env['ROS_STATIC_PEERS'] = peers
            lab.popen('a', [sys.executable, '-c', TALKER], env, Path(os.devnull))
            result = subprocess.run(['ip', 'netns', 'exec', lab.namespaces['b'],
                                     sys.executable, '-c', LISTENER, '12'], env=env,
                                    capture_output=True, text=True, timeout=60)
            heard[peers] = int(result.stdout.strip() or 0)
        assert not lab.leftovers()
    # multicast discovery is cut off; the listed peers find each other by unicast
    assert heard[''] == 0 and heard[f'{netns.SUBNET}.1;{netns.SUBNET}.2'] > 0, heard
