# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Docking a towed bar beside walls: whether it is delivered, and the far carrier's room.

A closed loop of the action selection's behaviour machine (``BehaviourMachine``, the carry
state of an end leader) with a kinematic towed bar, no ROS and no simulator: the leader's
platform moves toward its target at the carry speed and its end with it; the far end only
slides along the bar (the complying partner moves with the force it feels, which runs along
the bar); the far carrier stands its standoff beyond that end. Layouts are random: a goal
1.4–2.4 m from one wall of a 12 m area, the bar's centre 1–2 m from it (inside
``dock.radius_m``), its heading anywhere (the leader ahead of the bar or behind it, as after a
role switch), both carriers' places at least 0.6 m inside the area. A layout is delivered when
the centre comes within the goal tolerance (0.6 m) in 90 s; the far carrier's least distance
to a wall (platform centre, m) is what the leader's push guard (``Docking._guard_push``) is
for.

Run: ``.venv/bin/python bench/bench_docking.py [--layouts 300] [--seed 2]``. No timing: the
loop is deterministic, so one run is the measurement.
"""

import argparse
import dataclasses
import math
import statistics
import sys
from typing import Optional, Sequence, Tuple

import numpy as np

from omni_mm.agent.behaviour import (
    ActionSelectionParams, ApproachParams, Assignment, BehaviourMachine, CarryParams)
from omni_mm.agent.perception import ObjectView, PerceptionSnapshot

HALF_M = 1.2        #: half the bar (three_carrier_object's 2.4 m bar)
STANDOFF_M = 0.6    #: platform beyond the end it holds
TOLERANCE_M = 0.6   #: the goal's tolerance (the scenarios')
NEAR_M = 0.45       #: a far carrier nearer a wall than this (platform centre) counts as close


@dataclasses.dataclass
class Docking:
    """What one closed loop did."""

    delivered: bool
    time_s: float
    nearest_m: float    # the far carrier's least distance to a wall (platform centre)
    left_m: float       # the centre's distance to the goal at the end


def _snapshot(t: float, platform: np.ndarray, near: np.ndarray, far: np.ndarray
              ) -> PerceptionSnapshot:
    centre = 0.5 * (near + far)
    axis = far - near
    view = ObjectView(object_id='bar1', pose=(float(centre[0]), float(centre[1]),
                                              math.atan2(axis[1], axis[0])),
                      carriers=2, grasp_points=(tuple(near), tuple(far)), taken=(True, True),
                      age_s=0.0, distance_m=HALF_M + STANDOFF_M, nearest_free=None)
    heading = math.atan2(near[1] - platform[1], near[0] - platform[0])
    return PerceptionSnapshot(
        stamp_s=t, robot='robot1', ok=True, stale=(),
        ages={'odom': 0.0, 'joint_states': 0.0, 'sonar': 0.0, 'detections': 0.0},
        pose=(float(platform[0]), float(platform[1]), heading), twist=(0.0, 0.0, 0.0),
        q_arm=(0.0, 0.0), qd_arm=(0.0, 0.0), ee=(float(near[0]), float(near[1])),
        f_obs=(0.0, 0.0), closest_range_m=None, closest_bearing_rad=None,
        sector_ranges=(math.inf,) * 36, free_range_m=1.2, objects=(view,))


def towed_docking(goal: Sequence[float], centre: Sequence[float], yaw: float,
                  size_m: float = 12.0, duration_s: float = 90.0, dt: float = 0.1) -> Docking:
    """
    Close the loop of an end leader steering a towed bar onto ``goal``; return what happened.

    The leader holds end 0, ``HALF_M`` from ``centre`` against ``yaw``; the bar's far end is
    ``HALF_M`` along it.
    """
    params = ActionSelectionParams(search_area_m=(0.0, 0.0, size_m, size_m),
                                   carry=CarryParams(plan=False),
                                   approach=ApproachParams(standoff_m=STANDOFF_M))
    m = BehaviourMachine(params, 'robot1')
    u = np.array((math.cos(yaw), math.sin(yaw)))
    near, far = np.array(centre) - HALF_M * u, np.array(centre) + HALF_M * u
    platform = near - STANDOFF_M * u
    m.step(0.0, _snapshot(0.0, platform, near, far))
    m.set_up('carry', object_id='bar1', grasp_index=0, grasp_point=tuple(near),
             object_centre=tuple(centre), grasped=True, object_length_m=2.0 * HALF_M)
    leader = Assignment(object_id='bar1', grasp_index=0,
                        grasp_point=tuple(near), role='leader', partners=('robot2',),
                        goal=tuple(goal), phase='transport')
    goal = np.array(goal, dtype=float)
    nearest, t = math.inf, 0.0
    for k in range(1, int(round(duration_s / dt)) + 1):
        t = k * dt
        left = float(np.linalg.norm(0.5 * (near + far) - goal))
        if left <= TOLERANCE_M:
            return Docking(True, t, nearest, left)
        out = m.step(t, _snapshot(t, platform, near, far), leader)
        target = out.reference.base_target
        if m.state != 'carry' or target is None:
            break
        move = np.array(target) - platform
        move *= min(1.0, params.carry.speed_mps * dt / max(1e-9, float(np.linalg.norm(move))))
        axis = (near - far) / np.linalg.norm(near - far)
        near, far = near + move, far + float(move @ axis) * axis     # the far end slides
        axis = (near - far) / np.linalg.norm(near - far)
        far = near - 2.0 * HALF_M * axis
        platform = near + STANDOFF_M * axis
        carrier = far - STANDOFF_M * axis
        nearest = min(nearest, float(carrier[0]), float(carrier[1]),
                      size_m - float(carrier[0]), size_m - float(carrier[1]))
    return Docking(False, t, nearest, float(np.linalg.norm(0.5 * (near + far) - goal)))


def layouts(n: int, seed: int, size_m: float = 12.0
            ) -> Sequence[Tuple[Tuple[float, float], Tuple[float, float], float]]:
    """Return up to ``n`` random (goal, centre, yaw) with both carriers' places inside."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        gx, gy = rng.uniform(1.4, 2.4), rng.uniform(1.4, 6.0)
        if rng.random() < 0.5:
            gx, gy = gy, gx
        gx = gx if rng.random() < 0.5 else size_m - gx
        gy = gy if rng.random() < 0.5 else size_m - gy
        d, a = rng.uniform(1.0, 2.0), rng.uniform(0.0, 2.0 * math.pi)
        centre = np.array((gx + d * math.cos(a), gy + d * math.sin(a)))
        yaw = math.atan2(centre[1] - gy, centre[0] - gx) + rng.uniform(-math.pi, math.pi)
        u = np.array((math.cos(yaw), math.sin(yaw)))
        places = (centre - (HALF_M + STANDOFF_M) * u, centre + (HALF_M + STANDOFF_M) * u)
        if min(min(p[0], p[1], size_m - p[0], size_m - p[1]) for p in places) < 0.6:
            continue
        out.append(((gx, gy), (float(centre[0]), float(centre[1])), yaw))
    return out


def summary(runs: Sequence[Docking]) -> str:
    """Return one line: delivered, median time, close far carriers, the nearest."""
    done = [r.time_s for r in runs if r.delivered]
    median: Optional[float] = statistics.median(done) if done else None
    close = sum(r.nearest_m < NEAR_M for r in runs)
    return (f'delivered {len(done):3d}/{len(runs)}  median {median or math.nan:5.1f} s  '
            f'far carrier within {NEAR_M} m of a wall: {close:2d}  nearest '
            f'{min(r.nearest_m for r in runs):5.2f} m')


def main(argv=None) -> int:
    """Print the summary; return 0."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    ap.add_argument('--layouts', type=int, default=300, help='layouts drawn (some rejected)')
    ap.add_argument('--seed', type=int, default=2, help='random seed of the layouts')
    args = ap.parse_args(argv)
    cases = layouts(args.layouts, args.seed)
    print(f'{len(cases)} layouts (seed {args.seed}), a towed {2 * HALF_M} m bar, '
          f'goal tolerance {TOLERANCE_M} m')
    runs = [towed_docking(*case) for case in cases]
    print(f'  {summary(runs)}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
