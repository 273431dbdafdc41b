# Parameters of the mission runner (`mission --scenario FILE`): omni_mm.mission.config.MissionParams.
mission:
  ros__parameters:
    # composed (one `agent` process per robot, measured faster) or processes (one per node).
    mode: composed
    simulator_executable: simulator
    agent_executable: agent
    agent_nodes: [perception, action_selection, impedance_control, watchdog, negotiation]
    start_agents: true
    lockstep: true
    fast_real_time_factor: 0.0
    fast_poll_period_s: 0.05    # simulator poll without --realtime (lockstep times out rounds only)
    hold_start_s: 10.0
    startup_timeout_s: 60.0
    stall_timeout_s: 30.0
    world_state_timeout_s: 3.0  # no world state this long (wall): the simulator is stalled (a fault)
    collision_policy: record
    reach_tolerance_m: 0.15
    trace_period_s: 0.1
    drain_s: 0.5
    sigint_wait_s: 5.0
    sigterm_wait_s: 3.0
    sigkill_wait_s: 2.0
    spin_period_s: 0.05
    progress_period_s: 0.25
    log_period_s: 5.0
    shm_scan_period_s: 2.0
    discovery_period_s: 0.5
    record_depth: 1000
    log_tail_lines: 20
    on_node_exit: respawn       # respawn (at most max_respawns per node), continue or fail
    max_respawns: 3
    respawn_backoff_s: 0.5      # wall time before a respawn, doubled at each next one
