# Watchdog parameters: mirrors omni_mm.agent.watchdog.WatchdogParams.
# Worst detection latency = largest time-out + check period = 0.25 s with these values.
/**/watchdog:  # any namespace: --params-file with -r __ns:=/robotN
  ros__parameters:
    robot_id: ""                # empty: the node namespace (/robot1 -> robot1)
    check_period_s: 0.05
    status_period_s: 0.5
    # negotiation: this robot's own heartbeats on /team/messages (heartbeat_period_s 0.08)
    streams: [odom, joint_states, sonar, perception, behaviour_state, joint_commands, negotiation]
    stream_timeouts_s: [0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2]
    partner_timeout_s: 0.2
    trip_on_partner_fault: true
    no_progress_s: 2.0
    min_progress_m: 0.05
    trip_on_blocked: false
    auto_reset_s: 0.5          # 0 = only the reset service clears a trip
