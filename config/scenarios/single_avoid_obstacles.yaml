# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
# Scenario (format: docs/simulator.md, ARCHITECTURE.md minimal format).
name: single_avoid_obstacles
description: THESIS ch. VI - one robot reaches the goal through several obstacles.
seed: 1
time_limit_s: 150
world:
  size_m: [12.0, 8.0]
  obstacles:
    - {id: pillar1, circle: {center: [3.5, 4.0], radius: 0.5}}
    - {id: pillar2, circle: {center: [6.0, 2.5], radius: 0.5}}
    - {id: pillar3, circle: {center: [6.5, 5.5], radius: 0.4}}
    - {id: crate1, box: {center: [8.5, 4.0], size: [0.6, 1.6], yaw: 0.0}}
    - {id: crate2, box: {center: [4.5, 6.5], size: [1.0, 0.5], yaw: 0.6}}
robots:
  - {id: robot1, pose: [1.0, 4.0, 0.0]}
objects: []
goal: {position: [11.0, 4.0], tolerance_m: 0.4}
