# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Parameters of the simulated world (:class:`WorldParams`) and of the simulator node.

``config/simulator.yaml`` mirrors :class:`SimulatorParams` (``simulator: ros__parameters:``);
the node declares one ROS parameter per field.
"""

import dataclasses

from omni_mm.params import param, validate


@dataclasses.dataclass(frozen=True)
class WorldParams:
    """Physics, actuation, grasping and sensing of the world (pure core)."""

    step_s: float = param(0.02, 'Control/publish step: one world step, one lockstep round',
                          unit='s', low=1e-4, high=1.0)
    physics_dt_s: float = param(0.005, 'Integration step inside a world step (servo, grasp '
                                'springs and contacts are updated at this rate; chosen by the '
                                'error budget of docs/simulator.md)', unit='s',
                                low=1e-5, high=0.1)
    integrator: str = param('rk2', 'Integration method of models.integrator (rk4, rk2 '
                            'midpoint, semi_implicit Euler)',
                            choices=('rk4', 'rk2', 'semi_implicit'))
    servo_gain_platform_per_s: float = param(
        25.0, 'Velocity servo bandwidth of the platform (computed torque on velocity error)',
        unit='1/s', low=0.0, low_open=True, high=500.0)
    servo_gain_arm_per_s: float = param(25.0, 'Velocity servo bandwidth of the arm joints',
                                        unit='1/s', low=0.0, low_open=True, high=500.0)
    max_linear_accel_mps2: float = param(
        1.5, 'Rate limit of the servo reference (platform translation); also the stop ramp',
        unit='m/s^2', low=0.0, low_open=True)
    max_angular_accel_radps2: float = param(3.0, 'Rate limit of the yaw-rate reference',
                                            unit='rad/s^2', low=0.0, low_open=True)
    max_joint_accel_radps2: float = param(6.0, 'Rate limit of the arm joint-rate reference',
                                          unit='rad/s^2', low=0.0, low_open=True)
    cmd_timeout_s: float = param(0.5, 'A command older than this brings the robot to a stop',
                                 unit='s', low=0.0, low_open=True)
    limit_tolerance: float = param(1e-6, 'Relative slack before a command counts as over-limit',
                                   low=0.0, high=0.1)
    grasp_tolerance_m: float = param(0.15, 'Max distance end effector -> free grasp point',
                                     unit='m', low=0.0, low_open=True)
    grasp_stiffness_npm: float = param(1500.0, 'Spring stiffness attaching a grasp point',
                                       unit='N/m', low=0.0, low_open=True)
    grasp_damping_nspm: float = param(60.0, 'Damper of the grasp spring', unit='N s/m',
                                      low=0.0)
    grasp_break_m: float = param(0.4, 'A grasp spring stretched beyond this lets go',
                                 unit='m', low=0.0, low_open=True)
    object_damping_nspm: float = param(2.0, 'Viscous damping of a lifted object (air, cable)',
                                       unit='N s/m', low=0.0)
    bar_thickness_m: float = param(0.06, 'Width of a bar (on the floor: collisions, sonar; '
                                   'carried: its contacts)',
                                   unit='m', low=0.0, low_open=True)
    carried_contacts: str = param('stop', 'A carried bar meeting an obstacle or a wall: stop '
                                  '(pushed out, its approach there stopped; the holders feel '
                                  'it through the grasp springs) or pass (passes through); '
                                  'either way the touch is counted',
                                  choices=('stop', 'pass'))
    sonar_rays_per_sensor: int = param(5, 'Rays cast across each sonar cone', low=1, high=64)
    contact_slop_m: float = param(1e-4, 'Distance below which two bodies are in contact',
                                  unit='m', low=0.0)
    event_clearance_m: float = param(0.1, 'An event obstacle waits while it would come this '
                                     'close to a robot body or a carried bar', unit='m',
                                     low=0.0)
    release_grace_s: float = param(1.0, 'A carrier touching the bar it let go this recently '
                                   'is still handling it (stepping back), not colliding',
                                   unit='s', low=0.0)

    def __post_init__(self) -> None:
        """Validate every field and the step / physics step ratio."""
        validate(self)
        ratio = self.step_s / self.physics_dt_s
        if abs(ratio - round(ratio)) > 1e-6:
            from omni_mm.params import ConfigError
            raise ConfigError(f'physics_dt_s: {self.physics_dt_s} must divide step_s '
                              f'{self.step_s} into an integer number of sub-steps')


@dataclasses.dataclass(frozen=True)
class SimulatorParams(WorldParams):
    """The simulator node: the world's parameters plus scenario, rates, lockstep and clock."""

    scenario: str = param('carry_bar_2robots',
                          'Scenario file, or a name in config/scenarios/ (without .yaml)')
    real_time_factor: float = param(1.0, 'Sim seconds per wall second; 0 = as fast as possible',
                                    low=0.0, high=1000.0)
    lockstep: bool = param(False, 'Publish the next step only when every robot answered this '
                           'one and every agent process with work due reported it done')
    lockstep_timeout_s: float = param(1.0, 'Wall time a lockstep round waits for a robot or a '
                                      'process', unit='s', low=0.0, low_open=True)
    lockstep_participants: int = param(0, 'Agent processes to hear on /sim/lockstep before the '
                                       'first step in lockstep (more may join later)',
                                       low=0, high=100000)
    start_paused: bool = param(False, 'Start paused (resume with /sim/resume)')
    sonar_rate_hz: float = param(10.0, 'Sonar (LaserScan) publish rate', unit='Hz', low=0.0,
                                 low_open=True)
    detections_rate_hz: float = param(5.0, 'Detections publish rate', unit='Hz', low=0.0,
                                      low_open=True)
    world_state_rate_hz: float = param(10.0, 'World state rate; 0 = every step', unit='Hz',
                                       low=0.0)
    markers_rate_hz: float = param(5.0, 'Marker array rate; 0 = never', unit='Hz', low=0.0)
    poll_period_s: float = param(0.001, 'Period of the timer that checks whether to step',
                                 unit='s', low=1e-5, high=0.1)
    frame_id: str = param('map', 'World frame of every published pose')

    def __post_init__(self) -> None:
        """Validate like :class:`WorldParams`."""
        WorldParams.__post_init__(self)
