# Parameters of the perception node (omni_mm.agent.perception.PerceptionParams).
/**/perception:  # any namespace: --params-file with -r __ns:=/robotN
  ros__parameters:
    period_s: 0.05              # sampling period, s
    odom_max_age_s: 0.5         # inputs older than these are stale, s
    joint_states_max_age_s: 0.5
    sonar_max_age_s: 1.0
    detections_max_age_s: 2.0
    sectors: 36                 # world-frame sectors of the obstacle picture
    free_range_m: 1.2           # a sector is free beyond this, m
    object_memory_s: 30.0       # objects not seen for this long are forgotten, s
    object_mask_m: 0.3          # echoes this close to a masked object are not obstacles, m
    mask_objects: engaged       # masked: the object worked on and those held (or: all)
    approach_mask_m: 0.8        # an object approached: masked only this close to its point, m
    stale_force_zero: true      # F_obs = 0 when the sonar scan is stale
    echo_damping_ns_per_m: 25.0 # echo damper D (obstacle_damping), for the impedance filter
    echo_damping_range_m: 0.8   # echoes closer are damped (= control.yaml obstacle.influence_m)
    echo_damping_mode: filter   # filter: integrated by impedance_control; force: added to F_obs
