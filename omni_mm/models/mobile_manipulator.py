# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
r"""
The omnidirectional mobile manipulator: ROMNI carrying a planar 2- or 3-link arm.

Generalized coordinates :math:`q = (x, y, \vartheta, q_1, \dots, q_n)` (world position and yaw
of the platform, arm joint angles); the arm's first joint sits at distance :math:`a` along the
platform's x axis. End effector in the world (THESIS §1.3):

.. math::

    p_E = (x, y) + a\,u(\vartheta) + \sum_i l_i\,u(\vartheta + q_1 + \dots + q_i),
    \qquad u(\phi) = (\cos\phi, \sin\phi),

and, for three links, :math:`\phi_E = \vartheta + q_1 + q_2 + q_3`. Dynamics

.. math::

    M(q)\ddot q + n(q, \dot q) + D\dot q = B(\vartheta)\,\tau + f_{ext},
    \qquad B = \mathrm{blockdiag}(J^T(\vartheta)/r, I_n),

with :math:`\tau` = (3 axle torques, n joint torques), :math:`D = \mathrm{blockdiag}
((b/r^2) J^T J, F_v)` and :math:`M` from the kinetic energy of the platform (mass, yaw inertia,
axle inertias) and of the links. The closed form is that of a planar chain whose link 0 is the
platform mount (length :math:`a`, massless, inertia :math:`I_p + 3 I_w L^2/r^2`) on a translating
base of mass :math:`m + 3 I_w/(2r^2) + \sum m_i`; see :mod:`omni_mm.models.planar_chain`.

The model is linear in grouped parameters (THESIS §2.5): :math:`B\tau = Y(q,\dot q,\ddot q)\,P_e`
(see :meth:`MobileManipulator.regressor`).

Why one long file: the class holds each closed form twice, for one robot (plain floats, the
fast path of a control tick) and for a batch of robots (``*_batch``, (N, n) arrays, the
simulator's step), and keeps every batched form next to the scalar one it must equal
(``test/test_models_mobile_manipulator.py`` compares them).
"""

from itertools import accumulate
import math
import operator
from typing import List, Optional, Sequence, Tuple

import numpy as np

from omni_mm.models.arm import PlanarArm
from omni_mm.models.omni_base import AXLE_ANGLES, OmniBase
from omni_mm.models.planar_chain import chain_constants, cumulative_map


