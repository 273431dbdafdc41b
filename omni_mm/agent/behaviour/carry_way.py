# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The way handed over: a holding leader's planned way, pulled along by the new leader.

A mixin of :class:`~omni_mm.agent.behaviour.carry.CarryState` (``lead_out.share_way_m``).
"""

import math
from typing import Optional, Tuple

import numpy as np
from omni_mm.agent.behaviour import geometry as geo
from omni_mm.agent.perception import PerceptionSnapshot
from omni_mm.agent.team_messages import MAX_WAY_POINTS

SHARED_WAY_STEP_M = 0.25   # a shared way's points are at least this far apart, m
SHARED_WAY_COS = 0.5   # a way handed over is led while it runs within 60 deg of the team's axis


class SharedWay:
    """Hand a way over (the holding leader), and lead along the way handed over."""

    def _way_to_share(self, pos: np.ndarray, target: np.ndarray
                      ) -> Tuple[Tuple[float, float], ...]:
        """
        Return the first ``lead_out.share_way_m`` of this leader's way to ``target``, from ``pos``.

        The kept path when there is one (else the straight line), resampled at least
        ``SHARED_WAY_STEP_M`` apart, at most ``MAX_WAY_POINTS`` (role_switch).
        """
        m, p = self.m, self.params
        if p.lead_out.share_way_m <= 0.0:
            return ()
        kept = m.keeper is not None and p.carry.plan and m.keeper.target is not None and \
            math.hypot(m.keeper.target[0] - target[0], m.keeper.target[1] - target[1]) <= \
            p.map.resolution_m
        path = m.keeper.remaining(pos) if kept else None   # (a path to another target: no)
        pts = [tuple(map(float, w)) for w in path] if path else \
            [tuple(map(float, pos)), tuple(map(float, target))]
        out = [pts[0]]
        left = p.lead_out.share_way_m
        for a, b in zip(pts[:-1], pts[1:]):
            seg = math.hypot(b[0] - a[0], b[1] - a[1])
            if seg >= left:
                s = left / seg if seg > 0.0 else 0.0
                out.append((a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])))
                break
            left -= seg
            if math.hypot(b[0] - out[-1][0], b[1] - out[-1][1]) >= SHARED_WAY_STEP_M:
                out.append(b)
        if len(out) > MAX_WAY_POINTS:
            keep = np.linspace(0, len(out) - 1, MAX_WAY_POINTS).round().astype(int)
            out = [out[k] for k in keep]
        return tuple((round(x, 3), round(y, 3)) for x, y in out) if len(out) >= 2 else ()

    def _take_shared_way(self, t: float, percept: PerceptionSnapshot, back: np.ndarray
                         ) -> Optional[str]:
        """
        Take the way the old leader handed over: lead the old leader along its own way.

        The old leader held because its way (planned on its own echo memory, which sees what
        blocked it) goes back through this robot. This robot now pulls it along that way:
        it heads for the way's point ahead of the old leader plus the team's length along the
        way's direction there, so the old leader, trailing, goes where it planned (a towed
        trailer follows its hitch; moving the way over to start here instead, the team did not
        translate with it and the trailer was dragged round the pen's corner). It is taken
        when the way starts away from this robot and the places it puts this robot are free in
        this robot's own echo memory: that is how the two memories agree. In the seeds that
        deadlocked (leader_blocked) the carrier inside the pen planned out of its mouth, the
        other, not seeing the pen, straight through it, and each held in turn (36 switches in
        400 s). Returns why the way was not taken (None: taken, or nothing to take).
        """
        m = self.m
        lead = self.lead
        way, lead.shared_pending = [tuple(map(float, w)) for w in lead.shared_pending], ()
        arc = geo.arc_lengths(way)
        if len(way) < 2 or arc[-1] < 1e-6:
            return None
        if float(geo.direction(way, arc, 0.0) @ -back) < SHARED_WAY_COS:
            m.reason = 'the way handed over does not start away from this robot: not taken'
            return m.reason
        # the places over the team's length ahead (farther on the way turns, the team with it,
        # and the places are checked as it goes)
        _, reach = self._far_carrier(percept, back)
        places = [np.array(geo.along(way, arc, s)) + reach * geo.direction(way, arc, s)
                  for s in np.arange(0.0, min(arc[-1], reach) + 1e-9, SHARED_WAY_STEP_M)]
        if m.echo_map is not None:
            blocked = m.echo_map.blocked(t)
            if not all(m.echo_map.line_free(t, a, b, blocked)
                       for a, b in zip(places[:-1], places[1:])):
                m.reason = 'the way handed over is blocked here: not taken'
                return m.reason
        lead.shared_way = way
        lead.shared_progress.reset(t)
        lead.lead_out_pending = False
        m.reason = f'new leader: pulling the old leader along its way ({arc[-1]:.1f} m)'
        return None

    def _shared_via(self, t: float, percept: PerceptionSnapshot, back: Optional[np.ndarray]
                    ) -> Optional[np.ndarray]:
        """
        Return where the platform heads for on the handed-over way, or None when it ends.

        It ends when the old leader is at its end, when it makes no progress for
        ``motion.progress_window_s``, where this robot's own echo memory finds the next stretch
        blocked, and where the way turns away from the team's axis (cosine
        below ``SHARED_WAY_COS``): the old leader's way then goes forward for it, and the lead
        goes back to it (this robot's own way there holds, or leads if it is free).
        """
        m, p = self.m, self.params
        lead = self.lead
        way = lead.shared_way
        pos = np.array(percept.pose[:2], dtype=float)
        if back is None:
            return None
        far, reach = self._far_carrier(percept, back)
        arc = geo.arc_lengths(way)
        s = geo.project(way, arc, far)
        lead.shared_progress.update(t, arc[-1] - s, p.motion.min_progress_m)
        why = None
        if arc[-1] - s <= p.approach.standoff_reached_m:
            why = 'the old leader is at the end of its way'
        elif lead.shared_progress.stalled(t, p.motion.progress_window_s):
            why = 'no progress along the way handed over'
        elif float(geo.direction(way, arc, s) @ -back) < SHARED_WAY_COS:
            why = 'the way handed over turns away from the team'
        if why is not None:
            lead.shared_way = None
            m.reason = why + ': own way'
            return None
        ahead = min(s + p.motion.path_lookahead_m, arc[-1])
        target = np.array(geo.along(way, arc, ahead)) + reach * geo.direction(way, arc, ahead)
        step = target - pos
        via = pos + geo.unit(step) * min(float(np.linalg.norm(step)),
                                         p.motion.slow_down_m + p.motion.lead_max_m)
        if m.echo_map is not None and not m.echo_map.line_free(t, pos, via):
            lead.shared_way = None
            m.reason = 'the way handed over is blocked ahead: own way'
            return None
        return via
