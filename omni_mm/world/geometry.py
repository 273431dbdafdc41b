# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Planar geometry of the simulated world, vectorised over many rays, points and shapes.

Shapes are circles (centre, radius) and oriented boxes (centre, half sizes, yaw); bars are boxes
of the bar's length and a small thickness; the room is the rectangle ``[0, W] x [0, H]``. Every
function takes stacked arrays so the simulator casts the sonar rays of all robots in one call.
Distances are in metres in the world (``map``) frame; a ray that misses gives ``inf``.
"""

from typing import Tuple

import numpy as np

INF = np.inf


def wrap_angle(angle):
    """Wrap an angle (or array of angles) to ``[-pi, pi)``; keeps yaw bounded over long runs."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def rotation(yaw: float) -> np.ndarray:
    """Return the 2-D rotation matrix ``R(yaw)``, shape (2, 2)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s], [s, c]])


def ray_circles(origins: np.ndarray, dirs: np.ndarray, centers: np.ndarray,
                radii: np.ndarray) -> np.ndarray:
    """
    Return the distance along each ray to each circle.

    :param origins: ray origins, shape (R, 2)
    :param dirs: unit ray directions, shape (R, 2)
    :param centers: circle centres, shape (C, 2)
    :param radii: circle radii, shape (C,)
    :returns: distances, shape (R, C); ``0`` when the origin is inside, ``inf`` on a miss
    """
    if len(centers) == 0:
        return np.full((len(origins), 0), INF)
    f = origins[:, None, :] - centers[None, :, :]
    b = np.einsum('rck,rk->rc', f, dirs)
    c = np.einsum('rck,rck->rc', f, f) - radii[None, :] ** 2
    disc = b * b - c
    with np.errstate(invalid='ignore'):
        t = -b - np.sqrt(disc)
    hit = (disc >= 0.0) & (t >= 0.0)
    out = np.where(hit, t, INF)
    return np.where(c <= 0.0, 0.0, out)


def ray_boxes(origins: np.ndarray, dirs: np.ndarray, centers: np.ndarray, half: np.ndarray,
              yaws: np.ndarray) -> np.ndarray:
    """
    Return the distance along each ray to each oriented box (slab method in the box frame).

    :param origins: ray origins, shape (R, 2)
    :param dirs: unit ray directions, shape (R, 2)
    :param centers: box centres, shape (B, 2)
    :param half: half sizes along the box axes, shape (B, 2)
    :param yaws: box orientations, shape (B,)
    :returns: distances, shape (R, B); ``0`` when the origin is inside, ``inf`` on a miss
    """
    if len(centers) == 0:
        return np.full((len(origins), 0), INF)
    c, s = np.cos(yaws), np.sin(yaws)
    rel = origins[:, None, :] - centers[None, :, :]
    # Rotate into each box frame (transpose of R(yaw)).
    ox = c * rel[..., 0] + s * rel[..., 1]
    oy = -s * rel[..., 0] + c * rel[..., 1]
    dx = c * dirs[:, None, 0] + s * dirs[:, None, 1]
    dy = -s * dirs[:, None, 0] + c * dirs[:, None, 1]
    t_near = np.full(ox.shape, -INF)
    t_far = np.full(ox.shape, INF)
    for o, d, h in ((ox, dx, half[None, :, 0]), (oy, dy, half[None, :, 1])):
        parallel = np.abs(d) < 1e-12
        with np.errstate(divide='ignore', invalid='ignore'):
            t1 = (-h - o) / d
            t2 = (h - o) / d
        lo = np.where(parallel, np.where(np.abs(o) <= h, -INF, INF), np.minimum(t1, t2))
        hi = np.where(parallel, np.where(np.abs(o) <= h, INF, -INF), np.maximum(t1, t2))
        t_near = np.maximum(t_near, lo)
        t_far = np.minimum(t_far, hi)
    hit = (t_near <= t_far) & (t_far >= 0.0)
    return np.where(hit, np.maximum(t_near, 0.0), INF)


def ray_room(origins: np.ndarray, dirs: np.ndarray, size: Tuple[float, float]) -> np.ndarray:
    """Return the distance along each ray from inside the room to its walls, shape (R,)."""
    size = np.asarray(size, dtype=float)
    with np.errstate(divide='ignore', invalid='ignore'):
        tx = np.where(dirs[:, 0] > 0, (size[0] - origins[:, 0]) / dirs[:, 0],
                      np.where(dirs[:, 0] < 0, -origins[:, 0] / dirs[:, 0], INF))
        ty = np.where(dirs[:, 1] > 0, (size[1] - origins[:, 1]) / dirs[:, 1],
                      np.where(dirs[:, 1] < 0, -origins[:, 1] / dirs[:, 1], INF))
    return np.maximum(np.minimum(tx, ty), 0.0)


def circle_distance(points: np.ndarray, centers: np.ndarray,
                    radii: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return signed distances and outward unit normals from points to circles.

    :param points: shape (P, 2)
    :returns: ``(d, n)``: d shape (P, C) (negative inside), n shape (P, C, 2)
    """
    rel = points[:, None, :] - centers[None, :, :]
    norm = np.linalg.norm(rel, axis=2)
    safe = np.where(norm > 1e-12, norm, 1.0)
    n = np.where((norm > 1e-12)[..., None], rel / safe[..., None], np.array([1.0, 0.0]))
    return norm - radii[None, :], n


