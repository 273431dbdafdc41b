# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
# Scenario (format: docs/simulator.md, ARCHITECTURE.md minimal format).
name: single_avoid_one_obstacle
description: THESIS ch. VI - one robot reaches the goal around a single obstacle on the line.
seed: 1
time_limit_s: 120
world:
  size_m: [10.0, 6.0]
  obstacles:
    - {id: pillar, circle: {center: [5.0, 3.0], radius: 0.6}}
robots:
  - {id: robot1, pose: [1.0, 3.0, 0.0]}
objects: []
goal: {position: [9.0, 3.0], tolerance_m: 0.4}
