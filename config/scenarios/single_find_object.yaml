# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
# Scenario (format: docs/simulator.md, ARCHITECTURE.md minimal format).
name: single_find_object
description: >-
  THESIS ch. VI: one robot searches the room, finds a bar that needs two carriers, goes to its
  nearest end and calls for help (it cannot carry the bar alone).
seed: 1
time_limit_s: 180
world:
  size_m: [10.0, 10.0]
  obstacles:
    - {id: pillar, circle: {center: [4.0, 6.0], radius: 0.4}}
    - {id: crate, box: {center: [6.5, 3.0], size: [1.2, 0.6], yaw: 0.4}}
robots:
  - {id: robot1, pose: [1.0, 1.0, 0.0]}
objects:
  - {id: bar1, pose: [7.5, 7.0, 0.5], length_m: 1.6, mass_kg: 6.0, carriers: 2}
goal: {position: [9.0, 1.0], tolerance_m: 0.5}
