# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Impedance control node of one robot (fuzzy adaptive impedance, actuator controller).

Subscribes ``joint_states``, ``odom``, ``reference`` (JSON), ``obstacle_force``,
``obstacle_damping`` (the echo damper, a 2x2 Float64MultiArray integrated with the impedance
filter), ``wrist_wrench`` and ``e_stop`` (latched); publishes ``cmd_vel``, ``joint_commands`` and
``impedance`` (Float64MultiArray [M_d, B_d, K_d]). With ``trigger: joint_states`` it answers
every joint_states message with exactly one cmd_vel and one joint_commands stamped like it
(lockstep); with ``trigger: timer`` it ticks every ``period_s``. The control law is
:class:`omni_mm.control.pipeline.WholeBodyController`. While the e-stop is true, the reference
is stale or idle, it sends zero velocities (the robot holds still, and holds what it grasps).

Dead man's switch: the watchdog renews ``e_stop`` at every check; once one was heard, none for
``watchdog_timeout_s`` of simulated time (a killed or frozen watchdog) stops the robot the same
way until the renewals come back (:class:`omni_mm.agent.watchdog.DeadMansSwitch`).
"""

import math
import sys
from typing import Dict, Optional

from geometry_msgs.msg import Twist, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from omni_mm import msgs
from omni_mm.agent.reference import (
    ImpedanceControlParams, reference_from_payload, select_mode, TrackedReference,
    with_wrist_heading)
from omni_mm.agent.watchdog import DeadMansSwitch
from omni_mm.control.pipeline import Reference, WholeBodyController
from omni_mm.models.mobile_manipulator import MobileManipulator
from omni_mm.nodes import conversions as cv
from omni_mm.nodes.agent_params import (
    declare_dataclass, declare_robot_model, joint_mismatch, on_change)
from omni_mm.nodes.cdr import CdrReader
from omni_mm.nodes.interfaces import latched_qos, reliable_qos
from omni_mm.nodes.node_tools import AgentNodeTools
from omni_mm.nodes.runner import run_nodes
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64MultiArray, MultiArrayDimension, String

AXLES = ('axle_1', 'axle_2', 'axle_3')


class ImpedanceControlNode(AgentNodeTools, Node):
    """Whole-body impedance controller and actuator interface of one robot."""

    def __init__(self, **kwargs) -> None:
        """Wire the inputs, the command publishers and the trigger."""
        super().__init__('impedance_control', **kwargs)
        self.params: ImpedanceControlParams = declare_dataclass(self, ImpedanceControlParams)
        self.model = MobileManipulator.from_params(declare_robot_model(self))
        self.n_arm = self.model.n_dof - 3
        self.joint_names = tuple(f'joint_{i + 1}' for i in range(self.n_arm))
        self.controller = self._make_controller(self.params)
        on_change(self, ImpedanceControlParams, lambda: self.params, self._apply)
        qos = reliable_qos(10)
        latched = latched_qos()
        # the per-step inputs are read from their CDR bytes (omni_mm.nodes.cdr.CdrReader)
        self._odom_reader = CdrReader(Odometry, cv.STAMP_FIELDS + cv.ODOM_FIELDS)
        self._joints_reader = CdrReader(JointState, cv.STAMP_FIELDS + cv.JOINT_FIELDS)
        self._wrench_reader = CdrReader(WrenchStamped, cv.WRENCH_FIELDS)
        self.create_subscription(JointState, 'joint_states', self._on_joints_raw, qos, raw=True)
        self.create_subscription(Odometry, 'odom', self._on_odom_raw, qos, raw=True)
        self.create_subscription(String, 'reference', self._on_reference, qos)
        self.create_subscription(Vector3Stamped, 'obstacle_force', self._on_force, qos)
        self.create_subscription(Float64MultiArray, 'obstacle_damping', self._on_damping, qos)
        self.create_subscription(WrenchStamped, 'wrist_wrench', self._on_wrench_raw, qos,
                                 raw=True)
        self.create_subscription(Bool, 'e_stop', self._on_e_stop, latched)
        self.pub_cmd_vel = self.create_publisher(Twist, 'cmd_vel', qos)
        self.pub_joints = self.create_publisher(JointState, 'joint_commands', qos)
        self.pub_impedance = self.create_publisher(Float64MultiArray, 'impedance', qos)
        self.e_stop = False
        self.dead_man = DeadMansSwitch(self.params.watchdog_timeout_s)
        self.reference: Optional[TrackedReference] = None
        self.odom: Optional[cv.OdomIn] = None
        self.joints: Optional[cv.JointsIn] = None
        self.pending: Optional[cv.JointsIn] = None
        self.f_obs = (0.0, 0.0, -math.inf)
        self.echo_damping = (np.zeros((2, 2)), -math.inf)
        self.f_wrist = (0.0, 0.0, -math.inf)
        self.need_reset = True
        self.wrist = (0.0, 0.0)   # 3-link arm: wrist heading to the platform, yaw held (rad)
        self.last_stamp: Optional[float] = None
        self.last_impedance_s = -math.inf
        self.mode = 'stop'
        self.answered = 0
        self.dropped: Dict[str, int] = {}
        self.errors = 0
        self.timer = None
        if self.params.trigger == 'timer':
            self.timer = self.create_timer(self.params.period_s, self._on_timer)

    # ------------------------------------------------------------------ parameters
    def _make_controller(self, p: ImpedanceControlParams) -> WholeBodyController:
        return WholeBodyController(self.model, p.control)

    def _apply(self, params: ImpedanceControlParams) -> None:
        self.params = params
        self.controller = self._make_controller(params)
        self.need_reset = True
        self.get_logger().info('parameters changed: controller rebuilt')

    # ------------------------------------------------------------------ inputs
    def _on_reference(self, msg: String) -> None:
        ref = self._decode('reference', msg.data,
                           lambda text: reference_from_payload(msgs.decode('reference', text)))
        if ref is None:
            return
        if self.reference is None or ref.mode != self.reference.mode:
            self.need_reset = self.need_reset or self.reference is None
        self.reference = ref

    def _on_force(self, msg: Vector3Stamped) -> None:
        self.f_obs = (msg.vector.x, msg.vector.y, self._now())

    def _on_damping(self, msg: Float64MultiArray) -> None:
        try:
            self.echo_damping = (cv.damping_matrix(msg), self._now())
        except ValueError as error:
            self._drop('obstacle_damping', error)

    def _on_wrench_raw(self, data: bytes) -> None:
        try:
            fx, fy = self._wrench_reader.read(data)
        except ValueError as error:
            self._drop('wrist_wrench', error)
            return
        self.f_wrist = (fx, fy, self._now())

    def _on_odom_raw(self, data: bytes) -> None:
        try:
            self._on_odom(cv.odom_in(self._odom_reader.read(data)))
        except ValueError as error:
            self._drop('odom', error)

    def _on_joints_raw(self, data: bytes) -> None:
        try:
            values, prototype = self._joints_reader.read_with_prototype(data)
        except ValueError as error:
            self._drop('joint_states', error)
            return
        self._on_joints(cv.joints_in(values, prototype))

    def _on_e_stop(self, msg: Bool) -> None:
        # every e_stop renews the permission (the watchdog publishes one per check)
        self.dead_man.heard(self._now() if self.get_clock().now().nanoseconds > 0 else None)
        if bool(msg.data) != self.e_stop:
            self.get_logger().warning(f'e-stop {"set" if msg.data else "cleared"}')
        self.e_stop = bool(msg.data)
        if self.e_stop:
            self.need_reset = True

    def _on_odom(self, msg: cv.OdomIn) -> None:
        self.odom = msg
        if self.pending is not None and msg.stamp_s >= self.pending.stamp_s:
            pending, self.pending = self.pending, None
            self._answer(pending)

    def _on_joints(self, msg: cv.JointsIn) -> None:
        self.joints = msg
        if self.params.trigger != 'joint_states':
            return
        if self.pending is not None:
            # the matching odom never came: answer the older step with the latest odom
            pending, self.pending = self.pending, None
            self._answer(pending)
        if self.odom is not None and self.odom.stamp_s >= msg.stamp_s:
            self._answer(msg)
        else:
            self.pending = msg

    def _on_timer(self) -> None:
        if self.joints is not None:
            self._answer(self.joints, stamp=self.get_clock().now().to_msg())

    # ------------------------------------------------------------------ control
    def _state(self, joints: cv.JointsIn):
        o = self.odom
        q_arm, qd_arm = cv.arm_joint_state(joints, self.joint_names)
        c, s = math.cos(o.yaw), math.sin(o.yaw)
        q = np.array([o.x, o.y, o.yaw, *q_arm])
        qd = np.array([c * o.vx - s * o.vy, s * o.vx + c * o.vy, o.wz, *qd_arm])
        return q, qd

    def _answer(self, joints: cv.JointsIn, stamp=None) -> None:
        stamp = joints.stamp if stamp is None else stamp
        now = self._now()
        mismatch = joint_mismatch(self.n_arm, [n for n in joints.name if n.startswith('joint_')])
        if mismatch:
            # hold: zero rates for the joints the robot has (an answer it accepts)
            self.get_logger().error(mismatch, throttle_duration_sec=5.0)
            self.need_reset = True
            self._publish(stamp, np.zeros(3), None, None, joints=[
                n for n in joints.name if n.startswith('joint_')])
            self.answered += 1
            return
        mode, why = select_mode(now, self.reference, self.e_stop, self.params,
                                watchdog_silent_s=self.dead_man.silent_s(now))
        twist = np.zeros(3)
        joint_velocities = np.zeros(self.n_arm)
        tau = None
        if mode != 'stop' and self.odom is not None:
            try:
                twist, joint_velocities, tau = self._control(
                    joints, cv.to_seconds(stamp), mode, now)
            except (ValueError, KeyError, IndexError, np.linalg.LinAlgError) as error:
                self.errors += 1
                self.get_logger().error(f'control step failed ({self.errors}): {error}',
                                        throttle_duration_sec=2.0)
                twist, joint_velocities, tau = np.zeros(3), np.zeros(self.n_arm), None
                self.need_reset = True
        elif mode == 'stop':
            self.need_reset = True
        if mode != self.mode:
            if why.startswith('watchdog lost'):
                self.get_logger().error(f'mode {self.mode} -> {mode} ({why})')
            else:
                self.get_logger().info(f'mode {self.mode} -> {mode} ({why})')
            self.mode = mode
        self._publish(stamp, twist, joint_velocities, tau)
        self.answered += 1

    def _control(self, joints: cv.JointsIn, t: float, mode: str, now: float):
        q, qd = self._state(joints)
        if self.need_reset:
            self.controller.reset(q)
            self.wrist = (float(self.model.end_effector(q)[-1] - q[2]), float(q[2])) \
                if self.model.n_task == 3 else (0.0, 0.0)
            self.need_reset = False
            self.last_stamp = None
        dt = self.params.max_dt_s if self.last_stamp is None else t - self.last_stamp
        if not dt > 0.0:
            dt = min(self.params.period_s, self.params.max_dt_s)
        dt = min(dt, self.params.max_dt_s)
        self.last_stamp = t
        r = self.reference
        f_obs = np.array(self.f_obs[:2]) if now - self.f_obs[2] <= self.params.force_timeout_s \
            else np.zeros(2)
        f_obs = f_obs * r.obstacle_gain
        damping, damping_s = self.echo_damping
        damping = damping * r.obstacle_gain if now - damping_s <= self.params.force_timeout_s \
            else None
        f_wrist = np.array(self.f_wrist[:2]) \
            if now - self.f_wrist[2] <= self.params.wrench_timeout_s else np.zeros(2)
        x_d, xd_d, xdd_d = r.x_d, r.xd_d, r.xdd_d
        if self.model.n_task == 3:   # the 3-link arm's task has the wrist heading too
            x_d, xd_d, xdd_d = with_wrist_heading(x_d, xd_d, xdd_d, r.theta_d, *self.wrist,
                                                  phi_now_rad=self.model.end_effector(q)[-1],
                                                  max_error_rad=self.params.wrist_max_error_rad)
        ref = Reference(x_d=np.array(x_d), xd_d=np.array(xd_d), xdd_d=np.array(xdd_d),
                        theta_d=r.theta_d,
                        base_offset=None if r.base_offset is None else np.array(r.base_offset))
        out = self.controller.step(t, q, qd, ref, f_obs, dt, mode=mode, f_wrist=f_wrist,
                                   echo_damping=damping)
        if now - self.last_impedance_s >= self.params.impedance_period_s:
            self.last_impedance_s = now
            msg = Float64MultiArray()
            msg.layout.dim = [MultiArrayDimension(label='M_d_B_d_K_d', size=3, stride=3)]
            msg.data = [float(v) for v in out.impedance]
            self.pub_impedance.publish(msg)
        tau = out.tau if mode == 'dynamic' else None
        return np.asarray(out.twist_base), np.asarray(out.joint_velocities), tau

    def _publish(self, stamp, twist: np.ndarray, joint_velocities: Optional[np.ndarray],
                 tau: Optional[np.ndarray], joints: Optional[list] = None) -> None:
        cmd = Twist()
        cmd.linear.x, cmd.linear.y, cmd.angular.z = (float(v) for v in twist)
        self.pub_cmd_vel.publish(cmd)
        js = JointState()
        js.header.stamp = stamp
        if tau is not None:
            js.name = list(AXLES + self.joint_names)
            js.effort = [float(v) for v in tau]
        elif joints is not None:
            js.name, js.velocity = list(joints), [0.0] * len(joints)
        else:
            js.name = list(self.joint_names)
            js.velocity = [float(v) for v in joint_velocities]
        self.pub_joints.publish(js)


def main(args=None) -> int:
    """Run the impedance_control node alone."""
    return run_nodes(lambda: [ImpedanceControlNode()], args)


if __name__ == '__main__':
    sys.exit(main())
