# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""The behaviour state machine: the transition table, announcements, grasps (no ROS)."""

import dataclasses
import math

from behaviour_helpers import (
    approach_memory, at, bar, DONE, FOLLOWER, GRASP, lead_of, LEADER, machine, REACH, RELEASE,
    snap, TAKEN_END)
import numpy as np
from omni_mm import msgs
from omni_mm.agent.behaviour import (
    ActionSelectionParams, GraspParams, MotionParams, STATES, TRANSITIONS)
from omni_mm.params import ConfigError, load_node_params
from omni_mm.resources import config_path
import pytest


# (case, overrides, start state, memory fields, snapshot kwargs, assignment, expected state,
#  expected mode, grasp request)
TABLE = [
    ('no data waits', {}, 'wait_data', {}, {'ok': False}, None, 'wait_data', 'idle', None),
    ('data -> search', {}, 'wait_data', {}, {}, None, 'search', 'kinematic', None),
    ('goal -> fix target', {'goal_xy': (8.0, 8.0)}, 'wait_data', {}, {}, None,
     'fix_target', 'kinematic', None),
    ('at goal -> done', {'goal_xy': (1.1, 1.0)}, 'fix_target', {}, {}, None, 'done',
     'kinematic', None),
    ('object seen -> approach', {}, 'search', {}, {'objects': [bar()]}, None, 'approach',
     'kinematic', None),
    ('all ends taken: keep searching', {}, 'search', {},
     {'objects': [bar(taken=(True, True))]}, None, 'search', 'kinematic', None),
    ('end reached -> at_end', {}, 'approach', TAKEN_END,
     {'pose': (3.6, 1.0, 0.0), 'objects': [bar()]}, None, 'at_end', 'kinematic', None),
    ('end taken by another -> search', {}, 'approach', TAKEN_END,
     {'objects': [bar(taken=(True, False))]}, None, 'search', 'kinematic', None),
    ('team grasp -> grasp (request)', {}, 'at_end', TAKEN_END,
     {'pose': (3.6, 1.0, 0.0), 'objects': [bar()]}, GRASP, 'grasp', 'kinematic', True),
    ('grasped, leader -> carry', {}, 'grasp', dict(TAKEN_END, grasped=True),
     {'pose': (3.6, 1.0, 0.0), 'objects': [bar()]}, LEADER, 'carry', 'kinematic', None),
    ('grasped, follower -> comply', {}, 'grasp', dict(TAKEN_END, grasped=True),
     {'pose': (3.6, 1.0, 0.0), 'objects': [bar()]}, FOLLOWER, 'comply', 'comply', None),
    ('role switch follower -> leader', {}, 'comply', dict(TAKEN_END, grasped=True),
     {'pose': (3.6, 1.0, 0.0), 'objects': [bar()]}, LEADER, 'carry', 'kinematic', None),
    ('team release -> release (request)', {}, 'carry', dict(TAKEN_END, grasped=True),
     {'pose': (3.6, 1.0, 0.0)}, RELEASE, 'release', 'kinematic', False),
    ('released, stepped back -> resume search', {}, 'release',
     dict(TAKEN_END, grasped=False, release_back=(0.0, (1.0, 1.0))), {}, DONE,
     'search', 'kinematic', None),
    ('released, not stepped back yet -> release', {}, 'release',
     dict(TAKEN_END, grasped=False), {}, DONE, 'release', 'kinematic', None),
    ('assigned while searching -> approach', {}, 'search', {}, {'objects': [bar()]},
     dataclasses.replace(LEADER, phase='approach', grasp_index=1, grasp_point=(5.8, 1.0)),
     'approach', 'kinematic', None),
    ('light object alone -> grasp', {'delivery_goal_xy': (9.0, 9.0)}, 'at_end', TAKEN_END,
     {'pose': (3.6, 1.0, 0.0), 'objects': [bar(carriers=1)]}, None, 'grasp', 'kinematic', True),
    ('lone carry delivered -> release', {'delivery_goal_xy': (5.0, 1.0)}, 'carry',
     dict(TAKEN_END, grasped=True), {'objects': [bar(carriers=1)]}, None, 'release',
     'kinematic', False),
    ('stale while carrying -> wait_data', {}, 'carry', dict(TAKEN_END, grasped=True),
     {'ok': False}, LEADER, 'wait_data', 'idle', None),
    ('dynamic mode selected', {'control_mode': 'dynamic'}, 'wait_data', {}, {}, None,
     'search', 'dynamic', None),
]


@pytest.mark.parametrize('case, overrides, start, memory, view, assignment, state, mode, grasp',
                         TABLE, ids=[row[0] for row in TABLE])
def test_transition_table(case, overrides, start, memory, view, assignment, state, mode,
                          grasp):
    m = at(machine(**overrides), start, **memory)
    decision = m.step(0.1, snap(t=0.1, **view), assignment)
    assert m.state == state, m.m.reason
    assert decision.reference.mode == mode
    assert decision.grasp_request == grasp
    msgs.encode('behaviour_state', decision.state)
    msgs.encode('reference', decision.reference.to_payload(0.1, m.state))


def test_every_state_is_in_the_schema():
    assert set(STATES) == set(msgs.schema('behaviour_state')['properties']['state']['enum'])


