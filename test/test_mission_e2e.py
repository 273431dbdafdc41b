# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The mission runner end to end over DDS, with fake simulator and agent processes.

The fakes are tiny rclpy programs started through ``--exe-dir`` exactly as the real executables
are (``<dir>/<exe> --ros-args ...``): a simulator that publishes ``/sim/world_state`` and
``/clock`` and delivers the object when the agent sends ``done``, and an agent that publishes a
known number of messages once the runner's subscriptions are matched, and that can crash or
ignore SIGINT/SIGTERM on request.
"""

import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import textwrap
import time

import jsonschema
from mcap.reader import make_reader
from omni_mm.nodes import mission
from omni_mm.resources import schema_dir
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.e2e]

SCENARIO = """name: fake_carry
seed: 1
time_limit_s: 60
world: {size_m: [10.0, 10.0], obstacles: [{circle: {center: [5.0, 5.0], radius: 0.5}}]}
robots: [{id: robot1, pose: [1.0, 1.0, 0.0]}]
objects: [{id: bar1, pose: [3.0, 3.0, 0.0], length_m: 1.6, mass_kg: 6.0, carriers: 1}]
goal: {position: [8.0, 8.0], tolerance_m: 0.5}
"""

CONFIG = """mission:
  ros__parameters:
    sigint_wait_s: 2.0
    sigterm_wait_s: 1.0
    sigkill_wait_s: 2.0
    startup_timeout_s: 40.0
    stall_timeout_s: 30.0
"""

FAKE_SIM = textwrap.dedent("""
    import json, os, sys
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String
    from omni_mm import msgs
    from omni_mm.agent import team_auth
    from omni_mm.world.params import SimulatorParams
    from omni_mm.world.world import load_checked_scenario, World

    rclpy.init(args=sys.argv)
    node = rclpy.create_node('simulator')
    node.declare_parameter('scenario', '')
    # a world state of the real shape (validated by the runner), signed with the team's key
    key = team_auth.key_from_environ()
    scenario = node.get_parameter('scenario').value
    shape = World(load_checked_scenario(scenario), SimulatorParams()).world_state()
    pid_dir = os.environ.get('FAKE_PID_DIR')
    if pid_dir:
        open(os.path.join(pid_dir, f'simulator.{os.getpid()}'), 'w').close()
    world = node.create_publisher(String, '/sim/world_state', 10)
    clock = node.create_publisher(Clock, '/clock', 10)
    state = {'t': 0.0, 'done': False}

    def on_team(msg):
        text, _ = team_auth.verify(key, 'team_message', msg.data)
        if text is not None and json.loads(text).get('kind') == 'done':
            state['done'] = True

    def tick():
        state['t'] += 0.1
        t = state['t']
        done = state['done']
        robot = dict(shape['robots'][0], pose=[1.0 + 0.1 * t, 1.0, 0.0], ee=[1.5, 1.0],
                     collisions=0, min_clearance_m=0.8, distance_m=0.1 * t,
                     grasping={'object': 'bar1', 'point': 0} if t > 1.0 else None,
                     estop=False)
        bar = dict(shape['objects'][0], pose=[3.0, 3.0, 0.0], lifted=t > 1.5, delivered=done,
                   delivery_time_s=t if done else None, internal_force_n=2.0,
                   carried_by=['robot1'] if t > 1.0 else [])
        data = dict(shape, stamp_s=t, step=int(round(t * 10)), robots=[robot], objects=[bar],
                    all_delivered=done)
        world.publish(String(data=team_auth.signed_world_state(
            key, msgs.encode('world_state', data))))
        stamp = Clock()
        stamp.clock.sec = int(t)
        clock.publish(stamp)

    node.create_subscription(String, '/team/messages', on_team, 10)
    node.create_timer(0.01, tick)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
