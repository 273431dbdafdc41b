# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""The carrying leader: hold, swing, around its team, lead-out and echoes."""

import dataclasses
import math

from behaviour_helpers import (
    at, below, carrying_leader, HELD_BAR, lead_of, LEADER, leading, machine, REACH, snap,
    taking_the_lead, wall_points)
import numpy as np
from omni_mm import msgs
from omni_mm.agent.behaviour import (
    ActionSelectionParams, BehaviourMachine, CarryParams, LeadOutParams)
from omni_mm.params import ConfigError
import pytest


def test_a_first_leader_whose_way_goes_back_through_its_partner_holds_and_reports_it():
    m, out = carrying_leader(goal=(9.0, 1.0))          # the way is through the partner
    assert m.state == 'carry' and out.state['progress_ok'] is False
    assert 'back through the partners' in out.state['reason']
    assert out.reference.xd_d == (0.0, 0.0)
    m, out = carrying_leader(goal=(-5.0, 1.0))         # the way is away from it: leads
    assert out.state['progress_ok'] is True and out.reference.xd_d[0] < -0.05


def test_a_leader_whose_way_goes_back_at_an_angle_swings_the_team_about_the_far_end():
    # the goal 34 degrees off the way back through the partner (cosine 0.83): the leader moves
    # across the object's axis toward the way's side (+y), turning the object about its far
    # end; it does not hold, nor report blocked, nor push its partner (no motion along +x)
    m = machine(carry=CarryParams(plan=False))
    out = leading(m, goal=(9.0, 5.0))[-1]
    assert m.state == 'carry' and out.state['progress_ok'] is True
    assert 'swinging' in out.state['reason'] and lead_of(m).swinging
    assert out.reference.xd_d[1] > 0.05
    pos, back, way = np.array([3.0, 1.0]), np.array([1.0, 0.0]), np.array([4.6, 2.6])
    heading = m.states['carry']._swing(1.4, snap(t=1.4, pose=(3.0, 1.0, 0.0)), way, back) - pos
    assert heading[0] == pytest.approx(0.0, abs=1e-12) and heading[1] > 0.0   # across only
    # the goal on the other side: down (the area reaching below, else the arc leaves it)
    for area, swings in (((0.0, -5.0, 10.0, 10.0), True), ((0.0, 0.0, 10.0, 10.0), False)):
        m = BehaviourMachine(ActionSelectionParams(search_area_m=area,
                                                   carry=CarryParams(plan=False)), 'robot1')
        below = leading(m, goal=(9.0, -3.0))[-1]
        assert lead_of(m).swinging is swings and (below.reference.xd_d[1] < -0.05) is swings
    # carry.swing_cos at carry.back_cos: never; straight back: holds (the way through the partner)
    for m, goal in ((machine(carry=CarryParams(plan=False, swing_cos=0.7)), (9.0, 5.0)),
                    (machine(carry=CarryParams(plan=False)), (9.0, 1.5))):
        out = leading(m, goal=goal)[-1]
        assert out.state['progress_ok'] is False and out.reference.xd_d == (0.0, 0.0)
        assert 'back through the partners' in out.state['reason']


def test_a_leader_whose_way_goes_straight_back_holds_before_and_after_a_switch():
    # the goal straight behind the partner (the way through it, cosine 1): the leader holds
    # and reports blocked (the lead changes hands), with room to swing on both sides, before
    # and after a change of leader, with or without shared echoes
    for m, took_over in ((below(carry=CarryParams(plan=False)), False),
                         (below(carry=CarryParams(plan=False)), True),
                         (below(carry=CarryParams(plan=False, share_echoes_s=0.0)), True)):
        out = leading(m, goal=(9.0, 1.0), took_over=took_over)[-1]
        assert out.state['progress_ok'] is False and out.reference.xd_d == (0.0, 0.0)
        assert 'back through the partners' in out.state['reason'] and not lead_of(m).swinging


