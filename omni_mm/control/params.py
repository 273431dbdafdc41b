# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Parameters of the low-level control laws (``config/control.yaml``), as frozen dataclasses.

One dataclass per law; :class:`ControlParams` groups them. The YAML file holds the section
``control: ros__parameters:`` with one nested mapping per group (ROS flattens nested mappings
into dotted parameter names, e.g. ``impedance.stiffness_n_per_m``).
"""

import dataclasses
import math
from pathlib import Path
from typing import Optional, Sequence, Tuple, Union

from omni_mm.params import ConfigError, load_node_params, param, validate

#: Additional tasks of the extended Jacobian and their dimension.
TASK_DIMENSIONS = {
    'platform_yaw': 1,       # theta -> theta_d(t)
    'platform_offset': 2,    # (x, y) - p_ee -> base_offset_d, world frame
    'manipulability_q2': 1,  # q2 -> +-manipulability_q2_rad (w = l1 l2 |sin q2| maximal)
    'joint_q1': 1,           # q1 -> joint_q1_rad (arm heading relative to the platform)
    'obstacle_distance': 2,  # (x, y) - p_ee -> placement + the platform's obstacle deviation
}

SECTION = 'control'


@dataclasses.dataclass(frozen=True)
class IkParams:
    """Inverse kinematics with additional tasks (extended Jacobian, pseudo-inverse, DLS)."""

    method: str = param('extended', 'extended Jacobian or pseudo-inverse + null-space gradient',
                        choices=('extended', 'pseudoinverse'))
    additional_tasks: Tuple[str, ...] = param(
        ('platform_yaw', 'platform_offset'),
        'additional tasks appended to the end-effector task (extended method: must make the '
        'Jacobian square)', choices=tuple(TASK_DIMENSIONS), min_length=0)
    position_gain_per_s: float = param(10.0, 'closed-loop IK gain on the task error '
                                       '(velocity level)', unit='1/s', low=0.0, high=1000.0)
    kp_per_s2: float = param(100.0, 'task-space proportional gain (acceleration level)',
                             unit='1/s^2', low=0.0, high=1e5)
    kv_per_s: float = param(20.0, 'task-space derivative gain (acceleration level)',
                            unit='1/s', low=0.0, high=1e4)
    singular_threshold: float = param(0.02, 'smallest singular value of the task Jacobian '
                                      'below which damping is applied and singular is reported',
                                      low=0.0, high=10.0, low_open=True)
    damping_max: float = param(0.05, 'maximal damping factor lambda of damped least squares',
                               low=0.0, high=10.0)
    nullspace_gain: float = param(1.0, 'gain of the null-space gradient (pseudo-inverse method)',
                                  unit='1/s', low=0.0, high=100.0)
    manipulability_weight: float = param(1.0, 'weight of the arm manipulability in the '
                                         'null-space objective', low=0.0, high=1000.0)
    task_weight: float = param(1.0, 'weight of the additional tasks (as quadratic penalties) '
                               'in the null-space objective', low=0.0, high=1000.0)
    manipulability_q2_rad: float = param(1.5707963267948966, 'elbow angle of the '
                                         'manipulability task (sign follows the current elbow)',
                                         unit='rad', low=0.0, high=3.141592653589793)
    joint_q1_rad: float = param(0.0, 'arm heading relative to the platform for the joint_q1 '
                                'task', unit='rad', low=-3.141592653589793,
                                high=3.141592653589793)
    obstacle_platform_share: float = param(0.5, 'with the obstacle_distance task: share of '
                                           'F_obs that displaces the platform (the arm '
                                           'absorbs it) instead of bending the end-effector '
                                           'reference', low=0.0, high=1.0)
    platform_max_offset_m: float = param(0.15, 'obstacle_distance task: bound on the '
                                         "platform's obstacle deviation (what the arm can "
                                         'absorb away from its singularity)', unit='m',
                                         low=0.0, high=10.0, low_open=True)

    def __post_init__(self):
        """Validate every field."""
        validate(self, 'ik')


@dataclasses.dataclass(frozen=True)
class ImpedanceParams:
    """Fixed impedance M_d, B_d, K_d of the obstacle filter (used when fuzzy is disabled)."""

    mass_kg: float = param(2.0, 'desired inertia M_d', unit='kg', low=0.0, high=1e4,
                           low_open=True, dynamic=True)
    damping_ns_per_m: float = param(17.9, 'desired damping B_d', unit='N s/m', low=0.0,
                                    high=1e5, dynamic=True)
    stiffness_n_per_m: float = param(40.0, 'desired stiffness K_d', unit='N/m', low=0.0,
                                     high=1e6, dynamic=True)
    discretisation: str = param('exact', 'exact (zero-order-hold matrix exponential) or '
                                'implicit (backward Euler, unconditionally stable)',
                                choices=('exact', 'implicit'))
    max_offset_m: float = param(2.0, 'bound on |X_r - X_d| (a reference never runs away)',
                                unit='m', low=0.0, high=100.0, low_open=True)

    def __post_init__(self):
        """Validate every field."""
        validate(self, 'impedance')


@dataclasses.dataclass(frozen=True)
class ObstacleForceParams:
    """Virtual repulsive force from the ultrasonic ring."""

    law: str = param('linear', 'F_k(d): linear spring or potential (Khatib) law',
                     choices=('linear', 'potential'))
    influence_m: float = param(0.8, 'influence distance d_0: echoes farther give no force',
                               unit='m', low=0.0, high=20.0, low_open=True)
    spring_n_per_m: float = param(40.0, 'linear law: F_k = k (d_0 - d_k)', unit='N/m',
                                  low=0.0, high=1e5)
    potential_gain_n_m2: float = param(2.0, 'potential law: F_k = eta (1/d_k - 1/d_0) / d_k^2',
                                       unit='N m^2', low=0.0, high=1e4)
    min_range_m: float = param(0.05, 'ranges below this are clipped (potential law finite)',
                               unit='m', low=0.0, high=5.0, low_open=True)
    max_force_n: float = param(100.0, 'bound on |F_obs|', unit='N', low=0.0, high=1e5,
                               low_open=True)
    combine: str = param('sum', 'sum of the sensor forces or the strongest one only',
                         choices=('sum', 'max'))

    def __post_init__(self):
        """Validate every field."""
        validate(self, 'obstacle')


@dataclasses.dataclass(frozen=True)
class LinearizationParams:
    """Feedback linearisation (computed torque) with an outer PD(+I) loop and saturation."""

    form: str = param('input_output', 'input_output (task space, extended Jacobian) or '
                      'input_state (joint space, reference from the velocity IK)',
                      choices=('input_output', 'input_state'))
    kp_per_s2: float = param(100.0, 'joint-space proportional gain (input_state)',
                             unit='1/s^2', low=0.0, high=1e5)
    kv_per_s: float = param(20.0, 'joint-space derivative gain (input_state)', unit='1/s',
                            low=0.0, high=1e4)
    ki_per_s3: float = param(0.0, 'integral gain of the outer loop (frozen while saturated)',
                             unit='1/s^3', low=0.0, high=1e6)
    integral_limit: float = param(0.1, 'bound on each integrated error component',
                                  low=0.0, high=100.0)
    max_axle_torque_nm: float = param(5.0, 'axle torque limit', unit='N m', low=0.0,
                                      high=1e4, low_open=True)
    max_joint_torque_nm: float = param(20.0, 'arm joint torque limit', unit='N m', low=0.0,
                                       high=1e4, low_open=True)

    def __post_init__(self):
        """Validate every field."""
        validate(self, 'linearization')


@dataclasses.dataclass(frozen=True)
class LimitParams:
    """Velocity limits of the kinematic commands (scaled uniformly, direction kept)."""

    max_platform_speed_m_s: float = param(1.0, 'platform translational speed limit',
                                          unit='m/s', low=0.0, high=20.0, low_open=True)
    max_yaw_rate_rad_s: float = param(2.0, 'platform yaw rate limit', unit='rad/s', low=0.0,
                                      high=50.0, low_open=True)
    max_joint_speed_rad_s: float = param(2.0, 'arm joint speed limit', unit='rad/s',
                                         low=0.0, high=50.0, low_open=True)

    def __post_init__(self):
        """Validate every field."""
        validate(self, 'limits')


@dataclasses.dataclass(frozen=True)
class ComplyParams:
    """Admittance of the follower's end-effector reference to the measured wrist force."""

    mass_kg: float = param(2.0, 'admittance inertia', unit='kg', low=0.0, high=1e4,
                           low_open=True)
    damping_ns_per_m: float = param(30.0, 'admittance damping', unit='N s/m', low=0.0,
                                    high=1e5, low_open=True)
    stiffness_n_per_m: float = param(0.0, 'admittance stiffness (0: the reference follows '
                                     'the pull indefinitely)', unit='N/m', low=0.0, high=1e6)
    deadband_n: float = param(0.5, 'wrist forces below this magnitude are ignored', unit='N',
                              low=0.0, high=1e3)
    max_offset_m: float = param(50.0, 'bound on the admittance offset', unit='m', low=0.0,
                                high=1e3, low_open=True)
    max_speed_mps: float = param(0.5, 'largest platform speed of a complying follower: the '
                                 'command is scaled into it as into the robot limits',
                                 unit='m/s', low=0.0, high=100.0, low_open=True)
    obstacle_force: str = param('reference', "where a complying follower's obstacle force "
                                "acts: 'reference' (the impedance filter bends the reference, "
                                'as for any robot; the admittance, integrating the wrist '
                                "force, cancels that in steady state) or 'admittance' (with "
                                'the wrist force: the follower pushes its end of the object '
                                'away from the echoes and the team feels it; the impedance '
                                'filter keeps only the echo damper)',
                                choices=('reference', 'admittance'))

    def __post_init__(self):
        """Validate every field."""
        validate(self, 'comply')


