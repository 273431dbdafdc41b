# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Message <-> core conversions shared by the nodes (the only place they are written).

Small, stable functions: yaw <-> quaternion, time stamps, and the hardware-interface messages
of docs/interfaces.md (``Odometry``, ``JointState``, ``LaserScan``, ``Twist``,
``WrenchStamped``) and the echo damper's matrix (``Float64MultiArray``). Parameters are
declared by :mod:`omni_mm.nodes.agent_params`. Core types are plain tuples and numpy arrays
in SI units and radians; frames follow REP 105.
"""

import math
from typing import List, NamedTuple, Optional, Sequence, Tuple

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Quaternion, Twist, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from sensor_msgs.msg import JointState, LaserScan
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

AXLE_NAMES = ('axle_1', 'axle_2', 'axle_3')


# ------------------------------------------------------------------------------- time
def to_time(seconds: float) -> Time:
    """Return a ``builtin_interfaces/Time`` for a time in seconds (rounded to 1 ns)."""
    ns = int(round(seconds * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def to_seconds(stamp: Time) -> float:
    """Return the seconds of a ``builtin_interfaces/Time``."""
    return stamp.sec + stamp.nanosec * 1e-9


def stamp_key(stamp: Time) -> int:
    """Return a stamp as integer nanoseconds: the exact key the lockstep compares."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


# -------------------------------------------------------------------------- rotations
def yaw_to_quaternion(yaw: float) -> Quaternion:
    """Return the quaternion of a rotation by ``yaw`` about z."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


def quaternion_to_yaw(q) -> float:
    """Return the yaw (rotation about z) of a quaternion with fields ``x, y, z, w``."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


# ---------------------------------------------------------------------------- odometry
def odometry_msg(stamp: Time, pose: Sequence[float], twist_body: Sequence[float],
                 frame_id: str = 'map', child_frame_id: str = 'base_link') -> Odometry:
    """
    Return an ``Odometry``: pose ``(x, y, yaw)`` in ``frame_id``, twist in the child frame.

    :param twist_body: ``(vx, vy, wz)`` in ``base_link``
    """
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    msg.pose.pose.position.x = float(pose[0])
    msg.pose.pose.position.y = float(pose[1])
    msg.pose.pose.orientation = yaw_to_quaternion(float(pose[2]))
    msg.twist.twist.linear.x = float(twist_body[0])
    msg.twist.twist.linear.y = float(twist_body[1])
    msg.twist.twist.angular.z = float(twist_body[2])
    return msg


def odometry_to_pose_twist(msg: Odometry) -> Tuple[np.ndarray, np.ndarray]:
    """Return ``(pose (x, y, yaw), twist (vx, vy, wz) in base_link)`` of an ``Odometry``."""
    p = msg.pose.pose
    t = msg.twist.twist
    return (np.array([p.position.x, p.position.y, quaternion_to_yaw(p.orientation)]),
            np.array([t.linear.x, t.linear.y, t.angular.z]))


# ------------------------------------------------------------------------------ joints
def joint_names(n_arm: int) -> List[str]:
    """Return the joint names of the interface: ``axle_1..3`` then ``joint_1..n``."""
    return list(AXLE_NAMES) + [f'joint_{i + 1}' for i in range(n_arm)]


def joint_state_msg(stamp: Time, names: Sequence[str], position: Sequence[float] = (),
                    velocity: Sequence[float] = (), effort: Sequence[float] = ()) -> JointState:
    """Return a ``JointState`` (also the type of ``joint_commands``)."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(names)
    msg.position = [float(v) for v in position]
    msg.velocity = [float(v) for v in velocity]
    msg.effort = [float(v) for v in effort]
    return msg


def joint_values(msg: JointState, field: str, names: Sequence[str]) -> Optional[np.ndarray]:
    """
    Return ``msg.<field>`` ordered as ``names``, or ``None`` when the field is empty.

    With empty ``msg.name`` the values are taken in interface order.

    :raises ValueError: when a name is missing or the lengths disagree
    """
    values = list(getattr(msg, field))
    if not values:
        return None
    if not msg.name:
        if len(values) != len(names):
            raise ValueError(f'{field}: {len(values)} values, expected {len(names)}')
        return np.array(values, dtype=float)
    if len(msg.name) != len(values):
        raise ValueError(f'{field}: {len(values)} values for {len(msg.name)} names')
    lookup = dict(zip(msg.name, values))
    missing = [n for n in names if n not in lookup]
    if missing:
        raise ValueError(f'{field}: missing joint {missing[0]!r}')
    return np.array([lookup[n] for n in names], dtype=float)


def arm_joint_state(msg: JointState, names: Sequence[str]) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return ``(position, velocity)`` of the joints ``names`` in a ``joint_states`` message.

    ``msg`` is a ``JointState`` or a :class:`JointsIn` (read from the CDR bytes).

    The velocity is zero when the message carries none (or not one per name): a robot that
    reports only positions is taken as still, as the simulator's first message is.

    :raises ValueError: when a name is missing or the positions do not match the names
    """
    position = joint_values(msg, 'position', names)
    if position is None:
        raise ValueError('position: no values')
    velocity = None
    if len(msg.velocity) == len(msg.name):
        velocity = joint_values(msg, 'velocity', names)
    return position, np.zeros(len(names)) if velocity is None else velocity