def test_after_a_switch_a_leader_that_cannot_swing_plans_around_its_own_team_before_holding():
    # the way to the goal goes back along the object at an angle (its plan runs beside the
    # bar, through where the partner stands: the team has no echoes) and a wall 1.4 m above
    # the leader is on the swing's arc. Once the lead has changed hands the leader plans
    # again with its team (the object to the far carrier) as echoes, and leads away from
    # the partner (-x) round the wall; before any switch it holds as before (the role switch)
    def lead(took_over, partners=('robot2',), led_out=False, **params):
        m = below(**params)
        m.step(0.0, snap(pose=(3.0, 1.0, 0.0)))
        m.m.echo_map.add(0.9, [(x, 2.4) for x in np.arange(2.7, 3.41, 0.1)])
        return m, leading(m, goal=(9.0, 5.0), took_over=took_over, steps=6,
                          partners=partners, led_out=led_out)[-1]

    m, out = lead(True)
    assert lead_of(m).around_team and out.state['progress_ok'] is True
    assert out.state['reason'] == 'leading to the goal (planned around the team)'
    assert out.reference.xd_d[0] < -0.05                 # away from the partner, not into it
    assert all(abs(y - 1.0) > 0.6 or x < 3.0 for x, y in m.m.keeper.path[1:])   # off the team
    # nor in the lead that began with its lead-out: the old leader, still at the pen's
    # mouth, would be pushed back into the pen as the new leader went round it (a stalled
    # lead-out); it holds and the lead goes back to the old leader
    for m, out in (lead(False), lead(True, carry=CarryParams(team_keep_off_m=0.0)),
                   lead(True, partners=('robot2', 'robot3')),    # (a pair only)
                   lead(True, led_out=True)):
        assert not lead_of(m).around_team and out.state['progress_ok'] is False
        assert 'back through the partners' in out.state['reason']
    # a new lead (after the role handed over and back) begins without it
    m, _ = lead(True)
    m._go(2.0, 'comply', 'role switched to follower')
    m._go(2.1, 'carry', 'role switched to leader')
    assert not lead_of(m).around_team


def test_a_path_keeper_plans_around_extra_cells_taken_as_echoes():
    from omni_mm.agent.local_map import EchoMap, PathKeeper
    em = EchoMap((0.0, 0.0, 6.0, 6.0), 0.2, 0.4, 100.0)
    keeper = PathKeeper(1.0, 0.75)
    assert keeper.update(0.0, em, (1.0, 3.0), (5.0, 3.0)) is None      # straight: no path
    wall = em.zone_mask([((3.0, 1.5), (3.0, 4.5), 0.1)])
    path = keeper.update(2.0, em, (1.0, 3.0), (5.0, 3.0), wall)
    assert path is not None and min(abs(y - 3.0) for x, y in path if abs(x - 3.0) < 0.2) > 1.5
    assert not em.seen.max() > 0.0                       # the memory itself is untouched
    # given as a callable, the cells are built only when a plan is made (once a period)
    keeper, calls = PathKeeper(1.0, 0.75), []

    def cells():
        calls.append(1)
        return wall
    for t in np.arange(0.0, 3.0, 0.1):
        lazy = keeper.update(float(t), em, (1.0, 3.0), (5.0, 3.0), cells)
    assert len(calls) == 3 and lazy == path


def test_a_swing_needs_its_arc_free_and_stops_when_the_way_does_not_turn():
    # a wall 0.8 m above the leader, on the side it would swing to: it holds
    m = machine(carry=CarryParams(plan=False))
    m.step(0.0, snap(pose=(3.0, 1.0, 0.0)))
    m.m.echo_map.add(0.9, [(x, 1.8) for x in np.arange(2.0, 4.01, 0.1)])
    out = leading(m, goal=(9.0, 5.0))[-1]
    assert out.state['progress_ok'] is False and not lead_of(m).swinging
    # free, but the robot does not move (something the sonar missed): the way does not turn,
    # and after motion.progress_window_s the swing stops and the leader holds (the lead changes
    # hands)
    m = machine(carry=CarryParams(plan=False))
    window = m.params.motion.progress_window_s
    outs = leading(m, goal=(9.0, 5.0), steps=int((window + 1.0) / 0.1))
    assert 'swinging' in outs[0].state['reason']
    assert outs[-1].state['progress_ok'] is False and not lead_of(m).swinging
    assert 'back through the partners' in outs[-1].state['reason']


