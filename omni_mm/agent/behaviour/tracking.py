# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Tracking: the reference point that moves toward a goal, the heading, the planned way.

A mixin of :class:`~omni_mm.agent.behaviour.machine.BehaviourMachine` (it reads the machine's
memory ``self.m`` and parameters ``self.params``).
"""

import math
from typing import Callable, Optional, Tuple, Union

import numpy as np
from omni_mm.agent.behaviour import geometry as geo
from omni_mm.agent.behaviour.interface import Assignment, ReferenceOut
from omni_mm.agent.local_map import lookahead
from omni_mm.agent.perception import PerceptionSnapshot, wrap


class Tracking:
    """Reference generation shared by the states."""

    def _hold(self, percept: PerceptionSnapshot) -> ReferenceOut:
        ee = percept.ee if percept.ee is not None else percept.pose[:2]
        return ReferenceOut(mode='idle', x_d=(float(ee[0]), float(ee[1])))

    def _hold_at(self, percept: PerceptionSnapshot,
                 point: Optional[np.ndarray] = None) -> ReferenceOut:
        """Hold the end effector at ``point`` (None: where the reference was, or is)."""
        m = self.m
        ee = np.array(percept.ee)
        hold = point if point is not None else (m.ref_xy if m.ref_xy is not None else ee)
        m.ref_xy = np.array(hold, dtype=float)
        return ReferenceOut(mode=self.params.control_mode, x_d=tuple(m.ref_xy),
                            theta_d=self._theta(percept), base_offset=self._base_offset(percept))

    def _planned_reference(self, t: float, percept: PerceptionSnapshot,
                           assignment: Optional[Assignment]) -> ReferenceOut:
        """Return the reference along the planned way to the target (fix_target, search)."""
        m, p = self.m, self.params
        mode = p.control_mode
        ee = np.array(percept.ee)
        pos = np.array(percept.pose[:2])
        base_target = self._base_target(percept, assignment)
        if base_target is None:
            return ReferenceOut(mode=mode, x_d=(float(ee[0]), float(ee[1])), theta_d=m.theta_d)
        speed = p.motion.cruise_speed_mps
        goal = self._via(t, pos, base_target)
        self._heading(percept, goal - pos)
        speed *= self._speed_ratio(percept)
        return self._track_base(t, percept, goal, speed, mode, base_target)

    def _via(self, t: float, pos: np.ndarray, target: np.ndarray,
             extra: Union[None, np.ndarray, Callable[[], np.ndarray]] = None) -> np.ndarray:
        """
        Return where the platform heads for now on the way to ``target``.

        The target itself when the way is straight (or ``map.plan_paths`` is off); else a point
        along the kept path (:class:`PathKeeper`: one way around the obstacles, kept until it
        is blocked or a clearly cheaper one appears), far enough ahead not to slow down.
        ``extra``: cells the plans made now take as echo cells (a leader's team), or a
        callable returning them (:meth:`PathKeeper.update`).
        """
        m, p = self.m, self.params
        if not p.map.plan_paths or m.keeper is None or m.echo_map is None:
            return target
        path = m.keeper.update(t, m.echo_map, pos, target, extra)
        if m.keeper.version != m.path_version:
            # another way: progress is measured along it from now on
            m.path_version = m.keeper.version
            m.progress.reset(t)
        if not path:
            return target
        rest = m.keeper.remaining_length(pos) or 0.0
        via = np.array(lookahead(path, pos, p.motion.path_lookahead_m))
        return pos + geo.unit(via - pos) * min(rest, p.motion.slow_down_m + p.motion.lead_max_m)

    def _speed_ratio(self, percept: PerceptionSnapshot) -> float:
        """Return the speed fraction near echoes: slow down in a gap rather than stall."""
        p, r = self.params, percept.closest_range_m
        if r is None or p.motion.slow_range_m <= 0.0:
            return 1.0
        return float(min(1.0, max(p.motion.min_speed_ratio, r / p.motion.slow_range_m)))

    def _heading(self, percept: PerceptionSnapshot, direction: np.ndarray) -> float:
        m, p = self.m, self.params
        if p.motion.face_motion and float(np.linalg.norm(direction)) > 0.5:
            m.theta_d = math.atan2(direction[1], direction[0])
        elif m.theta_d is None:
            m.theta_d = percept.pose[2]
        return m.theta_d

    def _offset_world(self, heading: float) -> np.ndarray:
        o = self.m.ee_offset_base
        c, s = math.cos(heading), math.sin(heading)
        return np.array([c * o[0] - s * o[1], s * o[0] + c * o[1]])

    def _theta(self, percept: PerceptionSnapshot) -> Optional[float]:
        """Return the heading reference unwrapped next to the yaw (no turn the long way)."""
        yaw = percept.pose[2]
        th = self.m.theta_d
        return None if th is None else float(yaw + wrap(th - yaw))

    def _base_offset(self, percept: PerceptionSnapshot) -> Optional[Tuple[float, float]]:
        """Return the platform position minus the end effector for the heading reference."""
        if self.m.ee_offset_base is None:
            return None
        theta = self._theta(percept)
        o = -self._offset_world(theta if theta is not None else percept.pose[2])
        return (float(o[0]), float(o[1]))

    def _track(self, t: float, percept: PerceptionSnapshot, ee_target: np.ndarray,
               speed: float, mode: str, base_target: Optional[np.ndarray]) -> ReferenceOut:
        """Move the reference point toward ``ee_target`` at ``speed``, at most lead ahead."""
        m, p = self.m, self.params
        ee = np.array(percept.ee, dtype=float)
        if m.ref_xy is None or m.ref_t is None:
            m.ref_xy, m.ref_t = ee.copy(), t
        dt = max(0.0, min(t - m.ref_t, 0.5))
        m.ref_t = t
        to_go = ee_target - m.ref_xy
        dist = float(np.linalg.norm(to_go))
        v = speed * min(1.0, dist / p.motion.slow_down_m)
        step = min(dist, v * dt)
        new = m.ref_xy + geo.unit(to_go) * step
        lead = new - ee
        if float(np.linalg.norm(lead)) > p.motion.lead_max_m:
            new = ee + geo.unit(lead) * p.motion.lead_max_m
        vel = geo.unit(to_go) * v if dist > 1e-6 else np.zeros(2)
        m.ref_xy = new
        theta = self._theta(percept)
        bt = None if base_target is None else (float(base_target[0]), float(base_target[1]))
        offset = self._base_offset(percept)
        return ReferenceOut(mode=mode, x_d=(float(new[0]), float(new[1])),
                            xd_d=(float(vel[0]), float(vel[1])), theta_d=theta,
                            base_offset=offset, base_target=bt)

    def _track_base(self, t: float, percept: PerceptionSnapshot, base_goal: np.ndarray,
                    speed: float, mode: str,
                    base_target: Optional[np.ndarray]) -> ReferenceOut:
        """
        Move a platform reference toward ``base_goal`` at ``speed``, at most lead ahead.

        The end-effector reference is the platform reference plus the arm's placement for the
        heading reference: the platform follows its (planned) way however the heading turns,
        the end effector swings around it. (Moving the end-effector reference instead, a turn
        of the heading would swing the platform sideways around the end effector, into the
        obstacle the path passes.)
        """
        m, p = self.m, self.params
        pos = np.array(percept.pose[:2], dtype=float)
        m.aim = (float(base_goal[0]), float(base_goal[1]))
        if m.ref_xy is None or m.base_ref is None or m.ref_t is None:
            m.base_ref, m.ref_t = pos.copy(), t
        dt = max(0.0, min(t - m.ref_t, 0.5))
        m.ref_t = t
        to_go = np.asarray(base_goal, dtype=float) - m.base_ref
        dist = float(np.linalg.norm(to_go))
        v = speed * min(1.0, dist / p.motion.slow_down_m)
        new = m.base_ref + geo.unit(to_go) * min(dist, v * dt)
        lead = new - pos
        if float(np.linalg.norm(lead)) > p.motion.lead_max_m:
            new = pos + geo.unit(lead) * p.motion.lead_max_m
        m.base_ref = new
        theta = self._theta(percept)
        offset = self._base_offset(percept)
        x_d = new - np.array(offset) if offset is not None else new
        m.ref_xy = x_d
        vel = geo.unit(to_go) * v if dist > 1e-6 else np.zeros(2)
        bt = None if base_target is None else (float(base_target[0]), float(base_target[1]))
        return ReferenceOut(mode=mode, x_d=(float(x_d[0]), float(x_d[1])),
                            xd_d=(float(vel[0]), float(vel[1])), theta_d=theta,
                            base_offset=offset, base_target=bt)

    def _formation_theta(self, percept: PerceptionSnapshot) -> Optional[float]:
        """Return the heading keeping the platform's place relative to the carried object."""
        m = self.m
        obj = self._object(percept, m.object_id)
        if obj is None:
            return m.theta_d
        yaw = float(obj.pose[2])
        if m.carry_yaw is None or m.theta_d is None:
            m.carry_yaw = (yaw, m.theta_d if m.theta_d is not None else percept.pose[2])
            m.formation_yaw, m.formation_t = yaw, self._now_s
        # the object's yaw low-passed (carry.formation_tau_s): the detections come in steps (5 Hz)
        # and late, and a carrier turning with every step swings its platform about its end
        # effector, which turns the object again (the formation oscillated, 0-30 N, ~1.5 s)
        dt = max(0.0, self._now_s - m.formation_t)
        m.formation_t = self._now_s
        tau = self.params.carry.formation_tau_s
        gain = 1.0 if tau <= 0.0 else min(1.0, dt / tau)
        m.formation_yaw = m.formation_yaw + gain * wrap(yaw - m.formation_yaw)
        return m.carry_yaw[1] + wrap(m.formation_yaw - m.carry_yaw[0])