def test_announces_once_at_the_end():
    m = machine()
    first = m.step(0.0, snap(objects=[bar()]))
    assert m.state == 'approach' and first.announce is None
    d = m.step(0.1, snap(t=0.1, pose=(3.6, 1.0, 0.0), objects=[bar()]))
    assert m.state == 'at_end'
    assert d.announce['object_id'] == 'bar1' and d.announce['grasp_index'] == 0
    d = m.step(0.2, snap(t=0.2, pose=(3.6, 1.0, 0.0), objects=[bar()]))
    assert d.announce is None


def test_grasp_request_retried_then_result_recorded():
    m = at(machine(grasp=GraspParams(retry_s=1.0)), 'grasp', **TAKEN_END)
    view = {'pose': (3.6, 1.0, 0.0), 'objects': [bar()]}
    assert m.step(0.1, snap(t=0.1, **view), GRASP).grasp_request is True
    assert m.step(0.5, snap(t=0.5, **view), GRASP).grasp_request is None
    assert m.step(1.2, snap(t=1.2, **view), GRASP).grasp_request is True
    m.on_grasp_result(1.3, True, True)
    m.step(1.4, snap(t=1.4, **view), LEADER)
    assert m.state == 'carry'


def test_reference_moves_toward_target_and_stays_near_the_end_effector():
    m = machine(goal_xy=(9.0, 1.0), motion=MotionParams(cruise_speed_mps=0.5, lead_max_m=0.3))
    m.step(0.0, snap())
    ref = m.step(1.0, snap(t=1.0)).reference
    ee = np.array(snap().ee)
    lead = np.array(ref.x_d) - ee
    assert lead[0] > 0.0 and abs(lead[1]) < 1e-9
    assert np.linalg.norm(lead) <= 0.3 + 1e-9
    np.testing.assert_allclose(ref.xd_d, (0.5, 0.0), atol=1e-9)


def test_runtime_goal_change_restarts_the_task():
    m = machine()
    m.step(0.0, snap())
    assert m.state == 'search'
    m.set_params(dataclasses.replace(m.params, goal_xy=(3.0, 3.0)))
    m.step(0.1, snap(t=0.1))
    assert m.state == 'fix_target'


def test_yaml_validates_and_bad_values_named():
    params = load_node_params(ActionSelectionParams, config_path('action_selection.yaml'),
                              'action_selection')
    assert params.period_s > 0
    with pytest.raises(ConfigError, match='goal_xy'):
        ActionSelectionParams(goal_xy=(1.0,))
    with pytest.raises(ConfigError, match='control_mode'):
        ActionSelectionParams(control_mode='fast')


def test_platform_led_reference_keeps_the_platform_on_its_way_when_the_heading_turns():
    m = machine(goal_xy=(9.0, 1.0))
    m.step(0.0, snap(pose=(1.0, 1.0, 0.0)))
    assert m.state == 'fix_target'
    # the heading reference turns by 90 degrees (a goal to the left): the end-effector
    # reference swings around the platform, the platform reference stays next to the platform
    m.params = dataclasses.replace(m.params, goal_xy=(1.0, 9.0))
    d = m.step(0.05, snap(t=0.05, pose=(1.0, 1.0, 0.0)))
    x_d, offset = np.array(d.reference.x_d), np.array(d.reference.base_offset)
    base_ref = x_d + offset
    assert np.linalg.norm(base_ref - np.array([1.0, 1.0])) <= m.params.motion.lead_max_m + 1e-9
    assert d.reference.theta_d == pytest.approx(math.pi / 2.0)
    assert x_d[1] - 1.0 == pytest.approx(REACH, abs=0.05)    # the arm points to the new way


def test_speed_drops_near_echoes_but_not_to_zero():
    m = machine(goal_xy=(9.0, 1.0), motion=MotionParams(slow_range_m=0.8, min_speed_ratio=0.4))
    assert m._speed_ratio(snap(closest=None)) == 1.0
    assert m._speed_ratio(snap(closest=0.4)) == pytest.approx(0.5)
    assert m._speed_ratio(snap(closest=0.05)) == pytest.approx(0.4)


def test_an_assignment_hears_its_partners_on_its_own_object_only():
    a = dataclasses.replace(LEADER, partners=('robot2',))
    assert a.from_partner('robot2', 'bar1')
    assert not a.from_partner('robot3', 'bar1') and not a.from_partner('robot2', 'bar2')


def test_a_set_up_puts_the_memory_where_its_state_keeps_it():
    m = machine()
    m.set_up('carry', object_id='bar1', lead_out=(1.0, 1.0), approach_side=-1.0)
    assert m.state == 'carry' and m.m.object_id == 'bar1'
    assert lead_of(m).lead_out == (1.0, 1.0) and lead_of(m).sub_state == 'lead_out'
    assert approach_memory(m).approach_side == -1.0 and not hasattr(m.m, 'lead_out')
    with pytest.raises(AttributeError, match='no_such_field'):
        m.set_up('carry', no_such_field=1)
    with pytest.raises(ValueError):
        m.set_up('flying')


def test_every_state_but_the_unused_ones_has_a_rule_out_of_it():
    # the transition table names only known states, and every state the machine enters is
    # left by some rule (done: a team's assignment), but avoid (its step resumes)
    named = {s for states, _ in TRANSITIONS if states != STATES for s in states}
    entered = set(STATES) - {'idle', 'stopped', 'avoid'}
    assert named <= set(STATES) and entered <= named
