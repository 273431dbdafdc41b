# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Contacts between robot bodies (circles) and the world: no interpenetration, events counted.

Each physics sub-step, :func:`resolve` projects every penetrating body out along the contact
normal and removes the velocity component into the contact (a perfectly inelastic, frictionless
contact), for all robots at once. A contact pair (robot, shape) that was apart and touches is one
collision *event* (rising edge), counted per robot by :class:`ContactTracker`.

A lifted (carried) object is a planar rigid body: :func:`resolve_bar` pushes it out of the
obstacles and walls it meets and applies, at each contact, the frictionless inelastic impulse
that stops its approach there (its holders then feel the contact through their grasp springs).
Its contacts are counted per object (:meth:`ContactTracker.update_objects`). It passes over the
bars lying on the floor.
"""

import math
from typing import Collection, Dict, List, Optional, Sequence, Set, Tuple

import numpy as np

from omni_mm.world import geometry

#: a carried object's axis is sampled this often for its contacts, m
OBJECT_SAMPLE_M = 0.05


def axis_points(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Return points along the segment ab, ends included, at most OBJECT_SAMPLE_M apart (n, 2)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    n = max(2, int(np.ceil(float(np.linalg.norm(b - a)) / OBJECT_SAMPLE_M)) + 1)
    return a[None, :] + np.linspace(0.0, 1.0, n)[:, None] * (b - a)[None, :]


def static_distances(points: np.ndarray, circles, boxes, size, walls: bool
                     ) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return signed distances and outward normals from points to every static shape.

    Columns are circles, then boxes, then the four walls (when ``walls``).

    :returns: ``(d (P, S), n (P, S, 2))``
    """
    ds, ns = [], []
    if len(circles[0]):
        d, n = geometry.circle_distance(points, *circles)
        ds.append(d)
        ns.append(n)
    if len(boxes[0]):
        d, n = geometry.box_distance(points, *boxes)
        ds.append(d)
        ns.append(n)
    if walls:
        d, n = geometry.room_distance(points, size)
        ds.append(d)
        ns.append(n)
    if not ds:
        return np.zeros((len(points), 0)), np.zeros((len(points), 0, 2))
    return np.concatenate(ds, axis=1), np.concatenate(ns, axis=1)


def resolve_bar(pose: np.ndarray, vel: np.ndarray, length: float, half_width: float,
                mass: float, inertia: float, circles, boxes, size, walls: bool,
                mask: np.ndarray, iterations: int = 3) -> bool:
    r"""
    Push a lifted bar out of the static shapes and stop its approach at each contact.

    The bar is its axis (sampled by :func:`axis_points`) thickened by ``half_width``. For each
    shape it penetrates (a column of :func:`static_distances` where ``mask`` is true: obstacles
    and walls, not bars lying on the floor) the bar is translated out along the normal at its
    deepest point, and at its contact point (the mean of its penetrating points that close
    in, weighted by depth) the impulse :math:`j = -v_n / (1/m + (r \times n)^2 / I)` along
    the normal ``n`` (``r`` from the centre, :math:`v_n` that point's normal velocity, below
    0) is applied: that point's normal velocity becomes 0 and the tangential motion is kept
    (frictionless, perfectly inelastic: the kinetic energy never grows). Repeated up to
    ``iterations`` times (several shapes at once, a corner).

    :param pose: (x, y, yaw), modified in place
    :param vel: (vx, vy, yaw rate), modified in place
    :returns: whether the bar touched anything
    """
    hit = False
    for _ in range(iterations):
        a, b = bar_ends(pose, length)
        pts = axis_points(a, b)
        d, normals = static_distances(pts, circles, boxes, size, walls)
        pen = np.where(mask[None, :], half_width - d, -np.inf)
        cols = np.nonzero((pen > 0.0).any(axis=0))[0]
        if not len(cols):
            break
        hit = True
        for s in cols:
            inside = np.nonzero(pen[:, s] > 0.0)[0]
            k = inside[np.argmax(pen[inside, s])]
            rel = pts[inside] - pose[None, :2]      # (the same after the translation)
            pose[:2] += pen[k, s] * normals[k, s]
            vp = vel[None, :2] + vel[2] * np.stack([-rel[:, 1], rel[:, 0]], axis=1)
            vn = np.einsum('ij,ij->i', vp, normals[inside, s])
            closing = vn < 0.0
            if not closing.any():
                continue
            # the contact point: the closing points' mean, weighted by their depth (a bar
            # flat against a wall is stopped at its middle, without a spin)
            w = pen[inside[closing], s]
            r = (w[:, None] * rel[closing]).sum(axis=0) / w.sum()
            n = (w[:, None] * normals[inside[closing], s]).sum(axis=0)
            if not float(np.linalg.norm(n)) > 1e-12:
                continue
            n = n / np.linalg.norm(n)
            rn = float(r[0] * n[1] - r[1] * n[0])
            v_n = float((vel[:2] + vel[2] * np.array([-r[1], r[0]])) @ n)
            if v_n >= 0.0:
                continue
            impulse = -v_n / (1.0 / mass + rn * rn / inertia)
            vel[:2] += impulse * n / mass
            vel[2] += impulse * rn / inertia
    return hit


