# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Set-ups shared by the behaviour machine tests: snapshots, a machine in a state."""

import dataclasses
import math

from omni_mm.agent.behaviour import (
    ActionSelectionParams, Assignment, BehaviourMachine, CarryParams)
from omni_mm.agent.perception import ObjectView, PerceptionSnapshot


INF = math.inf


SECTORS = 36


REACH = 0.6   # end effector ahead of the platform centre in these synthetic snapshots


def snap(t=0.0, pose=(1.0, 1.0, 0.0), ee=None, ok=True, objects=(), closest=None,
         bearing=None, sectors=None):
    """Return a synthetic perception snapshot (end effector REACH ahead of the platform)."""
    if ee is None:
        ee = (pose[0] + REACH * math.cos(pose[2]), pose[1] + REACH * math.sin(pose[2]))
    return PerceptionSnapshot(
        stamp_s=t, robot='robot1', ok=ok, stale=() if ok else ('odom',),
        ages={'odom': 0.0, 'joint_states': 0.0, 'sonar': 0.0, 'detections': 0.0},
        pose=pose, twist=(0.0, 0.0, 0.0), q_arm=(0.0, 0.0), qd_arm=(0.0, 0.0), ee=ee,
        f_obs=(0.0, 0.0), closest_range_m=closest, closest_bearing_rad=bearing,
        sector_ranges=tuple(sectors) if sectors else (INF,) * SECTORS, free_range_m=1.2,
        objects=tuple(objects))


def bar(taken=(False, False), carriers=2, centre=(5.0, 1.0)):
    """Return a 1.6 m bar along x with its ends as grasp points."""
    ends = ((centre[0] - 0.8, centre[1]), (centre[0] + 0.8, centre[1]))
    return ObjectView(object_id='bar1', pose=(centre[0], centre[1], 0.0), carriers=carriers,
                      grasp_points=ends, taken=taken, age_s=0.0, distance_m=4.0,
                      nearest_free=next((i for i, tk in enumerate(taken) if not tk), None))


END0 = (4.2, 1.0)


def lead_of(m):
    """Return the carrying leader's memory of ``m``."""
    return m.states['carry'].lead


def approach_memory(m):
    """Return the approach's memory of ``m``."""
    return m.states['approach'].mem


def machine(**overrides):
    params = ActionSelectionParams(search_area_m=(0.0, 0.0, 10.0, 10.0), **overrides)
    return BehaviourMachine(params, 'robot1')


def at(m, state, **fields):
    """Force the machine into ``state`` (test set-up), then return it."""
    m.step(0.0, snap())
    m.set_up(state, **fields)
    return m


LEADER = Assignment(object_id='bar1', grasp_index=0, grasp_point=END0, role='leader',
                    partners=('robot2',), goal=(9.0, 9.0), phase='transport')


FOLLOWER = dataclasses.replace(LEADER, role='follower')


GRASP = dataclasses.replace(LEADER, phase='grasp')


RELEASE = dataclasses.replace(LEADER, phase='release')


DONE = dataclasses.replace(LEADER, phase='done')


TAKEN_END = {'object_id': 'bar1', 'grasp_index': 0, 'grasp_point': END0,
             'object_centre': (5.0, 1.0)}


# ------------------------------------------------------------------ planning over the echoes
def wall_points(x, y0, y1, step=0.1):
    return [(x, y0 + k * step) for k in range(int(round((y1 - y0) / step)) + 1)]


#: a bar lifted by two carriers, centred at (4.4, 1) along x: ends (3.6, 1) and (5.2, 1)
HELD_BAR = ObjectView(object_id='bar1', pose=(4.4, 1.0, 0.0), carriers=2,
                      grasp_points=((3.6, 1.0), (5.2, 1.0)), taken=(True, True), age_s=0.0,
                      distance_m=1.4, nearest_free=None)


def carrying_leader(goal, **memory):
    # this robot holds the left end (3.6, 1) of a bar centred at (4.4, 1): its partner is at +x
    m = machine(carry=CarryParams(plan=False))
    fields = {'object_id': 'bar1', 'grasp_index': 0, 'grasp_point': (3.6, 1.0),
              'object_centre': (4.4, 1.0), 'grasped': True}
    fields.update(memory)
    at(m, 'carry', **fields)
    view = HELD_BAR
    leader = dataclasses.replace(LEADER, goal=goal, grasp_point=(3.6, 1.0))
    out = None
    for k in range(4):
        out = m.step(1.0 + 0.1 * k, snap(t=1.0 + 0.1 * k, pose=(3.0, 1.0, 0.0),
                                         objects=[view]), leader)
    return m, out


def leading(m, goal, t0=1.0, steps=4, pose=(3.0, 1.0, 0.0), partners=('robot2',),
            **memory):
    """Step ``m``, leading bar1 (left end, partner at +x) toward ``goal``; return the outputs."""
    at(m, 'carry', object_id='bar1', grasp_index=0, grasp_point=(3.6, 1.0),
       object_centre=(4.4, 1.0), grasped=True, **memory)
    leader = dataclasses.replace(LEADER, goal=goal, grasp_point=(3.6, 1.0), partners=partners)
    return [m.step(t0 + 0.1 * k, snap(t=t0 + 0.1 * k, pose=pose, objects=[HELD_BAR]), leader)
            for k in range(steps)]


def taking_the_lead(m, goal):
    """
    Make ``m`` bar1's follower at (3, 1), then its leader toward ``goal``, for two ticks.

    Returns the second tick's output and the assignment (a first change of leader: the
    lead-out point is set on the second tick).
    """
    at(m, 'comply', object_id='bar1', grasp_index=0, grasp_point=(3.6, 1.0),
       object_centre=(4.4, 1.0), grasped=True)
    leader = dataclasses.replace(LEADER, goal=goal, grasp_point=(3.6, 1.0))
    m.step(1.0, snap(t=1.0, pose=(3.0, 1.0, 0.0), objects=[HELD_BAR]), leader)
    return m.step(1.1, snap(t=1.1, pose=(3.0, 1.0, 0.0), objects=[HELD_BAR]), leader), leader


def below(**params):
    # the area reaching below the bar too: both sides of its axis have room to swing; the
    # echoes shared (carry.share_echoes_s, on by default)
    return BehaviourMachine(ActionSelectionParams(search_area_m=(0.0, -5.0, 10.0, 10.0),
                                                  **params), 'robot1')
