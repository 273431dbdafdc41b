# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
At the end, grasping, releasing: the end effector held on the grasp point (or stepping back).

``at_end`` waits there for the team (``grasp`` or ``transport`` phase) or, a light object,
carries it alone; ``grasp`` closes the gripper (the ``grasp`` service) and, grasped, goes into
the transport as leader (``carry``) or follower (``comply``); ``release`` opens it, steps back
from the object and resumes the search.
"""

from dataclasses import replace

import numpy as np
from omni_mm.agent.behaviour import geometry as geo
from omni_mm.agent.behaviour.interface import ReferenceOut
from omni_mm.agent.behaviour.state import State, Tick


class _OnThePoint(State):
    """Hold the end effector on the grasp point, without obstacle force."""

    def reference(self, t: float, tick: Tick) -> ReferenceOut:
        """
        Hold on the grasp point (where the reference was, before it is known).

        The object is masked from the obstacle force, so another obstacle's force would bend
        the reference (and the platform) into it: no obstacle force here.
        """
        gp = self.m.grasp_point
        ref = self.bm._hold_at(tick.percept, np.array(gp) if gp is not None else None)
        return replace(ref, obstacle_gain=0.0)


class AtEndState(_OnThePoint):
    """At the end of the object: announced, waiting for the team's grasp phase."""

    name = 'at_end'


class GraspState(_OnThePoint):
    """Closing the gripper on the grasp point."""

    name = 'grasp'


class ReleaseState(State):
    """Opening the gripper, then stepping back from the object."""

    name = 'release'

    def reference(self, t: float, tick: Tick) -> ReferenceOut:
        """Step back from the object once released; hold before."""
        m, p = self.m, self.params
        if m.release_back is not None:
            return self.bm._track_base(t, tick.percept, np.array(m.release_back[1]),
                                       p.approach.speed_mps, p.control_mode, None)
        return self.bm._hold_at(tick.percept)


def left_to_team(bm, t: float, tick: Tick) -> None:
    """Go from at_end to search: alone at an object a team works on."""
    m = bm.m
    if not tick.team and m.object_id in bm.claimed:
        bm._start_task(t, f'{m.object_id} is handled by a team')


def at_end(bm, t: float, tick: Tick) -> None:
    """Go from at_end to approach (drifted), or grasp (the team's phase, or alone)."""
    assignment, percept = tick.assignment, tick.percept
    if not bm._ee_at_end(percept, slack=3.0):
        bm._go(t, 'approach', 'drifted from the end')
    elif tick.team and assignment.phase in ('grasp', 'transport'):
        bm._go(t, 'grasp', 'team phase ' + assignment.phase)
    elif not tick.team and bm._lone_carry(percept):
        bm._go(t, 'grasp', 'light object: carrying alone')


def grasping(bm, t: float, tick: Tick) -> None:
    """Go from grasp to carry (leader, alone) or comply (follower); else ask to grasp again."""
    m, p = bm.m, bm.params
    team, assignment = tick.team, tick.assignment
    if m.grasped:
        if team and assignment.phase == 'transport':
            bm._go(t, 'carry' if assignment.role == 'leader' else 'comply',
                   f'transport as {assignment.role}')
        elif not team:
            bm._go(t, 'carry', 'carrying alone')
    elif t - m.last_grasp_request_s >= p.grasp.retry_s and (
            bm._ee_close(tick.percept, p.grasp.close_m)
            or t - m.since_s >= p.grasp.retry_s):
        # closed once the end effector has settled on the point: the grasp spring
        # pulls it the rest of the way (1500 N/m: 84 N from 5.6 cm off, seen as a
        # spike on the bar at the grasp), or after grasp.retry_s whatever the gap
        tick.grasp_request = True
        m.last_grasp_request_s = t


def releasing(bm, t: float, tick: Tick) -> None:
    """Go from release to search once released and stepped back from the object."""
    m, p = bm.m, bm.params
    team, assignment, percept, pos = tick.team, tick.assignment, tick.percept, tick.pos
    if m.grasped:
        if t - m.last_grasp_request_s >= p.grasp.retry_s:
            tick.grasp_request = False
            m.last_grasp_request_s = t
    elif m.release_back is not None or not team or assignment.phase in ('release', 'done'):
        if m.release_back is None:
            # step back from the object now lying on the floor before going on
            away = geo.unit(pos - np.array(percept.ee))
            m.release_back = (t, tuple(pos + p.grasp.release_back_m * away))
            m.ref_xy = None
        back_t, back_xy = m.release_back
        # the step back is finished before anything else, also when the team's phase has
        # moved on (done, or the team gone): a carrier that went on at once could drive
        # through the object it has just put down (the middle one of three stands beside it)
        if t - back_t >= p.grasp.release_back_s or float(np.linalg.norm(
                np.array(back_xy) - pos)) <= 0.5 * p.goal_tolerance_m:
            if m.object_id:
                m.finished.add(m.object_id)
            bm._start_task(t, 'released: resume')
