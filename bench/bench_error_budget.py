# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Print the integration error budget: candidate schemes and sub-steps against the reference.

Every candidate ``(integrator, physics_dt_s)`` runs the representative runs of
:mod:`omni_mm.world.error_budget` (servoed free motion of both arms, a carried bar, contacts)
and the unservoed frictionless energy run; the table gives the worst trajectory errors against
RK4 at 0.5 ms, whether the collisions counted are the same, the deepest interpenetration, the
energy drift, the cost in dynamics evaluations per world step (forward dynamics per stage plus
the servo's inverse dynamics per sub-step) and whether the candidate meets the tolerance. The
cheapest that meets it is the default (``config/simulator.yaml``).

Run: ``.venv/bin/python bench/bench_error_budget.py [--quick]`` (about 2 minutes; ``--quick``:
four candidates).
"""

import argparse
import math

from omni_mm.world import error_budget as eb
from omni_mm.world.params import WorldParams

STAGES = {'rk4': 4, 'rk2': 2, 'semi_implicit': 1}
CANDIDATES = [('rk4', dt) for dt in (0.001, 0.002, 0.005, 0.01, 0.02)] + \
    [('rk2', dt) for dt in (0.002, 0.0025, 0.004, 0.005, 0.01, 0.02)] + \
    [('semi_implicit', dt) for dt in (0.001, 0.002, 0.005, 0.01)]
QUICK = [('rk4', 0.002), ('rk2', 0.005), ('rk2', 0.01), ('semi_implicit', 0.005)]


def evaluations(method: str, dt: float) -> int:
    """Return the dynamics evaluations of one 0.02 s world step: (stages + servo) x sub-steps."""
    return int(round(WorldParams().step_s / dt)) * (STAGES[method] + 1)


def main() -> int:
    """Print the table (markdown) and the cheapest candidate within the budget."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='four candidates only')
    args = parser.parse_args()
    tol = eb.TOLERANCE
    ct = eb.CONTACT_TOLERANCE
    print(f'Tolerance: positions {tol["position_m"]} m, angles {tol["angle_rad"]} rad, wrist '
          f'force {tol["wrist_force_n"]} N (contact run: {ct["position_m"]} m, '
          f'{ct["angle_rad"]} rad), the same collisions, no interpenetration, energy '
          f'drift {tol["energy_rel"]} in 10 s; reference {eb.REFERENCE[0]} at '
          f'{eb.REFERENCE[1]} s; runs of {eb.DURATION_S} s')
    print('| scheme | sub-step s | evaluations / step | position m | angle rad | wrist force N '
          '| contact run: position m, angle rad | same collisions | penetration m '
          '| energy drift | meets |')
    print('|---|---|---|---|---|---|---|---|---|---|---|')
    rows = eb.table(QUICK if args.quick else CANDIDATES)
    for row in rows:
        w, c = row['worst'], row['contact']

        def fmt(v):
            return 'diverges' if not math.isfinite(v) or v > 1e3 else f'{v:.2g}'
        print(f'| {row["method"]} | {row["dt"]} | {evaluations(row["method"], row["dt"])} | '
              f'{fmt(w["position_m"])} | {fmt(w["angle_rad"])} | {fmt(w["wrist_force_n"])} | '
              f'{fmt(c["position_m"])}, {fmt(c["angle_rad"])} | '
              f'{"yes" if min(w["collisions_equal"], c["collisions_equal"]) == 1.0 else "no"} | '
              f'{max(w["penetration_m"], c["penetration_m"]):.0e} | '
              f'{row["energy_rel"]:.1e} | {"yes" if row["ok"] else "no"} |')
    ok = [r for r in rows if r['ok']]
    if ok:
        best = min(ok, key=lambda r: (evaluations(r['method'], r['dt']), -r['dt']))
        print(f'cheapest within the budget: {best["method"]} at {best["dt"]} s '
              f'({evaluations(best["method"], best["dt"])} evaluations per step)')
    p = WorldParams()
    print(f'default: {p.integrator} at {p.physics_dt_s} s')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
