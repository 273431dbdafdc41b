# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
# Scenario (format: docs/simulator.md, ARCHITECTURE.md minimal format).
name: mixed_arms_three_robots
description: >-
  A mixed team of three (THESIS chapter III arms): two 2-link robots and one 3-link robot
  take one point each of a long bar that needs three carriers (both ends and the middle)
  and carry it to the goal.
seed: 1
time_limit_s: 400
world:
  size_m: [12.0, 12.0]
  obstacles:
    - {id: pillar, circle: {center: [9.0, 5.0], radius: 0.5}}
robots:
  - {id: robot1, pose: [1.0, 1.0, 0.0], arm: two_link}
  - {id: robot2, pose: [1.0, 3.0, 0.0], arm: three_link}
  - {id: robot3, pose: [3.0, 1.0, 1.57], arm: two_link}
objects:
  - {id: bar1, pose: [5.0, 5.0, 0.0], length_m: 2.4, mass_kg: 12.0, carriers: 3}
goal: {position: [10.0, 10.0], tolerance_m: 0.6}