def bar_gap(pose: np.ndarray, length: float, half_width: float, circles, boxes, size,
            walls: bool, mask: np.ndarray) -> float:
    """
    Return how far a bar's axis points may move before it could touch a shape, m.

    Signed distances are 1-Lipschitz in the point: no axis point is nearer a shape than the
    centre's distance less half the length, so a bar whose points all moved less than this
    (its centre's displacement plus its turn times half its length) penetrates nothing, and
    :func:`resolve_bar` would change nothing (the broad phase; inf: no shape).
    """
    d, _ = static_distances(np.asarray(pose[:2], dtype=float)[None, :], circles, boxes, size,
                            walls)
    d = d[0][mask] if d.size else d.reshape(-1)
    return float(d.min()) - 0.5 * length - half_width if d.size else float('inf')


def bar_ends(pose: np.ndarray, length: float) -> Tuple[np.ndarray, np.ndarray]:
    """Return the two ends of the axis of a bar at ``pose`` (x, y, yaw), m."""
    u = np.array([np.cos(pose[2]), np.sin(pose[2])])
    half = 0.5 * length * u
    return pose[:2] - half, pose[:2] + half


def resolve(pos: np.ndarray, vel: np.ndarray, radii: np.ndarray, circles, boxes, size,
            walls: bool, iterations: int = 3) -> None:
    """
    Project bodies out of static shapes and of each other; remove approaching velocity.

    :param pos: body centres, shape (R, 2), modified in place
    :param vel: body velocities, shape (R, 2), modified in place
    :param radii: body radii, shape (R,)
    """
    n = len(pos)
    for _ in range(iterations):
        moved = False
        d, normals = static_distances(pos, circles, boxes, size, walls)
        if d.size:
            pen = radii[:, None] - d                                   # (R, S)
            for r, s in zip(*np.nonzero(pen > 0.0)):
                nrm = normals[r, s]
                pos[r] += pen[r, s] * nrm
                vn = vel[r] @ nrm
                if vn < 0.0:
                    vel[r] -= vn * nrm
                moved = True
        if n > 1:
            rel = pos[:, None, :] - pos[None, :, :]
            dist = np.linalg.norm(rel, axis=2)
            pen = radii[:, None] + radii[None, :] - dist
            iu = np.triu_indices(n, 1)
            for i, j in zip(iu[0][pen[iu] > 0.0], iu[1][pen[iu] > 0.0]):
                nrm = rel[i, j] / dist[i, j] if dist[i, j] > 1e-12 else np.array([1.0, 0.0])
                pos[i] += 0.5 * pen[i, j] * nrm
                pos[j] -= 0.5 * pen[i, j] * nrm
                vn = (vel[i] - vel[j]) @ nrm
                if vn < 0.0:
                    vel[i] -= 0.5 * vn * nrm
                    vel[j] += 0.5 * vn * nrm
                moved = True
        if not moved:
            break


