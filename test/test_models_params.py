# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Robot parameters: the YAML files validate, and every bad value is an error naming its field."""

import math

from omni_mm.models.mobile_manipulator import MobileManipulator
from omni_mm.models.params import load_robot_params, RobotParams
from omni_mm.params import ConfigError, from_mapping, to_mapping
from omni_mm.resources import config_path
import pytest


def test_default_yaml_equals_the_dataclass_defaults():
    assert load_robot_params() == RobotParams()


def test_three_link_variant_loads_and_builds_a_model():
    params = load_robot_params(config_path('robot_3link.yaml'))
    assert params.arm.n == 3
    model = MobileManipulator.from_params(params)
    assert model.n_dof == 6 and model.jacobian([0.0] * 6).shape == (3, 6)


def test_yaml_round_trip():
    params = load_robot_params()
    assert from_mapping(RobotParams, to_mapping(params)) == params


@pytest.mark.parametrize('data, field', [
    ({'arm': {'mases_kg': [1.0, 2.0]}}, 'arm.mases_kg'),                  # typo in a key
    ({'bsae': {}}, 'bsae'),                                               # typo in a section
    ({'arm': {'masses_kg': [2.0, -1.5]}}, 'arm.masses_kg[1]'),            # negative mass
    ({'base': {'mass_kg': -10.0}}, 'base.mass_kg'),
    ({'arm': {'masses_kg': [2.0, 1.5, 1.0]}}, 'arm.masses_kg'),           # wrong length
    ({'arm': {'lengths_m': [0.4]}}, 'arm.lengths_m'),
    ({'arm': {'lengths_m': [0.1] * 4, 'masses_kg': [1.0] * 4, 'com_m': [0.05] * 4,
              'inertias_kgm2': [0.01] * 4, 'joint_friction_nms': [0.0] * 4}}, 'arm.lengths_m'),
    ({'base': {'wheel_radius_m': math.nan}}, 'base.wheel_radius_m'),      # NaN
    ({'arm': {'com_m': [0.2, math.inf]}}, 'arm.com_m[1]'),                # inf
    ({'arm': {'com_m': [0.5, 0.15]}}, 'arm.com_m[0]'),                    # CoM beyond link
    ({'arm': {'joint_min_rad': [-1.0, -1.0], 'joint_max_rad': [1.0, -2.0]}},
     'arm.joint_max_rad[1]'),                                             # inverted limits
    ({'arm': {'joint_min_rad': [-1.0, -1.0]}}, 'arm.joint_max_rad'),      # half the limits
    ({'base': {'contact_offset_m': 0.5}}, 'base.contact_offset_m'),       # e >= L
    ({'sonar': {'count': 16.5}}, 'sonar.count'),                          # not an integer
    ({'sonar': {'min_range_m': 4.0}}, 'sonar.max_range_m'),               # empty interval
    ({'detector': {'fov_rad': 0.0}}, 'detector.fov_rad'),
    ({'arm_offset_m': 'far'}, 'arm_offset_m'),                            # wrong type
    ({'limits': {'max_axle_torque_nm': 0.0}}, 'limits.max_axle_torque_nm'),
])
def test_invalid_values_name_the_field(data, field):
    with pytest.raises(ConfigError) as error:
        from_mapping(RobotParams, data)
    assert str(error.value).startswith(field + ':'), str(error.value)


def test_load_names_the_file_and_the_field(tmp_path):
    path = tmp_path / 'robot.yaml'
    path.write_text('base:\n  mass_kg: -1.0\n', encoding='utf-8')
    with pytest.raises(ConfigError, match=r'robot\.yaml: base\.mass_kg'):
        load_robot_params(path)
    path.write_text('- not a mapping\n', encoding='utf-8')
    with pytest.raises(ConfigError, match='mapping'):
        load_robot_params(path)
    with pytest.raises(ConfigError, match='no such file'):
        load_robot_params(tmp_path / 'missing.yaml')
