# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The behaviour layer (the thesis' *action* module) as an explicit state machine.

States (``behaviour_state.state``)::

    wait_data --ok--> fix_target (a goal is fixed) | search (no goal)
    search --object with a free end seen--> approach
    approach --end effector at the end--> at_end (announce) --assignment grasp--> grasp
    grasp --grasped, transport, leader--> carry   --object at goal--> release
    grasp --grasped, transport, follower--> comply --phase release--> release
    release --released--> search (resume)       fix_target --at goal--> done
    any moving state --no progress--> avoid (reposition -> around -> safe point) --> back
    any --perception not ok--> wait_data

The machine chooses the control mode and produces the end-effector reference that the
impedance controller tracks (the controller's impedance bends it around obstacles: that is the
*reflex*). :meth:`BehaviourMachine.step` is called at a fixed period with the latest perception
snapshot and assignment; it returns a :class:`Decision` (reference, state, requests for the node:
grasp service calls and team announcements).

Obstacle avoidance beyond the reflex, used when progress toward the target stalls over
``progress_window_s`` (e.g. a local minimum in front of a wall, a U-shaped trap):

1. *repositioning*: back away from the closest echo by ``reposition_m``;
2. *going around*: follow the obstacle boundary on one side at ``follow_range_m`` until the way
   to the target is free and the target is closer than where the robot got stuck (tangent-bug
   leave condition);
3. *safe point*: when going around also stalls or times out, head to a remembered position of
   the robot's own track where the clearance was large and which is far from where it got
   stuck, then try again with the other boundary-following side.

Pure Python + numpy: time is an argument, no ROS import, no logging.
"""

from collections import deque
from dataclasses import dataclass, field, replace
import math
from typing import Any, Callable, Deque, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from omni_mm import msgs
from omni_mm.agent.local_map import closest_on_segment, EchoMap, lookahead, PathKeeper
from omni_mm.agent.perception import ObjectView, PerceptionSnapshot, sector_of, wrap
from omni_mm.agent.search import coverage_waypoints, robot_seed, shrink
from omni_mm.agent.team_messages import MAX_WAY_POINTS
from omni_mm.params import ConfigError, param, validate

STATES = ('idle', 'wait_data', 'fix_target', 'search', 'avoid', 'approach', 'at_end', 'grasp',
          'carry', 'comply', 'release', 'done', 'stopped')
MOVING = ('fix_target', 'search', 'approach', 'carry')
#: states in which a carrier shares its echoes with its partners and takes theirs
SHARING = ('carry', 'comply')
#: cells of echoes kept for one shared_echoes message (the schema's maxItems)
MAX_SHARED_ECHOES = 400
PLANNED = ('fix_target', 'search')   # moving states that follow a kept path (plan_paths)
AVOID_LEVELS = {'reflex': 0, 'reposition': 1, 'around': 2, 'safe_point': 3}
SHARED_WAY_STEP_M = 0.25   # a shared way's points are at least this far apart, m
SHARED_WAY_COS = 0.5   # a way handed over is led while it runs within 60 deg of the team's axis


@dataclass(frozen=True)
class ActionSelectionParams:
    """Parameters of the action_selection node (``config/action_selection.yaml``)."""

    period_s: float = param(0.05, 'behaviour tick period', unit='s', low=0.005, high=1.0)
    robot_id: str = param('', 'robot id (empty: the node namespace without the slash)')
    seed: int = param(1, 'seed of the search pattern (combined with the robot id: robots of '
                      'one mission search differently)', low=0)
    goal_xy: Tuple[float, ...] = param((), 'fixed target of the platform in map (empty: '
                                       'search for objects)', unit='m', dynamic=True)
    delivery_goal_xy: Tuple[float, ...] = param((), 'where a lone carrier delivers an object '
                                                '(empty: no lone carrying)', unit='m',
                                                dynamic=True)
    search_area_m: Tuple[float, ...] = param((0.0, 0.0, 10.0, 10.0), 'xmin, ymin, xmax, ymax '
                                             'of the region to search', unit='m', length=4)
    search_margin_m: float = param(1.0, 'distance kept from the border of the search area',
                                   unit='m', low=0.0)
    lane_spacing_m: float = param(3.0, 'distance between search lanes', unit='m', low=0.1,
                                  dynamic=True)
    waypoint_tolerance_m: float = param(0.5, 'a search waypoint is reached within this',
                                        unit='m', low=0.01, dynamic=True)
    waypoint_timeout_s: float = param(60.0, 'a search waypoint not reached by then is skipped',
                                      unit='s', low=1.0, dynamic=True)
    waypoint_taken_m: float = param(0.5, 'a search waypoint with a sonar echo this close to it '
                                    '(another robot stands there, or an obstacle) is skipped '
                                    '(0: never)', unit='m', low=0.0, dynamic=True)
    keep_off_m: float = param(1.6, 'radius of the zone kept off around an object others hold '
                              '(about the segment through its grasp points: the carriers '
                              'stand within it), planned around and its search waypoints '
                              'skipped (0: off)', unit='m', low=0.0, high=5.0, dynamic=True)
    keep_off_age_s: float = param(2.0, 'an object held by others and seen this long ago or '
                                  'less is kept off (it moves while carried); the same for a '
                                  'heartbeat position of another robot', unit='s',
                                  low=0.0, low_open=True, dynamic=True)
    keep_off_ahead_m: float = param(3.0, 'a robot without a task also keeps off this much of '
                                    'the way from a carrying team (its heartbeat positions) '
                                    'toward the delivery goal (0: only the team itself)',
                                    unit='m', low=0.0, high=20.0, dynamic=True)
    cruise_speed_mps: float = param(0.4, 'reference speed while searching or going to a '
                                    'target', unit='m/s', low=0.0, low_open=True, high=3.0,
                                    dynamic=True)
    approach_speed_mps: float = param(0.2, 'reference speed near an object end', unit='m/s',
                                      low=0.0, low_open=True, high=3.0, dynamic=True)
    carry_speed_mps: float = param(0.15, 'reference speed while carrying', unit='m/s',
                                   low=0.0, low_open=True, high=3.0, dynamic=True)
    slow_down_m: float = param(1.0, 'the reference slows down linearly within this of the '
                               'target', unit='m', low=0.0, low_open=True, dynamic=True)
    lead_max_m: float = param(0.4, 'largest distance of the reference ahead of the end '
                              'effector', unit='m', low=0.01, dynamic=True)
    goal_tolerance_m: float = param(0.25, 'the platform is at its fixed target within this',
                                    unit='m', low=0.01, dynamic=True)
    grasp_tolerance_m: float = param(0.08, 'the end effector is at an object end within this',
                                     unit='m', low=0.001, dynamic=True)
    grasp_close_m: float = param(0.03, 'the gripper closes when the end effector is this close '
                                 'to its point (or grasp_retry_s after the grasp phase began)',
                                 unit='m', low=0.0, dynamic=True)
    approach_radius_m: float = param(1.5, 'below this distance to the end, approach slowly',
                                     unit='m', low=0.0, dynamic=True)
    standoff_m: float = param(0.0, 'platform distance from the end it grasps, along the '
                              'object axis (0: the arm reach at start)', unit='m', low=0.0,
                              dynamic=True)
    face_motion: bool = param(True, 'turn the platform (arm ahead) toward the motion',
                              dynamic=True)
    control_mode: str = param('kinematic', 'control mode while moving',
                              choices=('kinematic', 'dynamic'), dynamic=True)
    progress_window_s: float = param(4.0, 'no progress over this window means blocked',
                                     unit='s', low=0.1, dynamic=True)
    min_progress_m: float = param(0.15, 'progress needed over the window', unit='m',
                                  low=0.0, dynamic=True)
    reposition_range_m: float = param(0.35, 'back away first when an echo is closer',
                                      unit='m', low=0.0, dynamic=True)
    reposition_m: float = param(0.4, 'distance to back away', unit='m', low=0.0, dynamic=True)
    reposition_timeout_s: float = param(4.0, 'longest repositioning', unit='s', low=0.1,
                                        dynamic=True)
    follow_range_m: float = param(0.6, 'sonar range kept while going around an obstacle',
                                  unit='m', low=0.05, dynamic=True)
    follow_gain: float = param(1.5, 'correction toward the follow range, per metre of error',
                               unit='1/m', low=0.0, dynamic=True)
    around_timeout_s: float = param(60.0, 'longest boundary following before a safe point',
                                    unit='s', low=1.0, dynamic=True)
    leave_margin_m: float = param(0.3, 'leave the boundary when this much closer to the target '
                                  'than where stuck', unit='m', low=0.0, dynamic=True)
    safe_clearance_m: float = param(1.2, 'a track point is safe when its closest echo was '
                                    'farther', unit='m', low=0.0, dynamic=True)
    safe_point_min_m: float = param(1.5, 'a safe point is at least this far from where stuck',
                                    unit='m', low=0.0, dynamic=True)
    safe_point_timeout_s: float = param(30.0, 'longest trip to a safe point', unit='s',
                                        low=1.0, dynamic=True)
    history_s: float = param(120.0, 'how long the own track is remembered', unit='s',
                             low=1.0)
    history_spacing_m: float = param(0.3, 'spacing of the remembered track points', unit='m',
                                     low=0.01)
    map_resolution_m: float = param(0.2, 'cell size of the echo memory used to go around',
                                    unit='m', low=0.01)
    map_inflate_m: float = param(0.55, 'planned paths keep this far from remembered echoes',
                                 unit='m', low=0.0)
    map_memory_s: float = param(300.0, 'echoes are remembered this long', unit='s', low=0.0)
    map_forget_keep_m: float = param(0.3, 'a remembered echo is forgotten where a sonar axis '
                                     'has since been seen free, except this close to the '
                                     "reading's end (negative: never forgotten by sight)",
                                     unit='m')
    share_echoes_s: float = param(1.0, 'while carrying, the echoes this robot saw itself go to '
                                  'its partners (/team/echoes) this often, and theirs are kept '
                                  'for the straddle check (with share_echoes_plan, in the '
                                  'echo memory the team plans over too); 0: neither',
                                  unit='s', low=0.0, dynamic=True)
    share_echoes_plan: bool = param(False, "the partners' echoes go into the echo memory that "
                                    'paths are planned over (one picture for the team; off by '
                                    'default, see docs/team.md: leader_blocked delivered no '
                                    'more often with it); false: they are kept apart, for the '
                                    'straddle check only', dynamic=True)
    partner_echo_memory_s: float = param(10.0, "the partners' echoes kept apart (not "
                                         'share_echoes_plan) are remembered this long',
                                         unit='s', low=0.0, low_open=True, dynamic=True)
    map_clearance_m: float = param(0.6, 'beyond the inflation, planned paths pay more the '
                                   'closer they pass to echoes, up to this far', unit='m',
                                   low=0.0)
    map_clearance_cost: float = param(4.0, 'extra cost factor of a cell at the inflation edge '
                                      '(ramps down to 0 at map_clearance_m beyond it)',
                                      low=0.0)
    path_switch_ratio: float = param(0.75, 'a new plan replaces the kept path only when it '
                                     'costs less than this times the kept remaining cost',
                                     low=0.0, high=1.0, dynamic=True)
    plan_paths: bool = param(True, 'fix_target and search follow a planned path around the '
                             'remembered echoes (false: head straight, the reflex bends)',
                             dynamic=True)
    slow_range_m: float = param(0.8, 'the reference slows down when an echo is closer than '
                                'this (a gap narrower than the reflex influence)', unit='m',
                                low=0.0, dynamic=True)
    min_speed_ratio: float = param(0.4, 'slowest reference speed near echoes, as a fraction',
                                   low=0.0, low_open=True, high=1.0, dynamic=True)
    replan_period_s: float = param(1.0, 'period of the path planning while going around',
                                   unit='s', low=0.01, dynamic=True)
    path_lookahead_m: float = param(0.8, 'the platform heads to the path point this far ahead',
                                    unit='m', low=0.05, dynamic=True)
    max_avoid_cycles: int = param(3, 'avoidance cycles before a search waypoint is skipped',
                                  low=1, dynamic=True)
    announce: str = param('at_end', 'when to announce an object on the team topic',
                          choices=('found', 'at_end', 'off'), dynamic=True)
    grasp_retry_s: float = param(1.0, 'time between grasp service attempts', unit='s',
                                 low=0.01, dynamic=True)
    standoff_reached_m: float = param(0.3, 'the platform is at its standoff (or a way point '
                                      'around the object) within this; then the end '
                                      'effector goes to the end', unit='m', low=0.01,
                                      dynamic=True)
    approach_clearance_m: float = param(0.7, 'the platform passes at least this far from '
                                        'the object lying on the floor (its centre to the '
                                        'object axis)', unit='m', low=0.0, dynamic=True)
    release_back_m: float = param(0.5, 'after releasing, the platform steps back this far from '
                                  'the object while the team releases', unit='m', low=0.0,
                                  dynamic=True)
    release_back_s: float = param(4.0, 'longest step back after a release', unit='s', low=0.0,
                                  dynamic=True)
    carry_mask_m: float = param(1.1, "while carrying, echoes this close to a partner's grasp "
                                'point are the partner, not an obstacle of the planned path',
                                unit='m', low=0.0, dynamic=True)
    carry_offset_step_m: float = param(0.4, "the leader's platform target (goal + its place "
                                       'relative to the object) is renewed when that place '
                                       'moved this much', unit='m', low=0.0, dynamic=True)
    carry_plan: bool = param(True, 'the carrying leader follows a planned path around the '
                             'remembered echoes to the goal (false: straight)', dynamic=True)
    carry_back_cos: float = param(0.7, 'a carrying leader whose way points back along the '
                                  "object (cosine to the partners' side above this) holds and "
                                  'reports blocked: it does not push its partners, the lead '
                                  'changes hands (above 1: never)', low=-1.0, high=1.01,
                                  dynamic=True)
    swing_cos: float = param(0.95, 'a carrying leader whose way goes back along the object at '
                             "an angle (cosine to the partners' side above carry_back_cos, "
                             'below this) swings the team about its far end toward the '
                             'way instead of holding, where its echo memory finds the arc '
                             'free (at most carry_back_cos: never)', low=-1.0, high=1.0,
                             dynamic=True)
    swing_straight: bool = param(True, 'once the lead has changed hands in a transport, and '
                                 'the carriers plan over shared echoes (share_echoes_s above '
                                 '0 and share_echoes_plan), a '
                                 'leader whose way goes straight back through its partners '
                                 '(cosine above swing_cos) swings the team too, to the side '
                                 'whose arc is free, instead of holding', dynamic=True)
    team_keep_off_m: float = param(0.3, 'once the lead has changed hands, a carrying leader '
                                   'whose way goes back along the object at an angle and that '
                                   'finds no room to swing plans again around its own team '
                                   'before it holds: the cells this close to the object, from '
                                   'its end effector to the far carrier, are echo cells '
                                   '(inflated like any) in its plans for the rest of its lead '
                                   '(a pair of carriers; 0: never, it holds)', unit='m',
                                   low=0.0, dynamic=True)
    hand_back_after_lead_out: bool = param(True, 'the new leader hands the lead back once '
                                           'its lead-out ends (holds, reports blocked): the '
                                           'old leader, now out of what blocked it, leads on '
                                           '(off: the new leader leads on to the goal; '
                                           'docs/team.md)', dynamic=True)
    around_team_after_lead_out: bool = param(False, 'the new leader that led the team out '
                                             'plans around its team too in that lead (off: it '
                                             'holds, and the lead goes back to the old leader; '
                                             'with hand_back_after_lead_out the lead goes back '
                                             'before any plan)', dynamic=True)
    swing_check_m: float = param(1.5, 'length of the arc ahead of a swinging leader that must '
                                 'be free in its echo memory (and inside the area)', unit='m',
                                 low=0.0, low_open=True, dynamic=True)
    straddle_check_m: float = param(1.0, 'a carrying leader whose next stretch of way (this '
                                    'long) would put a remembered echo between it and the '
                                    'carrier at the far end (the object would straddle an '
                                    'obstacle) pulls the team straight away from its partners '
                                    'first, where there is room (0: no check)', unit='m',
                                    low=0.0, dynamic=True)
    straddle_half_width_m: float = param(0.3, 'half the width of the band from a carrying '
                                         "leader's place to its far partner that must be "
                                         "free of echoes (the partner platform's radius)",
                                         unit='m', low=0.0, dynamic=True)
    formation_tau_s: float = param(1.0, "time constant of the low-pass on the object's yaw "
                                   'that a carrier turns its heading with (0: none)', unit='s',
                                   low=0.0, dynamic=True)
    dock_radius_m: float = param(2.0, 'with the object centre this close to the goal, a '
                                 'carrying end leader steers the object like a trailer: it '
                                 'heads beyond the goal on the line from the far end through '
                                 'it', unit='m', low=0.0, dynamic=True)
    dock_shift_max_m: float = param(0.5, 'where the team does not fit around the delivery goal '
                                    '(the object centred on it, the end carriers inside the '
                                    'area and off remembered echoes, in a band of headings '
                                    '20 degrees wide), the leader docks the object centre at '
                                    'the nearest place at most this far from the goal where '
                                    'it fits (keep it '
                                    "under the negotiation's goal_tolerance_m; a scenario "
                                    'caps it at 0.8 times its goal tolerance; 0: never)',
                                    unit='m', low=0.0, dynamic=True)
    dock_push_guard: bool = param(True, 'a leader steering its object onto the goal '
                                  '(within dock_radius_m) pushes it back along its axis '
                                  "only as far as the far end's carrier has room (the area "
                                  'margin map_inflate_m, remembered echoes); beyond, it '
                                  'turns the object about the far end', dynamic=True)
    lead_out_m: float = param(3.0, "the first robot taking over a transport's lead first leads "
                              'the team this far straight away from its partners (out of what '
                              'blocked the old leader), then plans to the goal; not when '
                              'the object is already this close to the goal', unit='m',
                              low=0.0, dynamic=True)
    lead_out_turn_deg: float = param(45.0, 'where the way straight out leaves free space (the '
                                     'area margin map_inflate_m, remembered echoes) before '
                                     'lead_out_m, the lead-out turns by up to this much (15 '
                                     'degree steps) to a way that stays free, or goes the '
                                     'longest free way (0: straight out, as far as it is free)',
                                     unit='deg', low=0.0, high=90.0, dynamic=True)
    share_way_m: float = param(0.0, 'a leader holding because its way goes back through its '
                               'partners hands this much of that way to the partner taking '
                               'the lead, which pulls it along that way where its own echo '
                               'memory finds the places free (0: never; off by default: see '
                               'docs/team.md, the way handed over)', unit='m', low=0.0,
                               dynamic=True)

    def __post_init__(self) -> None:
        """Validate every field and the lengths of the optional points."""
        validate(self)
        for name in ('goal_xy', 'delivery_goal_xy'):
            if len(getattr(self, name)) not in (0, 2):
                raise ConfigError(
                    f'{name}: expected [] or [x, y], got {list(getattr(self, name))}')


@dataclass(frozen=True)
class Assignment:
    """The team layer's assignment for this robot (``assignment`` payload)."""

    object_id: Optional[str] = None
    grasp_index: Optional[int] = None
    grasp_point: Optional[Tuple[float, float]] = None
    role: str = 'none'
    partners: Tuple[str, ...] = ()
    goal: Optional[Tuple[float, float]] = None
    phase: str = 'idle'
    stamp_s: float = 0.0
    way: Tuple[Tuple[float, float], ...] = ()   # the old leader's way, given with the lead

    @classmethod
    def from_payload(cls, data: msgs.team.Assignment) -> 'Assignment':
        """Build from a decoded ``assignment`` payload (:class:`omni_mm.msgs.team.Assignment`)."""
        gp, goal = data.grasp_point, data.goal
        return cls(object_id=data.object_id, grasp_index=data.grasp_index,
                   grasp_point=None if gp is None else (float(gp[0]), float(gp[1])),
                   role=data.role, partners=tuple(data.partners),
                   goal=None if goal is None else (float(goal[0]), float(goal[1])),
                   phase=data.phase, stamp_s=float(data.stamp_s),
                   way=tuple((float(w[0]), float(w[1])) for w in data.way))

    def from_partner(self, sender: str, object_id: Optional[str]) -> bool:
        """Return whether ``sender``'s word on ``object_id`` is a partner's on this task."""
        return sender in self.partners and object_id == self.object_id


