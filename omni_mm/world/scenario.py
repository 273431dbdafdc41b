# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Scenario files: load, validate (JSON Schema + geometry), and turn into frozen dataclasses.

A scenario is a YAML file of ``config/scenarios/`` in the minimal format of ARCHITECTURE.md (⚑)
plus the simulator's additions (``description``, ``world.walls``, obstacle ``id``, per-robot
``arm`` and ``q_arm``, ``sensors`` overrides and scripted ``events``; see docs/simulator.md).
Every problem is one :class:`ScenarioError` whose one-line text names the file, the field and
what is wrong, e.g. ``carry.yaml: robots[1].pose: inside obstacle world.obstacles[0]``.

Before the schema and the geometry (whose cost grows with the number of items) the loader checks
the bounds below: the file's size and encoding, the document's nesting and number of values, that
every number is finite and of sane magnitude, and the number of robots, objects, obstacles and
events (docs/mission.md).
"""

import dataclasses
import functools
import json
import math
from pathlib import Path
import stat
from typing import Any, Dict, List, Mapping, Optional, Tuple

import jsonschema
import numpy as np
from omni_mm.params import ConfigError
from omni_mm.resources import schema_dir
from omni_mm.world import geometry
import yaml


class ScenarioError(ConfigError):
    """A scenario file is unreadable, violates the schema, or describes an impossible world."""


#: the largest scenario file, bytes
MAX_FILE_BYTES = 1 << 20
#: the most items of each list of a scenario (each robot is at least one process)
MAX_ITEMS = {'robots': 64, 'objects': 32, 'world.obstacles': 2000, 'events': 256}
#: the largest magnitude of any number in a scenario (metres, seconds, kilograms, radians; also
#: the largest seed, as ``mission --seed``)
MAX_MAGNITUDE = 2 ** 31 - 1
#: the deepest nesting of mappings and lists, and the most values of a document (YAML aliases
#: are counted each time they are used, so a "billion laughs" document stops here)
MAX_DEPTH = 12
MAX_VALUES = 200_000
#: the longest schema message (one quoting a huge value is cut) and the most geometric problems
#: named in one error
MAX_MESSAGE_CHARS = 300
MAX_REPORTED = 8

_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)


def _one_line(text: str, limit: Optional[int] = None) -> str:
    """Return ``text`` on one line (line breaks become spaces), cut to ``limit`` characters."""
    text = ' '.join(str(text).splitlines())
    if limit is not None and len(text) > limit:
        text = text[:limit - 3] + '...'
    return text


@dataclasses.dataclass(frozen=True)
class Obstacle:
    """A static obstacle: a circle (``radius``) or an oriented box (``size``, ``yaw``)."""

    id: str  # noqa: A003
    kind: str  # 'circle' or 'box'
    center: Tuple[float, float]
    radius: float = 0.0
    size: Tuple[float, float] = (0.0, 0.0)
    yaw: float = 0.0

    def to_dict(self) -> dict:
        """Return the obstacle's part of ``world_state``."""
        if self.kind == 'circle':
            return {'id': self.id, 'kind': 'circle', 'center': list(self.center),
                    'radius': self.radius}
        return {'id': self.id, 'kind': 'box', 'center': list(self.center), 'size': list(self.size),
                'yaw': self.yaw}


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


def check_values(data: Any) -> Optional[str]:
    """
    Return the first value of a loaded document that no scenario may hold, as ``field: problem``.

    Rejects a number that is not finite (YAML ``.nan``, ``.inf``: JSON Schema's bounds let NaN
    through) or larger than :data:`MAX_MAGNITUDE`, a mapping key that is not a string, nesting
    deeper than :data:`MAX_DEPTH`, more than :data:`MAX_VALUES` values, and a list of
    :data:`MAX_ITEMS` that is too long. ``None`` when there is none.
    """
    stack: List[Tuple[Any, Tuple[Any, ...]]] = [(data, ())]
    count = 0
    while stack:
        value, parts = stack.pop()
        count += 1
        if count > MAX_VALUES:
            return f'(root): more than {MAX_VALUES} values (YAML aliases count each time used)'
        if isinstance(value, bool) or value is None or isinstance(value, str):
            continue
        if isinstance(value, (int, float)):
            if isinstance(value, float) and not math.isfinite(value):
                return f'{field_path(parts)}: {value} is not a finite number'
            if abs(value) > MAX_MAGNITUDE:
                return (f'{field_path(parts)}: {_one_line(repr(value), 40)} is out of range '
                        f'(at most {MAX_MAGNITUDE} in magnitude)')
            continue
        if not isinstance(value, (Mapping, list)):
            continue   # other YAML types (dates, bytes) are left to the schema
        if len(parts) >= MAX_DEPTH:
            return f'{field_path(parts)}: nested deeper than {MAX_DEPTH} levels'
        if isinstance(value, list):
            limit = MAX_ITEMS.get(field_path(parts))
            if limit is not None and len(value) > limit:
                return f'{field_path(parts)}: {len(value)} items, at most {limit}'
            stack.extend((item, parts + (i,)) for i, item in reversed(list(enumerate(value))))
            continue
        items = list(value.items())
        for key, _ in items:
            if not isinstance(key, str):
                return f'{field_path(parts)}: key {_one_line(repr(key), 40)} is not a string'
        stack.extend((item, parts + (key,)) for key, item in reversed(items))
    return None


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


