# Parameters of the low-level control laws (omni_mm.control.params.ControlParams).
# Units are SI (REP 103). Loaded with ControlParams.load(); nested groups become dotted ROS
# parameter names (e.g. impedance.stiffness_n_per_m).
control:
  ros__parameters:
    fuzzy_enabled: true           # schedule (M_d, B_d, K_d) with config/fuzzy.yaml
    ik:
      method: extended            # extended | pseudoinverse
      additional_tasks: [platform_yaw, platform_offset]
      position_gain_per_s: 10.0   # closed-loop IK gain, 1/s
      kp_per_s2: 100.0            # acceleration-level task PD
      kv_per_s: 20.0
      singular_threshold: 0.02    # sigma_min below which DLS damps and singular is reported
      damping_max: 0.05
      nullspace_gain: 1.0         # pseudo-inverse method: null-space gradient gain, 1/s
      manipulability_weight: 1.0
      task_weight: 1.0
      manipulability_q2_rad: 1.5707963267948966
      joint_q1_rad: 0.0
      obstacle_platform_share: 0.5  # obstacle_distance task: F_obs share moving the platform
      platform_max_offset_m: 0.15   # ... and the bound on that platform deviation, m
    impedance:                    # fixed impedance (fuzzy disabled), critically damped
      mass_kg: 2.0
      damping_ns_per_m: 17.9
      stiffness_n_per_m: 40.0
      discretisation: exact       # exact | implicit
      max_offset_m: 2.0
    obstacle:
      law: linear                 # linear | potential
      influence_m: 0.8            # d_0
      spring_n_per_m: 40.0
      potential_gain_n_m2: 2.0
      min_range_m: 0.05
      max_force_n: 100.0
      combine: sum                # sum | max
    linearization:
      form: input_output          # input_output | input_state
      kp_per_s2: 100.0
      kv_per_s: 20.0
      ki_per_s3: 0.0
      integral_limit: 0.1
      max_axle_torque_nm: 5.0
      max_joint_torque_nm: 20.0
    limits:
      max_platform_speed_m_s: 1.0
      max_yaw_rate_rad_s: 2.0
      max_joint_speed_rad_s: 2.0
    comply:                       # follower admittance to the wrist force
      mass_kg: 2.0
      damping_ns_per_m: 30.0
      stiffness_n_per_m: 0.0
      deadband_n: 0.5
      max_offset_m: 50.0
      max_speed_mps: 0.5          # platform speed bound while complying, m/s
      obstacle_force: reference   # reference | admittance: where a follower's obstacle force acts
    force_guard:                  # carrying leader: slow down as the internal force rises
      enabled: true
      start_n: 20.0               # slow-down starts, N
      stop_n: 40.0                # stands still (against the pull), N
    identification:
      forgetting_factor: 0.999
      initial_covariance: 10000.0
      max_condition_number: 10000.0
      max_validation_residual: 0.05
      validation_samples: 200
      validation_fraction: 0.3
      min_samples: 50
    potential_field:              # baseline
      attraction_per_s: 1.0
      repulsion_m3_per_s: 0.05
      influence_m: 0.8
      min_range_m: 0.05
      max_speed_m_s: 0.5
    vfh:                          # baseline
      n_sectors: 72
      max_range_m: 1.5
      threshold: 0.6
      smoothing_sectors: 2
      robot_radius_m: 0.3
      safety_m: 0.1
      speed_m_s: 0.4
      min_speed_ratio: 0.5
