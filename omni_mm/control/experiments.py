# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The thesis' simulation experiments (chapters III–V) as functions shared by tests and figures.

Each function builds the robot from ``config/robot*.yaml`` and the controller from
``config/control.yaml`` / ``config/fuzzy.yaml`` and returns recorded runs; the tests assert the
numeric criteria on them and ``scripts/make_control_figures.py`` plots them.

Why one file past 600 lines: it is the index of the thesis' experiments, chapter by chapter
(III whole-body avoidance, IV identification and computed torque, V fixed against fuzzy
impedance), each a short function over the control modules; a reader looks one up by chapter.
"""

import dataclasses
from pathlib import Path
from typing import Dict, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from omni_mm.control.closed_loop import (Circle, initial_configuration, PathReference, Ring,
                                         Run, simulate)
from omni_mm.control.feedback_linearization import (ComputedTorque, perturbed_parameters,
                                                    RegressorDynamics)
from omni_mm.control.fuzzy import FuzzyParams
from omni_mm.control.identification import (batch_least_squares, coulomb_columns,
                                            filtered_samples, RecursiveLeastSquares)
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


#: arm posture of the whole-body runs: elbow near pi/2 (maximal manipulability), so the arm
#: has room to absorb a platform deviation either way
WHOLE_BODY_POSTURE = (-0.9, 1.6)


def whole_body_run(circles_name: str, redundancy: bool, dt: float = 0.02,
                   duration_s: float = 22.0, share: Optional[float] = None
                   ) -> Tuple[Run, List[Circle]]:
    """
    Kinematic run past an obstacle course, the arm in :data:`WHOLE_BODY_POSTURE`.

    ``redundancy`` False: the default additional tasks (yaw + placement, extended Jacobian),
    the arm never moves. True: pseudo-inverse with the manipulability gradient in the null
    space and the tasks ``platform_yaw`` + ``obstacle_distance``: a share of F_obs displaces
    the platform (bounded by ``platform_max_offset_m``), the arm absorbs it.
    """
    model, rp = robot(2)
    p = ControlParams.load(config_dir() / 'control.yaml').replace(fuzzy_enabled=False)
    if redundancy:
        ik = dataclasses.replace(p.ik, method='pseudoinverse',
                                 additional_tasks=('platform_yaw', 'obstacle_distance'))
        if share is not None:
            ik = dataclasses.replace(ik, obstacle_platform_share=share)
        p = p.replace(ik=ik)
    q = np.concatenate([[0.0, 0.0, 0.0], WHOLE_BODY_POSTURE])
    path = PathReference((1.0, 0.5), 0.3, ee_in_base=model.end_effector(q)[:2])
    circles = course(circles_name, model, path)
    q0 = initial_configuration(model, path(0.0), WHOLE_BODY_POSTURE)
    ring = Ring(rp.sonar.count, rp.sonar.mount_radius_m, rp.sonar.max_range_m)
    run = simulate(model, WholeBodyController(model, p), path, q0, duration_s, dt,
                   circles=circles, ring=ring, body_radius=rp.body_radius_m,
                   sonar_every=max(1, int(round(0.1 / dt))))
    return run, circles


#: every setting of the chapter V comparison: fixed impedances, the (1 kg, 40 N/m) fixed
#: impedance of the fuzzy tangent, and the fuzzy schedule on the path normal or isotropic
CHAPTER5_SETTINGS = tuple(FIXED_SETTINGS) + ('light_stiff', 'fuzzy', 'fuzzy_isotropic')

#: the criteria of :func:`chapter5_metrics` and whether smaller is better
CRITERIA = {'free_rms_m': True, 'max_lag_m': True, 'completion_s': True, 'clearance_m': False,
            'peak_force_n': True}


def _chapter5_controllers(model):
    base = ControlParams.load(config_dir() / 'control.yaml')
    fuzzy = FuzzyParams.load(config_dir() / 'fuzzy.yaml')
    out = {name: (fixed(base, m, k), None) for name, (m, k) in FIXED_SETTINGS.items()}
    out['light_stiff'] = (fixed(base, 1.0, 40.0), None)
    out['fuzzy'] = (base.replace(fuzzy_enabled=True), fuzzy)
    out['fuzzy_isotropic'] = (base.replace(fuzzy_enabled=True),
                              dataclasses.replace(fuzzy, scheduled_axes='all'))
    return base, out


def path_lag(run: Run) -> np.ndarray:
    """Return the end effector's lag along the desired path, t . (X_d - p_E), m (> 0: behind)."""
    xd = np.gradient(run.x_d[:, :2], run.t, axis=0)
    speed = np.linalg.norm(xd, axis=1, keepdims=True)
    tangent = np.where(speed > 1e-9, xd / np.maximum(speed, 1e-12), 0.0)
    return np.sum(tangent * (run.x_d[:, :2] - run.ee[:, :2]), axis=1)