class MobileManipulator:
    """
    Whole-body kinematics and dynamics of one omnidirectional mobile manipulator.

    :param base: the platform model
    :param arm: the arm model (2 or 3 links)
    :param arm_offset: distance a of the arm's first joint from the platform centre along the
        platform x axis, m
    """

    def __init__(self, base: OmniBase, arm: PlanarArm, arm_offset: float) -> None:
        arm_offset = float(arm_offset)
        if not math.isfinite(arm_offset) or arm_offset < 0.0:
            raise ValueError(f'arm_offset: must be non-negative and finite, got {arm_offset!r}')
        self.base = base
        self.arm = arm
        self.arm_offset = arm_offset
        self.n_arm = arm.n
        self.n_dof = 3 + arm.n
        self.n_task = 3 if arm.n == 3 else 2
        r = base.wheel_radius
        # chain: link 0 = platform mount (massless, length a), then the arm links
        self._lengths = (arm_offset,) + arm.lengths
        self._k, self._g = chain_constants(self._lengths, (0.0,) + arm.masses,
                                           (0.0,) + arm.com)
        self._inertia = (base.yaw_inertia + 3.0 * base.wheel_inertia * base.base_radius ** 2
                         / r ** 2,) + arm.inertias
        self._m_trans = base.mass + 1.5 * base.wheel_inertia / r ** 2 + sum(arm.masses)
        self._t = cumulative_map(2, arm.n + 1)
        self._tt = self._t.T.copy()
        self._d = np.zeros((self.n_dof, self.n_dof))
        self._d[:3, :3] = base.friction_matrix()
        self._d[3:, 3:] = np.diag(arm.joint_friction)
        self._d_diag = np.diag(self._d).copy()
        # plain-float copies for the scalar fast path of forward_dynamics
        self._k_list = [float(v) for v in self._k]
        self._g_list = [[float(v) for v in row] for row in self._g]
        self._d_list = [float(v) for v in self._d_diag]
        self._axle_cs = [(math.cos(a), math.sin(a)) for a in AXLE_ANGLES]
        # Schur complement of the translation block of M_s, S = G - K^T K / m, as constants:
        # S_jj = G_jj + I_j - K_j^2 / m and S_ji = (G_ji - K_j K_i / m) cos(phi_j - phi_i)
        m_t = self._m_trans
        na = arm.n + 1
        self._inv_m = 1.0 / m_t
        self._schur_diag = [self._g_list[j][j] + float(self._inertia[j])
                            - self._k_list[j] ** 2 / m_t for j in range(na)]
        # angle pairs j < i in the row-major order of the upper triangle of S:
        # (j, i, G_ji - K_j K_i / m, G_ji, G_ij)
        self._pairs = [(j, i, self._g_list[j][i] - self._k_list[j] * self._k_list[i] / m_t,
                        self._g_list[j][i], self._g_list[i][j])
                       for j in range(na) for i in range(j + 1, na)]
        self._spd_solve = _spd_solve_3 if na == 3 else _spd_solve_4

    @classmethod
    def from_params(cls, robot_params) -> 'MobileManipulator':
        """Build the model from :class:`omni_mm.models.params.RobotParams`."""
        return cls(OmniBase.from_params(robot_params.base),
                   PlanarArm.from_params(robot_params.arm), robot_params.arm_offset_m)

    def _vec(self, v: Sequence[float], name: str, size: Optional[int] = None) -> np.ndarray:
        v = np.asarray(v, dtype=float)
        size = self.n_dof if size is None else size
        if v.shape != (size,):
            raise ValueError(f'{name}: expected shape ({size},), got {v.shape}')
        return v

    def _angles(self, q: np.ndarray) -> np.ndarray:
        """Return the absolute angles (theta, theta+q1, ...), shape (n+1,)."""
        return np.cumsum(q[2:])

    # ----------------------------------------------------------------------------- kinematics
    def end_effector(self, q: Sequence[float]) -> np.ndarray:
        """Return the end effector in the world: (x_E, y_E), plus phi_E for a 3-link arm."""
        q = self._vec(q, 'q')
        x, y = float(q[0]), float(q[1])
        phi = 0.0
        for length, qi in zip(self._lengths, q[2:]):
            phi += qi
            x += length * math.cos(phi)
            y += length * math.sin(phi)
        if self.n_task == 3:
            return np.array([x, y, phi])
        return np.array([x, y])

    def arm_base(self, q: Sequence[float]) -> np.ndarray:
        """Return the world position of the arm's first joint, m, shape (2,)."""
        q = self._vec(q, 'q')
        return np.array([q[0] + self.arm_offset * math.cos(q[2]),
                         q[1] + self.arm_offset * math.sin(q[2])])

    def jacobian(self, q: Sequence[float]) -> np.ndarray:
        """Return the whole-body Jacobian d p_E / dq, shape (2, 3+n) or (3, 3+n) for 3 links."""
        q = self._vec(q, 'q')
        phi = self._angles(q)
        js = np.zeros((self.n_task, self.n_dof))
        js[0, 0] = js[1, 1] = 1.0
        for j, length in enumerate(self._lengths):
            js[0, 2 + j] = -length * math.sin(phi[j])
            js[1, 2 + j] = length * math.cos(phi[j])
        if self.n_task == 3:
            js[2, -1] = 1.0
        return js @ self._t

    def jacobian_dot(self, q: Sequence[float], qd: Sequence[float]) -> np.ndarray:
        """Return dJ/dt along qd, so that p_E_ddot = J qdd + J_dot qd; same shape as J."""
        q = self._vec(q, 'q')
        qd = self._vec(qd, 'qd')
        phi = self._angles(q)
        phid = self._angles(qd)
        jds = np.zeros((self.n_task, self.n_dof))
        for j, length in enumerate(self._lengths):
            jds[0, 2 + j] = -length * math.cos(phi[j]) * phid[j]
            jds[1, 2 + j] = -length * math.sin(phi[j]) * phid[j]
        return jds @ self._t

    def ee_force_to_generalized(self, q: Sequence[float],
                                f_world: Sequence[float]) -> np.ndarray:
        """
        Return J^T f: the generalized force of a force (and moment) at the end effector.

        :param f_world: (F_x, F_y) in N in the world; for a 3-link arm (F_x, F_y, M_z) or just
            (F_x, F_y)
        """
        f = np.asarray(f_world, dtype=float)
        jac = self.jacobian(q)
        if f.shape == (2,):
            return jac[:2].T @ f
        if f.shape == (jac.shape[0],):
            return jac.T @ f
        raise ValueError(f'f_world: expected shape (2,) or ({jac.shape[0]},), got {f.shape}')

    # ------------------------------------------------------------------------------- dynamics
    def _mass_matrix_s(self, phi: np.ndarray) -> np.ndarray:
        """Return the inertia matrix in absolute coordinates (x, y, phi_0..phi_n)."""
        m = self.n_dof
        ms = np.empty((m, m))
        ms[0, 0] = ms[1, 1] = self._m_trans
        ms[0, 1] = ms[1, 0] = 0.0
        k, g, inertia = self._k, self._g, self._inertia
        na = len(phi)
        cos_phi = [math.cos(p) for p in phi]
        sin_phi = [math.sin(p) for p in phi]
        for j in range(na):
            ms[0, 2 + j] = ms[2 + j, 0] = -k[j] * sin_phi[j]
            ms[1, 2 + j] = ms[2 + j, 1] = k[j] * cos_phi[j]
            ms[2 + j, 2 + j] = g[j, j] + inertia[j]
            for i in range(j + 1, na):
                # cos(phi_j - phi_i) from the cached sines and cosines
                c = cos_phi[j] * cos_phi[i] + sin_phi[j] * sin_phi[i]
                ms[2 + j, 2 + i] = ms[2 + i, 2 + j] = g[j, i] * c
        return ms

    def _nonlinear_s(self, phi: np.ndarray, phid: np.ndarray) -> np.ndarray:
        """Return the velocity terms in absolute coordinates."""
        k, g = self._k, self._g
        na = len(phi)
        ns = np.zeros(self.n_dof)
        cos_phi = [math.cos(p) for p in phi]
        sin_phi = [math.sin(p) for p in phi]
        sq = [w * w for w in phid]
        fx = fy = 0.0
        for j in range(na):
            fx -= k[j] * sq[j] * cos_phi[j]
            fy -= k[j] * sq[j] * sin_phi[j]
            acc = 0.0
            for i in range(na):
                if i != j:
                    s = sin_phi[j] * cos_phi[i] - cos_phi[j] * sin_phi[i]
                    acc += g[j, i] * s * sq[i]
            ns[2 + j] = acc
        ns[0] = fx
        ns[1] = fy
        return ns

    def mass_matrix(self, q: Sequence[float]) -> np.ndarray:
        """Return the whole-body inertia matrix M(q), shape (3+n, 3+n), symmetric positive."""
        q = self._vec(q, 'q')
        return self._tt @ self._mass_matrix_s(self._angles(q)) @ self._t

    def nonlinear_terms(self, q: Sequence[float], qd: Sequence[float]) -> np.ndarray:
        """
        Return the Coriolis/centrifugal generalized forces n(q, qd), shape (3+n,).

        Friction is not included (see :meth:`friction_matrix`).
        """
        q = self._vec(q, 'q')
        qd = self._vec(qd, 'qd')
        return self._tt @ self._nonlinear_s(self._angles(q), self._angles(qd))

    def coriolis_matrix(self, q: Sequence[float], qd: Sequence[float]) -> np.ndarray:
        """Return C(q, qd) in Christoffel form: C qd = n(q, qd), M_dot - 2C skew-symmetric."""
        q = self._vec(q, 'q')
        qd = self._vec(qd, 'qd')
        phi = self._angles(q)
        phid = self._angles(qd)
        k, g = self._k, self._g
        na = len(phi)
        cs = np.zeros((self.n_dof, self.n_dof))
        for j in range(na):
            cs[0, 2 + j] = -k[j] * phid[j] * math.cos(phi[j])
            cs[1, 2 + j] = -k[j] * phid[j] * math.sin(phi[j])
            for i in range(na):
                if i != j:
                    cs[2 + j, 2 + i] = g[j, i] * math.sin(phi[j] - phi[i]) * phid[i]
        return self._tt @ cs @ self._t

    def friction_matrix(self, q: Optional[Sequence[float]] = None,
                        contact_radii: Optional[Sequence[float]] = None) -> np.ndarray:
        """
        Return the damping D = blockdiag((b/r^2) J^T J, F_v), shape (3+n, 3+n).

        Constant for the nominal platform; with switched ``contact_radii`` the platform block
        depends on the yaw, taken from ``q``.
        """
        if contact_radii is None:
            return self._d.copy()
        d = self._d.copy()
        d[:3, :3] = self.base.friction_matrix(float(self._vec(q, 'q')[2]), contact_radii)
        return d

    damping_matrix = friction_matrix

    def input_matrix(self, q: Sequence[float],
                     contact_radii: Optional[Sequence[float]] = None) -> np.ndarray:
        """Return B(theta) = blockdiag(J^T(theta)/r, I_n), shape (3+n, 3+n)."""
        q = self._vec(q, 'q')
        b = np.eye(self.n_dof)
        b[:3, :3] = self.base.input_matrix(float(q[2]), contact_radii)
        return b

    def _platform_forces(self, c_th: float, s_th: float, tl: Sequence[float],
                         vl: Sequence[float],
                         contact_radii: Optional[Sequence[float]]) -> Tuple[float, ...]:
        """Return B tau - D qd of the platform (x, y, theta) in scalar math."""
        radii = (self.base.base_radius,) * 3 if contact_radii is None else \
            self.base._radii(contact_radii)
        gx = gy = gth = 0.0
        fx = fy = fth = 0.0
        vx, vy, vth = vl[0], vl[1], vl[2]
        for (ca, sa), radius, t in zip(self._axle_cs, radii, tl[:3]):
            # row i of J(theta): (-sin(theta + alpha_i), cos(theta + alpha_i), L_i)
            sn = s_th * ca + c_th * sa
            cn = c_th * ca - s_th * sa
            gx -= sn * t
            gy += cn * t
            gth += radius * t
            if contact_radii is not None:
                w = -sn * vx + cn * vy + radius * vth
                fx -= sn * w
                fy += cn * w
                fth += radius * w
        inv_r = 1.0 / self.base.wheel_radius
        if contact_radii is None:
            d = self._d_list
            return (gx * inv_r - d[0] * vx, gy * inv_r - d[1] * vy, gth * inv_r - d[2] * vth)
        b = self.base.wheel_friction * inv_r * inv_r
        return (gx * inv_r - b * fx, gy * inv_r - b * fy, gth * inv_r - b * fth)

    def forward_dynamics(self, q: Sequence[float], qd: Sequence[float], tau: Sequence[float],
                         f_ext: Optional[Sequence[float]] = None,
                         contact_radii: Optional[Sequence[float]] = None) -> np.ndarray:
        """
        Return qdd = M^-1 (B tau + f_ext - n - D qd), shape (3+n,).

        Scalar closed form (the simulator calls it at every integration stage, 40 times per
        robot and world step): with M = T^T M_s T, solve M_s s_dd = T^-T (B tau + f_ext - D qd)
        - n_s in the absolute coordinates s = (x, y, phi_0..phi_n) by the Schur complement of
        the translation block, S = G - K^T K / m (SPD, (n+1) x (n+1)), eliminated in plain
        floats; then qdd = T^-1 s_dd (T^-T and T^-1 are differences over the angles). Building
        the 5x5 or 6x6 matrices in numpy and calling ``numpy.linalg.solve`` cost more than all
        the arithmetic. The tests check it against ``solve(mass_matrix(q), ...)``.

        :param q: configuration (x, y, theta, q1..qn), m and rad
        :param qd: its time derivative (world-frame platform velocity, joint rates)
        :param tau: (3 axle torques, n joint torques), N m
        :param f_ext: optional generalized external force, shape (3+n,) (see
            :meth:`ee_force_to_generalized`)
        :param contact_radii: optional switched axle contact distances
            (:meth:`OmniBase.contact_radii`)
        """
        size = self.n_dof
        ql = self._vec(q, 'q').tolist()
        vl = self._vec(qd, 'qd').tolist()
        tl = self._vec(tau, 'tau').tolist()
        k = self._k_list
        na = size - 2
        # absolute angles and rates: running sums
        phid = list(accumulate(vl[2:]))
        cos_phi = list(map(math.cos, accumulate(ql[2:])))
        sin_phi = list(map(math.sin, accumulate(ql[2:])))
        sq = list(map(operator.mul, phid, phid))
        # generalized forces B tau - D qd (+ f_ext)
        rx, ry, r_th = self._platform_forces(cos_phi[0], sin_phi[0], tl, vl, contact_radii)
        d = self._d_list
        rhs = [r_th] + [tl[j] - d[j] * vl[j] for j in range(3, size)]
        if f_ext is not None:
            fl = self._vec(f_ext, 'f_ext').tolist()
            rx += fl[0]
            ry += fl[1]
            rhs = list(map(operator.add, rhs, fl[2:]))
        # to absolute coordinates (T^-T: differences over the angles), minus the velocity terms
        # n_s; the angle pairs give both n_s and the off-diagonal of S = G - K^T K / m
        ra = list(map(operator.sub, rhs, rhs[1:])) + [rhs[-1]]
        off = []
        for j, i, s0, gji, gij in self._pairs:
            cj, sj, ci, si = cos_phi[j], sin_phi[j], cos_phi[i], sin_phi[i]
            off.append(s0 * (cj * ci + sj * si))        # cos(phi_j - phi_i)
            s_ji = sj * ci - cj * si                    # sin(phi_j - phi_i)
            ra[j] -= gji * s_ji * sq[i]
            ra[i] += gij * s_ji * sq[j]
        kc = list(map(operator.mul, k, cos_phi))
        ks = list(map(operator.mul, k, sin_phi))
        for j in range(na):
            rx += kc[j] * sq[j]
            ry += ks[j] * sq[j]
        # M_s = [[m I, K], [K^T, G]] with K = [-k_j sin phi_j; k_j cos phi_j]: eliminate the
        # translation, S a = ra - K^T r_p / m, then p_dd = (r_p - K a) / m
        inv_m = self._inv_m
        px, py = rx * inv_m, ry * inv_m
        acc = self._spd_solve(self._schur_diag, off,
                              [ra[j] + ks[j] * px - kc[j] * py for j in range(na)])
        for j in range(na):
            rx += ks[j] * acc[j]
            ry -= kc[j] * acc[j]
        # qdd = T^-1 s_dd: differences over the angles
        return np.array([rx * inv_m, ry * inv_m, acc[0]]
                        + list(map(operator.sub, acc[1:], acc)))

    def inverse_dynamics(self, q: Sequence[float], qd: Sequence[float], qdd: Sequence[float],
                         f_ext: Optional[Sequence[float]] = None,
                         contact_radii: Optional[Sequence[float]] = None) -> np.ndarray:
        """
        Return tau = B^-1 (M qdd + n + D qd - f_ext): (3 axle torques, n joint torques).

        Scalar closed form (the simulator's servo calls it at every sub-step; the matrix form,
        5x5 products and a 5x5 ``numpy.linalg.solve``, cost 4-5x more): M qdd + n as
        T^T (M_s T qdd + n_s), and B^-1 of the platform block as r J^-T = r J (J^T J)^-1 with
        the constant J^T J = diag(3/2, 3/2, 3 L^2) (a 3x3 solve with ``contact_radii``). The
        tests check it against the matrix form.
        """
        size = self.n_dof
        ql = self._vec(q, 'q').tolist()
        vl = self._vec(qd, 'qd').tolist()
        al = self._vec(qdd, 'qdd').tolist()
        k, g, inertia = self._k_list, self._g_list, self._inertia
        na = size - 2
        phi = [ql[2]] * na
        phid = [vl[2]] * na
        phidd = [al[2]] * na
        for j in range(1, na):
            phi[j] = phi[j - 1] + ql[2 + j]
            phid[j] = phid[j - 1] + vl[2 + j]
            phidd[j] = phidd[j - 1] + al[2 + j]
        cos_phi = [math.cos(p) for p in phi]
        sin_phi = [math.sin(p) for p in phi]
        sq = [w * w for w in phid]
        ax, ay = al[0], al[1]
        # M_s s_dd + n_s in absolute coordinates
        gx = self._m_trans * ax
        gy = self._m_trans * ay
        gen = [0.0] * size
        for j in range(na):
            cj, sj = cos_phi[j], sin_phi[j]
            kj = k[j]
            gx -= kj * (sj * phidd[j] + cj * sq[j])
            gy += kj * (cj * phidd[j] - sj * sq[j])
            acc = kj * (cj * ay - sj * ax) + (g[j][j] + inertia[j]) * phidd[j]
            row = g[j]
            for i in range(na):
                if i != j:
                    ci, si = cos_phi[i], sin_phi[i]
                    acc += row[i] * ((cj * ci + sj * si) * phidd[i] + (sj * ci - cj * si) * sq[i])
            gen[2 + j] = acc
        gen[0], gen[1] = gx, gy
        # T^T: suffix sums over the angle block; then friction and the external force
        for j in range(size - 2, 1, -1):
            gen[j] += gen[j + 1]
        if contact_radii is None:
            d = self._d_list
            gen = [gj + d[j] * vl[j] for j, gj in enumerate(gen)]
        else:
            # -D qd of the platform with the effective Jacobian (no torque)
            fr = self._platform_forces(cos_phi[0], sin_phi[0], (0.0,) * 3, vl, contact_radii)
            gen = [gen[0] - fr[0], gen[1] - fr[1], gen[2] - fr[2]] + \
                [gen[j] + self._d_list[j] * vl[j] for j in range(3, size)]
        if f_ext is not None:
            fl = self._vec(f_ext, 'f_ext').tolist()
            gen = [a - b for a, b in zip(gen, fl)]
        r = self.base.wheel_radius
        if contact_radii is None:
            # r J^-T = r J diag(1/1.5, 1/1.5, 1/(3 L^2)); J's third column is L
            c_th, s_th = cos_phi[0], sin_phi[0]
            bx, by = gen[0] / 1.5, gen[1] / 1.5
            bth = gen[2] / (3.0 * self.base.base_radius)
            tau = [r * (-(s_th * ca + c_th * sa) * bx + (c_th * ca - s_th * sa) * by + bth)
                   for ca, sa in self._axle_cs]
        else:
            jac = self.base.jacobian(ql[2], contact_radii)
            tau = (r * np.linalg.solve(jac.T, np.array(gen[:3]))).tolist()
        return np.array(tau + gen[3:])

    # ------------------------------------------------------------------- batched evaluation
    def _batch(self, v, name: str) -> np.ndarray:
        v = np.asarray(v, dtype=float)
        if v.ndim != 2 or v.shape[1] != self.n_dof:
            raise ValueError(f'{name}: expected shape (N, {self.n_dof}), got {v.shape}')
        return v

    def _batch_constants(self):
        """Return (and cache) the constant arrays of the batched closed forms."""
        cached = getattr(self, '_bc', None)
        if cached is None:
            na = self.n_arm + 1
            g = np.array(self._g, dtype=float)
            g_off = g * (1.0 - np.eye(na))
            k = np.array(self._k_list)
            s_off = (g - np.outer(k, k) / self._m_trans) * (1.0 - np.eye(na))
            r = self.base.wheel_radius
            big_l = self.base.base_radius
            axle = np.array(self._axle_cs)                       # (3, 2): cos, sin alpha_i
            cached = self._bc = {
                'k': k, 'g_off_t': g_off.T.copy(), 's_off': s_off,
                's_diag': np.diag(self._schur_diag),
                'h_diag': np.diag(g) + np.array(self._inertia, dtype=float),
                'lengths': np.array(self._lengths, dtype=float),
                # axle torques -> (sum cos a_i t_i, sum sin a_i t_i, L sum t_i) / r
                'w_axle': np.column_stack([axle[:, 0], axle[:, 1], np.full(3, big_l)]) / r,
                'ca': axle[:, 0] * r, 'sa': axle[:, 1] * r, 'r': r,
                'inv_3l': 1.0 / (3.0 * big_l), 'big_l_r': big_l / r,
                'ca_r': axle[:, 0] / r, 'sa_r': axle[:, 1] / r,
                'd': np.array(self._d_list)}
        return cached

    def end_effector_batch(self, q) -> np.ndarray:
        """Return :meth:`end_effector` of N configurations (N, 3+n): shape (N, 2), or (N, 3)."""
        q = self._batch(q, 'q')
        bc = self._batch_constants()
        phi = np.cumsum(q[:, 2:], axis=1)
        x = q[:, 0] + np.cos(phi) @ bc['lengths']
        y = q[:, 1] + np.sin(phi) @ bc['lengths']
        if self.n_task == 3:
            return np.column_stack([x, y, phi[:, -1]])
        return np.column_stack([x, y])

    def ee_velocity_batch(self, q, qd) -> np.ndarray:
        """Return the end-effector translation velocity J[:2] qd of N states, shape (N, 2)."""
        q = self._batch(q, 'q')
        qd = self._batch(qd, 'qd')
        lengths = self._batch_constants()['lengths']
        phi = np.cumsum(q[:, 2:], axis=1)
        lw = lengths * np.cumsum(qd[:, 2:], axis=1)
        return np.column_stack([qd[:, 0] - (np.sin(phi) * lw).sum(axis=1),
                                qd[:, 1] + (np.cos(phi) * lw).sum(axis=1)])

    def ee_force_to_generalized_batch(self, q, f_world) -> np.ndarray:
        """Return J[:2]^T F of N configurations and end-effector forces (N, 2), shape (N, 3+n)."""
        q = self._batch(q, 'q')
        f = np.asarray(f_world, dtype=float)
        if f.shape != (len(q), 2):
            raise ValueError(f'f_world: expected shape ({len(q)}, 2), got {f.shape}')
        lengths = self._batch_constants()['lengths']
        phi = np.cumsum(q[:, 2:], axis=1)
        # Js^T F in absolute coordinates, then T^T: suffix sums over the angles
        ang = lengths * (np.cos(phi) * f[:, 1:2] - np.sin(phi) * f[:, 0:1])
        out = np.empty((len(q), self.n_dof))
        out[:, :2] = f
        out[:, 2:] = np.cumsum(ang[:, ::-1], axis=1)[:, ::-1]
        return out

    def wheel_speeds_batch(self, q, qd) -> np.ndarray:
        """Return the axle speeds of N nominal platforms (``OmniBase.wheel_speeds``), (N, 3)."""
        bc = self._batch_constants()
        c, s = np.cos(q[:, 2:3]), np.sin(q[:, 2:3])
        # r omega_i = -sin(th + a_i) vx + cos(th + a_i) vy + L wz
        u = -s * qd[:, 0:1] + c * qd[:, 1:2]          # cos a_i coefficient
        v = -c * qd[:, 0:1] - s * qd[:, 1:2]          # sin a_i coefficient
        return u * bc['ca_r'] + v * bc['sa_r'] + bc['big_l_r'] * qd[:, 2:3]

    def forward_dynamics_batch(self, q, qd, tau, f_ext=None) -> np.ndarray:
        """
        Return :meth:`forward_dynamics` of N states at once (nominal platform), shape (N, 3+n).

        The same closed form over arrays: the Schur complement S = G - K^T K / m of every
        robot, (N, n+1, n+1), solved by ``numpy.linalg.solve`` in one call; the translation
        and the differences over the angles as in the scalar code. The tests check it against
        :meth:`forward_dynamics` row by row.

        :param q: configurations, shape (N, 3+n)
        :param qd: velocities, shape (N, 3+n)
        :param tau: torques (3 axles, n joints), shape (N, 3+n)
        :param f_ext: optional generalized external forces, shape (N, 3+n)
        """
        q = self._batch(q, 'q')
        qd = self._batch(qd, 'qd')
        tau = self._batch(tau, 'tau')
        bc = self._batch_constants()
        k = bc['k']
        phi = np.cumsum(q[:, 2:], axis=1)
        phid = np.cumsum(qd[:, 2:], axis=1)
        c, s = np.cos(phi), np.sin(phi)
        sq = phid * phid
        d = bc['d']
        # B tau - D qd (+ f_ext)
        w = tau[:, :3] @ bc['w_axle']
        c_th, s_th = c[:, 0], s[:, 0]
        rx = -(s_th * w[:, 0] + c_th * w[:, 1]) - d[0] * qd[:, 0]
        ry = c_th * w[:, 0] - s_th * w[:, 1] - d[1] * qd[:, 1]
        rhs = np.empty_like(phi)
        rhs[:, 0] = w[:, 2] - d[2] * qd[:, 2]
        rhs[:, 1:] = tau[:, 3:] - d[3:] * qd[:, 3:]
        if f_ext is not None:
            f_ext = self._batch(f_ext, 'f_ext')
            rx = rx + f_ext[:, 0]
            ry = ry + f_ext[:, 1]
            rhs += f_ext[:, 2:]
        # T^-T (differences over the angles), minus the velocity terms n_s
        ra = rhs
        ra[:, :-1] -= rhs[:, 1:].copy()
        # sum_i G_ji sin(phi_j - phi_i) sq_i = s_j (G (c sq))_j - c_j (G (s sq))_j
        g_t = bc['g_off_t']
        ra -= s * ((c * sq) @ g_t) - c * ((s * sq) @ g_t)
        cos_d = c[:, :, None] * c[:, None, :] + s[:, :, None] * s[:, None, :]
        kc, ks = k * c, k * s
        rx = rx + (kc * sq).sum(axis=1)
        ry = ry + (ks * sq).sum(axis=1)
        inv_m = self._inv_m
        schur = cos_d * bc['s_off'] + bc['s_diag']
        b = ra + ks * (rx * inv_m)[:, None] - kc * (ry * inv_m)[:, None]
        acc = np.linalg.solve(schur, b[:, :, None])[:, :, 0]
        rx = rx + (ks * acc).sum(axis=1)
        ry = ry - (kc * acc).sum(axis=1)
        out = np.empty_like(q)
        out[:, 0] = rx * inv_m
        out[:, 1] = ry * inv_m
        out[:, 2] = acc[:, 0]
        out[:, 3:] = acc[:, 1:] - acc[:, :-1]
        return out

    def inverse_dynamics_batch(self, q, qd, qdd) -> np.ndarray:
        """
        Return :meth:`inverse_dynamics` of N states at once (nominal platform), shape (N, 3+n).

        The scalar closed form over arrays (M_s T qdd + n_s, T^T as suffix sums, B^-1 of the
        platform as r J (J^T J)^-1); the tests check it against the scalar code row by row.
        """
        q = self._batch(q, 'q')
        qd = self._batch(qd, 'qd')
        qdd = self._batch(qdd, 'qdd')
        bc = self._batch_constants()
        k = bc['k']
        phi = np.cumsum(q[:, 2:], axis=1)
        phid = np.cumsum(qd[:, 2:], axis=1)
        phidd = np.cumsum(qdd[:, 2:], axis=1)
        c, s = np.cos(phi), np.sin(phi)
        sq = phid * phid
        ax, ay = qdd[:, 0], qdd[:, 1]
        kc, ks = k * c, k * s
        m_t = self._m_trans
        gx = m_t * ax - (ks * phidd + kc * sq).sum(axis=1)
        gy = m_t * ay + (kc * phidd - ks * sq).sum(axis=1)
        # sum_i G_ji (cos(phi_j - phi_i) phidd_i + sin(phi_j - phi_i) sq_i), expanded
        g_t = bc['g_off_t']
        gen_a = (kc * ay[:, None] - ks * ax[:, None] + bc['h_diag'] * phidd
                 + c * ((c * phidd - s * sq) @ g_t) + s * ((s * phidd + c * sq) @ g_t))
        # T^T: suffix sums over the angle block; friction
        gen_a = np.cumsum(gen_a[:, ::-1], axis=1)[:, ::-1]
        d = bc['d']
        gx = gx + d[0] * qd[:, 0]
        gy = gy + d[1] * qd[:, 1]
        out = np.empty_like(q)
        out[:, 3:] = gen_a[:, 1:] + d[3:] * qd[:, 3:]
        g_th = gen_a[:, 0] + d[2] * qd[:, 2]
        # r J^-T = r J diag(1/1.5, 1/1.5, 1/(3 L^2)); J's third column is L
        c_th, s_th = c[:, 0], s[:, 0]
        bx, by = gx / 1.5, gy / 1.5
        bth = g_th * bc['inv_3l']
        u = -s_th * bx + c_th * by               # coefficient of cos alpha_i
        v = -c_th * bx - s_th * by               # coefficient of sin alpha_i
        out[:, :3] = u[:, None] * bc['ca'] + v[:, None] * bc['sa'] + (bc['r'] * bth)[:, None]
        return out

    def kinetic_energy(self, q: Sequence[float], qd: Sequence[float]) -> float:
        """Return T = 1/2 qd^T M(q) qd (platform, axles and links), J."""
        qd = self._vec(qd, 'qd')
        return 0.5 * float(qd @ self.mass_matrix(q) @ qd)

    # ------------------------------------------------------------------------ identification
    def grouped_parameter_names(self) -> Tuple[Tuple[str, str], ...]:
        """
        Return (name, meaning) of every grouped parameter, in the order of the Pe vector.

        For a 2-link arm Pe1..Pe8 are those of THESIS §2.5 and Pe9..Pe11 the friction
        coefficients (needed because the simulated robot has friction).
        """
        n = self.n_arm
        names = [('m_tot', 'm_p + 3 I_w/(2 r^2) + sum m_i'),
                 ('I_base', 'I_p + 3 I_w L^2 / r^2')]
        names += [(f'K{i}', f'm{i} lc{i} + l{i} sum_(j>{i}) m_j') for i in range(1, n + 1)]
        names += [(f'H{i}', f'I{i} + m{i} lc{i}^2 + l{i}^2 sum_(j>{i}) m_j')
                  for i in range(1, n + 1)]
        names += [(f'G{i}{k}', f'l{i} K{k}') for i in range(1, n + 1) for k in range(i + 1, n + 1)]
        names += [('K0', 'a sum m_i'), ('b_axle', 'b / r^2')]
        names += [(f'fv{i}', f'viscous friction of joint {i}') for i in range(1, n + 1)]
        return tuple((f'Pe{idx + 1} ({name})', meaning) for idx, (name, meaning) in
                     enumerate(names))

    def grouped_parameters(self) -> np.ndarray:
        """
        Return the grouped parameters Pe (see :meth:`grouped_parameter_names`).

        For a 2-link arm: Pe1 = m_p + m1 + m2 + 3 I_w/(2 r^2), Pe2 = I_p + 3 I_w L^2/r^2,
        Pe3 = m1 lc1 + m2 l1, Pe4 = m2 lc2, Pe5 = I1 + m1 lc1^2 + m2 l1^2, Pe6 = I2 + m2 lc2^2,
        Pe7 = m2 l1 lc2, Pe8 = (m1 + m2) a, Pe9 = b / r^2, Pe10, Pe11 = joint frictions.
        """
        n = self.n_arm
        values = [self._m_trans, self._inertia[0]]
        values += [self._k[i] for i in range(1, n + 1)]
        values += [self._g[i, i] + self._inertia[i] for i in range(1, n + 1)]
        values += [self._g[i, k] for i in range(1, n + 1) for k in range(i + 1, n + 1)]
        values += [self._k[0], self.base.wheel_friction / self.base.wheel_radius ** 2]
        values += list(self.arm.joint_friction)
        return np.array(values)

    def regressor(self, q: Sequence[float], qd: Sequence[float],
                  qdd: Sequence[float]) -> np.ndarray:
        """
        Return Y(q, qd, qdd) with B tau = Y Pe (no external force), shape (3+n, n_Pe).

        Y depends on the kinematic constants (r, L, a, l_i), treated as known.
        """
        q = self._vec(q, 'q')
        qd = self._vec(qd, 'qd')
        qdd = self._vec(qdd, 'qdd')
        n = self.n_arm
        na = n + 1
        phi = self._angles(q)
        phid = self._angles(qd)
        phidd = self._angles(qdd)
        a = self.arm_offset
        # column indices
        c_m, c_ib = 0, 1
        c_k = [None] + [2 + i for i in range(n)]              # K1..Kn
        c_h = [None] + [2 + n + i for i in range(n)]          # H1..Hn
        c_g = {}
        col = 2 + 2 * n
        for i in range(1, na):
            for k in range(i + 1, na):
                c_g[(i, k)] = c_g[(k, i)] = col
                col += 1
        c_k[0] = col
        c_b = col + 1
        c_fv = [col + 2 + i for i in range(n)]
        n_pe = c_fv[-1] + 1 if n else c_b + 1
        ys = np.zeros((self.n_dof, n_pe))
        acc_x, acc_y = float(qdd[0]), float(qdd[1])
        ys[0, c_m] = acc_x
        ys[1, c_m] = acc_y
        for j in range(na):
            cj, sj = math.cos(phi[j]), math.sin(phi[j])
            # translation rows: K_j (u_perp phi_dd - u phi_d^2)
            ys[0, c_k[j]] += -sj * phidd[j] - cj * phid[j] ** 2
            ys[1, c_k[j]] += cj * phidd[j] - sj * phid[j] ** 2
            row = 2 + j
            ys[row, c_k[j]] += -sj * acc_x + cj * acc_y
            if j == 0:
                ys[row, c_ib] += phidd[0]
                ys[row, c_k[0]] += a * phidd[0]          # G00 = a K0
            else:
                ys[row, c_h[j]] += phidd[j]
            for k in range(na):
                if k == j:
                    continue
                w = (math.cos(phi[j] - phi[k]) * phidd[k]
                     + math.sin(phi[j] - phi[k]) * phid[k] ** 2)
                if j == 0:
                    ys[row, c_k[k]] += a * w             # G0k = a Kk
                elif k == 0:
                    ys[row, c_k[j]] += a * w             # Gj0 = a Kj
                else:
                    ys[row, c_g[(j, k)]] += w
        y = self._tt @ ys
        big_l = self.base.base_radius
        y[0, c_b] = 1.5 * qd[0]
        y[1, c_b] = 1.5 * qd[1]
        y[2, c_b] = 3.0 * big_l ** 2 * qd[2]
        for i in range(n):
            y[3 + i, c_fv[i]] = qd[3 + i]
        return y