def test_a_leader_does_not_drag_the_object_across_an_obstacle_it_turns_round():
    # the leader (3, 1) leads bar1 (partner at +x, its platform about (5.8, 1)) up toward
    # (3, 9). A wall at x = 4.6 from y = 1.9 up stands beside the object (0.9 m off its axis):
    # leading up now would put the wall between the leader and its partner (the object and
    # the partner's platform, carry.straddle_half_width_m each side, dragged across its end)
    def lead(*walls, partners=('robot2',), **carry):
        m = machine(carry=CarryParams(plan=False, **carry))
        m.step(0.0, snap(pose=(3.0, 1.0, 0.0)))
        for wall in walls:
            m.m.echo_map.add(0.9, wall)
        return m, leading(m, goal=(3.0, 9.0), partners=partners)[-1]

    beside = wall_points(4.6, 1.9, 3.5)
    m, out = lead()                                     # nothing there: leads up
    assert out.state['progress_ok'] is True and out.reference.xd_d[1] > 0.05
    assert out.state['reason'] == 'leading to the goal'
    m, out = lead(beside)                               # pulls the team straight out first
    assert out.state['progress_ok'] is True
    assert out.reference.xd_d[0] < -0.05 and abs(out.reference.xd_d[1]) < 0.02
    assert 'pulling the team straight out' in out.state['reason']
    m, out = lead(beside, straddle_check_m=0.0)         # the check off: leads up as before
    assert out.reference.xd_d[1] > 0.05 and out.state['reason'] == 'leading to the goal'
    m, out = lead(beside, partners=('robot2', 'robot3'))   # three carriers: no check
    assert out.reference.xd_d[1] > 0.05 and out.state['reason'] == 'leading to the goal'
    m, out = lead(beside, wall_points(1.7, 0.2, 2.0))        # no room behind it: leads as before
    assert out.state['progress_ok'] is True and out.reference.xd_d[1] > 0.05
    assert out.state['reason'] == 'leading to the goal'
    m, out = lead(wall_points(4.6, 0.4, 3.5))         # already across the wall: no help here
    assert out.state['progress_ok'] is True and out.reference.xd_d[1] > 0.05
    m, out = lead(beside, straddle_half_width_m=0.0)    # a thin band slips past the wall's end
    assert out.reference.xd_d[1] > 0.05 and out.state['reason'] == 'leading to the goal'
    # the wall seen by the partner only (kept apart from the leader's echo memory, not
    # planned over): the check reads it too, and the leader pulls out first
    m = machine(carry=CarryParams(plan=False))
    leading(m, goal=(3.0, 9.0), steps=1)
    m.m.team_grasps = HELD_BAR.grasp_points
    assert m.add_shared_echoes(0.9, 'bar1', beside) == len(beside)
    assert not m.m.echo_map.seen.max() > 0.0
    out = leading(m, goal=(3.0, 9.0))[-1]
    assert 'pulling the team straight out' in out.state['reason']
    assert out.reference.xd_d[0] < -0.05 and abs(out.reference.xd_d[1]) < 0.02
    # ... for carry.partner_echo_memory_s only: 10 s later the leader leads up
    out = leading(m, goal=(3.0, 9.0), t0=11.0)[-1]
    assert out.reference.xd_d[1] > 0.05 and out.state['reason'] == 'leading to the goal'
    # with hysteresis: 0.9 m further out (wall 2.5 m ahead of the leader, object 1.6 m) the
    # way 1 m ahead is clear, 1.5 m ahead it is not: a leader that was pulling out goes on
    m, _ = lead(beside)
    here = snap(t=2.0, pose=(2.1, 1.0, 0.0), objects=[HELD_BAR])
    way, back = np.array([2.1, 9.0]), np.array([1.0, 0.0])
    assert lead_of(m).straddling
    assert m.states['carry']._straddle(2.0, here, way, back) == pytest.approx((1.1, 1.0))
    lead_of(m).straddling = False
    assert m.states['carry']._straddle(2.0, here, way, back) is None and not lead_of(m).straddling
    with pytest.raises(ConfigError):
        ActionSelectionParams(carry=CarryParams(straddle_check_m=-1.0))