def completion_time(run: Run, finish_s: float) -> float:
    """
    Return when the end effector reaches the reference's position at ``finish_s``, s (inf: never).

    Reached: the projection of p_E on the path direction there passes X_d(finish_s).
    """
    k = int(np.searchsorted(run.t, finish_s))
    if k >= len(run.t):
        raise ValueError(f'completion_time: finish {finish_s} s after the run ({run.t[-1]} s)')
    t_dir = run.x_d[min(k + 1, len(run.t) - 1), :2] - run.x_d[max(k - 1, 0), :2]
    t_dir = t_dir / np.linalg.norm(t_dir)
    progress = (run.ee[:, :2] - run.x_d[k, :2]) @ t_dir
    done = np.nonzero(progress >= 0.0)[0]
    return float(run.t[done[0]]) if done.size else float('inf')


def chapter5_metrics(courses: Sequence[str] = tuple(COURSES), dt: float = 0.02,
                     duration_s: float = 22.0, finish_s: float = 18.0,
                     settings: Sequence[str] = CHAPTER5_SETTINGS
                     ) -> Dict[str, Dict[str, Dict[str, float]]]:
    """
    Return {course: {setting: {criterion: value}}} for the chapter V comparison.

    Criteria (:data:`CRITERIA`): free-space RMS tracking error (:func:`free_space_rms`), the
    largest lag along the path after 1 s and at the end (``final_lag_m``), completion time
    (:func:`completion_time` of the reference's position at ``finish_s``), minimum clearance,
    peak |F_obs|. A law that stalls behind its reference has a large lag and a late (or no)
    completion however small its free-space error.
    """
    model, rp = robot(2)
    base, controllers = _chapter5_controllers(model)
    path = straight_path(model)
    q0 = initial_configuration(model, path(0.0), ARM_POSTURE[2])
    ring = Ring(rp.sonar.count, rp.sonar.mount_radius_m, rp.sonar.max_range_m)
    table = {}
    for cname in courses:
        circles = course(cname, model, path)
        row = {}
        for sname in settings:
            p, fz = controllers[sname]
            run = simulate(model, WholeBodyController(model, p, fz), path, q0, duration_s,
                           dt, circles=circles, ring=ring, body_radius=rp.body_radius_m,
                           sonar_every=max(1, int(round(0.1 / dt))))
            lag = path_lag(run)
            row[sname] = {'free_rms_m': free_space_rms(run, base.obstacle.influence_m),
                          'max_lag_m': float(lag[run.t > 1.0].max()),
                          'final_lag_m': float(lag[-1]),
                          'completion_s': completion_time(run, finish_s),
                          'clearance_m': float(run.clearance.min()),
                          'peak_force_n': float(np.linalg.norm(run.f_obs, axis=1).max())}
        table[cname] = row
    return table


def pareto_front(row: Dict[str, Dict[str, float]], criteria: Dict[str, bool] = CRITERIA
                 ) -> List[str]:
    """Return the settings of a course no other setting dominates on every criterion."""
    def better_or_equal(a, b, key):
        return a[key] <= b[key] if criteria[key] else a[key] >= b[key]

    front = []
    for name, m in row.items():
        dominated = any(
            all(better_or_equal(o, m, key) for key in criteria)
            and any(not better_or_equal(m, o, key) for key in criteria)
            for other, o in row.items() if other != name)
        if not dominated:
            front.append(name)
    return front


def chapter5_table(courses: Sequence[str] = tuple(COURSES), dt: float = 0.02,
                   duration_s: float = 22.0) -> Dict[str, Dict[str, Tuple[float, float]]]:
    """
    Return {course: {setting: (free-space RMS tracking error m, min clearance m)}}.

    Settings: the fixed impedances of :data:`FIXED_SETTINGS` (isotropic, critically damped)
    and ``fuzzy`` (``config/fuzzy.yaml``, anisotropic with ``scheduled_axes: path_normal``).
    Free space as in :func:`free_space_rms` with d_0 = ``obstacle.influence_m``.
    """
    metrics = chapter5_metrics(courses, dt, duration_s,
                               settings=tuple(FIXED_SETTINGS) + ('fuzzy',))
    return {c: {s: (m['free_rms_m'], m['clearance_m']) for s, m in row.items()}
            for c, row in metrics.items()}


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


