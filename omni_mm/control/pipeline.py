# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
r"""
The whole-body controller: the one entry point the ``impedance_control`` node calls per tick.

One tick (:meth:`WholeBodyController.step`):

1. fuzzy scheduling of (M_d, B_d, K_d) from :math:`|F_{obs}|` (:mod:`.fuzzy`; on the normal of
   the desired path only with ``scheduled_axes: path_normal``), or the fixed impedance of
   ``config/control.yaml``;
2. impedance filter: :math:`X_d \to X_r` under :math:`F_{obs}` (:mod:`.impedance`); in
   ``comply`` mode a second (admittance) filter moves the reference with the wrist force;
3. inverse kinematics with additional tasks (:mod:`.extended_jacobian`);
4. ``kinematic``/``comply``: joint-rate commands, scaled into the velocity limits (in
   ``comply`` the platform also into ``comply.max_speed_mps``);
   ``dynamic``: computed torque (:mod:`.feedback_linearization`), saturated without wind-up;
5. ``kinematic`` with a wrist force (the carrying leader): the internal-force guard
   (:class:`~.params.ForceGuardParams`) scales the command down while the reference pulls
   against the carried object, so a partner that stops (or is e-stopped) stops the leader
   within one tick, whatever the team messages' latency.
"""

import math
from typing import NamedTuple, Optional, Sequence, Tuple

import numpy as np

from omni_mm.control.extended_jacobian import TaskReference, WholeBodyIK
from omni_mm.control.feedback_linearization import ComputedTorque
from omni_mm.control.fuzzy import FuzzyImpedance, FuzzyParams
from omni_mm.control.impedance import ImpedanceFilter
from omni_mm.control.params import ControlParams

MODES = ('kinematic', 'dynamic', 'comply')


class Reference(NamedTuple):
    """
    What the controller should track, all in the world frame.

    ``x_d``, ``xd_d``, ``xdd_d``: end-effector position, velocity and acceleration, shape (2,)
    (or (3,) with the orientation for a 3-link arm), m and rad. ``theta_d``: platform yaw
    reference, a number or (yaw, rate, acceleration); None holds the yaw at reset.
    ``base_offset``: desired (x, y) - p_E, shape (2,) or (3, 2) with rates; None holds the
    placement at reset.
    """

    x_d: np.ndarray
    xd_d: np.ndarray
    xdd_d: np.ndarray
    theta_d: Optional[object] = None
    base_offset: Optional[object] = None


class ControlOutput(NamedTuple):
    """Commands and diagnostics of one tick."""

    qd_cmd: np.ndarray             #: (x_dot, y_dot, theta_dot) world frame + joint rates
    twist_base: np.ndarray         #: (vx, vy, wz) in the platform frame (cmd_vel)
    joint_velocities: np.ndarray   #: arm joint rates, rad/s, shape (n,)
    tau: Optional[np.ndarray]      #: (3 axle torques, n joint torques) in dynamic mode
    impedance: Tuple[float, float, float]  #: (M_d, B_d, K_d) used this tick
    x_r: np.ndarray                #: end-effector reference after the impedance filter
    singular: bool                 #: the IK Jacobian was near singular (damped)
    saturated: bool                #: a velocity or torque limit was active


