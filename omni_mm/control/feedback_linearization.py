# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
r"""
Feedback linearisation (computed torque) of ROMNI and of the mobile manipulator (ch. IV).

ROMNI alone: :math:`\tau = r J^{-T}(\vartheta) (M_p v + \tfrac{b}{r^2} J^T J \dot\xi)` gives
:math:`\ddot\xi = v`. Mobile manipulator (input–state):

.. math::  \tau = B^{-1}(q) \big(M(q) v + n(q, \dot q) + D \dot q\big) \;\Rightarrow\; \ddot q = v

with the outer PD :math:`v = \ddot q_r + K_v \dot e + K_p e (+ K_i \textstyle\int e)`; the
input–output form takes :math:`v` from the acceleration-level extended-Jacobian IK
(:meth:`omni_mm.control.extended_jacobian.WholeBodyIK.acceleration`).

**Saturation without wind-up.** :math:`\tau(\alpha) = \alpha B^{-1} M v + B^{-1} h` is affine in a
scale :math:`\alpha \in [0, 1]` of the commanded acceleration: the largest :math:`\alpha` that
keeps every torque within its limit is applied, so the direction of :math:`v` (the decoupling)
is kept; if even :math:`\alpha = 0` violates a limit the torques are clipped. While saturated
the integral of the outer loop is frozen (conditional integration), so nothing winds up.

The dynamic model used by the law may be the exact model or one rebuilt from grouped
parameters (:class:`RegressorDynamics`: :math:`M v + h = Y(q, \dot q, v) \hat P_e`).
"""

import math
from typing import NamedTuple, Optional, Tuple

import numpy as np

from omni_mm.control.extended_jacobian import wrap
from omni_mm.control.params import LinearizationParams


class TorqueResult(NamedTuple):
    """Result of a computed-torque evaluation."""

    tau: np.ndarray       #: actuator torques (3 axles, n joints), N m
    saturated: bool       #: a limit was active
    scale: float          #: applied fraction alpha of the commanded acceleration


