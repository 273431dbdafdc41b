# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
One simulated mobile manipulator: its model, state, active command and counters.

:class:`omni_mm.world.world.World` keeps one :class:`Robot` per scenario robot and steps them;
:class:`Limits` are the actuator and command limits it checks commands and torques against.
"""

import dataclasses
import math
from typing import Optional, Sequence, Tuple

import numpy as np

#: the command modes of a robot (``Robot.mode``)
MODES = ('kinematic', 'effort')


@dataclasses.dataclass(frozen=True)
class Limits:
    """Actuator and command limits of one robot (from ``RobotParams.limits``)."""

    max_platform_speed_mps: float
    max_yaw_rate_radps: float
    max_joint_speed_radps: float
    max_axle_torque_nm: float
    max_joint_torque_nm: float


class Robot:
    """One mobile manipulator: model, state, active command and counters."""

    def __init__(self, rid: str, model, rp, pose: Sequence[float],
                 q_arm: Optional[Sequence[float]]) -> None:
        """Place the robot at rest at ``pose`` with its arm at ``q_arm`` (default: bent)."""
        self.id = rid
        self.model = model
        self.params = rp
        lim = rp.limits
        self.limits = Limits(lim.max_platform_speed_mps, lim.max_yaw_rate_radps,
                             lim.max_joint_speed_radps, lim.max_axle_torque_nm,
                             lim.max_joint_torque_nm)
        self.n_arm = model.n_arm
        self.n_dof = model.n_dof
        self.radius = float(rp.body_radius_m)
        if q_arm is None:
            q_arm = (0.0, math.pi / 2.0, -math.pi / 2.0)[:self.n_arm] if self.n_arm == 3 \
                else (-math.pi / 4.0, math.pi / 2.0)
        self.q = np.concatenate([np.asarray(pose, dtype=float), np.asarray(q_arm, dtype=float)])
        self.qd = np.zeros(self.n_dof)
        self.axles = np.zeros(3)
        self.axle_rates = np.zeros(3)
        self.tau = np.zeros(self.n_dof)
        self.f_ee = np.zeros(2)
        # commands (receipt times in simulated seconds; None = never received)
        self.mode = 'kinematic'
        self.twist_cmd = np.zeros(3)
        self.twist_time: Optional[float] = None
        self.arm_cmd = np.zeros(self.n_arm)
        self.effort_cmd = np.zeros(self.n_dof)
        self.joint_time: Optional[float] = None
        self.ref = np.zeros(self.n_dof)
        self.estop = False
        self.timed_out = False
        self.stopping = False
        # counters
        self.commands_rejected = 0
        self.last_rejection = ''
        self.command_timeouts = 0
        self.lockstep_timeouts = 0
        self.distance_m = 0.0
        self.grasp: Optional[Tuple[str, int]] = None
        self.grasps_lost = 0

    def twist_body(self) -> np.ndarray:
        """Return the platform twist (vx, vy, wz) in ``base_link``."""
        c, s = math.cos(self.q[2]), math.sin(self.q[2])
        return np.array([c * self.qd[0] + s * self.qd[1], -s * self.qd[0] + c * self.qd[1],
                         self.qd[2]])

    def ee(self) -> np.ndarray:
        """Return the end-effector position in ``map``, shape (2,)."""
        return self.model.end_effector(self.q)[:2]

    def ee_velocity(self) -> np.ndarray:
        """Return the end-effector velocity in ``map``, shape (2,)."""
        return self.model.jacobian(self.q)[:2] @ self.qd
