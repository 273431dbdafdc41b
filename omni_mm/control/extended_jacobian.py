# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
r"""
Whole-body inverse kinematics with additional tasks (thesis §III.3.2, appendix A).

Main task: the end-effector position :math:`p_E` (2-D; with a 3-link arm also the orientation
:math:`\phi_E`). Additional tasks (``IkParams.additional_tasks``):

============================  =====================================  ======================
task                          value                                  reference
============================  =====================================  ======================
``platform_yaw``              :math:`\vartheta`                      :math:`\vartheta_d(t)`
``platform_offset``           :math:`(x, y) - p_E` (world frame)     desired placement
``manipulability_q2``         :math:`q_2`                            :math:`\pm\pi/2` (max w)
``joint_q1``                  :math:`q_1`                            ``joint_q1_rad``
``obstacle_distance``         :math:`(x, y) - p_E` (world frame)     placement + :math:`d_p`
============================  =====================================  ======================

``obstacle_distance`` is the placement task whose reference is shifted by the platform's own
obstacle deviation :math:`d_p` (an impedance filter driven by the share
``obstacle_platform_share`` of :math:`F_{obs}`, :mod:`.pipeline`): the platform moves away
from the echoes while the end effector keeps its task, so the arm absorbs the deviation.

**Extended Jacobian** (Baillieul; Seraji's configuration control): stack the task Jacobians into a
square :math:`J_e(q)` and solve, at velocity level (closed-loop IK, drift-free),

.. math::  J_e \dot q = \dot x_d + K (x_d - x(q))

and at acceleration level :math:`J_e \ddot q = \ddot x_d + K_v(\dot x_d - J_e\dot q) +
K_p(x_d - x) - \dot J_e \dot q`.

**Pseudo-inverse + null space** (Liégeois): :math:`\dot q = J^+ \dot x_E + (I - J^+ J)\dot q_0`
with :math:`\dot q_0 = k_n w_m \nabla w(q) + w_t J_a^+(\dot x_a + K e_a)`: the gradient of the arm
manipulability plus the additional tasks, both only inside the null space of the main task.

**Arm joint wind-up.** With ``platform_yaw`` and ``platform_offset`` together, the tasks fix the
platform yaw only modulo :math:`2\pi` (its error is wrapped) and the arm's direction in the world
through the placement, so :math:`q_1` is fixed only modulo :math:`2\pi` too: each time the
wrapped yaw error makes the platform turn one way while the placement turns the arm the other,
:math:`q_1` gains a turn (the end effector and the platform end where they should, the arm
cable does not). The yaw error is therefore taken among :math:`e_0, e_0 \pm 2\pi` (all reach
the same yaw): the one whose predicted :math:`q_1 + \Delta\varphi - e` (:math:`\Delta\varphi`,
the turn of the placement vector still to go) is nearest a target :math:`q_1^*`; a longer
turn is taken only when it brings :math:`q_1` closer by more than a quarter turn (hysteresis), so
:math:`|q_1 - q_1^*| \le 5\pi/4` plus the transient tracking error. The target starts at
``joint_q1_rad`` (:meth:`WholeBodyIK.reset`) and accumulates the wrapped increments of the
winding the references ask for (the placement's world direction less :math:`\vartheta_d`): a yaw
ramp under a world-fixed placement winds :math:`q_1` as asked instead of being answered with a
full platform turn.

Both use the SVD: when the smallest singular value :math:`\sigma_{min}` drops below
``singular_threshold`` :math:`\epsilon` the inverse is damped (damped least squares with
:math:`\lambda^2 = \lambda_{max}^2 (1 - (\sigma_{min}/\epsilon)^2)`), the solution stays bounded
and the result reports ``singular``.
"""

import math
from typing import NamedTuple, Optional, Sequence, Tuple

import numpy as np

from omni_mm.control.params import IkParams, TASK_DIMENSIONS