def _segments_cross(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> bool:
    """Return whether segments ``ab`` and ``cd`` intersect (touching counts)."""
    def side(p, q, r):
        return float(np.sign((q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])))
    if side(a, b, c) * side(a, b, d) <= 0 and side(c, d, a) * side(c, d, b) <= 0:
        # collinear segments: they cross only when they overlap
        if side(a, b, c) == side(a, b, d) == 0:
            return min(_segment_point_distance(a, b, c), _segment_point_distance(a, b, d),
                       _segment_point_distance(c, d, a), _segment_point_distance(c, d, b)) == 0
        return True
    return False


def _distances(points: np.ndarray, obstacles: Tuple[Obstacle, ...]) -> np.ndarray:
    """Return the signed distances from points (P, 2) to every obstacle, shape (P, O)."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    out = np.full((len(points), len(obstacles)), np.inf)
    circles = [i for i, o in enumerate(obstacles) if o.kind == 'circle']
    boxes = [i for i, o in enumerate(obstacles) if o.kind != 'circle']
    if circles and len(points):
        d, _ = geometry.circle_distance(
            points, np.array([obstacles[i].center for i in circles], dtype=float),
            np.array([obstacles[i].radius for i in circles], dtype=float))
        out[:, circles] = d
    if boxes and len(points):
        d, _ = geometry.box_distance(
            points, np.array([obstacles[i].center for i in boxes], dtype=float),
            np.array([obstacles[i].size for i in boxes], dtype=float) / 2.0,
            np.array([obstacles[i].yaw for i in boxes], dtype=float))
        out[:, boxes] = d
    return out


def check_geometry(sc: Scenario, body_radius_m: float) -> List[str]:
    """
    Return every geometric problem of a scenario as ``field: problem`` strings.

    Checks robots and objects inside the world, robots not inside (or touching) obstacles,
    robots not overlapping each other or objects, objects not inside obstacles nor lying across
    each other, the goal inside the world and not inside an obstacle, the obstacles of events
    placed in the world inside it, ids unique and event references known.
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
    robot_d = _distances(np.array([r.pose[:2] for r in sc.robots]), sc.obstacles)
    for i, r in enumerate(sc.robots):
        p = np.array(r.pose[:2])
        where = f'robots[{i}].pose'
        if sc.walls and not (body_radius_m <= p[0] <= w - body_radius_m
                             and body_radius_m <= p[1] <= h - body_radius_m):
            problems.append(f'{where}: robot {r.id!r} (radius {body_radius_m} m) is not inside '
                            f'the world [0, {w}] x [0, {h}]')
        for j in np.flatnonzero(robot_d[i] < body_radius_m):
            ob = sc.obstacles[j]
            what = 'inside' if robot_d[i, j] < 0 else 'overlapping'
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
        a, b = bar_ends(ob)
        for j in range(i):
            if _segments_cross(a, b, *bar_ends(sc.objects[j])):
                problems.append(f'objects[{i}].pose: object {ob.id!r} lies across object '
                                f'{sc.objects[j].id!r} (objects[{j}])')
        samples = a + np.linspace(0.0, 1.0, 21)[:, None] * (b - a)
        for j in np.flatnonzero(_distances(samples, sc.obstacles).min(axis=0, initial=np.inf)
                                < 0.0):
            problems.append(f'objects[{i}].pose: object {ob.id!r} lies inside obstacle '
                            f'world.obstacles[{j}]')
    gx, gy = sc.goal.position
    if not (0.0 <= gx <= w and 0.0 <= gy <= h):
        problems.append(f'goal.position: {[gx, gy]} is outside the world [0, {w}] x [0, {h}]')
    goal_d = _distances(np.array([[gx, gy]]), sc.obstacles)[0]
    for j in np.flatnonzero(goal_d < 0.0):
        ob = sc.obstacles[j]
        problems.append(f'goal.position: {[gx, gy]} is inside obstacle world.obstacles[{j}] '
                        f'({ob.kind} at {list(ob.center)})')
    object_ids = {o.id for o in sc.objects}
    obstacle_ids = {o.id for o in sc.obstacles} | {e.id for e in sc.events}
    for i, ev in enumerate(sc.events):
        if ev.object_lifted is not None and ev.object_lifted not in object_ids:
            problems.append(f'events[{i}].trigger.object_lifted: unknown object '
                            f'{ev.object_lifted!r}')
        if ev.relative_to_object is not None and ev.relative_to_object not in object_ids:
            problems.append(f'events[{i}].relative_to.object: unknown object '
                            f'{ev.relative_to_object!r}')
        if ev.obstacle is not None and ev.relative_to_object is None and not (
                0.0 <= ev.obstacle.center[0] <= w and 0.0 <= ev.obstacle.center[1] <= h):
            problems.append(f'events[{i}].obstacle: centre {list(ev.obstacle.center)} is outside '
                            f'the world [0, {w}] x [0, {h}]')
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
    source = _one_line(source)
    if not isinstance(data, Mapping):
        raise ScenarioError(f'{source}: (root): expected a mapping of scenario fields')
    problem = check_values(data)
    if problem is not None:
        raise ScenarioError(f'{source}: {problem}')
    errors = sorted(_validator().iter_errors(data),
                    key=lambda e: (list(map(str, e.absolute_path)), e.validator != 'required'))
    if errors:
        first = errors[0]
        raise ScenarioError(f'{source}: {field_path(first.absolute_path)}: '
                            f'{_one_line(_schema_message(first), MAX_MESSAGE_CHARS)}')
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
        if len(problems) > MAX_REPORTED:
            problems = problems[:MAX_REPORTED] + [f'and {len(problems) - MAX_REPORTED} more '
                                                  'problems']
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
    return parse_scenario(read_document(path), str(path), body_radius_m=body_radius_m)


