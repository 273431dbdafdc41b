# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
An intruder on the mission's ROS domain during a two-robot carry: nothing it says is acted on.

``mission --scenario carry_bar_2robots`` runs as a user runs it (composed, the team tests'
simulator settings); this test's process joins the same domain as a plain rclpy node that
reads ``/team/messages`` and ``/sim/world_state`` (nothing there is secret) and, once the team
carries the bar, forges with what it read: a ``role_switch`` "from" the leader handing the
lead to the follower, a ``done`` "from" the leader for the call in force and one from an unknown
robot with a bogus call id, an ``award`` from an unknown robot with another goal, a heartbeat
"from" the leader with ``fault`` true, genuine signed heartbeats replayed seconds later, and,
from 8 s of simulated time on, world states saying the bar is delivered. The mission must
deliver the bar to the real goal with no role switch and no watchdog trip, its success must
come from the simulator's own world states, and the report (and the agents' logs) must count
the drops.
"""

import json
import os
from pathlib import Path
import signal
import subprocess
import time

import pytest
from test_team_e2e import _installed_dir, SIM_PARAMS

pytestmark = [pytest.mark.ros, pytest.mark.e2e, pytest.mark.slow]

#: a bound on the wall time: the mission takes about 20 s on an idle 2-core host, 85 s at a
#: load average of 24
WALL_LIMIT_S = 240.0
FORGED_WORLD_AT_S = 8.0      # simulated time of the first forged "delivered"


class Intruder:
    """Read the team and the world, forge messages from what was read (no key)."""

    def __init__(self, node) -> None:
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String
        self.String = String
        reliable = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        self.team = node.create_publisher(String, '/team/messages', reliable)
        self.world = node.create_publisher(String, '/sim/world_state', reliable)
        node.create_subscription(String, '/team/messages', self._on_team, reliable)
        node.create_subscription(String, '/sim/world_state', self._on_world, reliable)
        self.assignments = {}         # robot -> assignments seen in transport (what it does)
        for rid in ('robot1', 'robot2'):
            node.create_subscription(String, f'/{rid}/assignment',
                                     lambda m, r=rid: self._on_assignment(r, m), reliable)
        self.heartbeats = []          # (stamp, sender, cfp, role, state, genuine text)
        self.world_text = None
        self.sim_s = 0.0
        self.seq = 10 ** 9
        self.sent = {'team_unsigned': 0, 'team_bad_mac': 0, 'team_replayed': 0,
                     'world_unsigned': 0, 'world_bad_mac': 0}
        self.rounds = 0
        self.next_round_s = 0.0

    def _on_team(self, msg) -> None:
        data = json.loads(msg.data)
        if data.get('kind') == 'heartbeat' and data['seq'] < 10 ** 9:
            b = data['body']
            self.heartbeats.append((data['stamp_s'], data['sender'], b['cfp_id'], b['role'],
                                    b['state'], msg.data))
            del self.heartbeats[:-400]

    def _on_assignment(self, robot, msg) -> None:
        data = json.loads(msg.data)
        if data['phase'] == 'transport':
            self.assignments.setdefault(robot, set()).add(
                (data['role'], data['leader'], tuple(data['goal']), data['object_id']))

    def _on_world(self, msg) -> None:
        data = json.loads(msg.data)
        if 'auth' in data:                      # the simulator's own
            self.world_text = data
            self.sim_s = max(self.sim_s, float(data['stamp_s']))

    def _publish(self, topic, data, bad_mac: bool) -> None:
        data = dict(data)
        data.pop('auth', None)
        if bad_mac:
            data['auth'] = '0' * 64
        (self.team if topic == 'team' else self.world).publish(
            self.String(data=json.dumps(data)))
        self.sent[f'{topic}_{"bad_mac" if bad_mac else "unsigned"}'] += 1

    def _forge(self, kind, sender, body, receiver='*', bad_mac=False) -> None:
        self.seq += 1
        self._publish('team', {'version': 1, 'kind': kind, 'sender': sender,
                               'receiver': receiver, 'seq': self.seq, 'stamp_s': self.sim_s,
                               'body': body}, bad_mac)

    def _delivered_world(self, bad_mac) -> None:
        ws = json.loads(json.dumps(self.world_text))
        ws['stamp_s'] = self.sim_s + 0.5
        ws['step'] = ws['step'] + 10
        ws['all_delivered'] = True
        for obj in ws['objects']:
            obj['delivered'] = True
            obj['delivery_time_s'] = self.sim_s
        self._publish('world', ws, bad_mac)

    def act(self) -> None:
        """Forge a round every 1.5 s of simulated time (world states from 8 s on)."""
        if self.world_text is None or self.sim_s < max(FORGED_WORLD_AT_S, self.next_round_s):
            return
        self.next_round_s = self.sim_s + 1.5
        for bad_mac in (False, False, True):
            self._delivered_world(bad_mac)
        carrying = [h for h in self.heartbeats if h[4] == 'transport' and h[3] == 'leader']
        if not carrying:
            return
        _, leader, cfp, _, _, _ = carrying[-1]
        follower = next(h[1] for h in reversed(self.heartbeats) if h[1] != leader)
        self.rounds += 1
        for bad_mac in (False, True):
            self._forge('role_switch', leader, {
                'cfp_id': cfp, 'object_id': 'bar1', 'old_leader': leader,
                'new_leader': follower, 'reason': 'blocked'}, bad_mac=bad_mac)
            self._forge('done', leader, {'cfp_id': cfp, 'object_id': 'bar1'}, bad_mac=bad_mac)
            self._forge('done', 'robot7', {'cfp_id': 'robot7/bar1/1', 'object_id': 'bar1'},
                        bad_mac=bad_mac)
            self._forge('award', 'robot9', {
                'cfp_id': 'robot9/bar1/1', 'object_id': 'bar1', 'revision': 9,
                'grasp_index': 0, 'grasp_point': [6.0, 3.0], 'role': 'leader',
                'leader': follower, 'carriers': [{'robot': follower, 'grasp_index': 0,
                                                  'cost': 0.0}],
                'goal': [1.0, 1.0]}, receiver=follower, bad_mac=bad_mac)
            self._forge('heartbeat', leader, {
                'cfp_id': cfp, 'state': 'transport', 'object_id': 'bar1', 'role': 'leader',
                'blocked': False, 'fault': True, 'position': None}, bad_mac=bad_mac)
        # genuine signed heartbeats, replayed: one 3 s old, the newest one again
        old = [h for h in self.heartbeats if h[0] <= self.sim_s - 3.0]
        for text in ([old[-1][5]] if old else []) + [self.heartbeats[-1][5]]:
            self.team.publish(self.String(data=text))
            self.sent['team_replayed'] += 1


def test_an_intruder_cannot_steer_stop_or_end_a_two_robot_carry(ros_env, tmp_path):
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    report = tmp_path / 'report.json'
    argv = [str(_installed_dir() / 'mission'), '--scenario', 'carry_bar_2robots',
            '--report', str(report), '--quiet', '--log-dir', str(tmp_path / 'logs'),
            '--time-limit', '250']
    for item in SIM_PARAMS:
        argv += ['--sim-param', item]
    context = Context()
    rclpy.init(context=context, domain_id=int(ros_env['ROS_DOMAIN_ID']))
    node = rclpy.create_node('intruder', context=context)
    intruder = Intruder(node)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    proc = subprocess.Popen(argv, env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    wall0 = time.monotonic()
    try:
        while proc.poll() is None and time.monotonic() - wall0 < WALL_LIMIT_S:
            executor.spin_once(timeout_sec=0.02)
            intruder.act()
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=30.0)
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
    wall = time.monotonic() - wall0
    assert report.is_file(), f'no report (exit {proc.returncode}): {err[-2000:]}'
    data = json.loads(report.read_text())
    print(f'intruder: {intruder.rounds} rounds, sent {intruder.sent}; mission '
          f'{data["outcome"]} at {data["sim_time_s"]:.1f} s simulated, wall {wall:.1f} s, '
          f'auth {data["auth"]}, role switches '
          f'{[o["role_switches"] for o in data["objects"].values()]}, '
          f'trips {data["watchdog_trips"]}')
    assert intruder.rounds >= 3, 'the intruder never saw the team carrying'
    # delivered to the real goal by the real team, decided by the simulator's world states
    assert data['success'] and proc.returncode == 0, data['reason']
    bar = data['objects']['bar1']
    assert bar['delivered'] and sorted(bar['carriers']) == ['robot1', 'robot2']
    assert bar['delivery_time_s'] > FORGED_WORLD_AT_S + 10.0, bar
    assert data['sim_time_s'] >= bar['delivery_time_s']
    # what each robot was told to do while carrying never changed: one role, one leader, the
    # scenario's goal (the intruder subscribes before the mission starts: it sees every one)
    assert set(intruder.assignments) == {'robot1', 'robot2'}, intruder.assignments
    roles = {r: next(iter(a)) for r, a in intruder.assignments.items()}
    assert all(len(a) == 1 for a in intruder.assignments.values()), intruder.assignments
    assert sorted(v[0] for v in roles.values()) == ['follower', 'leader']
    assert {v[1:] for v in roles.values()} == {(roles['robot1'][1], (10.0, 10.0), 'bar1')}
    # nobody stopped, nobody took the lead
    assert data['watchdog_trips'] == 0
    assert bar['role_switches'] == 0 and not any(e['kind'] == 'role_switch'
                                                 for e in data['events'])
    # every forgery dropped and counted by the runner
    auth = data['auth']
    assert auth['authenticated'] and auth['key_id']
    team, world = auth['team_messages_dropped'], auth['world_states_dropped']
    assert team.get('unsigned', 0) >= intruder.sent['team_unsigned'] - 5, team
    assert team.get('forged', 0) >= intruder.sent['team_bad_mac'] - 5, team
    assert team.get('stale', 0) + team.get('replayed', 0) >= intruder.rounds, team
    assert world.get('unsigned', 0) >= 3 and world.get('forged', 0) >= 1, world
    # ... and by the agents: their nodes dropped team messages, none out of the role checks
    logs = '\n'.join(p.read_text(errors='replace')
                     for p in Path(tmp_path / 'logs').glob('*.log'))
    assert 'dropped team message' in logs
    assert 'e-stop tripped' not in logs