def test_echo_cells_grown_by_one_cell_close_a_diagonal_wall():
    # a wall at 45 degrees, one echo per cell: a sampled line could pass between two diagonal
    # neighbours; the grown cells (occupied) do not let it, the inflated map is not needed
    from omni_mm.agent.local_map import EchoMap
    grid = EchoMap((0.0, 0.0, 4.0, 4.0), 0.2, 0.5, 100.0)
    grid.add(0.0, [(1.0 + 0.2 * k + 0.1, 1.0 + 0.2 * k + 0.1) for k in range(10)])
    occ = grid.occupied(0.0)
    assert int(occ.sum()) > 10 and bool(occ[grid.cell((1.1, 1.1))])
    across = ((1.05, 2.95), (3.05, 0.95))       # through the corner two wall cells share
    assert grid.line_free(0.0, *across, grid.seen >= 0.0)              # the raw cells: slips
    assert not grid.line_free(0.0, *across, occ)
    assert grid.line_free(0.0, (0.3, 3.5), (0.3, 0.3), occ)           # beside it
    assert not bool(occ[grid.cell((3.6, 0.4))])
    assert not grid.occupied(200.0).any()                              # forgotten


def test_a_robot_taking_over_the_lead_first_leads_the_team_away_from_its_partners():
    m = machine(carry=CarryParams(plan=False), lead_out=LeadOutParams(distance_m=2.0))
    out, leader = taking_the_lead(m, goal=(9.0, 5.0))
    view = HELD_BAR
    assert m.state == 'carry' and lead_of(m).lead_out == pytest.approx((1.0, 1.0))
    assert out.reference.xd_d[0] < -0.05 and 'away from the partners' in m.m.reason
    assert lead_of(m).led_out
    # the lead coming back to it later in the same transport: no second lead-out
    m.step(1.2, snap(t=1.2, pose=(3.0, 1.0, 0.0), objects=[view]),
           dataclasses.replace(leader, role='follower'))
    assert m.state == 'comply'
    m.step(1.3, snap(t=1.3, pose=(3.0, 1.0, 0.0), objects=[view]), leader)
    assert m.state == 'carry' and not lead_of(m).led_out
    m.step(1.4, snap(t=1.4, pose=(3.0, 1.0, 0.0), objects=[view]), leader)
    assert m.state == 'carry' and lead_of(m).lead_out is None


def test_a_new_leader_hands_the_lead_back_once_it_has_led_the_team_out():
    # the lead-out toward (1, 1) reached: the new leader holds and reports blocked (the lead
    # goes back to the old leader)
    m = machine(carry=CarryParams(plan=False), lead_out=LeadOutParams(distance_m=2.0))
    _, leader = taking_the_lead(m, goal=(9.0, 9.0))
    assert lead_of(m).lead_out == pytest.approx((1.0, 1.0))
    out = m.step(1.2, snap(t=1.2, pose=(1.1, 1.0, 0.0), ee=(1.1 + REACH, 1.0),
                           objects=[HELD_BAR]), leader)
    assert m.state == 'carry' and lead_of(m).lead_out is None
    assert out.state['progress_ok'] is False and out.reference.xd_d == (0.0, 0.0)
    assert 'the lead goes back' in out.state['reason']
    m._go(1.3, 'comply', 'role switched to follower')
    m._go(1.4, 'carry', 'role switched to leader')
    assert not lead_of(m).handing_back


@pytest.mark.parametrize('turn_deg, expected', [
    (45.0, (3.0 - 1.5 * math.sqrt(2.0), 1.0 + 1.5 * math.sqrt(2.0))),
    (0.0, (0.6, 1.0))])
def test_a_lead_out_toward_the_worlds_edge_turns_into_free_space(turn_deg, expected):
    # the new leader 3 m from the area's left edge, its partner to the east: 3 m straight out
    # is x = 0, outside the area margin (map.inflate_m 0.55): a lead-out straight out would
    # stall against the wall with the old leader still in what blocked it. The smallest turn
    # whose way stays free for 3 m: 45 degrees, away from the bottom edge (y = 1 is 0.45 m
    # inside the margin: turned toward it the way leaves the area at once); not turned, the
    # way as far as it is free (0.2 m samples: x = 0.6)
    m = machine(carry=CarryParams(plan=False),
                lead_out=LeadOutParams(distance_m=3.0, turn_deg=turn_deg))
    out, _ = taking_the_lead(m, goal=(9.0, 5.0))
    assert m.state == 'carry' and 'away from the partners' in m.m.reason
    assert lead_of(m).lead_out == pytest.approx(expected)
    assert out.reference.xd_d[0] < -0.05
    assert m._place_free(np.array(lead_of(m).lead_out), m._blocked())
    with pytest.raises(ConfigError, match='lead_out.turn_deg'):
        ActionSelectionParams(lead_out=LeadOutParams(turn_deg=120.0))


