# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
# Scenario (format: docs/simulator.md, ARCHITECTURE.md minimal format).
name: three_carrier_object
description: >-
  A long heavy bar needs three carriers (both ends and the middle); three robots take one
  point each (the middle one from beside the bar) and carry it to the goal.
seed: 1
time_limit_s: 400
world:
  size_m: [12.0, 12.0]
  obstacles:
    - {id: pillar, circle: {center: [9.0, 5.0], radius: 0.5}}
robots:
  - {id: robot1, pose: [1.0, 1.0, 0.0]}
  - {id: robot2, pose: [1.0, 3.0, 0.0]}
  - {id: robot3, pose: [3.0, 1.0, 1.57]}
objects:
  - {id: bar1, pose: [5.0, 5.0, 0.0], length_m: 2.4, mass_kg: 12.0, carriers: 3}
goal: {position: [10.0, 10.0], tolerance_m: 0.6}
