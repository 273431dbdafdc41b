# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
r"""
Impedance filter: bends the desired trajectory X_d into the reference X_r under a force.

.. math::  M_d (\ddot X_r - \ddot X_d) + B_d (\dot X_r - \dot X_d) + K_d (X_r - X_d) = F

The state is the deviation e = X_r - X_d and its rate, per axis (the same scalar impedance on
every axis). Each step holds F constant over dt (zero-order hold) and advances the deviation
either exactly (matrix exponential of the 2x2 system, any dt) or by backward Euler
(unconditionally stable, also for K_d = 0). The impedance may change from step to step (fuzzy
scheduling); the deviation stays continuous. :meth:`ImpedanceFilter.step_path_frame` gives the
tangent and the normal of the path their own impedance (anisotropic scheduling, chapter V);
:meth:`ImpedanceFilter.step_damped` adds the echo damper, integrated with the deviation.
"""

import cmath
import math
from typing import Optional, Tuple

import numpy as np


def zoh_matrices(mass: float, damping: float, stiffness: float,
                 dt: float) -> Tuple[np.ndarray, np.ndarray]:
    r"""
    Return the exact discretisation (Phi, Gamma) of the deviation dynamics.

    x = (e, ė), x_{k+1} = Phi x_k + Gamma F_k for F constant over dt, with
    :math:`A = [[0, 1], [-K/M, -B/M]]`, :math:`\Phi = e^{A dt}`, :math:`\Gamma = \int_0^{dt}
    e^{A s} ds\,[0, 1/M]^T`. Closed form through the eigenvalues s ± q of A (q may be
    imaginary or zero), so no general matrix exponential is needed.

    :param mass: M_d > 0, kg
    :param damping: B_d >= 0, N s/m
    :param stiffness: K_d >= 0, N/m
    :param dt: step, s
    :returns: Phi (2, 2) and Gamma (2,)
    """
    a = stiffness / mass
    b = damping / mass
    s = -0.5 * b
    q = cmath.sqrt(s * s - a)
    es = math.exp(s * dt)
    if abs(q) * dt < 1e-6:
        ch, shq = 1.0, dt          # cosh(q dt) -> 1, sinh(q dt)/q -> dt
    else:
        ch = cmath.cosh(q * dt).real
        shq = (cmath.sinh(q * dt) / q).real
    # e^{A t} = e^{s t} [cosh(q t) I + sinh(q t)/q (A - s I)]
    phi = es * np.array([[ch - s * shq, shq],
                         [-a * shq, ch + (-b - s) * shq]])
    if a > 0.0:
        # Gamma = A^{-1} (Phi - I) [0, 1/M]: second column of A^{-1}(Phi - I), A^{-1} closed form
        ainv = np.array([[-b / a, -1.0 / a], [1.0, 0.0]])
        gamma = (ainv @ (phi - np.eye(2)))[:, 1] / mass
    elif b > 0.0:
        eb = math.exp(-b * dt)
        gamma = np.array([(dt - (1.0 - eb) / b) / b, (1.0 - eb) / b]) / mass
    else:
        gamma = np.array([0.5 * dt * dt, dt]) / mass
    return phi, gamma


def _path_rotation(tangent: np.ndarray) -> np.ndarray:
    """Return the rotation whose rows are the unit path tangent t and normal n = (-t_y, t_x)."""
    t = np.asarray(tangent, dtype=float).reshape(2)
    length = math.hypot(t[0], t[1])
    if not length > 0.0:
        raise ValueError(f'tangent: must be a non-zero (2,) vector, got {tangent!r}')
    t = t / length
    return np.array([[t[0], t[1]], [-t[1], t[0]]])


