# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
# Scenario (format: docs/simulator.md, ARCHITECTURE.md minimal format).
name: carry_bar_2robots
description: >-
  The default mission (THESIS ch. VI): two robots find a bar that needs two carriers, each
  takes one end, and they carry it to the goal around two obstacles.
seed: 1
time_limit_s: 300
world:
  size_m: [12.0, 12.0]
  obstacles:
    - {id: pillar, circle: {center: [4.0, 8.0], radius: 0.5}}
    - {id: crate, box: {center: [8.0, 6.0], size: [2.0, 0.5], yaw: 0.3}}
robots:
  - {id: robot1, pose: [1.0, 1.0, 0.0]}
  - {id: robot2, pose: [1.0, 3.0, 0.0]}
objects:
  - {id: bar1, pose: [6.0, 3.0, 0.8], length_m: 1.6, mass_kg: 6.0, carriers: 2}
goal: {position: [10.0, 10.0], tolerance_m: 0.5}
