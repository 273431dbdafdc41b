# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Robot description parameters: frozen, validated dataclasses mirrored by ``config/robot.yaml``.

SI units throughout (m, kg, kg m^2, N m s/rad, rad). The defaults are the project defaults of
``config/robot.yaml`` (2-link arm); ``config/robot_3link.yaml`` is the 3-link comparison robot.
A typo in a key or an out-of-range value raises :class:`~omni_mm.params.ConfigError` naming the
field (``arm.masses_kg[1]: -1.0 is out of range [0.0, inf]``).
"""

from dataclasses import dataclass
import math
from pathlib import Path
from typing import Optional, Tuple, Union

from omni_mm.params import ConfigError, from_mapping, load_yaml, param, validate
from omni_mm.resources import config_path


@dataclass(frozen=True)
class ArmParams:
    """Planar arm with 2 or 3 links (every tuple has one value per link)."""

    lengths_m: Tuple[float, ...] = param((0.4, 0.3), 'link lengths l_i', unit='m',
                                         low=0.0, low_open=True, min_length=2)
    masses_kg: Tuple[float, ...] = param((2.0, 1.5), 'link masses m_i', unit='kg',
                                         low=0.0, low_open=True, min_length=2)
    com_m: Tuple[float, ...] = param((0.2, 0.15), 'distance of each link centre of mass from '
                                     'its joint l_ci', unit='m', low=0.0, min_length=2)
    inertias_kgm2: Tuple[float, ...] = param((0.02666666666666667, 0.01125),
                                             'link inertia about its centre of mass (z) I_i',
                                             unit='kg m^2', low=0.0, min_length=2)
    joint_friction_nms: Tuple[float, ...] = param((0.05, 0.05), 'viscous joint friction F_v',
                                                  unit='N m s/rad', low=0.0, min_length=2)
    joint_min_rad: Tuple[float, ...] = param((), 'lower joint limits (empty: unlimited)',
                                             unit='rad', low=-2.0 * math.pi, high=2.0 * math.pi)
    joint_max_rad: Tuple[float, ...] = param((), 'upper joint limits (empty: unlimited)',
                                             unit='rad', low=-2.0 * math.pi, high=2.0 * math.pi)

    def __post_init__(self) -> None:
        """Validate the fields and their consistency (one value per link, lc <= l, min < max)."""
        validate(self)
        n = len(self.lengths_m)
        if n not in (2, 3):
            raise ConfigError(f'lengths_m: a planar arm has 2 or 3 links, got {n}')
        for name in ('masses_kg', 'com_m', 'inertias_kgm2', 'joint_friction_nms'):
            if len(getattr(self, name)) != n:
                raise ConfigError(f'{name}: expected {n} values (one per link, as lengths_m), '
                                  f'got {len(getattr(self, name))}')
        for i, (lc, length) in enumerate(zip(self.com_m, self.lengths_m)):
            if lc > length:
                raise ConfigError(f'com_m[{i}]: {lc} is beyond the link (lengths_m[{i}] = '
                                  f'{length})')
        for name in ('joint_min_rad', 'joint_max_rad'):
            if len(getattr(self, name)) not in (0, n):
                raise ConfigError(f'{name}: expected 0 (unlimited) or {n} values, '
                                  f'got {len(getattr(self, name))}')
        if len(self.joint_min_rad) != len(self.joint_max_rad):
            raise ConfigError('joint_max_rad: give both joint_min_rad and joint_max_rad or '
                              'neither')
        for i, (low, high) in enumerate(zip(self.joint_min_rad, self.joint_max_rad)):
            if not low < high:
                raise ConfigError(f'joint_max_rad[{i}]: {high} is not above joint_min_rad[{i}] '
                                  f'= {low}')

    @property
    def n(self) -> int:
        """Return the number of links."""
        return len(self.lengths_m)


@dataclass(frozen=True)
class BaseParams:
    """The ROMNI platform."""

    wheel_radius_m: float = param(0.05, 'sphere (wheel) radius r', unit='m',
                                  low=0.0, low_open=True)
    base_radius_m: float = param(0.2, 'distance L of each axle contact from the centre',
                                 unit='m', low=0.0, low_open=True)
    mass_kg: float = param(10.0, 'platform mass m, axles included', unit='kg',
                           low=0.0, low_open=True)
    yaw_inertia_kgm2: float = param(0.4, 'platform yaw inertia I_p', unit='kg m^2',
                                    low=0.0, low_open=True)
    wheel_inertia_kgm2: float = param(0.002, 'inertia of one axle about its axis I_w',
                                      unit='kg m^2', low=0.0)
    wheel_friction_nms: float = param(0.01, 'viscous axle friction b', unit='N m s/rad',
                                      low=0.0)
    contact_offset_m: float = param(0.0, 'sphere-contact offset e (contact at L +/- e, '
                                    'switching every quarter turn); 0 disables', unit='m',
                                    low=0.0)

    def __post_init__(self) -> None:
        """Validate the fields; the contact offset must stay inside the base radius."""
        validate(self)
        if self.contact_offset_m >= self.base_radius_m:
            raise ConfigError(f'contact_offset_m: {self.contact_offset_m} must be smaller than '
                              f'base_radius_m = {self.base_radius_m}')


@dataclass(frozen=True)
class LimitParams:
    """Actuator and speed limits."""

    max_platform_speed_mps: float = param(1.0, 'platform translational speed limit',
                                          unit='m/s', low=0.0, low_open=True)
    max_yaw_rate_radps: float = param(2.0, 'platform yaw rate limit', unit='rad/s',
                                      low=0.0, low_open=True)
    max_joint_speed_radps: float = param(2.0, 'arm joint speed limit', unit='rad/s',
                                         low=0.0, low_open=True)
    max_axle_torque_nm: float = param(5.0, 'axle torque limit', unit='N m',
                                      low=0.0, low_open=True)
    max_joint_torque_nm: float = param(20.0, 'arm joint torque limit', unit='N m',
                                       low=0.0, low_open=True)


@dataclass(frozen=True)
class SonarParams:
    """Ultrasonic ring: ``count`` sensors evenly spaced around the platform."""

    count: int = param(16, 'number of sensors in the ring', low=1, high=360)
    fov_rad: float = param(0.35, 'cone opening angle of one sensor', unit='rad',
                           low=0.0, low_open=True, high=math.pi)
    min_range_m: float = param(0.05, 'shortest measurable range', unit='m', low=0.0)
    max_range_m: float = param(3.0, 'longest measurable range', unit='m',
                               low=0.0, low_open=True)
    noise_std_m: float = param(0.01, 'standard deviation of the range noise', unit='m', low=0.0)
    mount_radius_m: float = param(0.3, 'distance of the sensors from the platform centre',
                                  unit='m', low=0.0)

    def __post_init__(self) -> None:
        """Validate the fields; the range interval must not be empty."""
        validate(self)
        if not self.min_range_m < self.max_range_m:
            raise ConfigError(f'max_range_m: {self.max_range_m} must exceed min_range_m = '
                              f'{self.min_range_m}')


@dataclass(frozen=True)
class DetectorParams:
    """On-board object detector."""

    range_m: float = param(4.0, 'detection range', unit='m', low=0.0, low_open=True)
    fov_rad: float = param(2.0, 'field of view (full angle)', unit='rad',
                           low=0.0, low_open=True, high=2.0 * math.pi)


@dataclass(frozen=True)
class RobotParams:
    """One mobile manipulator: platform, arm, mount, footprint, limits and sensors."""

    arm: ArmParams = param(ArmParams(), 'the planar arm')
    base: BaseParams = param(BaseParams(), 'the ROMNI platform')
    arm_offset_m: float = param(0.1, 'distance a of the first arm joint from the platform '
                                'centre along its x axis', unit='m', low=0.0)
    body_radius_m: float = param(0.3, 'radius of the platform collision footprint', unit='m',
                                 low=0.0, low_open=True)
    limits: LimitParams = param(LimitParams(), 'actuator and speed limits')
    sonar: SonarParams = param(SonarParams(), 'ultrasonic ring')
    detector: DetectorParams = param(DetectorParams(), 'on-board object detector')

    def __post_init__(self) -> None:
        """Validate every field (nested sections included)."""
        validate(self)


def load_robot_params(path: Optional[Union[str, Path]] = None) -> RobotParams:
    """
    Load and validate a robot description YAML file.

    The file's top level is the :class:`RobotParams` mapping (``arm:``, ``base:``, ...); missing
    keys take the defaults.

    :param path: YAML file; default the installed ``config/robot.yaml``
    :raises ConfigError: naming the file and the field for a typo or an invalid value
    """
    path = Path(path) if path is not None else config_path('robot.yaml')
    data = load_yaml(path)
    if data is not None and not isinstance(data, dict):
        raise ConfigError(f'{path}: expected a mapping of robot parameters')
    try:
        return from_mapping(RobotParams, data)
    except ConfigError as error:
        raise ConfigError(f'{path}: {error}') from None
