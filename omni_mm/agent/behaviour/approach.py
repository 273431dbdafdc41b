# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Approaching an object end.

The platform goes to its standoff (around the object lying on the floor), then the end
effector onto the grasp point.
"""

from dataclasses import replace
import math
from typing import Optional

import numpy as np
from omni_mm.agent.behaviour import geometry as geo
from omni_mm.agent.behaviour.interface import Assignment, ReferenceOut
from omni_mm.agent.behaviour.memory import ApproachMemory
from omni_mm.agent.behaviour.state import State, Tick
from omni_mm.agent.perception import PerceptionSnapshot


class ApproachState(State):
    """Go to the grasp point of the object taken."""

    name = 'approach'

    def __init__(self, machine) -> None:
        """Belong to ``machine``, with an empty way."""
        super().__init__(machine)
        #: the way to the end, new on every entry
        self.mem = ApproachMemory()

    def enter(self, t: float, prev: str) -> None:
        """Begin a new way to the end."""
        self.mem = ApproachMemory()

    def step(self, t: float, tick: Tick) -> None:
        """Check the progress toward the end."""
        self.bm.states['avoid']._check_progress(t, tick.percept)

    def base_target(self, percept: PerceptionSnapshot,
                    assignment: Optional[Assignment]) -> Optional[np.ndarray]:
        """Return the standoff of the grasp point (None before it is known)."""
        if self.m.grasp_point is not None:
            return self._standoff()
        return None

    def reference(self, t: float, tick: Tick) -> ReferenceOut:
        """
        Return the reference toward the end.

        The object is masked from the obstacle force, so on the last leg (the end effector
        onto its point) another obstacle's force would bend the reference (and the platform)
        into it: no obstacle force there.
        """
        m, p = self.m, self.params
        percept = tick.percept
        mode = p.control_mode
        ee = np.array(percept.ee)
        pos = np.array(percept.pose[:2])
        if m.grasp_point is None:
            ref = ReferenceOut(mode=mode, x_d=(float(ee[0]), float(ee[1])), theta_d=m.theta_d)
        else:
            ref = self._toward_end(t, percept, ee, pos, mode)
        if self.mem.approach_final and not self.mem.approach_via:
            ref = replace(ref, obstacle_gain=0.0)
        return ref

    def _toward_end(self, t: float, percept: PerceptionSnapshot, ee: np.ndarray,
                    pos: np.ndarray, mode: str) -> ReferenceOut:
        m, p = self.m, self.params
        ee_target = np.array(m.grasp_point)
        standoff = self._standoff(pos)
        dist = float(np.linalg.norm(ee_target - ee))
        speed = p.approach.speed_mps if dist < p.approach.radius_m else p.motion.cruise_speed_mps
        heading = math.atan2(ee_target[1] - standoff[1], ee_target[0] - standoff[0])
        if not self.mem.approach_final and \
                float(np.linalg.norm(standoff - pos)) <= p.approach.standoff_reached_m:
            self.mem.approach_final = True
        m.theta_d = heading
        if self.mem.approach_via is not None or not self.mem.approach_final:
            # the platform first to its standoff (around the object lying on the floor),
            # only then the end effector to the end. The platform's own reference: turning
            # to the grasp heading on the way, the platform turns about its centre and the
            # arm swings around it (tracking the end effector, the platform swung around
            # it: a robot starting 0.6 m from a bar, its arm over it, grazed the bar
            # turning 1.5 rad to its heading)
            goal = self._approach_via(t, pos, standoff)
            if self.mem.approach_via is not None or not self.mem.approach_final:
                return self.bm._track_base(t, percept, goal, speed, mode, standoff)
        return self.bm._track(t, percept, ee_target, speed, mode, standoff)

    def _standoff(self, pos: Optional[np.ndarray] = None) -> np.ndarray:
        """
        Return where the platform stands to grasp.

        Beyond an end along the object's axis; for a point between the ends (N >= 3 carriers)
        across the axis, on the side of the robot (chosen once per approach from ``pos``, so
        the straight way never crosses the object).
        """
        m = self.m
        gp = np.array(m.grasp_point)
        centre = np.array(m.object_centre) if m.object_centre is not None else None
        out = geo.unit(gp - centre) if centre is not None else np.zeros(2)
        if (m.grasp_interior or not out.any()) and m.object_axis is not None:
            normal = np.array([-m.object_axis[1], m.object_axis[0]])
            if self.mem.approach_side is None and pos is not None:
                self.mem.approach_side = 1.0 if float(normal @ (pos - gp)) >= 0.0 else -1.0
            out = normal * (self.mem.approach_side or 1.0)
        if not out.any():
            out = np.array([-1.0, 0.0])
        return gp + self.bm._standoff_m() * out

    def _approach_via(self, t: float, pos: np.ndarray, standoff: np.ndarray) -> np.ndarray:
        """
        Return where the platform heads to reach ``standoff`` without touching the object.

        The object lies on the floor (an obstacle the perception masks): when the straight way
        passes closer than ``approach.clearance_m`` to it, go first beside the end, on the
        robot's side of the object axis; when the way there passes too close as well (the
        robot starts beyond the other end), beside the other end before that.
        """
        m, p = self.m, self.params
        if self.mem.approach_via:
            head = np.array(self.mem.approach_via[0])
            left = float(np.linalg.norm(head - pos))
            self.mem.via_progress.update(t, left, p.motion.min_progress_m)
            # reached within half the standoff tolerance: the margins here are tenths of a
            # metre (the platform 0.3 m off the point beside the end touched the bar). Or
            # within the tolerance and no nearer for half motion.progress_window_s (before the
            # avoidance gives up on the approach): an obstacle's repulsion holds the
            # platform there (0.26 m off the point beside its standoff, a crate's echoes
            # 0.9 m away bending the soft reference 0.4 m: without this test it stands there
            # until the time limit)
            held_off = left <= p.approach.standoff_reached_m and \
                self.mem.via_progress.stalled(t, 0.5 * p.motion.progress_window_s)
            if left > 0.5 * p.approach.standoff_reached_m and not held_off:
                return head
            self.mem.approach_via = self.mem.approach_via[1:]
            self.mem.via_progress.reset(t)
            if self.mem.approach_via:
                return np.array(self.mem.approach_via[0])
            # beside the end: then straight
            self.mem.approach_via, self.mem.approach_final = None, True
            return standoff
        if m.object_centre is None or m.grasp_point is None or m.grasp_interior:
            return standoff     # an interior point's standoff is on the robot's side
        gp, centre = np.array(m.grasp_point), np.array(m.object_centre)
        far = 2.0 * centre - gp
        gap = float(np.linalg.norm(standoff - gp))
        # a way ending at the standoff comes as close as the standoff is: only a way passing
        # closer than that (or than the clearance) goes round. 2 % of slack for the estimate
        # of the object's pose moving between ticks; with 10 % a way passed the end 0.54 m
        # off, 0.19 m between the platform's edge and the bar's: close enough to touch a
        # bar on the floor while approaching its end
        if geo.segment_gap(pos, standoff, gp, far) >= min(p.approach.clearance_m, 0.98 * gap):
            return standoff
        out = geo.unit(gp - centre)
        if not out.any():
            return standoff
        normal = np.array([-out[1], out[0]])
        side = 1.0 if float(normal @ (pos - centre)) >= 0.0 else -1.0
        lateral = side * (p.approach.clearance_m + 0.1) * normal
        # beside the standoff (as far beyond the end as it): the last leg is square to the
        # axis, beyond the end all along
        via = gp + gap * out + lateral
        route = [via]
        if geo.segment_gap(pos, via, gp, far) < p.approach.clearance_m:
            route.insert(0, far - gap * out + lateral)
        self.mem.approach_via = tuple((float(v[0]), float(v[1])) for v in route)
        self.mem.via_progress.reset(t)
        return route[0]


def arrived(bm, t: float, tick: Tick) -> None:
    """Go from approach to at_end (announce), or search: the end was taken, or a team's."""
    m, p = bm.m, bm.params
    percept = tick.percept
    if bm._ee_at_end(percept):
        bm._go(t, 'at_end', f'at end {m.grasp_index} of {m.object_id}')
        if p.announce == 'at_end' and m.object_id not in m.announced:
            obj = bm._object(percept, m.object_id)
            if obj is not None:
                tick.announce = bm._announcement(t, obj, m.grasp_index, percept)
                m.announced.add(m.object_id)
    elif m.object_id is not None and bm._end_taken(percept):
        m.finished.add(m.object_id)
        bm._start_task(t, f'end {m.grasp_index} of {m.object_id} was taken')
    elif not tick.team and m.object_id in bm.claimed:
        bm._start_task(t, f'{m.object_id} is handled by a team')
