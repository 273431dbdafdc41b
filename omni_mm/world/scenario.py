# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Scenario files: load, validate (JSON Schema + geometry), and turn into frozen dataclasses.

A scenario is a YAML file of ``config/scenarios/`` in the minimal format of ARCHITECTURE.md (⚑)
plus the simulator's additions (``description``, ``world.walls``, obstacle ``id``, per-robot
``arm`` and ``q_arm``, ``sensors`` overrides and scripted ``events``; see docs/simulator.md).
Every problem is one :class:`ScenarioError` whose text names the file, the field and what is
wrong, e.g. ``carry.yaml: robots[1].pose: inside obstacle world.obstacles[0]``.
"""

import dataclasses
import functools
import json
import math
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Tuple

import jsonschema
import numpy as np

from omni_mm.params import ConfigError, load_yaml
from omni_mm.resources import schema_dir
from omni_mm.world import geometry


class ScenarioError(ConfigError):
    """A scenario file is unreadable, violates the schema, or describes an impossible world."""


@dataclasses.dataclass(frozen=True)
class Obstacle:
    """A static obstacle: a circle (``radius``) or an oriented box (``size``, ``yaw``)."""

    id: str  # noqa: A003
    kind: str  # 'circle' or 'box'
    center: Tuple[float, float]
    radius: float = 0.0
    size: Tuple[float, float] = (0.0, 0.0)
    yaw: float = 0.0


@dataclasses.dataclass(frozen=True)
class RobotSpec:
    """A robot's identity, initial pose ``(x, y, yaw)`` in ``map`` and arm variant."""

    id: str  # noqa: A003
    pose: Tuple[float, float, float]
    arm: str = 'two_link'
    q_arm: Optional[Tuple[float, ...]] = None


@dataclasses.dataclass(frozen=True)
class ObjectSpec:
    """A bar lying on the floor: pose ``(x, y, yaw)`` of its centre, length, mass, carriers."""

    id: str  # noqa: A003
    pose: Tuple[float, float, float]
    length_m: float
    mass_kg: float
    carriers: int


@dataclasses.dataclass(frozen=True)
class Goal:
    """Where objects must be delivered."""

    position: Tuple[float, float]
    tolerance_m: float


@dataclasses.dataclass(frozen=True)
class Event:
    """
    A scripted event: add or remove an obstacle at a time or after an object is lifted.

    With ``relative_to_object`` the obstacle is placed in the frame whose x axis points from
    that object's centre to the goal, taken when the event fires: its centre at ``(ahead_m,
    lateral_m)`` plus its own ``center``, a box's ``yaw`` measured from that x axis.
    """

    id: str  # noqa: A003
    action: str
    time_s: Optional[float] = None
    object_lifted: Optional[str] = None
    delay_s: float = 0.0
    obstacle: Optional[Obstacle] = None
    relative_to_object: Optional[str] = None
    ahead_m: float = 0.0
    lateral_m: float = 0.0
    target: Optional[str] = None


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A whole scenario, validated."""

    name: str
    seed: int
    time_limit_s: float
    size_m: Tuple[float, float]
    obstacles: Tuple[Obstacle, ...]
    robots: Tuple[RobotSpec, ...]
    objects: Tuple[ObjectSpec, ...]
    goal: Goal
    walls: bool = True
    description: str = ''
    sonar: Mapping[str, float] = dataclasses.field(default_factory=dict)
    detector: Mapping[str, float] = dataclasses.field(default_factory=dict)
    events: Tuple[Event, ...] = ()
    source: str = ''


@functools.lru_cache(maxsize=1)
def _validator() -> jsonschema.protocols.Validator:
    schema = json.loads((schema_dir() / 'scenario.schema.json').read_text(encoding='utf-8'))
    cls = jsonschema.validators.validator_for(schema)
    return cls(schema)


def field_path(parts) -> str:
    """Format a JSON path such as ``['robots', 1, 'pose']`` as ``robots[1].pose``."""
    out = ''
    for part in parts:
        out += f'[{part}]' if isinstance(part, int) else (f'.{part}' if out else str(part))
    return out or '(root)'


def _schema_message(error: jsonschema.ValidationError) -> str:
    if error.validator == 'additionalProperties':
        extra = sorted(set(error.instance) - set(error.schema.get('properties', {})))
        return f'unknown key {extra[0]!r}' if extra else error.message
    if error.validator == 'required':
        return error.message.replace('is a required property', 'is missing')
    if error.validator == 'oneOf':
        return 'must give exactly one of ' + ' / '.join(
            sorted({r for s in error.schema['oneOf'] for r in s.get('required', [])}))
    return error.message


def _obstacle(data: Mapping[str, Any], default_id: str) -> Obstacle:
    if 'circle' in data:
        c = data['circle']
        return Obstacle(id=data.get('id', default_id), kind='circle',
                        center=tuple(map(float, c['center'])), radius=float(c['radius']))
    b = data['box']
    return Obstacle(id=data.get('id', default_id), kind='box',
                    center=tuple(map(float, b['center'])), size=tuple(map(float, b['size'])),
                    yaw=float(b.get('yaw', 0.0)))


def obstacle_distance(point: np.ndarray, obstacle: Obstacle) -> float:
    """Return the signed distance from a point to an obstacle's surface (negative inside)."""
    p = np.asarray(point, dtype=float).reshape(1, 2)
    if obstacle.kind == 'circle':
        d, _ = geometry.circle_distance(p, np.array([obstacle.center]),
                                        np.array([obstacle.radius]))
    else:
        d, _ = geometry.box_distance(p, np.array([obstacle.center]),
                                     np.array(obstacle.size)[None, :] / 2.0,
                                     np.array([obstacle.yaw]))
    return float(d[0, 0])


