# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
# Scenario (format: docs/simulator.md, ARCHITECTURE.md minimal format).
name: three_robots_one_object
description: >-
  THESIS ch. VI: three robots, one two-carrier bar; negotiation gives the two ends to the two
  best bidders and the third robot stands by.
seed: 1
time_limit_s: 300
world:
  size_m: [12.0, 12.0]
  obstacles:
    - {id: pillar, circle: {center: [4.0, 8.0], radius: 0.5}}
robots:
  - {id: robot1, pose: [1.0, 1.0, 0.0]}
  - {id: robot2, pose: [1.0, 3.0, 0.0]}
  - {id: robot3, pose: [3.0, 1.0, 1.57]}
objects:
  - {id: bar1, pose: [6.5, 4.0, 0.3], length_m: 1.6, mass_kg: 6.0, carriers: 2}
goal: {position: [10.0, 10.0], tolerance_m: 0.5}
