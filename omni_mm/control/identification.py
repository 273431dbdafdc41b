# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
r"""
Identification of the grouped dynamic parameters P_e (thesis chapter V).

The model is linear in the grouped parameters: :math:`B(q)\tau = Y(q, \dot q, \ddot q) P_e`
(:meth:`omni_mm.models.mobile_manipulator.MobileManipulator.regressor`). Two estimators:

* :class:`RecursiveLeastSquares` (online, forgetting factor :math:`\lambda`):

  .. math::  K = P Y^T (\lambda I + Y P Y^T)^{-1},\quad
             \hat P_e \leftarrow \hat P_e + K (b - Y \hat P_e),\quad
             P \leftarrow (P - K Y P) / \lambda

* :func:`batch_least_squares` (offline over a recorded trajectory).

Both report the excitation: the condition number of the stacked regressor with every column
weighted by a typical magnitude of its parameter (a prior estimate, so the check measures how
well every parameter's contribution to the torques is excited; unit-norm columns without a
prior). Above
``max_condition_number`` the data do not determine every parameter and neither estimator claims
convergence.

**Convergence is decided on held-out residuals**, never on the size of the last update (a
small update only says the gain has shrunk): RLS predicts every sample with the estimate
*before* fusing it and reports ``converged`` when, over the last ``validation_samples``
samples, the RMS of those a-priori residuals is below ``max_validation_residual`` of the RMS of
b in every channel; :func:`batch_least_squares` fits on the first part of the record and
validates on the last ``validation_fraction``, the same criterion.

**Data a robot gives** (:func:`filtered_samples`): quantised, noisy positions, noisy velocities
and torques, no accelerations. Every signal goes through the same zero-phase low-pass
(a symmetric Savitzky–Golay FIR: no delay between the channels), the accelerations are the
filter's first derivative of the measured velocities, and the filtered record is decimated
before the regressor is built (Gautier's parallel filtering). Actuator Coulomb friction, which
the grouped model does not have, enters as extra columns (:func:`coulomb_columns`) so it does
not bias P_e.
"""

from collections import deque
from typing import NamedTuple, Optional, Tuple

import numpy as np

from omni_mm.control.params import IdentificationParams


