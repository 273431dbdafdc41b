# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
r"""
Planar arm with 2 or 3 revolute joints on vertical parallel axes (gravity out of the plane).

Kinematics in the arm base frame :math:`R_{r0}` (THESIS §1.1):

.. math::

    x = \sum_i l_i \cos(q_1 + \dots + q_i), \qquad y = \sum_i l_i \sin(q_1 + \dots + q_i),

plus the orientation :math:`\phi = q_1 + q_2 + q_3` for three links. Dynamics
:math:`M(q)\ddot q + C(q, \dot q)\dot q + F_v \dot q = \tau` with :math:`C` in Christoffel form
(so :math:`\dot M - 2C` is skew-symmetric) and an optional viscous joint friction
:math:`F_v` (zero by default). For two links this is exactly THESIS (II.15):
:math:`h = -m_2 l_1 l_{c2}\sin q_2`, :math:`C = [[h\dot q_2, h(\dot q_1+\dot q_2)],
[-h\dot q_1, 0]]`.
"""

import math
from typing import Optional, Sequence, Tuple

import numpy as np

from omni_mm.models.planar_chain import chain_constants, cumulative_map


class UnreachableError(ValueError):
    """The requested end-effector pose is outside the arm's workspace."""


_BOUNDARY_TOL = 1e-9


