# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The rules of the team negotiation: who carries, who leads, and what a call id names.

Pure functions, the same on every robot (so every robot resolves a conflict the same way):
:func:`best_assignment` picks the carriers of an auction, :func:`choose_leader` and
:func:`choose_new_leader` the leader at the award and at a role switch, and :func:`cfp_manager`,
:func:`cfp_names` and :func:`cfp_rank` read a call id ``manager/object/run/counter``. Applied by
:class:`omni_mm.agent.negotiation.Negotiation`.
"""

import itertools
import math
from typing import Mapping, Optional, Sequence, Set, Tuple

from omni_mm.agent.negotiation_types import XY
from omni_mm.agent.team_messages import Carrier

MAX_CANDIDATES = 8


def best_assignment(bids: Mapping[str, Sequence[Optional[float]]], carriers: int
                    ) -> Optional[Tuple[Carrier, ...]]:
    """
    Choose ``carriers`` robots and grasp points minimising the total bid cost.

    Ties are broken by the robot ids in grasp-point order, so the choice is deterministic.
    Only the :data:`MAX_CANDIDATES` cheapest bidders are considered.

    :param bids: robot -> cost to each grasp point (m), ``None`` = unreachable
    :param carriers: number of robots needed
    :returns: the carriers sorted by grasp index, or ``None`` when the bids cannot cover them
    """
    usable = {r: tuple(c) for r, c in bids.items() if any(x is not None for x in c)}
    if len(usable) < carriers or carriers < 1:
        return None
    n_points = min(len(c) for c in usable.values())
    if n_points < carriers:
        return None
    ranked = sorted(usable, key=lambda r: (min(x for x in usable[r] if x is not None), r))
    robots = sorted(ranked[:MAX_CANDIDATES])
    best_key = None
    best = None
    for points in itertools.combinations(range(n_points), carriers):
        for team in itertools.permutations(robots, carriers):
            costs = [usable[r][g] for r, g in zip(team, points)]
            if any(c is None for c in costs):
                continue
            key = (round(sum(costs), 6), points, team)
            if best_key is None or key < best_key:
                best_key = key
                best = tuple(Carrier(r, g, float(c)) for r, g, c in zip(team, points, costs))
    return best


def choose_leader(carriers: Sequence[Carrier], grasp_points: Sequence[XY],
                  goal: Optional[XY]) -> str:
    """Return the leader: grasp point nearest the goal, then lowest cost, then lowest id."""
    def rank(c: Carrier) -> Tuple[float, float, str]:
        if goal is not None and c.grasp_index < len(grasp_points):
            g = grasp_points[c.grasp_index]
            return (round(math.hypot(g[0] - goal[0], g[1] - goal[1]), 6), c.cost, c.robot)
        return (0.0, c.cost, c.robot)
    return min(carriers, key=rank).robot


def choose_new_leader(carriers: Sequence[Carrier], old_leader: str,
                      unavailable: Set[str]) -> Optional[str]:
    """Return the follower taking over the lead: lowest (cost, id) among the available ones."""
    options = [c for c in carriers if c.robot != old_leader and c.robot not in unavailable]
    if not options:
        return None
    return min(options, key=lambda c: (c.cost, c.robot)).robot


def cfp_manager(cfp_id: str) -> str:
    """Return the manager a call id names (``manager/object/...``)."""
    return cfp_id.partition('/')[0]


def cfp_names(cfp_id: str, object_id: str) -> bool:
    """Return whether call id ``cfp_id`` is about ``object_id`` (``manager/object/...``)."""
    manager, _, rest = cfp_id.partition('/')
    head, sep, _ = rest.rpartition('/')
    if not (manager and sep):
        return False
    return head == object_id or head.rpartition('/')[0] == object_id


def cfp_rank(cfp_id: str) -> Tuple[str, int]:
    """Order call ids ``manager/object/counter``: lower manager id first, then newer first."""
    manager, _, rest = cfp_id.partition('/')
    counter = rest.rpartition('/')[2]
    return (manager, -int(counter) if counter.isdigit() else 0)
