# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The default integration scheme meets the error budget of docs/simulator.md.

Each representative run of :mod:`omni_mm.world.error_budget` with the default ``integrator`` and
``physics_dt_s`` against the reference (RK4 at 0.5 ms): trajectories within the tolerance (the
contact run's within its own, looser by the contact timing), the same collisions counted and no
interpenetration, and the unservoed frictionless energy drift
within its bound. A scheme outside the budget (semi-implicit Euler at 10 ms, whose grasp springs
ring) must fail it, so the comparison can tell.
"""

from omni_mm.world import error_budget as eb
from omni_mm.world.params import WorldParams
import pytest

DEFAULT = (WorldParams().integrator, WorldParams().physics_dt_s)


@pytest.fixture(scope='module')
def references():
    return {name: eb.run(name, *eb.REFERENCE) for name in eb.RUNS}


@pytest.mark.parametrize('name', eb.RUNS)
def test_default_scheme_within_the_budget(references, name):
    errors = eb.compare(eb.run(name, *DEFAULT), references[name])
    tol = dict(eb.TOLERANCE, **(eb.CONTACT_TOLERANCE if name == 'contact' else {}))
    assert errors['position_m'] <= tol['position_m'], errors
    assert errors['angle_rad'] <= tol['angle_rad'], errors
    assert errors['wrist_force_n'] <= tol['wrist_force_n'], errors
    assert eb.within(errors, name), errors


def test_contact_outcomes_unchanged(references):
    ref = references['contact']
    run = eb.run('contact', *DEFAULT)
    assert run['collisions'] == ref['collisions']
    assert all(n >= 1 for n in ref['collisions'].values())      # every robot met something
    assert run['penetration'].max() <= 1e-9 and ref['penetration'].max() <= 1e-9


def test_energy_drift_bound():
    assert eb.energy_drift(*DEFAULT) <= eb.TOLERANCE['energy_rel']
    # RK4 at the same sub-step drifts far less: the bound is the scheme's, not the model's
    assert eb.energy_drift('rk4', DEFAULT[1]) < 0.01 * eb.TOLERANCE['energy_rel']


def test_a_scheme_outside_the_budget_fails_it(references):
    errors = eb.compare(eb.run('carry', 'semi_implicit', 0.01), references['carry'])
    assert not eb.within(errors, 'carry')
    with pytest.raises(ValueError, match='run'):
        eb.run('nothing', *DEFAULT)
