# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The on-board sensors: the ultrasonic ring (cone model) and the object detector.

Both work on a :class:`Scene`, the stacked shapes of the world at one instant, so the sonar rays
of every robot are cast in one vectorised call. Pure numpy; noise comes from a generator the
caller owns (seeded from the scenario seed), so a run is reproducible.
"""

import dataclasses
from typing import List, Optional, Sequence, Tuple

import numpy as np

from omni_mm.world import geometry


@dataclasses.dataclass
class Scene:
    """
    The shapes the sensors see, stacked; ``robot_*`` are the robot bodies (circles).

    :ivar circles: ``(centers (C, 2), radii (C,))`` of circular obstacles
    :ivar boxes: ``(centers (B, 2), half sizes (B, 2), yaws (B,))`` of boxes and floor bars
    :ivar occluders: the subset of boxes that are obstacles (bars do not occlude the detector)
    """

    size: Tuple[float, float]
    walls: bool
    circles: Tuple[np.ndarray, np.ndarray]
    boxes: Tuple[np.ndarray, np.ndarray, np.ndarray]
    occluder_boxes: Tuple[np.ndarray, np.ndarray, np.ndarray]
    robot_centers: np.ndarray
    robot_radii: np.ndarray


@dataclasses.dataclass(frozen=True)
class SonarModel:
    """The ring geometry: ``count`` sensors at bearings ``2 pi k / count`` on a circle."""

    count: int
    fov_rad: float
    min_range_m: float
    max_range_m: float
    noise_std_m: float
    mount_radius_m: float
    rays_per_sensor: int = 5

    def bearings(self) -> np.ndarray:
        """Return the sensor bearings in ``base_link``, shape (count,)."""
        return 2.0 * np.pi * np.arange(self.count) / self.count


def sonar_true_ranges(scene: Scene, poses: np.ndarray, model: SonarModel,
                      cutoff_m: float = np.inf) -> np.ndarray:
    """
    Return the noiseless cone range of every sensor of every robot.

    Each sensor casts ``rays_per_sensor`` rays spread evenly across its cone from its mount point
    and keeps the nearest hit (a cone echoes on the nearest surface anywhere inside it). A robot
    never sees its own body.

    :param poses: robot poses ``(x, y, yaw)``, shape (R, 3)
    :param cutoff_m: other robots' bodies entirely farther than this from a robot's mount
        circle are not cast against (their hits would be beyond it): a range beyond the
        cutoff may be ``inf`` instead (:meth:`World.sonar` passes the largest range that can
        still read finite with the noise already drawn, so the readings are the same)
    :returns: ranges from each mount point, shape (R, count); ``inf`` when nothing is hit
    """
    n_r, n_s, n_k = len(poses), model.count, model.rays_per_sensor
    mount = poses[:, 2:3] + model.bearings()[None, :]                       # (R, S)
    origins = poses[:, None, :2] + model.mount_radius_m * np.stack(
        [np.cos(mount), np.sin(mount)], axis=-1)                            # (R, S, 2)
    spread = (np.linspace(-0.5, 0.5, n_k) * model.fov_rad if n_k > 1 else np.zeros(1))
    angles = mount[:, :, None] + spread[None, None, :]                      # (R, S, K)
    dirs = np.stack([np.cos(angles), np.sin(angles)], axis=-1).reshape(-1, 2)
    o = np.repeat(origins.reshape(-1, 2), n_k, axis=0)
    t = np.full(len(o), np.inf)
    if scene.walls:
        t = np.minimum(t, geometry.ray_room(o, dirs, scene.size))
    if len(scene.circles[0]):
        t = np.minimum(t, geometry.ray_circles(o, dirs, *scene.circles).min(axis=1))
    if len(scene.boxes[0]):
        t = np.minimum(t, geometry.ray_boxes(o, dirs, *scene.boxes).min(axis=1))
    if len(scene.robot_centers) > 1:
        t = np.minimum(t, _ray_robots(o, dirs, poses, scene, model, cutoff_m))
    return t.reshape(n_r, n_s, n_k).min(axis=2)


def _ray_robots(o: np.ndarray, dirs: np.ndarray, poses: np.ndarray, scene: Scene,
                model: SonarModel, cutoff_m: float) -> np.ndarray:
    """Return each ray's nearest hit on another robot's body (pairs beyond the cutoff skipped)."""
    n_r = len(poses)
    per = model.count * model.rays_per_sensor
    centers, radii = scene.robot_centers, scene.robot_radii
    rel = poses[:, None, :2] - centers[None, :, :]
    # no point of body j is nearer robot i's mount circle than this
    bound = np.sqrt((rel ** 2).sum(axis=2)) - model.mount_radius_m - radii[None, :]
    near = bound <= cutoff_m
    np.fill_diagonal(near, False)
    out = np.full((n_r, per), np.inf)
    pi, pj = np.nonzero(near)
    if not len(pi):
        return out.reshape(-1)
    rays = o.reshape(n_r, per, 2)[pi]                                       # (P, per, 2)
    ray_dirs = dirs.reshape(n_r, per, 2)[pi]
    hits = _ray_circle_pairs(rays, ray_dirs, centers[pj], radii[pj])       # (P, per)
    # the pairs come row by row (np.nonzero): the nearest hit per robot in one reduction
    rows, starts = np.unique(pi, return_index=True)
    out[rows] = np.minimum.reduceat(hits, starts, axis=0)
    return out.reshape(-1)


def _ray_circle_pairs(origins: np.ndarray, dirs: np.ndarray, centers: np.ndarray,
                      radii: np.ndarray) -> np.ndarray:
    """Return :func:`geometry.ray_circles` of each row's rays (P, n, 2) against its circle (P,)."""
    f = origins - centers[:, None, :]
    b = (f * dirs).sum(axis=2)
    c = (f * f).sum(axis=2) - radii[:, None] ** 2
    disc = b * b - c
    with np.errstate(invalid='ignore'):
        t = -b - np.sqrt(disc)
    hit = (disc >= 0.0) & (t >= 0.0)
    out = np.where(hit, t, np.inf)
    return np.where(c <= 0.0, 0.0, out)


