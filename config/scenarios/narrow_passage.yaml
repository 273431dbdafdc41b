# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
# Scenario (format: docs/simulator.md, ARCHITECTURE.md minimal format).
name: narrow_passage
description: >-
  Harder: a wall with a 2.2 m gap between the bar and the goal; the pair must turn the bar
  to pass it end first.
seed: 1
time_limit_s: 400
world:
  size_m: [12.0, 10.0]
  obstacles:
    - {id: wall_south, box: {center: [7.0, 1.9], size: [0.4, 3.8], yaw: 0.0}}
    - {id: wall_north, box: {center: [7.0, 8.1], size: [0.4, 3.8], yaw: 0.0}}
robots:
  - {id: robot1, pose: [1.0, 4.0, 0.0]}
  - {id: robot2, pose: [1.0, 6.0, 0.0]}
objects:
  - {id: bar1, pose: [4.0, 5.0, 1.57], length_m: 1.6, mass_kg: 6.0, carriers: 2}
goal: {position: [10.5, 5.0], tolerance_m: 0.5}
