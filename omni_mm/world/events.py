# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Scripted scenario events: when one is due, where its obstacle appears, and when it must wait.

An event fires at a time, or a delay after an object is lifted; it adds or removes an obstacle.
An added obstacle may be placed relative to an object (ahead of it toward the goal, or to its
side). :class:`omni_mm.world.world.World` fires the due events at the start of each step with
these rules and rebuilds its shapes.
"""

import dataclasses
import math
from typing import Iterable, Mapping, Optional, Sequence, Tuple

import numpy as np

from omni_mm.world import contacts
from omni_mm.world.scenario import Event, Obstacle, obstacle_distance


def due(ev: Event, time_s: float, lift_times: Mapping[str, float]) -> bool:
    """
    Return whether an event is due at ``time_s``.

    :param lift_times: object id -> when it was lifted (an object not lifted yet is absent)
    """
    if ev.time_s is not None:
        return time_s >= ev.time_s - 1e-9
    lifted = lift_times.get(ev.object_lifted)
    return lifted is not None and time_s >= lifted + ev.delay_s - 1e-9


def placed(ev: Event, object_pose: Optional[np.ndarray], goal: Sequence[float]) -> Obstacle:
    """
    Return the obstacle an ``add_obstacle`` event adds, placed in the world now.

    :param object_pose: the pose (x, y, yaw) of the event's ``relative_to_object`` now (unused
        when the event has none)
    :param goal: the delivery goal (x, y): an object-relative placement is in the object->goal
        frame
    """
    ob = ev.obstacle
    center = np.asarray(ob.center, dtype=float)
    if ev.relative_to_object is not None:
        to_goal = np.asarray(goal) - object_pose[:2]
        norm = float(np.linalg.norm(to_goal))
        u = to_goal / norm if norm > 1e-9 else np.array([1.0, 0.0])
        v = np.array([-u[1], u[0]])
        # the offset and the box's own centre and yaw are in the object->goal frame
        center = object_pose[:2] + (ev.ahead_m + center[0]) * u \
            + (ev.lateral_m + center[1]) * v
        ob = dataclasses.replace(ob, yaw=float(ob.yaw + math.atan2(u[1], u[0])))
    return dataclasses.replace(ob, id=ev.id, center=(float(center[0]), float(center[1])))


def in_the_way(ob: Obstacle, robots: Iterable[Tuple[np.ndarray, float]],
               lifted_axes: Iterable[Tuple[np.ndarray, np.ndarray]], clearance_m: float,
               bar_half_thickness_m: float) -> bool:
    """
    Return whether an obstacle would appear on a robot or a carried bar, so its event waits.

    An obstacle does not appear on a robot: while it would come closer than ``clearance_m`` to a
    robot's body or a carried bar, the event waits (it is tried again every step, placed anew),
    as a door does not close on someone standing in it. The margin is a clearance, not an
    overlap test: an obstacle placed the step after a robot moved just off it would otherwise
    be touched by that robot, still moving that way, in the same step.

    :param robots: each robot's centre (x, y) and body radius
    :param lifted_axes: the two ends of each lifted bar's axis
    """
    if any(obstacle_distance(p, ob) < radius + clearance_m for p, radius in robots):
        return True
    half = bar_half_thickness_m + clearance_m
    return any(any(obstacle_distance(q, ob) < half for q in contacts.axis_points(a, b))
               for a, b in lifted_axes)