# -------------------------------------------------------------------------------- sonar
def laser_scan_msg(stamp: Time, frame_id: str, ranges: Sequence[float], range_min: float,
                   range_max: float, scan_time_s: float = 0.0) -> LaserScan:
    """Return the sonar ring as a ``LaserScan``: sensor k at bearing ``2 pi k / N``."""
    n = len(ranges)
    msg = LaserScan()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.angle_min = 0.0
    msg.angle_increment = 2.0 * math.pi / n if n else 0.0
    msg.angle_max = msg.angle_increment * (n - 1) if n else 0.0
    msg.scan_time = float(scan_time_s)
    msg.range_min = float(range_min)
    msg.range_max = float(range_max)
    msg.ranges = [float(r) for r in ranges]
    return msg


def laser_scan_to_arrays(msg: LaserScan) -> Tuple[np.ndarray, np.ndarray]:
    """Return ``(bearings in base_link, ranges)`` of a ``LaserScan`` (``inf`` = no echo)."""
    ranges = np.array(msg.ranges, dtype=float)
    return msg.angle_min + msg.angle_increment * np.arange(len(ranges)), ranges


# ------------------------------------------------------------------------ twist, wrench
def twist_msg(twist_body: Sequence[float]) -> Twist:
    """Return a ``Twist`` from ``(vx, vy, wz)``."""
    msg = Twist()
    msg.linear.x, msg.linear.y, msg.angular.z = (float(v) for v in twist_body)
    return msg


def twist_to_array(msg: Twist) -> np.ndarray:
    """Return ``(vx, vy, wz)`` of a ``Twist`` (the other components are ignored)."""
    return np.array([msg.linear.x, msg.linear.y, msg.angular.z], dtype=float)


def wrench_msg(stamp: Time, frame_id: str, force: Sequence[float],
               torque_z: float = 0.0) -> WrenchStamped:
    """Return a ``WrenchStamped`` with a planar force ``(fx, fy)`` and a moment about z."""
    msg = WrenchStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.wrench.force.x = float(force[0])
    msg.wrench.force.y = float(force[1])
    msg.wrench.torque.z = float(torque_z)
    return msg


def damping_matrix_msg(damping: Sequence[Sequence[float]]) -> Float64MultiArray:
    """Return a 2x2 matrix (the echo damper D, N s/m) as a row-major Float64MultiArray."""
    d = np.asarray(damping, dtype=float).reshape(2, 2)
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label='row', size=2, stride=4),
                      MultiArrayDimension(label='col', size=2, stride=2)]
    msg.data = [float(v) for v in d.ravel()]
    return msg


def damping_matrix(msg: Float64MultiArray) -> np.ndarray:
    """
    Return the 2x2 damping matrix of a row-major Float64MultiArray.

    :raises ValueError: not 4 finite values, not symmetric, or not positive semi-definite
        (a damper that feeds energy in), each named
    """
    data = np.asarray(list(msg.data), dtype=float)
    if data.shape != (4,):
        raise ValueError(f'obstacle_damping: expected 4 values (a 2x2 matrix), got {data.size}')
    if not np.all(np.isfinite(data)):
        raise ValueError(f'obstacle_damping: values must be finite, got {data.tolist()}')
    d = data.reshape(2, 2)
    scale = max(1.0, float(np.abs(d).max()))
    if abs(d[0, 1] - d[1, 0]) > 1e-9 * scale:
        raise ValueError(f'obstacle_damping: not symmetric, {d.tolist()}')
    if float(np.linalg.eigvalsh(d).min()) < -1e-9 * scale:
        raise ValueError(f'obstacle_damping: not positive semi-definite, {d.tolist()}')
    return d


# ----------------------------------------------------- per-step inputs read from CDR bytes
class OdomIn(NamedTuple):
    """An ``Odometry`` as the controller uses it: pose in ``map``, twist in ``base_link``."""

    stamp: Time
    stamp_s: float
    x: float
    y: float
    yaw: float
    vx: float
    vy: float
    wz: float


class JointsIn(NamedTuple):
    """A ``JointState`` as the controller uses it (velocity empty when not given per name)."""

    stamp: Time
    stamp_s: float
    name: Tuple[str, ...]
    position: Tuple[float, ...]
    velocity: Tuple[float, ...]


#: the fields of the per-step messages read from their CDR bytes (omni_mm.nodes.cdr.CdrReader)
STAMP_FIELDS = ('header.stamp.sec', 'header.stamp.nanosec')
ODOM_FIELDS = ('pose.pose.position.x', 'pose.pose.position.y', 'pose.pose.orientation.x',
               'pose.pose.orientation.y', 'pose.pose.orientation.z', 'pose.pose.orientation.w',
               'twist.twist.linear.x', 'twist.twist.linear.y', 'twist.twist.angular.z')
JOINT_FIELDS = ('position', 'velocity')
WRENCH_FIELDS = ('wrench.force.x', 'wrench.force.y')


def odom_in(values: Sequence) -> OdomIn:
    """Return the :class:`OdomIn` of the values a reader of :data:`ODOM_FIELDS` gave."""
    sec, nanosec, x, y, qx, qy, qz, qw, vx, vy, wz = values
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return OdomIn(Time(sec=sec, nanosec=nanosec), sec + nanosec * 1e-9, x, y, yaw, vx, vy, wz)


def joints_in(values: Sequence, prototype: JointState) -> JointsIn:
    """Return the :class:`JointsIn` of a reader's values and the message of that layout."""
    sec, nanosec, position, velocity = values
    names = tuple(prototype.name)
    return JointsIn(Time(sec=sec, nanosec=nanosec), sec + nanosec * 1e-9, names,
                    tuple(position), tuple(velocity) if len(velocity) == len(names) else ())
