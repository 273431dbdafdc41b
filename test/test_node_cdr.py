# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""CDR templates: the bytes the simulator publishes equal rclpy's own serialisation."""

import math
import random

from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from omni_mm.nodes import conversions as cv
from omni_mm.nodes.cdr import CdrReader, CdrTemplate
from omni_mm.nodes.simulator_node import ODOM_FIELDS, STAMP
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, LaserScan


def test_odometry_template_matches_rclpy_on_random_values():
    rng = random.Random(3)
    for child in ('robot1/base_link', 'r/base_link', 'a_much_longer_robot_name/base_link'):
        tpl = CdrTemplate(cv.odometry_msg(cv.to_time(0.0), (0, 0, 0), (0, 0, 0), 'map', child),
                          STAMP + ODOM_FIELDS)
        for _ in range(100):
            t = rng.uniform(0.0, 1.0e5)
            x, y, yaw, vx, vy, wz = (rng.uniform(-50.0, 50.0) for _ in range(6))
            stamp = cv.to_time(t)
            expected = serialize_message(cv.odometry_msg(stamp, (x, y, yaw), (vx, vy, wz),
                                                         'map', child))
            got = tpl.serialize(stamp.sec, stamp.nanosec, x, y, math.sin(yaw / 2),
                                math.cos(yaw / 2), vx, vy, wz)
            assert got == expected


@pytest.mark.parametrize('n_arm', [2, 3])
def test_joint_state_template_round_trips(n_arm):
    rng = random.Random(n_arm)
    names = cv.joint_names(n_arm)
    n = len(names)
    tpl = CdrTemplate(cv.joint_state_msg(cv.to_time(0.0), names, [0.0] * n, [0.0] * n,
                                         [0.0] * n), STAMP + ('position', 'velocity', 'effort'))
    for _ in range(50):
        stamp = cv.to_time(rng.uniform(0.0, 500.0))
        values = [[rng.gauss(0.0, 3.0) for _ in range(n)] for _ in range(3)]
        got = tpl.serialize(stamp.sec, stamp.nanosec, *values)
        assert got == serialize_message(cv.joint_state_msg(stamp, names, *values))
        msg = deserialize_message(got, JointState)
        assert list(msg.name) == names and list(msg.effort) == values[2]


def test_laser_scan_template_carries_float32_ranges_and_inf():
    ranges = [0.5, math.inf, 2.25, 3.0]
    proto = cv.laser_scan_msg(cv.to_time(0.0), 'robot1/base_link', [0.0] * 4, 0.1, 4.0, 0.1)
    tpl = CdrTemplate(proto, STAMP + ('ranges',))
    stamp = cv.to_time(12.34)
    expected = serialize_message(cv.laser_scan_msg(stamp, 'robot1/base_link', ranges, 0.1,
                                                   4.0, 0.1))
    got = tpl.serialize(stamp.sec, stamp.nanosec, ranges)
    # the bytes may differ only in the alignment padding after frame_id (rclpy leaves it
    # uninitialised): same length, same message
    assert len(got) == len(expected)
    a, b = deserialize_message(got, LaserScan), deserialize_message(expected, LaserScan)
    assert (a.header.stamp.sec, a.header.stamp.nanosec, a.header.frame_id) == \
        (stamp.sec, stamp.nanosec, 'robot1/base_link')
    assert list(a.ranges) == list(b.ranges) == [0.5, math.inf, 2.25, 3.0]
    assert (a.angle_min, a.angle_max, a.angle_increment, a.range_min, a.range_max) == \
        (b.angle_min, b.angle_max, b.angle_increment, b.range_min, b.range_max)


def test_clock_template():
    tpl = CdrTemplate(Clock(), ('clock.sec', 'clock.nanosec'))
    stamp = cv.to_time(7.02)
    assert tpl.serialize(stamp.sec, stamp.nanosec) == serialize_message(Clock(clock=stamp))


def test_bad_fields_and_values_are_named():
    with pytest.raises(ValueError, match='no field'):
        CdrTemplate(Twist(), ('linear.w',))
    with pytest.raises(ValueError, match='cannot patch'):
        CdrTemplate(JointState(), ('name',))
    tpl = CdrTemplate(Twist(), ('linear.x',))
    with pytest.raises(ValueError, match='1 fields'):
        tpl.serialize(1.0, 2.0)
    js = CdrTemplate(cv.joint_state_msg(cv.to_time(0.0), ['a', 'b'], [0.0, 0.0]),
                     ('position',))
    with pytest.raises(ValueError, match='3 values for a field of 2'):
        js.serialize([1.0, 2.0, 3.0])


def _odometry(rng, frame='map', child='robot1/base_link', z=0.0):
    msg = cv.odometry_msg(cv.to_time(rng.uniform(0.0, 1e4)),
                          [rng.uniform(-9, 9) for _ in range(3)],
                          [rng.uniform(-2, 2) for _ in range(3)], frame, child)
    msg.pose.pose.position.z = z
    return msg


def test_reader_reads_what_rclpy_reads_and_relearns_a_new_layout():
    rng = random.Random(7)
    fields = STAMP + ODOM_FIELDS
    reader = CdrReader(Odometry, fields)
    for frame, child, z in [('map', 'robot1/base_link', 0.0)] * 30 + \
            [('odom', 'r2/base_link', 0.0)] * 5 + [('map', 'robot1/base_link', 1.5)] * 5:
        msg = _odometry(rng, frame, child, z)
        data = serialize_message(msg)
        got = reader.read(data)
        back = deserialize_message(data, Odometry)
        p, t = back.pose.pose, back.twist.twist
        assert got == (back.header.stamp.sec, back.header.stamp.nanosec, p.position.x,
                       p.position.y, p.orientation.z, p.orientation.w, t.linear.x, t.linear.y,
                       t.angular.z)
    assert reader.slow == 3     # one per layout: the first, another frame, another constant


def test_reader_joint_states_and_bad_bytes():
    rng = random.Random(11)
    reader = CdrReader(JointState, STAMP + ('position', 'velocity', 'effort'))
    for names in [cv.joint_names(2)] * 10 + [cv.joint_names(3)] * 3 + [['b', 'a']] * 2:
        n = len(names)
        values = [[rng.gauss(0, 2) for _ in range(n)] for _ in range(3)]
        stamp = cv.to_time(rng.uniform(0, 100))
        data = serialize_message(cv.joint_state_msg(stamp, names, *values))
        got = reader.read(data)
        assert got == (stamp.sec, stamp.nanosec, *(tuple(v) for v in values))
    empty = serialize_message(cv.joint_state_msg(cv.to_time(1.0), ['a'], [0.5]))
    assert reader.read(empty)[2:] == ((0.5,), (), ())
    with pytest.raises(ValueError, match='cannot deserialise'):
        reader.read(b'\x00\x01\x00\x00\xff')
