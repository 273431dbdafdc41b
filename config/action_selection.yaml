# Parameters of the action_selection node (omni_mm.agent.behaviour.ActionSelectionParams).
# Fields marked dynamic in the dataclass can be changed at run time (ros2 param set).
/**/action_selection:  # any namespace: --params-file with -r __ns:=/robotN
  ros__parameters:
    period_s: 0.05              # behaviour tick, s
    robot_id: ''                # empty: the namespace without its slash
    seed: 1                     # seed of the search pattern
    goal_xy: []                 # [x, y]: fix a target (empty: search for objects), m
    delivery_goal_xy: []        # [x, y]: where a lone carrier delivers a light object, m
    search_area_m: [0.0, 0.0, 10.0, 10.0]   # xmin, ymin, xmax, ymax, m
    search_margin_m: 1.0
    lane_spacing_m: 3.0
    waypoint_tolerance_m: 0.5
    waypoint_timeout_s: 60.0
    waypoint_taken_m: 0.5
    keep_off_m: 1.6             # zone kept off around an object others hold, m (0: off)
    keep_off_age_s: 2.0         # ... seen (or its carriers heard) this long ago or less, s
    keep_off_ahead_m: 3.0       # without a task, also this much of a carrying team's way, m
    cruise_speed_mps: 0.4
    approach_speed_mps: 0.2
    carry_speed_mps: 0.15
    slow_down_m: 1.0
    lead_max_m: 0.4
    goal_tolerance_m: 0.25
    grasp_tolerance_m: 0.08
    grasp_close_m: 0.03         # close the gripper this near the point (or after grasp_retry_s), m
    approach_radius_m: 1.5
    standoff_m: 0.0             # 0: the arm reach at start
    face_motion: true
    control_mode: kinematic     # kinematic | dynamic
    progress_window_s: 4.0      # no progress over this window = blocked
    min_progress_m: 0.15
    reposition_range_m: 0.35
    reposition_m: 0.4
    reposition_timeout_s: 4.0
    follow_range_m: 0.6
    follow_gain: 1.5
    around_timeout_s: 60.0
    leave_margin_m: 0.3
    safe_clearance_m: 1.2
    safe_point_min_m: 1.5
    safe_point_timeout_s: 30.0
    history_s: 120.0
    history_spacing_m: 0.3
    map_resolution_m: 0.2       # echo memory used to go around obstacles
    map_inflate_m: 0.55
    map_memory_s: 300.0
    map_forget_keep_m: 0.3      # echoes on a sonar axis seen free since are forgotten (not the end)
    share_echoes_s: 1.0         # while carrying, own echoes to the partners (/team/echoes) this often, theirs kept for the straddle check, s (0: off)
    partner_echo_memory_s: 10.0 # ... kept apart from the echo memory this long, s
    map_clearance_m: 0.6        # beyond the inflation, paths pay more the closer to echoes
    map_clearance_cost: 4.0     # extra cost factor at the inflation edge
    path_switch_ratio: 0.75     # a new plan replaces the kept path only if this much cheaper
    plan_paths: true            # fix_target and search follow a kept path around echoes
    slow_range_m: 0.8           # slow down when an echo is closer (narrow gap), m
    min_speed_ratio: 0.4        # slowest speed near echoes, fraction of the cruise speed
    replan_period_s: 1.0
    path_lookahead_m: 0.8
    max_avoid_cycles: 3
    announce: at_end            # found | at_end | off
    grasp_retry_s: 1.0
    standoff_reached_m: 0.3     # platform at its standoff (or way point) within this, m
    approach_clearance_m: 0.7   # platform centre kept this far from a floor object's axis, m
    release_back_m: 0.5         # after a release, step back this far from the object, m
    release_back_s: 4.0         # longest step back, s
    carry_mask_m: 1.1           # carrying: echoes this close to a partner's grasp point are it
    carry_offset_step_m: 0.4    # leader's platform target renewed when its place moved this, m
    carry_plan: true            # the carrying leader follows a planned path (echo memory)
    carry_back_cos: 0.7         # a leader whose way points back through its partners holds
    swing_cos: 0.95             # ... at an angle (cosine below this) it swings the team instead
    team_keep_off_m: 0.3        # ... found no room to swing: plans around its own team (this close to the object taken as echoes), m (0: holds)
    swing_check_m: 1.5          # ... where this much of its arc is free, m
    straddle_check_m: 1.0       # a leader whose next this much of way drags the object across an echo pulls straight out first, m (0: off)
    straddle_half_width_m: 0.3  # ... checked over a band this wide each side (the partner platform), m
    formation_tau_s: 1.0        # carriers turn with the object's yaw low-passed this much, s
    dock_radius_m: 2.0          # object this close to the goal: the leader steers it like a trailer, m
    dock_shift_max_m: 0.5       # the team does not fit around the goal: the object docks at most this far off it, m (0: never; a scenario caps it at 0.8 x its tolerance)
    dock_place_keep_deg: 22.5   # on the way, a place about the goal that must turn to fit stays where the leader chose it (a fitting turn this near it) rather than the smallest turn, deg (0: off)
    lead_out_m: 3.0             # a new leader first leads this far away from its partners, m
    lead_out_turn_deg: 45.0     # turned by up to this (15 deg steps) to stay in free space, deg
    share_way_m: 0.0            # a holding leader hands this much of its way to the new leader, m (0: off)
