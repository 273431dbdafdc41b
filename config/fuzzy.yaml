# Takagi-Sugeno scheduling of the impedance (omni_mm.control.fuzzy.FuzzyParams).
# A data file (rules are lists of mappings, which ROS parameters cannot hold): loaded with
# FuzzyParams.load(). Inputs: force = |F_obs| (N), force_rate = d|F_obs|/dt (N/s),
# closest_range = smallest sonar reading (m). Consequents are zero-order: M_d (kg), K_d (N/m)
# and the damping ratio zeta; B_d = 2 zeta sqrt(M_d K_d) after the weighted mean.
fuzzy:
  t_norm: product                 # product | min
  rate_filter_s: 0.1              # first-order filter on d|F_obs|/dt, s
  # path_normal: the schedule acts on the normal of the desired path only; the path tangent
  # keeps along_path (stiff), so a soft phase bends the reference sideways without building
  # an along-path lag (the obstacle force ahead opposes the motion). all: isotropic.
  scheduled_axes: path_normal     # all | path_normal
  along_path: {mass_kg: 1.0, stiffness_n_per_m: 40.0, damping_ratio: 1.0}
  inputs:
    - name: force
      sets:
        - {label: weak, shape: left, points: [0.5, 3.0]}
        - {label: medium, shape: triangle, points: [0.5, 3.0, 8.0]}
        - {label: strong, shape: right, points: [3.0, 8.0]}
  rules:
    - when: [force is weak]       # no or grazing obstacle: stiff, fast return to X_d
      then: {mass_kg: 1.0, stiffness_n_per_m: 40.0, damping_ratio: 1.0}
    - when: [force is medium]
      then: {mass_kg: 1.0, stiffness_n_per_m: 10.0, damping_ratio: 1.0}
    - when: [force is strong]     # close obstacle: soft, light reference that deviates quickly
      then: {mass_kg: 0.5, stiffness_n_per_m: 5.0, damping_ratio: 1.0}
  default: {mass_kg: 1.0, stiffness_n_per_m: 40.0, damping_ratio: 1.0}
