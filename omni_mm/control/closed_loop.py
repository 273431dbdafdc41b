# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Closed-loop runs of the control laws with the robot models, without ROS.

What the tests, the figures (``scripts/make_control_figures.py``) and the benchmark share: a
reference trajectory for the end effector, a minimal ultrasonic ring over circular obstacles
(a stand-in for the simulator's sensor model, :mod:`omni_mm.world`, which the control laws must
not depend on: ideal rays, no cone, no noise), and kinematic / dynamic plant loops that record
every signal.
"""

import math
from typing import Callable, Dict, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from omni_mm.control.obstacle_force import obstacle_force
from omni_mm.control.params import ObstacleForceParams
from omni_mm.control.pipeline import Reference, WholeBodyController
from omni_mm.models import integrator


class Circle(NamedTuple):
    """A circular obstacle."""

    x: float
    y: float
    radius: float


class Ring(NamedTuple):
    """An ideal ring of range sensors on the platform rim."""

    count: int = 16
    mount_radius_m: float = 0.3
    max_range_m: float = 3.0

    @property
    def bearings(self) -> np.ndarray:
        """Return the sensor bearings in the platform frame, rad."""
        return 2.0 * math.pi * np.arange(self.count) / self.count


def ring_ranges(pose: Sequence[float], circles: Sequence[Circle], ring: Ring) -> np.ndarray:
    """
    Ray-cast every sensor of the ring against the circles; inf when nothing is in range.

    :param pose: platform (x, y, theta)
    """
    x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
    out = np.full(ring.count, np.inf)
    ang = ring.bearings + th
    dx, dy = np.cos(ang), np.sin(ang)
    sx, sy = x + ring.mount_radius_m * dx, y + ring.mount_radius_m * dy
    for c in circles:
        ox, oy = sx - c.x, sy - c.y
        b = ox * dx + oy * dy
        cc = ox * ox + oy * oy - c.radius ** 2
        disc = b * b - cc
        hit = disc >= 0.0
        t = -b - np.sqrt(np.where(hit, disc, 0.0))
        t = np.where(cc < 0.0, 0.0, t)     # sensor inside the obstacle: zero range
        ok = hit & (t >= 0.0) & (t <= ring.max_range_m)
        out = np.where(ok & (t < out), t, out)
    return out


def clearance(pose: Sequence[float], circles: Sequence[Circle], body_radius: float) -> float:
    """Return the smallest distance between the platform footprint and an obstacle, m."""
    if not circles:
        return float('inf')
    return min(math.hypot(pose[0] - c.x, pose[1] - c.y) - c.radius - body_radius
               for c in circles)


def numeric_derivatives(f: Callable[[float], np.ndarray], t: float,
                        h: float = 1e-4) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return f(t), f'(t), f''(t) by central differences."""
    f0, fp, fm = np.asarray(f(t)), np.asarray(f(t + h)), np.asarray(f(t - h))
    return f0, (fp - fm) / (2.0 * h), (fp - 2.0 * f0 + fm) / (h * h)


class PathReference:
    """
    End-effector path with the platform yaw along the path and the arm placement fixed.

    The path is ``p(t) = start + (speed t, amplitude sin(2 pi t / period))`` (a straight line when
    the amplitude is 0). The platform yaw follows the path heading (or stays ``yaw`` when
    ``follow_heading`` is false) and the platform stays at ``ee_in_base`` behind the end
    effector, expressed in the platform frame. A 3-link arm gets the orientation
    ``yaw + ee_yaw_in_base``.
    """

    def __init__(self, start: Sequence[float], speed: float, amplitude: float = 0.0,
                 period: float = 10.0, ee_in_base: Sequence[float] = (0.68, 0.0),
                 yaw: float = 0.0, follow_heading: bool = True, n_task: int = 2,
                 ee_yaw_in_base: float = 0.0, ramp_s: float = 1.0):
        self.start = np.asarray(start, dtype=float)
        self.speed, self.amplitude, self.period = float(speed), float(amplitude), float(period)
        self.ee_in_base = np.asarray(ee_in_base, dtype=float)
        self.yaw, self.follow = float(yaw), bool(follow_heading)
        self.n_task, self.ee_yaw = int(n_task), float(ee_yaw_in_base)
        self.ramp = float(ramp_s)

    def _s(self, t: float) -> float:
        # arc parameter with a smooth (cubic) start, so the reference acceleration is bounded
        if t <= 0.0:
            return 0.0
        if t >= self.ramp:
            return t - 0.5 * self.ramp
        return t ** 3 / self.ramp ** 2 - t ** 4 / (2.0 * self.ramp ** 3)

    def position(self, t: float) -> np.ndarray:
        """Return the end-effector path point at time t."""
        s = self._s(t)
        return self.start + np.array([self.speed * s,
                                      self.amplitude * math.sin(2.0 * math.pi * s / self.period)])

    def heading(self, t: float) -> float:
        """Return the platform yaw reference at time t."""
        if not self.follow:
            return self.yaw
        s = self._s(t) + 1e-9
        w = 2.0 * math.pi / self.period
        dy = self.amplitude * w * math.cos(w * s)
        return self.yaw + math.atan2(dy, self.speed)

    def _offset(self, t: float) -> np.ndarray:
        th = self.heading(t)
        c, s = math.cos(th), math.sin(th)
        b = self.ee_in_base
        return -np.array([c * b[0] - s * b[1], s * b[0] + c * b[1]])

    def _ee(self, t: float) -> np.ndarray:
        p = self.position(t)
        if self.n_task == 3:
            return np.array([p[0], p[1], self.heading(t) + self.ee_yaw])
        return p

    def __call__(self, t: float) -> Reference:
        """Return the :class:`Reference` at time t."""
        x, xd, xdd = numeric_derivatives(self._ee, t)
        th = numeric_derivatives(lambda u: np.array([self.heading(u)]), t)
        off = np.vstack(numeric_derivatives(self._offset, t))
        return Reference(x, xd, xdd, (float(th[0][0]), float(th[1][0]), float(th[2][0])), off)