""")

FAKE_AGENT = textwrap.dedent("""
    import json, os, signal, sys, time
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Bool, Float64MultiArray, Int32, String
    from omni_mm.agent import team_auth

    rclpy.init(args=sys.argv)
    if os.environ.get('FAKE_IGNORE_SIGNALS'):  # after rclpy.init, which installs its own
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
    node = rclpy.create_node('agent')
    pid_dir = os.environ.get('FAKE_PID_DIR')
    if pid_dir:
        open(os.path.join(pid_dir, f'agent.{os.getpid()}'), 'w').close()
    rid = node.get_namespace().strip('/')
    team = node.create_publisher(String, '/team/messages', 10)
    counter = node.create_publisher(Int32, 'fake_counter', 100)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_publisher(Bool, 'e_stop', latched).publish(Bool(data=False))
    impedance = node.create_publisher(Float64MultiArray, 'impedance', 10)
    assignment = node.create_publisher(String, 'assignment', 10)
    started = time.monotonic()
    crash_after = float(os.environ.get('FAKE_CRASH_AFTER_S', 'inf'))
    state = {'sent': False, 't': 0.0}
    key = team_auth.key_from_environ()
    node.create_subscription(Clock, '/clock', lambda m: state.__setitem__(
        't', m.clock.sec + 1e-9 * m.clock.nanosec), 10)

    def envelope(kind, seq, body):
        # stamped with the simulated time, signed with the team's key (the runner checks both)
        text = json.dumps({'version': 1, 'kind': kind, 'sender': rid, 'receiver': '*',
                           'seq': seq, 'stamp_s': state['t'], 'body': body},
                          separators=(',', ':'))
        return String(data=team_auth.sign(key, 'team_message', text))

    def tick():
        if time.monotonic() - started > crash_after:
            print('fake agent: crashing on purpose', flush=True)
            os._exit(3)
        # Wait for the subscriptions on each topic: the fake simulator's and the runner's
        # monitor on /team/messages, and its recorder when recording (FAKE_TEAM_SUBSCRIBERS
        # 3: with 2, the message went out before the recorder matched in a loaded run)
        wanted = int(os.environ.get('FAKE_TEAM_SUBSCRIBERS', '2'))
        if state['sent'] or team.get_subscription_count() < wanted or \\
                counter.get_subscription_count() < 1:
            return
        state['sent'] = True
        for i in range(25):
            counter.publish(Int32(data=i))
        impedance.publish(Float64MultiArray(data=[2.0, 20.0, 50.0]))
        assignment.publish(String(data=json.dumps({
            'version': 1, 'stamp_s': 1.0, 'robot': rid, 'object_id': 'bar1',
            'grasp_index': 0, 'grasp_point': [2.2, 3.0], 'role': 'leader', 'leader': rid,
            'partners': [], 'goal': [8.0, 8.0], 'phase': 'approach'})))
        team.publish(envelope('object_found', 1, {
            'object_id': 'bar1', 'pose': [3.0, 3.0, 0.0],
            'grasp_points': [[2.2, 3.0], [3.8, 3.0]], 'carriers': 1}))
        if not os.environ.get('FAKE_NO_DONE'):
            # seq 2 is never sent: the report counts one dropped message
            team.publish(envelope('done', 3, {'cfp_id': 'c1', 'object_id': 'bar1'}))

    node.create_timer(0.05, tick)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
