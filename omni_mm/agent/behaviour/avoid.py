# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Avoidance beyond the reflex, when progress toward the target stalls.

The stall: too little progress over ``motion.progress_window_s``.

1. *repositioning*: back away from the closest echo by ``avoid.reposition_m``;
2. *going around*: follow the obstacle boundary on one side at ``avoid.follow_range_m`` until
   the way to the target is free and the target is closer than where the robot got stuck
   (tangent-bug leave condition);
3. *safe point*: when going around also stalls or times out, head to a remembered position of
   the robot's own track where the clearance was large and which is far from where it got
   stuck, then try again with the other boundary-following side.

The stall detection of the moving states (:meth:`AvoidState._check_progress`) lives here too.
"""

import math
from typing import Optional, Tuple

import numpy as np
from omni_mm.agent.behaviour import geometry as geo
from omni_mm.agent.behaviour.interface import ReferenceOut
from omni_mm.agent.behaviour.state import PLANNED, State, Tick
from omni_mm.agent.local_map import lookahead
from omni_mm.agent.perception import PerceptionSnapshot, sector_of


class AvoidState(State):
    """Reposition, go around, or head to a safe point; then resume the state it left."""

    name = 'avoid'

    def step(self, t: float, tick: Tick) -> None:
        """Advance the avoidance level (resume when the way is free)."""
        self._avoid_step(t, tick.percept)

    def base_target(self, percept: PerceptionSnapshot, assignment) -> Optional[np.ndarray]:
        """Return the target of the state the avoidance resumes."""
        return self.bm.states[self.m.avoid.resume].base_target(percept, assignment)

    def reference(self, t: float, tick: Tick) -> ReferenceOut:
        """Move the platform toward the avoidance level's goal."""
        base_goal, speed = self._avoid_base_goal(tick.percept)
        return self.bm._track_base(t, tick.percept, base_goal, speed, self.params.control_mode,
                                   None)

    def _check_progress(self, t: float, percept: PerceptionSnapshot) -> None:
        m, p = self.m, self.params
        if m.state == 'fix_target':
            pos = np.array(percept.pose[:2])
            if np.linalg.norm(pos - np.array(p.goal_xy)) <= p.goal_tolerance_m:
                self.bm._go(t, 'done', 'target reached')
                m.at_target = True
                return
        dist = self._target_distance(percept)
        if dist is None:
            return
        m.progress.update(t, dist, p.motion.min_progress_m)
        near = dist < 2.0 * p.goal_tolerance_m
        if m.state == 'carry':
            # a carrying leader does not manoeuvre alone with the object (no avoidance
            # here): the carry reference says when it is blocked (its way goes back through
            # the partners, or it is parked at its place short of the goal) and the team
            # switches roles
            m.at_target = near
            return
        if near or not m.progress.stalled(t, p.motion.progress_window_s):
            return
        a = m.avoid
        a.resume = m.state
        a.hit_xy = tuple(percept.pose[:2])
        a.hit_dist_m = dist
        a.cycles += 1
        if m.state == 'search' and a.cycles > p.search.max_avoid_cycles:
            self.bm.states['search']._next_waypoint(t, 'unreachable')
            return
        target = self.bm._base_target(percept, None)
        pos = np.array(percept.pose[:2])
        a.side = self._choose_side(percept, target - pos) if a.cycles % 2 == 1 else -a.side
        close = percept.closest_range_m is not None and \
            percept.closest_range_m < p.avoid.reposition_range_m
        level = 'reposition' if close else 'around'
        self.bm._go(t, 'avoid', 'no progress toward the target for '
                    f'{p.motion.progress_window_s} s: ' + level)
        self._set_level(t, level, percept)

    def _target_distance(self, percept: PerceptionSnapshot) -> Optional[float]:
        target = self.bm._base_target(percept, None)
        if target is None:
            return None
        pos = np.array(percept.pose[:2])
        state = self.m.avoid.resume if self.m.state == 'avoid' else self.m.state
        if state == 'approach' and self.m.grasp_point is not None:
            ee_left = float(np.linalg.norm(np.array(percept.ee) - np.array(self.m.grasp_point)))
            via = self.bm.states['approach'].mem.approach_via
            if not via:
                return ee_left
            # round the object on the floor: progress is along the way points (the end
            # effector may not get nearer the end meanwhile)
            way = [pos] + [np.array(v) for v in via] + [target]
            return float(sum(np.linalg.norm(b - a) for a, b in zip(way[:-1], way[1:]))) + \
                float(np.linalg.norm(target - np.array(self.m.grasp_point)))
        planned = (state in PLANNED and self.params.map.plan_paths) or (
            state == 'carry' and self.params.carry.plan)
        if planned and self.m.keeper is not None:
            rest = self.m.keeper.remaining_length(pos)
            if rest is not None:
                return rest   # progress along the kept path (a detour is progress)
        return float(np.linalg.norm(target - pos))

    def _choose_side(self, percept: PerceptionSnapshot, to_target: np.ndarray) -> int:
        """Follow the boundary on the side whose tangent points most toward the target."""
        b = percept.closest_bearing_rad
        if b is None:
            return 1
        toward = np.array([math.cos(b), math.sin(b)])
        left = np.array([-toward[1], toward[0]])
        return 1 if float(left @ to_target) >= 0.0 else -1

    def _set_level(self, t: float, level: str, percept: PerceptionSnapshot) -> None:
        a, p = self.m.avoid, self.params
        a.level, a.since_s = level, t
        self.m.path, self.m.path_t = None, -math.inf
        self.m.progress.reset(t)
        self.m.ref_xy = None
        pos = np.array(percept.pose[:2])
        if level == 'reposition':
            b = percept.closest_bearing_rad or 0.0
            a.target = tuple(pos - p.avoid.reposition_m * np.array([math.cos(b), math.sin(b)]))
        elif level == 'safe_point':
            a.target = self._safe_point(pos)
        else:
            a.target = None
        self.m.reason = f'avoid: {level}'

    def _safe_point(self, pos: np.ndarray) -> Tuple[float, float]:
        """Pick a remembered, clear track point far from where the robot got stuck."""
        m, p = self.m, self.params
        hit = np.array(m.avoid.hit_xy)
        best, best_d = None, -1.0
        for _, x, y, clearance in m.track:
            if clearance < p.avoid.safe_clearance_m:
                continue
            d = math.hypot(x - hit[0], y - hit[1])
            if d >= p.avoid.safe_point_min_m and (best is None or d < best_d or best_d < 0):
                # the nearest safe point beyond the minimal distance: short detour
                if best is None or d < best_d:
                    best, best_d = (x, y), d
        if best is None:
            # no safe point remembered: the farthest remembered point
            for _, x, y, _c in m.track:
                d = math.hypot(x - hit[0], y - hit[1])
                if d > best_d:
                    best, best_d = (x, y), d
        return best if best is not None else (float(pos[0]), float(pos[1]))

    def _avoid_step(self, t: float, percept: PerceptionSnapshot) -> None:
        m, p = self.m, self.params
        a = m.avoid
        pos = np.array(percept.pose[:2])
        elapsed = t - a.since_s
        if a.level in ('reposition', 'safe_point'):
            reached = np.linalg.norm(pos - np.array(a.target)) <= p.goal_tolerance_m
            limit = p.avoid.reposition_timeout_s if a.level == 'reposition' \
                else p.avoid.safe_point_timeout_s
            if reached or elapsed > limit:
                if a.level == 'reposition':
                    self._set_level(t, 'around', percept)
                else:
                    a.side = -a.side
                    self._resume(t, 'safe point reached' if reached else 'safe point timed out')
            return
        # going around
        target = self.bm._base_target(percept, None)
        if target is None:
            self._resume(t, 'no target')
            return
        dist = float(np.linalg.norm(target - pos))
        mapped_free = m.echo_map is None or m.echo_map.line_free(t, pos, target)
        if self._way_free(percept, target) and mapped_free and (
                dist < a.hit_dist_m - p.avoid.leave_margin_m or m.path is not None):
            self._resume(t, 'way to the target is free')
            return
        if m.echo_map is not None and m.keeper is not None:
            m.path = m.keeper.update(t, m.echo_map, pos, target)
            m.path_t = m.keeper.t
        if elapsed > p.avoid.around_timeout_s or self._around_stalled(t, pos):
            self._set_level(t, 'safe_point', percept)

    def _around_stalled(self, t: float, pos: np.ndarray) -> bool:
        """Return whether the robot has not moved for a progress window while going around."""
        p = self.params
        recent = [(s, x, y) for s, x, y, _ in self.m.track if t - s <= p.motion.progress_window_s]
        if t - self.m.avoid.since_s < p.motion.progress_window_s:
            return False
        if not recent:
            return True   # no track point added: moved less than the spacing
        xs = np.array([[x, y] for _, x, y in recent])
        span = float(np.max(np.linalg.norm(xs - pos, axis=1)))
        return span < p.motion.min_progress_m

    def _way_free(self, percept: PerceptionSnapshot, target: np.ndarray) -> bool:
        pos = np.array(percept.pose[:2])
        d = target - pos
        dist = float(np.linalg.norm(d))
        if dist < 1e-6:
            return True
        bearing = math.atan2(d[1], d[0])
        n = len(percept.sector_ranges)
        k = sector_of(bearing, n)
        need = min(dist, percept.free_range_m)
        return all(percept.sector_ranges[(k + j) % n] > need for j in (-1, 0, 1))

    def _resume(self, t: float, reason: str) -> None:
        a = self.m.avoid
        state = a.resume
        a.level, a.target = 'reflex', None
        self.bm._go(t, state, 'avoid done: ' + reason)

    def _avoid_base_goal(self, percept: PerceptionSnapshot) -> Tuple[np.ndarray, float]:
        """Return where the platform goes in the current avoidance level, and the speed."""
        m, p = self.m, self.params
        a = m.avoid
        pos = np.array(percept.pose[:2])
        if a.level in ('reposition', 'safe_point') and a.target is not None:
            d = np.array(a.target) - pos
            if a.level == 'reposition':
                # back away without turning: keep the heading
                if m.theta_d is None:
                    m.theta_d = percept.pose[2]
            else:
                self.bm._heading(percept, d)
            return np.array(a.target), p.motion.cruise_speed_mps
        if m.path:
            direction = geo.unit(np.array(lookahead(m.path, pos, p.motion.path_lookahead_m)) - pos)
        else:
            direction = self._follow_direction(percept)
        self.bm._heading(percept, direction)
        base_goal = pos + direction * (p.motion.slow_down_m + p.motion.lead_max_m)
        return base_goal, p.motion.cruise_speed_mps * self.bm._speed_ratio(percept)

    def _follow_direction(self, percept: PerceptionSnapshot) -> np.ndarray:
        """Return the unit boundary-following direction (world) on side ``avoid.side``."""
        p, a = self.params, self.m.avoid
        b = percept.closest_bearing_rad
        r = percept.closest_range_m
        if b is None or r is None:
            # lost the boundary: turn toward the side it was on
            last = self.m.last_bearing
            return np.array([math.cos(last + a.side * 0.5 * math.pi),
                             math.sin(last + a.side * 0.5 * math.pi)])
        self.m.last_bearing = b
        toward = np.array([math.cos(b), math.sin(b)])
        tangent = a.side * np.array([-toward[1], toward[0]])
        correction = np.clip(p.avoid.follow_gain * (r - p.avoid.follow_range_m), -1.5, 1.5)
        return geo.unit(tangent + correction * toward)
