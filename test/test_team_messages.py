# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Team message envelope and bodies: round trips, schema rejections, duplicate detection."""

import json

from omni_mm import msgs
from omni_mm.agent import team_messages as tm
from omni_mm.msgs import PayloadError
import pytest

CARRIERS = (tm.Carrier('robot1', 0, 1.5), tm.Carrier('robot2', 1, 2.0))
BODIES = [
    tm.ObjectFound('bar1', (1.0, 2.0, 0.5), ((0.2, 1.6), (1.8, 2.4)), 2),
    tm.CallForProposals('robot1/bar1/1', 1, 'bar1', (1.0, 2.0, 0.5), ((0.2, 1.6), (1.8, 2.4)),
                        2, (9.0, 9.0), 3.5),
    tm.CallForProposals('robot1/bar1/2', 2, 'bar1', (1.0, 2.0, 0.5), ((0.2, 1.6),), 1, None,
                        3.5),
    tm.Bid('robot1/bar1/1', 'bar1', (1.25, None)),
    tm.Award('robot1/bar1/1', 'bar1', 0, 1, (1.8, 2.4), 'follower', 'robot1', CARRIERS,
             (9.0, 9.0)),
    tm.Accept('robot1/bar1/1', 'bar1', 0, 1),
    tm.Reject('robot1/bar1/1', 'bar1', 'busy', 'bar2'),
    tm.Reject(None, 'bar1', 'declined', None),
    tm.Ready('robot1/bar1/1', 'bar1', 1),
    tm.StartTransport('robot1/bar1/1', 'bar1', 'robot1', ('robot1', 'robot2'), (9.0, 9.0)),
    tm.Blocked('robot1/bar1/1', 'bar1', 'no_progress', True),
    tm.Blocked(None, None, 'cleared', False),
    tm.RoleSwitch('robot1/bar1/1', 'bar1', 'robot1', 'robot2', 'blocked'),
    tm.Done('robot1/bar1/1', 'bar1'),
    tm.Heartbeat(None, 'idle', None, 'none', False, False),
    tm.Heartbeat('robot1/bar1/1', 'transport', 'bar1', 'leader', True, False),
    tm.Heartbeat('robot1/bar1/1', 'transport', 'bar1', 'follower', False, False, (3.5, -1.25)),
]


def _message(body, receiver='*', seq=7):
    return tm.TeamMessage(sender='robot1', receiver=receiver, seq=seq, stamp_s=12.5, body=body)


@pytest.mark.parametrize('body', BODIES, ids=lambda b: type(b).__name__)
def test_every_kind_round_trips_through_the_schema(body):
    message = _message(body)
    text = tm.encode(message)
    data = json.loads(text)
    assert data['version'] == 1 and data['kind'] == message.kind
    assert tm.decode(text) == message


def test_every_kind_has_a_body_and_a_schema_definition():
    schema = msgs.schema('team_message')
    assert set(schema['discriminator']['mapping']) == set(tm.KINDS)
    for kind, ref in schema['discriminator']['mapping'].items():
        envelope = schema['$defs'][ref.split('/')[-1]]
        assert envelope['properties']['kind'] == {'enum': [kind]}
        body = schema['$defs'][envelope['properties']['body']['$ref'].split('/')[-1]]
        assert body['title'] == tm.BODY_TYPES[kind].__name__
    for name, definition in schema['$defs'].items():
        assert definition['additionalProperties'] is False, name
    assert {type(b) for b in BODIES} == set(tm.BODY_TYPES.values())


def _valid():
    return json.loads(tm.encode(_message(BODIES[5])))


@pytest.mark.parametrize('change, where', [
    (lambda d: d.update(kind='gossip'), 'kind'),
    (lambda d: d.update(version=2), 'version'),
    (lambda d: d.update(extra=1), 'extra'),
    (lambda d: d.pop('seq'), 'seq'),
    (lambda d: d.update(seq=0), 'seq'),
    (lambda d: d.update(sender=''), 'sender'),
    (lambda d: d['body'].update(extra=1), 'extra'),
    (lambda d: d['body'].pop('revision'), 'revision'),
    (lambda d: d['body'].update(grasp_index=-1), 'grasp_index'),
    (lambda d: d.update(kind='bid'), 'body'),  # accept body under the bid kind
    (lambda d: d.update(kind='heartbeat', body={
        'cfp_id': None, 'state': 'idle', 'object_id': None, 'role': 'none', 'blocked': False,
        'fault': False, 'position': [1.0]}), 'position'),
    (lambda d: d.update(kind='heartbeat', body={
        'cfp_id': None, 'state': 'idle', 'object_id': None, 'role': 'none', 'blocked': False,
        'fault': False, 'position': ['x', 2.0]}), 'position'),
])
def test_invalid_messages_raise_payload_error(change, where):
    data = _valid()
    change(data)
    with pytest.raises(PayloadError):
        tm.decode(json.dumps(data))


