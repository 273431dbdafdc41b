# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
# Scenario (format: docs/simulator.md, ARCHITECTURE.md minimal format).
name: leader_blocked
description: >-
  Roles must switch: 3 s after the bar is lifted an obstacle appears 1.6 m ahead of the bar on
  its line to the goal, in front of the leading carrier; the blocked leader hands over the lead.
seed: 1
time_limit_s: 400
world:
  size_m: [12.0, 12.0]
  obstacles: []
robots:
  - {id: robot1, pose: [1.0, 1.0, 0.0]}
  - {id: robot2, pose: [1.0, 3.0, 0.0]}
objects:
  - {id: bar1, pose: [5.0, 4.0, 0.8], length_m: 1.6, mass_kg: 6.0, carriers: 2}
goal: {position: [10.0, 10.0], tolerance_m: 0.5}
events:
  - id: blocker
    trigger: {object_lifted: bar1, delay_s: 3.0}
    action: add_obstacle
    obstacle: {box: {center: [0.0, 0.0], size: [0.5, 2.4], yaw: 0.0}}
    relative_to: {object: bar1, ahead_m: 1.6, lateral_m: 0.0}
