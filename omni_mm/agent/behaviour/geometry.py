# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Plane geometry of the behaviour layer: unit vectors, turns, segments."""

import math
from typing import Sequence

import numpy as np
from omni_mm.agent.local_map import closest_on_segment

#: the turns of :func:`turns`, in order: 0, +15, -15, +30, -30, ... 180 degrees
TURN_ANGLES = np.array([sign * step * math.pi / 12.0 for step in range(13)
                        for sign in ((1.0,) if step in (0, 12) else (1.0, -1.0))])
TURN_COS = np.array([math.cos(a) for a in TURN_ANGLES])
TURN_SIN = np.array([math.sin(a) for a in TURN_ANGLES])
#: where each angle's group starts in that order (one turn for 0 and 180, two for the rest)
TURN_GROUPS = (0, 1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 24)


def unit(v: np.ndarray) -> np.ndarray:
    """Return ``v`` scaled to length 1 (zeros for a zero vector)."""
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-9 else np.zeros_like(v)


def turns(offset: np.ndarray) -> np.ndarray:
    """Return ``offset`` turned by 0, +15, -15, +30, -30, ... 180 degrees, shape (24, 2)."""
    return np.stack([TURN_COS * offset[0] - TURN_SIN * offset[1],
                     TURN_SIN * offset[0] + TURN_COS * offset[1]], axis=1)


def beyond(points: np.ndarray, centres: Sequence[Sequence[float]],
           distance_m: float) -> np.ndarray:
    """Return, for each point (n, 2), whether it lies farther than ``distance_m`` from all."""
    gp = np.asarray(centres, dtype=float)
    d = np.min(np.linalg.norm(points[:, None, :] - gp[None, :, :], axis=2), axis=1)
    return d > distance_m


def segment_gap(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> float:
    """Return the smallest distance between the segments ab and cd (2-D)."""
    def point(p: np.ndarray, s: np.ndarray, e: np.ndarray) -> float:
        return closest_on_segment(p, s, e)[1]
    r, s = b - a, d - c
    den = float(r[0] * s[1] - r[1] * s[0])
    if abs(den) > 1e-12:
        q = c - a
        u = float(q[0] * s[1] - q[1] * s[0]) / den
        w = float(q[0] * r[1] - q[1] * r[0]) / den
        if 0.0 <= u <= 1.0 and 0.0 <= w <= 1.0:
            return 0.0
    return min(point(a, c, d), point(b, c, d), point(c, a, b), point(d, a, b))