@dataclass(frozen=True)
class ReferenceOut:
    """What impedance_control tracks: mode and end-effector reference in the world frame."""

    mode: str
    x_d: Tuple[float, float]
    xd_d: Tuple[float, float] = (0.0, 0.0)
    xdd_d: Tuple[float, float] = (0.0, 0.0)
    theta_d: Optional[float] = None
    base_offset: Optional[Tuple[float, float]] = None
    base_target: Optional[Tuple[float, float]] = None
    obstacle_gain: float = 1.0

    def to_payload(self, stamp_s: float, behaviour: str) -> msgs.behaviour.Reference:
        """Return the ``reference`` payload."""
        def xy(v):
            return None if v is None else (float(v[0]), float(v[1]))
        return msgs.behaviour.Reference(
            version=1, stamp_s=float(stamp_s), mode=self.mode, x_d=xy(self.x_d),
            xd_d=xy(self.xd_d), xdd_d=xy(self.xdd_d),
            theta_d=None if self.theta_d is None else float(self.theta_d),
            base_offset=xy(self.base_offset), base_target=xy(self.base_target),
            obstacle_gain=float(self.obstacle_gain), behaviour=behaviour)


@dataclass(frozen=True)
class Decision:
    """The machine's output for one tick."""

    reference: ReferenceOut
    state: Dict[str, Any]
    grasp_request: Optional[bool] = None
    announce: Optional[Dict[str, Any]] = None


@dataclass
class _Progress:
    """Best distance to the current target and when it last improved."""

    best_m: float = math.inf
    since_s: float = 0.0

    def reset(self, t: float) -> None:
        self.best_m, self.since_s = math.inf, t

    def update(self, t: float, dist: float, min_progress: float) -> None:
        if dist < self.best_m - min_progress or math.isinf(self.best_m):
            self.best_m, self.since_s = dist, t

    def stalled(self, t: float, window: float) -> bool:
        return t - self.since_s > window


@dataclass
class _Avoid:
    """The avoidance episode: level, where stuck, side, sub-target."""

    level: str = 'reflex'
    since_s: float = 0.0
    hit_xy: Tuple[float, float] = (0.0, 0.0)
    hit_dist_m: float = math.inf
    side: int = 1
    target: Optional[Tuple[float, float]] = None
    resume: str = 'search'
    cycles: int = 0


@dataclass
class _Memory:
    """Mutable state of the machine (kept apart from its parameters)."""

    state: str = 'wait_data'
    since_s: float = 0.0
    reason: str = 'start'
    waypoints: List[Tuple[float, float]] = field(default_factory=list)
    waypoint: int = 0
    waypoint_since_s: float = 0.0
    object_id: Optional[str] = None
    grasp_index: Optional[int] = None
    grasp_point: Optional[Tuple[float, float]] = None
    object_centre: Optional[Tuple[float, float]] = None
    grasped: bool = False
    last_grasp_request_s: float = -math.inf
    announced: set = field(default_factory=set)
    finished: set = field(default_factory=set)
    found: List[str] = field(default_factory=list)
    ref_xy: Optional[np.ndarray] = None
    base_ref: Optional[np.ndarray] = None
    ref_t: Optional[float] = None
    theta_d: Optional[float] = None
    ee_offset_base: Optional[np.ndarray] = None
    at_target: bool = False
    progress: _Progress = field(default_factory=_Progress)
    avoid: _Avoid = field(default_factory=_Avoid)
    track: Deque[Tuple[float, float, float, float]] = field(default_factory=deque)
    carry_offset: Optional[np.ndarray] = None
    carry_stalled: bool = False
    carry_yaw: Optional[Tuple[float, float]] = None
    formation_yaw: float = 0.0      # the object's yaw, low-passed, rad
    formation_t: float = 0.0
    carry_backward: bool = False    # the leader's way goes back through its partners: holds
    swing_progress: _Progress = field(default_factory=_Progress)   # way·back, swinging
    swinging: bool = False          # ... or swings the team about its far end toward the way
    swing_side: Optional[float] = None   # ... to this side of the axis (+1: left of back)
    straddling: bool = False        # ... or its way would drag the object across an echo
    around_team: bool = False       # ... plans around its own team (team_keep_off_m)
    swing_refused_s: float = -math.inf   # a swing that stalled: hold until a window later
    lead_out: Optional[Tuple[float, float]] = None   # new leader: straight out to here first
    lead_out_pending: bool = False
    lead_out_progress: _Progress = field(default_factory=_Progress)   # distance to lead_out
    took_over: bool = False         # this transport changed leaders once: no more lead-out
    led_out: bool = False           # this lead began with a lead-out (this robot led out)
    handing_back: bool = False      # ... which ended: it holds for the lead to go back
    way_out: Tuple[Tuple[float, float], ...] = ()   # holding: the way it would take, shared
    aim: Optional[Tuple[float, float]] = None   # this tick's platform goal (None: none)
    shared_pending: Tuple[Tuple[float, float], ...] = ()   # new leader: the way handed over
    shared_way: Optional[List[Tuple[float, float]]] = None   # ... the old leader pulled along it
    object_length_m: float = 0.0    # first to last grasp point of the object held
    shared_progress: _Progress = field(default_factory=_Progress)   # length left on it
    parked_since_s: Optional[float] = None   # leader at its place, the object not at the goal
    dock_progress: _Progress = field(default_factory=_Progress)   # object to goal, docking
    approach_final: bool = False
    approach_via: Optional[Tuple[Tuple[float, float], ...]] = None   # way points, in order
    via_progress: _Progress = field(default_factory=_Progress)   # distance to the next one
    echoes_out: Dict[Tuple[int, int], Tuple[float, float]] = field(default_factory=dict)
    team_grasps: Tuple[Tuple[float, float], ...] = ()   # the held object's grasp points
    # where the object centre docks: (when found, (goal x, goal y, leader's distance), centre)
    dock_fit: Optional[Tuple[float, Tuple[float, float, float], Tuple[float, float]]] = None
    object_axis: Optional[Tuple[float, float]] = None   # unit, first -> last grasp point
    grasp_interior: bool = False    # the grasp point is not an end (objects of N >= 3)
    approach_side: Optional[float] = None   # +1/-1: side of the axis an interior point is
    release_back: Optional[Tuple[float, Tuple[float, float]]] = None
    last_bearing: float = 0.0
    echo_map: Optional[EchoMap] = None
    partner_map: Optional[EchoMap] = None   # the partners' echoes, kept apart (straddle only)
    path: Optional[List[Tuple[float, float]]] = None
    path_t: float = -math.inf
    keeper: Optional[PathKeeper] = None
    path_version: int = 0


#: headings around the circle (2.5 degrees apart) that docking tries for the team's formation
HEADINGS = 144
#: the band of headings (degrees) where the formation must fit about its docking centre
DOCK_BAND_DEG = 20.0


#: the turns of :func:`_turns`, in order: 0, +15, -15, +30, -30, ... 180 degrees
_TURN_ANGLES = np.array([sign * step * math.pi / 12.0 for step in range(13)
                         for sign in ((1.0,) if step in (0, 12) else (1.0, -1.0))])
_TURN_COS = np.array([math.cos(a) for a in _TURN_ANGLES])
_TURN_SIN = np.array([math.sin(a) for a in _TURN_ANGLES])
#: where each angle's group starts in that order (one turn for 0 and 180, two for the rest)
_TURN_GROUPS = (0, 1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 24)


def _turns(offset: np.ndarray) -> np.ndarray:
    """Return ``offset`` turned by 0, +15, -15, +30, -30, ... 180 degrees, shape (24, 2)."""
    return np.stack([_TURN_COS * offset[0] - _TURN_SIN * offset[1],
                     _TURN_SIN * offset[0] + _TURN_COS * offset[1]], axis=1)


def _beyond(points: np.ndarray, centres: Sequence[Sequence[float]],
            distance_m: float) -> np.ndarray:
    """Return, for each point (n, 2), whether it lies farther than ``distance_m`` from all."""
    gp = np.asarray(centres, dtype=float)
    d = np.min(np.linalg.norm(points[:, None, :] - gp[None, :, :], axis=2), axis=1)
    return d > distance_m


def _segment_gap(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> float:
    """Return the smallest distance between the segments ab and cd (2-D)."""
    def point(p: np.ndarray, s: np.ndarray, e: np.ndarray) -> float:
        return closest_on_segment(p, s, e)[1]
    r, s = b - a, d - c
    den = float(r[0] * s[1] - r[1] * s[0])
    if abs(den) > 1e-12:
        q = c - a
        u = float(q[0] * s[1] - q[1] * s[0]) / den
        w = float(q[0] * r[1] - q[1] * r[0]) / den
        if 0.0 <= u <= 1.0 and 0.0 <= w <= 1.0:
            return 0.0
    return min(point(a, c, d), point(b, c, d), point(c, a, b), point(d, a, b))


def _arc_lengths(way: Sequence[Tuple[float, float]]) -> np.ndarray:
    """Return the arc length at each point of a polyline, m (0 first)."""
    pts = np.asarray(way, dtype=float).reshape(-1, 2)
    return np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))))


