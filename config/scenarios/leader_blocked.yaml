# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
# Scenario (format: docs/simulator.md, ARCHITECTURE.md minimal format).
name: leader_blocked
description: >-
  Roles must switch: 3 s after the bar is lifted a pen closes around the leading carrier
  (walls ahead of it and on both sides, open behind, where the follower is). The leader's only
  way to the goal goes back through its partner: it holds and reports blocked, the follower
  takes the lead, leads the team out of the pen, and the robot whose way is free leads on
  around it to the goal.
seed: 1
time_limit_s: 400
world:
  size_m: [12.0, 12.0]
  obstacles: []
robots:
  - {id: robot1, pose: [1.0, 1.0, 0.0]}
  - {id: robot2, pose: [1.0, 3.0, 0.0]}
objects:
  - {id: bar1, pose: [4.0, 4.0, 0.785], length_m: 1.6, mass_kg: 6.0, carriers: 2}
goal: {position: [10.0, 10.0], tolerance_m: 0.5}
events:   # placed in the bar->goal frame when they fire (x ahead, y to the left)
  - id: pen_front
    trigger: {object_lifted: bar1, delay_s: 3.0}
    action: add_obstacle
    obstacle: {box: {center: [0.0, 0.0], size: [0.3, 2.6], yaw: 0.0}}
    relative_to: {object: bar1, ahead_m: 2.5, lateral_m: 0.0}
  - id: pen_left
    trigger: {object_lifted: bar1, delay_s: 3.0}
    action: add_obstacle
    obstacle: {box: {center: [0.0, 0.0], size: [3.3, 0.3], yaw: 0.0}}
    relative_to: {object: bar1, ahead_m: 1.0, lateral_m: 1.15}
  - id: pen_right
    trigger: {object_lifted: bar1, delay_s: 3.0}
    action: add_obstacle
    obstacle: {box: {center: [0.0, 0.0], size: [3.3, 0.3], yaw: 0.0}}
    relative_to: {object: bar1, ahead_m: 1.0, lateral_m: -1.15}
