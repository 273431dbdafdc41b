# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
r"""
Potential-field navigation: the classical baseline of obstacle avoidance (thesis §III.5).

The platform velocity is the negative gradient of an attractive plus a repulsive potential:

.. math::  v = k_a (p_{goal} - p) + \sum_k \eta \Big(\frac{1}{d_k} - \frac{1}{d_0}\Big)
           \frac{1}{d_k^2}\, u_k, \qquad u_k = -R(\vartheta)(\cos\beta_k, \sin\beta_k)

(only echoes with :math:`d_k < d_0` repel), saturated at the speed limit. Local minima (an
obstacle straight between robot and goal) are the known weakness this baseline shows.
"""

import math

import numpy as np

from omni_mm.control.params import PotentialFieldParams


def potential_field_velocity(position: np.ndarray, goal: np.ndarray, ranges: np.ndarray,
                             bearings: np.ndarray, yaw: float,
                             params: PotentialFieldParams) -> np.ndarray:
    """
    Return the commanded platform velocity in the world frame, shape (2,), m/s.

    :param position: platform position (x, y) in the world, m
    :param goal: goal position in the world, m
    :param ranges: ring readings d_k, m (inf: no echo)
    :param bearings: sensor bearings beta_k in the platform frame, rad
    :param yaw: platform yaw, rad
    """
    d = np.asarray(ranges, dtype=float)
    beta = np.asarray(bearings, dtype=float) + yaw
    v = params.attraction_per_s * (np.asarray(goal, dtype=float)
                                   - np.asarray(position, dtype=float))
    near = np.isfinite(d) & (d < params.influence_m)
    if np.any(near):
        dc = np.maximum(d[near], params.min_range_m)
        mag = params.repulsion_m3_per_s * (1.0 / dc - 1.0 / params.influence_m) / (dc * dc)
        v = v - np.array([mag @ np.cos(beta[near]), mag @ np.sin(beta[near])])
    speed = math.hypot(v[0], v[1])
    if speed > params.max_speed_m_s:
        v = v * (params.max_speed_m_s / speed)
    return v