@dataclasses.dataclass(frozen=True)
class ForceGuardParams:
    """
    The carrying leader's internal-force guard (kinematic mode, :mod:`omni_mm.control.pipeline`).

    While the wrist force is above ``start_n`` and the end-effector reference moves against
    it (stretching or squeezing the carried object), the whole command is scaled down,
    linearly to zero at ``stop_n``. Motion that relieves the force is never slowed.
    """

    enabled: bool = param(True, 'slow the leader down as the internal force rises')
    start_n: float = param(20.0, 'wrist force at which the slow-down starts', unit='N',
                           low=0.0, high=1e4)
    stop_n: float = param(40.0, 'wrist force at which the leader stands still', unit='N',
                          low=0.0, high=1e4, low_open=True)

    def __post_init__(self):
        """Validate every field and the order of the two thresholds."""
        validate(self, 'force_guard')
        if not self.stop_n > self.start_n:
            raise ConfigError(f'force_guard.stop_n: must be > start_n ({self.start_n}), '
                              f'got {self.stop_n}')

    def scale(self, f_wrist: Sequence[float], xd_ref: Sequence[float]) -> float:
        """
        Return the command scale in [0, 1] for the wrist force and the reference velocity.

        :param f_wrist: force the object exerts on the end effector, world frame, N
        :param xd_ref: end-effector reference velocity, world frame, m/s
        """
        f = math.hypot(f_wrist[0], f_wrist[1])
        if not self.enabled or f <= self.start_n:
            return 1.0
        if f_wrist[0] * xd_ref[0] + f_wrist[1] * xd_ref[1] >= 0.0:
            return 1.0   # moving with the pull relieves it
        return max(0.0, (self.stop_n - f) / (self.stop_n - self.start_n))


