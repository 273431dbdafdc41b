# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The thesis' simulation experiments (chapters III–V) as functions shared by tests and figures.

Each function builds the robot from ``config/robot*.yaml`` and the controller from
``config/control.yaml`` / ``config/fuzzy.yaml`` and returns recorded runs; the tests assert the
numeric criteria on them and ``scripts/make_control_figures.py`` plots them.
"""

import dataclasses
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from omni_mm.control.closed_loop import (Circle, initial_configuration, PathReference, Ring,
                                         Run, simulate)
from omni_mm.control.feedback_linearization import (ComputedTorque, perturbed_parameters,
                                                    RegressorDynamics)
from omni_mm.control.fuzzy import FuzzyParams
from omni_mm.control.identification import batch_least_squares, RecursiveLeastSquares
from omni_mm.control.impedance import critical_damping
from omni_mm.control.params import ControlParams
from omni_mm.control.pipeline import WholeBodyController
from omni_mm.models import integrator
from omni_mm.models.mobile_manipulator import MobileManipulator
from omni_mm.models.params import load_robot_params

#: nominal arm postures (elbow bent, away from the singularity)
ARM_POSTURE = {2: (-0.6, 1.2), 3: (-0.6, 1.0, -0.4)}

#: obstacle courses: lateral offsets of circles from the platform's straight path
COURSES = {
    'one_left': ((3.5, 0.35, 0.3),),
    'one_right': ((3.5, -0.55, 0.3),),
    'two': ((3.0, 0.45, 0.3), (5.0, -0.5, 0.3)),
    'graze_and_close': ((3.0, 1.1, 0.3), (4.5, -0.45, 0.3)),
}

#: fixed impedance settings compared with the fuzzy scheduler (chapter V): (M_d, K_d)
FIXED_SETTINGS = {'stiff': (2.0, 40.0), 'medium': (1.0, 10.0), 'soft': (0.5, 2.5)}


def config_dir() -> Path:
    """Return the configuration directory (installed share, else the source tree)."""
    from omni_mm.resources import config_path
    return config_path()


def robot(n_links: int = 2) -> Tuple[MobileManipulator, object]:
    """Return (model, robot params) of the 2-link (robot.yaml) or 3-link robot."""
    name = 'robot.yaml' if n_links == 2 else 'robot_3link.yaml'
    rp = load_robot_params(config_dir() / name)
    return MobileManipulator.from_params(rp), rp


def straight_path(model: MobileManipulator, start_y: float = 0.5, speed: float = 0.3,
                  amplitude: float = 0.0) -> PathReference:
    """Return the end-effector path of chapter III with the platform behind the arm."""
    n = model.n_arm
    q = np.concatenate([[0.0, 0.0, 0.0], ARM_POSTURE[n]])
    ee = model.end_effector(q)
    return PathReference((1.0, start_y), speed, amplitude=amplitude, period=12.0,
                         ee_in_base=ee[:2], n_task=model.n_task,
                         ee_yaw_in_base=float(ee[2]) if model.n_task == 3 else 0.0)


def course(name: str, model: MobileManipulator, path: PathReference) -> List[Circle]:
    """Place a course's circles relative to the platform's nominal straight path."""
    base_y = path.start[1] - path.ee_in_base[1]
    return [Circle(x, base_y + dy, r) for x, dy, r in COURSES[name]]


def fixed(params: ControlParams, mass: float, stiffness: float) -> ControlParams:
    """Return params with fuzzy off and a critically damped fixed impedance."""
    return params.replace(fuzzy_enabled=False, impedance=dataclasses.replace(
        params.impedance, mass_kg=mass, stiffness_n_per_m=stiffness,
        damping_ns_per_m=critical_damping(mass, stiffness)))


def chapter3(n_links: int, circles_name: Optional[str], duration_s: float = 22.0,
             dt: float = 0.02, params: Optional[ControlParams] = None,
             amplitude: float = 0.0, initial_error: float = 0.0) -> Tuple[Run, List[Circle]]:
    """Kinematic end-effector tracking (free / with obstacles), fixed impedance."""
    model, rp = robot(n_links)
    p = ControlParams.load(config_dir() / 'control.yaml') if params is None else params
    if params is None:
        p = p.replace(fuzzy_enabled=False)
    path = straight_path(model, amplitude=amplitude)
    circles = course(circles_name, model, path) if circles_name else []
    q0 = initial_configuration(model, path(0.0), ARM_POSTURE[n_links])
    q0[1] += initial_error
    ring = Ring(rp.sonar.count, rp.sonar.mount_radius_m, rp.sonar.max_range_m)
    run = simulate(model, WholeBodyController(model, p), path, q0, duration_s, dt,
                   circles=circles, ring=ring, body_radius=rp.body_radius_m,
                   sonar_every=max(1, int(round(0.1 / dt))))
    return run, circles


def chapter5_table(courses: Sequence[str] = tuple(COURSES), dt: float = 0.02,
                   duration_s: float = 22.0) -> Dict[str, Dict[str, Tuple[float, float]]]:
    """
    Return {course: {setting: (free-space RMS tracking error m, min clearance m)}}.

    Settings: the fixed impedances of :data:`FIXED_SETTINGS` (isotropic, critically damped)
    and ``fuzzy`` (``config/fuzzy.yaml``, anisotropic with ``scheduled_axes: path_normal``).
    Free space as in :func:`free_space_rms` with d_0 = ``obstacle.influence_m``.
    """
    model, rp = robot(2)
    base = ControlParams.load(config_dir() / 'control.yaml')
    fuzzy = FuzzyParams.load(config_dir() / 'fuzzy.yaml')
    settings = {name: fixed(base, m, k) for name, (m, k) in FIXED_SETTINGS.items()}
    settings['fuzzy'] = base.replace(fuzzy_enabled=True)
    path = straight_path(model)
    q0 = initial_configuration(model, path(0.0), ARM_POSTURE[2])
    ring = Ring(rp.sonar.count, rp.sonar.mount_radius_m, rp.sonar.max_range_m)
    table = {}
    for cname in courses:
        circles = course(cname, model, path)
        row = {}
        for sname, p in settings.items():
            run = simulate(model, WholeBodyController(model, p, fuzzy), path, q0, duration_s,
                           dt, circles=circles, ring=ring, body_radius=rp.body_radius_m,
                           sonar_every=max(1, int(round(0.1 / dt))))
            row[sname] = (free_space_rms(run, base.obstacle.influence_m),
                          float(run.clearance.min()))
        table[cname] = row
    return table


def free_space_rms(run: Run, influence_m: float) -> float:
    """
    Return the RMS end-effector tracking error over the samples in free space, m.

    Free space: the footprint is at least the influence distance d_0 from every obstacle
    (``run.clearance >= influence_m``), so no ideal sensor on the rim can see an echo within
    d_0. The definition is geometric, the same for every setting, and excludes the samples
    where an obstacle is near but momentarily between two rays of the ring (F_obs = 0 there).
    """
    err = np.linalg.norm(run.ee[:, :2] - run.x_d[:, :2], axis=1)
    free = run.clearance >= influence_m
    if not np.any(free):
        raise ValueError('free_space_rms: the run has no sample in free space')
    return float(np.sqrt(np.mean(err[free] ** 2)))


# --------------------------------------------------------------------------- chapter IV
def exciting_joint_reference(q0: np.ndarray, amplitudes: Sequence[float],
                             frequencies: Sequence[float]):
    """Return t -> (q_r, qd_r, qdd_r): a sum of sinusoids on every coordinate."""
    a, w = np.asarray(amplitudes, float), np.asarray(frequencies, float)

    def ref(t: float):
        return q0 + a * np.sin(w * t), a * w * np.cos(w * t), -a * w * w * np.sin(w * t)
    return ref


def joint_tracking_run(model, law: ComputedTorque, reference, duration_s: float, dt: float
                       ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Track a joint reference with the computed torque; return arrays q, qd, tau."""
    q, qd = (np.array(v) for v in reference(0.0)[:2])
    qs, qds, taus = [], [], []
    saturated = False
    for k in range(int(round(duration_s / dt))):
        q_r, qd_r, qdd_r = reference(k * dt)
        v = law.joint_pd(q, qd, q_r, qd_r, qdd_r, dt, saturated)
        out = law.torque(q, qd, v)
        saturated = out.saturated
        qs.append(q)
        qds.append(qd)
        taus.append(out.tau)
        q, qd = integrator.step(model, q, qd, out.tau, dt)
    qs.append(q)
    qds.append(qd)
    return np.array(qs), np.array(qds), np.array(taus)