#: the tasks whose value is the placement (x, y) - p_E
_PLACEMENT_TASKS = ('platform_offset', 'obstacle_distance')


class TaskReference(NamedTuple):
    """Stacked reference of every task (main first, then additional tasks in order)."""

    x: np.ndarray      #: task values, shape (m,)
    xd: np.ndarray     #: task rates, shape (m,)
    xdd: np.ndarray    #: task accelerations, shape (m,)


class IkResult(NamedTuple):
    """Result of a velocity- or acceleration-level solve."""

    value: np.ndarray      #: q_dot (velocity level) or q_ddot (acceleration level), (3+n,)
    singular: bool         #: the solved Jacobian's sigma_min is below the threshold
    sigma_min: float       #: smallest singular value of the solved Jacobian
    error: np.ndarray      #: task error x_d - x(q) (angles wrapped), shape (m,)


def wrap(angle):
    """Wrap angles to [-pi, pi)."""
    return (np.asarray(angle) + math.pi) % (2.0 * math.pi) - math.pi


def damped_solve(u: np.ndarray, s: np.ndarray, vt: np.ndarray, rhs: np.ndarray,
                 threshold: float, damping_max: float) -> np.ndarray:
    """Return the (damped) least-squares solution V S^+ U^T rhs of a factored Jacobian."""
    smin = s[-1] if s.size else 0.0
    if smin >= threshold:
        inv = 1.0 / s
    else:
        lam2 = damping_max ** 2 * (1.0 - (smin / threshold) ** 2)
        if lam2 > 0.0:
            inv = s / (s * s + lam2)
        else:
            # no damping allowed: truncated pseudo-inverse (directions with s = 0 dropped)
            safe = np.where(s > 1e-12, s, 1.0)
            inv = np.where(s > 1e-12, 1.0 / safe, 0.0)
    w = u.T @ rhs
    return vt.T @ (inv * w.T).T


