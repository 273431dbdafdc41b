# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The carriers' shared echoes: what this robot sends its partners, and what it keeps of theirs.

A mixin of :class:`~omni_mm.agent.behaviour.machine.BehaviourMachine`.
"""

from typing import Optional, Sequence, Tuple

import numpy as np
from omni_mm.agent.behaviour import geometry as geo
from omni_mm.agent.local_map import EchoMap
from omni_mm.agent.perception import PerceptionSnapshot

#: states in which a carrier shares its echoes with its partners and takes theirs
SHARING = ('carry', 'comply')
#: cells of echoes kept for one shared_echoes message (the schema's maxItems)
MAX_SHARED_ECHOES = 400


class EchoSharing:
    """Echoes in and out while carrying, and the echoes the echo memory takes."""

    def take_shared_echoes(self) -> Optional[Tuple[str, Tuple[Tuple[float, float], ...]]]:
        """
        Return ``(object_id, points)``: the echoes this carrier saw since the last call.

        One point per echo-memory cell (the latest), without the partners (as remembered),
        only what this robot saw itself: echoes its partners sent are not sent on (two
        carriers would keep each other's echoes alive). ``None`` when not carrying or nothing
        was seen.
        """
        m = self.m
        out, m.echoes_out = m.echoes_out, {}
        if not out or m.state not in SHARING or not m.object_id or \
                self.params.carry.share_echoes_s <= 0.0:
            return None
        return m.object_id, tuple(out.values())

    def add_shared_echoes(self, t: float, object_id: str,
                          points: Sequence[Sequence[float]]) -> int:
        """
        Add a partner's echoes of the object carried together to this robot's picture.

        Ignored unless this robot carries ``object_id`` (the node checks that the sender is a
        partner, :meth:`Assignment.from_partner`). Non-finite points are dropped. They are
        kept apart from the echo memory paths are planned over, for
        ``carry.partner_echo_memory_s``, and read by the straddle check only; the points near
        this robot's own grasp point (within ``carry.mask_m``) are dropped: the sender left out
        the echoes of its partners itself, and the wall beside the sender is what the check is
        for (a wall end 1 m from the old leader, inside the pen, is within the mask of its grasp
        point).
        Return how many were added.
        """
        m, p = self.m, self.params
        if p.carry.share_echoes_s <= 0.0 or m.echo_map is None or m.state not in SHARING or \
                object_id != m.object_id or not points:
            return 0
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        pts = pts[np.isfinite(pts).all(axis=1)]
        own = m.grasp_index is not None and 0 <= m.grasp_index < len(m.team_grasps)
        mask, into = (m.team_grasps[m.grasp_index],) if own else (), self._partner_map()
        if mask and p.carry.mask_m > 0.0 and len(pts):
            pts = pts[geo.beyond(pts, mask, p.carry.mask_m)]
        into.add(t, pts)
        return int(len(pts))

    def _partner_map(self) -> EchoMap:
        """Return the memory of the partners' echoes kept apart (made on first use)."""
        m, p = self.m, self.params
        if m.partner_map is None:
            m.partner_map = EchoMap(p.search_area_m, p.map.resolution_m, 0.0,
                                    p.carry.partner_echo_memory_s)
        m.partner_map.memory_s = p.carry.partner_echo_memory_s
        return m.partner_map

    def _collect_shared(self, percept: PerceptionSnapshot,
                        mapped: Sequence[Sequence[float]]) -> None:
        m = self.m
        if self.params.carry.share_echoes_s <= 0.0 or m.state not in SHARING or not m.object_id:
            m.echoes_out, m.team_grasps = {}, ()
            return
        obj = self._object(percept, m.object_id)
        if obj is not None:
            m.team_grasps = tuple(obj.grasp_points)
        for e in mapped:
            cell = m.echo_map.cell(e)
            if cell in m.echoes_out or len(m.echoes_out) < MAX_SHARED_ECHOES:
                m.echoes_out[cell] = (round(float(e[0]), 3), round(float(e[1]), 3))

    def _map_echoes(self, percept: PerceptionSnapshot) -> Tuple[Tuple[float, float], ...]:
        """Return the echoes for the echo memory: while carrying, without the partners."""
        m, p = self.m, self.params
        if m.state not in ('grasp', 'carry', 'comply') or p.carry.mask_m <= 0.0 or \
                not percept.echoes:
            return percept.echoes
        obj = self._object(percept, m.object_id)
        if obj is None:
            return percept.echoes
        others = [g for k, g in enumerate(obj.grasp_points) if k != m.grasp_index]
        if not others:
            return percept.echoes
        keep = geo.beyond(np.asarray(percept.echoes, dtype=float), others, p.carry.mask_m)
        return tuple(e for e, kept in zip(percept.echoes, keep) if kept)
