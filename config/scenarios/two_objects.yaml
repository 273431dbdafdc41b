# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
# Scenario (format: docs/simulator.md, ARCHITECTURE.md minimal format).
name: two_objects
description: >-
  THESIS ch. VI: three robots and two two-carrier bars; conflicts over ends are resolved
  deterministically, one pair carries first and the bars are delivered one after the other,
  side by side in the delivery area (the first bar on the floor is an obstacle to the second
  team).
seed: 1
time_limit_s: 400
world:
  size_m: [12.0, 12.0]
  obstacles:
    - {id: pillar, circle: {center: [6.0, 8.0], radius: 0.5}}
robots:
  - {id: robot1, pose: [1.0, 1.0, 0.0]}
  - {id: robot2, pose: [1.0, 3.0, 0.0]}
  - {id: robot3, pose: [3.0, 1.0, 1.57]}
objects:
  - {id: bar1, pose: [6.0, 3.0, 0.0], length_m: 1.6, mass_kg: 6.0, carriers: 2}
  - {id: bar2, pose: [3.0, 7.0, 1.2], length_m: 1.4, mass_kg: 5.0, carriers: 2}
goal: {position: [10.0, 10.0], tolerance_m: 1.5}   # a delivery area: room for both bars
