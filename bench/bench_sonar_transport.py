# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Benchmark: how to carry the ultrasonic ring — one LaserScan per scan, or one Range per sensor.

Publishes ``--scans`` scans of an N-sensor ring from one node to another in the same process
(one executor) and measures the wall time until every reading has been delivered, for
(a) one sensor_msgs/LaserScan per scan (the choice in docs/interfaces.md) and (b) N
sensor_msgs/Range messages per scan on one topic. Prints both times and their ratio; the two
are measured in the same run, alternating, so machine noise affects both alike.

usage: ``python bench/bench_sonar_transport.py [--sensors 16] [--scans 300] [--repeats 3]``
"""

import argparse
import os
import statistics
import sys
import time


def _run(kind: str, sensors: int, scans: int) -> float:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import LaserScan, Range

    context = Context()
    rclpy.init(context=context, domain_id=int(os.environ.get('ROS_DOMAIN_ID', '0')))
    try:
        pub_node = rclpy.create_node('bench_pub', context=context)
        sub_node = rclpy.create_node('bench_sub', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(pub_node)
        executor.add_node(sub_node)
        qos = QoSProfile(depth=max(10, sensors * 2))
        received = [0]

        def on_message(_msg):
            received[0] += 1

        msg_type = LaserScan if kind == 'laserscan' else Range
        pub = pub_node.create_publisher(msg_type, 'sonar', qos)
        sub_node.create_subscription(msg_type, 'sonar', on_message, qos)
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        per_scan = 1 if kind == 'laserscan' else sensors
        expected = scans * per_scan
        start = time.perf_counter()
        for scan in range(scans):
            if kind == 'laserscan':
                msg = LaserScan()
                msg.ranges = [1.0] * sensors
                pub.publish(msg)
            else:
                for k in range(sensors):
                    msg = Range()
                    msg.header.frame_id = f'sonar_{k}'
                    msg.range = 1.0
                    pub.publish(msg)
            # Deliver this scan before the next, as a subscriber at the sensor rate would.
            while received[0] < (scan + 1) * per_scan and time.monotonic() < deadline + 30.0:
                executor.spin_once(timeout_sec=0.01)
        elapsed = time.perf_counter() - start
        if received[0] < expected:
            raise RuntimeError(f'{kind}: {received[0]}/{expected} delivered')
        return elapsed
    finally:
        rclpy.shutdown(context=context)


def main(argv=None) -> int:
    """Run the benchmark and print the result table; return the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--sensors', type=int, default=16)
    parser.add_argument('--scans', type=int, default=300)
    parser.add_argument('--repeats', type=int, default=3)
    args = parser.parse_args(argv)
    times = {'laserscan': [], 'range': []}
    for _ in range(args.repeats):
        for kind in times:
            times[kind].append(_run(kind, args.sensors, args.scans))
    base = statistics.median(times['laserscan'])
    per_range = statistics.median(times['range'])
    print(f'{args.sensors} sensors x {args.scans} scans, median of {args.repeats}:')
    print(f'  LaserScan per scan : {1e6 * base / args.scans:8.1f} us/scan')
    print(f'  Range per sensor   : {1e6 * per_range / args.scans:8.1f} us/scan')
    print(f'  ratio Range/LaserScan: {per_range / base:.1f}x')
    return 0


if __name__ == '__main__':
    sys.exit(main())