def _along(way: Sequence[Tuple[float, float]], arc: np.ndarray, s: float) -> Tuple[float, float]:
    """Return the point of a polyline at arc length ``s`` (clipped to its ends)."""
    pts = np.asarray(way, dtype=float)
    s = min(max(float(s), 0.0), float(arc[-1]))
    return (float(np.interp(s, arc, pts[:, 0])), float(np.interp(s, arc, pts[:, 1])))


def _direction(way: Sequence[Tuple[float, float]], arc: np.ndarray, s: float,
               span: float = 0.3) -> np.ndarray:
    """Return the unit direction of a polyline at ``s`` (over the next ``span`` metres)."""
    a = min(float(s), float(arc[-1]) - span) if arc[-1] > span else 0.0
    d = np.array(_along(way, arc, a + span)) - np.array(_along(way, arc, a))
    return _unit(d)


def _project(way: Sequence[Tuple[float, float]], arc: np.ndarray, point: np.ndarray) -> float:
    """Return the arc length of the polyline point closest to ``point``."""
    best, best_s = math.inf, 0.0
    for k in range(len(way) - 1):
        u, d = closest_on_segment(point, way[k], way[k + 1])
        if d < best:
            best, best_s = d, float(arc[k] + u * (arc[k + 1] - arc[k]))
    return best_s


#: a swinging leader's way must turn by this much (cosine to the partners' side) per
#: progress_window_s, or the swing stops (BehaviourMachine._swing)
SWING_MIN_PROGRESS = 0.02
#: a leader that pulled the team out for the object's sake leads along its way again
#: only when the way is clear this many times straddle_check_m ahead
STRADDLE_HYSTERESIS = 1.5
#: the team phases (of a heartbeat) in which a team stands at or carries its object
WORKING_STATES = ('grasp', 'transport')


@dataclass(frozen=True)
class PeerSighting:
    """Another robot's latest heartbeat that said where it is."""

    t_s: float                  # when it was heard (s)
    xy: Tuple[float, float]     # its position (world, m)
    object_id: Optional[str]    # the object its task is about
    state: str                  # its team phase (negotiation state)


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-9 else np.zeros_like(v)


