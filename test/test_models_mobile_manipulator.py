# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Mobile manipulator: whole-body kinematics, M(q) from the kinetic energy, dynamics identities.

The kinetic energy used as reference is computed here independently of the model's closed form:
centre-of-mass velocities by central differences of the link geometry of THESIS §1.3, axle
speeds from the platform Jacobian. Tolerances: closed-form identities to 1e-9; comparisons with
finite differences (steps 1e-6 for derivatives, 0.5 for the Hessian of a quadratic) to 1e-6
(1e-8 for M against the kinetic-energy Hessian).
"""

import math

import numpy as np
from omni_mm.models.arm import PlanarArm
from omni_mm.models.mobile_manipulator import MobileManipulator
from omni_mm.models.params import load_robot_params
from omni_mm.resources import config_path
import pytest

H = 1e-6
FD_TOL = 1e-6
TOL = 1e-9


@pytest.fixture(scope='module')
def mm2():
    return MobileManipulator.from_params(load_robot_params())


@pytest.fixture(scope='module')
def mm3():
    return MobileManipulator.from_params(load_robot_params(config_path('robot_3link.yaml')))


@pytest.fixture(params=['mm2', 'mm3'])
def mm(request):
    return request.getfixturevalue(request.param)


def _states(mm, count, seed):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield (rng.uniform(-3, 3, mm.n_dof), rng.uniform(-2, 2, mm.n_dof),
               rng.uniform(-2, 2, mm.n_dof))


def _com_points(mm, q):
    """Centres of mass of the links in the world (THESIS §1.3 geometry), shape (n, 2)."""
    x, y, theta = q[:3]
    joint = np.array([x + mm.arm_offset * math.cos(theta), y + mm.arm_offset * math.sin(theta)])
    phi = theta
    points = []
    for i in range(mm.n_arm):
        phi += q[3 + i]
        u = np.array([math.cos(phi), math.sin(phi)])
        points.append(joint + mm.arm.com[i] * u)
        joint = joint + mm.arm.lengths[i] * u
    return np.array(points)


def _reference_kinetic_energy(mm, q, qd):
    """Kinetic energy from geometry: platform, axles, links (translation + rotation)."""
    base, arm = mm.base, mm.arm
    # CoM Jacobians by central differences, so T stays exactly quadratic in qd
    jac_com = np.stack([(_com_points(mm, q + H * e) - _com_points(mm, q - H * e)) / (2 * H)
                        for e in np.eye(mm.n_dof)], axis=-1)
    v_com = jac_com @ qd
    link_rates = qd[2] + np.cumsum(qd[3:])
    omega = base.wheel_speeds(q[2], qd[:3])
    energy = 0.5 * base.mass * (qd[0] ** 2 + qd[1] ** 2) + 0.5 * base.yaw_inertia * qd[2] ** 2
    energy += 0.5 * base.wheel_inertia * omega @ omega
    for i in range(arm.n):
        energy += 0.5 * arm.masses[i] * v_com[i] @ v_com[i]
        energy += 0.5 * arm.inertias[i] * link_rates[i] ** 2
    return energy


def test_end_effector_is_the_arm_in_the_platform_frame(mm):
    for q, _, _ in _states(mm, 20, 1):
        local = np.array(mm.arm.forward_kinematics(q[3:]))
        c, s = math.cos(q[2]), math.sin(q[2])
        expected = q[:2] + np.array([[c, -s], [s, c]]) @ (local[:2] + [mm.arm_offset, 0.0])
        ee = mm.end_effector(q)
        np.testing.assert_allclose(ee[:2], expected, atol=TOL)
        if mm.n_arm == 3:
            assert ee[2] == pytest.approx(q[2] + q[3:].sum(), abs=TOL)


def test_jacobian_matches_central_differences(mm):
    for q, _, _ in _states(mm, 20, 2):
        numeric = np.column_stack([(mm.end_effector(q + H * e) - mm.end_effector(q - H * e))
                                   / (2 * H) for e in np.eye(mm.n_dof)])
        jac = mm.jacobian(q)
        assert jac.shape == (mm.n_task, mm.n_dof)
        np.testing.assert_allclose(jac, numeric, atol=1e-8)


def test_jacobian_dot_matches_central_differences(mm):
    for q, qd, _ in _states(mm, 20, 3):
        numeric = (mm.jacobian(q + H * qd) - mm.jacobian(q - H * qd)) / (2 * H)
        np.testing.assert_allclose(mm.jacobian_dot(q, qd), numeric, atol=1e-8)


def test_mass_matrix_symmetric_positive_definite(mm):
    for q, _, _ in _states(mm, 30, 4):
        mass = mm.mass_matrix(q)
        np.testing.assert_allclose(mass, mass.T, atol=1e-13)
        assert np.linalg.eigvalsh(mass).min() > 1e-6


def test_mass_matrix_is_the_hessian_of_the_kinetic_energy(mm):
    """M(q) = d^2 T / d qd^2, T computed independently from the geometry."""
    step = 0.5
    eye = np.eye(mm.n_dof)
    for q, qd, _ in _states(mm, 5, 5):
        hessian = np.empty((mm.n_dof, mm.n_dof))
        for i in range(mm.n_dof):
            for j in range(mm.n_dof):
                ei, ej = step * eye[i], step * eye[j]
                hessian[i, j] = (_reference_kinetic_energy(mm, q, qd + ei + ej)
                                 - _reference_kinetic_energy(mm, q, qd + ei - ej)
                                 - _reference_kinetic_energy(mm, q, qd - ei + ej)
                                 + _reference_kinetic_energy(mm, q, qd - ei - ej)
                                 ) / (4 * step ** 2)
        np.testing.assert_allclose(mm.mass_matrix(q), hessian, atol=1e-8)
        assert mm.kinetic_energy(q, qd) == pytest.approx(_reference_kinetic_energy(mm, q, qd),
                                                         rel=1e-8)


def test_nonlinear_terms_follow_from_lagrange(mm):
    """n(q, qd) = M_dot qd - dT/dq, both by central differences of the model's M(q)."""
    for q, qd, _ in _states(mm, 10, 6):
        m_dot = (mm.mass_matrix(q + H * qd) - mm.mass_matrix(q - H * qd)) / (2 * H)
        d_t = np.array([(mm.kinetic_energy(q + H * e, qd) - mm.kinetic_energy(q - H * e, qd))
                        / (2 * H) for e in np.eye(mm.n_dof)])
        np.testing.assert_allclose(mm.nonlinear_terms(q, qd), m_dot @ qd - d_t, atol=FD_TOL)