def initial_configuration(model, ref: Reference, q_arm: Sequence[float]) -> np.ndarray:
    """Return q placing the platform so the arm at ``q_arm`` puts the end effector on ref."""
    th = ref.theta_d[0] if isinstance(ref.theta_d, tuple) else float(ref.theta_d or 0.0)
    q = np.concatenate([[0.0, 0.0, th], np.asarray(q_arm, dtype=float)])
    p = model.end_effector(q)
    q[0:2] = np.asarray(ref.x_d[:2]) - p[:2]
    return q


class Run(NamedTuple):
    """Recorded signals of a closed-loop run (arrays over time)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    ee: np.ndarray
    x_d: np.ndarray
    x_r: np.ndarray
    f_obs: np.ndarray
    impedance: np.ndarray
    clearance: np.ndarray
    tau: np.ndarray
    axle_speeds: np.ndarray
    singular: np.ndarray
    saturated: np.ndarray
    closest: np.ndarray


def simulate(model, controller: WholeBodyController, reference: Callable[[float], Reference],
             q0: np.ndarray, duration_s: float, dt: float, mode: str = 'kinematic',
             circles: Sequence[Circle] = (), ring: Ring = Ring(),
             obstacle: Optional[ObstacleForceParams] = None, body_radius: float = 0.3,
             plant=None, sonar_every: int = 1, qd0: Optional[np.ndarray] = None,
             f_wrist: Optional[Callable[[float, np.ndarray], np.ndarray]] = None) -> Run:
    """
    Run the controller against the model for ``duration_s``.

    ``kinematic``/``comply``: the joint rates are applied exactly (q += q̇ dt, an ideal
    velocity-controlled robot, chapter III). ``dynamic``: the torques drive ``plant``
    (default: the model) through the RK4 integrator, held over dt (chapter IV).

    :param obstacle: force law (default: the controller's ``params.obstacle``)
    :param sonar_every: a new scan every this many steps (the force is held in between)
    :param f_wrist: optional callable (t, q) -> wrist force (comply mode)
    """
    obstacle = controller.params.obstacle if obstacle is None else obstacle
    plant = model if plant is None else plant
    steps = int(round(duration_s / dt))
    n = model.n_dof
    q = np.array(q0, dtype=float)
    qd = np.zeros(n) if qd0 is None else np.array(qd0, dtype=float)
    controller.reset(q)
    rec: Dict[str, list] = {k: [] for k in Run._fields}
    force = np.zeros(2)
    closest = float('inf')
    base = model.base
    for k in range(steps + 1):
        t = k * dt
        if circles and k % sonar_every == 0:
            res = obstacle_force(ring_ranges(q[:3], circles, ring), ring.bearings, q[2],
                                 obstacle)
            force, closest = res.force_world, res.closest_m
        ref = reference(t)
        fw = None if f_wrist is None else f_wrist(t, q)
        out = controller.step(t, q, qd, ref, force, dt, mode, fw, closest)
        rec['t'].append(t)
        rec['q'].append(q.copy())
        rec['qd'].append(qd.copy())
        rec['ee'].append(model.end_effector(q))
        rec['x_d'].append(np.asarray(ref.x_d, dtype=float))
        rec['x_r'].append(out.x_r)
        rec['f_obs'].append(force.copy())
        rec['impedance'].append(out.impedance)
        rec['clearance'].append(clearance(q, circles, body_radius))
        rec['tau'].append(np.zeros(n) if out.tau is None else out.tau)
        rec['axle_speeds'].append(base.wheel_speeds(float(q[2]), qd[:3]))
        rec['singular'].append(out.singular)
        rec['saturated'].append(out.saturated)
        rec['closest'].append(closest)
        if k == steps:
            break
        if mode == 'dynamic':
            q, qd = integrator.step(plant, q, qd, out.tau, dt)
        else:
            qd = out.qd_cmd
            q = q + qd * dt
    return Run(**{k: np.array(v) for k, v in rec.items()})


def tracking_error(run: Run) -> np.ndarray:
    """Return |p_E - X_d| (position only) over time, m."""
    return np.linalg.norm(run.ee[:, :2] - run.x_d[:, :2], axis=1)
