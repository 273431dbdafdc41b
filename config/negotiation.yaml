# Team protocol parameters: mirrors omni_mm.agent.negotiation_params.NegotiationParams.
/**/negotiation:  # any namespace: --params-file with -r __ns:=/robotN
  ros__parameters:
    robot_id: ""                # empty: the node namespace (/robot1 -> robot1)
    goal_xy: [0.0, 0.0]         # m, map; used when goal_set
    goal_set: false
    tick_period_s: 0.05
    heartbeat_period_s: 0.08
    peer_timeout_s: 1.0
    watchdog_timeout_s: 0.25    # no e_stop from the own watchdog this long: a fault, s (0 = off)
    bid_window_s: 0.5
    cfp_retry_s: 1.0
    cfp_max_rounds: 5
    abandon_cooldown_s: 5.0
    award_timeout_s: 0.4
    award_retries: 3
    bid_hold_s: 2.0
    claim_timeout_s: 2.0
    ready_repeat_s: 0.5
    repeats: 3
    blocked_switch_s: 2.0
    switch_hold_s: 10.0
    release_s: 1.0
    release_timeout_s: 5.0
    max_message_age_s: 5.0
    dedup_window: 256
    cost_detour_factor: 1.0
    default_carriers: 2
    goal_tolerance_m: 0.5
