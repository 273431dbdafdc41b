# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Integrator: energy conservation over 10 s, convergence orders, inputs passed through.

Zero-torque, frictionless mobile manipulator started with fast arm motion (kinetic energy
about 2.8 J). Measured with RK4: relative energy drift over 10 s is about 8e-7 at dt = 10 ms
and 4e-8 at 5 ms (ratio about 20, fourth-order-or-better); the test asks for < 5e-6 and a
ratio > 12.
"""

import numpy as np
from omni_mm.models import integrator
from omni_mm.models.arm import PlanarArm
from omni_mm.models.mobile_manipulator import MobileManipulator
from omni_mm.models.omni_base import OmniBase
import pytest

Q0 = np.array([0.0, 0.0, 0.3, 0.5, -1.0])
QD0 = np.array([0.3, -0.2, 1.0, 3.0, -4.0])


@pytest.fixture(scope='module')
def frictionless():
    base = OmniBase(0.05, 0.2, 10.0, 0.4, 0.002, wheel_friction=0.0)
    arm = PlanarArm((0.4, 0.3), (2.0, 1.5), (0.2, 0.15), (2.0 * 0.16 / 12, 1.5 * 0.09 / 12))
    return MobileManipulator(base, arm, 0.1)


def _max_energy_drift(model, dt, duration_s=10.0, method='rk4'):
    q, qd = Q0.copy(), QD0.copy()
    tau = np.zeros(model.n_dof)
    e0 = model.kinetic_energy(q, qd)
    drift = 0.0
    for _ in range(int(round(duration_s / dt))):
        q, qd = integrator.step(model, q, qd, tau, dt, method=method)
        drift = max(drift, abs(model.kinetic_energy(q, qd) - e0) / e0)
    return drift


def test_rk4_conserves_energy_to_fourth_order(frictionless):
    coarse = _max_energy_drift(frictionless, 0.01)
    fine = _max_energy_drift(frictionless, 0.005)
    assert coarse < 5e-6
    assert fine < coarse / 12.0, f'drift {coarse:.3g} -> {fine:.3g}: not 4th order'


def _final_state(model, dt, method, duration_s=1.0):
    q, qd = Q0.copy(), QD0.copy()
    tau = np.array([0.5, -0.3, 0.2, 1.0, -0.5])
    for _ in range(int(round(duration_s / dt))):
        q, qd = integrator.step(model, q, qd, tau, dt, method=method)
    return np.concatenate([q, qd])


@pytest.mark.parametrize('method, low, high', [('rk4', 12.0, 20.0), ('rk2', 3.0, 5.5),
                                               ('semi_implicit', 1.7, 2.6)])
def test_convergence_order(frictionless, method, low, high):
    """Halving dt divides the error by ~2^order (16 for RK4, 4 for rk2, 2 semi-implicit)."""
    reference = _final_state(frictionless, 0.0005, 'rk4')
    # measured: ratio 14.6 (rk4) and 2.3 (semi-implicit) from dt = 10 ms to 5 ms
    err_coarse = np.abs(_final_state(frictionless, 0.01, method) - reference).max()
    err_fine = np.abs(_final_state(frictionless, 0.005, method) - reference).max()
    assert low < err_coarse / err_fine < high


def test_external_force_and_contact_radii_reach_the_model():
    base = OmniBase(0.05, 0.2, 10.0, 0.4, 0.002, 0.0)
    xi, xi_dot = np.zeros(3), np.zeros(3)
    f_ext = np.array([2.0, 0.0, 0.0])
    for method in integrator.METHODS:
        _, v = integrator.step(base, xi, xi_dot, np.zeros(3), 0.1, f_ext=f_ext, method=method)
        np.testing.assert_allclose(v, 0.1 * f_ext / np.diag(base.mass_matrix()), atol=1e-12)
    tau = np.array([1.0, 0.0, 0.0])
    # one semi-implicit step applies the acceleration at the initial state exactly
    _, nominal = integrator.step(base, xi, xi_dot, tau, 0.1, method='semi_implicit')
    _, switched = integrator.step(base, xi, xi_dot, tau, 0.1, method='semi_implicit',
                                  contact_radii=[0.21, 0.19, 0.21])
    np.testing.assert_allclose(switched[:2], nominal[:2], atol=1e-12)
    assert switched[2] == pytest.approx(nominal[2] * 0.21 / 0.2, rel=1e-12)


def test_bad_arguments_raise(frictionless):
    with pytest.raises(ValueError, match='method'):
        integrator.step(frictionless, Q0, QD0, np.zeros(5), 0.01, method='euler')
    with pytest.raises(ValueError, match='dt'):
        integrator.step(frictionless, Q0, QD0, np.zeros(5), 0.0)


@pytest.mark.parametrize('method', integrator.METHODS)
def test_step_batch_is_step_row_by_row(frictionless, method):
    rng = np.random.default_rng(5)
    q, qd, tau, f_ext = (rng.uniform(-2.0, 2.0, (7, 5)) for _ in range(4))
    q_b, qd_b = integrator.step_batch(frictionless, q, qd, tau, 0.005, f_ext, method)
    for k in range(7):
        q_s, qd_s = integrator.step(frictionless, q[k], qd[k], tau[k], 0.005, f_ext=f_ext[k],
                                    method=method)
        np.testing.assert_allclose(q_b[k], q_s, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(qd_b[k], qd_s, rtol=0.0, atol=1e-11)
    with pytest.raises(ValueError, match='dt'):
        integrator.step_batch(frictionless, q, qd, tau, -1.0)
