# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Complying: the follower of a transport moves with the force its wrist feels.

The transitions are the transport's (:func:`omni_mm.agent.behaviour.carry.transport`): a role
switch to leader, the release, an object lost.
"""

import numpy as np
from omni_mm.agent.behaviour.interface import ReferenceOut
from omni_mm.agent.behaviour.state import State, Tick


class ComplyState(State):
    """The follower: an anchored reference that the controller's admittance moves."""

    name = 'comply'

    def reference(self, t: float, tick: Tick) -> ReferenceOut:
        """Return the comply reference, its heading turning with the object (formation)."""
        m = self.m
        percept = tick.percept
        ee = np.array(percept.ee)
        # a fixed anchor (the end effector when complying started) that the controller's
        # admittance moves with the wrist force; the platform keeps its place relative to
        # the object (formation: heading turns with the object's yaw)
        if m.ref_xy is None:
            m.ref_xy = ee.copy()
        m.theta_d = self.bm._formation_theta(percept)
        return ReferenceOut(mode='comply', x_d=(float(m.ref_xy[0]), float(m.ref_xy[1])),
                            theta_d=self.bm._theta(percept),
                            base_offset=self.bm._base_offset(percept))