@pytest.mark.parametrize('text', ['', 'not json', '[]', '{"version": 1}', 'NaN',
                                  '{"version": 1, "kind": "done", "sender": "a", "receiver": "*",'
                                  ' "seq": 1, "stamp_s": NaN, "body": {}}'])
def test_garbage_raises_payload_error(text):
    with pytest.raises(PayloadError):
        tm.decode(text)


def test_encode_refuses_nan_and_the_receiver_refuses_a_bad_body():
    for bad in (float('nan'), float('inf'), -float('inf')):
        with pytest.raises(PayloadError, match='NaN or infinite'):
            tm.encode(_message(tm.Bid('c', 'bar1', (1.0, bad))))
    # encode trusts the typed body (no validation twice); the receiver's decode checks it
    for body in (tm.Reject('c', 'bar1', 'because', None),
                 tm.RoleSwitch('c', 'bar1', 'robot1', 'robot2', 'x' * 65)):
        text = tm.encode(_message(body))
        with pytest.raises(PayloadError):
            tm.decode(text)


def test_addressing():
    assert _message(BODIES[0]).is_for('robot9')
    assert _message(BODIES[0], receiver='robot2').is_for('robot2')
    assert not _message(BODIES[0], receiver='robot2').is_for('robot3')


def test_sequence_counter_counts_from_one():
    counter = tm.SequenceCounter()
    assert [counter.take() for _ in range(3)] == [1, 2, 3]


def test_duplicate_filter_sees_copies_but_not_restarts():
    dedup = tm.DuplicateFilter(window=4)
    assert not dedup.is_duplicate('robot1', 1, 0.1)
    assert dedup.is_duplicate('robot1', 1, 0.1)
    assert not dedup.is_duplicate('robot2', 1, 0.1)   # another sender
    assert not dedup.is_duplicate('robot1', 1, 5.0)   # restarted sender: counter began again
    assert dedup.is_duplicate('robot1', 1, 5.0)
    assert not dedup.is_duplicate('robot1', 3, 5.2)   # reordered: 3 before 2
    assert not dedup.is_duplicate('robot1', 2, 5.1)
    for seq in range(4, 10):
        dedup.is_duplicate('robot1', seq, 6.0 + seq)
    assert not dedup.is_duplicate('robot1', 2, 5.1)   # beyond the window: forgotten


def test_what_action_selection_hears_of_the_other_teams():
    # claims: an object in a heartbeat of a claiming phase, for CLAIM_MEMORY_S after the last
    # one; delivered objects for good; positions into the machine's peers; its own ignored
    from omni_mm.agent.behaviour import ActionSelectionParams, BehaviourMachine
    from omni_mm.agent.team_view import CLAIM_MEMORY_S, MAX_PEERS, TeamView
    machine = BehaviourMachine(ActionSelectionParams(search_area_m=(0.0, 0.0, 9.0, 9.0)),
                               'robot1')
    view = TeamView('robot1')

    def heard(now, sender, body):
        view.on_message(now, tm.TeamMessage(sender, '*', 1, now, body), machine)

    heard(1.0, 'robot2', tm.Heartbeat('robot2/bar1/1', 'approach', 'bar1', 'leader', False,
                                      False, (2.0, 3.0)))
    heard(1.0, 'robot3', tm.Heartbeat(None, 'idle', None, 'none', False, False, (5.0, 5.0)))
    heard(1.0, 'robot1', tm.Heartbeat('robot1/bar2/1', 'transport', 'bar2', 'leader', False,
                                      False, (1.0, 1.0)))
    assert view.claimed(1.0 + CLAIM_MEMORY_S) == {'bar1'}
    assert view.claimed(1.1 + CLAIM_MEMORY_S) == frozenset()          # lapsed
    assert set(machine.peers) == {'robot2', 'robot3'}
    assert machine.peers['robot2'].xy == (2.0, 3.0) and machine.peers['robot2'].state == 'approach'
    heard(3.0, 'robot2', tm.Done('robot2/bar1/1', 'bar1'))
    assert view.claimed(100.0) == {'bar1'}                             # delivered: for good
    for k in range(MAX_PEERS):
        heard(10.0, f'r{k}', tm.Heartbeat(None, 'idle', None, 'none', False, False, (0.0, 0.0)))
    assert len(machine.peers) == MAX_PEERS    # over the bound: the silent robot2, robot3 go
    assert 'robot2' not in machine.peers and 'r0' in machine.peers
