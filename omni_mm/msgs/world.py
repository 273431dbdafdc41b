# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The simulator's payloads: ``world_state`` (ground truth) and ``detections`` (per robot).

Written by :meth:`omni_mm.world.world.World.world_state` and ``World.detections`` (plain
mappings, converted to these types by :func:`omni_mm.msgs.encode`), read by the agents'
perception (detections), the mission monitor and runner (world_state). Frame ``map``, SI
units; counters are cumulative since the last reset. See docs/simulator.md.
"""

from typing import Annotated, List, Literal, Optional, Union

import msgspec

from omni_mm.msgs.base import (Auth, Count, Float, Index, Name, NonNeg, Part, Payload, Pose,
                               Positive, register, UNSET, UnsetType, Version, XY)

Names = List[Name]


class Grasping(Part):
    """What a robot holds: the object and the grasp point's index."""

    object: Name  # noqa: A003 (the wire name)
    point: Index


class RobotState(Part):
    """One robot's ground truth."""

    id: Name  # noqa: A003 (the wire name)
    pose: Annotated[Pose, msgspec.Meta(description='x, y, yaw of base_link in map')]
    twist: Annotated[Pose, msgspec.Meta(description='vx, vy, wz in base_link')]
    q_arm: List[Float]
    qd_arm: List[Float]
    ee: XY
    mode: Literal['kinematic', 'effort']
    wrist_force: Annotated[XY, msgspec.Meta(
        description='force of the carried object on the end effector, N, map')]
    collisions: Count
    touching: Names
    min_clearance_m: Optional[Float]
    distance_m: NonNeg
    grasping: Optional[Grasping]
    grasps_lost: Count
    estop: bool
    commands_rejected: Count
    last_rejection: Annotated[str, msgspec.Meta(max_length=4096)]
    command_timeouts: Count
    timed_out: bool
    lockstep_timeouts: Count


class ObjectState(Part):
    """One object's ground truth."""

    id: Name  # noqa: A003 (the wire name)
    pose: Pose
    length_m: Float
    mass_kg: Float
    carriers: Annotated[int, msgspec.Meta(ge=1, le=1 << 16, description='carriers needed')]
    lifted: bool
    delivered: bool
    delivery_time_s: Optional[Float]
    internal_force_n: NonNeg
    grasp_points: List[XY]
    holders: List[Optional[Name]]
    carried_by: Names
    collisions: Annotated[Union[Count, UnsetType], msgspec.Meta(
        description='touches of obstacles and walls while lifted')] = UNSET
    touching: Annotated[Union[Names, UnsetType], msgspec.Meta(
        description='what the lifted object touches now')] = UNSET


class Obstacle(Part):
    """A static obstacle: a circle (radius) or a box (size, yaw)."""

    id: Name  # noqa: A003 (the wire name)
    kind: Literal['circle', 'box']
    center: XY
    radius: Union[Float, UnsetType] = UNSET
    size: Union[XY, UnsetType] = UNSET
    yaw: Union[Float, UnsetType] = UNSET


class Goal(Part):
    """Where the objects are delivered."""

    position: XY
    tolerance_m: Float


class Sonar(Part):
    """The sonar ring's model."""

    count: Annotated[int, msgspec.Meta(ge=0, le=1 << 16)]
    fov_rad: Float
    min_range_m: Float
    max_range_m: Float
    noise_std_m: Float
    mount_radius_m: Float


class Detector(Part):
    """The on-board object detector's model."""

    range_m: Float
    fov_rad: Float


class WorldState(Payload):
    """Ground truth of the simulated world (topic /sim/world_state)."""

    version: Version
    scenario: Name
    stamp_s: NonNeg
    step: Count
    time_limit_s: Float
    paused: bool
    goal: Goal
    robots: List[RobotState]
    objects: List[ObjectState]
    all_delivered: bool
    obstacles: List[Obstacle]
    events_fired: Names
    sonar: Sonar
    detector: Detector
    #: signature of the simulator (:mod:`omni_mm.agent.team_auth`), absent without a team key
    auth: Union[Auth, UnsetType] = UNSET


class Detected(Part):
    """One object a robot's detector sees; ``taken[k]``/``mine[k]``: grasp point k is held."""

    id: Name  # noqa: A003 (the wire name)
    pose: Pose
    length_m: Positive
    carriers: Annotated[int, msgspec.Meta(ge=1, le=1 << 16)]
    lifted: bool
    grasp_points: Annotated[List[XY], msgspec.Meta(min_length=1)]
    taken: List[bool]
    mine: List[bool]


class Detections(Payload):
    """Objects one robot's on-board detector sees (simulator -> agent, topic detections)."""

    version: Version
    stamp_s: NonNeg
    robot: Name
    frame_id: Name
    objects: List[Detected]


register('world_state', WorldState)
register('detections', Detections)
