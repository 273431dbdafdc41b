# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
# Scenario (format: docs/simulator.md, ARCHITECTURE.md minimal format).
name: carry_through_obstacles
description: Two robots carry a bar to the goal through a field of obstacles.
seed: 1
time_limit_s: 400
world:
  size_m: [14.0, 10.0]
  obstacles:
    - {id: pillar1, circle: {center: [6.0, 3.0], radius: 0.4}}
    - {id: pillar2, circle: {center: [8.0, 6.5], radius: 0.5}}
    - {id: pillar3, circle: {center: [10.0, 3.5], radius: 0.4}}
    - {id: crate1, box: {center: [7.5, 1.2], size: [1.0, 0.6], yaw: 0.0}}
    - {id: crate2, box: {center: [10.5, 7.0], size: [1.2, 0.5], yaw: -0.5}}
robots:
  - {id: robot1, pose: [1.0, 2.0, 0.0]}
  - {id: robot2, pose: [1.0, 4.0, 0.0]}
objects:
  - {id: bar1, pose: [3.5, 5.0, 1.57], length_m: 1.6, mass_kg: 6.0, carriers: 2}
goal: {position: [12.5, 5.0], tolerance_m: 0.5}