def _spd_solve_3(diag: Sequence[float], off: Sequence[float],
                 rhs: Sequence[float]) -> List[float]:
    """Solve S x = rhs for a 3x3 SPD S (diagonal, upper triangle row-major): elimination."""
    d0, d1, d2 = diag
    s01, s02, s12 = off
    b0, b1, b2 = rhs
    f1 = s01 / d0
    f2 = s02 / d0
    d1 -= f1 * s01
    s12 -= f1 * s02
    d2 -= f2 * s02
    b1 -= f1 * b0
    b2 -= f2 * b0
    f2 = s12 / d1
    d2 -= f2 * s12
    b2 -= f2 * b1
    x2 = b2 / d2
    x1 = (b1 - s12 * x2) / d1
    return [(b0 - s01 * x1 - s02 * x2) / d0, x1, x2]


def _spd_solve_4(diag: Sequence[float], off: Sequence[float],
                 rhs: Sequence[float]) -> List[float]:
    """Solve S x = rhs for a 4x4 SPD S (diagonal, upper triangle row-major): elimination."""
    d0, d1, d2, d3 = diag
    s01, s02, s03, s12, s13, s23 = off
    b0, b1, b2, b3 = rhs
    f1 = s01 / d0
    f2 = s02 / d0
    f3 = s03 / d0
    d1 -= f1 * s01
    s12 -= f1 * s02
    s13 -= f1 * s03
    d2 -= f2 * s02
    s23 -= f2 * s03
    d3 -= f3 * s03
    b1 -= f1 * b0
    b2 -= f2 * b0
    b3 -= f3 * b0
    f2 = s12 / d1
    f3 = s13 / d1
    d2 -= f2 * s12
    s23 -= f2 * s13
    d3 -= f3 * s13
    b2 -= f2 * b1
    b3 -= f3 * b1
    f3 = s23 / d2
    d3 -= f3 * s23
    b3 -= f3 * b2
    x3 = b3 / d3
    x2 = (b2 - s23 * x3) / d2
    x1 = (b1 - s12 * x2 - s13 * x3) / d1
    return [(b0 - s01 * x1 - s02 * x2 - s03 * x3) / d0, x1, x2, x3]
