# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Fixed-step integration of second-order dynamics q_ddot = f(q, q_dot, tau, f_ext).

Works with any model offering ``forward_dynamics(q, qd, tau, f_ext=None, ...)``
(:class:`~omni_mm.models.arm.PlanarArm`, :class:`~omni_mm.models.omni_base.OmniBase`,
:class:`~omni_mm.models.mobile_manipulator.MobileManipulator`). Torque and external force are
held constant over the step (zero-order hold, as a digital controller applies them).

- ``'rk4'``: classical Runge-Kutta, global error O(dt^4); energy drift of a conservative
  system shrinks ~16x when dt is halved.
- ``'rk2'``: explicit midpoint rule, global error O(dt^2), two dynamics calls.
- ``'semi_implicit'``: symplectic (semi-implicit) Euler, qd first then q with the new qd;
  first order but with bounded energy error on conservative systems, one dynamics call.

:func:`step_batch` advances N states of one model at once through its
``forward_dynamics_batch`` (rows are robots), with the same schemes.
"""

from typing import Any, Optional, Sequence, Tuple

import numpy as np

METHODS = ('rk4', 'rk2', 'semi_implicit')


def step(model: Any, q: Sequence[float], qd: Sequence[float], tau: Sequence[float],
         dt: float, f_ext: Optional[Sequence[float]] = None, method: str = 'rk4',
         contact_radii: Optional[Sequence[float]] = None) -> Tuple[np.ndarray, np.ndarray]:
    """
    Advance (q, qd) by one step of length ``dt``.

    :param model: object with ``forward_dynamics(q, qd, tau, f_ext=None)``
    :param q: configuration, shape (n_dof,)
    :param qd: velocity, shape (n_dof,)
    :param tau: actuator torques held over the step
    :param dt: step length, s (> 0)
    :param f_ext: optional generalized external force held over the step
    :param method: one of :data:`METHODS`
    :param contact_radii: optional switched axle contact distances, passed to the model
        (platforms and mobile manipulators only)
    :returns: ``(q_next, qd_next)``
    """
    if not dt > 0.0:
        raise ValueError(f'dt: must be positive, got {dt!r}')
    q = np.asarray(q, dtype=float)
    qd = np.asarray(qd, dtype=float)
    if contact_radii is None:
        def accel(qq, vv):
            return model.forward_dynamics(qq, vv, tau, f_ext)
    else:
        def accel(qq, vv):
            return model.forward_dynamics(qq, vv, tau, f_ext, contact_radii=contact_radii)
    return _advance(accel, q, qd, dt, method)


def step_batch(model: Any, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, dt: float,
               f_ext: Optional[np.ndarray] = None, method: str = 'rk4'
               ) -> Tuple[np.ndarray, np.ndarray]:
    """
    Advance N states (rows of ``q``, ``qd``, shape (N, n_dof)) by one step of length ``dt``.

    :param model: object with ``forward_dynamics_batch(q, qd, tau, f_ext=None)``
    :param tau: torques held over the step, shape (N, n_dof)
    :param f_ext: optional generalized external forces held over the step, shape (N, n_dof)
    :returns: ``(q_next, qd_next)``, shape (N, n_dof) each
    """
    if not dt > 0.0:
        raise ValueError(f'dt: must be positive, got {dt!r}')

    def accel(qq, vv):
        return model.forward_dynamics_batch(qq, vv, tau, f_ext)
    return _advance(accel, np.asarray(q, dtype=float), np.asarray(qd, dtype=float), dt, method)


def _advance(accel, q: np.ndarray, qd: np.ndarray, dt: float,
             method: str) -> Tuple[np.ndarray, np.ndarray]:
    """Apply one step of ``method`` to q_ddot = accel(q, qd) (any array shape)."""
    if method == 'rk4':
        half = 0.5 * dt
        a1 = accel(q, qd)
        v2 = qd + half * a1
        a2 = accel(q + half * qd, v2)
        v3 = qd + half * a2
        a3 = accel(q + half * v2, v3)
        v4 = qd + dt * a3
        a4 = accel(q + dt * v3, v4)
        sixth = dt / 6.0
        q_next = q + sixth * (qd + 2.0 * v2 + 2.0 * v3 + v4)
        qd_next = qd + sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        return q_next, qd_next
    if method == 'rk2':
        half = 0.5 * dt
        a1 = accel(q, qd)
        v2 = qd + half * a1
        a2 = accel(q + half * qd, v2)
        return q + dt * v2, qd + dt * a2
    if method == 'semi_implicit':
        qd_next = qd + dt * accel(q, qd)
        return q + dt * qd_next, qd_next
    raise ValueError(f'method: expected one of {list(METHODS)}, got {method!r}')