class WholeBodyController:
    """
    Impedance + IK + linearisation for one mobile manipulator.

    :param model: :class:`~omni_mm.models.mobile_manipulator.MobileManipulator`
    :param params: :class:`ControlParams` (default: ``ControlParams.load()``)
    :param fuzzy: :class:`FuzzyParams` (default: ``FuzzyParams.load()`` when fuzzy is enabled)
    :param dynamics: dynamics the computed torque believes (default: the model itself)
    """

    def __init__(self, model, params: Optional[ControlParams] = None,
                 fuzzy: Optional[FuzzyParams] = None, dynamics=None):
        self.model = model
        self.params = ControlParams.load() if params is None else params
        p = self.params
        self.ik = WholeBodyIK(model, p.ik)
        self.linearization = ComputedTorque(model, p.linearization, dynamics)
        if p.fuzzy_enabled:
            self.fuzzy = FuzzyImpedance(FuzzyParams.load() if fuzzy is None else fuzzy)
        else:
            self.fuzzy = None
        imp = p.impedance
        self.filter = ImpedanceFilter(imp.mass_kg, imp.damping_ns_per_m, imp.stiffness_n_per_m,
                                      2, imp.discretisation, imp.max_offset_m)
        #: the platform's own obstacle deviation (obstacle_distance task), fixed impedance
        self.platform_filter = ImpedanceFilter(imp.mass_kg, imp.damping_ns_per_m,
                                               imp.stiffness_n_per_m, 2, imp.discretisation,
                                               p.ik.platform_max_offset_m)
        self._platform_share = (p.ik.obstacle_platform_share
                                if 'obstacle_distance' in p.ik.additional_tasks else 0.0)
        c = p.comply
        self.comply_filter = ImpedanceFilter(c.mass_kg, c.damping_ns_per_m,
                                             c.stiffness_n_per_m, 2,
                                             'exact' if c.stiffness_n_per_m > 0 else 'implicit',
                                             c.max_offset_m)
        n = model.n_dof
        lim = p.limits
        self._vel_limits = np.array([lim.max_yaw_rate_rad_s]
                                    + [lim.max_joint_speed_rad_s] * (n - 3))
        self._q_hold = np.zeros(n)
        self._saturated_last = False
        self._q_r = None
        self._qd_r = None
        self._last_t = None
        self._task_integral = np.zeros(self.ik.m)
        self._mode: Optional[str] = None
        self.guard_scale = 1.0     #: the force guard's scale of the last tick (1: free)
        #: the last tick's commanded platform velocity less the two filters' rates then
        self._undamped = np.zeros(2)

    def reset(self, q: Sequence[float]) -> None:
        """Start from configuration q: clear filters and integrals, hold q's yaw and placement."""
        self._q_hold = np.array(q, dtype=float).reshape(self.model.n_dof)
        self.filter.reset()
        self.platform_filter.reset()
        self.comply_filter.reset()
        if self.fuzzy is not None:
            self.fuzzy.reset()
        self.linearization.reset()
        self.ik.reset()
        self._task_integral = np.zeros(self.ik.m)
        self._saturated_last = False
        self._q_r = self._q_hold.copy()
        self._qd_r = np.zeros(self.model.n_dof)
        self._last_t = None
        self._mode = None
        self.guard_scale = 1.0
        #: the last tick's commanded platform velocity less the two filters' rates then
        self._undamped = np.zeros(2)

    # ----------------------------------------------------------------------------- helpers
    def _scale_velocity(self, qd: np.ndarray,
                        max_speed: Optional[float] = None) -> Tuple[np.ndarray, bool]:
        """Scale the whole command uniformly into the limits (direction kept)."""
        speed = math.hypot(qd[0], qd[1])
        limit = self.params.limits.max_platform_speed_m_s
        ratio = speed / (limit if max_speed is None else min(limit, max_speed))
        ratio = max(ratio, float(np.max(np.abs(qd[2:]) / self._vel_limits)))
        if ratio > 1.0:
            return qd / ratio, True
        return qd, False

    def _twist_base(self, theta: float, qd: np.ndarray) -> np.ndarray:
        c, s = math.cos(theta), math.sin(theta)
        return np.array([c * qd[0] + s * qd[1], -s * qd[0] + c * qd[1], qd[2]])

    # -------------------------------------------------------------------------------- step
    def step(self, t: float, q: Sequence[float], qd: Sequence[float], ref: Reference,
             f_obs: Sequence[float], dt: float, mode: str = 'kinematic',
             f_wrist: Optional[Sequence[float]] = None,
             closest_range: float = float('inf'),
             echo_damping: Optional[Sequence[Sequence[float]]] = None) -> ControlOutput:
        """
        Compute one tick's commands.

        :param t: time, s (only recorded; the filters advance by dt)
        :param q: configuration (x, y, theta, q1..qn), shape (3+n,)
        :param qd: its rate (world-frame platform velocity, joint rates), shape (3+n,)
        :param ref: end-effector (and platform) reference, world frame
        :param f_obs: obstacle force in the world frame, shape (2,), N
        :param dt: time since the previous tick, s (> 0)
        :param mode: 'kinematic', 'dynamic' or 'comply'
        :param f_wrist: force the carried object exerts on the end effector, (2,), N: moves
            the reference in ``comply``; feeds the internal-force guard in ``kinematic``
        :param closest_range: smallest sonar reading (an optional fuzzy input), m
        :param echo_damping: the echo damper D, (2, 2) world frame, N s/m (perception's
            ``obstacle_damping``): integrated with the impedance filter
            (:meth:`ImpedanceFilter.step_damped`), braking the platform's motion along the
            echoes (the platform velocity commanded on the tick before, the deviation's part
            implicit, the admittance's at this tick's rate; not ``qd``, measured late); None
            or zero: the filter alone
        :raises ValueError: on a wrong mode, shape or time step
        """
        if mode not in MODES:
            raise ValueError(f'mode: {mode!r} is not one of {", ".join(MODES)}')
        if not dt > 0.0:
            raise ValueError(f'dt: must be > 0, got {dt!r}')
        n = self.model.n_dof
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
        if q.shape != (n,) or qd.shape != (n,):
            raise ValueError(f'q, qd: expected shape ({n},), got {q.shape}, {qd.shape}')
        f_obs = np.asarray(f_obs, dtype=float)
        if f_obs.shape != (2,) or not np.all(np.isfinite(f_obs)):
            raise ValueError(f'f_obs: expected a finite (2,) force, got {f_obs!r}')
        x_d = np.asarray(ref.x_d, dtype=float)
        if x_d.shape != (self.model.n_task,):
            raise ValueError(f'ref.x_d: expected shape ({self.model.n_task},), got {x_d.shape}')
        self._last_t = t

        # 1-2. impedance (scheduled) bends the end-effector position reference; with the
        # obstacle_distance task a share of the force displaces the platform instead
        platform_deviation = None
        if self._platform_share > 0.0:
            platform_deviation = np.array(self.platform_filter.step(
                self._platform_share * f_obs, dt))
            f_obs = (1.0 - self._platform_share) * f_obs
        tangent = None
        if self.fuzzy is not None:
            self.filter.set_impedance(*self.fuzzy.update(math.hypot(f_obs[0], f_obs[1]), dt,
                                                         closest_range))
            if self.fuzzy.path_normal_only:
                v = np.asarray(ref.xd_d, dtype=float)[:2]
                if math.hypot(v[0], v[1]) > 1e-9:
                    tangent = v
        if mode == 'comply' and self._mode != 'comply':
            # a new comply episode: the admittance starts at rest at the reference (anchor)
            self.comply_filter.reset()
        self._mode = mode
        comply = (np.zeros(2), np.zeros(2), np.zeros(2))
        if mode == 'comply':
            fw = np.zeros(2) if f_wrist is None else np.asarray(f_wrist, dtype=float)
            if fw.shape != (2,) or not np.all(np.isfinite(fw)):
                raise ValueError(f'f_wrist: expected a finite (2,) force, got {f_wrist!r}')
            if math.hypot(fw[0], fw[1]) < self.params.comply.deadband_n:
                fw = np.zeros(2)
            if self.params.comply.obstacle_force == 'admittance':
                # the admittance integrates its force: fed the wrist force alone it yields to
                # the object until that force is zero, and an obstacle force bending the
                # reference is cancelled (a follower pushed toward a wall stood 0.2 m from it
                # under 88 N of obstacle force, its wrist force 0 N: the leader never felt
                # the wall). With the obstacle force in it, the follower holds its end off
                # the echoes against the pull, and the leader's wrist force (its guard) and
                # the internal force show it
                fw = fw + f_obs
                f_obs = np.zeros(2)
            comply = self.comply_filter.step(fw, dt)
        damper = None if echo_damping is None else np.asarray(echo_damping, dtype=float)
        if damper is not None and (damper.shape != (2, 2) or not np.all(np.isfinite(damper))):
            raise ValueError(f'echo_damping: expected a finite (2, 2) matrix, got '
                             f'{echo_damping!r}')
        if damper is not None and damper.any():
            # the damper brakes the platform's motion toward or away from the echoes (they are
            # the platform's). The motion is the platform velocity this controller commanded
            # on the tick before, less what the two filters' rates made of it then, plus the
            # admittance's rate now (the comply filter is stepped first and does not depend on
            # the deviation); the deviation's own rate is taken implicitly. So no part of the
            # braked motion is fed back late and the step is stable for any D dt / M.
            # Measured instead (odometry, a step or more late), the velocity closed the loop
            # through the plant's delay: a complying follower swung in a corner and touched
            # its walls (leader_blocked), and a follower pulled along an
            # echo with its velocity measured two ticks late swings (test_control_units).
            # Not the end effector's desired velocity either: a turn of the heading swings
            # the end effector about the platform, and damping that swing moves the platform
            # sideways (enough for a searcher beside a wall to touch it)
            moving = self._undamped + comply[1]
            e, ed, edd = self.filter.step_damped(
                f_obs, dt, damper, moving, tangent,
                self.fuzzy.along_path if tangent is not None else None)
        elif tangent is None:
            e, ed, edd = self.filter.step(f_obs, dt)
        else:
            # anisotropic: the schedule acts on the path normal, the tangent stays stiff
            e, ed, edd = self.filter.step_path_frame(f_obs, dt, tangent, self.fuzzy.along_path)
        x_r = x_d.copy()
        xd_r = np.array(ref.xd_d, dtype=float)
        xdd_r = np.array(ref.xdd_d, dtype=float)
        for part in ((e, ed, edd), comply):
            x_r[:2] += part[0]
            xd_r[:2] += part[1]
            xdd_r[:2] += part[2]
        task_ref = self.ik.reference(x_r, xd_r, xdd_r, self._q_hold, ref.theta_d,
                                     ref.base_offset, platform_deviation)

        # 3-4. inverse kinematics, then velocity or torque commands
        tau = None
        self.guard_scale = 1.0
        if mode == 'dynamic':
            res_v, res_a, tau, sat = self._dynamic(q, qd, task_ref, dt)
            qd_cmd = res_v.value
        else:
            res_v = self.ik.velocity(q, task_ref)
            # a complying follower within comply.max_speed_mps: it carries at the leader's
            # pace, and the closed-loop IK's corrections of a placement error (10/s: 1 m/s for
            # 0.1 m) passed through the platform's acceleration limit late and overshot; with
            # three carriers the two followers swung each other (30-72 N, see docs/team.md)
            qd_cmd, sat = self._scale_velocity(
                res_v.value, self.params.comply.max_speed_mps if mode == 'comply' else None)
            if mode == 'kinematic' and f_wrist is not None:
                fw = np.asarray(f_wrist, dtype=float)
                if fw.shape != (2,) or not np.all(np.isfinite(fw)):
                    raise ValueError(f'f_wrist: expected a finite (2,) force, got {f_wrist!r}')
                self.guard_scale = self.params.force_guard.scale(fw, xd_r[:2])
                qd_cmd = qd_cmd * self.guard_scale
        self._saturated_last = sat
        self._undamped = qd_cmd[:2] - (ed + comply[1])
        return ControlOutput(qd_cmd, self._twist_base(float(q[2]), qd_cmd), qd_cmd[3:].copy(),
                             tau, self.filter.impedance, x_r, bool(res_v.singular), bool(sat))

    def _dynamic(self, q: np.ndarray, qd: np.ndarray, task_ref: TaskReference, dt: float):
        lin = self.linearization
        if self.params.linearization.form == 'input_output':
            res_v, res_a = self.ik.solve(q, qd, task_ref, 'both')
            v = res_a.value
            ki = self.params.linearization.ki_per_s3
            if ki > 0.0:
                # integral of the task error, mapped like the acceleration (frozen if saturated)
                if not self._saturated_last:
                    lim = self.params.linearization.integral_limit
                    self._task_integral = np.clip(self._task_integral + res_a.error * dt,
                                                  -lim, lim)
                v = v + ki * self._map_task(q, self._task_integral)
        else:
            # input-state: joint reference from the velocity IK integrated along the reference
            res_v = self.ik.velocity(self._q_r, task_ref)
            qd_r_new = res_v.value
            qdd_r = (qd_r_new - self._qd_r) / dt
            v = lin.joint_pd(q, qd, self._q_r, qd_r_new, qdd_r, dt, self._saturated_last)
            self._q_r = self._q_r + qd_r_new * dt      # the joint reference of the next tick
            self._qd_r = qd_r_new
            res_a = res_v
        out = lin.torque(q, qd, v)
        return res_v, res_a, out.tau, out.saturated

    def _map_task(self, q: np.ndarray, task_vector: np.ndarray) -> np.ndarray:
        """Map a task-space vector to joint space through the (damped) task Jacobian."""
        j = self.ik.task_jacobian(q)
        return np.linalg.lstsq(j, task_vector, rcond=None)[0]