def test_coriolis_matrix_christoffel_form(mm):
    for q, qd, _ in _states(mm, 10, 7):
        c_mat = mm.coriolis_matrix(q, qd)
        np.testing.assert_allclose(c_mat @ qd, mm.nonlinear_terms(q, qd), atol=TOL)
        m_dot = (mm.mass_matrix(q + H * qd) - mm.mass_matrix(q - H * qd)) / (2 * H)
        skew = m_dot - 2.0 * c_mat
        np.testing.assert_allclose(skew, -skew.T, atol=FD_TOL)


def test_power_balance(mm):
    """d/dt (1/2 qd^T M qd) = qd^T (B tau - D qd + f_ext) along the dynamics."""
    rng = np.random.default_rng(8)
    for q, qd, _ in _states(mm, 10, 8):
        tau, f_ext = rng.normal(size=mm.n_dof), rng.normal(size=mm.n_dof)
        qdd = mm.forward_dynamics(q, qd, tau, f_ext)
        energy_rate = ((mm.kinetic_energy(q + H * qd, qd + H * qdd)
                        - mm.kinetic_energy(q - H * qd, qd - H * qdd)) / (2 * H))
        power = qd @ (mm.input_matrix(q) @ tau - mm.friction_matrix() @ qd + f_ext)
        assert energy_rate == pytest.approx(power, abs=FD_TOL)


def test_forward_of_inverse_dynamics_is_identity(mm):
    rng = np.random.default_rng(9)
    radii = mm.base.base_radius + np.array([0.01, -0.01, 0.01])
    for q, qd, qdd in _states(mm, 20, 9):
        f_ext = rng.normal(size=mm.n_dof)
        for contact in (None, radii):
            tau = mm.inverse_dynamics(q, qd, qdd, f_ext, contact)
            np.testing.assert_allclose(mm.forward_dynamics(q, qd, tau, f_ext, contact), qdd,
                                       atol=TOL)