def box_distance(points: np.ndarray, centers: np.ndarray, half: np.ndarray,
                 yaws: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return signed distances and outward unit normals from points to oriented boxes.

    :param points: shape (P, 2)
    :param centers: shape (B, 2)
    :param half: half sizes, shape (B, 2)
    :param yaws: shape (B,)
    :returns: ``(d, n)``: d shape (P, B) (negative inside), n shape (P, B, 2) in the world frame
    """
    c, s = np.cos(yaws), np.sin(yaws)
    rel = points[:, None, :] - centers[None, :, :]
    px = c * rel[..., 0] + s * rel[..., 1]
    py = -s * rel[..., 0] + c * rel[..., 1]
    qx = np.abs(px) - half[None, :, 0]
    qy = np.abs(py) - half[None, :, 1]
    ox, oy = np.maximum(qx, 0.0), np.maximum(qy, 0.0)
    outside = np.hypot(ox, oy)
    inside = np.minimum(np.maximum(qx, qy), 0.0)
    d = outside + inside
    sx, sy = np.where(px >= 0, 1.0, -1.0), np.where(py >= 0, 1.0, -1.0)
    is_out = outside > 1e-12
    safe = np.where(is_out, outside, 1.0)
    # Outside: gradient of the distance to the nearest box point; inside: the nearest face.
    nx = np.where(is_out, sx * ox / safe, np.where(qx >= qy, sx, 0.0))
    ny = np.where(is_out, sy * oy / safe, np.where(qx >= qy, 0.0, sy))
    n = np.stack([c * nx - s * ny, s * nx + c * ny], axis=-1)
    return d, n


def room_distance(points: np.ndarray, size: Tuple[float, float]) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return distances from points inside the room to its four walls and the inward normals.

    :returns: ``(d, n)``: d shape (P, 4) (left, right, bottom, top), n shape (P, 4, 2)
    """
    w, h = float(size[0]), float(size[1])
    d = np.stack([points[:, 0], w - points[:, 0], points[:, 1], h - points[:, 1]], axis=1)
    normals = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    return d, np.broadcast_to(normals, (len(points), 4, 2))


def segments_blocked(starts: np.ndarray, ends: np.ndarray, circles: Tuple[np.ndarray, np.ndarray],
                     boxes: Tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """
    Return whether each segment ``start -> end`` crosses any circle or box (line of sight).

    :param starts: shape (S, 2)
    :param ends: shape (S, 2)
    :param circles: ``(centers, radii)``
    :param boxes: ``(centers, half, yaws)``
    :returns: bool, shape (S,)
    """
    delta = ends - starts
    length = np.linalg.norm(delta, axis=1)
    dirs = delta / np.where(length > 1e-12, length, 1.0)[:, None]
    t = np.full(len(starts), INF)
    if len(circles[0]):
        t = np.minimum(t, ray_circles(starts, dirs, *circles).min(axis=1))
    if len(boxes[0]):
        t = np.minimum(t, ray_boxes(starts, dirs, *boxes).min(axis=1))
    return t < length