def identification_samples(model, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, dt: float
                           ) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return regressors and B tau from a sampled run, accelerations by differences.

    The torque is held over each step, so the acceleration of step k is best estimated at the
    step's midpoint: qdd = (qd_{k+1} - qd_k)/dt with (q, qd) averaged (second order).
    """
    ys, bs = [], []
    for k in range(len(tau)):
        qm, qdm = 0.5 * (q[k] + q[k + 1]), 0.5 * (qd[k] + qd[k + 1])
        ys.append(model.regressor(qm, qdm, (qd[k + 1] - qd[k]) / dt))
        bs.append(model.input_matrix(qm) @ tau[k])
    return np.array(ys), np.array(bs)


def identify(model, wrong: np.ndarray, params: ControlParams, exciting: bool = True,
             duration_s: float = 10.0, dt: float = 0.005):
    """
    Run the wrong-parameter controller on a trajectory, identify P_e by RLS and batch LS.

    :returns: (rls, batch result)
    """
    law = ComputedTorque(model, params.linearization, RegressorDynamics(model, wrong))
    q0 = np.concatenate([[0.0, 0.0, 0.0], ARM_POSTURE[model.n_arm]])
    n = model.n_dof
    if exciting:
        amp = np.array([0.3, 0.3, 0.8] + [1.0] * (n - 3))
        freq = np.array([1.1, 1.7, 0.9, 2.3, 1.9, 2.9][:n])
    else:
        amp = np.array([0.3] + [0.0] * (n - 1))
        freq = np.array([0.5] + [0.0] * (n - 1))
    q, qd, tau = joint_tracking_run(model, law, exciting_joint_reference(q0, amp, freq),
                                    duration_s, dt)
    ys, bs = identification_samples(model, q, qd, tau, dt)
    rls = RecursiveLeastSquares(len(wrong), params.identification, initial=wrong)
    for y, b in zip(ys, bs):
        rls.update(y, b)
    return rls, batch_least_squares(ys, bs, params.identification, scale=wrong)


def chapter4_manipulator(dynamics=None, duration_s: float = 10.0, dt: float = 0.005,
                         circles_name: Optional[str] = None,
                         params: Optional[ControlParams] = None) -> Tuple[Run, List[Circle]]:
    """Dynamic (computed-torque) tracking of the end-effector path, optionally with obstacles."""
    model, rp = robot(2)
    p = ControlParams.load(config_dir() / 'control.yaml') if params is None else params
    if params is None:
        p = p.replace(fuzzy_enabled=False)
    path = straight_path(model, amplitude=0.5 if circles_name is None else 0.0)
    circles = course(circles_name, model, path) if circles_name else []
    q0 = initial_configuration(model, path(0.0), ARM_POSTURE[2])
    ring = Ring(rp.sonar.count, rp.sonar.mount_radius_m, rp.sonar.max_range_m)
    run = simulate(model, WholeBodyController(model, p, dynamics=dynamics), path, q0,
                   duration_s, dt, mode='dynamic', circles=circles, ring=ring,
                   body_radius=rp.body_radius_m, sonar_every=max(1, int(round(0.1 / dt))))
    return run, circles


def perturbed(model, fraction: float = 0.3) -> np.ndarray:
    """Return the grouped parameters with alternating ±fraction errors."""
    return perturbed_parameters(model.grouped_parameters(), fraction)


def chapter4_base(circles_name: Optional[str] = 'two', duration_s: float = 22.0,
                  dt: float = 0.005, grouped_error: float = 0.0) -> Dict[str, np.ndarray]:
    """
    ROMNI alone: straight platform path bent by the impedance filter, computed torque.

    :param grouped_error: relative error of the mass/inertia the law believes (0: exact)
    :returns: arrays t, xi, xi_d, xi_r, axle_speeds, tau, clearance, f_obs
    """
    from omni_mm.control.closed_loop import clearance, ring_ranges
    from omni_mm.control.extended_jacobian import wrap
    from omni_mm.control.feedback_linearization import BaseComputedTorque
    from omni_mm.control.impedance import ImpedanceFilter
    from omni_mm.control.obstacle_force import obstacle_force
    from omni_mm.models.omni_base import OmniBase
    model, rp = robot(2)
    base = model.base
    p = ControlParams.load(config_dir() / 'control.yaml')
    believed = base if grouped_error == 0.0 else OmniBase(
        base.wheel_radius, base.base_radius, base.mass * (1 + grouped_error),
        base.yaw_inertia * (1 - grouped_error), base.wheel_inertia, base.wheel_friction)
    law = BaseComputedTorque(believed, p.linearization)
    imp = p.impedance
    filt = ImpedanceFilter(imp.mass_kg, imp.damping_ns_per_m, imp.stiffness_n_per_m, 2,
                           imp.discretisation, imp.max_offset_m)
    path = PathReference((1.0, 0.5), 0.3, ee_in_base=(0.0, 0.0))
    circles = course(circles_name, model, path) if circles_name else []
    ring = Ring(rp.sonar.count, rp.sonar.mount_radius_m, rp.sonar.max_range_m)
    xi = np.array([1.0, 0.5, 0.0])
    xi_dot = np.zeros(3)
    every = max(1, int(round(0.1 / dt)))
    force = np.zeros(2)
    rec = {k: [] for k in ('t', 'xi', 'xi_d', 'xi_r', 'axle_speeds', 'tau', 'clearance',
                           'f_obs')}
    for k in range(int(round(duration_s / dt)) + 1):
        t = k * dt
        if circles and k % every == 0:
            force = obstacle_force(ring_ranges(xi, circles, ring), ring.bearings, xi[2],
                                   p.obstacle).force_world
        ref = path(t)
        e, ed, edd = filt.step(force, dt)
        yaw = 0.3 * np.sin(0.5 * t)        # a yaw motion, to show the decoupling
        xi_d = np.array([ref.x_d[0], ref.x_d[1], yaw])
        xi_r = xi_d + np.r_[e, 0.0]
        xid_r = np.r_[ref.xd_d + ed, 0.15 * np.cos(0.5 * t)]
        xidd_r = np.r_[ref.xdd_d + edd, -0.075 * np.sin(0.5 * t)]
        out = law.control(xi, xi_dot, xi_r, xid_r, xidd_r)
        for key, val in (('t', t), ('xi', xi.copy()), ('xi_d', xi_d), ('xi_r', xi_r),
                         ('axle_speeds', base.wheel_speeds(float(xi[2]), xi_dot)),
                         ('tau', out.tau), ('clearance', clearance(xi, circles,
                                                                   rp.body_radius_m)),
                         ('f_obs', force.copy())):
            rec[key].append(val)
        xi, xi_dot = integrator.step(base, xi, xi_dot, out.tau, dt)
        xi[2] = float(wrap(xi[2]))
    return {k: np.array(v) for k, v in rec.items()}
