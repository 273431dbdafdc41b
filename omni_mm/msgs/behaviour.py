# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The behaviour layer's payloads: ``reference`` and ``behaviour_state``.

``reference`` is what action_selection sends impedance_control (written by
:meth:`omni_mm.agent.behaviour.ReferenceOut.to_payload`, read by
:func:`omni_mm.agent.reference.reference_from_payload`); ``behaviour_state`` is the behaviour
layer's state for the team layer, the watchdog and the operator.
"""

from typing import Annotated, List, Literal, Optional, Union

import msgspec

from omni_mm.msgs.base import (Count, Float, Index, Name, Payload, register, Text, Unit,
                               UNSET, UnsetType, Version, XY)

Mode = Literal['idle', 'kinematic', 'dynamic', 'comply']
STATES = ('idle', 'wait_data', 'fix_target', 'search', 'avoid', 'approach', 'at_end', 'grasp',
          'carry', 'comply', 'release', 'done', 'stopped')
State = Literal[STATES]


class Reference(Payload):
    """The reference action_selection sends to impedance_control (world frame map, SI)."""

    version: Version
    stamp_s: Float
    mode: Annotated[Mode, msgspec.Meta(
        description='idle: zero commands; comply: follow the wrist force')]
    x_d: Annotated[XY, msgspec.Meta(description='end effector desired position, m')]
    xd_d: Annotated[XY, msgspec.Meta(description='end effector desired velocity, m/s')]
    xdd_d: Annotated[XY, msgspec.Meta(description='end effector desired acceleration, m/s^2')]
    theta_d: Annotated[Optional[Float], msgspec.Meta(
        description='platform desired yaw, rad')] = None
    base_offset: Annotated[Optional[XY], msgspec.Meta(
        description='desired platform position minus end effector position, m')] = None
    base_target: Annotated[Optional[XY], msgspec.Meta(
        description='where the behaviour wants the platform (for the operator)')] = None
    obstacle_gain: Annotated[Unit, msgspec.Meta(description=(
        'scale of the obstacle force that bends the end-effector reference (0 while the end '
        'effector goes onto a grasp point)'))] = 1.0
    behaviour: Union[Name, UnsetType] = UNSET


class BehaviourState(Payload):
    """The behaviour layer's state, for the team layer, the watchdog and the operator."""

    version: Version
    stamp_s: Float
    robot: Annotated[str, msgspec.Meta(min_length=1, max_length=64)]
    state: State
    since_s: Annotated[Float, msgspec.Meta(description='when the state was entered')]
    mode: Mode
    target: Annotated[Optional[XY], msgspec.Meta(
        description='current platform or end-effector target in map, m')]
    object_id: Optional[Name]
    grasp_index: Optional[Index]
    grasped: bool
    at_target: bool
    progress_ok: Annotated[bool, msgspec.Meta(description='false while blocked (no progress)')]
    reason: Annotated[Text, msgspec.Meta(description='why the last transition happened')]
    avoid_level: Annotated[Union[Annotated[int, msgspec.Meta(ge=0, le=16)], UnsetType],
                           msgspec.Meta(description=('0 reflex only, 1 repositioning, 2 going '
                                                     'around, 3 safe point'))] = UNSET
    waypoint: Union[Optional[Count], UnsetType] = UNSET
    objects_found: Union[List[Name], UnsetType] = UNSET
    aim: Annotated[Union[Optional[XY], UnsetType], msgspec.Meta(description=(
        'the point the platform reference heads for this tick, map, m; null when the end '
        'effector is tracked instead (or nothing is)'))] = UNSET


register('reference', Reference)
register('behaviour_state', BehaviourState)