def scaled_condition_number(y: np.ndarray, scale: Optional[np.ndarray] = None) -> float:
    """
    Return cond(Y S) of a stacked regressor, inf when some parameter is not seen at all.

    :param y: stacked regressor, shape (rows, n_p)
    :param scale: typical magnitude of every parameter (e.g. a prior estimate): columns are
        weighted by it, so cond measures how well each parameter's *contribution* to the torques
        is excited; default: every column scaled to unit norm
    """
    y = np.asarray(y, dtype=float)
    norms = np.linalg.norm(y, axis=0)
    if y.shape[0] < y.shape[1] or np.any(norms <= 1e-12 * max(norms.max(), 1e-300)):
        return float('inf')
    weights = 1.0 / norms if scale is None else np.abs(np.asarray(scale, dtype=float))
    if np.any(weights <= 0.0):
        return float('inf')
    s = np.linalg.svd(y * weights, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0.0 else float('inf')


def _information_condition(info: np.ndarray, scale: Optional[np.ndarray]) -> float:
    """Return cond(S Y) from the information matrix Y^T Y (the square root of cond(S I S))."""
    d = np.diag(info)
    if np.any(d <= 0.0):
        return float('inf')
    w = 1.0 / np.sqrt(d) if scale is None else np.abs(np.asarray(scale, dtype=float))
    ev = np.linalg.eigvalsh(info * np.outer(w, w))
    return float(np.sqrt(ev[-1] / ev[0])) if ev[0] > 0.0 else float('inf')


def savitzky_golay(half_width: int, order: int, derivative: int, dt: float) -> np.ndarray:
    """
    Return the symmetric FIR weights of a Savitzky–Golay smoother or differentiator.

    The weights fit a polynomial of ``order`` by least squares to 2 half_width + 1 samples and
    return its ``derivative``-th derivative at the centre: zero phase by construction.

    :param half_width: samples on each side of the centre, >= 1
    :param order: polynomial order, < 2 half_width + 1
    :param derivative: 0 (smooth) or the derivative order, <= order
    :param dt: sample period, s
    """
    if half_width < 1 or not 0 <= derivative <= order < 2 * half_width + 1 or dt <= 0.0:
        raise ValueError(f'savitzky_golay: half_width {half_width}, order {order}, derivative '
                         f'{derivative}, dt {dt} (need 0 <= derivative <= order < '
                         f'2 half_width + 1, dt > 0)')
    k = np.arange(-half_width, half_width + 1, dtype=float)
    vander = np.vander(k, order + 1, increasing=True)
    coef = np.linalg.pinv(vander)[derivative]
    fact = float(np.prod(np.arange(1, derivative + 1))) if derivative else 1.0
    return coef * fact / dt ** derivative


def zero_phase(signal: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Apply a symmetric FIR along axis 0; the first and last half_width samples are dropped."""
    x = np.asarray(signal, dtype=float)
    h = (len(weights) - 1) // 2
    if x.shape[0] < len(weights):
        raise ValueError(f'zero_phase: {x.shape[0]} samples, the filter needs {len(weights)}')
    flat = x.reshape(x.shape[0], -1)
    out = np.stack([np.correlate(flat[:, i], weights, mode='valid')
                    for i in range(flat.shape[1])], axis=1)
    assert out.shape[0] == x.shape[0] - 2 * h
    return out.reshape((out.shape[0],) + x.shape[1:])


def coulomb_columns(model, q: np.ndarray, qd: np.ndarray, smoothing: float = 0.0
                    ) -> np.ndarray:
    """
    Return the regressor columns of actuator Coulomb friction, shape (3+n, 1+n).

    Column 0: the three axles' friction f_a sign(omega_i) mapped by B (one coefficient for the
    three axles); column j: joint j's f_j sign(qd_j). A robot whose actuators apply
    tau - f sign(omega) gives B tau_measured = Y P_e + C f.

    :param smoothing: sign(v) is replaced by tanh(v / smoothing) when > 0
    """
    q = np.asarray(q, dtype=float)
    qd = np.asarray(qd, dtype=float)
    omega = model.base.wheel_speeds(float(q[2]), qd[:3])

    def sign(v):
        return np.tanh(v / smoothing) if smoothing > 0.0 else np.sign(v)
    cols = np.zeros((model.n_dof, 1 + model.n_arm))
    cols[:3, 0] = model.base.input_matrix(float(q[2])) @ sign(omega)
    cols[3:, 1:] = np.diag(sign(qd[3:]))
    return cols


def filtered_samples(model, q_m: np.ndarray, qd_m: np.ndarray, tau_m: np.ndarray, dt: float,
                     half_width: int, order: int = 4, decimate: int = 1,
                     coulomb: bool = True) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return regressors and B tau from measured positions, velocities and torques.

    The three records are sampled together (tau_m[k] applied from sample k). Every signal is
    smoothed by the same zero-phase Savitzky–Golay filter, accelerations are its first
    derivative of qd_m; then every ``decimate``-th sample is kept.

    :param q_m: positions, shape (samples, 3+n); :param qd_m: velocities, same shape
    :param tau_m: torques, shape (samples, 3+n)
    :param half_width: filter half width in samples (cut-off ~ 1/(half_width dt))
    :param coulomb: append :func:`coulomb_columns` (the estimate then has 1+n more entries)
    :returns: (regressors (m, 3+n, n_p), B tau (m, 3+n))
    """
    q_m, qd_m, tau_m = (np.asarray(v, dtype=float) for v in (q_m, qd_m, tau_m))
    if not q_m.shape == qd_m.shape == tau_m.shape:
        raise ValueError(f'filtered_samples: shapes differ: q {q_m.shape}, qd {qd_m.shape}, '
                         f'tau {tau_m.shape}')
    # tau_m[k] is held over [t_k, t_k+1): at t_k the torque is midway between two samples
    tau_m = np.vstack([tau_m[:1], 0.5 * (tau_m[1:] + tau_m[:-1])])
    smooth = savitzky_golay(half_width, order, 0, dt)
    diff = savitzky_golay(half_width, order, 1, dt)
    q_f, qd_f, tau_f = (zero_phase(v, smooth) for v in (q_m, qd_m, tau_m))
    qdd_f = zero_phase(qd_m, diff)
    if coulomb:
        # a discontinuous term: its columns are built at every sample and filtered like the
        # torques (a filtered regressor), not evaluated on the smoothed velocities
        c_f = zero_phase(np.array([coulomb_columns(model, q, v) for q, v in zip(q_m, qd_m)]),
                         smooth)
    ys, bs = [], []
    for k in range(0, q_f.shape[0], max(1, int(decimate))):
        y = model.regressor(q_f[k], qd_f[k], qdd_f[k])
        if coulomb:
            y = np.hstack([y, c_f[k]])
        ys.append(y)
        bs.append(model.input_matrix(q_f[k]) @ tau_f[k])
    return np.array(ys), np.array(bs)


def relative_residual(y: np.ndarray, b: np.ndarray, estimate: np.ndarray) -> np.ndarray:
    """Return, per channel, RMS(b - Y estimate) / RMS(b) over stacked samples (m, dof, n_p)."""
    res = b - np.einsum('kij,j->ki', y, estimate)
    scale = np.sqrt(np.mean(b ** 2, axis=0))
    return np.sqrt(np.mean(res ** 2, axis=0)) / np.maximum(scale, 1e-300)


class BatchResult(NamedTuple):
    """Result of :func:`batch_least_squares`."""

    estimate: np.ndarray       #: least-squares P_e, shape (n_p,) (minimum norm if rank-deficient)
    condition_number: float    #: column-scaled condition number of the stacked regressor
    excited: bool              #: condition number below the threshold
    residual_rms: float        #: RMS of b - Y P_e over the fitted rows
    validation_residual: float = float('inf')  #: worst channel's held-out relative residual
    converged: bool = False    #: excited and the held-out residual below the threshold


def batch_least_squares(y_stack: np.ndarray, b_stack: np.ndarray,
                        params: IdentificationParams,
                        scale: Optional[np.ndarray] = None) -> BatchResult:
    """
    Solve min ||Y P - b|| over a stacked trajectory.

    :param y_stack: regressors stacked, shape (rows, n_p) (or (samples, dof, n_p))
    :param b_stack: generalized inputs B tau stacked, shape (rows,) (or (samples, dof))
    :param scale: typical parameter magnitudes for the excitation check
        (:func:`scaled_condition_number`)
    :returns: estimate, condition number, excitation flag, residual
    """
    y = np.asarray(y_stack, dtype=float)
    b = np.asarray(b_stack, dtype=float)
    if y.ndim == 2:
        y, b = y[:, None, :], b.reshape(-1, 1)
    b = b.reshape(b.shape[0], -1)
    if y.shape[:2] != b.shape:
        raise ValueError(f'regressor rows {y.shape[:2]} and inputs {b.shape} differ')
    n_fit = y.shape[0] - int(round(params.validation_fraction * y.shape[0]))
    if n_fit < 1:
        raise ValueError(f'batch_least_squares: {y.shape[0]} samples leave none to fit with '
                         f'validation_fraction {params.validation_fraction}')
    y_fit = y[:n_fit].reshape(-1, y.shape[-1])
    b_fit = b[:n_fit].ravel()
    cond = scaled_condition_number(y_fit, scale)
    est, *_ = np.linalg.lstsq(y_fit, b_fit, rcond=None)
    res = float(np.sqrt(np.mean((y_fit @ est - b_fit) ** 2))) if b_fit.size else 0.0
    excited = bool(cond <= params.max_condition_number)
    if n_fit < y.shape[0]:
        val = float(np.max(relative_residual(y[n_fit:], b[n_fit:], est)))
    else:
        val = float('inf')
    return BatchResult(est, cond, excited, res, val,
                       excited and val <= params.max_validation_residual)


class RecursiveLeastSquares:
    """
    Online RLS with forgetting factor; one update per sample (a block of dof equations).

    :param n_params: number of grouped parameters
    :param params: forgetting factor, initial covariance, excitation and convergence thresholds
    :param initial: initial estimate (default zero)
    :param scale: typical parameter magnitudes for the excitation check (default: the
        initial estimate when given and nonzero, else unit-norm columns)
    """

    def __init__(self, n_params: int, params: IdentificationParams,
                 initial: Optional[np.ndarray] = None, scale: Optional[np.ndarray] = None):
        self.params = params
        self.n = int(n_params)
        if scale is None and initial is not None and np.all(np.asarray(initial) != 0.0):
            scale = np.abs(np.asarray(initial, dtype=float))
        self.scale = None if scale is None else np.asarray(scale, dtype=float)
        self.reset(initial)

    def reset(self, initial: Optional[np.ndarray] = None) -> None:
        """Restart from ``initial`` with covariance P0 = p0 I."""
        self.estimate = (np.zeros(self.n) if initial is None
                         else np.array(initial, dtype=float).reshape(self.n))
        self.covariance = self.params.initial_covariance * np.eye(self.n)
        self.information = np.zeros((self.n, self.n))
        self.samples = 0
        self._held_out = deque(maxlen=self.params.validation_samples)

    def update(self, y: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Fuse one sample: Y (dof, n_p) and b = B tau (dof,); return the new estimate."""
        y = np.atleast_2d(np.asarray(y, dtype=float))
        b = np.atleast_1d(np.asarray(b, dtype=float))
        lam = self.params.forgetting_factor
        p = self.covariance
        py = p @ y.T
        gain = np.linalg.solve(lam * np.eye(y.shape[0]) + y @ py, py.T).T
        old = self.estimate
        prior = b - y @ old                     # residual on a sample not yet fused
        self._held_out.append((prior, b))
        self.estimate = old + gain @ prior
        p = (p - gain @ py.T) / lam
        self.covariance = 0.5 * (p + p.T)
        self.information = lam * self.information + y.T @ y
        self.samples += 1
        return self.estimate

    @property
    def validation_residual(self) -> float:
        """Return the worst channel's RMS a-priori residual / RMS b over the recent samples."""
        if not self._held_out:
            return float('inf')
        res = np.array([r for r, _ in self._held_out])
        b = np.array([v for _, v in self._held_out])
        scale = np.sqrt(np.mean(b ** 2, axis=0))
        return float(np.max(np.sqrt(np.mean(res ** 2, axis=0)) / np.maximum(scale, 1e-300)))

    @property
    def condition_number(self) -> float:
        """Return the column-scaled condition number of the (forgetting-weighted) data so far."""
        return _information_condition(self.information, self.scale)

    @property
    def excited(self) -> bool:
        """Return whether the data so far determine every parameter."""
        return self.condition_number <= self.params.max_condition_number

    @property
    def converged(self) -> bool:
        """Return True only with enough samples, excitation and small held-out residuals."""
        return (self.samples >= max(self.params.min_samples, self.params.validation_samples)
                and self.excited
                and self.validation_residual <= self.params.max_validation_residual)
