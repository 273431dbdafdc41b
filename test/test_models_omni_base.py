# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
ROMNI platform: axle Jacobian, wheel-speed round trips, dynamics and the contact switching.

Tolerances: closed-form identities (J^T J, det J, round trips, energies) to 1e-10; the Jacobian
against central differences of the contact geometry (step 1e-6) to 1e-8.
"""

import math

import numpy as np
from omni_mm.models.omni_base import AXLE_ANGLES, OmniBase
from omni_mm.models.params import load_robot_params
import pytest

TOL = 1e-10


@pytest.fixture(scope='module')
def base():
    return OmniBase.from_params(load_robot_params().base)


def test_jtj_is_constant_diagonal(base):
    big_l = base.base_radius
    for theta in np.random.default_rng(1).uniform(-10, 10, 20):
        jac = base.J(theta)
        np.testing.assert_allclose(jac.T @ jac, np.diag([1.5, 1.5, 3 * big_l ** 2]), atol=TOL)
        assert np.linalg.det(jac) == pytest.approx(1.5 * math.sqrt(3) * big_l, abs=TOL)


def test_jacobian_is_the_rolling_constraint_of_the_contact_points(base):
    """Row i = rolling direction of axle i times d(contact point i)/d(xi), by differences."""
    h = 1e-6

    def contact(xi, i):
        angle = xi[2] + AXLE_ANGLES[i]
        return xi[:2] + base.base_radius * np.array([math.cos(angle), math.sin(angle)])

    for xi in np.random.default_rng(2).uniform(-3, 3, (10, 3)):
        jac = base.jacobian(xi[2])
        for i in range(3):
            d_contact = np.column_stack([(contact(xi + h * e, i) - contact(xi - h * e, i))
                                         / (2 * h) for e in np.eye(3)])
            angle = xi[2] + AXLE_ANGLES[i]
            rolling = np.array([-math.sin(angle), math.cos(angle)])
            np.testing.assert_allclose(jac[i], rolling @ d_contact, atol=1e-8)


def test_wheel_speeds_platform_velocity_round_trip(base):
    rng = np.random.default_rng(3)
    radii = base.base_radius + np.array([0.01, -0.01, 0.01])
    for _ in range(20):
        theta, xi_dot, omega = rng.uniform(-5, 5), rng.normal(size=3), rng.normal(size=3)
        for contact in (None, radii):
            np.testing.assert_allclose(
                base.platform_velocity(theta, base.wheel_speeds(theta, xi_dot, contact),
                                       contact), xi_dot, atol=TOL)
            np.testing.assert_allclose(
                base.wheel_speeds(theta, base.platform_velocity(theta, omega, contact),
                                  contact), omega, atol=TOL)


def test_pure_rotation_turns_every_axle_equally(base):
    omega = base.wheel_speeds(0.4, [0.0, 0.0, 1.0])
    np.testing.assert_allclose(omega, base.base_radius / base.wheel_radius * np.ones(3),
                               atol=TOL)


def test_mass_matrix_is_the_kinetic_energy_of_platform_and_axles(base):
    rng = np.random.default_rng(4)
    for _ in range(10):
        xi, xi_dot = rng.normal(size=3), rng.normal(size=3)
        omega = base.wheel_speeds(xi[2], xi_dot)
        energy = (0.5 * base.mass * xi_dot[:2] @ xi_dot[:2]
                  + 0.5 * base.yaw_inertia * xi_dot[2] ** 2
                  + 0.5 * base.wheel_inertia * omega @ omega)
        assert base.kinetic_energy(xi, xi_dot) == pytest.approx(energy, rel=TOL)
        assert 0.5 * xi_dot @ base.mass_matrix() @ xi_dot == pytest.approx(energy, rel=TOL)
        # friction power: sum of b omega_i^2 = xi_dot^T D xi_dot
        assert xi_dot @ base.friction_matrix() @ xi_dot == pytest.approx(
            base.wheel_friction * omega @ omega, rel=TOL)


def test_forward_of_inverse_dynamics_is_identity(base):
    rng = np.random.default_rng(5)
    radii = base.contact_radii([0.1, 2.0, 4.0]) + 0.01
    for _ in range(20):
        xi, xi_dot, xi_ddot, f_ext = (rng.normal(size=3) for _ in range(4))
        for contact in (None, radii):
            tau = base.inverse_dynamics(xi, xi_dot, xi_ddot, f_ext, contact)
            np.testing.assert_allclose(base.forward_dynamics(xi, xi_dot, tau, f_ext, contact),
                                       xi_ddot, atol=TOL)


def test_feedback_linearisation_of_the_thesis(base):
    """Check that tau = r J^-T (M_p v + (b/r^2) J^T J xi_dot) gives xi_ddot = v."""
    rng = np.random.default_rng(6)
    for _ in range(10):
        xi, xi_dot, v = (rng.normal(size=3) for _ in range(3))
        jac = base.J(xi[2])
        tau = base.wheel_radius * np.linalg.solve(
            jac.T, base.mass_matrix() @ v + base.friction_matrix() @ xi_dot)
        np.testing.assert_allclose(base.forward_dynamics(xi, xi_dot, tau), v, atol=TOL)


def test_contact_radii_switch_every_quarter_turn():
    base = OmniBase(0.05, 0.2, 10.0, 0.4, 0.002, 0.01, contact_offset=0.01)
    quarter = 0.5 * math.pi
    np.testing.assert_allclose(base.contact_radii([0.1, quarter + 0.1, 2 * quarter + 0.1]),
                               [0.21, 0.19, 0.21], atol=TOL)
    np.testing.assert_allclose(base.contact_radii([-0.1, 3 * quarter + 0.1, 9 * quarter]),
                               [0.19, 0.19, 0.19], atol=TOL)
    nominal = OmniBase(0.05, 0.2, 10.0, 0.4, 0.002, 0.01)
    np.testing.assert_allclose(nominal.contact_radii([0.1, 2.0, 4.0]), [0.2] * 3, atol=TOL)
    # the switched model differs from the nominal one only in the yaw column of J
    np.testing.assert_allclose(base.J(0.3, [0.21, 0.19, 0.21])[:, :2], base.J(0.3)[:, :2],
                               atol=TOL)
    assert not np.allclose(base.forward_dynamics([0, 0, 0.3], [0, 0, 1.0], [1.0, 0, 0],
                                                 contact_radii=[0.21, 0.19, 0.21]),
                           base.forward_dynamics([0, 0, 0.3], [0, 0, 1.0], [1.0, 0, 0]))


@pytest.mark.parametrize('kwargs, field', [
    ({'wheel_radius': 0.0}, 'wheel_radius'),
    ({'mass': -1.0}, 'mass'),
    ({'wheel_friction': math.nan}, 'wheel_friction'),
    ({'contact_offset': 0.3}, 'contact_offset'),
])
def test_constructor_rejects_bad_values(kwargs, field):
    values = {'wheel_radius': 0.05, 'base_radius': 0.2, 'mass': 10.0, 'yaw_inertia': 0.4,
              'wheel_inertia': 0.002, 'wheel_friction': 0.01}
    values.update(kwargs)
    with pytest.raises(ValueError, match=field):
        OmniBase(**values)
