# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Smoke test of the ROS 2 route: two rclpy nodes in separate processes exchange messages.

Proves that the installed wheels (rclpy, std_msgs, Fast DDS) discover each other across
processes on this host, on this test process' own ROS_DOMAIN_ID.
"""

import signal
import subprocess
import sys
import textwrap

from conftest import spin_until
import pytest

TALKER = textwrap.dedent("""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node('smoke_talker')
    pub = node.create_publisher(String, 'omni_mm_smoke', 10)
    count = [0]
    def tick():
        count[0] += 1
        pub.publish(String(data=f'hello {count[0]}'))
    node.create_timer(0.05, tick)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
""")


@pytest.mark.ros
def test_two_processes_exchange_messages(executor, ros_context, ros_env):
    from std_msgs.msg import String
    import rclpy
    proc = subprocess.Popen([sys.executable, '-c', TALKER], env=ros_env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        node = rclpy.create_node('smoke_listener', context=ros_context)
        executor.add_node(node)
        received = []
        node.create_subscription(String, 'omni_mm_smoke', lambda m: received.append(m.data), 10)
        assert spin_until(executor, lambda: len(received) >= 5, timeout_s=30.0), \
            f'received {received} from the other process'
        assert all(text.startswith('hello ') for text in received)
        numbers = [int(text.split()[1]) for text in received]
        assert numbers == sorted(numbers), 'a reliable topic delivers in order'
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
