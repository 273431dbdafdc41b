# Parameters of the simulator node (omni_mm.world.params.SimulatorParams); SI units.
# One ROS parameter per field; override with --ros-args -p name:=value or --params-file.
/**/simulator:  # any namespace: --params-file with -r __ns:=/robotN
  ros__parameters:
    step_s: 0.02                            # Control/publish step: one world step, one lockstep round [s]
    physics_dt_s: 0.005                     # Integration step inside a world step (servo, grasp springs and contacts are updated at this rate; chosen by the error budget of docs/simulator.md) [s]
    integrator: rk2                         # Integration method of models.integrator (rk4, rk2 midpoint, semi_implicit Euler)
    servo_gain_platform_per_s: 25.0         # Velocity servo bandwidth of the platform (computed torque on velocity error) [1/s]
    servo_gain_arm_per_s: 25.0              # Velocity servo bandwidth of the arm joints [1/s]
    max_linear_accel_mps2: 1.5              # Rate limit of the servo reference (platform translation); also the stop ramp [m/s^2]
    max_angular_accel_radps2: 3.0           # Rate limit of the yaw-rate reference [rad/s^2]
    max_joint_accel_radps2: 6.0             # Rate limit of the arm joint-rate reference [rad/s^2]
    cmd_timeout_s: 0.5                      # A command older than this brings the robot to a stop [s]
    limit_tolerance: 1.0e-6                 # Relative slack before a command counts as over-limit
    grasp_tolerance_m: 0.15                 # Max distance end effector -> free grasp point [m]
    grasp_stiffness_npm: 1500.0             # Spring stiffness attaching a grasp point [N/m]
    grasp_damping_nspm: 60.0                # Damper of the grasp spring [N s/m]
    grasp_break_m: 0.4                      # A grasp spring stretched beyond this lets go [m]
    object_damping_nspm: 2.0                # Viscous damping of a lifted object (air, cable) [N s/m]
    bar_thickness_m: 0.06                   # Width of a bar (on the floor: collisions, sonar; carried: its contacts) [m]
    carried_contacts: stop                  # A carried bar meeting an obstacle or a wall: stop (pushed out, its approach stopped) or pass (passes through); counted either way
    sonar_rays_per_sensor: 5                # Rays cast across each sonar cone
    contact_slop_m: 0.0001                  # Distance below which two bodies are in contact [m]
    event_clearance_m: 0.1                  # An event obstacle waits while it would come this close to a robot body or a carried bar [m]
    release_grace_s: 1.0                    # A carrier touching the bar it let go this recently is handling it [s]
    scenario: carry_bar_2robots             # Scenario file, or a name in config/scenarios/ (without .yaml)
    real_time_factor: 1.0                   # Sim seconds per wall second; 0 = as fast as possible
    lockstep: false                         # Publish the next step only when every robot answered this one and every agent process with work due reported it done
    lockstep_timeout_s: 1.0                 # Wall time a lockstep round waits for a robot or a process [s]
    lockstep_participants: 0                # Agent processes to hear on /sim/lockstep before the first step in lockstep
    start_paused: false                     # Start paused (resume with /sim/resume)
    sonar_rate_hz: 10.0                     # Sonar (LaserScan) publish rate [Hz]
    detections_rate_hz: 5.0                 # Detections publish rate [Hz]
    world_state_rate_hz: 10.0               # World state rate; 0 = every step [Hz]
    markers_rate_hz: 5.0                    # Marker array rate; 0 = never [Hz]
    poll_period_s: 0.001                    # Period of the timer that checks whether to step [s]
    frame_id: map                           # World frame of every published pose
