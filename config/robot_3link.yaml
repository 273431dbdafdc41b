# Robot description of the 3-link comparison robot (THESIS chapter III): same platform,
# sensors and limits as config/robot.yaml, arm with three links of total reach 0.7 m.
# Mirrors omni_mm.models.params.RobotParams; SI units, radians. Project defaults (the thesis'
# values are not available). Loaded by omni_mm.models.params.load_robot_params(); a typo or
# an out-of-range value is an error naming the field.
arm:
  lengths_m: [0.3, 0.25, 0.15]          # l1, l2, l3
  masses_kg: [1.6, 1.2, 0.7]            # m1, m2, m3 (same total mass as the 2-link arm)
  com_m: [0.15, 0.125, 0.075]           # lc_i = l_i / 2 (uniform links)
  inertias_kgm2: [0.012, 0.00625, 0.0013125]   # I_i = m_i l_i^2 / 12 about the CoM
  joint_friction_nms: [0.05, 0.05, 0.05]
  joint_min_rad: []                     # empty = no joint limits
  joint_max_rad: []
base:
  wheel_radius_m: 0.05                  # r
  base_radius_m: 0.2                    # L, axle contact distance from the centre
  mass_kg: 10.0                         # m (axles included)
  yaw_inertia_kgm2: 0.4                 # I_p
  wheel_inertia_kgm2: 0.002             # I_w, per axle
  wheel_friction_nms: 0.01              # b, viscous axle friction
  contact_offset_m: 0.0                 # e: sphere-contact switching L +/- e; 0 disables
arm_offset_m: 0.1                       # a, arm mount along the platform x axis
body_radius_m: 0.3                      # collision footprint of the platform
limits:
  max_platform_speed_mps: 1.0
  max_yaw_rate_radps: 2.0
  max_joint_speed_radps: 2.0
  max_axle_torque_nm: 5.0
  max_joint_torque_nm: 20.0
sonar:
  count: 16
  fov_rad: 0.35
  min_range_m: 0.05
  max_range_m: 3.0
  noise_std_m: 0.01
  mount_radius_m: 0.3
detector:
  range_m: 4.0
  fov_rad: 2.0
