# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
r"""
ROMNI, the three-axle omnidirectional platform (THESIS §1.2).

Posture :math:`\xi = (x, y, \vartheta)` in the world. Axle :math:`i` lies along the direction
:math:`\alpha_i = 0, 2\pi/3, 4\pi/3` of the platform frame, its floor contact at distance
:math:`L` from the centre; the spheres (radius :math:`r`) roll perpendicular to the axle:

.. math::

    r\,\omega_i = -\sin(\vartheta+\alpha_i)\,\dot x + \cos(\vartheta+\alpha_i)\,\dot y
    + L\,\dot\vartheta, \qquad r\,\omega = J(\vartheta)\,\dot\xi .

:math:`\det J = 3\sqrt3 L / 2` (never singular) and :math:`J^T J = \mathrm{diag}(3/2, 3/2, 3L^2)`.
Dynamics (Lagrange, wheel inertia :math:`I_w` per axle, viscous axle friction :math:`b`):

.. math::

    M_p \ddot\xi + \frac{b}{r^2} J^T J \dot\xi = \frac{1}{r} J^T(\vartheta)\,\tau + f_{ext},
    \qquad M_p = \mathrm{diag}(m + \tfrac{3 I_w}{2r^2}, m + \tfrac{3 I_w}{2r^2},
    I_p + \tfrac{3 I_w L^2}{r^2}).

**Sphere-contact switching** (the real ROMNI, optional): each axle carries two spheres and the
floor contact jumps from one to the other every quarter turn of the axle, so the effective
distance of that contact from the centre switches between :math:`L + e` and :math:`L - e`.
:meth:`OmniBase.contact_radii` gives the effective distances from the axle angles; pass them as
``contact_radii`` to the kinematic and dynamic methods (the simulator holds them constant over
one integration step). The effective Jacobian then replaces :math:`J` in the actuation and the
friction; the inertia keeps its nominal value (the change of wheel kinetic energy is a small
second-order effect and keeping :math:`M_p` constant keeps the model smooth between switches).
With ``contact_offset = 0`` (the default) the model is the nominal one.
"""

import math
from typing import Optional, Sequence

import numpy as np

AXLE_ANGLES = (0.0, 2.0 * math.pi / 3.0, 4.0 * math.pi / 3.0)