@dataclasses.dataclass(frozen=True)
class IdentificationParams:
    """Recursive and batch least squares of the grouped dynamic parameters."""

    forgetting_factor: float = param(0.999, 'RLS forgetting factor lambda', low=0.5, high=1.0)
    initial_covariance: float = param(1e4, 'RLS initial covariance P0 = p0 I', low=0.0,
                                      high=1e12, low_open=True)
    max_condition_number: float = param(1e4, 'column-scaled regressor condition number '
                                        'above which the data are not exciting', low=1.0,
                                        high=1e16)
    max_validation_residual: float = param(0.05, 'held-out residual RMS / RMS of B tau (worst '
                                           'channel) below which, with excitation, the '
                                           'estimate is reported converged', low=0.0,
                                           high=1.0, low_open=True)
    validation_samples: int = param(200, 'RLS: recent samples whose a-priori residuals decide '
                                    'convergence', low=1, high=10 ** 7)
    validation_fraction: float = param(0.3, 'batch LS: last fraction of the record held out '
                                       'for validation', low=0.0, high=0.9)
    min_samples: int = param(50, 'samples needed before convergence may be reported', low=1,
                             high=10 ** 9)

    def __post_init__(self):
        """Validate every field."""
        validate(self, 'identification')


@dataclasses.dataclass(frozen=True)
class PotentialFieldParams:
    """Potential-field baseline (attraction to the goal, repulsion from every echo)."""

    attraction_per_s: float = param(1.0, 'attractive velocity gain towards the goal',
                                    unit='1/s', low=0.0, high=100.0)
    repulsion_m3_per_s: float = param(0.05, 'repulsive gain eta of (1/d - 1/d_0)/d^2',
                                      unit='m^3/s', low=0.0, high=100.0)
    influence_m: float = param(0.8, 'influence distance d_0', unit='m', low=0.0, high=20.0,
                               low_open=True)
    min_range_m: float = param(0.05, 'ranges below this are clipped', unit='m', low=0.0,
                               high=5.0, low_open=True)
    max_speed_m_s: float = param(0.5, 'speed limit of the baseline', unit='m/s', low=0.0,
                                 high=20.0, low_open=True)

    def __post_init__(self):
        """Validate every field."""
        validate(self, 'potential_field')


