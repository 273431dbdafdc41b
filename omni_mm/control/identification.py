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
"""

from typing import NamedTuple, Optional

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


class BatchResult(NamedTuple):
    """Result of :func:`batch_least_squares`."""

    estimate: np.ndarray       #: least-squares P_e, shape (n_p,) (minimum norm if rank-deficient)
    condition_number: float    #: column-scaled condition number of the stacked regressor
    excited: bool              #: condition number below the threshold
    residual_rms: float        #: RMS of b - Y P_e over all rows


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
    b = np.asarray(b_stack, dtype=float).ravel()
    y = y.reshape(-1, y.shape[-1])
    if y.shape[0] != b.shape[0]:
        raise ValueError(f'regressor rows {y.shape[0]} and inputs {b.shape[0]} differ')
    cond = scaled_condition_number(y, scale)
    est, *_ = np.linalg.lstsq(y, b, rcond=None)
    res = float(np.sqrt(np.mean((y @ est - b) ** 2))) if b.size else 0.0
    return BatchResult(est, cond, bool(cond <= params.max_condition_number), res)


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
        self.last_change = float('inf')

    def update(self, y: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Fuse one sample: Y (dof, n_p) and b = B tau (dof,); return the new estimate."""
        y = np.atleast_2d(np.asarray(y, dtype=float))
        b = np.atleast_1d(np.asarray(b, dtype=float))
        lam = self.params.forgetting_factor
        p = self.covariance
        py = p @ y.T
        gain = np.linalg.solve(lam * np.eye(y.shape[0]) + y @ py, py.T).T
        old = self.estimate
        self.estimate = old + gain @ (b - y @ old)
        p = (p - gain @ py.T) / lam
        self.covariance = 0.5 * (p + p.T)
        self.information = lam * self.information + y.T @ y
        self.samples += 1
        scale = max(float(np.linalg.norm(self.estimate)), 1e-12)
        self.last_change = float(np.linalg.norm(self.estimate - old)) / scale
        return self.estimate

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
        """Return True only with enough samples, excitation and a small last change."""
        return (self.samples >= self.params.min_samples and self.excited
                and self.last_change <= self.params.convergence_tolerance)
