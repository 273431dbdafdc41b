# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The parameters of the team negotiation protocol (``config/negotiation.yaml``).

Read by :class:`omni_mm.agent.negotiation.Negotiation` and its node; pure Python.
"""

from dataclasses import dataclass
from typing import Optional, Tuple

from omni_mm.agent import team_messages as tm
from omni_mm.agent.negotiation_types import XY
from omni_mm.params import ConfigError, param, validate


@dataclass(frozen=True)
class NegotiationParams:
    """Parameters of the negotiation protocol (``config/negotiation.yaml``)."""

    robot_id: str = param('', 'id of this robot (sender of its team messages); empty = the '
                          'node namespace')
    goal_xy: Tuple[float, ...] = param((0.0, 0.0), 'delivery goal in map (used when goal_set)',
                                       unit='m', length=2)
    goal_set: bool = param(False, 'whether goal_xy is known to this robot')
    tick_period_s: float = param(0.05, 'period of the protocol time-outs (node timer)',
                                 unit='s', low=0.001, high=10.0)
    heartbeat_period_s: float = param(0.08, 'period of team heartbeats (partner watchdogs '
                                      'expect one within their partner_timeout_s)',
                                      unit='s', low=0.01, high=10.0)
    peer_timeout_s: float = param(1.0, 'a robot silent this long is considered gone', unit='s',
                                  low=0.05, high=60.0)
    watchdog_timeout_s: float = param(
        0.25, "dead man's switch: no e_stop from this robot's watchdog (renewed at every check) "
        'for this long, once heard, is a fault of this robot, told to the team (0 = off)',
        unit='s', low=0.0, high=60.0)
    bid_window_s: float = param(0.5, 'time bidders have to answer a call for proposals',
                                unit='s', low=0.01, high=60.0)
    cfp_retry_s: float = param(1.0, 'wait before a new round when too few robots bid', unit='s',
                               low=0.01, high=600.0)
    cfp_max_rounds: int = param(5, 'rounds before an auction is abandoned', low=1, high=1000)
    abandon_cooldown_s: float = param(5.0, 'no new auction for an abandoned object this long',
                                      unit='s', low=0.0, high=3600.0)
    award_timeout_s: float = param(0.4, 'wait for an accept before resending the award',
                                   unit='s', low=0.01, high=60.0)
    award_retries: int = param(3, 'award resends before the robot is excluded', low=0,
                               high=100)
    bid_hold_s: float = param(2.0, 'a bidder waits this long past the deadline for an answer',
                              unit='s', low=0.01, high=600.0)
    claim_timeout_s: float = param(2.0, 'an object others handle is left alone this long after '
                                   'the last message about it', unit='s', low=0.01, high=600.0)
    ready_repeat_s: float = param(0.5, 'period of repeated ready, done and role_switch messages',
                                  unit='s', low=0.01, high=60.0)
    repeats: int = param(3, 'copies sent of start_transport, done and role_switch', low=1,
                         high=100)
    blocked_switch_s: float = param(2.0, 'a leader blocked this long hands over the lead',
                                    unit='s', low=0.0, high=600.0)
    switch_hold_s: float = param(10.0, 'after a role switch, the new leader keeps the lead at '
                                 'least this long (time to go around what blocked the team)',
                                 unit='s', low=0.0, high=600.0)
    release_s: float = param(1.0, 'minimal time in phase release', unit='s', low=0.0,
                             high=600.0)
    release_timeout_s: float = param(5.0, 'phase release ends after this even if still grasped',
                                     unit='s', low=0.0, high=600.0)
    max_message_age_s: float = param(5.0, 'messages with an older stamp are dropped as late',
                                     unit='s', low=0.01, high=3600.0)
    dedup_window: int = param(256, 'sequence numbers remembered per sender', low=1,
                              high=100000)
    cost_detour_factor: float = param(1.0, 'path length estimate = factor x straight distance',
                                      low=1.0, high=10.0)
    default_carriers: int = param(2, 'carriers assumed when a sighting does not say', low=1,
                                  high=16)
    goal_tolerance_m: float = param(0.5, 'an object whose centre is this close to the goal is '
                                    'delivered', unit='m', low=0.01, high=100.0)

    def __post_init__(self) -> None:
        """Validate every field."""
        validate(self)
        if self.robot_id == tm.BROADCAST or '/' in self.robot_id:
            raise ConfigError(f'robot_id: {self.robot_id!r} is not a valid robot id')

    @property
    def goal(self) -> Optional[XY]:
        """Return the goal, or ``None`` when this robot does not know it."""
        return (float(self.goal_xy[0]), float(self.goal_xy[1])) if self.goal_set else None
