# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Planar arm: kinematics, inverse kinematics, manipulability and dynamics identities.

Tolerances: analytic vs central differences (step 1e-6) agree to 1e-8; algebraic identities
(FK of IK, forward of inverse dynamics, symmetry, the thesis closed forms) to 1e-10.
"""

import math

import numpy as np
from omni_mm.models.arm import PlanarArm, UnreachableError
from omni_mm.models.params import load_robot_params
from omni_mm.resources import config_path
import pytest

H = 1e-6
FD_TOL = 1e-8
TOL = 1e-10


@pytest.fixture(scope='module')
def arm2():
    return PlanarArm.from_params(load_robot_params().arm)


@pytest.fixture(scope='module')
def arm3():
    return PlanarArm.from_params(load_robot_params(config_path('robot_3link.yaml')).arm)


@pytest.fixture(params=['arm2', 'arm3'])
def arm(request):
    return request.getfixturevalue(request.param)


def _fk(arm, q):
    return np.array(arm.forward_kinematics(q))


def test_forward_kinematics_matches_thesis_formula(arm2):
    rng = np.random.default_rng(1)
    l1, l2 = arm2.lengths
    for q in rng.uniform(-math.pi, math.pi, (20, 2)):
        expected = (l1 * math.cos(q[0]) + l2 * math.cos(q[0] + q[1]),
                    l1 * math.sin(q[0]) + l2 * math.sin(q[0] + q[1]))
        np.testing.assert_allclose(arm2.forward_kinematics(q), expected, atol=TOL)


def test_jacobian_matches_central_differences(arm):
    rng = np.random.default_rng(2)
    for q in rng.uniform(-math.pi, math.pi, (20, arm.n)):
        numeric = np.column_stack([(_fk(arm, q + H * e) - _fk(arm, q - H * e)) / (2 * H)
                                   for e in np.eye(arm.n)])
        np.testing.assert_allclose(arm.jacobian(q), numeric, atol=FD_TOL)


def test_jacobian_determinant_and_manipulability_2r(arm2):
    rng = np.random.default_rng(3)
    l1, l2 = arm2.lengths
    for q in rng.uniform(-math.pi, math.pi, (20, 2)):
        assert np.linalg.det(arm2.jacobian(q)) == pytest.approx(l1 * l2 * math.sin(q[1]),
                                                                abs=TOL)
        assert arm2.manipulability(q) == pytest.approx(l1 * l2 * abs(math.sin(q[1])), abs=TOL)
    assert arm2.manipulability([0.3, 0.0]) == pytest.approx(0.0, abs=TOL)


def test_manipulability_ellipse_axes(arm):
    rng = np.random.default_rng(4)
    for q in rng.uniform(-math.pi, math.pi, (10, arm.n)):
        axes, directions = arm.manipulability_ellipse(q)
        jac = arm.jacobian(q)[:2]
        assert axes.shape == (2,) and directions.shape == (2, 2)
        assert axes[0] >= axes[1] >= 0.0
        np.testing.assert_allclose(directions.T @ directions, np.eye(2), atol=TOL)
        np.testing.assert_allclose(directions @ np.diag(axes ** 2) @ directions.T,
                                   jac @ jac.T, atol=TOL)
        assert axes.prod() == pytest.approx(arm.manipulability(q), abs=TOL)


@pytest.mark.parametrize('elbow', ['up', 'down'])
def test_fk_of_ik_is_identity_2r(arm2, elbow):
    rng = np.random.default_rng(5)
    l1, l2 = arm2.lengths
    for _ in range(50):
        dist = rng.uniform(abs(l1 - l2) + 0.01, l1 + l2 - 0.01)
        angle = rng.uniform(-math.pi, math.pi)
        p = np.array([dist * math.cos(angle), dist * math.sin(angle)])
        q = arm2.inverse_kinematics(p, elbow=elbow)
        np.testing.assert_allclose(arm2.forward_kinematics(q), p, atol=TOL)
        assert (q[1] < 0.0) if elbow == 'up' else (q[1] > 0.0)


def test_ik_of_fk_recovers_configuration_2r(arm2):
    rng = np.random.default_rng(6)
    for _ in range(50):
        q = np.array([rng.uniform(-math.pi, math.pi), rng.uniform(0.1, math.pi - 0.1)])
        q = q * np.array([1.0, rng.choice([-1.0, 1.0])])
        elbow = 'up' if q[1] < 0 else 'down'
        np.testing.assert_allclose(arm2.inverse_kinematics(arm2.forward_kinematics(q), elbow),
                                   q, atol=1e-9)


@pytest.mark.parametrize('elbow', ['up', 'down'])
def test_fk_of_ik_is_identity_3r(arm3, elbow):
    rng = np.random.default_rng(7)
    for _ in range(50):
        q = rng.uniform(-math.pi, math.pi, 3)
        q[1] = rng.uniform(0.2, math.pi - 0.2) * rng.choice([-1.0, 1.0])
        pose = np.array(arm3.forward_kinematics(q))
        q_ik = arm3.inverse_kinematics(pose, elbow=elbow)
        result = np.array(arm3.forward_kinematics(q_ik))
        np.testing.assert_allclose(result[:2], pose[:2], atol=TOL)
        assert math.sin(result[2] - pose[2]) == pytest.approx(0.0, abs=TOL)
        assert math.cos(result[2] - pose[2]) == pytest.approx(1.0, abs=TOL)


def test_ik_at_the_stretched_singularity_is_well_defined(arm2):
    angle = 0.7
    p = arm2.reach * np.array([math.cos(angle), math.sin(angle)])
    for elbow in ('up', 'down'):
        q = arm2.inverse_kinematics(p, elbow=elbow)
        np.testing.assert_allclose(q, [angle, 0.0], atol=1e-7)
        np.testing.assert_allclose(arm2.forward_kinematics(q), p, atol=1e-9)
    # a point a rounding error beyond the boundary is still the stretched arm
    q = arm2.inverse_kinematics(p * (1.0 + 1e-12))
    np.testing.assert_allclose(q, [angle, 0.0], atol=1e-5)
    assert arm2.manipulability(q) == pytest.approx(0.0, abs=1e-5)


def test_ik_near_the_singularity_is_continuous(arm2):
    # just inside the boundary: both elbows converge to the stretched arm
    p = np.array([arm2.reach - 1e-8, 0.0])
    up = arm2.inverse_kinematics(p, 'up')
    down = arm2.inverse_kinematics(p, 'down')
    np.testing.assert_allclose(up, down, atol=1e-3)
    np.testing.assert_allclose(arm2.forward_kinematics(up), p, atol=1e-9)


@pytest.mark.parametrize('p', [(0.71, 0.0), (0.0, -2.0), (0.05, 0.0), (0.0, 0.0)])
def test_ik_out_of_reach_raises_a_clear_error(arm2, p):
    # the 2-link workspace is the annulus 0.1 m <= |p| <= 0.7 m
    with pytest.raises(UnreachableError, match='out of reach'):
        arm2.inverse_kinematics(p)
    assert issubclass(UnreachableError, ValueError)


def test_ik_3r_out_of_reach_and_bad_input(arm3):
    with pytest.raises(UnreachableError):
        arm3.inverse_kinematics((1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match='p:'):
        arm3.inverse_kinematics((0.3, 0.2))
    with pytest.raises(ValueError, match='elbow'):
        arm3.inverse_kinematics((0.3, 0.2, 0.0), elbow='sideways')


def test_mass_matrix_symmetric_positive_definite(arm):
    rng = np.random.default_rng(8)
    for q in rng.uniform(-math.pi, math.pi, (30, arm.n)):
        mass = arm.mass_matrix(q)
        np.testing.assert_allclose(mass, mass.T, atol=1e-14)
        assert np.linalg.eigvalsh(mass).min() > 1e-6


def test_dynamics_match_thesis_closed_form(arm2):
    (l1, _), (m1, m2), (lc1, lc2), (i1, i2) = (arm2.lengths, arm2.masses, arm2.com,
                                               arm2.inertias)
    rng = np.random.default_rng(9)
    for _ in range(20):
        q, w = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)
        c2 = math.cos(q[1])
        m11 = m1 * lc1 ** 2 + m2 * (l1 ** 2 + lc2 ** 2 + 2 * l1 * lc2 * c2) + i1 + i2
        m12 = m2 * (lc2 ** 2 + l1 * lc2 * c2) + i2
        m22 = m2 * lc2 ** 2 + i2
        h = -m2 * l1 * lc2 * math.sin(q[1])
        np.testing.assert_allclose(arm2.mass_matrix(q), [[m11, m12], [m12, m22]], atol=TOL)
        np.testing.assert_allclose(arm2.coriolis_matrix(q, w),
                                   [[h * w[1], h * (w[0] + w[1])], [-h * w[0], 0.0]], atol=TOL)


def test_mdot_minus_2c_is_skew_symmetric(arm):
    rng = np.random.default_rng(10)
    for _ in range(20):
        q, qd = rng.uniform(-3, 3, arm.n), rng.uniform(-3, 3, arm.n)
        m_dot = (arm.mass_matrix(q + H * qd) - arm.mass_matrix(q - H * qd)) / (2 * H)
        n_mat = m_dot - 2.0 * arm.coriolis_matrix(q, qd)
        np.testing.assert_allclose(n_mat, -n_mat.T, atol=1e-7)


def test_forward_of_inverse_dynamics_is_identity(arm):
    rng = np.random.default_rng(11)
    friction = PlanarArm(arm.lengths, arm.masses, arm.com, arm.inertias, [0.3] * arm.n)
    for model in (arm, friction):
        for _ in range(20):
            q, qd, qdd = (rng.uniform(-3, 3, arm.n) for _ in range(3))
            tau = model.inverse_dynamics(q, qd, qdd)
            np.testing.assert_allclose(model.forward_dynamics(q, qd, tau), qdd, atol=TOL)
            f_ext = rng.normal(size=arm.n)
            np.testing.assert_allclose(model.forward_dynamics(q, qd, tau - f_ext, f_ext),
                                       qdd, atol=TOL)


def test_constructor_rejects_bad_shapes():
    with pytest.raises(ValueError, match='lengths'):
        PlanarArm([0.4], [1.0], [0.2], [0.01])
    with pytest.raises(ValueError, match='masses'):
        PlanarArm([0.4, 0.3], [1.0], [0.2, 0.1], [0.01, 0.01])
    with pytest.raises(ValueError, match='inertias'):
        PlanarArm([0.4, 0.3], [1.0, 1.0], [0.2, 0.1], [0.01, -0.01])