""")


@pytest.fixture
def setup(tmp_path, monkeypatch):
    """Write the fakes, the scenario and a config with short shutdown waits."""
    exe = tmp_path / 'exe'
    exe.mkdir()
    for name, source in (('simulator', FAKE_SIM), ('agent', FAKE_AGENT)):
        path = exe / name
        path.write_text(f'#!{sys.executable}\n' + source)
        path.chmod(0o755)
    (tmp_path / 'scenario.yaml').write_text(SCENARIO)
    (tmp_path / 'mission.yaml').write_text(CONFIG)
    pids = tmp_path / 'pids'
    pids.mkdir()
    monkeypatch.setenv('FAKE_PID_DIR', str(pids))
    for var in ('FAKE_NO_DONE', 'FAKE_IGNORE_SIGNALS', 'FAKE_CRASH_AFTER_S',
                'FAKE_TEAM_SUBSCRIBERS'):
        monkeypatch.delenv(var, raising=False)
    return tmp_path


def _argv(folder, *extra):
    return ['--scenario', str(folder / 'scenario.yaml'), '--exe-dir', str(folder / 'exe'),
            '--config', str(folder / 'mission.yaml'), '--log-dir', str(folder / 'logs'),
            '--report', str(folder / 'report.json'), *extra]


def _schema():
    return json.loads((schema_dir() / 'mission_report.schema.json').read_text())


def _alive(pid):
    try:
        state = Path(f'/proc/{pid}/stat').read_text().split(')')[-1].split()[0]
    except OSError:
        return False
    return state != 'Z'


def test_a_mission_succeeds_and_leaves_report_recording_and_picture(setup, monkeypatch):
    monkeypatch.setenv('FAKE_TEAM_SUBSCRIBERS', '3')     # the simulator, monitor, recorder
    rc = mission.main(_argv(setup, '--record', str(setup / 'run.mcap'),
                            '--plot', str(setup / 'run.png'), '--quiet'))
    report = json.loads((setup / 'report.json').read_text())
    assert rc == 0, report['reason']
    jsonschema.validate(report, _schema())
    assert report['success'] and report['outcome'] == 'success'
    assert report['objects']['bar1']['delivered'] is True
    assert report['objects']['bar1']['carriers'] == ['robot1']
    assert report['robots']['robot1']['role'] == 'leader'
    assert report['messages'] == {'sent': 2, 'dropped': 1,
                                  'by_kind': {'done': 1, 'object_found': 1},
                                  'by_sender': {'robot1': 2}}
    assert [n['name'] for n in report['nodes']] == ['simulator', 'robot1/agent']
    assert all(not _alive(n['pid']) for n in report['nodes'])
    # The MCAP, read back with the mcap library: topics and message counts.
    with open(setup / 'run.mcap', 'rb') as stream:
        summary = make_reader(stream).get_summary()
    counts = {summary.channels[cid].topic: n
              for cid, n in summary.statistics.channel_message_counts.items()}
    assert counts['/robot1/fake_counter'] == 25
    assert counts['/team/messages'] == report['messages']['sent'] == 2
    assert counts['/robot1/e_stop'] == 1
    assert counts['/robot1/impedance'] == 1 and counts['/robot1/assignment'] == 1
    assert counts['/sim/world_state'] > 0 and counts['/clock'] > 0
    assert {t: n for t, n in report['recording']['topics'].items() if n} == counts
    types = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    assert types['/robot1/fake_counter'] == 'std_msgs/msg/Int32'
    assert (setup / 'run.png').read_bytes()[:4] == b'\x89PNG'


def test_a_crashing_node_fails_the_mission_and_is_named(setup, monkeypatch):
    # --on-node-exit fail: a node's exit ends the mission (the default respawns it)
    monkeypatch.setenv('FAKE_CRASH_AFTER_S', '1.0')
    monkeypatch.setenv('FAKE_NO_DONE', '1')
    rc = mission.main(_argv(setup, '--quiet', '--on-node-exit', 'fail'))
    report = json.loads((setup / 'report.json').read_text())
    jsonschema.validate(report, _schema())
    assert rc == 1
    assert report['outcome'] == 'node_exited' and not report['success']
    assert report['failure']['node'] == 'robot1/agent'
    assert report['failure']['exit_code'] == 3
    assert 'robot1/agent' in report['reason']
    assert any('crashing on purpose' in line for line in report['failure']['log_tail'])
    crashed = {n['name']: n['crashed'] for n in report['nodes']}
    assert crashed == {'simulator': False, 'robot1/agent': True}
    assert all(not _alive(n['pid']) for n in report['nodes'])
    [fault] = report['faults']
    assert (fault['node'], fault['action'], fault['exit'], fault['policy']) == (
        'robot1/agent', 'exit', 'exit code 3', 'fail')


def test_ctrl_c_mid_run_leaves_no_process_behind(setup, monkeypatch, ros_env):
    monkeypatch.setenv('FAKE_NO_DONE', '1')
    monkeypatch.setenv('FAKE_IGNORE_SIGNALS', '1')  # the agent needs SIGKILL
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    runner = subprocess.Popen([sys.executable, '-m', 'omni_mm.nodes.mission',
                               *_argv(setup)], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 60.0
        pids = []
        while time.monotonic() < deadline and len(pids) < 2:
            pids = [int(p.name.split('.')[1]) for p in (setup / 'pids').iterdir()]
            time.sleep(0.05)
        assert len(pids) == 2, 'the fakes did not start'
        assert all(_alive(pid) for pid in pids)
        signalled = time.time()
        runner.send_signal(signal.SIGINT)
        out, _ = runner.communicate(timeout=60.0)
    finally:
        if runner.poll() is None:
            runner.kill()
            runner.wait()
    assert runner.returncode == 1, out
    assert not [pid for pid in pids if _alive(pid)], 'a child outlived the runner'
    report = json.loads((setup / 'report.json').read_text())
    jsonschema.validate(report, _schema())
    assert report['outcome'] == 'interrupted' and 'SIGINT' in report['reason']
    agent = next(n for n in report['nodes'] if n['name'] == 'robot1/agent')
    assert agent['signals'] == ['SIGINT', 'SIGTERM', 'SIGKILL']
    assert agent['exit_code'] == -9
    assert report['removed_shm_files'], 'the SIGKILLed agent left shared memory behind'
    # removed, so none of them still dates from before the run's end. A participant still
    # sending to the dead agent's port (its lease has not run out) opens the port again and so
    # creates its file anew: that one is younger than the signal, and not the agent's leak
    # (seen with missions of other domains running on the host)
    left = [f for f in report['removed_shm_files'] if (Path('/dev/shm') / f).exists()
            and (Path('/dev/shm') / f).stat().st_ctime < signalled]
    assert not left, left


def _installed(*names):
    try:
        folder = mission._executable_dir(None)
    except mission.UsageError:
        return False
    return all(mission._available(str(folder / n)) for n in names)


@pytest.mark.skipif(not _installed('simulator'), reason='simulator not installed')
def test_the_real_simulator_alone_runs_to_its_time_limit_and_is_recorded(tmp_path):
    report_path, mcap_path = tmp_path / 'sim.json', tmp_path / 'sim.mcap'
    rc = mission.main(['--scenario', 'carry_bar_2robots', '--nodes', 'none', '--time-limit',
                       '3', '--report', str(report_path), '--record', str(mcap_path),
                       '--log-dir', str(tmp_path / 'logs'), '--quiet'])
    report = json.loads(report_path.read_text())
    jsonschema.validate(report, _schema())
    assert rc == 1 and report['outcome'] == 'time_limit', report['reason']
    assert report['sim_time_s'] >= 3.0 and set(report['robots']) == {'robot1', 'robot2'}
    assert report['objects']['bar1']['carriers_required'] == 2
    with open(mcap_path, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    counts = {summary.channels[cid].topic: n
              for cid, n in summary.statistics.channel_message_counts.items()}
    for topic in ('/clock', '/sim/world_state', '/sim/markers', '/robot1/odom',
                  '/robot2/joint_states', '/robot1/sonar'):
        assert counts.get(topic, 0) > 0, topic
    assert {t: n for t, n in report['recording']['topics'].items() if n} == counts
    # the simulator is held paused until the runner hears every topic it publishes, so the
    # report and the recording have the run from its first step: world states at 10 Hz
    # (config/simulator.yaml), a /clock per step
    assert report['world_states'] >= 10.0 * report['sim_time_s'] - 1
    assert counts['/sim/world_state'] >= 10.0 * report['sim_time_s'] - 1
    # (a /clock per 0.02 s step, 5 per world state; a loaded suite run once recorded 238 for
    # 48 world states: 2 % slack for the recorder, not for a missing stream)
    assert counts['/clock'] >= 0.98 * 5 * counts['/sim/world_state']


@pytest.mark.skipif(not _installed('simulator', 'agent'), reason='agent not installed')
def test_the_real_simulator_and_agents_run_composed(tmp_path):
    report_path = tmp_path / 'run.json'
    rc = mission.main(['--scenario', 'carry_bar_2robots', '--time-limit', '2', '--report',
                       str(report_path), '--log-dir', str(tmp_path / 'logs'), '--quiet'])
    report = json.loads(report_path.read_text())
    jsonschema.validate(report, _schema())
    assert rc == 1 and report['outcome'] == 'time_limit', report['reason']
    assert [n['name'] for n in report['nodes']] == ['simulator', 'robot1/agent', 'robot2/agent']
    assert not any(n['crashed'] for n in report['nodes'])
    assert all(not _alive(n['pid']) for n in report['nodes'])
    assert sum(r['distance_m'] for r in report['robots'].values()) > 0.0  # the agents drive


# ------------------------------------------------------------- runs that end badly, nothing lost

def _start_runner(setup, *extra):
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    return subprocess.Popen([sys.executable, '-m', 'omni_mm.nodes.mission', *_argv(setup),
                             *extra], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def _fake_pids(setup, count, timeout_s=40.0):
    deadline = time.monotonic() + timeout_s
    while True:
        pids = {p.name.split('.')[0]: int(p.name.split('.')[1])
                for p in (setup / 'pids').iterdir()}
        if len(pids) >= count or time.monotonic() >= deadline:
            break
        time.sleep(0.05)
    assert len(pids) == count or not timeout_s, f'the fakes did not start: {pids}'
    return pids


def _shm_of(pids):
    from omni_mm.mission.supervisor import owned_shm_files
    return {name for pid in pids for name in owned_shm_files(pid)}


def _wait_gone(pids, timeout_s):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and any(_alive(pid) for pid in pids):
        time.sleep(0.05)
    return [pid for pid in pids if _alive(pid)]


def _watcher_pids():
    found = []
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit():
            try:
                cmdline = (entry / 'cmdline').read_bytes()
            except OSError:
                continue
            if b'omni_mm.mission.watcher' in cmdline:
                found.append(int(entry.name))
    return found


def test_a_sigkilled_runner_leaves_no_process_shared_memory_or_half_recording(
        setup, monkeypatch):
    monkeypatch.setenv('FAKE_NO_DONE', '1')
    monkeypatch.setenv('FAKE_IGNORE_SIGNALS', '1')  # the agent needs SIGKILL from the watcher
    watchers_before = set(_watcher_pids())
    runner = _start_runner(setup, '--record', str(setup / 'run.mcap'), '--time-limit', '600')
    try:
        pids = _fake_pids(setup, 2)
        time.sleep(1.0)   # the participants have created their shared memory
        owned = _shm_of(pids.values())
        watchers = set(_watcher_pids()) - watchers_before
        assert len(watchers) == 1, watchers
        assert [p.name for p in setup.iterdir() if p.name.startswith('.run.mcap.')]
        killed = time.time()
        runner.kill()
        runner.wait(timeout=10.0)
        # SIGTERM from the kernel (parent death) at once, SIGKILL from the watcher after
        # sigterm_wait_s (1 s in this config)
        left = _wait_gone(list(pids.values()) + list(watchers), 10.0)
        assert not left, f'outlived the runner: {left}'
    finally:
        if runner.poll() is None:
            runner.kill()
            runner.wait()
        for pid in _fake_pids(setup, 2, 0.0).values():
            if _alive(pid):
                os.killpg(pid, signal.SIGKILL)
    assert owned, 'the fakes held no shared memory: nothing was checked'
    # a file still there was made anew after the kill by a participant of another run (see
    # test_ctrl_c_mid_run_leaves_no_process_behind), never the children's own
    stale = [f for f in owned if (Path('/dev/shm') / f).exists()
             and (Path('/dev/shm') / f).stat().st_ctime < killed]
    assert not stale, stale
    assert not (setup / 'run.mcap').exists(), 'half a recording'
    assert not [p.name for p in setup.iterdir() if p.name.startswith('.run.mcap.')]
    assert not (setup / 'report.json').exists()


@pytest.mark.parametrize('how', ['SIGTERM to the runner', 'simulator killed'])
def test_a_run_ended_abnormally_still_writes_its_report(setup, monkeypatch, how):
    monkeypatch.setenv('FAKE_NO_DONE', '1')
    (setup / 'mission.yaml').write_text(CONFIG + '    shm_scan_period_s: 0.2\n')
    runner = _start_runner(setup, '--record', str(setup / 'run.mcap'))
    try:
        pids = _fake_pids(setup, 2)
        time.sleep(1.0)
        killed = time.time()
        if how == 'simulator killed':
            os.kill(pids['simulator'], signal.SIGKILL)
        else:
            runner.send_signal(signal.SIGTERM)
        out, _ = runner.communicate(timeout=30.0)
    finally:
        if runner.poll() is None:
            runner.kill()
            runner.wait()
    assert runner.returncode == 1, out
    assert 'Traceback' not in out, out
    assert not [pid for pid in pids.values() if _alive(pid)]
    report = json.loads((setup / 'report.json').read_text())
    jsonschema.validate(report, _schema())
    if how == 'simulator killed':
        assert report['outcome'] == 'node_exited', report['reason']
        assert report['failure']['node'] == 'simulator'
        assert report['failure']['exit_code'] == -signal.SIGKILL
        # its shared memory, noted every 0.2 s while it ran, is removed (see above for files
        # made anew after the kill)
        assert report['removed_shm_files'], 'the killed simulator left shared memory behind'
        assert not [f for f in report['removed_shm_files'] if (Path('/dev/shm') / f).exists()
                    and (Path('/dev/shm') / f).stat().st_ctime < killed]
    else:
        assert report['outcome'] == 'interrupted'
        assert report['reason'] == 'interrupted by SIGTERM'
    with open(setup / 'run.mcap', 'rb') as stream:   # the recording is complete: its summary
        summary = make_reader(stream).get_summary()   # and index are at its end (messages,
    assert summary is not None and summary.statistics is not None   # if discovered in time)
    assert summary.statistics.message_count == sum(report['recording']['topics'].values())
    assert not [p.name for p in setup.iterdir() if p.name.endswith('.tmp')]


@pytest.mark.parametrize('delay_s', [0.4, 0.8, 1.6])
def test_an_early_ctrl_c_ends_cleanly_with_a_report(setup, delay_s):
    watchers_before = set(_watcher_pids())
    runner = _start_runner(setup)
    try:
        time.sleep(delay_s)
        runner.send_signal(signal.SIGINT)
        out, _ = runner.communicate(timeout=30.0)
    finally:
        if runner.poll() is None:
            runner.kill()
            runner.wait()
    assert runner.returncode == 1, out
    assert 'Traceback' not in out and 'KeyboardInterrupt' not in out, out
    report = json.loads((setup / 'report.json').read_text())
    jsonschema.validate(report, _schema())
    assert report['outcome'] == 'interrupted', report['reason']
    assert report['reason'].startswith('interrupted by SIGINT')
    if not report['nodes']:
        assert report['reason'].endswith('before any process started')
    assert not [n['pid'] for n in report['nodes'] if _alive(n['pid'])]
    assert not (set(_watcher_pids()) - watchers_before)
