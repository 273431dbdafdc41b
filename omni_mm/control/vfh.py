# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
r"""
Vector Field Histogram (Borenstein and Koren 1991): a baseline of obstacle avoidance.

Every echo k (range :math:`d_k`, world bearing :math:`\beta_k + \vartheta`) adds
:math:`m_k = 1 - d_k / d_{max}` to every sector within the enlargement angle
:math:`\gamma_k = \arcsin(\min(1, (R + d_s)/d_k))` of its bearing. The histogram is smoothed over
:math:`\pm l` sectors; sectors under the threshold are free. The robot heads along the centre
of the free sector nearest to the goal direction, slowing down with the density ahead.
"""

import math
from typing import NamedTuple

import numpy as np

from omni_mm.control.params import VfhParams


class VfhResult(NamedTuple):
    """Result of :func:`vfh_velocity`."""

    velocity: np.ndarray      #: commanded platform velocity in the world frame, (2,), m/s
    histogram: np.ndarray     #: smoothed polar density per sector, (n_sectors,)
    heading: float            #: chosen world heading, rad (nan when every sector is blocked)


def polar_histogram(ranges: np.ndarray, bearings: np.ndarray, yaw: float,
                    params: VfhParams) -> np.ndarray:
    """Return the smoothed polar obstacle density, sector 0 centred on world heading 0."""
    n = params.n_sectors
    width = 2.0 * math.pi / n
    hist = np.zeros(n)
    d = np.asarray(ranges, dtype=float)
    beta = np.asarray(bearings, dtype=float) + yaw
    centres = np.arange(n) * width
    for dk, bk in zip(d, beta):
        if not (math.isfinite(dk) and dk < params.max_range_m):
            continue
        gamma = math.asin(min(1.0, (params.robot_radius_m + params.safety_m) / max(dk, 1e-6)))
        diff = np.abs((centres - bk + math.pi) % (2.0 * math.pi) - math.pi)
        hist[diff <= gamma + 0.5 * width] += 1.0 - dk / params.max_range_m
    half = params.smoothing_sectors
    if half > 0:
        weights = np.concatenate([np.arange(1, half + 2), np.arange(half, 0, -1)]).astype(float)
        padded = np.concatenate([hist[-half:], hist, hist[:half]])
        hist = np.convolve(padded, weights / weights.sum(), mode='valid')
    return hist


def vfh_velocity(position: np.ndarray, goal: np.ndarray, ranges: np.ndarray,
                 bearings: np.ndarray, yaw: float, params: VfhParams) -> VfhResult:
    """
    Return the VFH velocity command towards ``goal``, in the world frame.

    :param position: platform position (x, y), m
    :param goal: goal position, m
    :param ranges: ring readings d_k, m (inf: no echo)
    :param bearings: sensor bearings beta_k in the platform frame, rad
    :param yaw: platform yaw, rad
    """
    hist = polar_histogram(ranges, bearings, yaw, params)
    n = params.n_sectors
    width = 2.0 * math.pi / n
    to_goal = np.asarray(goal, dtype=float) - np.asarray(position, dtype=float)
    dist = math.hypot(to_goal[0], to_goal[1])
    target = math.atan2(to_goal[1], to_goal[0])
    free = hist < params.threshold
    if not np.any(free):
        return VfhResult(np.zeros(2), hist, float('nan'))
    centres = np.arange(n) * width
    diff = np.abs((centres - target + math.pi) % (2.0 * math.pi) - math.pi)
    diff[~free] = np.inf
    k = int(np.argmin(diff))
    # steer at the goal itself when its own sector is free, else at the nearest free sector
    heading = target if diff[k] <= 0.5 * width else float(centres[k])
    slow = max(params.min_speed_ratio, 1.0 - hist[k] / params.threshold)
    speed = min(params.speed_m_s * slow, dist)
    return VfhResult(speed * np.array([math.cos(heading), math.sin(heading)]), hist, heading)
