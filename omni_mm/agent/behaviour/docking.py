# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Docking: where a carrying leader's platform goes so that the object comes to rest on the goal.

The leader's place at the goal (turned until the team fits, :meth:`Docking._fitting_offset`),
the docking centre beside a goal the team does not fit around (:meth:`Docking._dock_centre`),
the trailer steer close to the goal and its push guard (:meth:`Docking._guard_push`). A mixin
of :class:`~omni_mm.agent.behaviour.machine.BehaviourMachine`.
"""

import math
from typing import Optional

import numpy as np
from omni_mm.agent.behaviour import geometry as geo
from omni_mm.agent.behaviour.interface import Assignment
from omni_mm.agent.perception import PerceptionSnapshot

#: headings around the circle (2.5 degrees apart) that docking tries for the team's formation
HEADINGS = 144
#: the band of headings (degrees) where the formation must fit about its docking centre
DOCK_BAND_DEG = 20.0


class Docking:
    """The carrying leader's target and the free-space checks of the team's places."""

    def _carry_target(self, percept: PerceptionSnapshot,
                      assignment: Optional[Assignment]) -> Optional[np.ndarray]:
        """Return where a carrying leader's platform goes: its place at the (docking) goal."""
        m, p = self.m, self.params
        lead = self.states['carry'].lead
        goal = self._delivery_goal(assignment)
        if goal is None or m.object_centre is None:
            return None
        pos = np.array(percept.pose[:2])
        centre = np.array(m.object_centre)
        # the platform moves the whole formation: the object centre to the goal (the
        # offset follows the formation's turns in steps, each a new target to plan for)
        offset = pos - centre
        to_goal_m = float(np.linalg.norm(centre - goal))
        if lead.carry_offset is None or to_goal_m < p.motion.slow_down_m or \
                float(np.linalg.norm(offset - lead.carry_offset)) > p.carry.offset_step_m:
            lead.carry_offset = offset
        # where the team does not fit around the goal, the object docks beside it. An end
        # carrier uses the formation's nominal reach (half the object and the standoff),
        # not the live distance: that wanders by a tenth of a metre, and a fit found for
        # one reach and not the next made the target jump by turns (a three-carrier
        # team docking in a corner, its internal force peaking at the goal)
        reach = float(np.linalg.norm(offset))
        if m.object_length_m > 0.0 and m.ee_offset_base is not None and \
                not m.grasp_interior:
            reach = 0.5 * m.object_length_m + self._standoff_m()
        goal = self._dock_centre(goal, reach)
        if to_goal_m <= p.dock.radius_m and not m.grasp_interior and \
                percept.ee is not None:
            # close to the goal, an end carrier steers the object like a trailer: the far
            # end F only slides along the object, so a sideways move turns the object
            # about F. Heading for the point beyond the goal on the line from F through
            # it (as far as the leader is from the centre) both turns and pulls; its only
            # rest is the centre on the goal
            far_end = 2.0 * centre - np.array(percept.ee, dtype=float)
            line = goal - far_end
            if float(np.linalg.norm(line)) > 1e-6:
                place = float(np.linalg.norm(offset)) * geo.unit(line)
                target = goal + self._fitting_offset(goal, place, pos)
                lead.dock_place = None
                return self._guard_push(target, pos, centre, far_end, self._standoff_m())
        return goal + self._fitting_offset(goal, lead.carry_offset, pos, keep=True)

    def _guard_push(self, target: np.ndarray, pos: np.ndarray, centre: np.ndarray,
                    far_end: np.ndarray, standoff_m: float) -> np.ndarray:
        """
        Return the steering target, its push back along the object capped by the far carrier.

        The far end only slides along the object's axis: a way to ``target`` with a component
        toward it pushes the object, and the far end's carrier (``standoff_m`` beyond it, where
        the formation puts it) back by as much. Pushing is needed where the goal lies near
        the far end; but where that carrier would leave the free area (the world's margin,
        remembered echoes) the push is cut to what it has room for, and the leader turns the
        object about the far end instead. The fitted place at the goal is checked for both
        ends, not the way there: steering onto a goal 1.6 m from a wall, the leader at the
        back after a role switch headed for a place turned 30 degrees, and pushed the far
        carrier out along the bar to 0.2 m from the wall (a three-carrier team whose goal
        lies 1.6 m from two walls; without the guard the far carrier touches the wall).
        """
        axis = geo.unit(centre - far_end)          # from the far end toward this end
        push = -float((target - pos) @ axis)    # how far the way goes toward the far end
        if push <= 0.0:
            return target
        step = 0.05
        ks = np.arange(int(math.ceil(push / step)) + 1)
        back = far_end - standoff_m * axis - np.minimum(ks * step, push)[:, None] * axis
        free = self._places_free(back, self._blocked())
        room = push if free.all() else max(0.0, (int(np.argmin(free)) - 1) * step)
        return target + (push - room) * axis

    def _place_free(self, xy: np.ndarray, blocked: Optional[np.ndarray]) -> bool:
        """Return whether a platform fits at ``xy``: inside the area, off remembered echoes."""
        return bool(self._places_free(np.asarray(xy, dtype=float), blocked))

    def _places_free(self, xy: np.ndarray, blocked: Optional[np.ndarray]) -> np.ndarray:
        """Return :meth:`_place_free` for each point of an array of shape (..., 2)."""
        p = self.params
        margin = p.map.inflate_m
        x0, y0, x1, y1 = p.search_area_m
        x, y = xy[..., 0], xy[..., 1]
        out = (x0 + margin <= x) & (x <= x1 - margin) & (y0 + margin <= y) & (y <= y1 - margin)
        if blocked is not None:
            out = out & ~blocked[self.m.echo_map.cells(x, y)]
        return out

    def _fitting_offset(self, goal: np.ndarray, offset: np.ndarray,
                        pos: np.ndarray, keep: bool = False) -> np.ndarray:
        """
        Return the leader's place relative to the goal, turned about it until the team fits.

        With the object centre on the goal, the leader stands at ``goal + offset`` and (an end
        carrier) its partner about at ``goal - offset``. Near a wall or an obstacle that place
        may not exist: the smallest turn of the offset (15 degree steps, the side nearer the
        leader first) that puts both places in free space is the target instead; the
        partners comply, so the object swings into the place that fits. Unchanged if nothing
        fits (:meth:`_dock_centre` moves the goal to where a band of headings wider than the
        steps does).

        With ``keep`` (the leader on its way, not docking) and the place straight on not
        fitting, the place chosen last is kept: the fitting turn nearest it in direction,
        within ``dock.place_keep_deg``, before the smallest turn. The offset is renewed as the
        formation turns on the way, and the smallest fitting turn of the new one can lie on
        the other side of the goal: a leader east of its object, the goal 4 m north beside a
        wall and a delivered bar, was sent to the place north of the goal (turn +60 degrees,
        a planned way round the room), and once it had gone 0.4 m that way, the formation
        turned back, to the place south of it (-75 degrees, straight north) and back again.
        """
        m, p = self.m, self.params
        lead = self.states['carry'].lead
        blocked = self._blocked()
        # every turn checked at once (this runs every tick of a transport), the smallest first
        turns = geo.turns(offset)
        fits = self._places_free(goal + turns, blocked)
        if not m.grasp_interior:
            fits &= self._places_free(goal - turns, blocked)
        if keep and lead.dock_place is not None and p.dock.place_keep_deg > 0.0 and \
                not fits[0] and fits.any():
            norms = np.linalg.norm(turns, axis=1)
            cos = (turns @ np.array(lead.dock_place)) / np.maximum(norms, 1e-9)
            cos[~fits] = -np.inf
            k = int(np.argmax(cos))
            if cos[k] >= math.cos(math.radians(p.dock.place_keep_deg)) - 1e-9:
                return turns[k]
        for start, end in zip(geo.TURN_GROUPS[:-1], geo.TURN_GROUPS[1:]):
            candidates = [turns[k] for k in range(start, end) if fits[k]]
            if candidates:
                best = min(candidates, key=lambda o: float(np.linalg.norm(goal + o - pos)))
                if keep:
                    u = geo.unit(best)
                    lead.dock_place = (float(u[0]), float(u[1])) if u.any() else None
                return best
        return offset

    def _blocked(self) -> Optional[np.ndarray]:
        """Return the echo memory's inflated occupancy now (None before the first tick)."""
        m = self.m
        return m.echo_map.blocked(self._now_s) if m.echo_map is not None else None

    def _dock_centre(self, goal: np.ndarray, reach_m: float) -> np.ndarray:
        """
        Return where the object centre should come to rest: the goal, or beside it.

        The leader stands ``reach_m`` from the object centre (an end partner as far on the
        other side). Where the formation fits around the goal in no band of headings
        :data:`DOCK_BAND_DEG` wide (so that the 15-degree turns of :meth:`_fitting_offset`
        land in it, with room to spare), the nearest centre at most ``dock.shift_max_m`` off
        the goal where it does (rings 0.1 m apart, 16 directions) is the rest instead, within
        the goal's tolerance. A goal 1.5 m from two walls and a 3.6 m long team
        (a three-carrier team): no heading fits, the leader pressed toward
        a place in the corner until it reported blocked, the object 1 m off the goal. A band
        only 5 degrees wide is missed by the turns as often as
        hit: the leader's target jumped 2.3 m between a place in it and one outside the area,
        a dozen times in 12 s. Worked out once a second (the echo memory changes slowly).
        """
        m, p = self.m, self.params
        key = (float(goal[0]), float(goal[1]), round(reach_m, 1))
        if m.dock_fit is not None and m.dock_fit[1] == key and \
                0.0 <= self._now_s - m.dock_fit[0] < 1.0:
            return np.array(m.dock_fit[2])
        centres = [goal]
        if p.dock.shift_max_m > 0.0:
            radii = list(np.arange(1, int(p.dock.shift_max_m / 0.1 + 1e-9) + 1) * 0.1)
            if not radii or radii[-1] < p.dock.shift_max_m - 1e-9:
                radii.append(p.dock.shift_max_m)
            angles = np.arange(16) * math.pi / 8.0
            ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)
            centres += [goal + r * u for r in radii for u in ring]
        fits = self._heading_fits(np.array(centres), reach_m)
        band = fits.copy()
        for k in range(1, int(round(DOCK_BAND_DEG / (360.0 / HEADINGS))) + 1):
            band &= np.roll(fits, -k, axis=1)
        fitting = band.any(axis=1)
        dock = centres[int(np.argmax(fitting))] if fitting.any() else goal
        m.dock_fit = (self._now_s, key, (float(dock[0]), float(dock[1])))
        return np.array(dock)

    def _heading_fits(self, centres: np.ndarray, reach_m: float) -> np.ndarray:
        """
        Return where the team fits about each object centre, bool (n centres, HEADINGS).

        Heading k (of :data:`HEADINGS` around the circle) fits where the leader's place
        ``reach_m`` from the centre that way, and an end partner's opposite, are inside the
        area and off remembered echoes.
        """
        angles = np.arange(HEADINGS) * 2.0 * math.pi / HEADINGS
        arm = reach_m * np.stack([np.cos(angles), np.sin(angles)], axis=1)
        blocked = self._blocked()
        free = self._places_free(centres[:, None, :] + arm[None, :, :], blocked)
        if not self.m.grasp_interior:
            free &= self._places_free(centres[:, None, :] - arm[None, :, :], blocked)
        return free

    def _standoff_m(self) -> float:
        """Return how far beyond its end a platform stands (``approach.standoff_m`` or reach)."""
        o = self.m.ee_offset_base
        standoff = self.params.approach.standoff_m
        return standoff or (float(np.linalg.norm(o)) if o is not None else 0.0)
