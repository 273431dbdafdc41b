# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
# Scenario (format: docs/simulator.md, ARCHITECTURE.md minimal format).
name: single_u_trap
description: >-
  A U-shaped trap opening toward the robot, between it and the goal: potential fields get stuck
  inside; the robot must back out and go around.
seed: 1
time_limit_s: 180
world:
  size_m: [12.0, 10.0]
  obstacles:
    - {id: u_back, box: {center: [7.0, 5.0], size: [0.3, 3.0], yaw: 0.0}}
    - {id: u_top, box: {center: [6.0, 6.35], size: [2.0, 0.3], yaw: 0.0}}
    - {id: u_bottom, box: {center: [6.0, 3.65], size: [2.0, 0.3], yaw: 0.0}}
robots:
  - {id: robot1, pose: [1.5, 5.0, 0.0]}
objects: []
goal: {position: [10.5, 5.0], tolerance_m: 0.4}
