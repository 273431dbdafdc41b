# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Searching the area (lanes of waypoints) and going to a fixed target.

``search`` follows the coverage pattern (:mod:`omni_mm.agent.search`), skipping a waypoint
that is reached, timed out, taken (an echo on it, a team at work there) or unreachable, until
an object with a free end is seen (:func:`object_seen`). ``fix_target`` goes to
``goal_xy``. Both follow a planned way around the remembered echoes (``map.plan_paths``), and
start an avoidance when they stall.
"""

import math
from typing import Optional, Sequence

import numpy as np
from omni_mm.agent.behaviour.interface import Assignment, ReferenceOut
from omni_mm.agent.behaviour.state import State, Tick
from omni_mm.agent.perception import PerceptionSnapshot


class SearchState(State):
    """Cover the search area, waypoint by waypoint."""

    name = 'search'

    def step(self, t: float, tick: Tick) -> None:
        """Advance the waypoint, then check the progress toward it."""
        self._advance_waypoint(t, tick.pos, tick.percept)
        self.bm.states['avoid']._check_progress(t, tick.percept)

    def base_target(self, percept: PerceptionSnapshot,
                    assignment: Optional[Assignment]) -> Optional[np.ndarray]:
        """Return the current waypoint."""
        m = self.m
        if m.waypoints:
            return np.array(m.waypoints[m.waypoint])
        return None

    def reference(self, t: float, tick: Tick) -> ReferenceOut:
        """Follow the planned way to the waypoint."""
        return self.bm._planned_reference(t, tick.percept, tick.assignment)

    def _advance_waypoint(self, t: float, pos: np.ndarray, percept: PerceptionSnapshot) -> None:
        m, p = self.m, self.params
        if not m.waypoints:
            return
        w = m.waypoints[m.waypoint]
        reached = math.hypot(w[0] - pos[0], w[1] - pos[1]) <= p.search.waypoint_tolerance_m
        timed_out = t - m.waypoint_since_s > p.search.waypoint_timeout_s
        if reached or timed_out:
            self._next_waypoint(t, 'reached' if reached else 'timed out')
        elif self._waypoint_taken(w, percept):
            # something stands on the waypoint: most often another robot heading there too.
            # Two robots going for one point swerve across each other's way until they touch
            # (for many seconds); the robot that sees the other
            # there gives the point up (both may: each then goes on with its own pattern)
            self._next_waypoint(t, 'taken')

    def _waypoint_taken(self, w: Sequence[float], percept: PerceptionSnapshot) -> bool:
        """
        Return whether the waypoint ``w`` is taken.

        It is when it lies in a keep-off zone (:meth:`_keep_off_zones`), or a present sonar
        echo lies within ``search.waypoint_taken_m`` of it.
        """
        if self.m.echo_map is not None and self.m.echo_map.in_zone(w):
            return True
        reach = self.params.search.waypoint_taken_m
        if reach <= 0.0 or not percept.echoes:
            return False
        pts = np.asarray(percept.echoes, dtype=float).reshape(-1, 2)
        return bool(np.min(np.hypot(pts[:, 0] - w[0], pts[:, 1] - w[1])) < reach)

    def _next_waypoint(self, t: float, why: str) -> None:
        m = self.m
        m.waypoint = (m.waypoint + 1) % len(m.waypoints)
        m.waypoint_since_s = t
        m.progress.reset(t)
        m.avoid.cycles = 0
        m.reason = f'waypoint {why}: next {m.waypoint}'
        m.ref_xy = None


class FixTargetState(State):
    """Go to the fixed target ``goal_xy``."""

    name = 'fix_target'

    def step(self, t: float, tick: Tick) -> None:
        """Check the progress (and whether the target is reached)."""
        self.bm.states['avoid']._check_progress(t, tick.percept)

    def base_target(self, percept: PerceptionSnapshot,
                    assignment: Optional[Assignment]) -> Optional[np.ndarray]:
        """Return the fixed target."""
        return np.array(self.params.goal_xy)

    def reference(self, t: float, tick: Tick) -> ReferenceOut:
        """Follow the planned way to the target."""
        return self.bm._planned_reference(t, tick.percept, tick.assignment)


def object_seen(bm, t: float, tick: Tick) -> None:
    """Go from search to approach: an object with a free end is seen (not claimed, done)."""
    obj = bm._object_to_take(tick.percept)
    if obj is not None:
        bm._take(t, obj.object_id, obj.nearest_free, None, tick.percept, 'object seen')
        bm._go(t, 'approach', f'found {obj.object_id}, going to end {obj.nearest_free}')
