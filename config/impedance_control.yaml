# Parameters of the impedance_control node (omni_mm.agent.reference.ImpedanceControlParams).
# The control laws are the node's control.* parameters (defaults: the dataclasses of
# omni_mm.control.params, mirrored by config/control.yaml); control.fuzzy_enabled and the fixed
# impedance control.impedance.{mass_kg, damping_ns_per_m, stiffness_n_per_m} (used when fuzzy
# is off) can change at run time. The robot model is the node's robot.* parameters (default:
# the 2-link robot of config/robot.yaml).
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
    wrist_max_error_rad: 0.05   # 3-link arm: wrist heading reference at most this off, rad
