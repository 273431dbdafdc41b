# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Random search for objects: a seeded boustrophedon coverage of the world.

A *random search* that wanders in circles misses most of the world; a coverage pattern whose
lanes are one detector footprint apart sees all of it. The seed chooses the starting corner and
the sweep axis (eight patterns), so two robots with different seeds search differently and a run
is reproducible. Every robot of a mission gets the mission's seed: :func:`robot_seed` combines
it with the robot id, so robots that start side by side do not draw one pattern and drive to
one first waypoint (and swerve across each other's way there). Waypoints that turn out to be
unreachable, or taken by another robot, are skipped by the behaviour layer.

Pure Python + numpy.
"""

import math
from typing import List, Sequence, Tuple, Union
import zlib

import numpy as np


def robot_seed(seed: int, robot: str) -> Tuple[int, int]:
    """Return the seed of ``robot``'s pattern: the mission seed and a checksum of its id."""
    return int(seed), zlib.crc32(robot.encode('utf-8'))


def coverage_waypoints(area: Sequence[float], spacing_m: float,
                       seed: Union[int, Sequence[int]],
                       start: Sequence[float] = None) -> List[Tuple[float, float]]:
    """
    Return the lane end points of a boustrophedon sweep of ``area``.

    :param area: (xmin, ymin, xmax, ymax) of the region to cover, m
    :param spacing_m: distance between lanes (about twice the detector range), m
    :param seed: chooses the sweep axis and, when ``start`` is None, the starting corner
        (an int, or a sequence of ints such as :func:`robot_seed`)
    :param start: when given, start at the corner nearest to this point (the axis stays seeded)
    :returns: waypoints in the world frame, visiting every lane end once
    """
    xmin, ymin, xmax, ymax = (float(v) for v in area)
    if not (xmax > xmin and ymax > ymin):
        raise ValueError(f'search area {tuple(area)} is empty')
    if spacing_m <= 0.0:
        raise ValueError(f'lane spacing {spacing_m} must be positive')
    rng = np.random.default_rng(seed)
    along_x = bool(rng.integers(2))
    corner = int(rng.integers(4))
    corners = [(xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax)]
    if start is not None:
        corner = int(np.argmin([math.hypot(c[0] - start[0], c[1] - start[1])
                                for c in corners]))
    cx, cy = corners[corner]
    flip_x = cx == xmax
    flip_y = cy == ymax
    # lanes run along one axis and step along the other
    span = (ymax - ymin) if along_x else (xmax - xmin)
    lanes = max(1, int(math.ceil(span / spacing_m)) + 1)
    offsets = np.linspace(0.0, span, lanes)
    points = []
    for i, off in enumerate(offsets):
        forward = i % 2 == 0
        if along_x:
            y = ymax - off if flip_y else ymin + off
            xs = (xmax, xmin) if flip_x else (xmin, xmax)
            a, b = xs if forward else xs[::-1]
            points.extend([(a, y), (b, y)])
        else:
            x = xmax - off if flip_x else xmin + off
            ys = (ymax, ymin) if flip_y else (ymin, ymax)
            a, b = ys if forward else ys[::-1]
            points.extend([(x, a), (x, b)])
    return [(float(p[0]), float(p[1])) for p in points]


def shrink(area: Sequence[float], margin_m: float) -> Tuple[float, float, float, float]:
    """Return ``area`` shrunk by ``margin_m`` on every side (never inverted)."""
    xmin, ymin, xmax, ymax = (float(v) for v in area)
    mx = min(margin_m, 0.49 * (xmax - xmin))
    my = min(margin_m, 0.49 * (ymax - ymin))
    return (xmin + mx, ymin + my, xmax - mx, ymax - my)