class ModelDynamics:
    """Generalized forces M v and h = n + D q̇ and the input matrix B from a model."""

    def __init__(self, model):
        self.model = model
        self._damping = model.friction_matrix()

    def split(self, q: np.ndarray, qd: np.ndarray, v: np.ndarray
              ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return (M v, h, B) at (q, qd)."""
        m = self.model
        return (m.mass_matrix(q) @ v, m.nonlinear_terms(q, qd) + self._damping @ qd,
                m.input_matrix(q))

    def torque(self, q: np.ndarray, qd: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Return B^-1 (M v + h) (the model's inverse dynamics)."""
        return self.model.inverse_dynamics(q, qd, v)


class RegressorDynamics:
    """
    Dynamics rebuilt from grouped parameters: M v + h = Y(q, q̇, v) P_e.

    :param model: a model with ``regressor`` and ``input_matrix`` (kinematic constants known)
    :param grouped: grouped parameters P_e (estimated or perturbed)
    """

    def __init__(self, model, grouped: np.ndarray):
        self.model = model
        self.grouped = np.asarray(grouped, dtype=float)
        self._zero = np.zeros(model.n_dof)

    def split(self, q: np.ndarray, qd: np.ndarray, v: np.ndarray
              ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return (M v, h, B) at (q, qd)."""
        h = self.model.regressor(q, qd, self._zero) @ self.grouped
        total = self.model.regressor(q, qd, v) @ self.grouped
        return total - h, h, self.model.input_matrix(q)

    def torque(self, q: np.ndarray, qd: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Return B^-1 Y(q, q̇, v) P_e."""
        return np.linalg.solve(self.model.input_matrix(q),
                               self.model.regressor(q, qd, v) @ self.grouped)


def saturate_affine(a: np.ndarray, b: np.ndarray, limits: np.ndarray
                    ) -> Tuple[np.ndarray, bool, float]:
    """
    Return the largest alpha in [0, 1] with |alpha a + b| <= limits, and the torques.

    :param a: torque per unit commanded acceleration (B^-1 M v)
    :param b: torque at zero commanded acceleration (B^-1 h)
    :param limits: positive torque limits
    :returns: (tau, saturated, alpha)
    """
    tau = a + b
    if np.all(np.abs(tau) <= limits):
        return tau, False, 1.0
    alpha = 1.0
    for ai, bi, li in zip(a, b, limits):
        if abs(bi) > li:
            alpha = 0.0
            break
        if abs(ai + bi) > li:
            bound = (math.copysign(li, ai) - bi) / ai
            alpha = min(alpha, bound)
    alpha = max(0.0, min(1.0, alpha))
    tau = np.clip(alpha * a + b, -limits, limits)
    return tau, True, alpha


class ComputedTorque:
    """
    Input–state feedback linearisation of the mobile manipulator with torque limits.

    :param model: the whole-body model (for the sizes and, by default, the dynamics)
    :param params: gains and torque limits
    :param dynamics: the dynamics the law believes (default: :class:`ModelDynamics` of model)
    """

    def __init__(self, model, params: LinearizationParams, dynamics=None):
        self.model = model
        self.params = params
        self.dynamics = ModelDynamics(model) if dynamics is None else dynamics
        n = model.n_dof
        self.limits = np.array([params.max_axle_torque_nm] * 3
                               + [params.max_joint_torque_nm] * (n - 3))
        self.integral = np.zeros(n)

    def reset(self) -> None:
        """Clear the integral state."""
        self.integral = np.zeros(self.model.n_dof)

    def torque(self, q: np.ndarray, qd: np.ndarray, v: np.ndarray) -> TorqueResult:
        """Return tau = B^-1 (M v + h), saturated along v (see the module docstring)."""
        tau = self.dynamics.torque(q, qd, v)
        if np.all(np.abs(tau) <= self.limits):
            return TorqueResult(tau, False, 1.0)    # the common case: one dynamics call
        bias = self.dynamics.torque(q, qd, np.zeros_like(tau))    # B^-1 h
        tau, sat, alpha = saturate_affine(tau - bias, bias, self.limits)
        return TorqueResult(tau, sat, alpha)

    def joint_pd(self, q: np.ndarray, qd: np.ndarray, q_r: np.ndarray, qd_r: np.ndarray,
                 qdd_r: np.ndarray, dt: float, saturated_last: bool = False) -> np.ndarray:
        """
        Return the outer loop v = q̈_r + K_v ė + K_p e + K_i ∫e (joint space).

        The integral advances only when the previous command was not saturated.
        """
        p = self.params
        e = np.asarray(q_r, dtype=float) - q
        e[2] = float(wrap(e[2]))
        ed = np.asarray(qd_r, dtype=float) - qd
        if p.ki_per_s3 > 0.0 and not saturated_last:
            self.integral = np.clip(self.integral + e * dt, -p.integral_limit, p.integral_limit)
        return qdd_r + p.kv_per_s * ed + p.kp_per_s2 * e + p.ki_per_s3 * self.integral


class BaseComputedTorque:
    """
    Feedback linearisation of ROMNI alone with an outer PD in the world frame.

    :param base: the platform model (``jacobian``, ``mass_matrix``, ``wheel_radius``, ...)
    :param params: gains (``kp_per_s2``, ``kv_per_s``) and the axle torque limit
    """

    def __init__(self, base, params: LinearizationParams):
        self.base = base
        self.params = params
        self.limits = np.full(3, params.max_axle_torque_nm)
        self._mass = np.diag(base.mass_matrix())
        self._friction = base.friction_matrix()

    def torque(self, xi: np.ndarray, xi_dot: np.ndarray, v: np.ndarray) -> TorqueResult:
        """Return tau = r J^-T (M_p v + (b/r^2) J^T J xi_dot), saturated along v."""
        jt = self.base.jacobian(float(xi[2])).T / self.base.wheel_radius
        a = np.linalg.solve(jt, np.column_stack([self._mass * v, self._friction @ xi_dot]))
        tau, sat, alpha = saturate_affine(a[:, 0], a[:, 1], self.limits)
        return TorqueResult(tau, sat, alpha)

    def control(self, xi: np.ndarray, xi_dot: np.ndarray, xi_d: np.ndarray,
                xid_d: np.ndarray, xidd_d: np.ndarray) -> TorqueResult:
        """Return the torques tracking (xi_d, xid_d, xidd_d) with the outer PD."""
        e = np.asarray(xi_d, dtype=float) - xi
        e[2] = float(wrap(e[2]))
        v = (np.asarray(xidd_d, dtype=float) + self.params.kv_per_s * (xid_d - xi_dot)
             + self.params.kp_per_s2 * e)
        return self.torque(np.asarray(xi, float), np.asarray(xi_dot, float), v)


def perturbed_parameters(grouped: np.ndarray, fraction: float,
                         rng: Optional[np.random.Generator] = None) -> np.ndarray:
    """Return P_e with every entry scaled by 1 ± fraction (random signs, or alternating)."""
    grouped = np.asarray(grouped, dtype=float)
    if rng is None:
        signs = np.where(np.arange(grouped.size) % 2 == 0, 1.0, -1.0)
    else:
        signs = rng.choice([-1.0, 1.0], size=grouped.size)
    return grouped * (1.0 + fraction * signs)
