# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
A memory of the sonar echoes and a grid planner for going around what the reflex cannot pass.

The impedance reflex only sees the present scan, so in front of a wall or inside a U-shaped
trap it balances the attraction of the goal against the obstacle force and stops (a local
minimum). :class:`EchoMap` remembers the echoes for ``memory_s`` on a grid, inflates them by the
robot's radius, and :meth:`EchoMap.plan` finds a path to the target (A*, 8-connected) that goes
around everything seen so far; inflated cells are not forbidden but very expensive, so a robot
that starts close to a wall can still plan its way out. Within ``clearance_m`` beyond the
inflation a cell costs more the closer it is to an echo (quadratic ramp up to ``1 +
clearance_cost``): paths run through the middle of a gap instead of along its inflated edge,
where the obstacle reflex would push the robot back.

:class:`PathKeeper` commits to one path (one way around the obstacles, a homotopy class): a new
plan replaces the kept one only when the kept one is blocked or the new one is clearly cheaper,
so the plan does not flip between the two sides of an obstacle from one replanning to the next.

:meth:`EchoMap.keep_off` adds zones the agent knows of without seeing them in its echoes (a bar
carried by other robots: the sonar does not see lifted bars), blocked like inflated echoes
until the next call.

Pure Python + numpy.
"""

import heapq
import math
from typing import Callable, List, Optional, Sequence, Tuple, Union

import numpy as np


#: a cell and its eight neighbours (EchoMap.occupied)
NEIGHBOURS = tuple((i, j) for i in (-1, 0, 1) for j in (-1, 0, 1))


class EchoMap:
    """Occupancy grid of remembered echoes over a rectangular area."""

    def __init__(self, area: Sequence[float], resolution_m: float, inflate_m: float,
                 memory_s: float, blocked_cost: float = 50.0, clearance_m: float = 0.0,
                 clearance_cost: float = 0.0) -> None:
        """
        Create an empty map.

        :param area: (xmin, ymin, xmax, ymax), m
        :param resolution_m: cell size, m
        :param inflate_m: cells closer than this to an echo are (expensively) blocked, m
        :param memory_s: echoes older than this are forgotten, s
        :param blocked_cost: cost factor of crossing an inflated cell
        :param clearance_m: width of the graded zone beyond the inflation, m (0: none)
        :param clearance_cost: extra cost factor at the inflation edge (0 at its outer edge)
        """
        self.xmin, self.ymin, xmax, ymax = (float(v) for v in area)
        self.res = float(resolution_m)
        self.nx = max(1, int(math.ceil((xmax - self.xmin) / self.res)))
        self.ny = max(1, int(math.ceil((ymax - self.ymin) / self.res)))
        self._seen = np.full((self.nx, self.ny), -math.inf)
        self._version = 0       # counts the changes of the memory and the zones
        self._blocked_at: Optional[Tuple[Tuple[float, int, float], np.ndarray]] = None
        self.memory_s = float(memory_s)
        self.blocked_cost = float(blocked_cost)
        self.inflate_m = float(inflate_m)
        self.clearance_m = float(clearance_m)
        self.clearance_cost = float(clearance_cost)
        r = int(math.ceil(inflate_m / self.res))
        self._offsets = [(i, j) for i in range(-r, r + 1) for j in range(-r, r + 1)
                         if math.hypot(i, j) * self.res <= inflate_m]
        reach = inflate_m + clearance_m
        r = int(math.ceil(reach / self.res))
        # (di, dj, distance) sorted by distance: the first shift that hits is the nearest echo
        self._ring = sorted(((i, j, math.hypot(i, j) * self.res)
                             for i in range(-r, r + 1) for j in range(-r, r + 1)
                             if math.hypot(i, j) * self.res <= reach), key=lambda o: o[2])
        self._zones: Optional[np.ndarray] = None     # keep-off cells, bool (nx, ny)
        self._centres: Optional[Tuple[np.ndarray, np.ndarray]] = None

    @property
    def seen(self) -> np.ndarray:
        """
        Return when each cell last held an echo, s (-inf: never, or forgotten); read-only.

        Changed through :meth:`add` and :meth:`forget` only: :meth:`blocked` is computed once
        per time and change (the planner and the checks ask for it many times a tick).
        """
        view = self._seen.view()
        view.flags.writeable = False
        return view

    def cell(self, xy: Sequence[float]) -> Tuple[int, int]:
        """Return the (clipped) cell of a world point."""
        i = int((xy[0] - self.xmin) / self.res)
        j = int((xy[1] - self.ymin) / self.res)
        return min(max(i, 0), self.nx - 1), min(max(j, 0), self.ny - 1)

    def cells(self, x: np.ndarray, y: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Return :meth:`cell` of each point of the world coordinate arrays ``x``, ``y``."""
        # (minimum/maximum: np.clip costs several times as much on the small arrays here)
        i = np.minimum(np.maximum(((x - self.xmin) / self.res).astype(int), 0), self.nx - 1)
        j = np.minimum(np.maximum(((y - self.ymin) / self.res).astype(int), 0), self.ny - 1)
        return i, j

    def centre(self, cell: Tuple[int, int]) -> Tuple[float, float]:
        """Return the world centre of a cell."""
        return (self.xmin + (cell[0] + 0.5) * self.res, self.ymin + (cell[1] + 0.5) * self.res)

    def add(self, t: float, points: Sequence[Sequence[float]]) -> None:
        """Record echo points (world frame) seen at time ``t``."""
        for p in points:
            i = int((p[0] - self.xmin) / self.res)
            j = int((p[1] - self.ymin) / self.res)
            if 0 <= i < self.nx and 0 <= j < self.ny:
                self._seen[i, j] = t
                self._version += 1

    def forget(self, rays: Sequence[Sequence[float]], keep_m: float) -> None:
        """
        Forget the echoes remembered on stretches since seen free.

        Each ray is ``(x0, y0, x1, y1)``, a sensor's axis seen free from (x0, y0) to its echo
        or its range limit (x1, y1). The cells along it are cleared up to ``keep_m`` short of
        its end, so the cells of a present echo, and its neighbours for the range noise, are
        kept. A sonar reading is the nearest echo across its cone, so its axis is free up to
        the reading. This is how another robot that passed, or a bar since carried away,
        leaves the memory (the raytrace clearing of occupancy grids): kept for
        ``memory_s`` they would block the way long after they left.
        """
        r = np.asarray(rays, dtype=float).reshape(-1, 4)
        length = np.hypot(r[:, 2] - r[:, 0], r[:, 3] - r[:, 1]) - keep_m
        seen_free = length > 0.0
        r, length = r[seen_free], length[seen_free]
        if not len(r):
            return
        # every ray's samples at once, half a cell apart from its start (this runs every tick
        # for every robot: a loop over the 16 rays took six times as long)
        step = 0.5 * self.res
        count = np.ceil(length / step).astype(int)
        ray = np.repeat(np.arange(len(r)), count)
        k = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
        s = (k * step) / (length + keep_m)[ray]
        i = ((r[ray, 0] + s * (r[ray, 2] - r[ray, 0]) - self.xmin) / self.res).astype(int)
        j = ((r[ray, 1] + s * (r[ray, 3] - r[ray, 1]) - self.ymin) / self.res).astype(int)
        inside = (i >= 0) & (i < self.nx) & (j >= 0) & (j < self.ny)
        self._seen[i[inside], j[inside]] = -math.inf
        self._version += 1

    def keep_off(self, zones: Sequence[Tuple[Sequence[float], Sequence[float], float]]) -> None:
        """
        Set the keep-off zones, replacing the previous ones (an empty list clears them).

        Each zone is ``(a, b, radius_m)``: the cells whose centre lies within ``radius_m`` of
        the segment a-b (a disc when a == b). They count as blocked in :meth:`blocked`, and
        cost ``blocked_cost`` in :meth:`cost`, whatever the echoes say.
        """
        self._zones = self.zone_mask(zones) if zones else None
        self._version += 1

    def zone_mask(self, zones: Sequence[Tuple[Sequence[float], Sequence[float], float]]
                  ) -> np.ndarray:
        """Return the cells whose centre lies within one of the zones (as :meth:`keep_off`)."""
        if self._centres is None:
            xs = self.xmin + (np.arange(self.nx) + 0.5) * self.res
            ys = self.ymin + (np.arange(self.ny) + 0.5) * self.res
            self._centres = tuple(np.meshgrid(xs, ys, indexing='ij'))
        cx, cy = self._centres
        mask = np.zeros((self.nx, self.ny), dtype=bool)
        for a, b, radius in zones:
            ax, ay, bx, by = float(a[0]), float(a[1]), float(b[0]), float(b[1])
            dx, dy = bx - ax, by - ay
            length2 = dx * dx + dy * dy
            if length2 > 0.0:
                s = np.clip(((cx - ax) * dx + (cy - ay) * dy) / length2, 0.0, 1.0)
            else:
                s = 0.0
            mask |= np.hypot(cx - ax - s * dx, cy - ay - s * dy) <= float(radius)
        return mask

    def in_zone(self, xy: Sequence[float]) -> bool:
        """Return whether a world point's cell is in a keep-off zone."""
        return self._zones is not None and bool(self._zones[self.cell(xy)])

    def _grown(self, occ: np.ndarray, offsets: Sequence[Tuple[int, int]]) -> np.ndarray:
        """Return ``occ`` shifted by every cell offset and or-ed (a dilation), bool."""
        out = np.zeros_like(occ)
        for di, dj in offsets:
            src = occ[max(0, -di):self.nx - max(0, di), max(0, -dj):self.ny - max(0, dj)]
            out[max(0, di):self.nx - max(0, -di), max(0, dj):self.ny - max(0, -dj)] |= src
        return out

    def occupied(self, t: float) -> np.ndarray:
        """
        Return the remembered echo cells at time ``t``, grown by one cell, bool, (nx, ny).

        Not inflated and without keep-off zones: what a thin thing (a carried object) must not
        cross. The one-cell growth closes the gaps between diagonal neighbours of a wall's
        face, which a sampled line could slip through.
        """
        return self._grown(self._seen >= t - self.memory_s, NEIGHBOURS)

    def blocked(self, t: float) -> np.ndarray:
        """
        Return the inflated occupancy at time ``t`` (keep-off zones too), bool, (nx, ny).

        Read-only: the same array until the time, the memory or the zones change.
        """
        key = (float(t), self._version, self.memory_s)
        if self._blocked_at is not None and self._blocked_at[0] == key:
            return self._blocked_at[1]
        out = self._grown(self._seen >= t - self.memory_s, self._offsets)
        if self._zones is not None:
            out |= self._zones
        out.flags.writeable = False
        self._blocked_at = (key, out)
        return out

    def distance(self, t: float, extra: Optional[np.ndarray] = None) -> np.ndarray:
        """
        Return each cell's distance to the nearest remembered echo cell, m, shape (nx, ny).

        Exact up to the cell size within ``inflate_m + clearance_m``; inf beyond. ``extra``
        (bool, the map's shape): cells taken as echo cells too.
        """
        occ = self._seen >= t - self.memory_s
        if extra is not None:
            occ = occ | extra
        out = np.full(occ.shape, math.inf)
        for di, dj, d in self._ring:
            src = occ[max(0, -di):self.nx - max(0, di), max(0, -dj):self.ny - max(0, dj)]
            dst = out[max(0, di):self.nx - max(0, -di), max(0, dj):self.ny - max(0, -dj)]
            np.minimum(dst, np.where(src, d, math.inf), out=dst)
        return out

    def cost(self, t: float, extra: Optional[np.ndarray] = None) -> np.ndarray:
        """
        Return the cost factor of entering each cell, shape (nx, ny).

        ``blocked_cost`` within ``inflate_m`` of an echo; beyond it a quadratic ramp from
        ``1 + clearance_cost`` down to 1 at ``inflate_m + clearance_m``; 1 elsewhere.
        ``extra``: cells taken as echo cells too (:meth:`distance`).
        """
        d = self.distance(t, extra)
        out = np.ones(d.shape)
        if self.clearance_m > 0.0 and self.clearance_cost > 0.0:
            x = np.clip((self.inflate_m + self.clearance_m - d) / self.clearance_m, 0.0, 1.0)
            out += self.clearance_cost * x * x
        out[d <= self.inflate_m] = self.blocked_cost
        if self._zones is not None:
            out[self._zones] = self.blocked_cost
        return out

    def path_cost(self, t: float, path: Sequence[Sequence[float]],
                  cost: Optional[np.ndarray] = None) -> float:
        """Return the cost of a path of world points on the current grid (as :meth:`plan`)."""
        grid = self.cost(t) if cost is None else cost
        total = 0.0
        for a, b in zip(path[:-1], path[1:]):
            length = math.hypot(b[0] - a[0], b[1] - a[1])
            n = max(1, int(math.ceil(length / self.res)))
            for k in range(n):
                s = (k + 0.5) / n
                c = self.cell((a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])))
                total += grid[c] * length / n / self.res
        return total

    def line_free(self, t: float, a: Sequence[float], b: Sequence[float],
                  blocked: Optional[np.ndarray] = None) -> bool:
        """Return whether the segment a-b crosses no inflated cell (a's own cell excepted)."""
        grid = self.blocked(t) if blocked is None else blocked
        n = max(2, int(math.hypot(b[0] - a[0], b[1] - a[1]) / (0.5 * self.res)) + 1)
        # the samples half a cell apart, all at once (the checks run many times a tick)
        s = np.linspace(0.0, 1.0, n)
        i, j = self.cells(a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]))
        start = self.cell(a)
        return not bool((grid[i, j] & ((i != start[0]) | (j != start[1]))).any())

    def plan(self, t: float, start: Sequence[float], goal: Sequence[float],
             cost: Optional[np.ndarray] = None) -> Optional[List[Tuple[float, float]]]:
        """Return a path of world points from ``start`` to ``goal`` (A*), or None."""
        grid = self.cost(t) if cost is None else cost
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
                cost = base + math.hypot(di, dj) * grid[n]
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