class WholeBodyIK:
    """
    Inverse kinematics of a :class:`~omni_mm.models.mobile_manipulator.MobileManipulator`.

    :param model: whole-body model (``end_effector``, ``jacobian``, ``jacobian_dot``, ``arm``)
    :param params: method, additional tasks, gains, singularity handling
    :raises ValueError: when the extended method's Jacobian would not be square
    """

    def __init__(self, model, params: IkParams):
        self.model = model
        self.params = params
        self.n = model.n_dof
        self.n_main = model.n_task
        self.tasks = tuple(params.additional_tasks)
        self.m = self.n_main + sum(TASK_DIMENSIONS[t] for t in self.tasks)
        if params.method == 'extended' and self.m != self.n:
            raise ValueError(
                f'ik.additional_tasks: the extended Jacobian needs {self.n - self.n_main} '
                f'additional task rows for {self.n} joints, got {self.m - self.n_main} '
                f'({list(self.tasks)})')
        for t in self.tasks:
            if t == 'manipulability_q2' and model.n_arm < 2:
                raise ValueError('ik.additional_tasks: manipulability_q2 needs two joints')
        if 'platform_offset' in self.tasks and 'obstacle_distance' in self.tasks:
            raise ValueError('ik.additional_tasks: platform_offset and obstacle_distance both '
                             'set the placement; use one')
        # which stacked rows are angles (errors wrapped)
        angle = [False, False] + ([True] if self.n_main == 3 else [])
        for t in self.tasks:
            angle += [t not in _PLACEMENT_TASKS] * TASK_DIMENSIONS[t]
        self._angle_rows = np.array(angle)
        self._yaw_row = self._offset_row = None
        r = self.n_main
        for t in self.tasks:
            if t == 'platform_yaw':
                self._yaw_row = r
            elif t == 'platform_offset':
                self._offset_row = r
            r += TASK_DIMENSIONS[t]
        self._constant_rows = self._constant_jacobian_rows()
        self._offset_rows = []
        r = self.n_main
        for t in self.tasks:
            if t in _PLACEMENT_TASKS:
                self._offset_rows.append(r)
            r += TASK_DIMENSIONS[t]
        self.reset()

    def reset(self) -> None:
        """Forget the references' winding: q1 is next kept near ``joint_q1_rad`` itself."""
        self._implied_q1: Optional[float] = None
        self._q1_target = self.params.joint_q1_rad

    # ------------------------------------------------------------------------ task functions
    def _constant_jacobian_rows(self) -> np.ndarray:
        rows = np.zeros((self.m - self.n_main, self.n))
        r = 0
        for t in self.tasks:
            if t == 'platform_yaw':
                rows[r, 2] = 1.0
            elif t in _PLACEMENT_TASKS:
                rows[r, 0] = rows[r + 1, 1] = 1.0
            elif t == 'manipulability_q2':
                rows[r, 4] = 1.0
            elif t == 'joint_q1':
                rows[r, 3] = 1.0
            r += TASK_DIMENSIONS[t]
        return rows

    def task_value(self, q: np.ndarray, p_ee: Optional[np.ndarray] = None) -> np.ndarray:
        """Return the stacked task values x(q), shape (m,)."""
        p = self.model.end_effector(q) if p_ee is None else p_ee
        parts = [p]
        for t in self.tasks:
            if t == 'platform_yaw':
                parts.append(q[2:3])
            elif t in _PLACEMENT_TASKS:
                parts.append(q[0:2] - p[:2])
            elif t == 'manipulability_q2':
                parts.append(q[4:5])
            else:
                parts.append(q[3:4])
        return np.concatenate(parts)

    def task_jacobian(self, q: np.ndarray, j_ee: Optional[np.ndarray] = None) -> np.ndarray:
        """Return the stacked task Jacobian, shape (m, 3+n)."""
        j = self.model.jacobian(q) if j_ee is None else j_ee
        if not self.tasks:
            return j
        out = np.empty((self.m, self.n))
        out[:self.n_main] = j
        out[self.n_main:] = self._constant_rows
        for r in self._offset_rows:
            out[r:r + 2] -= j[:2]
        return out

    def task_jacobian_dot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Return the time derivative of the stacked task Jacobian along qd, shape (m, 3+n)."""
        jd = self.model.jacobian_dot(q, qd)
        out = np.zeros((self.m, self.n))
        out[:self.n_main] = jd
        for r in self._offset_rows:
            out[r:r + 2] = -jd[:2]
        return out

    def reference(self, x_ee: np.ndarray, xd_ee: np.ndarray, xdd_ee: np.ndarray,
                  q_hold: np.ndarray, theta_d: Optional[Sequence[float]] = None,
                  base_offset: Optional[Sequence[float]] = None,
                  platform_deviation: Optional[Sequence[Sequence[float]]] = None
                  ) -> TaskReference:
        """
        Stack the main-task reference with the additional tasks' references.

        :param x_ee: end-effector position (and orientation), shape (n_task,)
        :param xd_ee: its rate; :param xdd_ee: its acceleration
        :param q_hold: configuration whose yaw / offset / joints are held when no reference
            is given (typically the configuration at reset)
        :param theta_d: platform yaw reference: a number, or (theta, rate, acceleration)
        :param base_offset: desired (x, y) - p_E in the world: (2,), or (3, 2) rows of value,
            rate and acceleration
        :param platform_deviation: (3, 2) value, rate and acceleration added to the placement
            of the ``obstacle_distance`` task (the platform's obstacle deviation)
        """
        x, xd, xdd = [np.asarray(x_ee, float)], [np.asarray(xd_ee, float)], [
            np.asarray(xdd_ee, float)]
        for t in self.tasks:
            if t == 'platform_yaw':
                if theta_d is None:
                    v = (q_hold[2], 0.0, 0.0)
                else:
                    v = tuple(np.atleast_1d(np.asarray(theta_d, float))) + (0.0, 0.0)
                x.append(np.array(v[:1]))
                xd.append(np.array(v[1:2]))
                xdd.append(np.array(v[2:3]))
            elif t in _PLACEMENT_TASKS:
                if base_offset is None:
                    off = np.vstack([q_hold[0:2] - self.model.end_effector(q_hold)[:2],
                                     np.zeros(2), np.zeros(2)])
                else:
                    off = np.asarray(base_offset, float)
                    off = (np.vstack([off, np.zeros(2), np.zeros(2)]) if off.shape == (2,)
                           else off.reshape(3, 2))
                if t == 'obstacle_distance' and platform_deviation is not None:
                    off = off + np.asarray(platform_deviation, float).reshape(3, 2)
                x.append(off[0])
                xd.append(off[1])
                xdd.append(off[2])
            elif t == 'manipulability_q2':
                sign = 1.0 if q_hold[4] >= 0.0 else -1.0
                x.append(np.array([sign * self.params.manipulability_q2_rad]))
                xd.append(np.zeros(1))
                xdd.append(np.zeros(1))
            else:
                x.append(np.array([self.params.joint_q1_rad]))
                xd.append(np.zeros(1))
                xdd.append(np.zeros(1))
        return TaskReference(np.concatenate(x), np.concatenate(xd), np.concatenate(xdd))

    def task_error(self, ref: TaskReference, x: np.ndarray,
                   q: Optional[np.ndarray] = None) -> np.ndarray:
        """
        Return x_d - x with the angle rows wrapped.

        With q given and both ``platform_yaw`` and ``platform_offset`` tasks, the yaw error is
        the representative (modulo 2 pi) that keeps q1 nearest ``joint_q1_rad`` (module doc).
        """
        e = ref.x - x
        e[self._angle_rows] = wrap(e[self._angle_rows])
        if q is not None and self._yaw_row is not None and self._offset_row is not None \
                and self.model.n_arm >= 1:
            e[self._yaw_row] = self._unwound_yaw_error(q, ref, x, float(e[self._yaw_row]))
        return e

    def _unwound_yaw_error(self, q: np.ndarray, ref: TaskReference, x: np.ndarray,
                           e0: float) -> float:
        """Return e0, e0 - 2 pi or e0 + 2 pi: the one keeping q1 nearest its nominal."""
        r = self._offset_row
        now, want = x[r:r + 2], ref.x[r:r + 2]
        if math.hypot(now[0], now[1]) > 1e-6 and math.hypot(want[0], want[1]) > 1e-6:
            turn = float(wrap(math.atan2(want[1], want[0]) - math.atan2(now[1], now[0])))
        else:
            turn = 0.0
        # the winding the references themselves ask for: the wrapped increments of the
        # placement's world direction less the yaw reference's, accumulated tick by tick
        implied = (math.atan2(want[1], want[0]) if math.hypot(want[0], want[1]) > 1e-6
                   else 0.0) - float(ref.x[self._yaw_row])
        if self._implied_q1 is None:
            self._q1_target = self.params.joint_q1_rad
        else:
            self._q1_target += float(wrap(implied - self._implied_q1))
        self._implied_q1 = implied
        nominal = self._q1_target
        q1 = float(q[3])

        def distance(e: float) -> float:
            return abs(q1 + turn - e - nominal)

        best = min((e0 - 2.0 * math.pi, e0, e0 + 2.0 * math.pi), key=distance)
        return best if distance(best) < distance(e0) - 0.5 * math.pi else e0

    # -------------------------------------------------------------------------------- solves
    def _factor(self, j: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.linalg.svd(j, full_matrices=False)

    def manipulability_gradient(self, q: np.ndarray, step: float = 1e-6) -> np.ndarray:
        """Return the gradient of the arm manipulability w over q (arm rows only), (3+n,)."""
        grad = np.zeros(self.n)
        qa = np.array(q[3:], dtype=float)
        arm = self.model.arm
        for i in range(qa.size):
            hi, lo = qa.copy(), qa.copy()
            hi[i] += step
            lo[i] -= step
            grad[3 + i] = (arm.manipulability(hi) - arm.manipulability(lo)) / (2.0 * step)
        return grad

    def solve(self, q: np.ndarray, qd: np.ndarray, ref: TaskReference,
              level: str = 'velocity') -> Tuple[IkResult, IkResult]:
        """
        Solve the velocity level and, if asked, the acceleration level with one factoring.

        :param q: configuration, shape (3+n,)
        :param qd: joint rates (used at acceleration level), shape (3+n,)
        :param ref: stacked task reference (:meth:`reference`)
        :param level: 'velocity' or 'both'
        :returns: (velocity result, acceleration result or None)
        """
        p = self.params
        q = np.asarray(q, dtype=float)
        x = self.task_value(q)
        j_ext = self.task_jacobian(q)
        err = self.task_error(ref, x, q)
        rhs_v = ref.xd + p.position_gain_per_s * err
        rhs_a = None
        if level == 'both':
            qd = np.asarray(qd, dtype=float)
            rhs_a = (ref.xdd + p.kv_per_s * (ref.xd - j_ext @ qd) + p.kp_per_s2 * err
                     - self.task_jacobian_dot(q, qd) @ qd)
        if p.method == 'extended':
            u, s, vt = self._factor(j_ext)
            smin = float(s[-1])
            sing = smin < p.singular_threshold
            if rhs_a is None:
                vel = damped_solve(u, s, vt, rhs_v, p.singular_threshold, p.damping_max)
                return IkResult(vel, sing, smin, err), None
            both = damped_solve(u, s, vt, np.column_stack((rhs_v, rhs_a)),
                                p.singular_threshold, p.damping_max)
            return IkResult(both[:, 0], sing, smin, err), IkResult(both[:, 1], sing, smin, err)
        return self._solve_nullspace(q, qd, j_ext, err, rhs_v, rhs_a)

    def _solve_nullspace(self, q, qd, j_ext, err, rhs_v, rhs_a):
        p = self.params
        k = self.n_main
        j_main, j_add = j_ext[:k], j_ext[k:]
        u, s, vt = self._factor(j_main)
        smin = float(s[-1])
        sing = smin < p.singular_threshold
        pinv = damped_solve(u, s, vt, np.eye(k), p.singular_threshold, p.damping_max)
        proj = np.eye(self.n) - pinv @ j_main
        grad = p.manipulability_weight * self.manipulability_gradient(q)
        q0 = p.nullspace_gain * grad
        if j_add.shape[0]:
            q0 = q0 + p.task_weight * (np.linalg.pinv(j_add) @ rhs_v[k:])
        vel = pinv @ rhs_v[:k] + proj @ q0
        res_v = IkResult(vel, sing, smin, err)
        if rhs_a is None:
            return res_v, None
        qdd0 = p.nullspace_gain * grad - p.kv_per_s * (proj @ qd)
        if j_add.shape[0]:
            qdd0 = qdd0 + p.task_weight * (np.linalg.pinv(j_add) @ rhs_a[k:])
        acc = pinv @ rhs_a[:k] + proj @ qdd0
        return res_v, IkResult(acc, sing, smin, err)

    def velocity(self, q: np.ndarray, ref: TaskReference) -> IkResult:
        """Return the joint rates solving the velocity-level closed-loop IK."""
        return self.solve(q, np.zeros(self.n), ref, 'velocity')[0]

    def acceleration(self, q: np.ndarray, qd: np.ndarray, ref: TaskReference) -> IkResult:
        """Return the joint accelerations solving the acceleration-level IK with task PD."""
        return self.solve(q, qd, ref, 'both')[1]