def _wrap(angle: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    wrapped = math.atan2(math.sin(angle), math.cos(angle))
    return math.pi if wrapped == -math.pi else wrapped


class PlanarArm:
    """
    Planar serial arm with 2 or 3 revolute joints.

    :param lengths: link lengths l_i, m, shape (n,), n in {2, 3}
    :param masses: link masses m_i, kg
    :param com: distance l_ci of link i's centre of mass from joint i, m
    :param inertias: link inertias I_i about their centre of mass (z axis), kg m^2
    :param joint_friction: viscous joint friction F_v per joint, N m s/rad (default 0)
    """

    def __init__(self, lengths: Sequence[float], masses: Sequence[float],
                 com: Sequence[float], inertias: Sequence[float],
                 joint_friction: Optional[Sequence[float]] = None) -> None:
        self.lengths = tuple(float(v) for v in lengths)
        self.n = len(self.lengths)
        if self.n not in (2, 3):
            raise ValueError(f'lengths: a planar arm has 2 or 3 links, got {self.n}')
        self.masses = self._vector('masses', masses)
        self.com = self._vector('com', com)
        self.inertias = self._vector('inertias', inertias)
        friction = (0.0,) * self.n if joint_friction is None else joint_friction
        self.joint_friction = self._vector('joint_friction', friction)
        if any(v <= 0.0 or not math.isfinite(v) for v in self.lengths):
            raise ValueError(f'lengths: must be positive and finite, got {self.lengths}')
        for name in ('masses', 'com', 'inertias', 'joint_friction'):
            values = getattr(self, name)
            if any(v < 0.0 or not math.isfinite(v) for v in values):
                raise ValueError(f'{name}: must be non-negative and finite, got {values}')
        self.reach = float(sum(self.lengths))
        self._k, self._g = chain_constants(self.lengths, self.masses, self.com)
        self._t = cumulative_map(0, self.n)
        self._tt = self._t.T.copy()
        self._fv = np.diag(self.joint_friction)

    def _vector(self, name: str, values: Sequence[float]) -> Tuple[float, ...]:
        out = tuple(float(v) for v in values)
        if len(out) != self.n:
            raise ValueError(f'{name}: expected {self.n} values, got {len(out)}')
        return out

    def _check_q(self, q: Sequence[float], name: str = 'q') -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n,):
            raise ValueError(f'{name}: expected shape ({self.n},), got {q.shape}')
        return q

    # ----------------------------------------------------------------------------- kinematics
    def forward_kinematics(self, q: Sequence[float]) -> Tuple[float, ...]:
        """
        Return the end-effector pose in the arm base frame.

        :param q: joint angles, rad, shape (n,)
        :returns: ``(x, y)`` in m for 2 links; ``(x, y, phi)`` with phi = q1 + q2 + q3 for 3
        """
        q = self._check_q(q)
        x = y = phi = 0.0
        for length, qi in zip(self.lengths, q):
            phi += qi
            x += length * math.cos(phi)
            y += length * math.sin(phi)
        if self.n == 3:
            return (x, y, phi)
        return (x, y)

    def link_points(self, q: Sequence[float]) -> np.ndarray:
        """Return the joints and the end effector in the arm base frame, m, shape (n+1, 2)."""
        q = self._check_q(q)
        points = np.zeros((self.n + 1, 2))
        phi = 0.0
        for i, (length, qi) in enumerate(zip(self.lengths, q)):
            phi += qi
            points[i + 1, 0] = points[i, 0] + length * math.cos(phi)
            points[i + 1, 1] = points[i, 1] + length * math.sin(phi)
        return points

    def jacobian(self, q: Sequence[float]) -> np.ndarray:
        """Return the Jacobian d(x, y[, phi])/dq: shape (2, 2) for 2 links, (3, 3) for 3 links."""
        q = self._check_q(q)
        jac = np.zeros((self.n if self.n == 3 else 2, self.n))
        phi = np.cumsum(q)
        # column j collects every link from j outward
        for i in range(self.n - 1, -1, -1):
            dx = -self.lengths[i] * math.sin(phi[i])
            dy = self.lengths[i] * math.cos(phi[i])
            jac[0, :i + 1] += dx
            jac[1, :i + 1] += dy
        if self.n == 3:
            jac[2, :] = 1.0
        return jac

    def position_jacobian(self, q: Sequence[float]) -> np.ndarray:
        """Return the 2 x n Jacobian of the end-effector position only."""
        return self.jacobian(q)[:2]

    def inverse_kinematics(self, p: Sequence[float], elbow: str = 'up') -> np.ndarray:
        """
        Return joint angles reaching the pose ``p`` (closed form).

        Elbow convention: ``'up'`` gives q2 <= 0, ``'down'`` gives q2 >= 0 (for an arm reaching
        along +x, 'up' puts the elbow above the shoulder-wrist line). At the outer boundary
        (fully stretched, q2 = 0) both give the same, well-defined solution; at the centre of a
        workspace with l1 = l2 the shoulder angle is arbitrary and atan2(0, 0) = 0 is used.

        :param p: ``(x, y)`` in m for 2 links; ``(x, y, phi)`` for 3 links (phi = q1+q2+q3)
        :param elbow: ``'up'`` or ``'down'``
        :returns: joint angles, rad, shape (n,), each wrapped to (-pi, pi]
        :raises UnreachableError: when the (wrist) point is out of reach
        """
        if elbow not in ('up', 'down'):
            raise ValueError(f"elbow: expected 'up' or 'down', got {elbow!r}")
        p = np.asarray(p, dtype=float)
        expected = 3 if self.n == 3 else 2
        if p.shape != (expected,) or not np.all(np.isfinite(p)):
            raise ValueError(f'p: expected {expected} finite values, got {p!r}')
        x, y = float(p[0]), float(p[1])
        if self.n == 3:
            phi = float(p[2])
            x -= self.lengths[2] * math.cos(phi)
            y -= self.lengths[2] * math.sin(phi)
        q1, q2 = self._ik_2r(x, y, self.lengths[0], self.lengths[1], elbow)
        if self.n == 3:
            return np.array([q1, q2, _wrap(phi - q1 - q2)])
        return np.array([q1, q2])

    @staticmethod
    def _ik_2r(x: float, y: float, l1: float, l2: float, elbow: str) -> Tuple[float, float]:
        dist2 = x * x + y * y
        c2 = (dist2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
        if c2 > 1.0 + _BOUNDARY_TOL or c2 < -1.0 - _BOUNDARY_TOL:
            dist = math.sqrt(dist2)
            raise UnreachableError(
                f'point ({x:.4g}, {y:.4g}) at distance {dist:.4g} m is out of reach: the '
                f'workspace is {abs(l1 - l2):.4g} m <= distance <= {l1 + l2:.4g} m')
        c2 = min(1.0, max(-1.0, c2))
        s2 = math.sqrt(max(0.0, 1.0 - c2 * c2))
        if elbow == 'up':
            s2 = -s2
        q2 = math.atan2(s2, c2)
        q1 = math.atan2(y, x) - math.atan2(l2 * s2, l1 + l2 * c2)
        return _wrap(q1), q2

    def manipulability(self, q: Sequence[float]) -> float:
        """Return Yoshikawa's measure sqrt(det(J J^T)) of the position Jacobian (m^2)."""
        jac = self.position_jacobian(q)
        return math.sqrt(max(0.0, float(np.linalg.det(jac @ jac.T))))

    def manipulability_ellipse(self, q: Sequence[float]) -> Tuple[np.ndarray, np.ndarray]:
        """
        Return the velocity manipulability ellipse of the end-effector position.

        :returns: ``(semi_axes, directions)``: the singular values of the position Jacobian
            (m/rad, descending, shape (2,)) and the unit axis directions as columns (2, 2)
        """
        u, s, _ = np.linalg.svd(self.position_jacobian(q))
        return s, u

    # ------------------------------------------------------------------------------- dynamics
    def _absolute(self, q: np.ndarray) -> np.ndarray:
        return np.cumsum(q)

    def mass_matrix(self, q: Sequence[float]) -> np.ndarray:
        """Return the joint-space inertia matrix M(q), kg m^2, shape (n, n)."""
        q = self._check_q(q)
        phi = self._absolute(q)
        g = self._g
        h = np.empty((self.n, self.n))
        for j in range(self.n):
            h[j, j] = g[j, j] + self.inertias[j]
            for k in range(j + 1, self.n):
                h[j, k] = h[k, j] = g[j, k] * math.cos(phi[j] - phi[k])
        return self._tt @ h @ self._t

    def coriolis_matrix(self, q: Sequence[float], qd: Sequence[float]) -> np.ndarray:
        """Return C(q, qd) in Christoffel form (C qd = velocity torques), shape (n, n)."""
        q = self._check_q(q)
        qd = self._check_q(qd, 'qd')
        phi = self._absolute(q)
        phid = self._absolute(qd)
        g = self._g
        c = np.zeros((self.n, self.n))
        for j in range(self.n):
            for k in range(self.n):
                if j != k:
                    c[j, k] = g[j, k] * math.sin(phi[j] - phi[k]) * phid[k]
        return self._tt @ c @ self._t

    def nonlinear_terms(self, q: Sequence[float], qd: Sequence[float]) -> np.ndarray:
        """Return the Coriolis/centrifugal torques C(q, qd) qd plus joint friction F_v qd."""
        qd = self._check_q(qd, 'qd')
        return self.coriolis_matrix(q, qd) @ qd + self._fv @ qd

    def inverse_dynamics(self, q: Sequence[float], qd: Sequence[float],
                         qdd: Sequence[float]) -> np.ndarray:
        """Return the joint torques tau = M qdd + C qd + F_v qd, N m."""
        qdd = self._check_q(qdd, 'qdd')
        return self.mass_matrix(q) @ qdd + self.nonlinear_terms(q, qd)

    def forward_dynamics(self, q: Sequence[float], qd: Sequence[float], tau: Sequence[float],
                         f_ext: Optional[Sequence[float]] = None) -> np.ndarray:
        """
        Return the joint accelerations qdd = M^-1 (tau + f_ext - C qd - F_v qd), rad/s^2.

        :param f_ext: optional generalized (joint-space) external torque, shape (n,)
        """
        rhs = self._check_q(tau, 'tau') - self.nonlinear_terms(q, qd)
        if f_ext is not None:
            rhs = rhs + self._check_q(f_ext, 'f_ext')
        return np.linalg.solve(self.mass_matrix(q), rhs)

    def kinetic_energy(self, q: Sequence[float], qd: Sequence[float]) -> float:
        """Return 1/2 qd^T M(q) qd, J."""
        qd = self._check_q(qd, 'qd')
        return 0.5 * float(qd @ self.mass_matrix(q) @ qd)

    @classmethod
    def from_params(cls, arm_params) -> 'PlanarArm':
        """Build an arm from :class:`omni_mm.models.params.ArmParams`."""
        return cls(arm_params.lengths_m, arm_params.masses_kg, arm_params.com_m,
                   arm_params.inertias_kgm2, arm_params.joint_friction_nms)