def sonar_readings(true_ranges: np.ndarray, model: SonarModel,
                   rng: Optional[np.random.Generator], noise: Optional[np.ndarray] = None
                   ) -> np.ndarray:
    """
    Add Gaussian noise and apply the range limits (below min -> min, beyond max -> ``inf``).

    Noise is drawn for every sensor (hit or not) so the generator advances the same way
    whatever the geometry; :func:`sonar_noise` draws it ahead (then pass it as ``noise``).
    """
    if noise is None:
        noise = sonar_noise(true_ranges.shape, model, rng)
    with np.errstate(invalid='ignore'):
        r = true_ranges + noise
    r = np.where(r > model.max_range_m, np.inf, r)
    return np.where(r < model.min_range_m, model.min_range_m, r)


def sonar_noise(shape, model: SonarModel, rng: np.random.Generator) -> np.ndarray:
    """Return the noise of one scan of every sensor, shape ``shape``."""
    return rng.normal(0.0, model.noise_std_m, size=shape) \
        if model.noise_std_m > 0 else np.zeros(shape)


@dataclasses.dataclass(frozen=True)
class DetectorModel:
    """The object detector: range from the robot centre and field of view about its heading."""

    range_m: float
    fov_rad: float


def visible(scene: Scene, pose: Sequence[float], points: np.ndarray,
            model: DetectorModel) -> np.ndarray:
    """
    Return which points a robot's detector sees (in range, in the field of view, in sight).

    :param pose: robot pose ``(x, y, yaw)``
    :param points: candidate points in ``map``, shape (P, 2)
    :returns: bool, shape (P,)
    """
    if len(points) == 0:
        return np.zeros(0, dtype=bool)
    origin = np.asarray(pose[:2], dtype=float)
    rel = points - origin
    dist = np.linalg.norm(rel, axis=1)
    bearing = geometry.wrap_angle(np.arctan2(rel[:, 1], rel[:, 0]) - pose[2])
    ok = (dist <= model.range_m) & (np.abs(bearing) <= model.fov_rad / 2.0 + 1e-12)
    if ok.any():
        blocked = geometry.segments_blocked(np.repeat(origin[None, :], len(points), axis=0),
                                            points, scene.circles, scene.occluder_boxes)
        ok &= ~blocked
    return ok


def detect_objects(scene: Scene, pose: Sequence[float], objects: Sequence[dict],
                   model: DetectorModel) -> List[dict]:
    """
    Return the objects a robot sees: those whose centre or a grasp point is visible.

    :param objects: per object a dict with ``center`` (2,) and ``grasp_points`` (N, 2) and any
        other fields; the visible ones are returned unchanged, in the given order
    """
    seen = []
    for obj in objects:
        pts = np.vstack([np.asarray(obj['center'], dtype=float)[None, :],
                         np.asarray(obj['grasp_points'], dtype=float)])
        if visible(scene, pose, pts, model).any():
            seen.append(obj)
    return seen