@dataclasses.dataclass(frozen=True)
class VfhParams:
    """Vector Field Histogram baseline (Borenstein and Koren)."""

    n_sectors: int = param(72, 'sectors of the polar histogram', low=8, high=720)
    max_range_m: float = param(1.5, 'echoes beyond this are ignored', unit='m', low=0.0,
                               high=20.0, low_open=True)
    threshold: float = param(0.6, 'smoothed density above which a sector is blocked',
                             low=0.0, high=1e6, low_open=True)
    smoothing_sectors: int = param(2, 'half-width l of the smoothing window', low=0, high=50)
    robot_radius_m: float = param(0.3, 'robot radius used to enlarge every echo', unit='m',
                                  low=0.0, high=5.0)
    safety_m: float = param(0.1, 'extra enlargement margin', unit='m', low=0.0, high=5.0)
    speed_m_s: float = param(0.4, 'cruise speed of the baseline', unit='m/s', low=0.0,
                             high=20.0, low_open=True)
    min_speed_ratio: float = param(0.5, 'speed fraction kept in a dense chosen sector',
                                   low=0.0, high=1.0)

    def __post_init__(self):
        """Validate every field."""
        validate(self, 'vfh')


@dataclasses.dataclass(frozen=True)
class ControlParams:
    """All parameters of the whole-body controller (:mod:`omni_mm.control.pipeline`)."""

    ik: IkParams = dataclasses.field(default_factory=IkParams)
    impedance: ImpedanceParams = dataclasses.field(default_factory=ImpedanceParams)
    obstacle: ObstacleForceParams = dataclasses.field(default_factory=ObstacleForceParams)
    linearization: LinearizationParams = dataclasses.field(default_factory=LinearizationParams)
    limits: LimitParams = dataclasses.field(default_factory=LimitParams)
    comply: ComplyParams = dataclasses.field(default_factory=ComplyParams)
    force_guard: ForceGuardParams = dataclasses.field(default_factory=ForceGuardParams)
    identification: IdentificationParams = dataclasses.field(
        default_factory=IdentificationParams)
    potential_field: PotentialFieldParams = dataclasses.field(
        default_factory=PotentialFieldParams)
    vfh: VfhParams = dataclasses.field(default_factory=VfhParams)
    fuzzy_enabled: bool = param(True, 'schedule (M_d, B_d, K_d) with the fuzzy system of '
                                'config/fuzzy.yaml instead of the fixed impedance',
                                dynamic=True)

    def __post_init__(self):
        """Validate every field."""
        validate(self)

    @classmethod
    def load(cls, path: Optional[Union[str, Path]] = None) -> 'ControlParams':
        """
        Load ``control: ros__parameters:`` from ``path`` (default: installed control.yaml).

        :raises ConfigError: naming the file and the parameter when something is wrong
        """
        if path is None:
            from omni_mm.resources import config_path
            path = config_path('control.yaml')
        return load_node_params(cls, Path(path), SECTION)

    def replace(self, **groups) -> 'ControlParams':
        """Return a copy with some groups replaced (``ik=IkParams(...)``)."""
        return dataclasses.replace(self, **groups)


__all__ = ['ComplyParams', 'ConfigError', 'ControlParams', 'ForceGuardParams',
           'IdentificationParams',
           'IkParams', 'ImpedanceParams', 'LimitParams', 'LinearizationParams',
           'ObstacleForceParams', 'PotentialFieldParams', 'TASK_DIMENSIONS', 'VfhParams']
