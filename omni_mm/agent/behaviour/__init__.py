# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The behaviour layer of one robot: an explicit state machine (the thesis' *action* module).

=================  ==========================================================================
module             what it holds
=================  ==========================================================================
``machine``        :class:`BehaviourMachine`: the transition table, the tick, the task
``state``          the state protocol (enter, step, reference), the tick's inputs
``search``         ``search`` (the coverage lanes) and ``fix_target``
``avoid``          ``avoid`` (reposition, go around, safe point) and the stall detection
``approach``       ``approach`` (standoff, the way round the object on the floor)
``grasp``          ``at_end``, ``grasp``, ``release``
``carry``          ``carry``: the leader (lead-out, swing, hold, straddle pull-out)
``comply``         ``comply``: the follower
``docking``        the leader's place at the goal, the docking centre, the push guard
``tracking``       the moving reference, heading, planned way
``sharing``        the carriers' shared echoes
``keep_off``       the zones around the other teams
``geometry``       plane geometry helpers
``params``         :class:`ActionSelectionParams` and its groups (:class:`SearchParams` ...)
``interface``      :class:`Assignment`, :class:`ReferenceOut`, :class:`Decision`
``memory``         the machine's mutable memory
=================  ==========================================================================
"""

from omni_mm.agent.behaviour.docking import DOCK_BAND_DEG, HEADINGS
from omni_mm.agent.behaviour.interface import Assignment, Decision, PeerSighting, ReferenceOut
from omni_mm.agent.behaviour.machine import BehaviourMachine, TRANSITIONS
from omni_mm.agent.behaviour.params import (
    ActionSelectionParams, ApproachParams, AvoidParams, CarryParams, DockParams, GraspParams,
    KeepOffParams, LeadOutParams, MapParams, MotionParams, SearchParams)
from omni_mm.agent.behaviour.state import MOVING, STATES

__all__ = ['ActionSelectionParams', 'ApproachParams', 'Assignment', 'AvoidParams',
           'BehaviourMachine', 'CarryParams', 'Decision', 'DOCK_BAND_DEG', 'DockParams',
           'GraspParams', 'HEADINGS', 'KeepOffParams', 'LeadOutParams', 'MapParams',
           'MotionParams', 'MOVING', 'PeerSighting', 'ReferenceOut', 'SearchParams', 'STATES',
           'TRANSITIONS']
