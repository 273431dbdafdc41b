# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The ``perception`` payload: one sampling instant of an agent's perception module.

Written by :meth:`omni_mm.agent.perception.PerceptionSnapshot.to_payload`, read back by
:func:`omni_mm.agent.perception.snapshot_from_payload` (action_selection) and as a mapping by
negotiation. World frame ``map``, SI units.
"""

from typing import Annotated, List, Literal, Optional, Tuple, Union

import msgspec

from omni_mm.msgs.base import (Float, Index, NonNeg, Part, Payload, Pose, register, UNSET,
                               UnsetType, Version, XY)

Age = Optional[NonNeg]
ObjectId = Annotated[str, msgspec.Meta(min_length=1, max_length=256)]
Source = Literal['odom', 'joint_states', 'sonar', 'detections']


class Ages(Part):
    """Age of the latest input of each source, s (None: never received)."""

    odom: Age
    joint_states: Age
    sonar: Age
    detections: Age


class Sectors(Part):
    """Closest echo per world sector k, bearings [-pi + k w, -pi + (k+1) w)."""

    count: Annotated[int, msgspec.Meta(ge=1, le=1 << 16)]
    ranges_m: List[Optional[NonNeg]]
    free_range_m: NonNeg


class ObjectSeen(Part):
    """An object in the perception's memory."""

    id: ObjectId  # noqa: A003 (the wire name)
    pose: Pose
    carriers: Annotated[int, msgspec.Meta(ge=1, le=1 << 16)]
    grasp_points: List[XY]
    taken: List[bool]
    age_s: NonNeg
    distance_m: NonNeg
    nearest_free: Optional[Index]


class Perception(Payload):
    """One sampling instant of an agent's perception module (world frame map, SI units)."""

    version: Version
    stamp_s: Float
    robot: Annotated[str, msgspec.Meta(min_length=1, max_length=64)]
    ok: Annotated[bool, msgspec.Meta(description='odom and joint states present and fresh')]
    stale: List[Source]
    ages: Ages
    pose: Annotated[Pose, msgspec.Meta(description='platform x, y (m), yaw (rad) in map')]
    twist: Annotated[Pose, msgspec.Meta(
        description='platform vx, vy (m/s), wz (rad/s) in base_link')]
    q_arm: List[Float]
    qd_arm: List[Float]
    ee: Annotated[Optional[XY], msgspec.Meta(description='end effector position in map, m')]
    f_obs: Annotated[XY, msgspec.Meta(description='obstacle force in map, N')]
    closest_range_m: Optional[NonNeg]
    closest_bearing_rad: Annotated[Optional[Float], msgspec.Meta(description='world bearing')]
    sectors: Sectors
    objects: List[ObjectSeen]
    vfh: Annotated[Union[List[NonNeg], UnsetType], msgspec.Meta(
        description='VFH polar obstacle density, sector k centred on world heading '
                    'k*2pi/n; empty when not computed')] = UNSET
    echoes: Annotated[Union[List[XY], UnsetType], msgspec.Meta(
        description='sonar echo points in map, m')] = UNSET
    free_rays: Annotated[Union[List[Tuple[Float, Float, Float, Float]], UnsetType],
                         msgspec.Meta(description=(
                             "each sonar's axis seen free, [x0, y0, x1, y1] in map, m: from "
                             'the sensor to its echo (or to range_max without one)'))] = UNSET


register('perception', Perception)
