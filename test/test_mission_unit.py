# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Mission runner, without ROS: bad input, trace and verdict, report schema, picture, MCAP."""

import json
from pathlib import Path
import sys

import jsonschema
from mcap.reader import make_reader
from omni_mm import msgs
from omni_mm.mission import config as mission_config
from omni_mm.mission.plot import draw
from omni_mm.mission.progress import Progress, status_text
from omni_mm.mission.recorder import McapRecorder, message_definition
from omni_mm.mission.report import build_report, default_criterion, MissionTrace, ScenarioFacts
from omni_mm.nodes import mission
from omni_mm.params import to_mapping
from omni_mm.resources import config_path, schema_dir
import pytest

SCENARIO = """name: tiny
seed: 3
time_limit_s: 20
world: {size_m: [10.0, 10.0], obstacles: [{circle: {center: [5.0, 5.0], radius: 0.5}}]}
robots: [{id: robot1, pose: [1.0, 1.0, 0.0]}]
objects: [{id: bar1, pose: [3.0, 3.0, 0.0], length_m: 1.6, mass_kg: 6.0, carriers: 1}]
goal: {position: [8.0, 8.0], tolerance_m: 0.5}
"""


def _schema():
    return json.loads((schema_dir() / 'mission_report.schema.json').read_text())


def _facts(criterion='all_delivered', objects=(('bar1', 1),)):
    return ScenarioFacts(name='tiny', source='tiny.yaml', seed=3, time_limit_s=20.0,
                         robots=('robot1', 'robot2'), objects=tuple(objects), goal=(8.0, 8.0),
                         goal_tolerance_m=0.5, criterion=criterion, world_size_m=(10.0, 10.0),
                         obstacles=({'id': 'pillar', 'kind': 'circle', 'center': [5.0, 5.0],
                                     'radius': 0.5,
                                     'size': [0.0, 0.0], 'yaw': 0.0},),
                         object_poses=((3.0, 3.0, 0.0),)[:len(objects)],
                         object_lengths_m=(1.6,)[:len(objects)])


def _world_state(t, *, delivered=False, grasp=None, collisions=0, estop=False, pose1=None,
                 force=1.5):
    x = 1.0 + 0.3 * t
    return {
        'version': 1, 'stamp_s': t, 'step': int(t / 0.02),
        'robots': [
            {'id': 'robot1', 'pose': list(pose1 or [x, 1.0, 0.0]), 'ee': [x + 0.5, 1.0],
             'collisions': collisions, 'min_clearance_m': 0.7, 'distance_m': 0.3 * t,
             'grasping': {'object': 'bar1', 'point': 0} if grasp else None, 'estop': estop},
            {'id': 'robot2', 'pose': [1.0, 3.0, 0.0], 'ee': [1.5, 3.0], 'collisions': 0,
             'min_clearance_m': None, 'distance_m': 0.0, 'grasping': None, 'estop': False}],
        'objects': [{'id': 'bar1', 'pose': [3.0 + 0.1 * t, 3.0, 0.0], 'carriers': 1,
                     'lifted': bool(grasp), 'delivered': delivered,
                     'delivery_time_s': t if delivered else None, 'internal_force_n': force,
                     'grasp_points': [[2.2, 3.0], [3.8, 3.0]], 'holders': [None, None],
                     'carried_by': ['robot1'] if grasp else []}]}


@pytest.fixture
def scenario_file(tmp_path):
    path = tmp_path / 'tiny.yaml'
    path.write_text(SCENARIO)
    return path


@pytest.fixture
def fake_exe_dir(tmp_path):
    folder = tmp_path / 'exe'
    folder.mkdir()
    marker = tmp_path / 'started'
    for name in ('simulator', 'agent'):
        exe = folder / name
        exe.write_text(f'#!{sys.executable}\nopen({str(marker)!r}, "a").write("{name}")\n')
        exe.chmod(0o755)
    return folder


