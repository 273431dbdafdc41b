# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The mission runner's ROS-free core: scenario facts, process supervision, report, progress.

The node layer (:mod:`omni_mm.nodes.mission`, :mod:`omni_mm.nodes.mission_monitor`) owns rclpy;
everything here is plain Python (plus matplotlib, tqdm and mcap) so that it can be tested without
a ROS graph.
"""