def _matrix_models(mm):
    """Return the model and the same robot with its arm on the platform centre (K_0 = 0)."""
    return (mm, MobileManipulator(mm.base, mm.arm, 0.0))


def test_forward_dynamics_equals_the_matrix_solve(mm):
    """The scalar Schur-complement solve is solve(M, B tau + f_ext - n - D qd), 1e-10."""
    rng = np.random.default_rng(13)
    radii = mm.base.base_radius + np.array([0.01, -0.01, 0.01])
    worst = 0.0
    for model in _matrix_models(mm):
        for q, qd, _ in _states(model, 200, 13):
            tau = rng.normal(scale=5.0, size=model.n_dof)
            f_ext = rng.normal(size=model.n_dof)
            for force in (None, f_ext):
                for contact in (None, radii):
                    rhs = (model.input_matrix(q, contact) @ tau - model.nonlinear_terms(q, qd)
                           - model.friction_matrix(q, contact) @ qd)
                    if force is not None:
                        rhs = rhs + force
                    expected = np.linalg.solve(model.mass_matrix(q), rhs)
                    qdd = model.forward_dynamics(q, qd, tau, force, contact)
                    assert qdd.shape == (model.n_dof,)
                    np.testing.assert_allclose(qdd, expected, rtol=1e-12, atol=1e-10)
                    worst = max(worst, float(np.abs(qdd - expected).max()))
    assert worst < 1e-10


def test_inverse_dynamics_equals_the_matrix_form(mm):
    """The scalar closed form is B^-1 (M qdd + n + D qd - f_ext) with numpy's matrices."""
    rng = np.random.default_rng(14)
    radii = mm.base.base_radius + np.array([-0.01, 0.01, 0.01])
    for model in _matrix_models(mm):
        for q, qd, qdd in _states(model, 200, 14):
            f_ext = rng.normal(size=model.n_dof)
            for force in (None, f_ext):
                for contact in (None, radii):
                    generalized = (model.mass_matrix(q) @ qdd + model.nonlinear_terms(q, qd)
                                   + model.friction_matrix(q, contact) @ qd)
                    if force is not None:
                        generalized = generalized - force
                    expected = np.linalg.solve(model.input_matrix(q, contact), generalized)
                    np.testing.assert_allclose(
                        model.inverse_dynamics(q, qd, qdd, force, contact), expected,
                        rtol=1e-12, atol=1e-10)


def test_regressor_times_grouped_parameters_is_b_tau(mm):
    pe = mm.grouped_parameters()
    assert len(mm.grouped_parameter_names()) == pe.size
    for q, qd, qdd in _states(mm, 30, 10):
        tau = mm.inverse_dynamics(q, qd, qdd)
        y = mm.regressor(q, qd, qdd)
        assert y.shape == (mm.n_dof, pe.size)
        np.testing.assert_allclose(y @ pe, mm.input_matrix(q) @ tau, atol=TOL)


def test_grouped_parameters_are_those_of_the_thesis(mm2):
    p = load_robot_params()
    (l1, _), (m1, m2), (lc1, lc2), (i1, i2) = (p.arm.lengths_m, p.arm.masses_kg, p.arm.com_m,
                                               p.arm.inertias_kgm2)
    b, a = p.base, p.arm_offset_m
    r, big_l, iw = b.wheel_radius_m, b.base_radius_m, b.wheel_inertia_kgm2
    expected = [b.mass_kg + m1 + m2 + 3 * iw / (2 * r ** 2),
                b.yaw_inertia_kgm2 + 3 * iw * big_l ** 2 / r ** 2,
                m1 * lc1 + m2 * l1, m2 * lc2, i1 + m1 * lc1 ** 2 + m2 * l1 ** 2,
                i2 + m2 * lc2 ** 2, m2 * l1 * lc2, (m1 + m2) * a,
                b.wheel_friction_nms / r ** 2] + list(p.arm.joint_friction_nms)
    np.testing.assert_allclose(mm2.grouped_parameters(), expected, rtol=1e-12)
    assert mm2.grouped_parameter_names()[0][0].startswith('Pe1')


