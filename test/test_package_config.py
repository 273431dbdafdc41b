# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Every shipped YAML file in config/ validates against the dataclass that mirrors it."""

from pathlib import Path

from omni_mm.params import from_mapping, load_node_params, load_yaml
import pytest

CONFIG = Path(__file__).resolve().parent.parent / 'config'

# config file -> (node section or None for a plain mapping, 'module:Class')
MIRRORS = {
    'action_selection.yaml': ('action_selection',
                              'omni_mm.agent.behaviour:ActionSelectionParams'),
    'impedance_control.yaml': ('impedance_control',
                               'omni_mm.agent.reference:ImpedanceControlParams'),
    'perception.yaml': ('perception', 'omni_mm.agent.perception:PerceptionParams'),
    'negotiation.yaml': ('negotiation', 'omni_mm.agent.negotiation_params:NegotiationParams'),
    'watchdog.yaml': ('watchdog', 'omni_mm.agent.watchdog:WatchdogParams'),
    'simulator.yaml': ('simulator', 'omni_mm.world.params:SimulatorParams'),
    'mission.yaml': ('mission', 'omni_mm.mission.config:MissionParams'),
    'control.yaml': ('control', 'omni_mm.control.params:ControlParams'),
    'fuzzy.yaml': (None, 'omni_mm.control.fuzzy:FuzzyParams'),
    'robot.yaml': (None, 'omni_mm.models.params:RobotParams'),
    'robot_3link.yaml': (None, 'omni_mm.models.params:RobotParams'),
}


def _class(target: str):
    module, name = target.split(':')
    return getattr(__import__(module, fromlist=[name]), name)


def test_every_config_file_has_a_mirror():
    shipped = {p.name for p in CONFIG.glob('*.yaml')}
    assert shipped == set(MIRRORS), (
        f'unregistered: {sorted(shipped - set(MIRRORS))}, '
        f'missing: {sorted(set(MIRRORS) - shipped)}')


@pytest.mark.parametrize('name', sorted(MIRRORS))
def test_config_file_validates_against_its_dataclass(name):
    section, target = MIRRORS[name]
    cls = _class(target)
    path = CONFIG / name
    if section is None:
        data = load_yaml(path)
        if name == 'fuzzy.yaml':
            data = data['fuzzy']
        params = from_mapping(cls, data, where=name)
    else:
        params = load_node_params(cls, path, section)
    assert params is not None


def _dotted(data, prefix=''):
    """Yield the dotted names of a parameter mapping (a nested mapping is a group)."""
    for key, value in data.items():
        if isinstance(value, dict):
            yield from _dotted(value, f'{prefix}{key}.')
        else:
            yield prefix + key


@pytest.mark.parametrize('name', sorted(n for n, (section, _) in MIRRORS.items() if section))
def test_every_key_of_a_node_file_is_a_declared_parameter(name):
    """Each key, a grouped one by its dotted name, is a parameter the node declares."""
    from omni_mm.params import leaves
    section, target = MIRRORS[name]
    data = load_yaml(CONFIG / name)
    params = data[f'/**/{section}' if f'/**/{section}' in data else section]['ros__parameters']
    declared = {dotted for dotted, _, _ in leaves(_class(target))}
    unknown = sorted(set(_dotted(params)) - declared)
    assert not unknown, f'{name}: not parameters of {target}: {unknown}'


def test_action_selection_file_lists_the_groups_of_its_dataclass():
    """The comment of config/action_selection.yaml names every group, and only those."""
    import dataclasses
    import re
    from omni_mm.agent.behaviour import ActionSelectionParams
    from omni_mm.params import fields
    text = (CONFIG / 'action_selection.yaml').read_text(encoding='utf-8')
    listed = re.findall(r'^#\s+(\w+)\.\*\s', text, flags=re.M)
    groups = [f.name for f, hint in fields(ActionSelectionParams)
              if dataclasses.is_dataclass(hint)]
    assert listed == groups and len(groups) == 10


@pytest.mark.ros
@pytest.mark.parametrize('module, cls, name, field, value', [
    ('omni_mm.nodes.perception_node', 'PerceptionNode', 'perception', 'period_s', 0.123),
    ('omni_mm.nodes.watchdog_node', 'WatchdogNode', 'watchdog', 'check_period_s', 0.07),
])
def test_shipped_params_file_applies_to_a_namespaced_node(ros_context, tmp_path, module, cls,
                                                          name, field, value):
    """``--params-file config/<node>.yaml`` reaches the node in a robot's namespace."""
    import yaml
    data = load_yaml(CONFIG / f'{name}.yaml')
    data[f'/**/{name}']['ros__parameters'][field] = value
    edited = tmp_path / f'{name}.yaml'
    edited.write_text(yaml.safe_dump(data))
    node_class = getattr(__import__(module, fromlist=[cls]), cls)
    node = node_class(context=ros_context,
                      cli_args=['--ros-args', '-r', '__ns:=/robot7', '--params-file', str(edited)])
    try:
        assert node.get_namespace() == '/robot7'
        assert node.get_parameter(field).value == pytest.approx(value)
    finally:
        node.destroy_node()