class BehaviourMachine:
    """The explicit behaviour state machine of one robot."""

    def __init__(self, params: ActionSelectionParams, robot: str) -> None:
        """Start in ``wait_data``."""
        self.params = params
        self.robot = robot
        self.m = _Memory()
        self._now_s = 0.0
        #: objects another team works on (set by the node from the team heartbeats): not
        #: approached alone
        self.claimed: frozenset = frozenset()
        #: the latest heartbeat of every other robot that said where it is (set by the node):
        #: the teams at work are kept off (:meth:`_keep_off_zones`)
        self.peers: Dict[str, PeerSighting] = {}

    # ------------------------------------------------------------------ public
    @property
    def state(self) -> str:
        """Return the current state name."""
        return self.m.state

    def set_params(self, params: ActionSelectionParams) -> None:
        """Replace the parameters (run-time change); a new goal restarts the task."""
        old = self.params
        self.params = params
        if (old.goal_xy != params.goal_xy or old.lane_spacing_m != params.lane_spacing_m) \
                and self.m.state not in ('wait_data',):
            self.m.waypoints = []
            self._go(self.m.since_s, 'wait_data', 'parameters changed')

    def take_shared_echoes(self) -> Optional[Tuple[str, Tuple[Tuple[float, float], ...]]]:
        """
        Return ``(object_id, points)``: the echoes this carrier saw since the last call.

        One point per echo-memory cell (the latest), without the partners (as remembered),
        only what this robot saw itself: echoes its partners sent are not sent on (two
        carriers would keep each other's echoes alive). ``None`` when not carrying or nothing
        was seen.
        """
        m = self.m
        out, m.echoes_out = m.echoes_out, {}
        if not out or m.state not in SHARING or not m.object_id or \
                self.params.share_echoes_s <= 0.0:
            return None
        return m.object_id, tuple(out.values())

    def add_shared_echoes(self, t: float, object_id: str,
                          points: Sequence[Sequence[float]]) -> int:
        """
        Add a partner's echoes of the object carried together to this robot's picture.

        Ignored unless this robot carries ``object_id`` (the node checks that the sender is a
        partner, :meth:`Assignment.from_partner`). Non-finite points are dropped. With
        ``share_echoes_plan`` they go into the echo memory paths are planned over, less the
        points within ``carry_mask_m`` of the object's grasp points (the team itself). Without
        it they are kept apart, for ``partner_echo_memory_s``, and read by the straddle check
        only; there only the points near this robot's own grasp point are dropped: the sender
        left out the echoes of its partners itself, and the wall beside the sender is what the
        check is for (a wall end 1 m from the old leader, inside the pen, is within the mask of
        its grasp point).
        Return how many were added.
        """
        m, p = self.m, self.params
        if p.share_echoes_s <= 0.0 or m.echo_map is None or m.state not in SHARING or \
                object_id != m.object_id or not points:
            return 0
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        pts = pts[np.isfinite(pts).all(axis=1)]
        if p.share_echoes_plan:
            mask, into = m.team_grasps, m.echo_map
        else:
            own = m.grasp_index is not None and 0 <= m.grasp_index < len(m.team_grasps)
            mask, into = (m.team_grasps[m.grasp_index],) if own else (), self._partner_map()
        if mask and p.carry_mask_m > 0.0 and len(pts):
            pts = pts[_beyond(pts, mask, p.carry_mask_m)]
        into.add(t, pts)
        return int(len(pts))

    def _partner_map(self) -> EchoMap:
        """Return the memory of the partners' echoes kept apart (made on first use)."""
        m, p = self.m, self.params
        if m.partner_map is None:
            m.partner_map = EchoMap(p.search_area_m, p.map_resolution_m, 0.0,
                                    p.partner_echo_memory_s)
        m.partner_map.memory_s = p.partner_echo_memory_s
        return m.partner_map

    def _collect_shared(self, percept: PerceptionSnapshot,
                        mapped: Sequence[Sequence[float]]) -> None:
        m = self.m
        if self.params.share_echoes_s <= 0.0 or m.state not in SHARING or not m.object_id:
            m.echoes_out, m.team_grasps = {}, ()
            return
        obj = self._object(percept, m.object_id)
        if obj is not None:
            m.team_grasps = tuple(obj.grasp_points)
        for e in mapped:
            cell = m.echo_map.cell(e)
            if cell in m.echoes_out or len(m.echoes_out) < MAX_SHARED_ECHOES:
                m.echoes_out[cell] = (round(float(e[0]), 3), round(float(e[1]), 3))

    def on_grasp_result(self, t: float, attach: bool, success: bool) -> None:
        """Record the answer of the ``grasp`` service (attach or release)."""
        if success:
            self.m.grasped = attach

    def step(self, t: float, percept: PerceptionSnapshot,
             assignment: Optional[Assignment] = None) -> Decision:
        """Advance the machine to time ``t`` (s) and return the decision for this tick."""
        m, p = self.m, self.params
        grasp_request = None
        announce = None
        m.aim = None
        if not percept.ok or percept.ee is None:
            if m.state != 'wait_data':
                self._go(t, 'wait_data', 'perception not ok: stale ' + ','.join(percept.stale))
            return self._decide(t, percept, self._hold(percept), None, None)
        pos = np.array(percept.pose[:2])
        self._now_s = t
        self._remember(t, percept)
        if m.echo_map is None:
            m.echo_map = EchoMap(p.search_area_m, p.map_resolution_m, p.map_inflate_m,
                                 p.map_memory_s, clearance_m=p.map_clearance_m,
                                 clearance_cost=p.map_clearance_cost)
        if m.keeper is None:
            m.keeper = PathKeeper(p.replan_period_s, p.path_switch_ratio)
        m.keeper.period_s, m.keeper.switch_ratio = p.replan_period_s, p.path_switch_ratio
        if p.map_forget_keep_m >= 0.0:
            # what was seen free is forgotten first (another robot passed), then the echoes
            m.echo_map.forget(percept.free_rays, p.map_forget_keep_m)
            if m.partner_map is not None:
                m.partner_map.forget(percept.free_rays, p.map_forget_keep_m)
        mapped = self._map_echoes(percept)
        m.echo_map.add(t, mapped)
        self._collect_shared(percept, mapped)
        if m.ee_offset_base is None:
            yaw = percept.pose[2]
            c, s = math.cos(-yaw), math.sin(-yaw)
            d = np.array(percept.ee) - pos
            m.ee_offset_base = np.array([c * d[0] - s * d[1], s * d[0] + c * d[1]])
        for obj in percept.objects:
            if obj.object_id not in m.found:
                m.found.append(obj.object_id)
                if p.announce == 'found' and obj.object_id not in m.announced:
                    announce = self._announcement(t, obj, obj.nearest_free, percept)
                    m.announced.add(obj.object_id)

        team = assignment is not None and assignment.object_id is not None \
            and assignment.phase not in ('idle', 'done')
        if assignment is not None and assignment.phase == 'done' and assignment.object_id:
            m.finished.add(assignment.object_id)

        # ---------------------------------------------------------- transitions
        if m.state == 'wait_data':
            self._start_task(t, 'perception ok')
        if m.state in ('search', 'fix_target', 'done') and team and \
                assignment.phase != 'release':
            self._take(t, assignment.object_id, assignment.grasp_index,
                       assignment.grasp_point, percept, 'assigned by the team')
            self._go(t, 'approach', f'assigned {assignment.object_id}')
        if m.state == 'search':
            obj = self._object_to_take(percept)
            if obj is not None:
                self._take(t, obj.object_id, obj.nearest_free, None, percept, 'object seen')
                self._go(t, 'approach', f'found {obj.object_id}, going to end {obj.nearest_free}')
        if m.state in ('approach', 'at_end', 'grasp', 'carry', 'comply') and team:
            if assignment.object_id != m.object_id or (
                    assignment.grasp_index is not None
                    and assignment.grasp_index != m.grasp_index):
                self._take(t, assignment.object_id, assignment.grasp_index,
                           assignment.grasp_point, percept, 'reassigned')
                self._go(t, 'approach', f'reassigned to {assignment.object_id}')
        self._refresh_object(percept)
        if m.state == 'approach':
            if self._ee_at_end(percept):
                self._go(t, 'at_end', f'at end {m.grasp_index} of {m.object_id}')
                if p.announce == 'at_end' and m.object_id not in m.announced:
                    obj = self._object(percept, m.object_id)
                    if obj is not None:
                        announce = self._announcement(t, obj, m.grasp_index, percept)
                        m.announced.add(m.object_id)
            elif m.object_id is not None and self._end_taken(percept):
                m.finished.add(m.object_id)
                self._start_task(t, f'end {m.grasp_index} of {m.object_id} was taken')
            elif not team and m.object_id in self.claimed:
                self._start_task(t, f'{m.object_id} is handled by a team')
        if m.state == 'at_end' and not team and m.object_id in self.claimed:
            self._start_task(t, f'{m.object_id} is handled by a team')
        if m.state == 'at_end':
            if not self._ee_at_end(percept, slack=3.0):
                self._go(t, 'approach', 'drifted from the end')
            elif team and assignment.phase in ('grasp', 'transport'):
                self._go(t, 'grasp', 'team phase ' + assignment.phase)
            elif not team and self._lone_carry(percept):
                self._go(t, 'grasp', 'light object: carrying alone')
        if m.state == 'grasp':
            if m.grasped:
                if team and assignment.phase == 'transport':
                    self._go(t, 'carry' if assignment.role == 'leader' else 'comply',
                             f'transport as {assignment.role}')
                elif not team:
                    self._go(t, 'carry', 'carrying alone')
            elif t - m.last_grasp_request_s >= p.grasp_retry_s and (
                    self._ee_close(percept, p.grasp_close_m)
                    or t - m.since_s >= p.grasp_retry_s):
                # closed once the end effector has settled on the point: the grasp spring
                # pulls it the rest of the way (1500 N/m: 84 N from 5.6 cm off, seen as a
                # spike on the bar at the grasp), or after grasp_retry_s whatever the gap
                grasp_request = True
                m.last_grasp_request_s = t
        if m.state in ('carry', 'comply'):
            if team and assignment.phase == 'transport':
                want = 'carry' if assignment.role == 'leader' else 'comply'
                if want != m.state:
                    self._go(t, want, f'role switched to {assignment.role}')
                    # the lead-out only at the transport's first change of leader: later ones
                    # would undo each other when the carriers' plans disagree about the way
                    m.lead_out_pending = want == 'carry' and self.params.lead_out_m > 0.0 \
                        and not m.took_over
                    m.took_over = True
                    if want == 'carry' and self.params.share_way_m > 0.0:
                        m.shared_pending = assignment.way
            release = (team and assignment.phase == 'release') or (
                not team and self._delivered(percept))
            if team and assignment.phase == 'release':
                release = True
            if release:
                self._go(t, 'release', 'deliver: release')
            elif not m.grasped:
                self._go(t, 'approach', 'object lost from the gripper')
        if m.state == 'release':
            if m.grasped:
                if t - m.last_grasp_request_s >= p.grasp_retry_s:
                    grasp_request = False
                    m.last_grasp_request_s = t
            elif not team or assignment.phase in ('release', 'done'):
                if m.release_back is None:
                    # step back from the object now lying on the floor before going on
                    away = _unit(pos - np.array(percept.ee))
                    m.release_back = (t, tuple(pos + p.release_back_m * away))
                    m.ref_xy = None
                back_t, back_xy = m.release_back
                # while the team is still releasing (the partners let go too); then go on
                if not team or assignment.phase != 'release' or t - back_t >= \
                        p.release_back_s or float(np.linalg.norm(
                            np.array(back_xy) - pos)) <= 0.5 * p.goal_tolerance_m:
                    if m.object_id:
                        m.finished.add(m.object_id)
                    self._start_task(t, 'released: resume')
        if m.state in ('approach', 'at_end', 'grasp') and not team and m.object_id and \
                assignment is not None and assignment.phase == 'done':
            self._start_task(t, 'team: done')

        # ---------------------------------------------------------- motion
        m.echo_map.keep_off(self._keep_off_zones(percept))
        if m.state == 'search':
            self._advance_waypoint(t, pos, percept)
        if m.state in MOVING:
            self._check_progress(t, percept)
        if m.state == 'avoid':
            self._avoid_step(t, percept)

        ref = self._reference(t, percept, assignment)
        if m.state in ('at_end', 'grasp') or (
                m.state == 'approach' and m.approach_final and not m.approach_via):
            # the end effector onto its point: the object is masked from the obstacle force,
            # so another obstacle's force would bend the reference (and the platform) into it
            ref = replace(ref, obstacle_gain=0.0)
        return self._decide(t, percept, ref, grasp_request, announce)

    # ------------------------------------------------------------------ transitions
    def _go(self, t: float, state: str, reason: str) -> None:
        m = self.m
        if state not in STATES:
            raise ValueError(state)
        prev = m.state
        m.state, m.since_s, m.reason = state, t, reason
        m.progress.reset(t)
        m.at_target = False
        if state in ('approach', 'fix_target', 'search', 'carry', 'wait_data') or (
                prev == 'comply' and state != 'comply'):
            # (leaving comply: its reference was the anchor where complying started, far
            # behind; a follower releasing held there and drove its arm back toward it)
            m.ref_xy = None
        if state == 'carry':
            m.carry_offset = None
            m.parked_since_s = None
            m.dock_progress.reset(t)
        m.carry_stalled = m.carry_backward = m.swinging = m.straddling = False
        m.around_team = False
        m.lead_out, m.lead_out_pending = None, False
        if state != 'carry':
            m.led_out = False
        m.handing_back = False
        m.way_out, m.shared_pending, m.shared_way = (), (), None
        if state == 'approach':
            m.approach_final, m.approach_via, m.approach_side = False, None, None
        if state == 'grasp':
            m.took_over = False     # a new transport
        m.release_back = None
        if state not in ('carry', 'comply'):
            m.carry_yaw = None
        if state == 'comply':
            m.ref_xy = None   # the comply anchor: the end effector when complying starts

    def _start_task(self, t: float, reason: str) -> None:
        m, p = self.m, self.params
        m.object_id = m.grasp_index = m.grasp_point = m.object_centre = None
        if len(p.goal_xy) == 2:
            self._go(t, 'fix_target', reason + ': fix the target')
            return
        if not m.waypoints:
            m.waypoints = coverage_waypoints(shrink(p.search_area_m, p.search_margin_m),
                                             p.lane_spacing_m, robot_seed(p.seed, self.robot))
            m.waypoint = self._nearest_waypoint()
        m.waypoint_since_s = t
        self._go(t, 'search', reason + ': search')

    def _nearest_waypoint(self) -> int:
        if not self.m.track:
            return 0
        x, y = self.m.track[-1][1:3]
        d = [math.hypot(w[0] - x, w[1] - y) for w in self.m.waypoints]
        return int(np.argmin(d))

    def _take(self, t: float, object_id: str, index: Optional[int],
              point: Optional[Sequence[float]], percept: PerceptionSnapshot,
              reason: str) -> None:
        m = self.m
        m.object_id, m.grasp_index = object_id, index
        m.grasp_point = None if point is None else (float(point[0]), float(point[1]))
        obj = self._object(percept, object_id)
        if obj is not None:
            m.object_centre = (obj.pose[0], obj.pose[1])
            self._object_geometry(obj)
            if m.grasp_point is None and index is not None and index < len(obj.grasp_points):
                m.grasp_point = tuple(obj.grasp_points[index])

    def _object_geometry(self, obj: ObjectView) -> None:
        """Keep the object's axis and whether the grasp point is an end or between them."""
        m = self.m
        pts = obj.grasp_points
        axis = _unit(np.array(pts[-1], dtype=float) - np.array(pts[0], dtype=float)) \
            if len(pts) >= 2 else np.zeros(2)
        m.object_axis = (float(axis[0]), float(axis[1])) if axis.any() else None
        m.object_length_m = float(np.linalg.norm(np.array(pts[-1], dtype=float)
                                                 - np.array(pts[0], dtype=float))) \
            if len(pts) >= 2 else 0.0
        m.grasp_interior = m.grasp_index is not None and 0 < m.grasp_index < len(pts) - 1

    def _refresh_object(self, percept: PerceptionSnapshot) -> None:
        m = self.m
        if m.object_id is None:
            return
        obj = self._object(percept, m.object_id)
        if obj is None:
            return
        m.object_centre = (obj.pose[0], obj.pose[1])
        self._object_geometry(obj)
        if m.grasp_index is not None and m.grasp_index < len(obj.grasp_points):
            if m.state in ('approach', 'at_end', 'grasp') or m.grasp_point is None:
                m.grasp_point = tuple(obj.grasp_points[m.grasp_index])

    @staticmethod
    def _object(percept: PerceptionSnapshot, object_id: Optional[str]) -> Optional[ObjectView]:
        for obj in percept.objects:
            if obj.object_id == object_id:
                return obj
        return None

    def _object_to_take(self, percept: PerceptionSnapshot) -> Optional[ObjectView]:
        best = None
        for obj in percept.objects:
            if obj.object_id in self.m.finished or obj.nearest_free is None or \
                    obj.object_id in self.claimed:
                continue
            if best is None or obj.distance_m < best.distance_m:
                best = obj
        return best

    def _end_taken(self, percept: PerceptionSnapshot) -> bool:
        obj = self._object(percept, self.m.object_id)
        i = self.m.grasp_index
        return (obj is not None and i is not None and i < len(obj.taken) and obj.taken[i]
                and not self.m.grasped and self.m.state == 'approach')

    def _ee_at_end(self, percept: PerceptionSnapshot, slack: float = 1.0) -> bool:
        return self._ee_close(percept, self.params.grasp_tolerance_m * slack)

    def _ee_close(self, percept: PerceptionSnapshot, distance_m: float) -> bool:
        gp = self.m.grasp_point
        return gp is not None and percept.ee is not None and math.hypot(
            percept.ee[0] - gp[0], percept.ee[1] - gp[1]) <= distance_m

    def _lone_carry(self, percept: PerceptionSnapshot) -> bool:
        obj = self._object(percept, self.m.object_id)
        return (obj is not None and obj.carriers <= 1
                and len(self.params.delivery_goal_xy) == 2)

    def _delivery_goal(self, assignment: Optional[Assignment]) -> Optional[np.ndarray]:
        if assignment is not None and assignment.goal is not None:
            return np.array(assignment.goal)
        if len(self.params.delivery_goal_xy) == 2:
            return np.array(self.params.delivery_goal_xy)
        return None

    def _delivered(self, percept: PerceptionSnapshot) -> bool:
        goal = self._delivery_goal(None)
        c = self.m.object_centre
        return (goal is not None and c is not None
                and math.hypot(c[0] - goal[0], c[1] - goal[1]) <= self.params.goal_tolerance_m)

    # ------------------------------------------------------------------ search
    def _advance_waypoint(self, t: float, pos: np.ndarray, percept: PerceptionSnapshot) -> None:
        m, p = self.m, self.params
        if not m.waypoints:
            return
        w = m.waypoints[m.waypoint]
        reached = math.hypot(w[0] - pos[0], w[1] - pos[1]) <= p.waypoint_tolerance_m
        timed_out = t - m.waypoint_since_s > p.waypoint_timeout_s
        if reached or timed_out:
            self._next_waypoint(t, 'reached' if reached else 'timed out')
        elif self._waypoint_taken(w, percept):
            # something stands on the waypoint: most often another robot heading there too.
            # Two robots going for one point swerve across each other's way until they touch
            # (for many seconds); the robot that sees the other
            # there gives the point up (both may: each then goes on with its own pattern)
            self._next_waypoint(t, 'taken')

    def _waypoint_taken(self, w: Sequence[float], percept: PerceptionSnapshot) -> bool:
        """
        Return whether the waypoint ``w`` is taken.

        It is when it lies in a keep-off zone (:meth:`_keep_off_zones`), or a present sonar
        echo lies within ``waypoint_taken_m`` of it.
        """
        if self.m.echo_map is not None and self.m.echo_map.in_zone(w):
            return True
        reach = self.params.waypoint_taken_m
        if reach <= 0.0 or not percept.echoes:
            return False
        pts = np.asarray(percept.echoes, dtype=float).reshape(-1, 2)
        return bool(np.min(np.hypot(pts[:, 0] - w[0], pts[:, 1] - w[1])) < reach)

    def _keep_off_zones(self, percept: PerceptionSnapshot
                        ) -> List[Tuple[Tuple[float, float], Tuple[float, float], float]]:
        """
        Return the zones to keep off: around every team at work but this robot's own.

        - An object with a grasp point taken, other than this robot's own, seen within
          ``keep_off_age_s``: the segments through its grasp points.
        - The robots of another team that grasp or carry (their heartbeat positions, heard
          within ``keep_off_age_s``): the segments between them. For a robot without a task
          (searching, released), also the first ``keep_off_ahead_m`` of the way from a
          carrying team's centre toward the delivery goal: where the team goes next.

        Every zone is ``keep_off_m`` wide on each side. The sonar does not see a lifted bar,
        and a carrier is only an echo among others, so a robot that searches or is released
        would otherwise plan straight through a carrying team (three_robots_one_object, seeds
        11 and 17: the spare searcher touched the carrying follower). The detector alone
        sees 4 m ahead of the robot: a searcher that crossed in front of a team it did not
        see stood in the leader's way and the lead changed hands (three_robots_one_object,
        the fixed layout, about one run in three). The planner goes around the zones, the
        search skips waypoints inside them (a team at work there), and a robot inside one
        plans its way out (entering a cell costs, leaving it does not).
        """
        p, m = self.params, self.m
        if p.keep_off_m <= 0.0:
            return []
        zones = []
        for obj in percept.objects:
            if obj.object_id == m.object_id or not any(obj.taken) or \
                    obj.age_s > p.keep_off_age_s or not obj.grasp_points:
                continue
            pts = [tuple(float(v) for v in g) for g in obj.grasp_points]
            if len(pts) == 1:
                pts = pts * 2
            zones += [(a, b, p.keep_off_m) for a, b in zip(pts[:-1], pts[1:])]
        teams: Dict[str, List[PeerSighting]] = {}
        for rid, s in sorted(self.peers.items()):
            if rid != self.robot and s.object_id is not None and \
                    s.object_id != m.object_id and s.state in WORKING_STATES and \
                    self._now_s - s.t_s <= p.keep_off_age_s:
                teams.setdefault(s.object_id, []).append(s)
        goal = self._delivery_goal(None)
        for members in teams.values():
            pts = [s.xy for s in members]
            # every pair: two carriers are one segment, three a triangle about the object
            zones += [(pts[i], pts[j], p.keep_off_m) for i in range(len(pts))
                      for j in range(i + 1, len(pts))] or [(pts[0], pts[0], p.keep_off_m)]
            carrying = any(s.state == 'transport' for s in members)
            if carrying and m.object_id is None and goal is not None and \
                    p.keep_off_ahead_m > 0.0:
                centre = np.mean(np.array(pts), axis=0)
                way = goal - centre
                length = float(np.linalg.norm(way))
                if length > 1e-6:
                    end = centre + min(length, p.keep_off_ahead_m) * way / length
                    zones.append(((float(centre[0]), float(centre[1])),
                                  (float(end[0]), float(end[1])), p.keep_off_m))
        return zones

    def _next_waypoint(self, t: float, why: str) -> None:
        m = self.m
        m.waypoint = (m.waypoint + 1) % len(m.waypoints)
        m.waypoint_since_s = t
        m.progress.reset(t)
        m.avoid.cycles = 0
        m.reason = f'waypoint {why}: next {m.waypoint}'
        m.ref_xy = None

    # ------------------------------------------------------------------ targets
    def _base_target(self, percept: PerceptionSnapshot,
                     assignment: Optional[Assignment]) -> Optional[np.ndarray]:
        """Return where the platform should go in the current moving state."""
        m, p = self.m, self.params
        state = m.avoid.resume if m.state == 'avoid' else m.state
        if state == 'fix_target':
            return np.array(p.goal_xy)
        if state == 'search' and m.waypoints:
            return np.array(m.waypoints[m.waypoint])
        if state == 'approach' and m.grasp_point is not None:
            return self._standoff()
        if state == 'carry':
            goal = self._delivery_goal(assignment)
            if goal is None or m.object_centre is None:
                return None
            pos = np.array(percept.pose[:2])
            centre = np.array(m.object_centre)
            # the platform moves the whole formation: the object centre to the goal (the
            # offset follows the formation's turns in steps, each a new target to plan for)
            offset = pos - centre
            to_goal_m = float(np.linalg.norm(centre - goal))
            if m.carry_offset is None or to_goal_m < p.slow_down_m or \
                    float(np.linalg.norm(offset - m.carry_offset)) > p.carry_offset_step_m:
                m.carry_offset = offset
            # where the team does not fit around the goal, the object docks beside it. An end
            # carrier uses the formation's nominal reach (half the object and the standoff),
            # not the live distance: that wanders by a tenth of a metre, and a fit found for
            # one reach and not the next made the target jump by turns (a three-carrier
            # team docking in a corner, its internal force peaking at the goal)
            reach = float(np.linalg.norm(offset))
            if m.object_length_m > 0.0 and m.ee_offset_base is not None and \
                    not m.grasp_interior:
                reach = 0.5 * m.object_length_m + self._standoff_m()
            goal = self._dock_centre(goal, reach)
            if to_goal_m <= p.dock_radius_m and not m.grasp_interior and \
                    percept.ee is not None:
                # close to the goal, an end carrier steers the object like a trailer: the far
                # end F only slides along the object, so a sideways move turns the object
                # about F. Heading for the point beyond the goal on the line from F through
                # it (as far as the leader is from the centre) both turns and pulls; its only
                # rest is the centre on the goal
                far_end = 2.0 * centre - np.array(percept.ee, dtype=float)
                line = goal - far_end
                if float(np.linalg.norm(line)) > 1e-6:
                    place = float(np.linalg.norm(offset)) * _unit(line)
                    target = goal + self._fitting_offset(goal, place, pos)
                    if p.dock_push_guard:
                        target = self._guard_push(target, pos, centre, far_end,
                                                  self._standoff_m())
                    return target
            return goal + self._fitting_offset(goal, m.carry_offset, pos)
        return None

    def _guard_push(self, target: np.ndarray, pos: np.ndarray, centre: np.ndarray,
                    far_end: np.ndarray, standoff_m: float) -> np.ndarray:
        """
        Return the steering target, its push back along the object capped by the far carrier.

        The far end only slides along the object's axis: a way to ``target`` with a component
        toward it pushes the object, and the far end's carrier (``standoff_m`` beyond it, where
        the formation puts it) back by as much. Pushing is needed where the goal lies near
        the far end; but where that carrier would leave the free area (the world's margin,
        remembered echoes) the push is cut to what it has room for, and the leader turns the
        object about the far end instead. The fitted place at the goal is checked for both
        ends, not the way there: steering onto a goal 1.6 m from a wall, the leader at the
        back after a role switch headed for a place turned 30 degrees, and pushed the far
        carrier out along the bar to 0.2 m from the wall (a three-carrier team whose goal
        lies 1.6 m from two walls; without the guard the far carrier touches the wall).
        """
        axis = _unit(centre - far_end)          # from the far end toward this end
        push = -float((target - pos) @ axis)    # how far the way goes toward the far end
        if push <= 0.0:
            return target
        step = 0.05
        ks = np.arange(int(math.ceil(push / step)) + 1)
        back = far_end - standoff_m * axis - np.minimum(ks * step, push)[:, None] * axis
        free = self._places_free(back, self._blocked())
        room = push if free.all() else max(0.0, (int(np.argmin(free)) - 1) * step)
        return target + (push - room) * axis

    def _place_free(self, xy: np.ndarray, blocked: Optional[np.ndarray]) -> bool:
        """Return whether a platform fits at ``xy``: inside the area, off remembered echoes."""
        return bool(self._places_free(np.asarray(xy, dtype=float), blocked))

    def _places_free(self, xy: np.ndarray, blocked: Optional[np.ndarray]) -> np.ndarray:
        """Return :meth:`_place_free` for each point of an array of shape (..., 2)."""
        p = self.params
        margin = p.map_inflate_m
        x0, y0, x1, y1 = p.search_area_m
        x, y = xy[..., 0], xy[..., 1]
        out = (x0 + margin <= x) & (x <= x1 - margin) & (y0 + margin <= y) & (y <= y1 - margin)
        if blocked is not None:
            out = out & ~blocked[self.m.echo_map.cells(x, y)]
        return out

    def _fitting_offset(self, goal: np.ndarray, offset: np.ndarray,
                        pos: np.ndarray) -> np.ndarray:
        """
        Return the leader's place relative to the goal, turned about it until the team fits.

        With the object centre on the goal, the leader stands at ``goal + offset`` and (an end
        carrier) its partner about at ``goal - offset``. Near a wall or an obstacle that place
        may not exist: the smallest turn of the offset (15 degree steps, the side nearer the
        leader first) that puts both places in free space is the target instead; the
        partners comply, so the object swings into the place that fits. Unchanged if nothing
        fits (:meth:`_dock_centre` moves the goal to where a band of headings wider than the
        steps does).
        """
        blocked = self._blocked()
        # every turn checked at once (this runs every tick of a transport), the smallest first
        turns = _turns(offset)
        fits = self._places_free(goal + turns, blocked)
        if not self.m.grasp_interior:
            fits &= self._places_free(goal - turns, blocked)
        for start, end in zip(_TURN_GROUPS[:-1], _TURN_GROUPS[1:]):
            candidates = [turns[k] for k in range(start, end) if fits[k]]
            if candidates:
                return min(candidates, key=lambda o: float(np.linalg.norm(goal + o - pos)))
        return offset

    def _blocked(self) -> Optional[np.ndarray]:
        """Return the echo memory's inflated occupancy now (None before the first tick)."""
        m = self.m
        return m.echo_map.blocked(self._now_s) if m.echo_map is not None else None

    def _dock_centre(self, goal: np.ndarray, reach_m: float) -> np.ndarray:
        """
        Return where the object centre should come to rest: the goal, or beside it.

        The leader stands ``reach_m`` from the object centre (an end partner as far on the
        other side). Where the formation fits around the goal in no band of headings
        :data:`DOCK_BAND_DEG` wide (so that the 15-degree turns of :meth:`_fitting_offset`
        land in it, with room to spare), the nearest centre at most ``dock_shift_max_m`` off
        the goal where it does (rings 0.1 m apart, 16 directions) is the rest instead, within
        the goal's tolerance. A goal 1.5 m from two walls and a 3.6 m long team
        (a three-carrier team): no heading fits, the leader pressed toward
        a place in the corner until it reported blocked, the object 1 m off the goal. A band
        only 5 degrees wide is missed by the turns as often as
        hit: the leader's target jumped 2.3 m between a place in it and one outside the area,
        a dozen times in 12 s. Worked out once a second (the echo memory changes slowly).
        """
        m, p = self.m, self.params
        key = (float(goal[0]), float(goal[1]), round(reach_m, 1))
        if m.dock_fit is not None and m.dock_fit[1] == key and \
                0.0 <= self._now_s - m.dock_fit[0] < 1.0:
            return np.array(m.dock_fit[2])
        centres = [goal]
        if p.dock_shift_max_m > 0.0:
            radii = list(np.arange(1, int(p.dock_shift_max_m / 0.1 + 1e-9) + 1) * 0.1)
            if not radii or radii[-1] < p.dock_shift_max_m - 1e-9:
                radii.append(p.dock_shift_max_m)
            angles = np.arange(16) * math.pi / 8.0
            ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)
            centres += [goal + r * u for r in radii for u in ring]
        fits = self._heading_fits(np.array(centres), reach_m)
        band = fits.copy()
        for k in range(1, int(round(DOCK_BAND_DEG / (360.0 / HEADINGS))) + 1):
            band &= np.roll(fits, -k, axis=1)
        fitting = band.any(axis=1)
        dock = centres[int(np.argmax(fitting))] if fitting.any() else goal
        m.dock_fit = (self._now_s, key, (float(dock[0]), float(dock[1])))
        return np.array(dock)

    def _heading_fits(self, centres: np.ndarray, reach_m: float) -> np.ndarray:
        """
        Return where the team fits about each object centre, bool (n centres, HEADINGS).

        Heading k (of :data:`HEADINGS` around the circle) fits where the leader's place
        ``reach_m`` from the centre that way, and an end partner's opposite, are inside the
        area and off remembered echoes.
        """
        angles = np.arange(HEADINGS) * 2.0 * math.pi / HEADINGS
        arm = reach_m * np.stack([np.cos(angles), np.sin(angles)], axis=1)
        blocked = self._blocked()
        free = self._places_free(centres[:, None, :] + arm[None, :, :], blocked)
        if not self.m.grasp_interior:
            free &= self._places_free(centres[:, None, :] - arm[None, :, :], blocked)
        return free

    def _standoff(self, pos: Optional[np.ndarray] = None) -> np.ndarray:
        """
        Return where the platform stands to grasp.

        Beyond an end along the object's axis; for a point between the ends (N >= 3 carriers)
        across the axis, on the side of the robot (chosen once per approach from ``pos``, so
        the straight way never crosses the object).
        """
        m = self.m
        gp = np.array(m.grasp_point)
        centre = np.array(m.object_centre) if m.object_centre is not None else None
        out = _unit(gp - centre) if centre is not None else np.zeros(2)
        if (m.grasp_interior or not out.any()) and m.object_axis is not None:
            normal = np.array([-m.object_axis[1], m.object_axis[0]])
            if m.approach_side is None and pos is not None:
                m.approach_side = 1.0 if float(normal @ (pos - gp)) >= 0.0 else -1.0
            out = normal * (m.approach_side or 1.0)
        if not out.any():
            out = np.array([-1.0, 0.0])
        return gp + self._standoff_m() * out

    def _standoff_m(self) -> float:
        """Return how far beyond its end a platform stands: ``standoff_m`` or the arm's reach."""
        o = self.m.ee_offset_base
        return self.params.standoff_m or (float(np.linalg.norm(o)) if o is not None else 0.0)

    def _approach_via(self, t: float, pos: np.ndarray, standoff: np.ndarray) -> np.ndarray:
        """
        Return where the platform heads to reach ``standoff`` without touching the object.

        The object lies on the floor (an obstacle the perception masks): when the straight way
        passes closer than ``approach_clearance_m`` to it, go first beside the end, on the
        robot's side of the object axis; when the way there passes too close as well (the
        robot starts beyond the other end), beside the other end before that.
        """
        m, p = self.m, self.params
        if m.approach_via:
            head = np.array(m.approach_via[0])
            left = float(np.linalg.norm(head - pos))
            m.via_progress.update(t, left, p.min_progress_m)
            # reached within half the standoff tolerance: the margins here are tenths of a
            # metre (the platform 0.3 m off the point beside the end touched the bar). Or
            # within the tolerance and no nearer for half progress_window_s (before the
            # avoidance gives up on the approach): an obstacle's repulsion holds the
            # platform there (0.26 m off the point beside its standoff, a crate's echoes
            # 0.9 m away bending the soft reference 0.4 m: without this test it stands there
            # until the time limit)
            held_off = left <= p.standoff_reached_m and \
                m.via_progress.stalled(t, 0.5 * p.progress_window_s)
            if left > 0.5 * p.standoff_reached_m and not held_off:
                return head
            m.approach_via = m.approach_via[1:]
            m.via_progress.reset(t)
            if m.approach_via:
                return np.array(m.approach_via[0])
            m.approach_via, m.approach_final = None, True   # beside the end: then straight
            return standoff
        if m.object_centre is None or m.grasp_point is None or m.grasp_interior:
            return standoff     # an interior point's standoff is on the robot's side
        gp, centre = np.array(m.grasp_point), np.array(m.object_centre)
        far = 2.0 * centre - gp
        gap = float(np.linalg.norm(standoff - gp))
        # a way ending at the standoff comes as close as the standoff is: only a way passing
        # closer than that (or than the clearance) goes round. 2 % of slack for the estimate
        # of the object's pose moving between ticks; with 10 % a way passed the end 0.54 m
        # off, 0.19 m between the platform's edge and the bar's: close enough to touch a
        # bar on the floor while approaching its end
        if _segment_gap(pos, standoff, gp, far) >= min(p.approach_clearance_m, 0.98 * gap):
            return standoff
        out = _unit(gp - centre)
        if not out.any():
            return standoff
        normal = np.array([-out[1], out[0]])
        side = 1.0 if float(normal @ (pos - centre)) >= 0.0 else -1.0
        lateral = side * (p.approach_clearance_m + 0.1) * normal
        # beside the standoff (as far beyond the end as it): the last leg is square to the
        # axis, beyond the end all along
        via = gp + gap * out + lateral
        route = [via]
        if _segment_gap(pos, via, gp, far) < p.approach_clearance_m:
            route.insert(0, far - gap * out + lateral)
        m.approach_via = tuple((float(v[0]), float(v[1])) for v in route)
        m.via_progress.reset(t)
        return route[0]

    def _formation_theta(self, percept: PerceptionSnapshot) -> Optional[float]:
        """Return the heading keeping the platform's place relative to the carried object."""
        m = self.m
        obj = self._object(percept, m.object_id)
        if obj is None:
            return m.theta_d
        yaw = float(obj.pose[2])
        if m.carry_yaw is None or m.theta_d is None:
            m.carry_yaw = (yaw, m.theta_d if m.theta_d is not None else percept.pose[2])
            m.formation_yaw, m.formation_t = yaw, self._now_s
        # the object's yaw low-passed (formation_tau_s): the detections come in steps (5 Hz)
        # and late, and a carrier turning with every step swings its platform about its end
        # effector, which turns the object again (the formation oscillated, 0-30 N, ~1.5 s)
        dt = max(0.0, self._now_s - m.formation_t)
        m.formation_t = self._now_s
        tau = self.params.formation_tau_s
        gain = 1.0 if tau <= 0.0 else min(1.0, dt / tau)
        m.formation_yaw = m.formation_yaw + gain * wrap(yaw - m.formation_yaw)
        return m.carry_yaw[1] + wrap(m.formation_yaw - m.carry_yaw[0])

    def _map_echoes(self, percept: PerceptionSnapshot) -> Tuple[Tuple[float, float], ...]:
        """Return the echoes for the echo memory: while carrying, without the partners."""
        m, p = self.m, self.params
        if m.state not in ('grasp', 'carry', 'comply') or p.carry_mask_m <= 0.0 or \
                not percept.echoes:
            return percept.echoes
        obj = self._object(percept, m.object_id)
        if obj is None:
            return percept.echoes
        others = [g for k, g in enumerate(obj.grasp_points) if k != m.grasp_index]
        if not others:
            return percept.echoes
        keep = _beyond(np.asarray(percept.echoes, dtype=float), others, p.carry_mask_m)
        return tuple(e for e, kept in zip(percept.echoes, keep) if kept)

    def _target_distance(self, percept: PerceptionSnapshot) -> Optional[float]:
        target = self._base_target(percept, None)
        if target is None:
            return None
        pos = np.array(percept.pose[:2])
        state = self.m.avoid.resume if self.m.state == 'avoid' else self.m.state
        if state == 'approach' and self.m.grasp_point is not None:
            ee_left = float(np.linalg.norm(np.array(percept.ee) - np.array(self.m.grasp_point)))
            if not self.m.approach_via:
                return ee_left
            # round the object on the floor: progress is along the way points (the end
            # effector may not get nearer the end meanwhile)
            way = [pos] + [np.array(v) for v in self.m.approach_via] + [target]
            return float(sum(np.linalg.norm(b - a) for a, b in zip(way[:-1], way[1:]))) + \
                float(np.linalg.norm(target - np.array(self.m.grasp_point)))
        planned = (state in PLANNED and self.params.plan_paths) or (
            state == 'carry' and self.params.carry_plan)
        if planned and self.m.keeper is not None:
            rest = self.m.keeper.remaining_length(pos)
            if rest is not None:
                return rest   # progress along the kept path (a detour is progress)
        return float(np.linalg.norm(target - pos))

    # ------------------------------------------------------------------ avoidance
    def _check_progress(self, t: float, percept: PerceptionSnapshot) -> None:
        m, p = self.m, self.params
        if m.state == 'fix_target':
            pos = np.array(percept.pose[:2])
            if np.linalg.norm(pos - np.array(p.goal_xy)) <= p.goal_tolerance_m:
                self._go(t, 'done', 'target reached')
                m.at_target = True
                return
        dist = self._target_distance(percept)
        if dist is None:
            return
        m.progress.update(t, dist, p.min_progress_m)
        near = dist < 2.0 * p.goal_tolerance_m
        if m.state == 'carry':
            # a carrying leader does not manoeuvre alone with the object (no avoidance
            # here): the carry reference says when it is blocked (its way goes back through
            # the partners, or it is parked at its place short of the goal) and the team
            # switches roles
            m.at_target = near
            return
        if near or not m.progress.stalled(t, p.progress_window_s):
            return
        a = m.avoid
        a.resume = m.state
        a.hit_xy = tuple(percept.pose[:2])
        a.hit_dist_m = dist
        a.cycles += 1
        if m.state == 'search' and a.cycles > p.max_avoid_cycles:
            self._next_waypoint(t, 'unreachable')
            return
        target = self._base_target(percept, None)
        pos = np.array(percept.pose[:2])
        a.side = self._choose_side(percept, target - pos) if a.cycles % 2 == 1 else -a.side
        close = percept.closest_range_m is not None and \
            percept.closest_range_m < p.reposition_range_m
        level = 'reposition' if close else 'around'
        self._go(t, 'avoid', f'no progress toward the target for {p.progress_window_s} s: '
                 + level)
        self._set_level(t, level, percept)

    def _choose_side(self, percept: PerceptionSnapshot, to_target: np.ndarray) -> int:
        """Follow the boundary on the side whose tangent points most toward the target."""
        b = percept.closest_bearing_rad
        if b is None:
            return 1
        toward = np.array([math.cos(b), math.sin(b)])
        left = np.array([-toward[1], toward[0]])
        return 1 if float(left @ to_target) >= 0.0 else -1

    def _set_level(self, t: float, level: str, percept: PerceptionSnapshot) -> None:
        a, p = self.m.avoid, self.params
        a.level, a.since_s = level, t
        self.m.path, self.m.path_t = None, -math.inf
        self.m.progress.reset(t)
        self.m.ref_xy = None
        pos = np.array(percept.pose[:2])
        if level == 'reposition':
            b = percept.closest_bearing_rad or 0.0
            a.target = tuple(pos - p.reposition_m * np.array([math.cos(b), math.sin(b)]))
        elif level == 'safe_point':
            a.target = self._safe_point(pos)
        else:
            a.target = None
        self.m.reason = f'avoid: {level}'

    def _safe_point(self, pos: np.ndarray) -> Tuple[float, float]:
        """Pick a remembered, clear track point far from where the robot got stuck."""
        m, p = self.m, self.params
        hit = np.array(m.avoid.hit_xy)
        best, best_d = None, -1.0
        for _, x, y, clearance in m.track:
            if clearance < p.safe_clearance_m:
                continue
            d = math.hypot(x - hit[0], y - hit[1])
            if d >= p.safe_point_min_m and (best is None or d < best_d or best_d < 0):
                # the nearest safe point beyond the minimal distance: short detour
                if best is None or d < best_d:
                    best, best_d = (x, y), d
        if best is None:
            # no safe point remembered: the farthest remembered point
            for _, x, y, _c in m.track:
                d = math.hypot(x - hit[0], y - hit[1])
                if d > best_d:
                    best, best_d = (x, y), d
        return best if best is not None else (float(pos[0]), float(pos[1]))

    def _avoid_step(self, t: float, percept: PerceptionSnapshot) -> None:
        m, p = self.m, self.params
        a = m.avoid
        pos = np.array(percept.pose[:2])
        elapsed = t - a.since_s
        if a.level in ('reposition', 'safe_point'):
            reached = np.linalg.norm(pos - np.array(a.target)) <= p.goal_tolerance_m
            limit = p.reposition_timeout_s if a.level == 'reposition' else p.safe_point_timeout_s
            if reached or elapsed > limit:
                if a.level == 'reposition':
                    self._set_level(t, 'around', percept)
                else:
                    a.side = -a.side
                    self._resume(t, 'safe point reached' if reached else 'safe point timed out')
            return
        # going around
        target = self._base_target(percept, None)
        if target is None:
            self._resume(t, 'no target')
            return
        dist = float(np.linalg.norm(target - pos))
        mapped_free = m.echo_map is None or m.echo_map.line_free(t, pos, target)
        if self._way_free(percept, target) and mapped_free and (
                dist < a.hit_dist_m - p.leave_margin_m or m.path is not None):
            self._resume(t, 'way to the target is free')
            return
        if m.echo_map is not None and m.keeper is not None:
            m.path = m.keeper.update(t, m.echo_map, pos, target)
            m.path_t = m.keeper.t
        if elapsed > p.around_timeout_s or self._around_stalled(t, pos):
            self._set_level(t, 'safe_point', percept)

    def _around_stalled(self, t: float, pos: np.ndarray) -> bool:
        """Return whether the robot has not moved for a progress window while going around."""
        p = self.params
        recent = [(s, x, y) for s, x, y, _ in self.m.track if t - s <= p.progress_window_s]
        if t - self.m.avoid.since_s < p.progress_window_s:
            return False
        if not recent:
            return True   # no track point added: moved less than the spacing
        xs = np.array([[x, y] for _, x, y in recent])
        span = float(np.max(np.linalg.norm(xs - pos, axis=1)))
        return span < p.min_progress_m

    def _way_free(self, percept: PerceptionSnapshot, target: np.ndarray) -> bool:
        pos = np.array(percept.pose[:2])
        d = target - pos
        dist = float(np.linalg.norm(d))
        if dist < 1e-6:
            return True
        bearing = math.atan2(d[1], d[0])
        n = len(percept.sector_ranges)
        k = sector_of(bearing, n)
        need = min(dist, percept.free_range_m)
        return all(percept.sector_ranges[(k + j) % n] > need for j in (-1, 0, 1))

    def _resume(self, t: float, reason: str) -> None:
        a = self.m.avoid
        state = a.resume
        a.level, a.target = 'reflex', None
        self._go(t, state, 'avoid done: ' + reason)

    def _remember(self, t: float, percept: PerceptionSnapshot) -> None:
        m, p = self.m, self.params
        x, y = percept.pose[:2]
        clearance = percept.closest_range_m if percept.closest_range_m is not None else math.inf
        if not m.track or math.hypot(x - m.track[-1][1], y - m.track[-1][2]) >= \
                p.history_spacing_m:
            m.track.append((t, x, y, clearance))
        while m.track and t - m.track[0][0] > p.history_s:
            m.track.popleft()

    # ------------------------------------------------------------------ reference
    def _hold(self, percept: PerceptionSnapshot) -> ReferenceOut:
        ee = percept.ee if percept.ee is not None else percept.pose[:2]
        return ReferenceOut(mode='idle', x_d=(float(ee[0]), float(ee[1])))

    def _reference(self, t: float, percept: PerceptionSnapshot,
                   assignment: Optional[Assignment]) -> ReferenceOut:
        m, p = self.m, self.params
        mode = p.control_mode
        ee = np.array(percept.ee)
        pos = np.array(percept.pose[:2])
        if m.state == 'release' and m.release_back is not None:
            return self._track_base(t, percept, np.array(m.release_back[1]),
                                    p.approach_speed_mps, mode, None)
        if m.state in ('done', 'at_end', 'grasp', 'release', 'idle', 'stopped'):
            hold = np.array(m.grasp_point) if m.state in ('at_end', 'grasp') and \
                m.grasp_point is not None else (m.ref_xy if m.ref_xy is not None else ee)
            if m.state in ('done', 'idle', 'stopped'):
                hold = m.ref_xy if m.ref_xy is not None else ee
            m.ref_xy = np.array(hold, dtype=float)
            return ReferenceOut(mode=mode, x_d=tuple(m.ref_xy), theta_d=self._theta(percept),
                                base_offset=self._base_offset(percept))
        if m.state == 'comply':
            # a fixed anchor (the end effector when complying started) that the controller's
            # admittance moves with the wrist force; the platform keeps its place relative to
            # the object (formation: heading turns with the object's yaw)
            if m.ref_xy is None:
                m.ref_xy = ee.copy()
            m.theta_d = self._formation_theta(percept)
            return ReferenceOut(mode='comply', x_d=(float(m.ref_xy[0]), float(m.ref_xy[1])),
                                theta_d=self._theta(percept),
                                base_offset=self._base_offset(percept))
        # a moving state: where the end effector should go
        if m.state == 'avoid':
            base_goal, speed = self._avoid_base_goal(percept)
            return self._track_base(t, percept, base_goal, speed, mode, None)
        elif m.state == 'approach' and m.grasp_point is not None:
            ee_target = np.array(m.grasp_point)
            standoff = self._standoff(pos)
            dist = float(np.linalg.norm(ee_target - ee))
            speed = p.approach_speed_mps if dist < p.approach_radius_m else p.cruise_speed_mps
            heading = math.atan2(ee_target[1] - standoff[1], ee_target[0] - standoff[0])
            if not m.approach_final and \
                    float(np.linalg.norm(standoff - pos)) <= p.standoff_reached_m:
                m.approach_final = True
            m.theta_d = heading
            if m.approach_via is not None or not m.approach_final:
                # the platform first to its standoff (around the object lying on the floor),
                # only then the end effector to the end. The platform's own reference: turning
                # to the grasp heading on the way, the platform turns about its centre and the
                # arm swings around it (tracking the end effector, the platform swung around
                # it: a robot starting 0.6 m from a bar, its arm over it, grazed the bar
                # turning 1.5 rad to its heading)
                goal = self._approach_via(t, pos, standoff)
                if m.approach_via is not None or not m.approach_final:
                    return self._track_base(t, percept, goal, speed, mode, standoff)
            return self._track(t, percept, ee_target, speed, mode, standoff)
        else:
            base_target = self._base_target(percept, assignment)
            if base_target is None:
                return ReferenceOut(mode=mode, x_d=(float(ee[0]), float(ee[1])),
                                    theta_d=m.theta_d)
            speed = p.carry_speed_mps if m.state == 'carry' else p.cruise_speed_mps
            if m.state == 'carry':
                # the leader: a planned way to the goal for its platform, the arm placement
                # turning with the object (formation), slow near echoes
                m.theta_d = self._formation_theta(percept)
                back = self._partners_side(percept)
                # at its place with the transport still on (the object short of the goal:
                # the team arrived askew) for twice the progress window: blocked, the lead
                # changes hands (the team's progress is the negotiation's: it releases at
                # the goal)
                window = 2.0 * p.progress_window_s
                if float(np.linalg.norm(base_target - pos)) > 2.0 * p.goal_tolerance_m:
                    m.parked_since_s = None
                elif m.parked_since_s is None:
                    m.parked_since_s = t
                m.carry_stalled = m.parked_since_s is not None and \
                    t - m.parked_since_s > window
                if m.carry_stalled:
                    m.reason = 'at its place but the object is not at the goal: blocked'
                goal = self._delivery_goal(assignment)
                to_goal_m = math.inf if m.object_centre is None or goal is None else float(
                    np.linalg.norm(np.array(m.object_centre) - goal))
                # steering onto the goal, the object itself must come closer to it. Near a
                # wall the steer place turns to fit (see _fitting_offset) and the leader can
                # rest there, or press toward it, with the far end still off the line: a
                # trailer is not backed into place, the partner at the other end leads
                # instead (the "parked" test above misses this: the turned place jumps by
                # 15-degree steps, and a pressed leader never reaches it)
                if to_goal_m <= p.dock_radius_m:
                    m.dock_progress.update(t, to_goal_m, p.min_progress_m)
                    if m.dock_progress.stalled(t, window):
                        m.carry_stalled = True
                        m.reason = (f'steering: the object came no closer to the goal for '
                                    f'{window:g} s: blocked')
                else:
                    m.dock_progress.reset(t)
                if m.lead_out_pending and (math.isinf(to_goal_m) or to_goal_m <= p.lead_out_m):
                    # close to the goal, leading away would undo the transport: the new
                    # leader goes for the goal at once
                    m.lead_out_pending = False
                refused = None
                if m.shared_pending and back is not None:
                    refused = self._take_shared_way(t, percept, back)
                if m.shared_way is not None:
                    via = self._shared_via(t, percept, back)
                    if via is not None:
                        return self._track_base(t, percept, via,
                                                speed * self._speed_ratio(percept), mode,
                                                base_target)
                if m.lead_out_pending and back is not None:
                    out = self._lead_out_point(pos, back)
                    m.lead_out, m.lead_out_pending = (float(out[0]), float(out[1])), False
                    m.led_out = True
                    m.lead_out_progress.reset(t)
                    note = f' ({refused})' if refused else ''
                    m.reason = f'new leader: out {p.lead_out_m} m away from the partners ' \
                        f'first{note}'
                if m.lead_out is not None:
                    left = float(np.linalg.norm(np.array(m.lead_out) - pos))
                    m.lead_out_progress.update(t, left, p.min_progress_m)
                    if left <= p.standoff_reached_m:
                        m.lead_out = None
                        m.handing_back = p.hand_back_after_lead_out
                    elif m.lead_out_progress.stalled(t, p.progress_window_s):
                        # the way out is blocked (a wall, the world's edge: the point 3 m out
                        # may lie beyond it): the lead-out ends and the leader plans to the
                        # goal. Before, nothing ended it and no blocked was reported: the team
                        # stood for the rest of the run (leader_blocked, 5 seeds of 18)
                        m.lead_out = None
                        m.handing_back = p.hand_back_after_lead_out
                        m.reason = 'the way out is blocked: leading to the goal'
                if m.lead_out is not None:
                    goal = self._via(t, pos, np.array(m.lead_out)) if p.carry_plan \
                        else np.array(m.lead_out)
                    return self._track_base(t, percept, goal, speed * self._speed_ratio(percept),
                                            mode, base_target)
                if m.handing_back:
                    m.carry_stalled = True
                    m.reason = 'led the team out: the lead goes back to the partner'
                    m.base_ref = pos.copy()
                    return self._track_base(t, percept, pos, 0.0, mode, base_target)
                # close to the goal the way is the short straight steer (a grid path's first
                # step, 45-degree quantised, read as going back through the partners)
                docking = to_goal_m <= p.dock_radius_m
                # (built when the keeper replans, once a second: it is a grid mask)
                band = (lambda: self._team_band(percept, back)) \
                    if m.around_team and back is not None else None
                goal = self._via(t, pos, base_target, band) if p.carry_plan and not docking \
                    else base_target
                way = goal - pos
                far = float(np.linalg.norm(base_target - pos)) > p.slow_down_m
                # with hysteresis (0.3 in cosine): a way grazing the threshold must not make
                # the leader stop and go tick by tick
                limit = p.carry_back_cos - (0.3 if m.carry_backward else 0.0)
                m.carry_backward = bool(
                    far and back is not None
                    and float(np.linalg.norm(way)) > 1e-6 and float(_unit(way) @ back) > limit)
                m.way_out = self._way_to_share(pos, base_target) if m.carry_backward else ()
                # (not while docking: the steer line there is the trailer's own way in)
                swing = self._swing(t, percept, way, back) if m.carry_backward and \
                    not docking else None
                m.swinging = swing is not None
                if swing is not None:
                    m.way_out = ()
                    m.reason = 'the way goes back along the object at an angle: swinging ' \
                        'the team about its far end toward it'
                    return self._track_base(t, percept, swing,
                                            speed * self._speed_ratio(percept), mode,
                                            base_target)
                # (a pair only, as the straddle check: not measured with a middle carrier)
                if m.carry_backward and not docking and not m.around_team and \
                        assignment is not None and len(assignment.partners) == 1 and \
                        self._around_team(way, back):
                    goal = self._via(t, pos, base_target, self._team_band(percept, back))
                    way = goal - pos
                    m.carry_backward = bool(float(np.linalg.norm(way)) > 1e-6 and float(
                        _unit(way) @ back) > p.carry_back_cos)
                    m.way_out = self._way_to_share(pos, base_target) if m.carry_backward \
                        else ()
                if m.carry_backward:
                    # the way goes back through the partners: hold (do not push them), report
                    # blocked; the partner on that side, whose way it is, takes the lead (and
                    # is told this way: way_out)
                    m.carry_stalled = True
                    m.reason = 'the way to the goal goes back through the partners: holding'
                    m.base_ref = pos.copy()
                    return self._track_base(t, percept, pos, 0.0, mode, base_target)
                # (a pair only: a middle carrier stands beside the object, outside the band)
                if not docking and back is not None and assignment is not None and \
                        len(assignment.partners) == 1:
                    out = self._straddle(t, percept, goal, back)
                    if out is not None:
                        return self._track_base(t, percept, out,
                                                speed * self._speed_ratio(percept), mode,
                                                base_target)
                if not m.carry_stalled:
                    m.reason = 'steering the object onto the goal' if docking else \
                        'leading to the goal' + (' (planned around the team)'
                                                 if m.around_team else '')
                speed *= self._speed_ratio(percept)
                return self._track_base(t, percept, goal, speed, mode, base_target)
            if m.state in PLANNED:
                goal = self._via(t, pos, base_target)
                self._heading(percept, goal - pos)
                speed *= self._speed_ratio(percept)
                return self._track_base(t, percept, goal, speed, mode, base_target)
            d = base_target - pos
            heading = self._heading(percept, d)
            ee_target = base_target + self._offset_world(heading)
            return self._track(t, percept, ee_target, speed, mode, base_target)
        return self._track(t, percept, ee_target, speed, mode, None)

    def _lead_out_point(self, pos: np.ndarray, back: np.ndarray) -> np.ndarray:
        """
        Return where a new leader leads the team out to: ``lead_out_m`` away from the partners.

        Straight away from them (``-back``) while that way stays in free space (inside the
        area margin ``map_inflate_m``, off the remembered echoes, sampled every
        ``map_resolution_m``; a start inside the margin is left first); else the smallest
        turn (15 degree steps, up to ``lead_out_turn_deg`` either side) whose way stays free
        for ``lead_out_m``; else the longest free way of those, to where it stops being free
        (ties to the smaller turn). The old leader comes out of what blocked it only as far
        as the team is led: when the point straight out lies outside the area margin (or
        beyond the world's edge), a lead-out that goes straight stalls against the wall after
        about 2 m, and the old leader, still in the pen's mouth, is swung into the pen's wall
        as the new one leads round it (or, in a corner, pushed into the walls). Falls back to
        the point straight out when no way is free at all.
        """
        p = self.params
        away = -np.asarray(back, dtype=float)
        straight = pos + p.lead_out_m * away
        step = p.map_resolution_m
        count = max(1, int(math.ceil(p.lead_out_m / step)))
        lengths = np.minimum(np.arange(1, count + 1) * step, p.lead_out_m)
        turns = _turns(away)[:1 + 2 * int(p.lead_out_turn_deg // 15.0 + 1e-9)]
        free = self._places_free(pos + lengths[None, :, None] * turns[:, None, :],
                                 self._blocked())
        best, best_length = None, 0.0
        for k, row in enumerate(free):
            start = int(np.argmax(row)) if row.any() else len(row)
            stop = start + (int(np.argmin(row[start:])) if not row[start:].all()
                            else len(row) - start)
            length = float(lengths[stop - 1]) if stop > start else 0.0
            if length >= p.lead_out_m - 1e-9:
                return pos + p.lead_out_m * turns[k]
            if length > best_length + 1e-9:
                best, best_length = k, length
        return straight if best is None else pos + best_length * turns[best]

    def _swing(self, t: float, percept: PerceptionSnapshot, way: np.ndarray,
               back: np.ndarray) -> Optional[np.ndarray]:
        """
        Return where a leader whose way goes back at an angle heads to swing the team, or None.

        ``m.swinging`` says whether it swung on the previous tick (the caller sets it).

        The carriers are pins on the object and a complying partner moves only with the force
        along it (the team is a towed trailer): a leader moving across the object's axis turns
        the object about the far end and pushes nobody. So a leader whose way points back
        along the object at an angle (cosine to the partners' side between ``carry_back_cos``
        and ``swing_cos``) moves across the axis on its way's side until its way no longer
        points back (``carry_back_cos`` less the hysteresis), then leads along it. Only where
        the first ``swing_check_m`` of the arc about the far end is free in its echo memory
        and inside the area, and while the way turns: a swing whose cosine has come down by
        less than ``SWING_MIN_PROGRESS`` over ``progress_window_s`` stops, and the leader
        holds for another window (the lead changes hands). Straight back (cosine above
        ``swing_cos``) it holds: that is the way through the partner, which a carrier that
        does not see what blocks its partner plans (leader_blocked: the carrier at the pen's
        mouth plans round the pen 39 degrees back along the object, the other straight
        through the pen; each held in turn). Except with ``swing_straight``, once the lead
        has changed hands and the carriers share their echoes: then both see the pen, and
        both ways go back through the partner after the lead-out (each would hold in turn
        to the time limit); the team must turn, and the
        leader swings to its way's side, or (its way straight back) to the side whose arc is
        free.
        """
        m, p = self.m, self.params
        c = float(_unit(way) @ back)
        straight = p.swing_straight and p.share_echoes_s > 0.0 and p.share_echoes_plan and \
            m.took_over
        if (c >= p.swing_cos and not straight) or p.swing_cos <= p.carry_back_cos or \
                t - m.swing_refused_s < p.progress_window_s:
            return None
        across = way - (way @ back) * back
        normal = np.array([-back[1], back[0]])
        first = _unit(across) if float(np.linalg.norm(across)) > 1e-9 else None
        if c < p.swing_cos:
            if first is None:
                return None
            sides = [first]
        elif m.swinging and m.swing_side is not None:
            sides = [m.swing_side * normal]      # straight back: the side chosen first
        else:
            first = normal if first is None else first
            sides = [first, -first]              # straight back: its way's side, or the other
        if not m.swinging:
            m.swing_progress.reset(t)
        m.swing_progress.update(t, c, SWING_MIN_PROGRESS)
        if m.swinging and m.swing_progress.stalled(t, p.progress_window_s):
            m.swing_refused_s = t
            return None
        pos = np.array(percept.pose[:2], dtype=float)
        far, reach = self._far_carrier(percept, back)
        if reach < 1e-6:
            return None
        blocked = self._blocked()
        for across in sides:
            # the arc about the far end, from here, on that side
            r = pos - far
            turn = 1.0 if r[0] * across[1] - r[1] * across[0] >= 0.0 else -1.0
            arc = [pos]
            for a in np.arange(0.1, p.swing_check_m + 1e-9, 0.1) / reach:
                ca, sa = math.cos(turn * a), math.sin(turn * a)
                arc.append(far + np.array([ca * r[0] - sa * r[1], sa * r[0] + ca * r[1]]))
            if all(self._place_free(q, blocked) for q in arc[1:]) and (
                    m.echo_map is None or all(m.echo_map.line_free(t, a, b, blocked)
                                              for a, b in zip(arc[:-1], arc[1:]))):
                m.swing_side = 1.0 if float(across @ normal) >= 0.0 else -1.0
                return pos + across * (p.slow_down_m + p.lead_max_m)
        return None

    def _around_team(self, way: np.ndarray, back: Optional[np.ndarray]) -> bool:
        """
        Return whether a leader about to hold starts planning around its own team (and does).

        The echo memory has no cells for the team itself (its partners' echoes are masked),
        so a planned way may run back along the object, beside it, through where the partner
        stands (in leader_blocked, after the lead-out the carrier at the pen's mouth plans
        straight back along the object, 0.3 m off it, round the pen's nearer wall end; its
        swing toward that side finds the wall end on its arc, so it holds, the other
        carrier's way goes straight back through it, and the two hold in turn to the time
        limit). Once the lead has changed hands in the
        transport, a leader whose way goes back at an angle (cosine below ``swing_cos``) and
        that did not swing plans again with the cells within ``team_keep_off_m`` of the
        object (its end effector to the far carrier) taken as echo cells (inflated by
        ``map_inflate_m`` like any), and keeps doing so for the rest of its lead (the keeper's
        old path is dropped). Before the first change of leader, and straight back, it holds
        as before: that is the way out through the partner, which a blocked leader hands over
        (the role switch; the leader closed in by the pen planned out of its mouth at an
        angle, and planning around the team sent it into the pen's walls). Nor in the lead
        that began with this robot's lead-out (unless ``around_team_after_lead_out``): out
        of the corner the lead-out ended in, the new leader went round the team and pushed
        the old leader, still at the pen's mouth, back into the pen's side wall
        (a stalled lead-out in leader_blocked); holding, it hands the lead back. For a
        pair of carriers only (the caller). True when it starts.
        """
        m, p = self.m, self.params
        if m.led_out and not p.around_team_after_lead_out:
            return False
        if p.team_keep_off_m <= 0.0 or not p.carry_plan or back is None or \
                not m.took_over or m.keeper is None or not p.plan_paths or \
                float(np.linalg.norm(way)) < 1e-6 or float(_unit(way) @ back) >= p.swing_cos:
            return False
        m.around_team = True
        m.keeper.clear()
        return True

    def _team_band(self, percept: PerceptionSnapshot, back: np.ndarray) -> np.ndarray:
        """Return the cells within ``team_keep_off_m`` of the object (to the far carrier)."""
        far, _ = self._far_carrier(percept, back)
        ee = np.array(percept.ee, dtype=float)
        return self.m.echo_map.zone_mask([(ee, far, self.params.team_keep_off_m)])

    def _straddle(self, t: float, percept: PerceptionSnapshot, goal: np.ndarray,
                  back: np.ndarray) -> Optional[np.ndarray]:
        """
        Return where a leader heads instead of ``goal`` so the object straddles nothing, or None.

        The object and the carrier at its far end trail the leader like a towed trailer. A
        leader that turns round an obstacle's end before the trailer is clear of it drags the
        object across the obstacle and its partner into it (leader_blocked: the carrier
        outside the pen's mouth led round the pen's side while its partner was still inside,
        the object ended across the side wall and the team pressed against the pen for the
        rest of the run). So where the band (``straddle_half_width_m`` each side: the
        partner's platform) from the leader's place ``straddle_check_m`` along its way to the
        far carrier crosses a remembered echo (the echo cells, not inflated) while the band
        from where it stands does not, the leader first pulls the team straight away from its
        partners, along the object, where that place is free and the object stays clear; with
        no room for that it leads along its way as before. (Holding there instead, the
        carriers would hold in turn and deadlock in leader_blocked, the robot inside the pen
        finding no room to pull, the other its way back through it.) Once it has pulled,
        it leads along its way only when the band is clear ``STRADDLE_HYSTERESIS`` times as
        far ahead.
        The band is checked against this robot's echo memory and, with shared echoes kept
        apart (``share_echoes_s`` above 0, not ``share_echoes_plan``), the echoes the partner
        saw in the last ``partner_echo_memory_s``: the wall the trailing carrier stands beside
        may be out of the leader's sonar range (leader_blocked: after the lead-out the new
        leader turned round the end of the pen's side wall, almost 3 m away, while the old
        leader was still behind it, and the object was dragged across it).
        None: the way keeps the object clear, the check is off, or the object already
        straddles an echo (then nothing here mends it). For a pair of carriers only (the
        caller): a middle carrier stands beside the object, outside the band, and a team of
        three pulled back could put it against a pillar.
        """
        m, p = self.m, self.params
        was, m.straddling = m.straddling, False
        if p.straddle_check_m <= 0.0 or m.echo_map is None:
            return None
        pos = np.array(percept.pose[:2], dtype=float)
        step = goal - pos
        length = float(np.linalg.norm(step))
        if length < 1e-6:
            return None
        far, _ = self._far_carrier(percept, back)
        occ = m.echo_map.occupied(t)
        if m.partner_map is not None and not p.share_echoes_plan and p.share_echoes_s > 0.0:
            occ = occ | self._partner_map().occupied(t)    # what the far carrier sees too
        if not self._band_free(t, pos, far, occ):
            return None
        # with hysteresis: once it has pulled out, the way must be clear half as far again
        # before it leads along it (else it pulled and led by turns, tick by tick)
        reach = p.straddle_check_m * (STRADDLE_HYSTERESIS if was else 1.0)
        ahead = pos + step / length * min(length, reach)
        if self._band_free(t, ahead, far, occ):
            return None
        m.straddling = True
        out = pos - back * p.straddle_check_m
        blocked = m.echo_map.blocked(t)
        if self._place_free(out, blocked) and m.echo_map.line_free(t, pos, out, blocked) and \
                self._band_free(t, out, far, occ):
            m.reason = 'the way would put an obstacle between the partners: pulling the ' \
                'team straight out first'
            return out
        return None

    def _band_free(self, t: float, a: np.ndarray, b: np.ndarray, occ: np.ndarray) -> bool:
        """Return whether the band ``straddle_half_width_m`` about a-b crosses no echo cell."""
        d = b - a
        if not d.any():
            return self.m.echo_map.line_free(t, a, b, occ)
        n = _unit(np.array([-d[1], d[0]])) * self.params.straddle_half_width_m
        return all(self.m.echo_map.line_free(t, a + k * n, b + k * n, occ)
                   for k in (0.0, -1.0, 1.0))

    def _way_to_share(self, pos: np.ndarray, target: np.ndarray
                      ) -> Tuple[Tuple[float, float], ...]:
        """
        Return the first ``share_way_m`` of this leader's way to ``target``, from ``pos``.

        The kept path when there is one (else the straight line), resampled at least
        ``SHARED_WAY_STEP_M`` apart, at most ``MAX_WAY_POINTS`` (role_switch).
        """
        m, p = self.m, self.params
        if p.share_way_m <= 0.0:
            return ()
        kept = m.keeper is not None and p.carry_plan and m.keeper.target is not None and \
            math.hypot(m.keeper.target[0] - target[0], m.keeper.target[1] - target[1]) <= \
            p.map_resolution_m
        path = m.keeper.remaining(pos) if kept else None   # (a path to another target: no)
        pts = [tuple(map(float, w)) for w in path] if path else \
            [tuple(map(float, pos)), tuple(map(float, target))]
        out = [pts[0]]
        left = p.share_way_m
        for a, b in zip(pts[:-1], pts[1:]):
            seg = math.hypot(b[0] - a[0], b[1] - a[1])
            if seg >= left:
                s = left / seg if seg > 0.0 else 0.0
                out.append((a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])))
                break
            left -= seg
            if math.hypot(b[0] - out[-1][0], b[1] - out[-1][1]) >= SHARED_WAY_STEP_M:
                out.append(b)
        if len(out) > MAX_WAY_POINTS:
            keep = np.linspace(0, len(out) - 1, MAX_WAY_POINTS).round().astype(int)
            out = [out[k] for k in keep]
        return tuple((round(x, 3), round(y, 3)) for x, y in out) if len(out) >= 2 else ()

    def _far_carrier(self, percept: PerceptionSnapshot, back: np.ndarray
                     ) -> Tuple[np.ndarray, float]:
        """
        Return where the carrier at the far end of the object stands, and its distance.

        From this robot's own odometry and joints: its end effector, the object's length
        along ``back``, and a partner standing off its end as far as this robot does (the
        detector looks ahead, so behind a leader the object's detected pose goes stale).
        """
        pos = np.array(percept.pose[:2], dtype=float)
        ee = np.array(percept.ee, dtype=float)
        far = ee + (self.m.object_length_m + float(np.linalg.norm(ee - pos))) * back
        return far, float(np.linalg.norm(far - pos))

    def _take_shared_way(self, t: float, percept: PerceptionSnapshot, back: np.ndarray
                         ) -> Optional[str]:
        """
        Take the way the old leader handed over: lead the old leader along its own way.

        The old leader held because its way (planned on its own echo memory, which sees what
        blocked it) goes back through this robot. This robot now pulls it along that way:
        it heads for the way's point ahead of the old leader plus the team's length along the
        way's direction there, so the old leader, trailing, goes where it planned (a towed
        trailer follows its hitch; moving the way over to start here instead, the team did not
        translate with it and the trailer was dragged round the pen's corner). It is taken
        when the way starts away from this robot and the places it puts this robot are free in
        this robot's own echo memory: that is how the two memories agree. In the seeds that
        deadlocked (leader_blocked) the carrier inside the pen planned out of its mouth, the
        other, not seeing the pen, straight through it, and each held in turn (36 switches in
        400 s). Returns why the way was not taken (None: taken, or nothing to take).
        """
        m = self.m
        way, m.shared_pending = [tuple(map(float, w)) for w in m.shared_pending], ()
        arc = _arc_lengths(way)
        if len(way) < 2 or arc[-1] < 1e-6:
            return None
        if float(_direction(way, arc, 0.0) @ -back) < SHARED_WAY_COS:
            m.reason = 'the way handed over does not start away from this robot: not taken'
            return m.reason
        # the places over the team's length ahead (farther on the way turns, the team with it,
        # and the places are checked as it goes)
        _, reach = self._far_carrier(percept, back)
        places = [np.array(_along(way, arc, s)) + reach * _direction(way, arc, s)
                  for s in np.arange(0.0, min(arc[-1], reach) + 1e-9, SHARED_WAY_STEP_M)]
        if m.echo_map is not None:
            blocked = m.echo_map.blocked(t)
            if not all(m.echo_map.line_free(t, a, b, blocked)
                       for a, b in zip(places[:-1], places[1:])):
                m.reason = 'the way handed over is blocked here: not taken'
                return m.reason
        m.shared_way = way
        m.shared_progress.reset(t)
        m.lead_out_pending = False
        m.reason = f'new leader: pulling the old leader along its way ({arc[-1]:.1f} m)'
        return None

    def _shared_via(self, t: float, percept: PerceptionSnapshot, back: Optional[np.ndarray]
                    ) -> Optional[np.ndarray]:
        """
        Return where the platform heads for on the handed-over way, or None when it ends.

        It ends when the old leader is at its end, when it makes no progress for
        ``progress_window_s``, where this robot's own echo memory finds the next stretch
        blocked, and where the way turns away from the team's axis (cosine
        below ``SHARED_WAY_COS``): the old leader's way then goes forward for it, and the lead
        goes back to it (this robot's own way there holds, or leads if it is free).
        """
        m, p = self.m, self.params
        way = m.shared_way
        pos = np.array(percept.pose[:2], dtype=float)
        if back is None:
            return None
        far, reach = self._far_carrier(percept, back)
        arc = _arc_lengths(way)
        s = _project(way, arc, far)
        m.shared_progress.update(t, arc[-1] - s, p.min_progress_m)
        why = None
        if arc[-1] - s <= p.standoff_reached_m:
            why = 'the old leader is at the end of its way'
        elif m.shared_progress.stalled(t, p.progress_window_s):
            why = 'no progress along the way handed over'
        elif float(_direction(way, arc, s) @ -back) < SHARED_WAY_COS:
            why = 'the way handed over turns away from the team'
        if why is not None:
            m.shared_way = None
            m.reason = why + ': own way'
            return None
        ahead = min(s + p.path_lookahead_m, arc[-1])
        target = np.array(_along(way, arc, ahead)) + reach * _direction(way, arc, ahead)
        step = target - pos
        via = pos + _unit(step) * min(float(np.linalg.norm(step)), p.slow_down_m + p.lead_max_m)
        if m.echo_map is not None and not m.echo_map.line_free(t, pos, via):
            m.shared_way = None
            m.reason = 'the way handed over is blocked ahead: own way'
            return None
        return via

    def _partners_side(self, percept: PerceptionSnapshot) -> Optional[np.ndarray]:
        """
        Return the unit direction along the object toward the partners, or None.

        An end carrier stands beyond its end on the object's axis, so the object (and the
        partners) continue from its platform through its end effector: the direction comes
        from the robot's own odometry and joints. (The object's detected pose would go stale
        behind a leader facing the way: the detector looks ahead.) None for a carrier between
        the ends.
        """
        if self.m.grasp_interior or percept.ee is None:
            return None
        side = _unit(np.array(percept.ee, dtype=float) - np.array(percept.pose[:2], dtype=float))
        return side if side.any() else None

    def _via(self, t: float, pos: np.ndarray, target: np.ndarray,
             extra: Union[None, np.ndarray, Callable[[], np.ndarray]] = None) -> np.ndarray:
        """
        Return where the platform heads for now on the way to ``target``.

        The target itself when the way is straight (or ``plan_paths`` is off); else a point
        along the kept path (:class:`PathKeeper`: one way around the obstacles, kept until it
        is blocked or a clearly cheaper one appears), far enough ahead not to slow down.
        ``extra``: cells the plans made now take as echo cells (a leader's team), or a
        callable returning them (:meth:`PathKeeper.update`).
        """
        m, p = self.m, self.params
        if not p.plan_paths or m.keeper is None or m.echo_map is None:
            return target
        path = m.keeper.update(t, m.echo_map, pos, target, extra)
        if m.keeper.version != m.path_version:
            # another way: progress is measured along it from now on
            m.path_version = m.keeper.version
            m.progress.reset(t)
        if not path:
            return target
        rest = m.keeper.remaining_length(pos) or 0.0
        via = np.array(lookahead(path, pos, p.path_lookahead_m))
        return pos + _unit(via - pos) * min(rest, p.slow_down_m + p.lead_max_m)

    def _speed_ratio(self, percept: PerceptionSnapshot) -> float:
        """Return the speed fraction near echoes: slow down in a gap rather than stall."""
        p, r = self.params, percept.closest_range_m
        if r is None or p.slow_range_m <= 0.0:
            return 1.0
        return float(min(1.0, max(p.min_speed_ratio, r / p.slow_range_m)))

    def _heading(self, percept: PerceptionSnapshot, direction: np.ndarray) -> float:
        m, p = self.m, self.params
        if p.face_motion and float(np.linalg.norm(direction)) > 0.5:
            m.theta_d = math.atan2(direction[1], direction[0])
        elif m.theta_d is None:
            m.theta_d = percept.pose[2]
        return m.theta_d

    def _offset_world(self, heading: float) -> np.ndarray:
        o = self.m.ee_offset_base
        c, s = math.cos(heading), math.sin(heading)
        return np.array([c * o[0] - s * o[1], s * o[0] + c * o[1]])

    def _avoid_base_goal(self, percept: PerceptionSnapshot) -> Tuple[np.ndarray, float]:
        """Return where the platform goes in the current avoidance level, and the speed."""
        m, p = self.m, self.params
        a = m.avoid
        pos = np.array(percept.pose[:2])
        if a.level in ('reposition', 'safe_point') and a.target is not None:
            d = np.array(a.target) - pos
            if a.level == 'reposition':
                # back away without turning: keep the heading
                if m.theta_d is None:
                    m.theta_d = percept.pose[2]
            else:
                self._heading(percept, d)
            return np.array(a.target), p.cruise_speed_mps
        if m.path:
            direction = _unit(np.array(lookahead(m.path, pos, p.path_lookahead_m)) - pos)
        else:
            direction = self._follow_direction(percept)
        self._heading(percept, direction)
        base_goal = pos + direction * (p.slow_down_m + p.lead_max_m)
        return base_goal, p.cruise_speed_mps * self._speed_ratio(percept)

    def _follow_direction(self, percept: PerceptionSnapshot) -> np.ndarray:
        """Return the unit boundary-following direction (world) on side ``avoid.side``."""
        p, a = self.params, self.m.avoid
        b = percept.closest_bearing_rad
        r = percept.closest_range_m
        if b is None or r is None:
            # lost the boundary: turn toward the side it was on
            last = self.m.last_bearing
            return np.array([math.cos(last + a.side * 0.5 * math.pi),
                             math.sin(last + a.side * 0.5 * math.pi)])
        self.m.last_bearing = b
        toward = np.array([math.cos(b), math.sin(b)])
        tangent = a.side * np.array([-toward[1], toward[0]])
        correction = np.clip(p.follow_gain * (r - p.follow_range_m), -1.5, 1.5)
        return _unit(tangent + correction * toward)

    def _theta(self, percept: PerceptionSnapshot) -> Optional[float]:
        """Return the heading reference unwrapped next to the yaw (no turn the long way)."""
        yaw = percept.pose[2]
        th = self.m.theta_d
        return None if th is None else float(yaw + wrap(th - yaw))

    def _base_offset(self, percept: PerceptionSnapshot) -> Optional[Tuple[float, float]]:
        """Return the platform position minus the end effector for the heading reference."""
        if self.m.ee_offset_base is None:
            return None
        theta = self._theta(percept)
        o = -self._offset_world(theta if theta is not None else percept.pose[2])
        return (float(o[0]), float(o[1]))

    def _track(self, t: float, percept: PerceptionSnapshot, ee_target: np.ndarray,
               speed: float, mode: str, base_target: Optional[np.ndarray]) -> ReferenceOut:
        """Move the reference point toward ``ee_target`` at ``speed``, at most lead ahead."""
        m, p = self.m, self.params
        ee = np.array(percept.ee, dtype=float)
        if m.ref_xy is None or m.ref_t is None:
            m.ref_xy, m.ref_t = ee.copy(), t
        dt = max(0.0, min(t - m.ref_t, 0.5))
        m.ref_t = t
        to_go = ee_target - m.ref_xy
        dist = float(np.linalg.norm(to_go))
        v = speed * min(1.0, dist / p.slow_down_m)
        step = min(dist, v * dt)
        new = m.ref_xy + _unit(to_go) * step
        lead = new - ee
        if float(np.linalg.norm(lead)) > p.lead_max_m:
            new = ee + _unit(lead) * p.lead_max_m
        vel = _unit(to_go) * v if dist > 1e-6 else np.zeros(2)
        m.ref_xy = new
        theta = self._theta(percept)
        bt = None if base_target is None else (float(base_target[0]), float(base_target[1]))
        offset = self._base_offset(percept)
        return ReferenceOut(mode=mode, x_d=(float(new[0]), float(new[1])),
                            xd_d=(float(vel[0]), float(vel[1])), theta_d=theta,
                            base_offset=offset, base_target=bt)

    def _track_base(self, t: float, percept: PerceptionSnapshot, base_goal: np.ndarray,
                    speed: float, mode: str,
                    base_target: Optional[np.ndarray]) -> ReferenceOut:
        """
        Move a platform reference toward ``base_goal`` at ``speed``, at most lead ahead.

        The end-effector reference is the platform reference plus the arm's placement for the
        heading reference: the platform follows its (planned) way however the heading turns,
        the end effector swings around it. (Moving the end-effector reference instead, a turn
        of the heading would swing the platform sideways around the end effector, into the
        obstacle the path passes.)
        """
        m, p = self.m, self.params
        pos = np.array(percept.pose[:2], dtype=float)
        m.aim = (float(base_goal[0]), float(base_goal[1]))
        if m.ref_xy is None or m.base_ref is None or m.ref_t is None:
            m.base_ref, m.ref_t = pos.copy(), t
        dt = max(0.0, min(t - m.ref_t, 0.5))
        m.ref_t = t
        to_go = np.asarray(base_goal, dtype=float) - m.base_ref
        dist = float(np.linalg.norm(to_go))
        v = speed * min(1.0, dist / p.slow_down_m)
        new = m.base_ref + _unit(to_go) * min(dist, v * dt)
        lead = new - pos
        if float(np.linalg.norm(lead)) > p.lead_max_m:
            new = pos + _unit(lead) * p.lead_max_m
        m.base_ref = new
        theta = self._theta(percept)
        offset = self._base_offset(percept)
        x_d = new - np.array(offset) if offset is not None else new
        m.ref_xy = x_d
        vel = _unit(to_go) * v if dist > 1e-6 else np.zeros(2)
        bt = None if base_target is None else (float(base_target[0]), float(base_target[1]))
        return ReferenceOut(mode=mode, x_d=(float(x_d[0]), float(x_d[1])),
                            xd_d=(float(vel[0]), float(vel[1])), theta_d=theta,
                            base_offset=offset, base_target=bt)

    # ------------------------------------------------------------------ output
    def _announcement(self, t: float, obj: ObjectView, index: Optional[int],
                      percept: PerceptionSnapshot) -> Dict[str, Any]:
        return {'object_id': obj.object_id, 'pose': [float(v) for v in obj.pose],
                'carriers': int(obj.carriers),
                'grasp_points': [[float(a), float(b)] for a, b in obj.grasp_points],
                'taken': [bool(v) for v in obj.taken], 'grasp_index': index,
                'finder_pose': [float(v) for v in percept.pose], 'stamp_s': float(t)}

    def _decide(self, t: float, percept: PerceptionSnapshot, ref: ReferenceOut,
                grasp_request: Optional[bool], announce: Optional[Dict[str, Any]]) -> Decision:
        m = self.m
        target = ref.base_target
        if m.state in ('at_end', 'grasp', 'approach') and m.grasp_point is not None:
            target = m.grasp_point
        state = {
            'version': 1, 'stamp_s': float(t), 'robot': self.robot, 'state': m.state,
            'since_s': float(m.since_s), 'mode': ref.mode,
            'target': None if target is None else [float(target[0]), float(target[1])],
            'object_id': m.object_id, 'grasp_index': m.grasp_index, 'grasped': m.grasped,
            'at_target': m.state in ('at_end', 'grasp', 'done') or m.at_target,
            'progress_ok': m.state != 'avoid' and not m.carry_stalled, 'reason': m.reason,
            'avoid_level': AVOID_LEVELS[m.avoid.level] if m.state == 'avoid' else 0,
            'waypoint': m.waypoint if m.state == 'search' else None,
            'objects_found': list(m.found),
            'way': [[x, y] for x, y in m.way_out],
            'aim': None if m.aim is None else [m.aim[0], m.aim[1]],
        }
        return Decision(reference=ref, state=state, grasp_request=grasp_request,
                        announce=announce)