class OmniBase:
    """
    Three-axle holonomic platform ROMNI.

    :param wheel_radius: sphere radius r, m
    :param base_radius: distance L of each axle's floor contact from the centre, m
    :param mass: platform mass m (wheels included), kg
    :param yaw_inertia: platform inertia I_p about the vertical axis, kg m^2
    :param wheel_inertia: inertia I_w of one axle with its spheres about the axle, kg m^2
    :param wheel_friction: viscous axle friction b, N m s/rad
    :param contact_offset: sphere-contact offset e (0 disables the switching), m
    """

    def __init__(self, wheel_radius: float, base_radius: float, mass: float,
                 yaw_inertia: float, wheel_inertia: float, wheel_friction: float = 0.0,
                 contact_offset: float = 0.0) -> None:
        values = {'wheel_radius': wheel_radius, 'base_radius': base_radius, 'mass': mass,
                  'yaw_inertia': yaw_inertia, 'wheel_inertia': wheel_inertia,
                  'wheel_friction': wheel_friction, 'contact_offset': contact_offset}
        for name, value in values.items():
            value = float(value)
            positive = name in ('wheel_radius', 'base_radius', 'mass', 'yaw_inertia')
            if not math.isfinite(value) or value < 0.0 or (positive and value == 0.0):
                kind = 'positive' if positive else 'non-negative'
                raise ValueError(f'{name}: must be {kind} and finite, got {value!r}')
            setattr(self, name, value)
        if self.contact_offset >= self.base_radius:
            raise ValueError(f'contact_offset: must be smaller than base_radius '
                             f'({self.base_radius}), got {self.contact_offset}')
        r, big_l, iw = self.wheel_radius, self.base_radius, self.wheel_inertia
        self.n = 3
        self._m = np.diag([mass + 1.5 * iw / r ** 2, mass + 1.5 * iw / r ** 2,
                           yaw_inertia + 3.0 * iw * big_l ** 2 / r ** 2])
        self._m_diag = np.diag(self._m).copy()
        self._jtj = np.diag([1.5, 1.5, 3.0 * big_l ** 2])
        self._d = self.wheel_friction / r ** 2 * self._jtj
        self._d_diag = np.diag(self._d).copy()

    # ----------------------------------------------------------------------------- kinematics
    def jacobian(self, theta: float, contact_radii: Optional[Sequence[float]] = None
                 ) -> np.ndarray:
        """
        Return the axle Jacobian J(theta) with r * omega = J xi_dot, shape (3, 3).

        :param theta: platform yaw, rad
        :param contact_radii: effective contact distances (L_1, L_2, L_3), m; default L
        """
        radii = self._radii(contact_radii)
        jac = np.empty((3, 3))
        for i, alpha in enumerate(AXLE_ANGLES):
            jac[i, 0] = -math.sin(theta + alpha)
            jac[i, 1] = math.cos(theta + alpha)
            jac[i, 2] = radii[i]
        return jac

    J = jacobian

    def _radii(self, contact_radii: Optional[Sequence[float]]) -> Sequence[float]:
        if contact_radii is None:
            return (self.base_radius,) * 3
        radii = tuple(float(v) for v in contact_radii)
        if len(radii) != 3:
            raise ValueError(f'contact_radii: expected 3 values, got {len(radii)}')
        return radii

    def contact_radii(self, axle_angles: Sequence[float]) -> np.ndarray:
        """
        Return the effective contact distances (L +/- e) of the three axles, m.

        Axle angle beta in [0, pi/2) mod pi touches with the outer sphere (L + e), in
        [pi/2, pi) mod pi with the inner one (L - e): the contact switches every quarter turn.

        :param axle_angles: axle rotation angles (beta_1, beta_2, beta_3), rad
        """
        angles = np.asarray(axle_angles, dtype=float)
        if angles.shape != (3,):
            raise ValueError(f'axle_angles: expected 3 values, got shape {angles.shape}')
        quarter = np.floor(angles / (0.5 * math.pi)).astype(int) % 2
        return self.base_radius + self.contact_offset * np.where(quarter == 0, 1.0, -1.0)

    def wheel_speeds(self, theta: float, xi_dot: Sequence[float],
                     contact_radii: Optional[Sequence[float]] = None) -> np.ndarray:
        """
        Return the axle angular speeds omega = J(theta) xi_dot / r, rad/s, shape (3,).

        :param xi_dot: platform velocity (x_dot, y_dot, theta_dot) in the world, m/s and rad/s
        """
        # r omega_i = -sin(theta + alpha_i) x_dot + cos(theta + alpha_i) y_dot + L_i theta_dot,
        # in plain floats (a 3x3 numpy product cost more than the arithmetic)
        vx, vy, vth = np.asarray(xi_dot, dtype=float).tolist()
        r = self.wheel_radius
        return np.array([(-math.sin(theta + alpha) * vx + math.cos(theta + alpha) * vy
                          + radius * vth) / r
                         for alpha, radius in zip(AXLE_ANGLES, self._radii(contact_radii))])

    def platform_velocity(self, theta: float, omega: Sequence[float],
                          contact_radii: Optional[Sequence[float]] = None) -> np.ndarray:
        """Return the platform velocity xi_dot = r J^-1(theta) omega in the world, shape (3,)."""
        omega = np.asarray(omega, dtype=float)
        jac = self.jacobian(theta, contact_radii)
        if contact_radii is None:
            # J^-1 = (J^T J)^-1 J^T with the constant diagonal J^T J
            return self.wheel_radius * (jac.T @ omega) / np.diag(self._jtj)
        return self.wheel_radius * np.linalg.solve(jac, omega)

    # ------------------------------------------------------------------------------- dynamics
    def mass_matrix(self, xi: Optional[Sequence[float]] = None) -> np.ndarray:
        """Return the constant platform inertia M_p (wheel inertias included), shape (3, 3)."""
        return self._m.copy()

    def friction_matrix(self, theta: float = 0.0,
                        contact_radii: Optional[Sequence[float]] = None) -> np.ndarray:
        """
        Return D = (b / r^2) J^T J, the axle friction mapped to xi_dot, shape (3, 3).

        Constant (independent of ``theta``) unless switched ``contact_radii`` are given.
        """
        if contact_radii is None:
            return self._d.copy()
        jac = self.jacobian(theta, contact_radii)
        return self.wheel_friction / self.wheel_radius ** 2 * (jac.T @ jac)

    def input_matrix(self, theta: float,
                     contact_radii: Optional[Sequence[float]] = None) -> np.ndarray:
        """Return B = J^T(theta) / r mapping axle torques to generalized forces, shape (3, 3)."""
        return self.jacobian(theta, contact_radii).T / self.wheel_radius

    def forward_dynamics(self, xi: Sequence[float], xi_dot: Sequence[float],
                         tau: Sequence[float], f_ext: Optional[Sequence[float]] = None,
                         contact_radii: Optional[Sequence[float]] = None) -> np.ndarray:
        """
        Return the platform acceleration xi_ddot, shape (3,).

        :param xi: posture (x, y, theta), m and rad
        :param xi_dot: velocity (x_dot, y_dot, theta_dot) in the world
        :param tau: axle torques, N m, shape (3,)
        :param f_ext: optional generalized external force (F_x, F_y, M_z) in the world
        :param contact_radii: effective contact distances (see :meth:`contact_radii`)
        """
        theta = float(xi[2])
        xi_dot = np.asarray(xi_dot, dtype=float)
        tau = np.asarray(tau, dtype=float)
        if contact_radii is None:
            jac = self.jacobian(theta)
            rhs = jac.T @ tau / self.wheel_radius - self._d_diag * xi_dot
        else:
            jac = self.jacobian(theta, contact_radii)
            r = self.wheel_radius
            rhs = jac.T @ tau / r - self.wheel_friction / r ** 2 * (jac.T @ (jac @ xi_dot))
        if f_ext is not None:
            rhs = rhs + np.asarray(f_ext, dtype=float)
        return rhs / self._m_diag

    def inverse_dynamics(self, xi: Sequence[float], xi_dot: Sequence[float],
                         xi_ddot: Sequence[float], f_ext: Optional[Sequence[float]] = None,
                         contact_radii: Optional[Sequence[float]] = None) -> np.ndarray:
        """Return the axle torques tau = r J^-T (M_p xi_ddot + D xi_dot - f_ext), N m."""
        theta = float(xi[2])
        xi_dot = np.asarray(xi_dot, dtype=float)
        jac = self.jacobian(theta, contact_radii)
        r = self.wheel_radius
        generalized = self._m_diag * np.asarray(xi_ddot, dtype=float)
        generalized = generalized + self.wheel_friction / r ** 2 * (jac.T @ (jac @ xi_dot))
        if f_ext is not None:
            generalized = generalized - np.asarray(f_ext, dtype=float)
        return r * np.linalg.solve(jac.T, generalized)

    def kinetic_energy(self, xi: Sequence[float], xi_dot: Sequence[float]) -> float:
        """Return 1/2 xi_dot^T M_p xi_dot (platform and axles), J."""
        xi_dot = np.asarray(xi_dot, dtype=float)
        return 0.5 * float(xi_dot @ (self._m_diag * xi_dot))

    @classmethod
    def from_params(cls, base_params) -> 'OmniBase':
        """Build a platform from :class:`omni_mm.models.params.BaseParams`."""
        return cls(base_params.wheel_radius_m, base_params.base_radius_m, base_params.mass_kg,
                   base_params.yaw_inertia_kgm2, base_params.wheel_inertia_kgm2,
                   base_params.wheel_friction_nms, base_params.contact_offset_m)
