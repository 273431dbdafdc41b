# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
r"""
Kinetic energy of a planar chain of rigid links, written in absolute link angles.

Both the fixed-base arm and the mobile manipulator are planar chains. Their dynamics have a
compact closed form in the *absolute* angles :math:`\phi_j` (angle of link :math:`j` in the
world) rather than the relative joint angles. Link :math:`i` has its centre of mass at

.. math::

    p_{ci} = p_0 + \sum_{j<i} l_j u(\phi_j) + l_{ci} u(\phi_i),
    \qquad u(\phi) = (\cos\phi, \sin\phi),

so its kinetic energy is a quadratic form whose coefficients are the constants

.. math::

    K_j = m_j l_{cj} + l_j \sum_{i>j} m_i, \qquad
    G_{jj} = m_j l_{cj}^2 + l_j^2 \sum_{i>j} m_i, \qquad
    G_{jk} = l_j K_k \ (j<k),

giving :math:`H_{jk}(\phi) = G_{jk}\cos(\phi_j-\phi_k) + \delta_{jk} I_j` (angle block) and
:math:`K_j u^\perp(\phi_j)` (coupling with the translation of :math:`p_0`). Lagrange's equations
then give the velocity terms :math:`n_j = \sum_k G_{jk}\sin(\phi_j-\phi_k)\dot\phi_k^2` for the
angles and :math:`-\sum_j K_j \dot\phi_j^2 u(\phi_j)` for the translation. The relative
coordinates are a constant linear map of the absolute ones, :math:`\dot s = T \dot q`, hence
:math:`M_q = T^T M_s T`, :math:`C_q = T^T C_s T`.

Pure functions over plain floats; the classes in :mod:`omni_mm.models.arm` and
:mod:`omni_mm.models.mobile_manipulator` precompute the constants once.
"""

from typing import Sequence, Tuple

import numpy as np


def chain_constants(lengths: Sequence[float], masses: Sequence[float],
                    com: Sequence[float]) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return the constants ``K`` (shape (n,)) and ``G`` (shape (n, n), symmetric) of a chain.

    :param lengths: link lengths l_j, m
    :param masses: link masses m_j, kg (a massless link, e.g. the arm mount offset, has 0)
    :param com: distance of each link's centre of mass from its proximal joint l_cj, m
    """
    lengths = np.asarray(lengths, dtype=float)
    masses = np.asarray(masses, dtype=float)
    com = np.asarray(com, dtype=float)
    n = lengths.size
    # mass carried beyond link j (links j+1..n-1)
    beyond = np.array([masses[j + 1:].sum() for j in range(n)])
    k = masses * com + lengths * beyond
    g = np.zeros((n, n))
    for j in range(n):
        g[j, j] = masses[j] * com[j] ** 2 + lengths[j] ** 2 * beyond[j]
        for i in range(j + 1, n):
            g[j, i] = g[i, j] = lengths[j] * k[i]
    return k, g


def cumulative_map(n_prefix: int, n_angles: int) -> np.ndarray:
    """
    Return T with s = T q for q = (prefix coordinates, theta_0, dq_1, ..., dq_{m-1}).

    The first ``n_prefix`` coordinates (the base translation x, y) map to themselves; the
    following ``n_angles`` relative angles map to absolute angles by a running sum.
    """
    size = n_prefix + n_angles
    t = np.zeros((size, size))
    t[:n_prefix, :n_prefix] = np.eye(n_prefix)
    t[n_prefix:, n_prefix:] = np.tril(np.ones((n_angles, n_angles)))
    return t