BAD_INPUT = [
    ('no scenario', [], 'the following arguments are required: --scenario'),
    ('unknown option', ['--scenario', '{scn}', '--bogus'], 'unrecognized arguments: --bogus'),
    ('missing file', ['--scenario', '{tmp}/nope.yaml'], 'no such file'),
    ('invalid scenario', ['--scenario', '{bad}'], 'robots'),
    ('invalid yaml', ['--scenario', '{broken}'], 'invalid YAML'),
    ('report folder impossible', ['--scenario', '{scn}', '--report', '/proc/no/r.json'],
     'cannot create folder /proc/no'),
    ('report is a folder', ['--scenario', '{scn}', '--report', '{tmp}'], 'expected a file'),
    ('plot suffix', ['--scenario', '{scn}', '--plot', '{tmp}/p.txt'], '.png'),
    ('record suffix', ['--scenario', '{scn}', '--record', '{tmp}/r.bag'], '.mcap'),
    ('unwritable report', ['--scenario', '{scn}', '--report', '/proc/r.json'], 'not writable'),
    ('negative time limit', ['--scenario', '{scn}', '--time-limit', '-1'], 'positive'),
    ('seed not a number', ['--scenario', '{scn}', '--seed', 'abc'], 'integer'),
    ('domain out of range', ['--scenario', '{scn}', '--domain-id', '999'], 'out of range'),
    ('both layouts', ['--scenario', '{scn}', '--processes', '--composed'], 'not allowed'),
    ('unknown node', ['--scenario', '{scn}', '--nodes', 'nonesuch'], "'nonesuch' not found"),
    ('bad config', ['--scenario', '{scn}', '--config', '{badcfg}'], 'sigint_wait_s'),
    ('sim param typo', ['--scenario', '{scn}', '--sim-param', 'stepp_s:=0.1'],
     '--sim-param stepp_s: unknown parameter'),
    ('sim param value', ['--scenario', '{scn}', '--sim-param', 'step_s:=-1'],
     '--sim-param step_s: -1.0 is out of range'),
    ('sim param form', ['--scenario', '{scn}', '--sim-param', 'step_s'], 'expected NAME:=VALUE'),
]


