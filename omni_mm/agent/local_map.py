# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
A memory of the sonar echoes and a grid planner for going around what the reflex cannot pass.

The impedance reflex only sees the present scan, so in front of a wall or inside a U-shaped
trap it balances the attraction of the goal against the obstacle force and stops (a local
minimum). :class:`EchoMap` remembers the echoes for ``memory_s`` on a grid, inflates them by the
robot's radius, and :meth:`EchoMap.plan` finds a path to the target (A*, 8-connected) that goes
around everything seen so far; inflated cells are not forbidden but very expensive, so a robot
that starts close to a wall can still plan its way out.

Pure Python + numpy.
"""

import heapq
import math
from typing import List, Optional, Sequence, Tuple

import numpy as np


class EchoMap:
    """Occupancy grid of remembered echoes over a rectangular area."""

    def __init__(self, area: Sequence[float], resolution_m: float, inflate_m: float,
                 memory_s: float, blocked_cost: float = 50.0) -> None:
        """
        Create an empty map.

        :param area: (xmin, ymin, xmax, ymax), m
        :param resolution_m: cell size, m
        :param inflate_m: cells closer than this to an echo are (expensively) blocked, m
        :param memory_s: echoes older than this are forgotten, s
        :param blocked_cost: cost factor of crossing an inflated cell
        """
        self.xmin, self.ymin, xmax, ymax = (float(v) for v in area)
        self.res = float(resolution_m)
        self.nx = max(1, int(math.ceil((xmax - self.xmin) / self.res)))
        self.ny = max(1, int(math.ceil((ymax - self.ymin) / self.res)))
        self.seen = np.full((self.nx, self.ny), -math.inf)
        self.memory_s = float(memory_s)
        self.blocked_cost = float(blocked_cost)
        r = int(math.ceil(inflate_m / self.res))
        self._offsets = [(i, j) for i in range(-r, r + 1) for j in range(-r, r + 1)
                         if math.hypot(i, j) * self.res <= inflate_m]

    def cell(self, xy: Sequence[float]) -> Tuple[int, int]:
        """Return the (clipped) cell of a world point."""
        i = int((xy[0] - self.xmin) / self.res)
        j = int((xy[1] - self.ymin) / self.res)
        return min(max(i, 0), self.nx - 1), min(max(j, 0), self.ny - 1)

    def centre(self, cell: Tuple[int, int]) -> Tuple[float, float]:
        """Return the world centre of a cell."""
        return (self.xmin + (cell[0] + 0.5) * self.res, self.ymin + (cell[1] + 0.5) * self.res)

    def add(self, t: float, points: Sequence[Sequence[float]]) -> None:
        """Record echo points (world frame) seen at time ``t``."""
        for p in points:
            i = int((p[0] - self.xmin) / self.res)
            j = int((p[1] - self.ymin) / self.res)
            if 0 <= i < self.nx and 0 <= j < self.ny:
                self.seen[i, j] = t

    def blocked(self, t: float) -> np.ndarray:
        """Return the inflated occupancy at time ``t``, bool, shape (nx, ny)."""
        occ = self.seen >= t - self.memory_s
        out = np.zeros_like(occ)
        for di, dj in self._offsets:
            src = occ[max(0, -di):self.nx - max(0, di), max(0, -dj):self.ny - max(0, dj)]
            out[max(0, di):self.nx - max(0, -di), max(0, dj):self.ny - max(0, -dj)] |= src
        return out

    def line_free(self, t: float, a: Sequence[float], b: Sequence[float],
                  blocked: Optional[np.ndarray] = None) -> bool:
        """Return whether the segment a-b crosses no inflated cell (a's own cell excepted)."""
        grid = self.blocked(t) if blocked is None else blocked
        n = max(2, int(math.hypot(b[0] - a[0], b[1] - a[1]) / (0.5 * self.res)) + 1)
        start = self.cell(a)
        for s in np.linspace(0.0, 1.0, n):
            c = self.cell((a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])))
            if c != start and grid[c]:
                return False
        return True

    def plan(self, t: float, start: Sequence[float],
             goal: Sequence[float]) -> Optional[List[Tuple[float, float]]]:
        """Return a path of world points from ``start`` to ``goal`` (A*), or None."""
        grid = self.blocked(t)
        s, g = self.cell(start), self.cell(goal)
        steps = [(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)]
        best = {s: 0.0}
        parent = {s: None}
        frontier = [(0.0, s)]
        while frontier:
            _, c = heapq.heappop(frontier)
            if c == g:
                break
            base = best[c]
            for di, dj in steps:
                n = (c[0] + di, c[1] + dj)
                if not (0 <= n[0] < self.nx and 0 <= n[1] < self.ny):
                    continue
                cost = base + math.hypot(di, dj) * (self.blocked_cost if grid[n] else 1.0)
                if cost < best.get(n, math.inf):
                    best[n] = cost
                    parent[n] = c
                    h = math.hypot(g[0] - n[0], g[1] - n[1])
                    heapq.heappush(frontier, (cost + h, n))
        if g not in parent:
            return None
        path = []
        c = g
        while c is not None:
            path.append(self.centre(c))
            c = parent[c]
        path.reverse()
        path[-1] = (float(goal[0]), float(goal[1]))
        return path


def lookahead(path: Sequence[Tuple[float, float]], position: Sequence[float],
              distance_m: float) -> Tuple[float, float]:
    """Return the first path point at least ``distance_m`` from ``position`` (or the last)."""
    start = int(np.argmin([math.hypot(p[0] - position[0], p[1] - position[1]) for p in path]))
    for p in path[start:]:
        if math.hypot(p[0] - position[0], p[1] - position[1]) >= distance_m:
            return p
    return path[-1]