def test_the_state_tells_the_point_the_platform_heads_for():
    # the lead-out point, then the swing point; a holding leader aims where it stands; a
    # machine without data aims nowhere
    m = machine(carry=CarryParams(plan=False), lead_out=LeadOutParams(distance_m=2.0))
    out, leader = taking_the_lead(m, goal=(9.0, 5.0))
    assert out.state['aim'] == pytest.approx([1.0, 1.0])
    msgs.encode('behaviour_state', out.state)   # valid against its schema
    lead_of(m).lead_out = None
    out = m.step(1.2, snap(t=1.2, pose=(3.0, 1.0, 0.0), objects=[HELD_BAR]), leader)
    # (the way to the goal goes back at an angle: the swing across the axis, the goal's side)
    assert 'swinging' in out.state['reason'] and out.state['aim'][1] > 1.5
    m, out = carrying_leader(goal=(9.0, 1.0))   # holds: its way goes through the partner
    assert out.state['progress_ok'] is False and out.state['aim'] == pytest.approx([3.0, 1.0])
    m = machine()
    assert m.step(0.0, snap(t=0.0), None).state['aim'] is not None   # the search's way
    out = m.step(0.1, snap(t=0.1, ok=False), None)                    # no data: holds, no aim
    assert m.state == 'wait_data' and out.state['aim'] is None
    msgs.encode('behaviour_state', out.state)


@pytest.mark.parametrize('moving', [False, True])
def test_a_lead_out_that_makes_no_progress_ends(moving):
    # the new leader leads out 2 m toward (1, 1); held where it is (a wall in the way) it
    # ends the lead-out after motion.progress_window_s and hands the lead back; moving out it keeps
    # it (no swing: the goal lies 34 degrees off the way back)
    m = machine(carry=CarryParams(plan=False, swing_cos=0.7),
                lead_out=LeadOutParams(distance_m=2.0))
    _, leader = taking_the_lead(m, goal=(9.0, 5.0))
    assert lead_of(m).lead_out == pytest.approx((1.0, 1.0))
    window = m.params.motion.progress_window_s
    reasons = []
    for t in np.arange(1.2, 1.2 + window + 0.5, 0.1):
        x = 3.0 - (0.1 * (t - 1.1) if moving else 0.0)        # 0.1 m/s out, or held
        out = m.step(float(t), snap(t=float(t), pose=(x, 1.0, 0.0), ee=(x + REACH, 1.0),
                                    objects=[HELD_BAR]), leader)
        reasons.append(m.m.reason)
    assert m.state == 'carry'
    if moving:
        assert lead_of(m).lead_out is not None and out.reference.xd_d[0] < 0.0
        return
    # then it hands the lead back: it holds (and the partner will lead)
    assert lead_of(m).lead_out is None and 'away from the partners' in reasons[0]
    assert out.state['progress_ok'] is False and out.reference.xd_d == (0.0, 0.0)
    assert 'the lead goes back' in reasons[-1]


def _carrier(name, state, grasp_index, pose, **carry):
    carry.setdefault('share_echoes_s', 1.0)
    m = BehaviourMachine(ActionSelectionParams(search_area_m=(0.0, 0.0, 10.0, 10.0),
                                               carry=CarryParams(plan=False, **carry)), name)
    gp = HELD_BAR.grasp_points[grasp_index]
    at(m, state, object_id='bar1', grasp_index=grasp_index, grasp_point=gp,
       object_centre=(4.4, 1.0), grasped=True)
    return m, pose