@pytest.mark.parametrize('case, argv, expected', BAD_INPUT, ids=[c[0] for c in BAD_INPUT])
def test_bad_input_is_one_error_line_exit_2_and_starts_nothing(
        case, argv, expected, tmp_path, scenario_file, fake_exe_dir, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text(SCENARIO.replace('robots:', 'robbots:'))
    broken = tmp_path / 'broken.yaml'
    broken.write_text('name: [unclosed\n')
    badcfg = tmp_path / 'mission.yaml'
    badcfg.write_text('mission:\n  ros__parameters:\n    sigint_wait_s: -1.0\n')
    values = {'scn': scenario_file, 'tmp': tmp_path, 'bad': bad, 'broken': broken,
              'badcfg': badcfg}
    args = [a.format(**values) for a in argv] + ['--exe-dir', str(fake_exe_dir)]
    rc = mission.main(args)
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc == 2
    assert len(lines) == 1 and lines[0].startswith('error: '), err
    assert expected in lines[0], lines[0]
    assert not (tmp_path / 'started').exists(), 'a process was started on bad input'


def test_an_unknown_executor_is_bad_input_before_anything_starts(
        tmp_path, scenario_file, fake_exe_dir, capsys, monkeypatch):
    monkeypatch.setenv('OMNI_MM_EXECUTOR', 'multi')
    rc = mission.main(['--scenario', str(scenario_file), '--exe-dir', str(fake_exe_dir)])
    lines = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert lines == ["error: OMNI_MM_EXECUTOR='multi': expected one of events, single"]
    assert not (tmp_path / 'started').exists(), 'a process was started on bad input'


def test_a_valid_command_line_plans_the_processes(scenario_file, fake_exe_dir, tmp_path):
    opts = mission.make_parser().parse_args(
        ['--scenario', str(scenario_file), '--exe-dir', str(fake_exe_dir), '--seed', '7',
         '--domain-id', '42', '--realtime'])
    plan = mission.Plan(opts)
    specs = plan.children(tmp_path)
    assert [s.name for s in specs] == ['simulator', 'robot1/agent']
    # the agent learns its mission from a parameter file, not from the scenario
    told = specs[1].argv[specs[1].argv.index(str(tmp_path / 'params' / 'robot1.yaml')) - 1:]
    assert told[0] == '--params-file' and Path(told[1]).is_file()
    assert not any(a.startswith('scenario:=') for a in specs[1].argv)
    assert '-p' in specs[0].argv and 'real_time_factor:=1.0' in specs[0].argv
    assert 'lockstep:=true' in specs[0].argv and 'seed:=7' in specs[0].argv
    assert 'start_paused:=true' in specs[0].argv      # held until the runner hears it
    assert '__ns:=/robot1' in specs[1].argv and 'use_sim_time:=true' in specs[1].argv
    assert specs[1].env['ROS_DOMAIN_ID'] == '42'
    assert specs[1].env['ROS_AUTOMATIC_DISCOVERY_RANGE']
    alone = mission.Plan(mission.make_parser().parse_args(
        ['--scenario', str(scenario_file), '--exe-dir', str(fake_exe_dir), '--nodes', 'none']))
    assert [s.name for s in alone.children(Path('/tmp'))] == ['simulator']
    assert 'lockstep:=false' in alone.children(Path('/tmp'))[0].argv
    # --realtime keeps the simulator's fine poll (pacing); fast lockstep polls slowly
    assert not any(a.startswith('poll_period_s:=') for a in specs[0].argv)
    fast = mission.Plan(mission.make_parser().parse_args(
        ['--scenario', str(scenario_file), '--exe-dir', str(fake_exe_dir)]))
    sim_argv = fast.children(Path('/tmp'))[0].argv
    assert 'real_time_factor:=0.0' in sim_argv
    assert f'poll_period_s:={fast.params.fast_poll_period_s}' in sim_argv


def test_remote_robots_start_only_the_simulator_and_lockstep_counts_them(fake_exe_dir, tmp_path,
                                                                         monkeypatch):
    monkeypatch.delenv('ROS_AUTOMATIC_DISCOVERY_RANGE', raising=False)
    for extra, per_robot in (([], 1), (['--nodes', 'agent,agent,agent'], 3)):
        plan = mission.Plan(mission.make_parser().parse_args(
            ['--scenario', 'carry_bar_2robots', '--exe-dir', str(fake_exe_dir),
             '--remote-robots', *extra]))
        specs = plan.children(tmp_path)
        assert [s.name for s in specs] == ['simulator']
        argv = specs[0].argv
        assert 'lockstep:=true' in argv, argv
        assert f'lockstep_participants:={2 * per_robot}' in argv, argv
        assert specs[0].env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'
    local = mission.Plan(mission.make_parser().parse_args(
        ['--scenario', 'carry_bar_2robots', '--exe-dir', str(fake_exe_dir)]))
    assert local.env()['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert [s.name for s in local.children(tmp_path)] == ['simulator', 'robot1/agent',
                                                          'robot2/agent']


def test_mission_yaml_validates_and_mirrors_the_dataclass():
    params = mission_config.load(config_path('mission.yaml'))
    assert params == mission_config.MissionParams()
    import yaml
    keys = set(yaml.safe_load(config_path('mission.yaml').read_text())
               ['mission']['ros__parameters'])
    assert keys == set(to_mapping(params))


@pytest.mark.parametrize('carriers, robots, expected', [
    ([], 1, 'goal_reached'), ([2], 2, 'all_delivered'), ([1, 3], 3, 'all_delivered'),
    ([2], 1, 'object_reached')])
def test_the_success_criterion_comes_from_the_scenario(carriers, robots, expected):
    assert default_criterion(carriers, robots) == expected


def test_trace_follows_a_mission_to_success_and_the_report_validates(tmp_path):
    trace = MissionTrace(_facts(), trace_period_s=0.1)
    assert trace.phase() == 'starting' and trace.verdict(20.0) is None
    for k in range(10):
        trace.world_state(_world_state(0.1 * k))
    assert trace.phase() == 'search'
    trace.team_message({'kind': 'object_found', 'sender': 'robot1', 'receiver': '*', 'seq': 1,
                        'stamp_s': 1.0, 'body': {'object_id': 'bar1'}})
    assert trace.phase() == 'negotiate'
    trace.assignment('robot1', {'role': 'leader', 'object_id': 'bar1'})
    trace.team_message({'kind': 'accept', 'sender': 'robot1', 'receiver': 'robot1', 'seq': 4,
                        'stamp_s': 1.1, 'body': {'object_id': 'bar1'}})
    assert trace.objects['bar1'].negotiated_s == pytest.approx(1.1)
    trace.world_state(_world_state(2.0, grasp=True))
    assert trace.phase() == 'transport'
    trace.impedance('robot1', [2.0, 20.0, 50.0])
    trace.e_stop('robot1', True)
    trace.e_stop('robot1', True)
    trace.e_stop('robot1', False)
    trace.assignment('robot1', {'role': 'follower', 'object_id': 'bar1'})
    assert trace.verdict(20.0) is None
    trace.world_state(_world_state(5.0, grasp=True, delivered=True))
    outcome, reason = trace.verdict(20.0)
    assert outcome == 'success' and 'delivered' in reason
    report = build_report(trace, outcome=outcome, reason=reason, wall_time_s=2.5,
                          time_limit_s=20.0)
    jsonschema.validate(report, _schema())
    assert report['success'] is True
    assert report['objects']['bar1'] == {
        'delivered': True, 'delivery_time_s': 5.0, 'carriers': ['robot1'],
        'carriers_required': 1, 'found_s': 1.0, 'negotiated_s': 1.1,
        'max_internal_force_n': 1.5, 'max_internal_force_s': 0.0, 'role_switches': 0,
        'collisions': 0}
    assert report['robots']['robot1']['role'] == 'follower'
    assert report['robots']['robot1']['distance_m'] == pytest.approx(1.5)
    assert report['messages']['sent'] == 2 and report['messages']['dropped'] == 2
    assert report['watchdog_trips'] == 1
    kinds = [e['kind'] for e in report['events']]
    for kind in ('found', 'negotiated', 'grasp', 'lift', 'role_switch', 'watchdog', 'delivery'):
        assert kind in kinds
    assert [e['t_s'] for e in report['events']] == sorted(e['t_s'] for e in report['events'])
    png = draw(trace, report, tmp_path / 'm.png')
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size > 20000


def test_the_report_says_when_a_lockstep_round_timed_out_and_for_whom():
    trace = MissionTrace(_facts(), trace_period_s=0.1)
    for t, timeouts in ((0.1, 0), (0.2, 0), (0.3, 1), (0.4, 1), (0.5, 3)):
        ws = _world_state(t)
        ws['robots'][0].update(lockstep_timeouts=timeouts, commands_rejected=0)
        trace.world_state(ws)
    report = build_report(trace, outcome='time_limit', reason='time limit', wall_time_s=1.0,
                          time_limit_s=0.5)
    jsonschema.validate(report, _schema())
    assert report['robots']['robot1']['lockstep_timeouts'] == 3
    assert report['robots']['robot1']['commands_rejected'] == 0
    assert 'lockstep_timeouts' not in report['robots']['robot2']    # not told: not guessed
    events = [e for e in report['events'] if e['kind'] == 'lockstep_timeout']
    assert [(e['t_s'], e['robot']) for e in events] == [(0.3, 'robot1'), (0.5, 'robot1')]
    assert '3 in all' in events[-1]['text']


def test_a_role_switch_sent_several_times_is_one_switch_in_the_report():
    # the negotiation repeats each role_switch (3 copies by default): one event and one switch;
    # the lead handed back is a second switch, and its copies count once too
    trace = MissionTrace(_facts(), trace_period_s=0.1)
    seq = iter(range(100))

    def switch(t, old, new):
        trace.team_message({'kind': 'role_switch', 'sender': old, 'receiver': '*',
                            'seq': next(seq), 'stamp_s': t,
                            'body': {'object_id': 'bar1', 'old_leader': old,
                                     'new_leader': new, 'reason': 'blocked'}})

    for t in (10.0, 10.5, 11.0):
        switch(t, 'robot1', 'robot2')
    for t in (20.0, 20.5, 21.0):
        switch(t, 'robot2', 'robot1')
    report = build_report(trace, outcome='time_limit', reason='-', wall_time_s=1.0,
                          time_limit_s=30.0)
    jsonschema.validate(report, _schema())
    assert report['objects']['bar1']['role_switches'] == 2
    switches = [e for e in report['events'] if e['kind'] == 'role_switch']
    assert [e['t_s'] for e in switches] == [10.0, 20.0]
    assert report['messages']['by_kind']['role_switch'] == 6     # every copy was sent


def test_the_report_says_when_each_object_felt_its_peak_internal_force():
    trace = MissionTrace(_facts(), trace_period_s=0.1)
    for t, force in ((1.0, 2.0), (2.0, 40.0), (3.0, 39.0), (4.0, 10.0), (5.0, float('nan'))):
        trace.world_state(_world_state(t, grasp=True, force=force))
    obj = build_report(trace, outcome='time_limit', reason='-', wall_time_s=1.0,
                       time_limit_s=5.0)['objects']['bar1']
    assert obj['max_internal_force_n'] == 40.0 and obj['max_internal_force_s'] == 2.0


def test_obstacles_of_scripted_events_are_recorded_and_drawn(tmp_path):
    trace = MissionTrace(_facts())
    pillar = {'id': 'pillar', 'kind': 'circle', 'center': [5.0, 5.0], 'radius': 0.5,
              'size': [0.0, 0.0], 'yaw': 0.0}
    door = {'id': 'door', 'kind': 'box', 'center': [6.0, 2.0], 'radius': 0.0,
            'size': [0.3, 3.0], 'yaw': 0.5}
    for k, obstacles in enumerate(([pillar], [pillar, door], [pillar, door], [pillar])):
        trace.world_state(dict(_world_state(1.0 + k), obstacles=obstacles))
    assert list(trace.scripted_obstacles) == ['door']
    assert trace.scripted_obstacles['door']['gone'] is True
    texts = [(e['t_s'], e['text']) for e in trace.events if e['kind'] == 'obstacle']
    assert texts == [(2.0, 'obstacle door appeared'), (4.0, 'obstacle door removed')]
    report = build_report(trace, outcome='time_limit', reason='x', wall_time_s=1.0,
                          time_limit_s=20.0)
    jsonschema.validate(report, _schema())
    png = draw(trace, report, tmp_path / 'm.png')
    assert png.stat().st_size > 20000


@pytest.mark.parametrize('policy, collisions, t, expected', [
    ('record', 1, 5.0, None), ('fail', 1, 5.0, 'collision'), ('record', 0, 20.0, 'time_limit'),
    ('fail', 0, 5.0, None)])
def test_verdicts_of_failure(policy, collisions, t, expected):
    trace = MissionTrace(_facts())
    trace.world_state(_world_state(t, collisions=collisions))
    verdict = trace.verdict(20.0, policy)
    assert (verdict[0] if verdict else None) == expected


def test_a_collision_event_names_what_was_touched():
    trace = MissionTrace(_facts())
    ws = _world_state(3.0, collisions=1)
    ws['robots'][0]['touching'] = ['obstacle:pillar']
    trace.world_state(ws)
    texts = [e['text'] for e in trace.events if e['kind'] == 'collision']
    assert texts == ['robot1 collided with obstacle:pillar (1 in all)']


def test_a_carried_objects_touches_are_events_counted_in_the_report_and_fail_by_policy():
    trace = MissionTrace(_facts())
    for t, n, touching in ((1.0, 0, []), (2.0, 1, ['obstacle:pen_left']),
                           (3.0, 1, ['obstacle:pen_left']), (4.0, 2, ['wall:top'])):
        ws = _world_state(t, grasp=True)
        ws['objects'][0].update(collisions=n, touching=touching)
        trace.world_state(ws)
    events = [(e['t_s'], e['object'], e['text']) for e in trace.events
              if e['kind'] == 'collision']
    assert events == [(2.0, 'bar1', 'bar1 (carried) touched obstacle:pen_left (1 in all)'),
                      (4.0, 'bar1', 'bar1 (carried) touched wall:top (2 in all)')]
    report = build_report(trace, outcome='time_limit', reason='-', wall_time_s=1.0,
                          time_limit_s=20.0)
    jsonschema.validate(report, _schema())
    assert report['objects']['bar1']['collisions'] == 2
    assert all(r['collisions'] == 0 for r in report['robots'].values())
    assert trace.verdict(20.0, 'fail')[0] == 'collision'     # the object's touch fails it too
    assert trace.verdict(20.0, 'record') is None              # recorded only (t = 4 s)


def test_goal_and_object_reached_criteria():
    trace = MissionTrace(_facts('goal_reached', objects=()))
    trace.world_state(_world_state(1.0))
    assert not trace.criterion_met()
    ws = _world_state(1.0, pose1=[8.2, 8.1, 0.0])
    ws['robots'][1]['pose'] = [7.8, 7.9, 0.0]
    trace.world_state(ws)
    assert trace.criterion_met()
    reach = MissionTrace(_facts('object_reached'), reach_tolerance_m=0.2)
    reach.world_state(_world_state(1.0))
    assert not reach.criterion_met()
    ws = _world_state(1.0)
    ws['robots'][0]['ee'] = [2.3, 3.05]
    reach.world_state(ws)
    assert reach.criterion_met()


def test_progress_writes_plain_lines_when_not_a_tty(tmp_path):
    out = (tmp_path / 'log.txt').open('w')
    progress = Progress(100.0, stream=out, tty=False, log_period_s=5.0)
    status = status_text('search', 0, 1, {'robot2': 'none', 'robot1': 'leader'})
    assert status == 'search | delivered 0/1 | robot1:leader robot2:none'
    progress.update(0.0, 0.0, status)
    progress.update(1.0, 3.0, status)        # throttled
    progress.update(2.0, 4.0, 'carry | delivered 0/1')  # phase changed: shown
    progress.update(7.5, 9.0, 'carry | delivered 0/1')
    progress.close()
    out.close()
    lines = (tmp_path / 'log.txt').read_text().splitlines()
    assert len(lines) == 3 and lines[0].startswith('[mission] t =')
    quiet = Progress(10.0, stream=sys.stderr, enabled=False, tty=False)
    quiet.update(0.0, 0.0, 'x')
    assert quiet.lines == 0


def test_message_definition_includes_dependencies():
    from omni_mm.nodes.mission_monitor import share_dirs
    text = message_definition('nav_msgs/msg/Odometry', share_dirs())
    for dep in ('std_msgs/Header', 'geometry_msgs/PoseWithCovariance', 'geometry_msgs/Point',
                'builtin_interfaces/Time', 'geometry_msgs/Vector3'):
        assert f'MSG: {dep}\n' in text
    assert text.count('MSG: geometry_msgs/Point\n') == 1


def test_mcap_written_from_cdr_reads_back_with_mcap_ros2(tmp_path):
    from mcap_ros2.reader import read_ros2_messages
    from nav_msgs.msg import Odometry
    from omni_mm.nodes.mission_monitor import share_dirs
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String
    path = tmp_path / 'r.mcap'
    recorder = McapRecorder(path, share_dirs())
    recorder.add_topic('/robot1/odom', 'nav_msgs/msg/Odometry')
    recorder.add_topic('/chatter', 'std_msgs/msg/String')
    for k in range(5):
        odom = Odometry()
        odom.header.frame_id = 'map'
        odom.pose.pose.position.x = float(k)
        recorder.write('/robot1/odom', serialize_message(odom), 1000 + k)
    recorder.write('/chatter', serialize_message(String(data='hi')), 2000)
    assert recorder.close() == {'/robot1/odom': 5, '/chatter': 1}
    with open(path, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    assert summary.statistics.message_count == 6
    assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
    assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
    xs = [m.ros_msg.pose.pose.position.x for m in read_ros2_messages(path, ['/robot1/odom'])]
    assert xs == [0.0, 1.0, 2.0, 3.0, 4.0]


def _recorded_run(path, params, poses, objects=(), team=None, claimed=frozenset(),
                  garbage=()):
    """
    Record a BehaviourMachine's run as action_selection would publish it (perception in).

    ``team``: a team message text recorded before each tick (its robot knows ``claimed``), or
    None: no ``/team/messages`` in the recording.
    """
    from omni_mm.agent.behaviour import BehaviourMachine
    from omni_mm.agent.perception import PerceptionSnapshot
    from omni_mm.nodes.mission_monitor import share_dirs
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String
    recorder = McapRecorder(path, share_dirs())
    topics = ('/robot1/perception', '/robot1/behaviour_state') + (
        ('/team/messages',) if team is not None else ())
    for topic in topics:
        recorder.add_topic(topic, 'std_msgs/msg/String')
    machine = BehaviourMachine(params, 'robot1')
    machine.claimed = frozenset(claimed)
    for k, pose in enumerate(poses):
        t = 0.05 * k
        if team is not None:
            recorder.write('/team/messages', serialize_message(String(data=team)), 3 * k)
        percept = PerceptionSnapshot(
            stamp_s=t, robot='robot1', ok=True, stale=(),
            ages={'odom': 0.0, 'joint_states': 0.0, 'sonar': 0.0, 'detections': 0.0},
            pose=pose, twist=(0.0, 0.0, 0.0), q_arm=(0.0, 0.0), qd_arm=(0.0, 0.0),
            ee=(pose[0] + 0.6, pose[1]), f_obs=(0.0, 0.0), closest_range_m=None,
            closest_bearing_rad=None, sector_ranges=(float('inf'),) * 8, free_range_m=1.2,
            objects=tuple(objects))
        text = msgs.encode('perception', percept.to_payload())
        recorder.write('/robot1/perception', serialize_message(String(data=text)), 3 * k + 1)
        state = machine.step(t, percept, None).state
        recorder.write('/robot1/behaviour_state',
                       serialize_message(String(data=json.dumps(state))), 3 * k + 2)
        for topic in topics:
            for text in garbage:     # what the nodes drop, between the good messages
                recorder.write(topic, serialize_message(String(data=text)), 3 * k + 2)
    recorder.close()


def test_a_recorded_robot_replays_to_its_own_decisions_and_a_change_shows_where_it_acts(
        tmp_path, capsys):
    from omni_mm.mission import replay
    path = tmp_path / 'run.mcap'
    params = replay.replay_params('single_avoid_one_obstacle')
    # straight from (1, 5) onto the goal (9, 3) in 7.5 s, then still
    poses = [(1.0 + 8.0 * min(1.0, k / 150), 5.0 - 2.0 * min(1.0, k / 150), 0.0)
             for k in range(200)]
    _recorded_run(path, params, poses)
    same = replay.replay(path, 'robot1', params)
    assert same.ticks == 200 and same.compared == 200 and same.differences == []
    # a wider goal tolerance: 'target reached' earlier, and only there
    wider = replay.replay(path, 'robot1', replay.replay_params(
        'single_avoid_one_obstacle', ['goal_tolerance_m:=0.5']))
    first = wider.differences[0]
    assert first.recorded[0] == 'fix_target' and first.replayed == ('done', 'target reached')
    assert 6.0 < wider.first_difference_s < 7.35
    assert all(d.t_s < 7.35 for d in wider.differences)
    # a grouped parameter by its dotted name; an unknown one named
    from omni_mm.params import ConfigError
    lanes = replay.replay_params('single_avoid_one_obstacle', ['search.lane_spacing_m:=2.0'])
    assert lanes.search.lane_spacing_m == 2.0 and lanes.goal_xy == params.goal_xy
    with pytest.raises(ConfigError, match='action_selection.search.lanes_m'):
        replay.replay_params('single_avoid_one_obstacle', ['search.lanes_m:=2.0'])
    # payloads the nodes drop are skipped: 100 kB of nesting, a NaN, an unknown field
    _recorded_run(tmp_path / 'garbage.mcap', params, poses, garbage=(
        '[' * 100_000, '{"version": 1, "stamp_s": NaN}', json.dumps({'version': 1, 'x': 1})))
    dirty = replay.replay(tmp_path / 'garbage.mcap', 'robot1', params)
    assert dirty.ticks == 200 and dirty.differences == []
    # the command line: 0 without differences, 1 with, 2 on bad input, naming it
    assert replay.main([str(path), '--robot', 'robot1', '--scenario',
                        'single_avoid_one_obstacle']) == 0
    assert replay.main([str(path), '--robot', 'robot1', '--scenario',
                        'single_avoid_one_obstacle', '-p', 'goal_tolerance_m:=0.5']) == 1
    assert 'replayed done: target reached' in capsys.readouterr().out
    for bad, says in ((['-p', 'goal_tolerance_m:=-1'], 'goal_tolerance_m'),
                      (['-p', 'no_such_param:=1'], 'no_such_param'),
                      (['-p', 'goal_tolerance_m'], 'NAME:=VALUE'),
                      (['--robot', 'robot9'], 'robot9')):
        args = [str(path), '--robot', 'robot1', '--scenario', 'single_avoid_one_obstacle']
        assert replay.main(args + bad) == 2
        assert says in capsys.readouterr().err


def test_placement_reads_each_robots_place_against_its_reference_and_the_time_off(
        tmp_path, capsys):
    # robot1 complies, its platform 0.6 m behind the end effector as asked, then 0.3 m off for
    # 2 s (a swing), then back; robot2 leads exactly in place. A malformed reference is dropped
    from omni_mm.agent.perception import PerceptionSnapshot
    from omni_mm.mission import placement
    from omni_mm.nodes.mission_monitor import share_dirs
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String
    path = tmp_path / 'run.mcap'
    recorder = McapRecorder(path, share_dirs())
    for robot in ('robot1', 'robot2'):
        for kind in ('perception', 'reference'):
            recorder.add_topic(f'/{robot}/{kind}', 'std_msgs/msg/String')

    def write(topic, data, k):
        recorder.write(topic, serialize_message(String(data=data)), k)

    for k in range(200):
        t = 0.05 * k
        for robot, behaviour, off in (('robot1', 'comply', 0.3 if 2.0 <= t < 4.0 else 0.0),
                                      ('robot2', 'carry', 0.0)):
            ref = {'version': 1, 'stamp_s': t, 'mode': 'comply' if behaviour == 'comply'
                   else 'kinematic', 'x_d': [5.0, 5.0], 'xd_d': [0.0, 0.0],
                   'xdd_d': [0.0, 0.0], 'theta_d': 0.0, 'base_offset': [-0.6, 0.0],
                   'behaviour': behaviour}
            write(f'/{robot}/reference', json.dumps(ref), 10 * k)
            if k == 50:
                write(f'/{robot}/reference', '{"version": 1}', 10 * k + 1)
            percept = PerceptionSnapshot(
                stamp_s=t, robot=robot, ok=True, stale=(),
                ages={'odom': 0.0, 'joint_states': 0.0, 'sonar': 0.0, 'detections': 0.0},
                pose=(4.4, 5.0 + off, 0.0), twist=(0.0, 0.0, 0.0), q_arm=(0.0, 0.0),
                qd_arm=(0.0, 0.0), ee=(5.0, 5.0), f_obs=(0.0, 0.0), closest_range_m=None,
                closest_bearing_rad=None, sector_ranges=(float('inf'),) * 8,
                free_range_m=1.2, objects=())
            write(f'/{robot}/perception', msgs.encode('perception', percept.to_payload()),
                  10 * k + 2)
    recorder.close()
    rows = {(p.robot, p.behaviour): p for p in placement.placements(path)}
    assert set(rows) == {('robot1', 'comply'), ('robot2', 'carry')}
    swing, lead = rows[('robot1', 'comply')], rows[('robot2', 'carry')]
    assert swing.ticks == lead.ticks == 200
    assert swing.max_m == pytest.approx(0.3) and 2.0 <= swing.max_at_s < 4.0
    assert swing.over_s == pytest.approx(2.0, abs=1e-6)   # 40 ticks off, 0.05 s each
    assert lead.max_m < 1e-9 and lead.over_s == 0.0
    assert placement.placements(path, over_m=0.5)[0].over_s == 0.0
    assert placement.main([str(path)]) == 0
    assert 'comply' in capsys.readouterr().out
    assert placement.main([str(path), '--over', '0']) == 2
    assert 'over_m' in capsys.readouterr().err
    empty = tmp_path / 'empty.mcap'
    McapRecorder(empty, share_dirs()).close()
    assert placement.main([str(empty)]) == 2
    assert 'no /<robot>/perception' in capsys.readouterr().err
    # not an MCAP file: a clear error from this tool and from the replay, no traceback
    from omni_mm.mission import replay
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'not a recording' * 10)
    assert placement.main([str(junk)]) == 2
    assert 'not a readable MCAP recording' in capsys.readouterr().err
    assert replay.main([str(junk), '--robot', 'robot1', '--scenario', 'carry_bar_2robots']) == 2
    assert 'not a readable MCAP recording' in capsys.readouterr().err


def test_a_replay_hears_the_team_messages_as_the_node_does(tmp_path):
    # robot1 sees bar1, which robot2's heartbeats claim: it does not approach it alone. The
    # replay reads /team/messages as the node does (TeamView): the same decisions. The same
    # run recorded without them: the replayed robot knows no claim and takes the object
    from omni_mm.agent import team_messages as tm
    from omni_mm.agent.perception import ObjectView
    from omni_mm.mission import replay
    params = replay.replay_params('carry_bar_2robots')
    bar = ObjectView(object_id='bar1', pose=(6.0, 5.0, 0.0), carriers=2,
                     grasp_points=((5.2, 5.0), (6.8, 5.0)), taken=(False, False), age_s=0.0,
                     distance_m=3.0, nearest_free=0)
    beat = tm.encode(tm.TeamMessage('robot2', '*', 1, 0.0, tm.Heartbeat(
        'robot2/bar1/1', 'approach', 'bar1', 'leader', False, False, (8.0, 8.0))))
    poses = [(3.0, 5.0, 0.0)] * 40
    heard, unheard = tmp_path / 'heard.mcap', tmp_path / 'unheard.mcap'
    _recorded_run(heard, params, poses, [bar], beat, claimed={'bar1'})
    _recorded_run(unheard, params, poses, [bar], None, claimed={'bar1'})
    same = replay.replay(heard, 'robot1', params)
    assert same.compared == 40 and same.differences == []
    differ = replay.replay(unheard, 'robot1', params).differences
    assert differ and all(d.recorded[0] == 'search' and d.replayed[0] == 'approach'
                          for d in differ)


def test_each_agent_is_told_its_robot_model_goal_and_search_area(tmp_path):
    import yaml
    from omni_mm.mission.agent_facts import agent_parameter_file, agent_parameters
    from omni_mm.params import ConfigError
    mixed = {rid: agent_parameters('mixed_arms', rid) for rid in ('robot1', 'robot2')}
    arms = {rid: d['/**']['ros__parameters']['robot']['arm'] for rid, d in mixed.items()}
    assert arms['robot1']['lengths_m'] == [0.3, 0.25, 0.15]          # arm: three_link
    assert arms['robot2']['lengths_m'] == [0.4, 0.3]                 # arm: two_link
    assert 'joint_min_rad' not in arms['robot1']     # empty lists: the node's default
    selection = mixed['robot1']['/**/action_selection']['ros__parameters']
    assert selection == {'search_area_m': [0.0, 0.0, 10.0, 10.0],
                         'delivery_goal_xy': [8.5, 8.5], 'dock': {'shift_max_m': 0.4}}
    assert mixed['robot1']['/**/negotiation']['ros__parameters'] == {
        'goal_xy': [8.5, 8.5], 'goal_set': True, 'goal_tolerance_m': 0.5}
    alone = agent_parameters('single_u_trap', 'robot1')['/**/action_selection']
    assert alone['ros__parameters'] == {'search_area_m': [0.0, 0.0, 12.0, 10.0],
                                        'goal_xy': [10.5, 5.0], 'goal_tolerance_m': 0.2}
    path = agent_parameter_file(tmp_path / 'p' / 'robot1.yaml', 'mixed_arms', 'robot1')
    assert yaml.safe_load(path.read_text()) == mixed['robot1']
    with pytest.raises(ConfigError, match="no robot 'robot7'"):
        agent_parameters('mixed_arms', 'robot7')


def test_a_hung_ros_shutdown_ends_the_runner_once_its_outputs_are_written(tmp_path):
    # Fast DDS can deadlock destroying a writer: the runner's shut-down is bounded by a C-level
    # timer (it needs no Python lock), so mission exits (1) instead of hanging forever
    import subprocess
    import sys
    import textwrap
    code = textwrap.dedent("""
        import time
        from omni_mm.nodes import mission
        ros = mission._Ros()
        ros._close = lambda: time.sleep(60.0)      # a shut-down that never returns
        start = time.monotonic()
        ros.close(timeout_s=0.5)
        print('not reached', time.monotonic() - start)
    """)
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=30.0)
    assert done.returncode == 1, (done.returncode, done.stdout, done.stderr)
    assert 'not reached' not in done.stdout
    assert 'Timeout' in done.stderr and 'in close' in done.stderr    # the stacks say where
    # a shut-down that returns cancels the timer: the process goes on
    quick = subprocess.run([sys.executable, '-c', textwrap.dedent("""
        import time
        from omni_mm.nodes import mission
        ros = mission._Ros()
        ros._close = lambda: None
        ros.close(timeout_s=0.5)
        time.sleep(1.0)
        print('went on')
    """)], capture_output=True, text=True, timeout=30.0)
    assert quick.returncode == 0 and 'went on' in quick.stdout, quick.stderr