def bar_ends(spec: ObjectSpec) -> np.ndarray:
    """Return the two end points of a bar, shape (2, 2)."""
    x, y, yaw = spec.pose
    u = np.array([math.cos(yaw), math.sin(yaw)]) * spec.length_m / 2.0
    return np.array([[x, y], [x, y]]) + np.array([-u, u])


def _segment_point_distance(a: np.ndarray, b: np.ndarray, p: np.ndarray) -> float:
    ab = b - a
    t = float(np.clip(np.dot(p - a, ab) / max(float(np.dot(ab, ab)), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(a + t * ab - p))


def check_geometry(sc: Scenario, body_radius_m: float) -> List[str]:
    """
    Return every geometric problem of a scenario as ``field: problem`` strings.

    Checks robots and objects inside the world, robots not inside (or touching) obstacles,
    robots not overlapping each other or objects, the goal inside the world, ids unique and
    event references known.
    """
    problems: List[str] = []
    w, h = sc.size_m
    ids: Dict[str, str] = {}
    for kind, items in (('robots', sc.robots), ('objects', sc.objects),
                        ('world.obstacles', sc.obstacles)):
        for i, item in enumerate(items):
            if item.id in ids:
                problems.append(f'{kind}[{i}].id: duplicate id {item.id!r} (also {ids[item.id]})')
            ids.setdefault(item.id, f'{kind}[{i}]')
    for i, ob in enumerate(sc.obstacles):
        if not (0.0 <= ob.center[0] <= w and 0.0 <= ob.center[1] <= h):
            problems.append(f'world.obstacles[{i}]: centre {list(ob.center)} is outside the world '
                            f'[0, {w}] x [0, {h}]')
    for i, r in enumerate(sc.robots):
        p = np.array(r.pose[:2])
        where = f'robots[{i}].pose'
        if sc.walls and not (body_radius_m <= p[0] <= w - body_radius_m
                             and body_radius_m <= p[1] <= h - body_radius_m):
            problems.append(f'{where}: robot {r.id!r} (radius {body_radius_m} m) is not inside '
                            f'the world [0, {w}] x [0, {h}]')
        for j, ob in enumerate(sc.obstacles):
            d = obstacle_distance(p, ob)
            if d < body_radius_m:
                what = 'inside' if d < 0 else 'overlapping'
                problems.append(f'{where}: robot {r.id!r} is {what} obstacle '
                                f'world.obstacles[{j}] ({ob.kind} at {list(ob.center)})')
        for j in range(i):
            other = sc.robots[j]
            if np.linalg.norm(p - np.array(other.pose[:2])) < 2.0 * body_radius_m:
                problems.append(f'{where}: robot {r.id!r} overlaps robot {other.id!r} '
                                f'(robots[{j}]); bodies have radius {body_radius_m} m')
        for j, ob in enumerate(sc.objects):
            a, b = bar_ends(ob)
            if _segment_point_distance(a, b, p) < body_radius_m:
                problems.append(f'{where}: robot {r.id!r} overlaps object {ob.id!r} '
                                f'(objects[{j}])')
        if r.q_arm is not None and len(r.q_arm) != (2 if r.arm == 'two_link' else 3):
            problems.append(f'robots[{i}].q_arm: {len(r.q_arm)} values for arm {r.arm!r}')
    for i, ob in enumerate(sc.objects):
        for end in bar_ends(ob):
            if not (0.0 <= end[0] <= w and 0.0 <= end[1] <= h):
                problems.append(f'objects[{i}].pose: object {ob.id!r} reaches outside the world '
                                f'(end at [{end[0]:.2f}, {end[1]:.2f}])')
                break
        for j, obst in enumerate(sc.obstacles):
            a, b = bar_ends(ob)
            samples = a + np.linspace(0.0, 1.0, 21)[:, None] * (b - a)
            if min(obstacle_distance(s, obst) for s in samples) < 0.0:
                problems.append(f'objects[{i}].pose: object {ob.id!r} lies inside obstacle '
                                f'world.obstacles[{j}]')
    gx, gy = sc.goal.position
    if not (0.0 <= gx <= w and 0.0 <= gy <= h):
        problems.append(f'goal.position: {[gx, gy]} is outside the world [0, {w}] x [0, {h}]')
    object_ids = {o.id for o in sc.objects}
    obstacle_ids = {o.id for o in sc.obstacles} | {e.id for e in sc.events}
    for i, ev in enumerate(sc.events):
        if ev.object_lifted is not None and ev.object_lifted not in object_ids:
            problems.append(f'events[{i}].trigger.object_lifted: unknown object '
                            f'{ev.object_lifted!r}')
        if ev.relative_to_object is not None and ev.relative_to_object not in object_ids:
            problems.append(f'events[{i}].relative_to.object: unknown object '
                            f'{ev.relative_to_object!r}')
        if ev.action == 'add_obstacle' and ev.obstacle is None:
            problems.append(f'events[{i}].obstacle: add_obstacle needs an obstacle')
        if ev.action == 'remove_obstacle' and ev.target not in obstacle_ids:
            problems.append(f'events[{i}].target: unknown obstacle {ev.target!r}')
    return problems


def parse_scenario(data: Any, source: str = '<scenario>', *,
                   body_radius_m: Optional[float] = None) -> Scenario:
    """
    Validate plain data (a loaded YAML document) and return the :class:`Scenario`.

    :param source: file name used in error messages
    :param body_radius_m: robot body radius for the geometric checks; skipped when ``None``
    :raises ScenarioError: the first schema violation, or every geometric problem, each naming
        the file and field
    """
    if not isinstance(data, Mapping):
        raise ScenarioError(f'{source}: (root): expected a mapping of scenario fields')
    errors = sorted(_validator().iter_errors(data),
                    key=lambda e: (list(map(str, e.absolute_path)), e.validator != 'required'))
    if errors:
        first = errors[0]
        raise ScenarioError(f'{source}: {field_path(first.absolute_path)}: '
                            f'{_schema_message(first)}')
    world = data['world']
    obstacles = tuple(_obstacle(o, f'obstacle{i + 1}')
                      for i, o in enumerate(world.get('obstacles', [])))
    events = []
    for i, e in enumerate(data.get('events', [])):
        trig, rel = e['trigger'], e.get('relative_to', {})
        events.append(Event(
            id=e.get('id', f'event{i + 1}'), action=e['action'], time_s=trig.get('time_s'),
            object_lifted=trig.get('object_lifted'), delay_s=float(trig.get('delay_s', 0.0)),
            obstacle=_obstacle(e['obstacle'], e.get('id', f'event{i + 1}'))
            if 'obstacle' in e else None,
            relative_to_object=rel.get('object'), ahead_m=float(rel.get('ahead_m', 0.0)),
            lateral_m=float(rel.get('lateral_m', 0.0)), target=e.get('target')))
    sensors = data.get('sensors', {})
    sc = Scenario(
        name=data['name'], seed=int(data['seed']), time_limit_s=float(data['time_limit_s']),
        size_m=tuple(map(float, world['size_m'])), obstacles=obstacles,
        robots=tuple(RobotSpec(id=r['id'], pose=tuple(map(float, r['pose'])),
                               arm=r.get('arm', 'two_link'),
                               q_arm=tuple(map(float, r['q_arm'])) if 'q_arm' in r else None)
                     for r in data['robots']),
        objects=tuple(ObjectSpec(id=o['id'], pose=tuple(map(float, o['pose'])),
                                 length_m=float(o['length_m']), mass_kg=float(o['mass_kg']),
                                 carriers=int(o['carriers'])) for o in data['objects']),
        goal=Goal(position=tuple(map(float, data['goal']['position'])),
                  tolerance_m=float(data['goal']['tolerance_m'])),
        walls=bool(world.get('walls', True)), description=data.get('description', ''),
        sonar=dict(sensors.get('sonar', {})), detector=dict(sensors.get('detector', {})),
        events=tuple(events), source=source)
    if body_radius_m is not None:
        problems = check_geometry(sc, body_radius_m)
        if problems:
            raise ScenarioError(f'{source}: ' + f'; {source}: '.join(problems))
    return sc


def load_scenario(path, *, body_radius_m: Optional[float] = None) -> Scenario:
    """
    Load and validate a scenario YAML file.

    :param path: the file; a bare name (``carry_bar_2robots``) is looked up in
        ``config/scenarios/``
    :raises ScenarioError: naming the file, the field and the problem
    """
    path = Path(path)
    if not path.suffix and not path.exists():
        from omni_mm.resources import config_path
        path = config_path('scenarios', path.name + '.yaml')
    try:
        data = load_yaml(path)
    except ConfigError as error:
        raise ScenarioError(str(error)) from None
    return parse_scenario(data, str(path), body_radius_m=body_radius_m)