class ImpedanceFilter:
    """
    Stateful impedance filter over ``dim`` axes (2 for a planar end-effector position).

    :param mass: M_d, kg
    :param damping: B_d, N s/m
    :param stiffness: K_d, N/m
    :param dim: number of axes
    :param method: 'exact' or 'implicit'
    :param max_offset: bound on |e| (m); the deviation is projected back onto this ball
    """

    def __init__(self, mass: float, damping: float, stiffness: float, dim: int = 2,
                 method: str = 'exact', max_offset: float = float('inf')):
        if method not in ('exact', 'implicit'):
            raise ValueError(f'method: {method!r} is not one of exact, implicit')
        self.dim = int(dim)
        self.method = method
        self.max_offset = float(max_offset)
        self._cache_key = None
        self.set_impedance(mass, damping, stiffness)
        self.reset()

    def set_impedance(self, mass: float, damping: float, stiffness: float) -> None:
        """Change (M_d, B_d, K_d); the deviation state is kept."""
        if not (mass > 0.0 and damping >= 0.0 and stiffness >= 0.0):
            raise ValueError(f'impedance: need M_d > 0, B_d >= 0, K_d >= 0, got '
                             f'({mass}, {damping}, {stiffness})')
        self.mass, self.damping, self.stiffness = float(mass), float(damping), float(stiffness)

    @property
    def impedance(self) -> Tuple[float, float, float]:
        """Return the current (M_d, B_d, K_d)."""
        return self.mass, self.damping, self.stiffness

    def reset(self, e: np.ndarray = None, ed: np.ndarray = None) -> None:
        """Set the deviation e = X_r - X_d and its rate (default zero)."""
        self.e = np.zeros(self.dim) if e is None else np.array(e, dtype=float).reshape(self.dim)
        self.ed = (np.zeros(self.dim) if ed is None
                   else np.array(ed, dtype=float).reshape(self.dim))
        self.edd = np.zeros(self.dim)

    def _discrete(self, mass: float, damping: float, stiffness: float,
                  dt: float) -> Tuple[np.ndarray, np.ndarray]:
        if self.method == 'exact':
            return zoh_matrices(mass, damping, stiffness, dt)
        # backward Euler: [[1, -dt], [dt K/M, 1 + dt B/M]] x_{k+1} = x_k + [0, dt/M] F
        lhs = np.array([[1.0, -dt], [dt * stiffness / mass, 1.0 + dt * damping / mass]])
        inv = np.linalg.inv(lhs)
        return inv, inv[:, 1] * dt / mass

    def _matrices(self, dt: float) -> Tuple[np.ndarray, np.ndarray]:
        key = (self.mass, self.damping, self.stiffness, dt)
        if key != self._cache_key:
            self._phi, self._gamma = self._discrete(self.mass, self.damping, self.stiffness, dt)
            self._cache_key = key
        return self._phi, self._gamma

    def _tangent_matrices(self, impedance: Tuple[float, float, float],
                          dt: float) -> Tuple[np.ndarray, np.ndarray]:
        key = (tuple(impedance), dt)
        if key != getattr(self, '_tangent_key', None):
            m, b, k = impedance
            if not (m > 0.0 and b >= 0.0 and k >= 0.0):
                raise ValueError(f'tangent impedance: need M_d > 0, B_d >= 0, K_d >= 0, got '
                                 f'{tuple(impedance)}')
            self._tangent_phi, self._tangent_gamma = self._discrete(m, b, k, dt)
            self._tangent_key = key
        return self._tangent_phi, self._tangent_gamma

    def _bound(self, e: np.ndarray, ed: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        norm = math.sqrt(float(e @ e))
        if norm > self.max_offset:
            # project back and stop the outward motion: the bound never winds up
            e = e * (self.max_offset / norm)
            radial = e / self.max_offset
            outward = float(ed @ radial)
            if outward > 0.0:
                ed = ed - outward * radial
        return e, ed

    def step_path_frame(self, force: np.ndarray, dt: float, tangent: np.ndarray,
                        tangent_impedance: Tuple[float, float, float]
                        ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        r"""
        Advance the deviation with an anisotropic impedance in the path frame; return (e, ė, ë).

        With t the unit path tangent and n = (-t_y, t_x) the path normal, the deviation is split
        into e_t = t·e and e_n = n·e: the tangent channel has ``tangent_impedance``
        (M_t, B_t, K_t), the normal channel the current (scheduled) impedance of
        :meth:`set_impedance`:

        .. math::  M_t \ddot e_t + B_t \dot e_t + K_t e_t = t \cdot F,\qquad
                   M_d \ddot e_n + B_d \dot e_n + K_d e_n = n \cdot F

        Only the first two coordinates are used (planar position, ``dim`` = 2).

        :param force: force on the reference, shape (2,), N (world frame)
        :param dt: step, s (> 0)
        :param tangent: direction of the desired velocity, shape (2,) (normalised here)
        :param tangent_impedance: (M_t, B_t, K_t) along the path
        """
        if not dt > 0.0:
            raise ValueError(f'dt: must be > 0, got {dt}')
        if self.dim != 2:
            raise ValueError(f'step_path_frame: needs dim 2, got {self.dim}')
        rot = _path_rotation(tangent)
        force = np.asarray(force, dtype=float).reshape(2)
        e_l, ed_l, f_l = rot @ self.e, rot @ self.ed, rot @ force
        e_new, ed_new, edd_new = np.zeros(2), np.zeros(2), np.zeros(2)
        channels = ((self._tangent_matrices(tangent_impedance, dt), tangent_impedance),
                    (self._matrices(dt), self.impedance))
        for i, ((phi, gamma), (m, b, k)) in enumerate(channels):
            e_new[i] = phi[0, 0] * e_l[i] + phi[0, 1] * ed_l[i] + gamma[0] * f_l[i]
            ed_new[i] = phi[1, 0] * e_l[i] + phi[1, 1] * ed_l[i] + gamma[1] * f_l[i]
        e, ed = self._bound(rot.T @ e_new, rot.T @ ed_new)
        e_l, ed_l = rot @ e, rot @ ed
        for i, (_, (m, b, k)) in enumerate(channels):
            edd_new[i] = (f_l[i] - b * ed_l[i] - k * e_l[i]) / m
        self.e, self.ed, self.edd = e, ed, rot.T @ edd_new
        return self.e, self.ed, self.edd

    def step(self, force: np.ndarray, dt: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """
        Advance the deviation by dt under ``force`` held constant; return (e, ė, ë).

        :param force: force on the reference, shape (dim,), N (world frame)
        :param dt: step, s (> 0)
        """
        if not dt > 0.0:
            raise ValueError(f'dt: must be > 0, got {dt}')
        force = np.asarray(force, dtype=float).reshape(self.dim)
        phi, gamma = self._matrices(dt)
        p00, p01, p10, p11 = phi[0, 0], phi[0, 1], phi[1, 0], phi[1, 1]
        e = p00 * self.e + p01 * self.ed + gamma[0] * force
        ed = p10 * self.e + p11 * self.ed + gamma[1] * force
        self.e, self.ed = self._bound(e, ed)
        self.edd = (force - self.damping * ed - self.stiffness * e) / self.mass
        return self.e, self.ed, self.edd

    def step_damped(self, force: np.ndarray, dt: float, damping: np.ndarray,
                    velocity: np.ndarray, tangent: Optional[np.ndarray] = None,
                    tangent_impedance: Optional[Tuple[float, float, float]] = None
                    ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        r"""
        Advance the deviation with a damper D on the motion; return (e, ė, ë).

        .. math::  M \ddot e + B \dot e + K e = F - D (v + \dot e)

        D (2x2, symmetric, positive semi-definite, N s/m, world frame) is the echo damper
        (:func:`omni_mm.agent.perception.echo_damping_matrix`): it opposes the motion toward
        or away from close echoes. ``velocity`` v is the part of that motion the deviation does
        not make, held over the step (the controller passes the platform velocity it commanded
        on the tick before less the filters' rates: the approach to an obstacle is braked too);
        the deviation's own part is taken implicitly. M, B and K are the isotropic impedance of
        :meth:`set_impedance`, or with ``tangent`` the path-frame one of
        :meth:`step_path_frame`. Backward Euler over the coupled 4x4 system, so the step is
        stable for any D dt / M: the damper applied as a force a step late (on the velocity
        measured before) overshoots once D dt / M nears 1 and swung a robot held between two
        obstacles at the speed limit (bench/bench_reflex_gap.py).
        """
        if not dt > 0.0:
            raise ValueError(f'dt: must be > 0, got {dt}')
        if self.dim != 2:
            raise ValueError(f'step_damped: needs dim 2, got {self.dim}')
        d = np.asarray(damping, dtype=float)
        v_d = np.asarray(velocity, dtype=float).reshape(-1)[:2]
        force = np.asarray(force, dtype=float).reshape(2)
        if d.shape != (2, 2) or not np.all(np.isfinite(d)):
            raise ValueError(f'damping: expected a finite (2, 2) matrix, got {damping!r}')
        if v_d.shape != (2,) or not np.all(np.isfinite(v_d)):
            raise ValueError(f'velocity: expected a finite (2,) vector, got {velocity!r}')
        m, b, k = (np.eye(2) * v for v in self.impedance)
        if tangent is not None:
            rot = _path_rotation(tangent)
            mt, bt, kt = tangent_impedance
            m, b, k = (rot.T @ np.diag([vt, vn]) @ rot for vt, vn in
                       ((mt, self.mass), (bt, self.damping), (kt, self.stiffness)))
        m_inv = np.linalg.inv(m)
        eye = np.eye(2)
        lhs = np.block([[eye, -dt * eye], [dt * m_inv @ k, eye + dt * m_inv @ (b + d)]])
        rhs = np.concatenate([self.e, self.ed + dt * m_inv @ (force - d @ v_d)])
        x = np.linalg.solve(lhs, rhs)
        self.e, self.ed = self._bound(x[:2], x[2:])
        self.edd = m_inv @ (force - d @ (v_d + self.ed) - b @ self.ed - k @ self.e)
        return self.e, self.ed, self.edd

    def reference(self, x_d: np.ndarray, xd_d: np.ndarray,
                  xdd_d: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return (X_r, Ẋ_r, Ẍ_r) = desired + current deviation."""
        return (np.asarray(x_d, dtype=float) + self.e, np.asarray(xd_d, dtype=float) + self.ed,
                np.asarray(xdd_d, dtype=float) + self.edd)


def critical_damping(mass: float, stiffness: float, ratio: float = 1.0) -> float:
    """Return B = 2 ratio sqrt(M K) (ratio 1: critically damped)."""
    return 2.0 * ratio * math.sqrt(mass * stiffness)
