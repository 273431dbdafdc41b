# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The state protocol of the behaviour machine, and what one tick hands the states.

A state is an object of the machine (one per state name) with three parts, called by
:meth:`~omni_mm.agent.behaviour.machine.BehaviourMachine.step`:

- :meth:`State.enter` when the machine goes into it;
- :meth:`State.step` once a tick after the transitions: its motion bookkeeping (the search's
  waypoints, the stall detection that starts an avoidance, the avoidance levels);
- :meth:`State.reference` the end-effector reference for the impedance controller.

Its transitions are functions in its module, listed in the machine's transition table
(:data:`~omni_mm.agent.behaviour.machine.TRANSITIONS`). A state reads and writes the
machine's memory (``self.m``) and parameters (``self.params``).
"""

from dataclasses import dataclass
from typing import Any, Dict, Optional, TYPE_CHECKING

import numpy as np
from omni_mm.agent.behaviour.interface import Assignment, ReferenceOut
from omni_mm.agent.behaviour.memory import Memory
from omni_mm.agent.behaviour.params import ActionSelectionParams
from omni_mm.agent.perception import PerceptionSnapshot

if TYPE_CHECKING:   # pragma: no cover
    from omni_mm.agent.behaviour.machine import BehaviourMachine

STATES = ('idle', 'wait_data', 'fix_target', 'search', 'avoid', 'approach', 'at_end', 'grasp',
          'carry', 'comply', 'release', 'done', 'stopped')
MOVING = ('fix_target', 'search', 'approach', 'carry')
PLANNED = ('fix_target', 'search')   # moving states that follow a kept path (map.plan_paths)
AVOID_LEVELS = {'reflex': 0, 'reposition': 1, 'around': 2, 'safe_point': 3}


@dataclass
class Tick:
    """One tick's inputs, and the requests for the node its transitions make."""

    percept: PerceptionSnapshot
    assignment: Optional[Assignment]
    team: bool                     # a team assignment in force (not idle, not done)
    pos: np.ndarray                # the platform position (world, m)
    grasp_request: Optional[bool] = None
    announce: Optional[Dict[str, Any]] = None


class State:
    """One state of the machine: enter, step, reference (default: hold still)."""

    name = ''

    def __init__(self, machine: 'BehaviourMachine') -> None:
        """Belong to ``machine``."""
        self.bm = machine

    @property
    def m(self) -> Memory:
        """Return the machine's memory."""
        return self.bm.m

    @property
    def params(self) -> ActionSelectionParams:
        """Return the machine's parameters."""
        return self.bm.params

    def enter(self, t: float, prev: str) -> None:
        """Go into this state at ``t`` from ``prev`` (the machine has reset its memory)."""

    def step(self, t: float, tick: Tick) -> None:
        """Advance this state's motion bookkeeping (after the transitions)."""

    def base_target(self, percept: PerceptionSnapshot,
                    assignment: Optional[Assignment]) -> Optional[np.ndarray]:
        """Return where the platform should go in this state (None: nowhere)."""
        return None

    def reference(self, t: float, tick: Tick) -> ReferenceOut:
        """Return the reference: hold where the reference was (or the end effector)."""
        return self.bm._hold_at(tick.percept)
