# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The robots of one arm variant advanced together through a world step.

:class:`RobotBatch` stacks the state, references and commands of the robots that share an arm
(``q`` and ``qd`` as (N, n) arrays), servoes them to their references (or applies their
efforts), saturates the torques and integrates them with the batched closed forms of
:class:`~omni_mm.models.mobile_manipulator.MobileManipulator`; a batch smaller than
:data:`ROWWISE_BELOW` goes row by row through the scalar closed forms instead.
:func:`ramp_reference` is the actuator layer's rate limit on a servo reference.
:class:`~omni_mm.world.world.World` builds the batches at the start of each step and writes
them back to its robots at the end.
"""

import math
from typing import Dict, List, Tuple, TYPE_CHECKING

import numpy as np

from omni_mm.models import integrator
from omni_mm.world.params import WorldParams

if TYPE_CHECKING:  # pragma: no cover
    from omni_mm.world.world import World


def ramp_reference(p: WorldParams, ref: List[float], des: List[float],
                   dt: float) -> Tuple[List[float], List[float]]:
    """Return the reference rate-limited toward ``des`` over ``dt``, and its acceleration."""
    # plain floats: numpy's per-call overhead on 5-element arrays cost more than the maths
    delta = [d - r for d, r in zip(des, ref)]
    lin = math.hypot(delta[0], delta[1])
    cap = p.max_linear_accel_mps2 * dt
    scale = min(1.0, cap / lin) if lin > 0 else 0.0
    ang = p.max_angular_accel_radps2 * dt
    joint = p.max_joint_accel_radps2 * dt
    step = [delta[0] * scale, delta[1] * scale, min(max(delta[2], -ang), ang)]
    step += [min(max(v, -joint), joint) for v in delta[3:]]
    return [r + v for r, v in zip(ref, step)], [v / dt for v in step]


#: a batch of fewer robots is advanced row by row through the scalar closed forms, whose
#: plain-float arithmetic costs less than numpy's per-call overhead at that size (measured:
#: bench/bench_simulator.py prints both paths)
ROWWISE_BELOW = 5


class RobotBatch:
    """
    The robots of one arm variant during a world step, their state stacked as (N, n) arrays.

    Built from the robots at the start of :meth:`World.step` (so a state set on a
    :class:`Robot` between steps is taken), advanced sub-step by sub-step, and written back
    to the robots by :meth:`scatter` (each robot's arrays become rows of the batch's).
    """

    def __init__(self, world: 'World', rows: np.ndarray, targets) -> None:
        """Stack the state, references and commands of the robots ``rows`` of ``world``."""
        self.world = world
        self.rows = rows
        self.robots = [world.robots[i] for i in rows]
        first = self.robots[0]
        self.model = first.model
        p = world.params
        n_arm = first.n_arm
        lim = first.limits
        self.gains = np.array([p.servo_gain_platform_per_s] * 3
                              + [p.servo_gain_arm_per_s] * n_arm)
        self.limit = np.array([lim.max_axle_torque_nm] * 3 + [lim.max_joint_torque_nm] * n_arm)
        self.q = np.array([r.q for r in self.robots], dtype=float)
        self.qd = np.array([r.qd for r in self.robots], dtype=float)
        self.ref = np.array([r.ref for r in self.robots], dtype=float)
        self.axles = np.array([r.axles for r in self.robots], dtype=float)
        des = [targets[i][0] for i in rows]
        self.servo = np.array([d is not None for d in des])
        self.all_servo = bool(self.servo.all())
        zero = np.zeros(first.n_dof)
        self.des = np.array([zero if d is None else d for d in des])
        self.effort = None if self.all_servo else \
            np.array([r.effort_cmd for r in self.robots], dtype=float)
        self.grasping = [k for k, r in enumerate(self.robots) if r.grasp is not None]
        self.tau = np.zeros_like(self.q)
        self.f_ee = np.zeros((len(rows), 2))
        self.axle_rates = np.zeros((len(rows), 3))
        self.rowwise = len(rows) < world.rowwise_below
        self._lin_acc = p.max_linear_accel_mps2
        self._ang_acc = p.max_angular_accel_radps2
        self._joint_acc = p.max_joint_accel_radps2

    def end_effectors(self, ee: Dict[str, np.ndarray], ee_vel: Dict[str, np.ndarray]) -> None:
        """Add the end-effector position and velocity of each grasping robot, by id."""
        if not self.grasping:
            return
        q, qd = self.q[self.grasping], self.qd[self.grasping]
        pos = self.model.end_effector_batch(q)
        vel = self.model.ee_velocity_batch(q, qd)
        for k, row in enumerate(self.grasping):
            rid = self.robots[row].id
            ee[rid] = pos[k, :2]
            ee_vel[rid] = vel[k]

    def ramp(self, dt: float) -> np.ndarray:
        """Rate-limit the servo references toward the targets; return the reference accel."""
        delta = self.des - self.ref
        lin = np.hypot(delta[:, 0], delta[:, 1])
        cap = self._lin_acc * dt
        scale = np.minimum(1.0, np.divide(cap, lin, out=np.zeros_like(lin), where=lin > 0.0))
        step = np.empty_like(delta)
        step[:, :2] = delta[:, :2] * scale[:, None]
        ang = self._ang_acc * dt
        joint = self._joint_acc * dt
        step[:, 2] = np.clip(delta[:, 2], -ang, ang)
        step[:, 3:] = np.clip(delta[:, 3:], -joint, joint)
        if self.all_servo:
            self.ref = self.ref + step
        else:
            self.ref = np.where(self.servo[:, None], self.ref + step, self.ref)
        return step / dt

    def advance(self, dt: float, forces: Dict[str, np.ndarray]) -> None:
        """Servo (or apply the efforts), saturate and integrate every robot by ``dt``."""
        if self.rowwise:
            self._advance_rows(dt, forces)
            return
        ref_acc = self.ramp(dt)
        qdd = self.gains * (self.ref - self.qd) + ref_acc
        tau = self.model.inverse_dynamics_batch(self.q, self.qd, qdd)
        if not self.all_servo:
            tau = np.where(self.servo[:, None], tau, self.effort)
        self.tau = np.clip(tau, -self.limit, self.limit)
        f_ext = None
        self.f_ee = np.zeros((len(self.rows), 2))
        if forces and self.grasping:
            for row in self.grasping:
                f = forces.get(self.robots[row].id)
                if f is not None:
                    self.f_ee[row] = f
            f_ext = self.model.ee_force_to_generalized_batch(self.q, self.f_ee)
        self.q, self.qd = integrator.step_batch(self.model, self.q, self.qd, self.tau, dt,
                                                f_ext, self.world.params.integrator)
        self.axle_rates = self.model.wheel_speeds_batch(self.q, self.qd)
        self.axles = self.axles + dt * self.axle_rates

    def _advance_rows(self, dt: float, forces: Dict[str, np.ndarray]) -> None:
        """Do what :meth:`advance` does, one robot at a time through the scalar model."""
        model, p = self.model, self.world.params
        gains = self.gains.tolist()
        limit = self.limit.tolist()
        for k, robot in enumerate(self.robots):
            q, qd = self.q[k], self.qd[k]
            if self.servo[k]:
                ref, ref_acc = ramp_reference(p, self.ref[k].tolist(), self.des[k].tolist(), dt)
                self.ref[k] = ref
                qdd = [g * (r - v) + a for g, r, v, a in zip(gains, ref, qd.tolist(), ref_acc)]
                tau = model.inverse_dynamics(q, qd, qdd).tolist()
            else:
                tau = self.effort[k].tolist()
            tau = np.array([min(max(v, -lim), lim) for v, lim in zip(tau, limit)])
            f = forces.get(robot.id) if self.grasping else None
            f_ext = None
            if f is not None:
                self.f_ee[k] = f
                f_ext = model.ee_force_to_generalized(q, f)
            else:
                self.f_ee[k] = 0.0
            q, qd = integrator.step(model, q, qd, tau, dt, f_ext=f_ext, method=p.integrator)
            self.q[k] = q
            self.qd[k] = qd
            self.tau[k] = tau
            rates = model.base.wheel_speeds(q[2], qd[:3])
            self.axle_rates[k] = rates
            self.axles[k] += dt * rates

    def scatter(self) -> None:
        """Write the batch's state back to its robots (as rows of the batch's arrays)."""
        for k, r in enumerate(self.robots):
            r.q = self.q[k]
            r.qd = self.qd[k]
            r.tau = self.tau[k]
            r.f_ee = self.f_ee[k]
            r.axles = self.axles[k]
            r.axle_rates = self.axle_rates[k]
            if self.servo[k]:
                r.ref = self.ref[k]