def sinusoid_reference(model, exciting: bool = True):
    """
    Return the chapter IV joint reference: one sinusoid per coordinate, or x only.

    Exciting: amplitudes (0.3 m, 0.3 m, 0.8 rad, 1 rad per joint) at 1.1, 1.7, 0.9, 2.3, 1.9
    (2.9) rad/s around the nominal posture; else x alone, 0.3 m at 0.5 rad/s.
    """
    q0 = np.concatenate([[0.0, 0.0, 0.0], ARM_POSTURE[model.n_arm]])
    n = model.n_dof
    if exciting:
        amp = np.array([0.3, 0.3, 0.8] + [1.0] * (n - 3))
        freq = np.array([1.1, 1.7, 0.9, 2.3, 1.9, 2.9][:n])
    else:
        amp = np.array([0.3] + [0.0] * (n - 1))
        freq = np.array([0.5] + [0.0] * (n - 1))
    return exciting_joint_reference(q0, amp, freq)


def believed_min_eigenvalue(model, grouped: np.ndarray, configurations) -> float:
    """Return the smallest eigenvalue of the mass matrix rebuilt from P_e over configurations."""
    n = model.n_dof
    worst = float('inf')
    for q in configurations:
        m = np.column_stack([model.regressor(q, np.zeros(n), e) @ grouped for e in np.eye(n)])
        worst = min(worst, float(np.linalg.eigvalsh(0.5 * (m + m.T))[0]))
    return worst


def joint_tracking_error(model, grouped: np.ndarray, params: ControlParams, reference=None,
                         duration_s: float = 10.0, dt: float = 0.005,
                         settle_s: float = 1.0) -> np.ndarray:
    """
    Return max |q - q_r| per coordinate after ``settle_s`` (m, rad), computed torque believing P_e.

    The plant is the model itself; the reference defaults to :func:`sinusoid_reference`.
    """
    ref = sinusoid_reference(model) if reference is None else reference
    law = ComputedTorque(model, params.linearization, RegressorDynamics(model, grouped))
    q, _, _ = joint_tracking_run(model, law, ref, duration_s, dt)
    t = np.arange(len(q)) * dt
    q_r = np.array([ref(tt)[0] for tt in t])
    return np.abs(q - q_r)[t > settle_s].max(axis=0)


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
    q, qd, tau = joint_tracking_run(model, law, sinusoid_reference(model, exciting),
                                    duration_s, dt)
    ys, bs = identification_samples(model, q, qd, tau, dt)
    rls = RecursiveLeastSquares(len(wrong), params.identification, initial=wrong)
    for y, b in zip(ys, bs):
        rls.update(y, b)
    return rls, batch_least_squares(ys, bs, params.identification, scale=wrong)


