# Parameters of the impedance_control node (omni_mm.agent.reference.ImpedanceControlParams).
# The control laws' own parameters are the node's control.* parameters (defaults: the
# dataclasses, mirrored by config/control.yaml); the impedance_* values here replace its
# impedance group (used when fuzzy_enabled is false) and can change at run time. The robot
# model is the node's robot.* parameters (default: the 2-link robot of config/robot.yaml).
/**/impedance_control:  # any namespace: --params-file with -r __ns:=/robotN
  ros__parameters:
    period_s: 0.02              # control period with trigger: timer, s
    trigger: joint_states       # joint_states (lockstep) | timer
    reference_timeout_s: 1.0    # an older reference stops the robot, s
    watchdog_timeout_s: 0.25    # no e_stop from the watchdog this long: hold still, s (0 = off)
    force_timeout_s: 0.5        # an older F_obs counts as zero, s
    wrench_timeout_s: 0.5       # an older wrist wrench counts as zero, s
    impedance_period_s: 0.1     # period of the impedance publication, s
    max_dt_s: 0.1               # largest step handed to the controller, s
    fuzzy_enabled: true         # schedule (M_d, B_d, K_d) with the fuzzy system
    impedance_mass_kg: 2.0      # M_d, kg
    impedance_damping_ns_per_m: 17.9    # B_d, N s/m
    impedance_stiffness_n_per_m: 40.0   # K_d, N/m
    wrist_max_error_rad: 0.05   # 3-link arm: wrist heading reference at most this off, rad
