# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
How still the reflex holds a robot between two obstacles, by echo damper gain and step.

The chain of the nodes without ROS: the configured controller (impedance, fuzzy schedule, IK;
``config/control.yaml``, ``config/fuzzy.yaml``) holds a fixed reference; the ring is read every
0.1 s (the sonar's rate); perception's F_obs and echo damper matrix D
(``echo_damping_matrix``) are computed every 0.05 s (its period) and used by the controller
from the next step on: D integrated with the impedance filter (``step_damped``,
``echo_damping_mode: filter``) and, in the same run, the damper as a force -D v on the
measured velocity added to F_obs (``echo_damping_mode: force``). Two pillars stand
``gap`` (x+, x-) from the platform centre (centre to edge); the robot starts at 0.3 m/s.
The number is the platform's RMS speed over the second half of 20 s, m/s: 0 is a robot that
came to rest, about 1 one that swings across the gap at the speed limit.

Run: ``.venv/bin/python bench/bench_reflex_gap.py [--gains 0,5,25] [--steps 0.02,0.05]``.
The row of the configured gain and mode (``config/perception.yaml``) is marked. No timing: the loop
is deterministic, so one run is the measurement.
"""

import argparse
import math
import sys
from typing import Sequence, Tuple

import numpy as np

from omni_mm.agent.perception import (echo_damping_force, echo_damping_matrix,
                                      obstacle_force_world, Odom, PerceptionParams, Scan)
from omni_mm.control import experiments as sc
from omni_mm.control.closed_loop import Circle, Ring, ring_ranges
from omni_mm.control.fuzzy import FuzzyParams
from omni_mm.control.obstacle_force import obstacle_force
from omni_mm.control.params import ControlParams
from omni_mm.control.pipeline import Reference, WholeBodyController
from omni_mm.params import load_node_params
from omni_mm.resources import config_path

#: (x+, x-) distances from the platform centre to the pillars' edges, m
GAPS = ((1.05, 1.05), (0.9, 0.9), (0.75, 1.1), (0.6, 1.2))


def held_in_a_gap(damping: float, dt: float, gap: Tuple[float, float],
                  duration_s: float = 20.0, kick_mps: float = 0.3,
                  damping_range_m: float = 0.8, explicit: bool = False) -> float:
    """
    Return the platform's RMS speed over the second half of the hold, m/s.

    :param explicit: the damper as a force on the measured velocity added to F_obs (before)
        instead of the matrix the impedance filter integrates (now)
    """
    if not dt > 0.0 or duration_s < 2.0 * dt:
        raise ValueError(f'dt {dt!r} and duration_s {duration_s!r}: need 0 < 2 dt <= duration')
    model, rp = sc.robot(2)
    params = ControlParams.load(config_path('control.yaml'))
    controller = WholeBodyController(model, params, FuzzyParams.load(config_path('fuzzy.yaml')))
    ring = Ring(rp.sonar.count, rp.sonar.mount_radius_m, rp.sonar.max_range_m)
    circles = [Circle(gap[0] + 0.5, 0.0, 0.5), Circle(-gap[1] - 0.5, 0.0, 0.5)]
    q = np.array([0.0, 0.0, math.pi, -math.pi / 4.0, math.pi / 2.0])
    ee = model.end_effector(q)[:2]
    ref = Reference(ee, np.zeros(2), np.zeros(2), (math.pi, 0.0, 0.0), q[:2] - ee)
    controller.reset(q)
    qd = np.zeros(model.n_dof)
    qd[0] = kick_mps

    def law(r, b):
        return obstacle_force(r, b, 0.0, params.obstacle).force_base

    steps = int(round(duration_s / dt))
    sonar_every = max(1, int(round(0.1 / dt)))
    perceive_every = max(1, int(round(0.05 / dt)))
    scan, computed, speeds = None, (np.zeros(2), None), []
    for k in range(steps):
        c, s = math.cos(q[2]), math.sin(q[2])
        odom = Odom(stamp_s=k * dt, x=q[0], y=q[1], yaw=q[2], vx=c * qd[0] + s * qd[1],
                    vy=-s * qd[0] + c * qd[1], wz=qd[2])
        if k % sonar_every == 0:
            scan = Scan(stamp_s=k * dt, angle_min=0.0,
                        angle_increment=2.0 * math.pi / ring.count,
                        ranges=tuple(ring_ranges(q[:3], circles, ring)), range_min=0.05,
                        range_max=ring.max_range_m)
        used = computed          # what perception published before this step
        if k % perceive_every == 0:
            d = echo_damping_matrix(odom, scan, damping, damping_range_m)
            f = obstacle_force_world(odom, scan, law)
            if explicit:
                computed = (f + echo_damping_force(odom, d), None)
            else:
                computed = (f, d)
        qd = controller.step(k * dt, q, qd, ref, used[0], dt, 'kinematic',
                             echo_damping=used[1]).qd_cmd
        q = q + qd * dt
        speeds.append(math.hypot(qd[0], qd[1]))
    tail = np.array(speeds[steps // 2:])
    return float(np.sqrt(np.mean(tail ** 2)))


def floats(text: str) -> Sequence[float]:
    """Parse a comma-separated list of numbers."""
    return [float(v) for v in text.split(',') if v.strip()]


def main(argv=None) -> int:
    """Print the table; return 0."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    ap.add_argument('--gains', type=floats, default=[0.0, 2.5, 5.0, 7.5, 10.0, 25.0],
                    help='echo damper gains, N s/m')
    ap.add_argument('--steps', type=floats, default=[0.02, 0.05], help='control steps, s')
    args = ap.parse_args(argv)
    configured = load_node_params(PerceptionParams, config_path('perception.yaml'),
                                  'perception')
    print('RMS platform speed over the last 10 s of a 20 s hold between two pillars, m/s')
    print(f'{"step s":>7} {"gain N s/m":>11} {"damper":>9}  '
          + '  '.join(f'{a:.2f}/{b:.2f}' for a, b in GAPS))
    for dt in args.steps:
        for c in args.gains:
            for explicit in (False, True):
                mode = 'force' if explicit else 'filter'
                mark = '  <- configured' if c == configured.echo_damping_ns_per_m and \
                    mode == configured.echo_damping_mode else ''
                row = '  '.join(f'{held_in_a_gap(c, dt, g, explicit=explicit):9.2f}'
                                for g in GAPS)
                print(f'{dt:7.2f} {c:11.1f} {mode:>9}  {row}{mark}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