@dataclasses.dataclass(frozen=True)
class RobotPlant:
    """
    The robot identification runs on: the models' dynamics plus what they leave out.

    The actuators saturate at ``axle_limit_nm`` / ``joint_limit_nm`` (below the controller's
    own limits, so the servo does hit them) and lose Coulomb friction f sign(omega) (smoothed
    over ``friction_smoothing`` rad/s) before the torque reaches the mechanism; the torque a
    robot measures (motor current) is the saturated command, before friction.
    """

    axle_limit_nm: float = 0.5
    joint_limit_nm: float = 2.5
    axle_coulomb_nm: float = 0.04
    joint_coulomb_nm: Tuple[float, ...] = (0.3, 0.15)
    friction_smoothing: float = 0.002

    def limits(self, model) -> np.ndarray:
        """Return the actuator torque limits, shape (3+n,)."""
        return np.array([self.axle_limit_nm] * 3 + [self.joint_limit_nm] * model.n_arm)

    def friction(self, model) -> np.ndarray:
        """Return the Coulomb coefficients (axles, joint 1..n) in :func:`coulomb_columns` order."""
        return np.array((self.axle_coulomb_nm,) + tuple(self.joint_coulomb_nm[:model.n_arm]))

    def step(self, model, q: np.ndarray, qd: np.ndarray, tau_cmd: np.ndarray, dt: float
             ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Apply one held torque; return (q, qd, the measured, i.e. saturated, torque)."""
        tau = np.clip(tau_cmd, -self.limits(model), self.limits(model))
        # B (tau - f sign(omega)) = B tau - C(q, qd) f, C from coulomb_columns
        loss = coulomb_columns(model, q, qd, self.friction_smoothing) @ self.friction(model)
        f_ext = -loss
        q, qd = integrator.step(model, q, qd, tau, dt, f_ext=f_ext)
        return q, qd, tau


@dataclasses.dataclass(frozen=True)
class RobotSensors:
    """
    What the robot measures: encoders, tachometers / odometry, motor currents.

    Positions: Gaussian noise ``position_noise`` (m, rad), then quantised to ``encoder_step``
    (rad on every angle, m on x, y). Velocities: Gaussian ``velocity_noise`` (m/s, rad/s).
    Torques: Gaussian noise ``torque_noise_fraction`` of each channel's RMS over the record.
    """

    position_noise: float = 1e-4
    encoder_step: float = 2.0 * np.pi / 2 ** 16
    velocity_noise: float = 1e-3
    torque_noise_fraction: float = 0.02

    def measure(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, seed: int
                ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return noisy, quantised copies of recorded (samples, dof) q, qd, tau."""
        rng = np.random.default_rng(seed)
        q_m = q + rng.normal(scale=self.position_noise, size=q.shape)
        q_m = np.round(q_m / self.encoder_step) * self.encoder_step
        qd_m = qd + rng.normal(scale=self.velocity_noise, size=qd.shape)
        rms = np.sqrt(np.mean(tau ** 2, axis=0))
        tau_m = tau + rng.normal(size=tau.shape) * (self.torque_noise_fraction * rms)
        return q_m, qd_m, tau_m


#: excitation trajectory of the identification runs: per coordinate (x, y, theta, q1, q2) a
#: sum of harmonics of 2 pi / 10 s: (harmonic, amplitude (m or rad), phase (rad))
EXCITATION = (((1, 0.25, 0.0), (3, 0.06, 1.0)),
              ((2, 0.2, 0.5), (5, 0.03, 2.0)),
              ((1, 0.6, 1.5), (4, 0.15, 0.3)),
              ((2, 0.7, 0.0), (7, 0.12, 1.2), (3, 0.3, 2.5)),
              ((3, 0.6, 0.7), (1, 0.3, 0.0), (6, 0.1, 1.9)))


def excitation_reference(q0: np.ndarray, period_s: float = 10.0, design=EXCITATION):
    """Return t -> (q_r, qd_r, qdd_r): the periodic :data:`EXCITATION` around q0."""
    w0 = 2.0 * np.pi / period_s

    def ref(t: float):
        q, qd, qdd = np.array(q0, float), np.zeros(len(q0)), np.zeros(len(q0))
        for i, terms in enumerate(design[:len(q0)]):
            for h, a, ph in terms:
                w = h * w0
                q[i] += a * np.sin(w * t + ph) - a * np.sin(ph)
                qd[i] += a * w * np.cos(w * t + ph)
                qdd[i] -= a * w * w * np.sin(w * t + ph)
        return q, qd, qdd
    return ref


class RobotIdentification(NamedTuple):
    """Result of :func:`identify_on_robot_data`."""

    rls: RecursiveLeastSquares   #: online estimate over the filtered samples
    batch: object                #: :class:`~omni_mm.control.identification.BatchResult`
    truth: np.ndarray            #: the plant's P_e followed by its Coulomb coefficients
    saturated_fraction: float    #: share of samples with an actuator at its limit


def identify_on_robot_data(model, wrong: np.ndarray, params: ControlParams, seed: int = 0,
                           filtered: bool = True, duration_s: float = 20.0,
                           dt: float = 0.005, plant: RobotPlant = RobotPlant(),
                           sensors: RobotSensors = RobotSensors(), half_width: int = 20,
                           decimate: int = 5) -> RobotIdentification:
    """
    Identify P_e from what a robot would record while its servo tracks :data:`EXCITATION`.

    The servo is the computed torque with the ``wrong`` parameters; the plant is
    :class:`RobotPlant` (saturation, Coulomb friction), the records pass through
    :class:`RobotSensors`. ``filtered``: :func:`~omni_mm.control.identification.filtered_samples`
    (zero-phase filtering, Coulomb columns); else the raw midpoint differences of
    :func:`identification_samples` on the measured signals.
    """
    law = ComputedTorque(model, params.linearization, RegressorDynamics(model, wrong))
    ref = excitation_reference(np.concatenate([[0.0, 0.0, 0.0], ARM_POSTURE[model.n_arm]]))
    q, qd = (np.array(v) for v in ref(0.0)[:2])
    qs, qds, taus = [], [], []
    saturated = False
    for k in range(int(round(duration_s / dt))):
        q_r, qd_r, qdd_r = ref(k * dt)
        out = law.torque(q, qd, law.joint_pd(q, qd, q_r, qd_r, qdd_r, dt, saturated))
        saturated = out.saturated
        qs.append(q)
        qds.append(qd)
        q, qd, tau = plant.step(model, q, qd, out.tau, dt)
        taus.append(tau)
    qs, qds, taus = np.array(qs), np.array(qds), np.array(taus)
    sat = float(np.mean(np.any(np.abs(taus) >= plant.limits(model) * (1 - 1e-9), axis=1)))
    q_m, qd_m, tau_m = sensors.measure(qs, qds, taus, seed)
    truth = np.concatenate([model.grouped_parameters(), plant.friction(model)])
    if filtered:
        ys, bs = filtered_samples(model, q_m, qd_m, tau_m, dt, half_width, decimate=decimate)
        initial = np.concatenate([wrong, 0.1 * np.ones(1 + model.n_arm)])
    else:
        ys, bs = identification_samples(model, np.vstack([q_m, q_m[-1:]]),
                                        np.vstack([qd_m, qd_m[-1:]]), tau_m, dt)
        ys, bs = ys[:-1], bs[:-1]
        initial = wrong
        truth = truth[:len(wrong)]
    rls = RecursiveLeastSquares(len(initial), params.identification, initial=initial)
    for y, b in zip(ys, bs):
        rls.update(y, b)
    return RobotIdentification(rls, batch_least_squares(ys, bs, params.identification,
                                                        scale=initial), truth, sat)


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


def physically_perturbed(rp, fraction: float, seed: Optional[int] = None):
    """
    Return robot params with every mass, inertia, centre of mass and friction wrong by ±fraction.

    Signs are random (seeded) or, without a seed, alternating in the order platform mass, yaw
    inertia, axle inertia, axle friction, then per link mass, centre of mass, inertia,
    friction. Masses, inertias and frictions stay positive for fraction < 1, so the model
    rebuilt from them (and its grouped parameters) is physical: its mass matrix is positive
    definite, unlike a ±fraction error on every grouped parameter independently.
    """
    if not 0.0 <= fraction < 1.0:
        raise ValueError(f'physically_perturbed: fraction {fraction} outside [0, 1)')
    arm, base = rp.arm, rp.base
    n_values = 4 + 4 * len(arm.masses_kg)
    if seed is None:
        signs = np.where(np.arange(n_values) % 2 == 0, 1.0, -1.0)
    else:
        signs = np.random.default_rng(seed).choice([-1.0, 1.0], size=n_values)
    f = iter(1.0 + fraction * signs)
    base = dataclasses.replace(base, mass_kg=base.mass_kg * next(f),
                               yaw_inertia_kgm2=base.yaw_inertia_kgm2 * next(f),
                               wheel_inertia_kgm2=base.wheel_inertia_kgm2 * next(f),
                               wheel_friction_nms=base.wheel_friction_nms * next(f))
    links = [(m * next(f), c * next(f), i * next(f), b * next(f)) for m, c, i, b in
             zip(arm.masses_kg, arm.com_m, arm.inertias_kgm2, arm.joint_friction_nms)]
    arm = dataclasses.replace(arm, masses_kg=tuple(v[0] for v in links),
                              com_m=tuple(v[1] for v in links),
                              inertias_kgm2=tuple(v[2] for v in links),
                              joint_friction_nms=tuple(v[3] for v in links))
    return dataclasses.replace(rp, arm=arm, base=base)


def physical_prior(n_links: int, fraction: float, seed: Optional[int] = None) -> np.ndarray:
    """Return the grouped parameters of the robot rebuilt from :func:`physically_perturbed`."""
    _, rp = robot(n_links)
    return MobileManipulator.from_params(physically_perturbed(rp, fraction, seed)
                                         ).grouped_parameters()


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
