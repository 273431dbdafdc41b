# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""A teleop tool publishing geometry_msgs/Twist on /robot1/cmd_vel drives robot1."""

import os
from pathlib import Path
import signal
import subprocess
import sys

from conftest import spin_until
import pytest

SIMULATOR = Path(sys.prefix) / 'lib' / 'omni_mm' / 'simulator'


@pytest.mark.ros
def test_twist_on_cmd_vel_drives_robot1(executor, ros_context, ros_env):
    import rclpy
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from visualization_msgs.msg import MarkerArray
    proc = subprocess.Popen([str(SIMULATOR), '--ros-args',
                             '-p', 'scenario:=single_find_object',
                             '-p', 'lockstep:=false', '-p', 'real_time_factor:=1.0'],
                            env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True)
    try:
        node = rclpy.create_node('teleop', context=ros_context)
        executor.add_node(node)
        poses, markers = [], []
        node.create_subscription(
            Odometry, '/robot1/odom',
            lambda m: poses.append((m.pose.pose.position.x, m.pose.pose.position.y)), 10)
        node.create_subscription(MarkerArray, '/sim/markers', markers.append, 10)
        pub = node.create_publisher(Twist, '/robot1/cmd_vel', 10)
        command = Twist()
        command.linear.y = 0.3  # sideways: the holonomic base needs no turn
        node.create_timer(0.05, lambda: pub.publish(command))
        assert spin_until(executor, lambda: len(poses) > 0, timeout_s=30.0), 'no odom'
        start = poses[-1]
        assert spin_until(executor, lambda: poses[-1][1] - start[1] > 0.2, timeout_s=20.0), \
            f'robot1 did not move sideways: {start} -> {poses[-1]}'
        assert abs(poses[-1][0] - start[0]) < 0.05, 'a pure sideways command moved it along x'
        assert spin_until(executor, lambda: len(markers) > 0, timeout_s=10.0), 'no markers'
        drawn = [m for m in markers[-1].markers if m.action != m.DELETEALL]
        assert {'obstacles', 'goal', 'objects', 'robots', 'arms'} <= {m.ns for m in drawn}
        assert all(m.header.frame_id == 'map' for m in drawn)
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=15.0)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