def test_regressor_is_identifiable_over_an_exciting_trajectory(mm2):
    """Stacked Y over random states has full column rank: Pe is recovered by least squares."""
    rows, rhs = [], []
    for q, qd, qdd in _states(mm2, 40, 11):
        rows.append(mm2.regressor(q, qd, qdd))
        rhs.append(mm2.input_matrix(q) @ mm2.inverse_dynamics(q, qd, qdd))
    y, b_tau = np.vstack(rows), np.concatenate(rhs)
    assert np.linalg.matrix_rank(y) == y.shape[1]
    estimate = np.linalg.lstsq(y, b_tau, rcond=None)[0]
    np.testing.assert_allclose(estimate, mm2.grouped_parameters(), rtol=1e-8)


def test_input_matrix_and_friction_structure(mm):
    q = np.linspace(0.1, 0.6, mm.n_dof)
    b = mm.input_matrix(q)
    np.testing.assert_allclose(b[:3, :3], mm.base.J(q[2]).T / mm.base.wheel_radius, atol=TOL)
    np.testing.assert_allclose(b[3:, 3:], np.eye(mm.n_arm), atol=TOL)
    assert not b[:3, 3:].any() and not b[3:, :3].any()
    d = mm.friction_matrix()
    np.testing.assert_allclose(d[:3, :3], mm.base.friction_matrix(), atol=TOL)
    np.testing.assert_allclose(np.diag(d)[3:], mm.arm.joint_friction, atol=TOL)


def test_ee_force_to_generalized_is_virtual_work(mm):
    rng = np.random.default_rng(12)
    for q, qd, _ in _states(mm, 10, 12):
        force = rng.normal(size=2)
        generalized = mm.ee_force_to_generalized(q, force)
        assert generalized @ qd == pytest.approx(force @ (mm.jacobian(q)[:2] @ qd), abs=TOL)


def test_platform_block_equals_the_base_model_for_a_light_arm(mm2):
    light = PlanarArm(mm2.arm.lengths, [1e-9, 1e-9], mm2.arm.com, [1e-9, 1e-9])
    model = MobileManipulator(mm2.base, light, mm2.arm_offset)
    q = np.array([0.3, -0.2, 0.7, 0.4, 1.1])
    np.testing.assert_allclose(model.mass_matrix(q)[:3, :3], mm2.base.mass_matrix(), atol=1e-8)


def _random_batch(mm, n, seed):
    rng = np.random.default_rng(seed)
    return [rng.uniform(-3.0, 3.0, (n, mm.n_dof)) for _ in range(4)] + \
        [rng.uniform(-30.0, 30.0, (n, 2))]


def _close(batched, rows):
    """Agree to 1e-12 relative to the largest value (both are closed forms in floats)."""
    rows = np.array(rows)
    np.testing.assert_allclose(batched, rows, rtol=0.0, atol=1e-12 * max(1.0, np.abs(rows).max()))


def test_batched_dynamics_equal_the_scalar_closed_forms(mm):
    q, qd, tau, f_ext, f_world = _random_batch(mm, 40, 11)
    _close(mm.forward_dynamics_batch(q, qd, tau),
           [mm.forward_dynamics(*row) for row in zip(q, qd, tau)])
    _close(mm.forward_dynamics_batch(q, qd, tau, f_ext),
           [mm.forward_dynamics(*row) for row in zip(q, qd, tau, f_ext)])
    _close(mm.inverse_dynamics_batch(q, qd, tau),
           [mm.inverse_dynamics(*row) for row in zip(q, qd, tau)])


def test_batched_kinematics_equal_the_scalar_ones(mm):
    q, qd, _, _, f_world = _random_batch(mm, 40, 12)
    _close(mm.end_effector_batch(q), [mm.end_effector(row) for row in q])
    _close(mm.ee_velocity_batch(q, qd), [mm.jacobian(a)[:2] @ b for a, b in zip(q, qd)])
    _close(mm.ee_force_to_generalized_batch(q, f_world),
           [mm.ee_force_to_generalized(a, f) for a, f in zip(q, f_world)])
    _close(mm.wheel_speeds_batch(q, qd),
           [mm.base.wheel_speeds(a[2], b[:3]) for a, b in zip(q, qd)])


def test_batched_forms_reject_bad_shapes(mm2):
    with pytest.raises(ValueError, match=r'q: expected shape \(N, 5\)'):
        mm2.forward_dynamics_batch(np.zeros(5), np.zeros(5), np.zeros(5))
    with pytest.raises(ValueError, match='f_world'):
        mm2.ee_force_to_generalized_batch(np.zeros((3, 5)), np.zeros((2, 2)))
