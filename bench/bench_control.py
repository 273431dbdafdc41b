# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Per-call cost of one whole-body control tick (IK + impedance + fuzzy + linearisation).

Run: ``.venv/bin/python bench/bench_control.py``. Prints microseconds per call for the full
pipeline in dynamic mode (all four stages), in kinematic mode, and two baselines measured in
the same run: one bare numpy 5x5 solve and one model ``forward_dynamics`` call; then the ratios.
Target: <= 200 us per dynamic tick for one robot on the project machine.
"""

import sys
import timeit

import numpy as np

from omni_mm.control import experiments as sc
from omni_mm.control.params import ControlParams
from omni_mm.control.pipeline import WholeBodyController


def best_us(fn, number: int, repeat: int = 5) -> float:
    """Return the best mean time per call over ``repeat`` runs of ``number`` calls, us."""
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def main(argv=None) -> int:
    """Measure and print; return 0."""
    number = 2000
    model, _ = sc.robot(2)
    params = ControlParams.load(sc.config_dir() / 'control.yaml')
    ctl = WholeBodyController(model, params)
    path = sc.straight_path(model)
    ref = path(3.0)
    # on the path, moving with it: the common (unsaturated) tick
    q = sc.initial_configuration(model, ref, sc.ARM_POSTURE[2])
    qd = np.array([0.3, 0.01, 0.02, -0.1, 0.2])
    ctl.reset(q)
    far = q + np.array([0.5, -0.5, 0.5, 0.5, -0.5])   # far off the path: torques saturate
    f_obs = np.array([2.0, -1.0])
    tau = np.zeros(5)
    rng = np.random.default_rng(0)
    a = rng.normal(size=(5, 5)) + 5 * np.eye(5)
    b = rng.normal(size=5)

    # reset each call: a constant force held for thousands of ticks would otherwise bend the
    # reference far from the (frozen) robot and turn every tick into a saturated one
    def dynamic():
        ctl.reset(q)
        ctl.step(0.0, q, qd, ref, f_obs, 0.01, 'dynamic')

    def saturated():
        ctl.reset(far)
        ctl.step(0.0, far, qd, ref, f_obs, 0.01, 'dynamic')

    def kinematic():
        ctl.reset(q)
        ctl.step(0.0, q, qd, ref, f_obs, 0.01, 'kinematic')

    results = {
        'pipeline dynamic (IK + impedance + fuzzy + linearisation)': best_us(dynamic, number),
        'pipeline dynamic, torques saturated': best_us(saturated, number),
        'pipeline kinematic (IK + impedance + fuzzy)': best_us(kinematic, number),
        'reset only (included above)': best_us(lambda: ctl.reset(q), number),
        'baseline numpy.linalg.solve 5x5': best_us(lambda: np.linalg.solve(a, b), number * 5),
        'baseline model.forward_dynamics': best_us(
            lambda: model.forward_dynamics(q, qd, tau), number),
    }
    for name, us in results.items():
        print(f'{name:60s} {us:8.1f} us')
    dyn = results['pipeline dynamic (IK + impedance + fuzzy + linearisation)']
    solve = results['baseline numpy.linalg.solve 5x5']
    fd = results['baseline model.forward_dynamics']
    print(f'ratio dynamic tick / 5x5 solve        {dyn / solve:6.1f}')
    print(f'ratio dynamic tick / forward_dynamics {dyn / fd:6.1f}')
    print(f'target <= 200 us per dynamic tick: {"met" if dyn <= 200.0 else "NOT met"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
