# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
What a robot's agent is told of its mission: its robot model, the goal and the search area.

An agent knows only what its topics and parameters tell it. The mission runner turns a scenario
into ROS parameters for each robot's agent, written as one parameter file per robot
(:func:`agent_parameter_file`, in ``<log dir>/params/<robot>.yaml``) and given with
``--params-file``; ``python -m omni_mm.mission.agent_facts SCENARIO ROBOT`` prints one, to start
an agent by hand:

* ``robot.*`` (every node that declares them: perception, impedance_control): the robot model
  of the robot's ``arm`` (:func:`robot_model`), e.g. ``robot.arm.lengths_m``;
* action_selection: ``search_area_m`` (the world), and the goal: ``goal_xy`` (a target, a
  scenario without objects) or ``delivery_goal_xy`` (with objects), with the tolerances
  (:func:`scenario_params`);
* negotiation: ``goal_xy``, ``goal_set`` and ``goal_tolerance_m``.

Pure Python: no ROS import here.
"""

import dataclasses
from pathlib import Path
import sys
from typing import Any, Dict, Optional, Sequence

from omni_mm.agent.behaviour import ActionSelectionParams
from omni_mm.agent.negotiation_params import NegotiationParams
from omni_mm.params import ConfigError, load_node_params, nest, replace_values, to_mapping
from omni_mm.resources import config_path
from omni_mm.world.scenario import load_scenario, Scenario, ScenarioError
import yaml


def _scenario(scenario: Any) -> Scenario:
    if isinstance(scenario, Scenario):
        return scenario
    try:
        return load_scenario(scenario)
    except ScenarioError as error:
        raise ConfigError(f'scenario: {error}') from None


def _selection_changes(params: ActionSelectionParams, sc: Scenario) -> Dict[str, Any]:
    changes = {'search_area_m': (0.0, 0.0, float(sc.size_m[0]), float(sc.size_m[1]))}
    if not params.goal_xy and not params.delivery_goal_xy:
        key = 'delivery_goal_xy' if sc.objects else 'goal_xy'
        changes[key] = tuple(float(v) for v in sc.goal.position)
        if not sc.objects:
            changes['goal_tolerance_m'] = min(params.goal_tolerance_m,
                                              0.5 * float(sc.goal.tolerance_m))
        else:
            changes['dock.shift_max_m'] = min(params.dock.shift_max_m,
                                              0.8 * float(sc.goal.tolerance_m))
    return changes


def _negotiation_changes(params: NegotiationParams, sc: Scenario) -> Dict[str, Any]:
    if params.goal_set:
        return {}
    return {'goal_xy': tuple(float(v) for v in sc.goal.position), 'goal_set': True,
            'goal_tolerance_m': float(sc.goal.tolerance_m)}


def scenario_params(params: ActionSelectionParams, scenario: Any) -> ActionSelectionParams:
    """
    Return action_selection's ``params`` completed from a scenario (file, name or loaded).

    The search area becomes the world; when neither goal is set, the scenario goal becomes the
    target (a scenario without objects) or the delivery goal (with objects; the object centre
    then docks at most 0.8 goal tolerances off it, ``dock.shift_max_m``).
    :raises ConfigError: when the scenario cannot be loaded
    """
    return replace_values(params, _selection_changes(params, _scenario(scenario)))


def negotiation_goal(params: NegotiationParams, scenario: Any) -> NegotiationParams:
    """Return negotiation's ``params`` with the scenario's goal and tolerance (unless set)."""
    return dataclasses.replace(params, **_negotiation_changes(params, _scenario(scenario)))


def robot_model(scenario: Any, robot_id: str):
    """
    Return the :class:`~omni_mm.models.params.RobotParams` the simulator gives ``robot_id``.

    The parameters of its ``arm`` (``config/robot.yaml``, ``config/robot_3link.yaml``) with the
    scenario's ``sensors.sonar`` overrides.
    :raises ConfigError: when the scenario has no such robot or its arm has no parameters
    """
    from omni_mm.world.world import load_default_robot_params
    sc = _scenario(scenario)
    spec = next((r for r in sc.robots if r.id == robot_id), None)
    if spec is None:
        raise ConfigError(f'scenario {sc.name}: no robot {robot_id!r} '
                          f'(robots: {", ".join(r.id for r in sc.robots)})')
    try:
        model = load_default_robot_params(spec.arm)
    except ScenarioError as error:
        raise ConfigError(str(error)) from None
    known = {f.name for f in dataclasses.fields(model.sonar)}
    sonar = {k: v for k, v in dict(sc.sonar).items() if k in known}
    if sonar:
        model = dataclasses.replace(model, sonar=dataclasses.replace(model.sonar, **sonar))
    return model


def _ros_values(data: Dict[str, Any]) -> Dict[str, Any]:
    """Drop empty lists (a parameter file cannot type them: the node keeps its default)."""
    out = {}
    for key, value in data.items():
        if isinstance(value, dict):
            out[key] = _ros_values(value)
        elif not (isinstance(value, (list, tuple)) and not value):
            out[key] = list(value) if isinstance(value, tuple) else value
    return out


def agent_parameters(scenario: Any, robot_id: str,
                     config_dir: Optional[Path] = None) -> Dict[str, Any]:
    """
    Return the ROS parameter file content (a mapping) telling ``robot_id``'s agent its mission.

    action_selection and negotiation get the values the scenario sets (the goal, unless the
    shipped node configuration in ``config_dir``, default the installed ``config/``, fixes
    one; the search area).
    :raises ConfigError: on a scenario without that robot or an invalid configuration
    """
    sc = _scenario(scenario)

    def shipped(cls, node):
        path = Path(config_dir) / f'{node}.yaml' if config_dir else config_path(f'{node}.yaml')
        return load_node_params(cls, path, node) if path.is_file() else cls()

    selection = shipped(ActionSelectionParams, 'action_selection')
    negotiation = shipped(NegotiationParams, 'negotiation')
    return {
        '/**': {'ros__parameters': _ros_values(
            {'robot': to_mapping(robot_model(sc, robot_id))})},
        '/**/action_selection': {'ros__parameters': _ros_values(
            nest(_selection_changes(selection, sc)))},
        '/**/negotiation': {'ros__parameters': _ros_values(
            _negotiation_changes(negotiation, sc))},
    }


def agent_parameter_file(path: Path, scenario: Any, robot_id: str,
                         config_dir: Optional[Path] = None) -> Path:
    """Write :func:`agent_parameters` to ``path`` (folders created); return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    sc = _scenario(scenario)
    header = (f'# The mission of {robot_id} in scenario {sc.name} ({sc.source}): its robot '
              'model,\n# the goal and the search area (omni_mm.mission.agent_facts).\n')
    path.write_text(header + yaml.safe_dump(agent_parameters(sc, robot_id, config_dir),
                                            sort_keys=False, default_flow_style=None),
                    encoding='utf-8')
    return path


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Print the parameter file of one robot's agent: ``agent_facts SCENARIO ROBOT``."""
    import argparse
    parser = argparse.ArgumentParser(
        prog='python -m omni_mm.mission.agent_facts',
        description="Print the ROS parameter file that tells a robot's agent its mission (its "
                    'robot model, the goal, the search area), as the mission runner writes it.')
    parser.add_argument('scenario', help='scenario file, or the name of one in config/scenarios/')
    parser.add_argument('robot', help='robot id in the scenario (robot1 ...)')
    opts = parser.parse_args(argv)
    try:
        data = agent_parameters(opts.scenario, opts.robot)
    except ConfigError as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    sys.stdout.write(yaml.safe_dump(data, sort_keys=False, default_flow_style=None))
    return 0


if __name__ == '__main__':
    sys.exit(main())
