# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
r"""
Virtual repulsive force of the ultrasonic ring (thesis §III.5).

Sensor k at bearing :math:`\beta_k` (platform frame) reads :math:`d_k`. Each echo closer than the
influence distance :math:`d_0` pushes the robot away from it:

.. math::  F_{obs} = R(\vartheta) \sum_k F_k(d_k)\, u_k, \qquad
           u_k = -(\cos\beta_k, \sin\beta_k)

with the linear-spring law :math:`F_k = k (d_0 - d_k)` or the potential law
:math:`F_k = \eta (1/d_k - 1/d_0) / d_k^2` (gradient of Khatib's potential
:math:`\tfrac12 \eta (1/d - 1/d_0)^2`), both zero for :math:`d_k \ge d_0`.
Readings that are not finite (no echo) give no force.
"""

import math
from typing import NamedTuple

import numpy as np

from omni_mm.control.params import ObstacleForceParams


class ObstacleForce(NamedTuple):
    """Result of :func:`obstacle_force`."""

    force_world: np.ndarray   #: F_obs in the world frame, shape (2,), N
    force_base: np.ndarray    #: F_obs in the platform frame, shape (2,), N
    closest_m: float          #: smallest finite reading (inf when none)
    active: int               #: number of sensors inside the influence distance


def sensor_magnitudes(ranges: np.ndarray, params: ObstacleForceParams) -> np.ndarray:
    """
    Return F_k(d_k) >= 0 for every reading (0 beyond the influence distance or no echo).

    :param ranges: readings d_k, shape (N,), m (inf or nan: no echo)
    """
    d = np.asarray(ranges, dtype=float)
    valid = np.isfinite(d) & (d < params.influence_m)
    dc = np.where(valid, np.maximum(d, params.min_range_m), params.influence_m)
    if params.law == 'linear':
        mag = params.spring_n_per_m * (params.influence_m - dc)
    else:
        mag = params.potential_gain_n_m2 * (1.0 / dc - 1.0 / params.influence_m) / (dc * dc)
    return np.where(valid, mag, 0.0)


def obstacle_force(ranges: np.ndarray, bearings: np.ndarray, yaw: float,
                   params: ObstacleForceParams) -> ObstacleForce:
    """
    Compute F_obs from one scan of the ring.

    :param ranges: readings d_k, shape (N,), m
    :param bearings: sensor bearings beta_k in the platform frame, shape (N,), rad
    :param yaw: platform yaw theta in the world frame, rad
    :param params: law, influence distance, gains, bound
    :returns: the force in world and platform frames, the closest range, the active count
    :raises ValueError: when ranges and bearings differ in shape
    """
    d = np.asarray(ranges, dtype=float).ravel()
    beta = np.asarray(bearings, dtype=float).ravel()
    if d.shape != beta.shape:
        raise ValueError(f'ranges {d.shape} and bearings {beta.shape} differ in shape')
    mag = sensor_magnitudes(d, params)
    ux, uy = -np.cos(beta), -np.sin(beta)
    if params.combine == 'sum':
        fb = np.array([mag @ ux, mag @ uy])
    else:
        k = int(np.argmax(mag)) if mag.size else 0
        fb = np.array([mag[k] * ux[k], mag[k] * uy[k]]) if mag.size else np.zeros(2)
    norm = math.hypot(fb[0], fb[1])
    if norm > params.max_force_n:
        fb = fb * (params.max_force_n / norm)
    c, s = math.cos(yaw), math.sin(yaw)
    fw = np.array([c * fb[0] - s * fb[1], s * fb[0] + c * fb[1]])
    finite = d[np.isfinite(d)]
    closest = float(finite.min()) if finite.size else float('inf')
    return ObstacleForce(fw, fb, closest, int(np.count_nonzero(mag > 0.0)))
