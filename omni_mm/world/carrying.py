# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
r"""
Objects (bars) and carrying: grasp points, spring–damper attachment, lifted rigid body.

A bar needing N carriers has N grasp points evenly spaced along it, both ends included (the
centre when N = 1). A grasping end effector is tied to its grasp point by a stiff spring–damper

.. math::

    F_{ee} = k (p_g - p_{ee}) + c (\dot p_g - \dot p_{ee}),

the force the object exerts on the end effector (the wrist wrench); the object feels
:math:`-F_{ee}` at the grasp point. While fewer than N robots hold it the bar lies on the floor
(anchored: :math:`\dot p_g = 0`), so one robot alone cannot drag a two-carrier bar. With N
holders it is lifted and becomes a planar rigid body (x, y, yaw) of mass m and inertia
:math:`m L^2 / 12`, integrated with semi-implicit Euler at the physics step. The internal force
is the largest part of a holder's force that does not accelerate the bar:
:math:`\max_k |f_k - \frac{1}{N}\sum_j f_j|` (≈ 0 at rest or in common motion, > 0 when the
holders pull apart or squeeze).
"""

import math
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from omni_mm.world.scenario import ObjectSpec


class Bar:
    """One bar: its pose and velocity, who holds which grasp point, delivery."""

    def __init__(self, spec: ObjectSpec) -> None:
        """Place the bar on the floor at its scenario pose."""
        self.spec = spec
        self.id = spec.id
        self.pose = np.array(spec.pose, dtype=float)
        self.vel = np.zeros(3)
        self.holders: List[Optional[str]] = [None] * spec.carriers
        self.lifted = False
        self.delivered = False
        self.delivery_time_s: Optional[float] = None
        self.internal_force_n = 0.0
        self.inertia = spec.mass_kg * spec.length_m ** 2 / 12.0
        n = spec.carriers
        self.offsets = (np.linspace(-0.5, 0.5, n) * spec.length_m if n > 1 else np.zeros(1))

    def grasp_points(self) -> np.ndarray:
        """Return the grasp points in ``map``, shape (N, 2)."""
        u = np.array([math.cos(self.pose[2]), math.sin(self.pose[2])])
        return self.pose[None, :2] + self.offsets[:, None] * u[None, :]

    def grasp_point_velocities(self) -> np.ndarray:
        """Return the grasp point velocities (zero while on the floor), shape (N, 2)."""
        if not self.lifted:
            return np.zeros((len(self.offsets), 2))
        u_perp = np.array([-math.sin(self.pose[2]), math.cos(self.pose[2])])
        return self.vel[None, :2] + self.vel[2] * self.offsets[:, None] * u_perp[None, :]

    def holder_count(self) -> int:
        """Return how many grasp points are held."""
        return sum(h is not None for h in self.holders)

    def update_lift(self) -> None:
        """Lift when every grasp point is held; drop (anchor, stop) as soon as one is free."""
        full = self.holder_count() == len(self.holders)
        if full and not self.lifted:
            self.lifted = True
            self.vel[:] = 0.0
        elif not full and self.lifted:
            self.lifted = False
            self.vel[:] = 0.0

    def spring_forces(self, ee: Dict[str, np.ndarray], ee_vel: Dict[str, np.ndarray],
                      stiffness: float, damping: float) -> Dict[str, np.ndarray]:
        """
        Return the force on each holder's end effector, N, in ``map``.

        :param ee: end-effector position per holder id, (2,)
        :param ee_vel: end-effector velocity per holder id, (2,)
        """
        pts = self.grasp_points()
        vel = self.grasp_point_velocities()
        out = {}
        for k, rid in enumerate(self.holders):
            if rid is not None:
                out[rid] = stiffness * (pts[k] - ee[rid]) + damping * (vel[k] - ee_vel[rid])
        return out

    def integrate(self, forces: Dict[str, np.ndarray], dt: float, damping: float) -> None:
        """Advance a lifted bar by ``dt`` under the reactions ``-F_ee`` of its holders."""
        pts = self.grasp_points()
        f_obj = [-forces[rid] if rid in forces else np.zeros(2) for rid in self.holders]
        self.internal_force_n = internal_force(f_obj)
        if not self.lifted:
            return
        f = np.sum(f_obj, axis=0) - damping * self.vel[:2]
        rel = pts - self.pose[None, :2]
        torque = sum(float(r[0] * fk[1] - r[1] * fk[0]) for r, fk in zip(rel, f_obj))
        torque -= damping * self.spec.length_m ** 2 / 12.0 * self.vel[2]
        self.vel[:2] += dt * f / self.spec.mass_kg
        self.vel[2] += dt * torque / self.inertia
        self.pose += dt * self.vel

    def to_dict(self) -> dict:
        """Return the bar's part of ``world_state``."""
        pts = self.grasp_points()
        return {
            'id': self.id, 'pose': [float(v) for v in self.pose],
            'length_m': self.spec.length_m, 'mass_kg': self.spec.mass_kg,
            'carriers': self.spec.carriers, 'lifted': self.lifted,
            'delivered': self.delivered, 'delivery_time_s': self.delivery_time_s,
            'internal_force_n': float(self.internal_force_n),
            'grasp_points': [[float(p[0]), float(p[1])] for p in pts],
            'holders': list(self.holders),
            'carried_by': [h for h in self.holders if h is not None],
        }


def internal_force(forces: List[np.ndarray]) -> float:
    """Return ``max_k |f_k - mean(f)|``: the largest force part that does not move the bar."""
    if len(forces) < 2:
        return 0.0
    f = np.asarray(forces, dtype=float)
    return float(np.linalg.norm(f - f.mean(axis=0), axis=1).max())


def nearest_grasp_point(bars: Sequence[Bar], point: np.ndarray
                        ) -> Tuple[Optional[Tuple[Bar, int]], float, float]:
    """
    Return the free grasp point nearest ``point`` and how far the nearest taken one is.

    :returns: ``((bar, index) or None, its distance, the nearest taken point's distance)``;
        distances in m, ``inf`` when there is no such point
    """
    best, best_d, nearest_taken = None, math.inf, math.inf
    for bar in bars:
        for k, p in enumerate(bar.grasp_points()):
            d = float(np.linalg.norm(p - point))
            if bar.holders[k] is not None:
                nearest_taken = min(nearest_taken, d)
            elif d < best_d:
                best, best_d = (bar, k), d
    return best, best_d, nearest_taken
