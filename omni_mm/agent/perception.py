# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Perception and reaction: the agent's latest data, its ages, and the local picture.

The thesis' *perception* module samples position, velocity and sensors at a fixed period; its
*reaction* module collects and stores the latest data with their time stamps. Here
:class:`ReactionStore` keeps the latest sample of every input with its stamp and tells which
inputs are stale; :func:`perceive` turns one sampling instant into a :class:`PerceptionSnapshot`:
the pose, the end effector, the sonar echoes and the obstacle force F_obs in the world frame
(through an injected force law, the control library's in the node) and the echo damper's
matrix (:func:`echo_damping_matrix`), a polar obstacle picture
(minimum range per world-frame sector, free or not), and the objects seen with their ends.

Pure Python + numpy: time is an argument, no ROS import, no logging.
"""

import dataclasses
from dataclasses import dataclass
import math
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from omni_mm.msgs.perception import Ages, ObjectSeen as ObjectSeenPayload, Perception
from omni_mm.msgs.perception import Sectors
from omni_mm.params import param, validate

INPUTS = ('odom', 'joint_states', 'sonar', 'detections')

#: force law: (ranges (K,), bearings in base_link (K,)) -> force in base_link (fx, fy), N
ForceLaw = Callable[[np.ndarray, np.ndarray], Sequence[float]]
#: polar histogram: (ranges (K,), bearings in base_link (K,), yaw) -> density per world sector
Histogram = Callable[[np.ndarray, np.ndarray, float], Sequence[float]]

XY = Tuple[float, float]


@dataclass(frozen=True)
class PerceptionParams:
    """Parameters of the perception node (``config/perception.yaml``)."""

    period_s: float = param(0.05, 'sampling period of the perception module', unit='s',
                            low=0.001, high=5.0)
    odom_max_age_s: float = param(0.5, 'odom older than this is stale', unit='s',
                                  low=0.0, low_open=True)
    joint_states_max_age_s: float = param(0.5, 'joint states older than this are stale',
                                          unit='s', low=0.0, low_open=True)
    sonar_max_age_s: float = param(1.0, 'a sonar scan older than this is stale', unit='s',
                                   low=0.0, low_open=True)
    detections_max_age_s: float = param(2.0, 'detections older than this are stale',
                                        unit='s', low=0.0, low_open=True)
    sectors: int = param(36, 'number of world-frame sectors of the obstacle picture',
                         low=4, high=360)
    free_range_m: float = param(1.2, 'a sector is free when its closest echo is farther',
                                unit='m', low=0.0, low_open=True)
    object_memory_s: float = param(30.0, 'objects not seen for this long are forgotten',
                                   unit='s', low=0.0)
    object_mask_m: float = param(0.3, 'echoes this close to a masked object are the object, '
                                 'not an obstacle (0: keep them)', unit='m', low=0.0)
    mask_objects: str = param('engaged', "whose echoes are masked: 'engaged' (the object the "
                              'behaviour layer approaches or holds, and any object this robot '
                              "holds) or 'all' known objects", choices=('engaged', 'all'))
    approach_mask_m: float = param(0.8, 'an object approached but not yet held is masked only '
                                   'this close to the grasp point approached (the rest of it is '
                                   'an obstacle to keep off); 0: the whole object', unit='m',
                                   low=0.0)
    stale_force_zero: bool = param(True, 'publish F_obs = 0 when the sonar scan is stale')
    echo_damping_ns_per_m: float = param(25.0, 'damper along the echoes within '
                                         'echo_damping_range_m (0: none)', unit='N s/m',
                                         low=0.0)
    echo_damping_mode: str = param('filter', "filter: the damper's matrix is published on "
                                   'obstacle_damping for the impedance filter to integrate; '
                                   'force: a force on the measured velocity added to F_obs '
                                   '(it swings a robot held '
                                   'between two obstacles, bench/bench_reflex_gap.py)',
                                   choices=('force', 'filter'))
    echo_damping_range_m: float = param(0.8, 'echoes closer than this are damped (the F_obs '
                                        'influence distance d_0 of config/control.yaml)',
                                        unit='m', low=0.0)

    def __post_init__(self) -> None:
        """Validate every field."""
        validate(self)

    def max_age(self, name: str) -> float:
        """Return the maximal age of input ``name`` (one of :data:`INPUTS`)."""
        return getattr(self, f'{name}_max_age_s')


# --------------------------------------------------------------------------- core types
@dataclass(frozen=True)
class Odom:
    """Platform pose in the world frame and body twist (base_link)."""

    stamp_s: float
    x: float
    y: float
    yaw: float
    vx: float = 0.0
    vy: float = 0.0
    wz: float = 0.0


@dataclass(frozen=True)
class Joints:
    """Arm joint positions and velocities (axles excluded)."""

    stamp_s: float
    position: Tuple[float, ...]
    velocity: Tuple[float, ...]


@dataclass(frozen=True)
class Scan:
    """One scan of the ultrasonic ring; ``inf`` (or beyond ``range_max``) is no echo."""

    stamp_s: float
    angle_min: float
    angle_increment: float
    ranges: Tuple[float, ...]
    range_min: float
    range_max: float

    def bearings(self) -> np.ndarray:
        """Return the sensor bearings in base_link, rad, shape (K,)."""
        return self.angle_min + self.angle_increment * np.arange(len(self.ranges))

    def echo_mask(self) -> np.ndarray:
        """Return which sensors returned an echo within the sensor limits."""
        r = np.asarray(self.ranges, dtype=float)
        return np.isfinite(r) & (r <= self.range_max) & (r >= 0.0)


@dataclass(frozen=True)
class ObjectSeen:
    """An object seen by the detector: pose and grasp points in the world frame."""

    object_id: str
    pose: Tuple[float, float, float]
    carriers: int
    grasp_points: Tuple[Tuple[float, float], ...]
    taken: Tuple[bool, ...]
    stamp_s: float = 0.0
    mine: bool = False      #: this robot holds one of its grasp points


@dataclass(frozen=True)
class Detections:
    """One detector message."""

    stamp_s: float
    objects: Tuple[ObjectSeen, ...]


# --------------------------------------------------------------------------- reaction module
class ReactionStore:
    """Keep the latest sample of each input with its stamp (the thesis' reaction module)."""

    def __init__(self, params: PerceptionParams) -> None:
        """Start with no data."""
        self.params = params
        self._latest: Dict[str, Any] = {}
        self._stamp: Dict[str, float] = {}
        self.objects: Dict[str, ObjectSeen] = {}
        self.engaged: Optional[str] = None
        self.engaged_point: Optional[int] = None

    def set_engaged(self, object_id: Optional[str]) -> None:
        """Name the object the behaviour layer works on now (None: none)."""
        self.engaged = object_id or None

    def set_behaviour(self, state: Optional[str], object_id: Optional[str],
                      grasp_index: Optional[int] = None) -> None:
        """
        Take the behaviour layer's state, object and grasp point (a ``behaviour_state``).

        Once let go (state ``release``) the bar is an obstacle to step back from; while still
        held it stays masked as this robot's (``mine``). While the approach is suspended for an
        avoidance (state ``avoid``) the bar on the floor is an obstacle too: going round or
        backing off must keep off all of it, the part near the point approached included.
        """
        self.set_engaged(None if state in ('release', 'avoid') else object_id)
        self.engaged_point = grasp_index if self.engaged is not None else None

    def masked_objects(self) -> Tuple[Tuple[XY, XY], ...]:
        """
        Return the segments whose echoes are not obstacles (``mask_objects``), (a, b) each.

        With ``engaged`` (the default) a held object is masked whole, one approached only
        around the grasp point approached (a point segment, masked within
        ``approach_mask_m``), and any other object on the floor is an obstacle like the rest:
        a robot that released a bar, or searches past a delivered one, keeps off it.
        """
        out = []
        for o in sorted(self.objects.values(), key=lambda o: o.object_id):
            ends = (tuple(o.grasp_points[0]), tuple(o.grasp_points[-1]))
            if self.params.mask_objects == 'all' or o.mine:
                out.append(ends)
            elif o.object_id == self.engaged:
                k = self.engaged_point
                if self.params.approach_mask_m <= 0.0 or k is None or \
                        not 0 <= k < len(o.grasp_points):
                    out.append(ends)
                else:
                    point = tuple(o.grasp_points[k])
                    out.append((point, point))
        return tuple(out)

    def update(self, name: str, stamp_s: float, value: Any) -> None:
        """Store ``value`` as the latest ``name`` sample, stamped ``stamp_s`` (s)."""
        if name not in INPUTS:
            raise ValueError(f'unknown input {name!r} (known: {", ".join(INPUTS)})')
        self._latest[name] = value
        self._stamp[name] = float(stamp_s)
        if name == 'detections':
            for obj in value.objects:
                self.objects[obj.object_id] = dataclasses.replace(obj, stamp_s=float(stamp_s))

    def latest(self, name: str) -> Any:
        """Return the latest sample of ``name`` or None."""
        return self._latest.get(name)

    def age(self, name: str, now_s: float) -> Optional[float]:
        """Return the age of the latest ``name`` sample at ``now_s``, or None if never seen."""
        if name not in self._stamp:
            return None
        return max(0.0, now_s - self._stamp[name])

    def stale(self, now_s: float) -> List[str]:
        """Return the inputs never seen or older than their maximal age."""
        out = []
        for name in INPUTS:
            age = self.age(name, now_s)
            if age is None or age > self.params.max_age(name):
                out.append(name)
        return out

    def forget(self, now_s: float) -> None:
        """Drop objects not seen for ``object_memory_s``."""
        limit = self.params.object_memory_s
        self.objects = {k: o for k, o in self.objects.items() if now_s - o.stamp_s <= limit}


# --------------------------------------------------------------------------- geometry
def rotation(yaw: float) -> np.ndarray:
    """Return the 2-D rotation matrix R(yaw), base_link -> world."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def wrap(angle: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def echoes_world(odom: Odom, scan: Scan, ring_radius_m: float = 0.0) -> np.ndarray:
    """
    Return the echo points in the world frame, shape (E, 2).

    A range is measured from the sensor on the ring (radius ``ring_radius_m``) along its bearing,
    so the echo is at ``(ring_radius + range)`` from the platform centre.
    """
    mask = scan.echo_mask()
    r = np.asarray(scan.ranges, dtype=float)[mask] + ring_radius_m
    b = scan.bearings()[mask] + odom.yaw
    return np.column_stack([odom.x + r * np.cos(b), odom.y + r * np.sin(b)])


def free_rays_world(odom: Odom, scan: Scan, ring_radius_m: float = 0.0) -> np.ndarray:
    """
    Return the stretch of each sensor's axis seen free, world frame, shape (K, 4).

    Each row is ``(x0, y0, x1, y1)``: from the sensor on the ring to its echo, or to
    ``range_max`` when it has none (``inf``). What the echo memory remembered there has gone
    (another robot that passed, a bar since carried away). Readings that are not numbers or
    are ``-inf`` (too close, REP 117) say nothing and are left out. Take it from the scan
    before any object is masked: a masked object's echo still ends its ray, what lies behind
    it is not seen.
    """
    r = np.asarray(scan.ranges, dtype=float)
    valid = (np.isfinite(r) & (r >= 0.0)) | (r == math.inf)
    r = np.minimum(np.where(r == math.inf, scan.range_max, r), scan.range_max)[valid]
    b = scan.bearings()[valid] + odom.yaw
    c, s = np.cos(b), np.sin(b)
    r0, r1 = ring_radius_m, ring_radius_m + r
    return np.column_stack([odom.x + r0 * c, odom.y + r0 * s, odom.x + r1 * c, odom.y + r1 * s])


def obstacle_force_world(odom: Odom, scan: Scan, law: ForceLaw) -> np.ndarray:
    """Return F_obs in the world frame, N, shape (2,), from the base-frame force law."""
    ranges = np.asarray(scan.ranges, dtype=float)
    ranges = np.where(scan.echo_mask(), ranges, np.inf)
    f_base = np.asarray(law(ranges, scan.bearings()), dtype=float).reshape(-1)[:2]
    if not np.all(np.isfinite(f_base)):
        return np.zeros(2)
    return rotation(odom.yaw) @ f_base


def echo_damping_matrix(odom: Odom, scan: Scan, damping: float, range_m: float) -> np.ndarray:
    r"""
    Return the echo damper D = c \sum_k u_k u_k^T, (2, 2), world frame, N s/m.

    The repulsion is a spring on each echo; with the soft (fuzzy-scheduled) impedance, a
    robot between two obstacles is a light mass between two stiff springs with the damping
    chosen for the impedance alone: it oscillates across the gap (worse with the sonar's
    delay). The damper on the same echoes (:math:`u_k` the world bearing of an echo closer than
    ``range_m``) opposes only the motion toward or away from them: it damps the motion across
    the gap and leaves the motion along it. ``echo_damping_mode: filter`` (the default)
    publishes the matrix (``obstacle_damping``) for impedance_control's filter to integrate
    with the deviation (:meth:`omni_mm.control.impedance.ImpedanceFilter.step_damped`),
    which holds it still. ``force`` adds it to F_obs as a force -D v on the measured velocity
    (:func:`echo_damping_force`). That reaches the controller a step or more late, an
    explicit feedback that overshoots once D dt / M_d nears 1: at 25 N s/m and the soft M_d
    of 0.5 kg it swings a robot held between two pillars across the gap at the 1 m/s limit
    at both the 0.02 s and the 0.05 s step (bench/bench_reflex_gap.py).
    """
    r = np.asarray(scan.ranges, dtype=float)
    active = scan.echo_mask() & (r < range_m)
    if damping <= 0.0 or not active.any():
        return np.zeros((2, 2))
    b = scan.bearings()[active] + odom.yaw
    u = np.column_stack([np.cos(b), np.sin(b)])
    return damping * (u.T @ u)


def echo_damping_force(odom: Odom, damper: np.ndarray) -> np.ndarray:
    """Return -D v, the damper as a force on the measured platform velocity (world, N)."""
    return -damper @ (rotation(odom.yaw) @ np.array([odom.vx, odom.vy]))


def sector_picture(odom: Odom, scan: Scan, sectors: int,
                   ring_radius_m: float = 0.0) -> np.ndarray:
    """
    Return the closest echo per world-frame sector (from the platform centre), m.

    Sector ``k`` covers world bearings ``[-pi + k*w, -pi + (k+1)*w)``, ``w = 2*pi/sectors``; a
    sector without an echo holds ``inf``.
    """
    out = np.full(sectors, np.inf)
    mask = scan.echo_mask()
    r = np.asarray(scan.ranges, dtype=float)[mask] + ring_radius_m
    b = scan.bearings()[mask] + odom.yaw
    width = 2.0 * math.pi / sectors
    idx = (np.floor(((b + math.pi) % (2.0 * math.pi)) / width).astype(int)) % sectors
    for k, rk in zip(idx, r):
        out[k] = min(out[k], rk)
    return out


def sector_of(bearing_world: float, sectors: int) -> int:
    """Return the index of the world-frame sector holding ``bearing_world``."""
    width = 2.0 * math.pi / sectors
    return int(math.floor(((bearing_world + math.pi) % (2.0 * math.pi)) / width)) % sectors


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = b - a
    denom = float(d @ d)
    t = np.zeros(len(points)) if denom < 1e-12 else np.clip((points - a) @ d / denom, 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * d), axis=1)


def mask_objects(odom: Odom, scan: Scan, segments: Sequence[Tuple[XY, XY]], mask_m: float,
                 ring_radius_m: float = 0.0, point_mask_m: Optional[float] = None) -> Scan:
    """
    Return ``scan`` with the echoes of masked objects removed (set to ``inf``).

    An echo within ``mask_m`` of one of the ``segments`` (the line through a held object's
    grasp points) is the object, not an obstacle the reflex should push away from; for a point
    segment (a == b: the grasp point approached) within ``point_mask_m`` (default ``mask_m``).
    """
    if mask_m <= 0.0 or not segments:
        return scan
    ranges = np.asarray(scan.ranges, dtype=float).copy()
    mask = scan.echo_mask()
    if not mask.any():
        return scan
    b = scan.bearings() + odom.yaw
    r = np.where(mask, ranges, 0.0) + ring_radius_m
    points = np.column_stack([odom.x + r * np.cos(b), odom.y + r * np.sin(b)])
    drop = np.zeros(len(ranges), dtype=bool)
    for a, b in segments:
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        radius = mask_m if point_mask_m is None or np.any(a != b) else point_mask_m
        drop |= _segment_distance(points, a, b) <= radius
    ranges[drop & mask] = math.inf
    return dataclasses.replace(scan, ranges=tuple(float(v) for v in ranges))


# --------------------------------------------------------------------------- snapshot
@dataclass(frozen=True)
class ObjectView:
    """An object as the agent knows it, with its ends in the world frame."""

    object_id: str
    pose: Tuple[float, float, float]
    carriers: int
    grasp_points: Tuple[Tuple[float, float], ...]
    taken: Tuple[bool, ...]
    age_s: float
    distance_m: float
    nearest_free: Optional[int]


@dataclass(frozen=True)
class PerceptionSnapshot:
    """Everything the agent perceives at one instant (world frame, SI)."""

    stamp_s: float
    robot: str
    ok: bool
    stale: Tuple[str, ...]
    ages: Dict[str, Optional[float]]
    pose: Tuple[float, float, float]
    twist: Tuple[float, float, float]
    q_arm: Tuple[float, ...]
    qd_arm: Tuple[float, ...]
    ee: Optional[Tuple[float, float]]
    f_obs: Tuple[float, float]
    closest_range_m: Optional[float]
    closest_bearing_rad: Optional[float]
    sector_ranges: Tuple[Optional[float], ...]
    free_range_m: float
    objects: Tuple[ObjectView, ...]
    vfh: Tuple[float, ...] = ()
    echoes: Tuple[Tuple[float, float], ...] = ()
    #: each sensor's axis seen free, (x0, y0, x1, y1) in the world (:func:`free_rays_world`)
    free_rays: Tuple[Tuple[float, float, float, float], ...] = ()
    #: the echo damper D (:func:`echo_damping_matrix`) as (D_xx, D_xy, D_yy), N s/m: published
    #: on ``obstacle_damping`` for the impedance filter, not part of the JSON payload
    echo_damping: Tuple[float, float, float] = (0.0, 0.0, 0.0)

    def to_payload(self) -> Perception:
        """Return the ``perception`` payload (:class:`omni_mm.msgs.perception.Perception`)."""
        def num(v: Optional[float]) -> Optional[float]:
            return None if v is None or not math.isfinite(v) else float(v)

        def floats(values: Sequence[float]) -> Tuple[float, ...]:
            return tuple(float(v) for v in values)

        return Perception(
            version=1, stamp_s=float(self.stamp_s), robot=self.robot, ok=bool(self.ok),
            stale=list(self.stale), ages=Ages(**{k: num(v) for k, v in self.ages.items()}),
            pose=floats(self.pose), twist=floats(self.twist), q_arm=list(floats(self.q_arm)),
            qd_arm=list(floats(self.qd_arm)),
            ee=None if self.ee is None else floats(self.ee), f_obs=floats(self.f_obs),
            closest_range_m=num(self.closest_range_m),
            closest_bearing_rad=num(self.closest_bearing_rad),
            sectors=Sectors(count=len(self.sector_ranges),
                            ranges_m=[num(v) for v in self.sector_ranges],
                            free_range_m=float(self.free_range_m)),
            objects=[ObjectSeenPayload(
                id=o.object_id, pose=floats(o.pose), carriers=int(o.carriers),
                grasp_points=[(float(p[0]), float(p[1])) for p in o.grasp_points],
                taken=[bool(t) for t in o.taken], age_s=float(o.age_s),
                distance_m=float(o.distance_m), nearest_free=o.nearest_free)
                for o in self.objects],
            vfh=list(floats(self.vfh)),
            echoes=[(float(p[0]), float(p[1])) for p in self.echoes],
            free_rays=[floats(ray) for ray in self.free_rays])


def snapshot_from_payload(data: Perception) -> PerceptionSnapshot:
    """Rebuild a :class:`PerceptionSnapshot` from a decoded ``perception`` payload."""
    sectors = data.sectors
    ages = data.ages
    return PerceptionSnapshot(
        stamp_s=data.stamp_s, robot=data.robot, ok=data.ok, stale=tuple(data.stale),
        ages={'odom': ages.odom, 'joint_states': ages.joint_states, 'sonar': ages.sonar,
              'detections': ages.detections},
        pose=data.pose, twist=data.twist, q_arm=tuple(data.q_arm), qd_arm=tuple(data.qd_arm),
        ee=data.ee, f_obs=data.f_obs, closest_range_m=data.closest_range_m,
        closest_bearing_rad=data.closest_bearing_rad,
        sector_ranges=tuple(math.inf if v is None else v for v in sectors.ranges_m),
        free_range_m=sectors.free_range_m,
        objects=tuple(ObjectView(
            object_id=o.id, pose=o.pose, carriers=o.carriers,
            grasp_points=tuple(o.grasp_points), taken=tuple(o.taken), age_s=o.age_s,
            distance_m=o.distance_m, nearest_free=o.nearest_free)
            for o in data.objects),
        vfh=tuple(data.vfh or ()), echoes=tuple(data.echoes or ()),
        free_rays=tuple(data.free_rays or ()))


def nearest_free_end(position: Sequence[float], obj: ObjectSeen) -> Optional[int]:
    """Return the index of the free grasp point nearest to ``position``, or None."""
    best, best_d = None, math.inf
    for i, (point, taken) in enumerate(zip(obj.grasp_points, obj.taken)):
        if taken:
            continue
        d = math.hypot(point[0] - position[0], point[1] - position[1])
        if d < best_d:
            best, best_d = i, d
    return best


def perceive(store: ReactionStore, now_s: float, robot: str, law: Optional[ForceLaw],
             ee_of: Optional[Callable[[np.ndarray], Sequence[float]]] = None,
             histogram: Optional[Histogram] = None,
             ring_radius_m: float = 0.0) -> PerceptionSnapshot:
    """
    Sample the reaction store at ``now_s`` into a snapshot.

    :param store: the latest inputs
    :param now_s: sampling time, s
    :param robot: robot id
    :param law: obstacle force law in base_link (None: F_obs = 0)
    :param ee_of: end-effector position in the world of the whole-body ``q = (x, y, yaw, q...)``
    :param histogram: polar obstacle density (the VFH histogram), sector 0 at world heading 0
    :param ring_radius_m: radius of the sonar ring (ranges are measured from it), m
    """
    p = store.params
    store.forget(now_s)
    stale = store.stale(now_s)
    ages = {name: store.age(name, now_s) for name in INPUTS}
    odom: Optional[Odom] = store.latest('odom')
    joints: Optional[Joints] = store.latest('joint_states')
    scan: Optional[Scan] = store.latest('sonar')
    pose = (odom.x, odom.y, odom.yaw) if odom else (0.0, 0.0, 0.0)
    twist = (odom.vx, odom.vy, odom.wz) if odom else (0.0, 0.0, 0.0)
    q_arm = tuple(joints.position) if joints else ()
    qd_arm = tuple(joints.velocity) if joints else ()
    ee = None
    if ee_of is not None and odom is not None and joints is not None:
        ee = tuple(float(v) for v in ee_of(np.array(pose + q_arm, dtype=float))[:2])
    f_obs = (0.0, 0.0)
    echo_damping = (0.0, 0.0, 0.0)
    closest, closest_bearing = None, None
    sector_ranges = tuple([math.inf] * p.sectors)
    vfh: Tuple[float, ...] = ()
    echoes: Tuple[Tuple[float, float], ...] = ()
    free_rays: Tuple[Tuple[float, float, float, float], ...] = ()
    if odom is not None and scan is not None:
        free_rays = tuple(tuple(float(v) for v in ray)
                          for ray in free_rays_world(odom, scan, ring_radius_m))
        scan = mask_objects(odom, scan, store.masked_objects(), p.object_mask_m, ring_radius_m,
                            p.approach_mask_m or None)
        scan_fresh = 'sonar' not in stale
        if law is not None and (scan_fresh or not p.stale_force_zero):
            force = obstacle_force_world(odom, scan, law)
            damper = echo_damping_matrix(odom, scan, p.echo_damping_ns_per_m,
                                         p.echo_damping_range_m)
            if p.echo_damping_mode == 'force':
                force = force + echo_damping_force(odom, damper)
            else:
                echo_damping = (float(damper[0, 0]), float(damper[0, 1]), float(damper[1, 1]))
            f_obs = tuple(float(v) for v in force)
        sector_ranges = tuple(sector_picture(odom, scan, p.sectors, ring_radius_m))
        echoes = tuple((float(e[0]), float(e[1]))
                       for e in echoes_world(odom, scan, ring_radius_m))
        if histogram is not None:
            ranges = np.where(scan.echo_mask(), np.asarray(scan.ranges, dtype=float), np.inf)
            vfh = tuple(float(v) for v in histogram(ranges, scan.bearings(), odom.yaw))
        mask = scan.echo_mask()
        if mask.any():
            r = np.where(mask, np.asarray(scan.ranges, dtype=float), np.inf)
            k = int(np.argmin(r))
            closest = float(r[k])
            closest_bearing = wrap(float(scan.bearings()[k]) + odom.yaw)
    objects = []
    for obj in sorted(store.objects.values(), key=lambda o: o.object_id):
        d = math.hypot(obj.pose[0] - pose[0], obj.pose[1] - pose[1])
        objects.append(ObjectView(
            object_id=obj.object_id, pose=obj.pose, carriers=obj.carriers,
            grasp_points=obj.grasp_points, taken=obj.taken,
            age_s=max(0.0, now_s - obj.stamp_s), distance_m=d,
            nearest_free=nearest_free_end(pose[:2], obj)))
    ok = odom is not None and joints is not None and not ({'odom', 'joint_states'} & set(stale))
    return PerceptionSnapshot(
        stamp_s=now_s, robot=robot, ok=ok, stale=tuple(stale), ages=ages, pose=pose,
        twist=twist, q_arm=q_arm, qd_arm=qd_arm, ee=ee, f_obs=f_obs, echo_damping=echo_damping,
        closest_range_m=closest,
        closest_bearing_rad=closest_bearing, sector_ranges=sector_ranges,
        free_range_m=p.free_range_m, objects=tuple(objects), vfh=vfh,
        echoes=echoes, free_rays=free_rays)
