# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
# Scenario (format: docs/simulator.md, ARCHITECTURE.md minimal format).
name: cluttered_four_robots
description: >-
  Harder: four robots, two bars, a cluttered room; sonar noise doubled and a shorter
  detector range.
seed: 7
time_limit_s: 500
world:
  size_m: [14.0, 14.0]
  obstacles:
    - {id: p1, circle: {center: [4.0, 4.0], radius: 0.4}}
    - {id: p2, circle: {center: [7.0, 8.0], radius: 0.6}}
    - {id: p3, circle: {center: [10.0, 5.0], radius: 0.4}}
    - {id: p4, circle: {center: [4.5, 10.5], radius: 0.5}}
    - {id: c1, box: {center: [8.0, 3.0], size: [1.5, 0.4], yaw: 0.2}}
    - {id: c2, box: {center: [10.5, 10.0], size: [0.5, 1.8], yaw: -0.3}}
robots:
  - {id: robot1, pose: [1.0, 1.0, 0.0]}
  - {id: robot2, pose: [1.0, 3.0, 0.0]}
  - {id: robot3, pose: [3.0, 1.0, 1.57]}
  - {id: robot4, pose: [1.0, 5.0, 0.0]}
objects:
  - {id: bar1, pose: [6.0, 5.5, 0.3], length_m: 1.6, mass_kg: 6.0, carriers: 2}
  - {id: bar2, pose: [9.0, 7.5, 1.0], length_m: 1.4, mass_kg: 5.0, carriers: 2}
goal: {position: [12.5, 12.5], tolerance_m: 0.6}
sensors:
  sonar: {noise_std_m: 0.02}
  detector: {range_m: 3.0}