def contact_budget(start: np.ndarray, radii: np.ndarray, distances: np.ndarray
                   ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return how far each body may move this step before it could touch something.

    Signed distances are 1-Lipschitz in the point, so a body that moved less than its gap
    to every static shape (and less than a pair's gap minus the other's displacement)
    cannot penetrate: :func:`resolve` would change nothing and is skipped. The shapes must not
    change inside the step (in the world, events fire and grasps change the floor bars between
    steps; lifted bars are resolved on their own, and robots do not meet them).

    :param start: body centres at the start of the step, shape (R, 2)
    :param radii: body radii, shape (R,)
    :param distances: signed distances of ``start`` to the static shapes (:func:`static_distances`)
    :returns: ``(start (R, 2), static gap (R,), pair gap (R, R))``, gaps minus a margin
    """
    margin = 1e-9
    static = (distances - radii[:, None]).min(axis=1) - margin if distances.size else \
        np.full(len(start), math.inf)
    dist = np.linalg.norm(start[:, None, :] - start[None, :, :], axis=2)
    pair = dist - radii[:, None] - radii[None, :] - margin
    np.fill_diagonal(pair, math.inf)
    return start, static, pair


def contact_free(budget: Tuple[np.ndarray, np.ndarray, np.ndarray], pos: np.ndarray) -> bool:
    """Return whether no body at ``pos`` can touch a shape or another body (see contact_budget)."""
    start, static, pair = budget
    moved = np.sqrt(((pos - start) ** 2).sum(axis=1))
    return bool(np.all(moved < static)) and bool(np.all(moved[:, None] + moved[None, :] < pair))


class ContactTracker:
    """Count collision events (rising edges per pair) and track clearance per robot."""

    def __init__(self, robot_ids: Sequence[str]) -> None:
        """Start with no contacts, zero counts and infinite clearance."""
        self.ids = list(robot_ids)
        self.collisions: Dict[str, int] = dict.fromkeys(self.ids, 0)
        self.min_clearance: Dict[str, float] = {r: float('inf') for r in self.ids}
        self._touching: Set[Tuple[str, str]] = set()
        self.object_collisions: Dict[str, int] = {}
        self._object_touching: Set[Tuple[str, str]] = set()

    def update_objects(self, segments: Dict[str, Tuple[np.ndarray, np.ndarray]],
                       half_width: float, shapes: List[str], circles, boxes, size,
                       walls: bool, slop: float, counted: np.ndarray) -> None:
        """
        Register the contacts of the lifted objects of one instant (counted, not resolved).

        :param segments: object id -> its two ends (the object's axis, full length)
        :param half_width: half the objects' thickness, m
        :param shapes: a key per static column, as for :meth:`update`
        :param counted: bool per static column: a touch of it counts (obstacles, walls), or not
            (bars lying on the floor, passed over): the world's clearance mask
        """
        touching = set()
        for oid, (a, b) in segments.items():
            self.object_collisions.setdefault(oid, 0)
            d, _ = static_distances(axis_points(a, b), circles, boxes, size, walls)
            if not d.size:
                continue
            gap = d.min(axis=0) - half_width
            for s in np.nonzero((gap <= slop) & counted)[0]:
                touching.add((oid, shapes[s]))
        for pair in touching - self._object_touching:
            self.object_collisions[pair[0]] = self.object_collisions.get(pair[0], 0) + 1
        self._object_touching = touching

    def object_touching(self, object_id: str) -> List[str]:
        """Return the shapes a lifted object touches now, sorted."""
        return sorted(s for o, s in self._object_touching if o == object_id)

    def update(self, pos: np.ndarray, radii: np.ndarray, shapes: List[str], circles, boxes,
               size, walls: bool, slop: float, clearance_mask: np.ndarray,
               uncounted: Collection[Tuple[str, str]] = (),
               distances: Optional[np.ndarray] = None) -> None:
        """
        Register the contacts of one instant.

        New contacts of a (robot id, shape) pair in ``uncounted`` are taken as they are, not
        as collisions: a robot touching the bar it holds handles it, and a bar put down against
        its carrier did not move into anything. Once ended, a new contact counts again.

        :param shapes: a key per static column of :func:`static_distances` (``obstacle:id``,
            ``object:id``, ``wall:left`` ...)
        :param clearance_mask: bool per static column: counts for the clearance (obstacles,
            walls) or not (objects lying on the floor)
        :param distances: the signed distances of :func:`static_distances` at ``pos``, when
            the caller has them already
        """
        touching = set()
        d = distances if distances is not None else \
            static_distances(pos, circles, boxes, size, walls)[0]
        ids = self.ids
        clearance = np.full(len(ids), np.inf)
        if d.size:
            gap = d - radii[:, None]
            rows, cols = np.nonzero(gap <= slop)
            touching.update((ids[r], shapes[s]) for r, s in zip(rows.tolist(), cols.tolist()))
            if clearance_mask.any():
                clearance = gap[:, clearance_mask].min(axis=1)
        n = len(pos)
        if n > 1:
            dist = np.sqrt(((pos[:, None, :] - pos[None, :, :]) ** 2).sum(axis=2))
            gap_rr = dist - radii[:, None] - radii[None, :]
            np.fill_diagonal(gap_rr, np.inf)
            clearance = np.minimum(clearance, gap_rr.min(axis=1))
            iu = np.triu_indices(n, 1)
            close = gap_rr[iu] <= slop
            for i, j in zip(iu[0][close].tolist(), iu[1][close].tolist()):
                touching.add((ids[i], 'robot:' + ids[j]))
                touching.add((ids[j], 'robot:' + ids[i]))
        for rid, c in zip(ids, clearance.tolist()):
            if c < self.min_clearance[rid]:
                self.min_clearance[rid] = c
        for pair in touching - self._touching:
            if pair not in uncounted:
                self.collisions[pair[0]] += 1
        self._touching = touching

    def touching(self, robot_id: str) -> List[str]:
        """Return the shapes a robot touches now, sorted."""
        return sorted(s for r, s in self._touching if r == robot_id)
