# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Who may talk on the team protocol: signatures, keys, replay windows, roles (pure, no ROS).

The gate (:class:`omni_mm.agent.team_auth.TeamGate`) drops and counts unsigned, forged,
wrong-key, malformed, replayed, stale, future and unknown-sender messages; the negotiation drops
and counts what a member may not say (:meth:`Negotiation.out_of_role`); the watchdog drops stale
heartbeats; the runner's world-state gate drops forged and replayed world states.
"""

import json
import os

from omni_mm import msgs
from omni_mm.agent import team_auth as ta
from omni_mm.agent import team_messages as tm
from omni_mm.agent.negotiation import Negotiation
from omni_mm.agent.negotiation_params import NegotiationParams
from omni_mm.agent.negotiation_rules import cfp_names
from omni_mm.agent.team_view import TeamView
from omni_mm.agent.watchdog import Watchdog, WatchdogParams
import pytest
from test_team_negotiation import _cfp, _core, _msg, GOAL, two_robot_sim

TEAM = ('robot1', 'robot2')


@pytest.fixture
def key(tmp_path):
    return ta.new_key_file(str(tmp_path / 'team.key'))


def _text(key, sender='robot2', seq=1, stamp=1.0, body=None):
    body = body or tm.Heartbeat(None, 'idle', None, 'none', False, False)
    return ta.sign(key, tm.SCHEMA_KIND, tm.encode(tm.TeamMessage(sender, '*', seq, stamp, body)))


# ------------------------------------------------------------------ keys
def test_a_fresh_key_file_is_private_random_and_loads_back(tmp_path):
    first = ta.new_key_file(str(tmp_path / 'a.key'))
    second = ta.new_key_file(str(tmp_path / 'b.key'))
    assert first != second and first.key_id != second.key_id
    assert os.stat(tmp_path / 'a.key').st_mode & 0o777 == 0o600
    assert ta.load_key_file(str(tmp_path / 'a.key')) == first
    assert first.key_id not in repr(first.secret) and 'secret' not in repr(first)
    with pytest.raises(FileExistsError):
        ta.new_key_file(str(tmp_path / 'a.key'))            # never reused ...
    assert ta.new_key_file(str(tmp_path / 'a.key'), replace=True) != first   # ... replaced


def test_unusable_key_files_and_team_lists_are_refused_with_the_reason(tmp_path):
    path = tmp_path / 'k'
    path.write_text('x' * 64)
    path.chmod(0o644)
    with pytest.raises(ta.TeamKeyError, match='readable by its owner only'):
        ta.load_key_file(str(path))
    path.chmod(0o600)
    path.write_text('short')
    with pytest.raises(ta.TeamKeyError, match='5 bytes'):
        ta.load_key_file(str(path))
    with pytest.raises(ta.TeamKeyError, match='cannot read'):
        ta.key_from_environ({ta.KEY_FILE_ENV: str(tmp_path / 'missing')})
    assert ta.key_from_environ({}) is None and ta.key_from_environ({ta.KEY_FILE_ENV: ''}) is None
    assert ta.robots_from_environ({ta.ROBOTS_ENV: 'robot1, robot2'}) == TEAM
    with pytest.raises(ta.TeamKeyError, match='invalid robot ids'):
        ta.robots_from_environ({ta.ROBOTS_ENV: 'robot1,,*'})


# ------------------------------------------------------------------ signatures
def test_signed_text_stays_json_and_verifies_only_with_its_key(key, tmp_path):
    text = _text(key)
    data = json.loads(text)
    assert len(data['auth']) == 64 and data['sender'] == 'robot2'   # ros2 topic echo: readable
    assert msgs.decode_dict('team_message', text)['auth'] == data['auth']  # schema-valid
    body, reason = ta.verify(key, tm.SCHEMA_KIND, text)
    assert reason == '' and body == text[:text.index(',"auth"')] + '}'
    other = ta.new_key_file(str(tmp_path / 'other.key'))
    assert ta.verify(other, tm.SCHEMA_KIND, text) == (None, 'forged')
    assert ta.verify(key, 'world_state', text) == (None, 'forged')   # kinds are separated


def test_the_gate_drops_and_counts_each_kind_of_bad_message(key, tmp_path):
    gate = ta.TeamGate(key, TEAM)
    good = _text(key, stamp=20.0)
    assert gate.admit(good, 20.0)[1] == ''
    other = ta.new_key_file(str(tmp_path / 'other.key'))
    cases = {
        'unsigned': tm.encode(tm.TeamMessage('robot2', '*', 2, 20.0,
                                             tm.Done('robot2/bar1/1', 'bar1'))),
        'forged': _text(key, seq=3, stamp=20.0).replace('"idle"', '"grasp"'),  # altered
        'malformed': ta.sign(key, tm.SCHEMA_KIND, '{"kind":"heartbeat"}'),
        'unknown_sender': _text(key, sender='intruder', seq=4, stamp=20.0),
        'replayed': good,
        'stale': _text(key, seq=5, stamp=14.0),         # 6 s behind the receiver's clock
        'future': _text(key, seq=6, stamp=21.5),        # 1.5 s ahead
    }
    for reason, text in cases.items():
        assert gate.admit(text, 20.0) == (None, reason), reason
    assert gate.admit(_text(other, seq=7, stamp=20.0), 20.0) == (None, 'forged')  # wrong key
    assert gate.dropped == {'unsigned': 1, 'forged': 2, 'malformed': 1, 'unknown_sender': 1,
                            'replayed': 1, 'stale': 1, 'future': 1}
    assert gate.accepted == 1


def test_without_a_key_unsigned_messages_pass_but_replays_and_strangers_do_not():
    gate = ta.TeamGate(None, TEAM)
    text = _text(None)
    assert not gate.authenticated and gate.admit(text, 1.0)[0] is not None
    assert gate.admit(text, 1.0) == (None, 'replayed')
    assert gate.admit(_text(None, sender='robot9'), 1.0) == (None, 'unknown_sender')
    assert ta.sign(None, tm.SCHEMA_KIND, text) == text


# ------------------------------------------------------------------ replay window
def test_the_replay_window_takes_restarts_and_two_publishers_and_bounds_its_memory():
    window = ta.ReplayWindow(max_age_s=5.0, max_ahead_s=1.0, capacity=3)
    assert window.check('robot1', 1, 1.0, 1.0) == ''
    assert window.check('robot1', 1, 1.0, 1.2) == 'replayed'
    assert window.check('robot1', 1, 2.0, 2.0) == ''          # restarted: seq again, new stamp
    assert window.check('robot1', 1 << 40, 2.0, 2.0) == ''    # the robot's other publisher
    assert window.check('robot1', 7, 2.5, 2.5) == ''          # over capacity: oldest forgotten
    assert window.check('robot1', 1, 1.0, 2.5) == 'stale'     # ... and not acceptable again
    assert window.check('robot1', 8, 0.4, 5.5) == 'stale'     # older than max_age_s
    assert window.check('robot1', 9, 6.6, 5.5) == 'future'


# ------------------------------------------------------------------ roles
def _carrying():
    """Return a two-robot team in transport (robot1 manages and follows, robot2 leads)."""
    sim = two_robot_sim()
    sim.run(40.0, stop=lambda s: s.history[-1]['robot1'].phase == 'transport')
    a = sim.cores['robot1'].assignment
    assert a.phase == 'transport' and a.role == 'follower' and a.leader == 'robot2'
    return sim, sim.cores['robot1']._task.cfp_id


def _drops(core):
    return core.counters['out_of_role'], dict(core.out_of_role_drops)


def test_out_of_role_messages_are_dropped_counted_and_change_nothing():
    sim, cfp = _carrying()
    follower = sim.cores['robot1']
    before = follower.assignment
    now = sim.now
    seq = iter(range(10 ** 6, 10 ** 7))

    def send(sender, body):
        return follower.receive(_msg(sender, body, next(seq), now), now)

    carriers = follower._task.carriers
    forged = [
        # a role switch naming robot2 the old leader, sent by robot3 / by the follower itself
        ('robot3', tm.RoleSwitch(cfp, 'bar1', 'robot2', 'robot1', 'blocked')),
        # done for a bogus call, and for the right object under another call
        ('robot2', tm.Done('robot2/bar1/99', 'bar1')),
        ('robot3', tm.Done('robot3/bar1/1', 'bar1')),
        ('robot3', tm.Done(cfp, 'bar1')),
        # a done that names another object than its call
        ('robot2', tm.Done(cfp, 'bar9')),
        # an award by someone who is not the call's manager, and one for a call never bid on
        ('robot3', tm.Award(cfp, 'bar1', 5, 0, (9.0, 9.0), 'leader', 'robot1', carriers,
                            (-5.0, 0.0))),
        ('robot2', tm.Award('robot2/bar1/42', 'bar1', 0, 0, (9.0, 9.0), 'leader', 'robot1',
                            carriers, (-5.0, 0.0))),
        ('robot3', tm.StartTransport(cfp, 'bar1', 'robot2', ('robot1', 'robot2'), (-5.0, 0.0))),
        ('robot3', tm.Reject(cfp, 'bar1', 'cancelled', None)),
    ]
    for sender, body in forged:
        assert not send(sender, body), (sender, body)
    count, reasons = _drops(follower)
    assert count == len(forged)
    assert reasons == {
        'role_switch not from the old leader': 1, 'done not from a carrier': 1,
        'done for another call than the one in force': 2,
        f'done: call id {cfp} is not about bar9': 1,
        'award not from the manager of the call': 1,
        'award for a call this robot did not bid on': 1,
        'start_transport not from the leader': 1,
        'reject (cancelled) not from the manager or a carrier': 1}, reasons
    assert follower.assignment == before and follower.role_switches == 0
    assert follower.delivered == set()
    # the genuine leader's switch and done are taken
    assert send('robot2', tm.RoleSwitch(cfp, 'bar1', 'robot2', 'robot1', 'blocked'))
    assert follower.assignment.role == 'leader' and follower.role_switches == 1
    assert send('robot1', tm.Done(cfp, 'bar1')) is False     # its own echo: ignored
    assert send('robot2', tm.Done(cfp, 'bar1')) and follower.delivered == {'bar1'}


def test_a_follower_cannot_switch_the_roles_of_its_team():
    # three carriers, robot2 leads: robot3 (a follower) hands robot1 a lead it does not hold
    core = _core()
    core.set_pose((0.0, 0.0, 0.0))
    points = ((0.2, 0.0), (1.0, 0.0), (1.8, 0.0))
    core.receive(_msg('robot2', tm.CallForProposals('robot2/bar1/1', 1, 'bar1', (1.0, 0.0, 0.0),
                                                    points, 3, GOAL, 0.5), 1, 0.0), 0.0)
    carriers = tuple(tm.Carrier(r, i, 1.0) for i, r in enumerate(('robot1', 'robot2', 'robot3')))
    core.receive(_msg('robot2', tm.Award('robot2/bar1/1', 'bar1', 0, 0, points[0], 'follower',
                                         'robot2', carriers, GOAL), 2, 0.1), 0.1)
    assert core.assignment.leader == 'robot2'
    switch = tm.RoleSwitch('robot2/bar1/1', 'bar1', 'robot3', 'robot1', 'blocked')
    assert not core.receive(_msg('robot3', switch, 1, 0.2), 0.2)
    assert core.out_of_role_drops == {'role_switch not from the current leader': 1}
    assert core.assignment.role == 'follower' and core.role_switches == 0
    genuine = tm.RoleSwitch('robot2/bar1/1', 'bar1', 'robot2', 'robot1', 'blocked')
    assert core.receive(_msg('robot2', genuine, 3, 0.3), 0.3)
    assert core.assignment.role == 'leader' and core.role_switches == 1


def test_awards_only_for_calls_bid_on_with_their_goal():
    core = _core()
    core.set_pose((0.0, 0.0, 0.0))
    core.receive(_msg('robot2', _cfp(), 1, 0.0), 0.0)
    carriers = (tm.Carrier('robot1', 0, 0.2), tm.Carrier('robot2', 1, 1.0))
    elsewhere = tm.Award('robot2/bar1/1', 'bar1', 0, 0, (0.2, 0.0), 'follower', 'robot2',
                         carriers, (-20.0, 3.0))
    assert not core.receive(_msg('robot2', elsewhere, 2, 0.1), 0.1)
    assert core.out_of_role_drops == {'award with another goal than its call': 1}
    assert core.assignment.phase == 'idle'
    award = tm.Award('robot2/bar1/1', 'bar1', 0, 0, (0.2, 0.0), 'follower', 'robot2', carriers,
                     GOAL)
    assert core.receive(_msg('robot2', award, 3, 0.1), 0.1)
    assert core.assignment.phase == 'approach' and core.assignment.goal == GOAL


def test_call_ids_carry_the_run_id_so_a_recorded_done_of_another_run_is_refused():
    a = Negotiation(NegotiationParams(robot_id='robot1', goal_xy=GOAL, goal_set=True),
                    run_id='5eed0001')
    a.set_pose((0.0, 0.0, 0.0))
    from omni_mm.agent.negotiation_types import Sighting
    a.observe([Sighting('bar1', (1.0, 0.0, 0.0), ((0.2, 0.0), (1.8, 0.0)), 2)], 0.0)
    cfp = next(m.body.cfp_id for m in a.take_outbox() if m.kind == 'call_for_proposals')
    assert cfp == 'robot1/bar1/5eed0001/1' and cfp_names(cfp, 'bar1')
    assert not cfp_names(cfp, 'bar2') and not cfp_names('robot1', 'bar1')
    with pytest.raises(Exception, match='run_id'):
        Negotiation(NegotiationParams(robot_id='robot1'), run_id='a/b')
    sim, cfp_now = _carrying()
    follower = sim.cores['robot1']
    # the same team, call and object in an earlier run: only the run part differs
    earlier = cfp_now.rpartition('/')[0] + '/0ldrun00/1'
    assert not follower.receive(_msg('robot2', tm.Done(earlier, 'bar1'), 10 ** 6, sim.now),
                                sim.now)
    assert follower.assignment.phase == 'transport' and follower.delivered == set()


def test_a_robot_outside_the_team_takes_done_only_from_the_carriers_of_the_call():
    core = _core('robot3')
    hb = tm.Heartbeat('robot1/bar1/1', 'transport', 'bar1', 'leader', False, False)
    core.receive(_msg('robot1', hb, 1, 0.0), 0.0)
    assert not core.receive(_msg('robot2', tm.Done('robot1/bar1/1', 'bar1'), 1, 0.1), 0.1)
    assert not core.receive(_msg('robot1', tm.Done('robot1/bar1/7', 'bar1'), 2, 0.1), 0.1)
    assert core.delivered == set()
    assert core.receive(_msg('robot1', tm.Done('robot1/bar1/1', 'bar1'), 3, 0.1), 0.1)
    assert core.delivered == {'bar1'}


def test_old_copies_do_not_make_a_silent_peer_look_alive():
    core = _core(peer_timeout_s=1.0)
    hb = tm.Heartbeat(None, 'idle', None, 'none', False, False)
    core.receive(_msg('robot2', hb, 1, 0.0), 0.0)
    core.receive(_msg('robot2', hb, 2, 0.5), 4.0)     # a backlog delivered 3.5 s late
    assert core.alive_peers(4.0) == []
    assert core.receive(_msg('robot2', hb, 3, 9.0), 4.0) is False    # from the future
    assert core.counters['future'] == 1


def test_team_view_takes_done_only_under_the_call_its_sender_works_on():
    from omni_mm.agent.behaviour import ActionSelectionParams, BehaviourMachine
    machine = BehaviourMachine(ActionSelectionParams(search_area_m=(0.0, 0.0, 9.0, 9.0)),
                               'robot1')
    view = TeamView('robot1')
    view.on_message(1.0, _msg('robot2', tm.Done('robot2/bar1/1', 'bar1'), 1, 1.0), machine)
    assert view.claimed(50.0) == frozenset() and view.dropped == {'done_not_in_force': 1}
    hb = tm.Heartbeat('robot2/bar1/1', 'transport', 'bar1', 'leader', False, False)
    view.on_message(1.0, _msg('robot2', hb, 2, 1.0), machine)
    view.on_message(1.1, _msg('robot2', tm.Done('robot2/bar1/1', 'bar1'), 3, 1.1), machine)
    assert view.claimed(50.0) == {'bar1'}


# ------------------------------------------------------------------ watchdog
def test_the_watchdog_drops_a_paused_partners_old_heartbeats():
    dog = Watchdog(WatchdogParams(streams=(), stream_timeouts_s=(), partner_timeout_s=0.2,
                                  auto_reset_s=0.0), now_s=0.0)
    dog.set_partners(['robot2'], 0.0)
    for k in range(5):                                   # fresh heartbeats: in contact
        assert dog.partner_heartbeat('robot2', False, 0.1 * k, stamp_s=0.1 * k)
    assert not dog.check(0.45).tripped
    # paused at 0.4 s; at 4.0 s its backlog (stamps 0.48 .. 0.8 s) arrives
    taken = [dog.partner_heartbeat('robot2', False, 4.0, stamp_s=0.48 + 0.08 * k)
             for k in range(5)]
    assert taken == [False] * 5 and dog.stale_heartbeats == 5
    status = dog.check(4.0)
    assert status.tripped and [f.name for f in status.faults] == ['partner/robot2']


# ------------------------------------------------------------------ world state
def _world_state(stamp, step, delivered=False):
    from test_msgs import sample
    data = sample('world_state')
    data.update(stamp_s=stamp, step=step, all_delivered=delivered)
    data.pop('auth', None)
    return msgs.encode('world_state', msgs.decode('world_state', json.dumps(data)))


def test_the_runner_takes_only_signed_world_states_in_time_order(key, tmp_path):
    gate = ta.WorldStateGate(key)
    assert gate.admit(ta.signed_world_state(key, _world_state(1.0, 10)))[1] == ''
    forged = _world_state(8.0, 80, delivered=True)
    other = ta.new_key_file(str(tmp_path / 'other.key'))
    assert gate.admit(forged) == (None, 'unsigned')
    assert gate.admit(ta.signed_world_state(other, forged)) == (None, 'forged')
    assert gate.admit(ta.sign(key, tm.SCHEMA_KIND, forged)) == (None, 'forged')
    assert gate.admit(ta.signed_world_state(key, _world_state(0.5, 5))) == (None, 'replayed')
    data, reason = gate.admit(ta.signed_world_state(key, _world_state(1.1, 11)))
    assert reason == '' and data['stamp_s'] == 1.1
    assert gate.dropped == {'unsigned': 1, 'forged': 2, 'replayed': 1}