def read_document(path: Path) -> Any:
    """
    Read a scenario file as plain data, within :data:`MAX_FILE_BYTES`.

    :raises ScenarioError: the file is missing, not a regular file, too large, not UTF-8 text
        or not valid YAML (one line naming the file and, for YAML, the line and column)
    """
    name = _one_line(str(path))
    try:
        info = path.stat()
        if stat.S_ISDIR(info.st_mode):
            raise ScenarioError(f'{name}: is a directory, not a scenario file')
        if not stat.S_ISREG(info.st_mode):
            raise ScenarioError(f'{name}: is not a regular file')
        if info.st_size > MAX_FILE_BYTES:
            raise ScenarioError(f'{name}: {info.st_size} bytes, more than the '
                                f'{MAX_FILE_BYTES} a scenario file may have')
        with open(path, 'rb') as stream:
            raw = stream.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise ScenarioError(f'{name}: no such file') from None
    except OSError as error:
        raise ScenarioError(f'{name}: cannot read it ({error.strerror or error})') from None
    if len(raw) > MAX_FILE_BYTES:
        raise ScenarioError(f'{name}: more than the {MAX_FILE_BYTES} bytes a scenario file may '
                            'have')
    try:
        text = raw.decode('utf-8')
    except UnicodeDecodeError as error:
        raise ScenarioError(f'{name}: not UTF-8 text (byte 0x{raw[error.start]:02x} at offset '
                            f'{error.start})') from None
    try:
        return yaml.load(text, Loader=_LOADER)  # noqa: S506 (a safe loader)
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        where = f':{mark.line + 1}:{mark.column + 1}' if mark else ''
        problem = getattr(error, 'problem', None) or str(error)
        raise ScenarioError(f'{name}{where}: invalid YAML: {_one_line(problem, 200)}') from None
    except RecursionError:
        raise ScenarioError(f'{name}: invalid YAML: nested too deeply') from None
