# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Perception node of one robot, sampling odom, joints, sonar and detections periodically.

Subscribes ``odom``, ``joint_states``, ``sonar``, ``detections`` and ``behaviour_state`` (which
object the behaviour layer works on: its echoes are not obstacles); publishes ``obstacle_force``
(geometry_msgs/Vector3Stamped, map frame, N), ``obstacle_damping`` (std_msgs/Float64MultiArray,
the echo damper D as a row-major 2x2 matrix in the map frame, N s/m, for impedance_control's
filter; only with ``echo_damping_mode: filter``) and ``perception`` (JSON ``perception``)
every ``period_s``. The logic is :mod:`omni_mm.agent.perception`; F_obs is the control
library's law (:mod:`omni_mm.control.obstacle_force`), the VFH histogram its
:mod:`omni_mm.control.vfh`.
"""

import sys
from typing import Dict, Optional

from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from omni_mm import msgs
from omni_mm.agent.perception import (
    Detections, Joints, ObjectSeen, Odom, perceive, PerceptionParams, ReactionStore, Scan)
from omni_mm.control.obstacle_force import obstacle_force
from omni_mm.control.params import ObstacleForceParams, VfhParams
from omni_mm.control.vfh import polar_histogram
from omni_mm.models.mobile_manipulator import MobileManipulator
from omni_mm.msgs import PayloadError
from omni_mm.nodes import conversions as cv
from omni_mm.nodes import latest
from omni_mm.nodes.agent_params import (
    declare_dataclass, declare_nested, declare_robot_model, joint_mismatch)
from omni_mm.nodes.cdr import CdrReader
from omni_mm.nodes.interfaces import reliable_qos
from omni_mm.nodes.node_tools import AgentNodeTools, decode_behaviour, robot_id_of
from omni_mm.nodes.runner import run_nodes
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from sensor_msgs.msg import JointState, LaserScan
from std_msgs.msg import Float64MultiArray, String


class PerceptionNode(AgentNodeTools, Node):
    """Perception and reaction module of one robot."""

    def __init__(self, **kwargs) -> None:
        """Wire subscriptions, publishers and the sampling timer."""
        super().__init__('perception', **kwargs)
        self.params: PerceptionParams = declare_dataclass(self, PerceptionParams)
        self.declare_parameter('robot_id', '', ParameterDescriptor(
            description='id of this robot; empty = the namespace without its slash',
            read_only=True))
        self.robot = robot_id_of(self, self.get_parameter('robot_id').value)
        robot_params = declare_robot_model(self)
        obstacle = declare_nested(self, ObstacleForceParams, 'control.obstacle')
        vfh = declare_nested(self, VfhParams, 'control.vfh')
        self.model = MobileManipulator.from_params(robot_params)
        self.ring_radius_m = robot_params.sonar.mount_radius_m
        self._law = lambda r, b: obstacle_force(r, b, 0.0, obstacle).force_base
        self._histogram = lambda r, b, yaw: polar_histogram(r, b, yaw, vfh)
        self.store = ReactionStore(self.params)
        self.dropped: Dict[str, int] = {}
        qos10 = reliable_qos(10)
        qos5 = reliable_qos(5)
        # odom and joint_states come every simulator step: kept raw, decoded once per tick
        odom = CdrReader(Odometry, cv.STAMP_FIELDS + cv.ODOM_FIELDS)
        joints = CdrReader(JointState, cv.STAMP_FIELDS + cv.JOINT_FIELDS)
        self.raw_odom = latest.attach(self, Odometry, 'odom', qos10,
                                      decode=lambda data: cv.odom_in(odom.read(data)))
        self.raw_joints = latest.attach(
            self, JointState, 'joint_states', qos10,
            decode=lambda data: cv.joints_in(*joints.read_with_prototype(data)))
        self.create_subscription(LaserScan, 'sonar', self._on_sonar, qos5)
        self.create_subscription(String, 'detections', self._on_detections, qos5)
        self.create_subscription(String, 'behaviour_state', self._on_behaviour, qos5)
        self.pub_force = self.create_publisher(Vector3Stamped, 'obstacle_force', qos10)
        self.pub_damping = self.create_publisher(Float64MultiArray, 'obstacle_damping', qos10)
        self.pub_perception = self.create_publisher(String, 'perception', qos10)
        self.timer = self.create_timer(self.params.period_s, self._tick)
        self.last: Optional[object] = None

    # ------------------------------------------------------------------ inputs
    def _on_odom(self, msg: cv.OdomIn) -> None:
        self.store.update('odom', msg.stamp_s, Odom(
            stamp_s=msg.stamp_s, x=msg.x, y=msg.y, yaw=msg.yaw, vx=msg.vx, vy=msg.vy,
            wz=msg.wz))

    def _on_joints(self, msg: cv.JointsIn) -> None:
        n_arm = self.model.n_dof - 3
        mismatch = joint_mismatch(n_arm, [n for n in msg.name if n.startswith('joint_')])
        if mismatch:   # held: the joints stay stale, the snapshot says so
            self.get_logger().error(mismatch, throttle_duration_sec=5.0)
            return
        try:
            pos, vel = cv.arm_joint_state(msg, cv.joint_names(n_arm)[3:])
        except ValueError as error:
            self.get_logger().error(f'joint_states: {error}', throttle_duration_sec=5.0)
            return
        pos, vel = tuple(float(v) for v in pos), tuple(float(v) for v in vel)
        self.store.update('joint_states', msg.stamp_s,
                          Joints(stamp_s=msg.stamp_s, position=pos, velocity=vel))

    def _on_sonar(self, msg: LaserScan) -> None:
        self.store.update('sonar', cv.to_seconds(msg.header.stamp), Scan(
            stamp_s=cv.to_seconds(msg.header.stamp), angle_min=msg.angle_min,
            angle_increment=msg.angle_increment, ranges=tuple(float(r) for r in msg.ranges),
            range_min=msg.range_min, range_max=msg.range_max))

    def _on_detections(self, msg: String) -> None:
        data = self._decode('detections', msg.data)
        if data is None:
            return
        objects = tuple(ObjectSeen(
            object_id=o['id'], pose=tuple(o['pose']), carriers=int(o['carriers']),
            grasp_points=tuple(tuple(p) for p in o['grasp_points']),
            taken=tuple(bool(t) and not bool(m) for t, m in zip(o['taken'], o['mine'])),
            mine=any(bool(m) for m in o['mine']))
            for o in data['objects'])
        self.store.update('detections', float(data['stamp_s']),
                          Detections(stamp_s=float(data['stamp_s']), objects=objects))

    def _on_behaviour(self, msg: String) -> None:
        data = self._decode('behaviour_state', msg.data, decode_behaviour)
        if data is None:
            return
        self.store.set_behaviour(data.get('state'), data.get('object_id'),
                                 data.get('grasp_index'))

    # ------------------------------------------------------------------ sampling
    def _take_raw(self) -> None:
        for name, raw, handle in (('odom', self.raw_odom, self._on_odom),
                                  ('joint_states', self.raw_joints, self._on_joints)):
            try:
                msg = raw.take()
            except ValueError as error:
                self._drop(name, error)
                continue
            if msg is not None:
                handle(msg)

    def _tick(self) -> None:
        self._take_raw()
        now = self._now()
        snap = perceive(self.store, now, self.robot, self._law,
                        ee_of=lambda q: self.model.end_effector(q),
                        histogram=self._histogram, ring_radius_m=self.ring_radius_m)
        self.last = snap
        force = Vector3Stamped()
        force.header.stamp = self.get_clock().now().to_msg()
        force.header.frame_id = 'map'
        force.vector.x, force.vector.y = float(snap.f_obs[0]), float(snap.f_obs[1])
        self.pub_force.publish(force)
        if self.params.echo_damping_mode == 'filter':
            # (force mode: the damper is in F_obs, nobody integrates the matrix)
            dxx, dxy, dyy = snap.echo_damping
            self.pub_damping.publish(cv.damping_matrix_msg(((dxx, dxy), (dxy, dyy))))
        try:
            text = msgs.encode('perception', snap.to_payload())
        except PayloadError as error:
            self.get_logger().error(f'perception payload invalid: {error}',
                                    throttle_duration_sec=5.0)
            return
        self.pub_perception.publish(String(data=text))
        if snap.stale:
            self.get_logger().debug(f'stale inputs: {", ".join(snap.stale)}',
                                    throttle_duration_sec=5.0)


def main(args=None) -> int:
    """Run the perception node alone."""
    return run_nodes(lambda: [PerceptionNode()], args)


if __name__ == '__main__':
    sys.exit(main())