def closest_on_segment(point: Sequence[float], a: Sequence[float],
                       b: Sequence[float]) -> Tuple[float, float]:
    """
    Return ``(u, distance)``: where on the segment a-b the point is closest, and how far.

    ``u`` in [0, 1] from a to b (0 for a degenerate segment); distance in m.
    """
    ax, ay = float(a[0]), float(a[1])
    vx, vy = float(b[0]) - ax, float(b[1]) - ay
    px, py = float(point[0]) - ax, float(point[1]) - ay
    den = vx * vx + vy * vy
    u = 0.0 if den < 1e-12 else min(1.0, max(0.0, (px * vx + py * vy) / den))
    return u, math.hypot(px - u * vx, py - u * vy)


def lookahead(path: Sequence[Tuple[float, float]], position: Sequence[float],
              distance_m: float) -> Tuple[float, float]:
    """Return the first path point at least ``distance_m`` from ``position`` (or the last)."""
    start = int(np.argmin([math.hypot(p[0] - position[0], p[1] - position[1]) for p in path]))
    for p in path[start:]:
        if math.hypot(p[0] - position[0], p[1] - position[1]) >= distance_m:
            return p
    return path[-1]


class PathKeeper:
    """
    One committed path to a target, replanned periodically with hysteresis.

    Every ``period_s`` a fresh plan is made; it replaces the kept path only when it costs less
    than ``switch_ratio`` times the kept path's remaining cost on the current map (the kept
    path became blocked: its cost jumps by the inflated cells it crosses; or the new way is
    clearly shorter). A robot that left the kept path by more than ``off_path_m`` takes the
    fresh plan. A straight segment to the target through cells of cost 1 needs no path.
    """

    def __init__(self, period_s: float, switch_ratio: float, off_path_m: float = 1.0) -> None:
        """Start without a path."""
        self.period_s = float(period_s)
        self.switch_ratio = float(switch_ratio)
        self.off_path_m = float(off_path_m)
        self.path: Optional[List[Tuple[float, float]]] = None
        self.target: Optional[Tuple[float, float]] = None
        self.t = -math.inf
        self.switches = 0
        self.version = 0    #: counts the changes of the followed path (None included)

    def clear(self) -> None:
        """Forget the path (a new target or a new episode)."""
        self.path, self.target, self.t = None, None, -math.inf

    def update(self, t: float, echo_map: EchoMap, position: Sequence[float],
               target: Sequence[float],
               extra: Union[None, np.ndarray, Callable[[], np.ndarray]] = None
               ) -> Optional[List[Tuple[float, float]]]:
        """
        Return the path to follow now (None: go straight to the target).

        ``extra`` (bool, the map's shape): cells taken as echo cells, inflated like them, in
        the plans made now (a carrying leader's own team; not keep-off zones, which are not
        inflated); or a callable returning them, called only when a plan is made (once a
        ``period_s``, the caller ticking faster).
        """
        tgt = (float(target[0]), float(target[1]))
        if self.target is None or math.hypot(tgt[0] - self.target[0],
                                             tgt[1] - self.target[1]) > echo_map.res:
            self.clear()
            self.target = tgt
        if t - self.t < self.period_s:
            return self.path
        self.t = t
        before = self.path
        cells = extra() if callable(extra) else extra
        self.path = self._choose(t, echo_map, (float(position[0]), float(position[1])), tgt,
                                 cells)
        if self.path is not before:
            self.version += 1
        return self.path

    def _choose(self, t: float, echo_map: EchoMap, pos: Tuple[float, float],
                tgt: Tuple[float, float], extra: Optional[np.ndarray] = None
                ) -> Optional[List[Tuple[float, float]]]:
        cost = echo_map.cost(t, extra)
        if echo_map.path_cost(t, [pos, tgt], cost) <= math.hypot(
                tgt[0] - pos[0], tgt[1] - pos[1]) / echo_map.res + 1e-6:
            return None
        fresh = echo_map.plan(t, pos, tgt, cost)
        kept = self.remaining(pos)
        if kept is None or fresh is None or self._off_path(pos):
            return fresh if fresh is not None else self.path
        if echo_map.path_cost(t, fresh, cost) < \
                self.switch_ratio * echo_map.path_cost(t, kept, cost):
            self.switches += 1
            return fresh
        return self.path

    def _off_path(self, pos: Tuple[float, float]) -> bool:
        d = min(math.hypot(p[0] - pos[0], p[1] - pos[1]) for p in self.path)
        return d > self.off_path_m

    def remaining(self, position: Sequence[float]) -> Optional[List[Tuple[float, float]]]:
        """Return the kept path from the robot on (its closest point onward), or None."""
        if not self.path:
            return None
        pts = self.path
        k = int(np.argmin([math.hypot(p[0] - position[0], p[1] - position[1]) for p in pts]))
        return [(float(position[0]), float(position[1]))] + list(pts[k + 1:] or pts[-1:])

    def remaining_length(self, position: Sequence[float]) -> Optional[float]:
        """Return the length of the kept path from the robot to its end, m (None: no path)."""
        rest = self.remaining(position)
        if rest is None:
            return None
        return float(sum(math.hypot(b[0] - a[0], b[1] - a[1])
                         for a, b in zip(rest[:-1], rest[1:])))
