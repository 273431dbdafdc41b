# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The zones a robot keeps off: around every team at work but its own.

A mixin of :class:`~omni_mm.agent.behaviour.machine.BehaviourMachine` (it reads the peers'
heartbeats the node sets, ``self.peers``).
"""

from typing import Dict, List, Tuple

import numpy as np
from omni_mm.agent.behaviour.interface import PeerSighting
from omni_mm.agent.perception import PerceptionSnapshot

#: the team phases (of a heartbeat) in which a team stands at or carries its object
WORKING_STATES = ('grasp', 'transport')


class KeepOff:
    """The keep-off zones of the echo memory's planner and of the search."""

    def _keep_off_zones(self, percept: PerceptionSnapshot
                        ) -> List[Tuple[Tuple[float, float], Tuple[float, float], float]]:
        """
        Return the zones to keep off: around every team at work but this robot's own.

        - An object with a grasp point taken, other than this robot's own, seen within
          ``keep_off.age_s``: the segments through its grasp points.
        - The robots of another team that grasp or carry (their heartbeat positions, heard
          within ``keep_off.age_s``): the segments between them. For a robot without a task
          (searching, released), also the first ``keep_off.ahead_m`` of the way from a
          carrying team's centre toward the delivery goal: where the team goes next.

        Every zone is ``keep_off.radius_m`` wide on each side. The sonar does not see a lifted bar,
        and a carrier is only an echo among others, so a robot that searches or is released
        would otherwise plan straight through a carrying team (three_robots_one_object, seeds
        11 and 17: the spare searcher touched the carrying follower). The detector alone
        sees 4 m ahead of the robot: a searcher that crossed in front of a team it did not
        see stood in the leader's way and the lead changed hands (three_robots_one_object,
        the fixed layout, about one run in three). The planner goes around the zones, the
        search skips waypoints inside them (a team at work there), and a robot inside one
        plans its way out (entering a cell costs, leaving it does not).
        """
        p, m = self.params, self.m
        if p.keep_off.radius_m <= 0.0:
            return []
        zones = []
        for obj in percept.objects:
            if obj.object_id == m.object_id or not any(obj.taken) or \
                    obj.age_s > p.keep_off.age_s or not obj.grasp_points:
                continue
            pts = [tuple(float(v) for v in g) for g in obj.grasp_points]
            if len(pts) == 1:
                pts = pts * 2
            zones += [(a, b, p.keep_off.radius_m) for a, b in zip(pts[:-1], pts[1:])]
        teams: Dict[str, List[PeerSighting]] = {}
        for rid, s in sorted(self.peers.items()):
            if rid != self.robot and s.object_id is not None and \
                    s.object_id != m.object_id and s.state in WORKING_STATES and \
                    self._now_s - s.t_s <= p.keep_off.age_s:
                teams.setdefault(s.object_id, []).append(s)
        goal = self._delivery_goal(None)
        for members in teams.values():
            pts = [s.xy for s in members]
            # every pair: two carriers are one segment, three a triangle about the object
            zones += [(pts[i], pts[j], p.keep_off.radius_m) for i in range(len(pts))
                      for j in range(i + 1, len(pts))] or [(pts[0], pts[0], p.keep_off.radius_m)]
            carrying = any(s.state == 'transport' for s in members)
            if carrying and m.object_id is None and goal is not None and \
                    p.keep_off.ahead_m > 0.0:
                centre = np.mean(np.array(pts), axis=0)
                way = goal - centre
                length = float(np.linalg.norm(way))
                if length > 1e-6:
                    end = centre + min(length, p.keep_off.ahead_m) * way / length
                    zones.append(((float(centre[0]), float(centre[1])),
                                  (float(end[0]), float(end[1])), p.keep_off.radius_m))
        return zones