def _carry_step(m, t, pose, role, echoes=()):
    task = dataclasses.replace(LEADER, role=role, goal=(9.0, 9.0),
                               grasp_index=0 if pose[0] < 4.4 else 1,
                               grasp_point=(3.6, 1.0) if pose[0] < 4.4 else (5.2, 1.0),
                               partners=('robot2',) if role == 'leader' else ('robot1',))
    view = dataclasses.replace(snap(t=t, pose=pose, objects=[HELD_BAR]), echoes=tuple(echoes))
    return m.step(t, view, task)


def test_a_carrier_shares_the_echoes_it_saw_and_its_partner_remembers_them():
    # the leader (left end) sees a wall at x = 7.1 ahead of its partner and, 0.4 m from the
    # partner's grasp point, the partner itself (not remembered, not shared). Its partner
    # (right end, complying) sees nothing: after the message the wall is in its memory of the
    # partners' echoes, and it sends nothing on (only what it saw itself travels)
    wall = [(7.1, round(0.1 + 0.2 * k, 3)) for k in range(10)]   # one per cell
    a, pa = _carrier('robot1', 'carry', 0, (3.0, 1.0, 0.0))
    b, pb = _carrier('robot2', 'comply', 1, (5.8, 1.0, math.pi))
    _carry_step(a, 1.0, pa, 'leader', echoes=wall + [(5.5, 1.3)])
    _carry_step(b, 1.0, pb, 'follower')
    assert a.state == 'carry' and b.state == 'comply'
    shared = a.take_shared_echoes()
    assert shared is not None and shared[0] == 'bar1'
    assert sorted(shared[1]) == sorted(wall)
    assert a.take_shared_echoes() is None            # taken: nothing new since
    assert b.m.partner_map is None
    # a NaN point and one on this robot (within carry.mask_m of its grasp point) are dropped
    added = b.add_shared_echoes(1.1, 'bar1', list(shared[1]) + [(math.nan, 1.0), (5.0, 1.2)])
    assert added == len(wall)
    pm = b.m.partner_map
    assert pm.occupied(1.1)[pm.cell((7.1, 1.1))] and not pm.seen[pm.cell((5.0, 1.2))] > 0.0
    _carry_step(b, 1.2, pb, 'follower')
    assert b.take_shared_echoes() is None


def test_shared_echoes_are_kept_apart_and_forgotten_sooner():
    # the partner's echoes do not enter the echo memory paths are planned over;
    # they are kept apart for carry.partner_echo_memory_s. Only those near this robot's own grasp
    # point are dropped: a wall beside the sender is kept (it is what the straddle check is
    # for), and the sender left its partners out itself
    b, pb = _carrier('robot2', 'comply', 1, (5.8, 1.0, math.pi))
    _carry_step(b, 1.0, pb, 'follower')
    wall = [(7.1, 1.5), (3.3, 1.8), (5.0, 1.3)]   # beyond; 0.86 m from the sender's grasp
    assert b.add_shared_echoes(1.1, 'bar1', wall + [(math.nan, 1.0)]) == 2
    assert not b.m.echo_map.seen.max() > 0.0
    pm = b.m.partner_map
    occ = pm.occupied(1.1)
    assert occ[pm.cell((7.1, 1.5))] and occ[pm.cell((3.3, 1.8))]
    assert not pm.seen[pm.cell((5.0, 1.3))] > 0.0     # 0.33 m from its own grasp point (5.2, 1)
    assert pm.occupied(11.0)[pm.cell((7.1, 1.5))] and not pm.occupied(11.2).any()
    with pytest.raises(ConfigError):
        ActionSelectionParams(carry=CarryParams(partner_echo_memory_s=0.0))


def test_shared_echoes_are_ignored_for_another_object_outside_a_transport_or_when_off():
    wall = [(7.0, 1.0)]
    b, pb = _carrier('robot2', 'comply', 1, (5.8, 1.0, math.pi))
    _carry_step(b, 1.0, pb, 'follower')
    assert b.add_shared_echoes(1.1, 'bar2', wall) == 0
    b.m.state = 'search'
    assert b.add_shared_echoes(1.1, 'bar1', wall) == 0
    off, po = _carrier('robot2', 'comply', 1, (5.8, 1.0, math.pi), share_echoes_s=0.0)
    _carry_step(off, 1.0, po, 'follower', echoes=wall)
    assert off.add_shared_echoes(1.1, 'bar1', wall) == 0
    assert off.take_shared_echoes() is None
