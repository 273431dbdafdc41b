# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
# Scenario (format: docs/simulator.md, ARCHITECTURE.md minimal format).
name: mixed_arms
description: >-
  Chapter III comparison in a team: robot1 has the 3-link arm, robot2 the 2-link arm; they
  carry one bar together.
seed: 1
time_limit_s: 300
world:
  size_m: [10.0, 10.0]
  obstacles:
    - {id: pillar, circle: {center: [6.5, 6.5], radius: 0.4}}
robots:
  - {id: robot1, pose: [1.0, 1.0, 0.0], arm: three_link}
  - {id: robot2, pose: [1.0, 3.0, 0.0], arm: two_link}
objects:
  - {id: bar1, pose: [5.0, 3.0, 0.5], length_m: 1.6, mass_kg: 6.0, carriers: 2}
goal: {position: [8.5, 8.5], tolerance_m: 0.5}
