# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The parameters of the action_selection node (``config/action_selection.yaml``).

The node's own facts (its tick, its robot id and seed, the goal and the area it is given) are
top-level fields; the tuning of each concept of the behaviour package is a group of its own,
a ROS parameter ``<group>.<field>`` (``search.lane_spacing_m``, ``carry.speed_mps``).
``ros2 param describe`` (or this module) lists every parameter with its unit and range;
a variant for a test or a replay: ``ActionSelectionParams(search=SearchParams(...))`` or
:func:`omni_mm.params.replace_values` with dotted names.
"""

from dataclasses import dataclass, field
from typing import Tuple

from omni_mm.params import ConfigError, param, validate


@dataclass(frozen=True)
class MotionParams:
    """How the reference moves: speeds, lead, stall detection."""

    cruise_speed_mps: float = param(0.4, 'reference speed while searching or going to a '
                                    'target', unit='m/s', low=0.0, low_open=True, high=3.0,
                                    dynamic=True)
    slow_down_m: float = param(1.0, 'the reference slows down linearly within this of the '
                               'target', unit='m', low=0.0, low_open=True, dynamic=True)
    lead_max_m: float = param(0.4, 'largest distance of the reference ahead of the end '
                              'effector', unit='m', low=0.01, dynamic=True)
    face_motion: bool = param(True, 'turn the platform (arm ahead) toward the motion',
                              dynamic=True)
    slow_range_m: float = param(0.8, 'the reference slows down when an echo is closer than '
                                'this (a gap narrower than the reflex influence)', unit='m',
                                low=0.0, dynamic=True)
    min_speed_ratio: float = param(0.4, 'slowest reference speed near echoes, as a fraction',
                                   low=0.0, low_open=True, high=1.0, dynamic=True)
    path_lookahead_m: float = param(0.8, 'the platform heads to the path point this far ahead',
                                    unit='m', low=0.05, dynamic=True)
    progress_window_s: float = param(4.0, 'no progress over this window means blocked',
                                     unit='s', low=0.1, dynamic=True)
    min_progress_m: float = param(0.15, 'progress needed over the window', unit='m',
                                  low=0.0, dynamic=True)

    def __post_init__(self) -> None:
        """Validate every field (errors name ``motion.<field>``)."""
        validate(self, 'motion')


@dataclass(frozen=True)
class SearchParams:
    """The search of the area: lanes of waypoints."""

    margin_m: float = param(1.0, 'distance kept from the border of the search area',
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
    max_avoid_cycles: int = param(3, 'avoidance cycles before a search waypoint is skipped',
                                  low=1, dynamic=True)

    def __post_init__(self) -> None:
        """Validate every field (errors name ``search.<field>``)."""
        validate(self, 'search')


@dataclass(frozen=True)
class KeepOffParams:
    """The zone kept off around a team at work."""

    radius_m: float = param(1.6, 'radius of the zone kept off around an object others hold '
                            '(about the segment through its grasp points: the carriers '
                            'stand within it), planned around and its search waypoints '
                            'skipped (0: off)', unit='m', low=0.0, high=5.0, dynamic=True)
    age_s: float = param(2.0, 'an object held by others and seen this long ago or '
                         'less is kept off (it moves while carried); the same for a '
                         'heartbeat position of another robot', unit='s',
                         low=0.0, low_open=True, dynamic=True)
    ahead_m: float = param(3.0, 'a robot without a task also keeps off this much of '
                           'the way from a carrying team (its heartbeat positions) '
                           'toward the delivery goal (0: only the team itself)',
                           unit='m', low=0.0, high=20.0, dynamic=True)

    def __post_init__(self) -> None:
        """Validate every field (errors name ``keep_off.<field>``)."""
        validate(self, 'keep_off')


@dataclass(frozen=True)
class AvoidParams:
    """Avoidance beyond the reflex: reposition, go around, safe point."""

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

    def __post_init__(self) -> None:
        """Validate every field (errors name ``avoid.<field>``)."""
        validate(self, 'avoid')


@dataclass(frozen=True)
class MapParams:
    """The echo memory and the paths planned in it."""

    resolution_m: float = param(0.2, 'cell size of the echo memory used to go around',
                                unit='m', low=0.01)
    inflate_m: float = param(0.55, 'planned paths keep this far from remembered echoes',
                             unit='m', low=0.0)
    memory_s: float = param(300.0, 'echoes are remembered this long', unit='s', low=0.0)
    forget_keep_m: float = param(0.3, 'a remembered echo is forgotten where a sonar axis '
                                 'has since been seen free, except this close to the '
                                 "reading's end (negative: never forgotten by sight)",
                                 unit='m')
    clearance_m: float = param(0.6, 'beyond the inflation, planned paths pay more the '
                               'closer they pass to echoes, up to this far', unit='m',
                               low=0.0)
    clearance_cost: float = param(4.0, 'extra cost factor of a cell at the inflation edge '
                                  '(ramps down to 0 at map.clearance_m beyond it)',
                                  low=0.0)
    plan_paths: bool = param(True, 'fix_target and search follow a planned path around the '
                             'remembered echoes (false: head straight, the reflex bends)',
                             dynamic=True)
    path_switch_ratio: float = param(0.75, 'a new plan replaces the kept path only when it '
                                     'costs less than this times the kept remaining cost',
                                     low=0.0, high=1.0, dynamic=True)
    replan_period_s: float = param(1.0, 'period of the path planning while going around',
                                   unit='s', low=0.01, dynamic=True)

    def __post_init__(self) -> None:
        """Validate every field (errors name ``map.<field>``)."""
        validate(self, 'map')


@dataclass(frozen=True)
class ApproachParams:
    """The approach of an object end."""

    speed_mps: float = param(0.2, 'reference speed near an object end', unit='m/s',
                             low=0.0, low_open=True, high=3.0, dynamic=True)
    radius_m: float = param(1.5, 'below this distance to the end, approach slowly',
                            unit='m', low=0.0, dynamic=True)
    standoff_m: float = param(0.0, 'platform distance from the end it grasps, along the '
                              'object axis (0: the arm reach at start)', unit='m', low=0.0,
                              dynamic=True)
    standoff_reached_m: float = param(0.3, 'the platform is at its standoff (or a way point '
                                      'around the object) within this; then the end '
                                      'effector goes to the end', unit='m', low=0.01,
                                      dynamic=True)
    clearance_m: float = param(0.7, 'the platform passes at least this far from '
                               'the object lying on the floor (its centre to the '
                               'object axis)', unit='m', low=0.0, dynamic=True)

    def __post_init__(self) -> None:
        """Validate every field (errors name ``approach.<field>``)."""
        validate(self, 'approach')


@dataclass(frozen=True)
class GraspParams:
    """Grasping an object end and releasing it."""

    tolerance_m: float = param(0.08, 'the end effector is at an object end within this',
                               unit='m', low=0.001, dynamic=True)
    close_m: float = param(0.03, 'the gripper closes when the end effector is this close '
                           'to its point (or grasp.retry_s after the grasp phase began)',
                           unit='m', low=0.0, dynamic=True)
    retry_s: float = param(1.0, 'time between grasp service attempts', unit='s',
                           low=0.01, dynamic=True)
    release_back_m: float = param(0.5, 'after releasing, the platform steps back this far from '
                                  'the object while the team releases', unit='m', low=0.0,
                                  dynamic=True)
    release_back_s: float = param(4.0, 'longest step back after a release', unit='s', low=0.0,
                                  dynamic=True)

    def __post_init__(self) -> None:
        """Validate every field (errors name ``grasp.<field>``)."""
        validate(self, 'grasp')


@dataclass(frozen=True)
class CarryParams:
    """Carrying an object with the team."""

    speed_mps: float = param(0.15, 'reference speed while carrying', unit='m/s',
                             low=0.0, low_open=True, high=3.0, dynamic=True)
    mask_m: float = param(1.1, "while carrying, echoes this close to a partner's grasp "
                          'point are the partner, not an obstacle of the planned path',
                          unit='m', low=0.0, dynamic=True)
    offset_step_m: float = param(0.4, "the leader's platform target (goal + its place "
                                 'relative to the object) is renewed when that place '
                                 'moved this much', unit='m', low=0.0, dynamic=True)
    plan: bool = param(True, 'the carrying leader follows a planned path around the '
                       'remembered echoes to the goal (false: straight)', dynamic=True)
    back_cos: float = param(0.7, 'a carrying leader whose way points back along the '
                            "object (cosine to the partners' side above this) holds and "
                            'reports blocked: it does not push its partners, the lead '
                            'changes hands (above 1: never)', low=-1.0, high=1.01,
                            dynamic=True)
    swing_cos: float = param(0.95, 'a carrying leader whose way goes back along the object at '
                             "an angle (cosine to the partners' side above carry.back_cos, "
                             'below this) swings the team about its far end toward the '
                             'way instead of holding, where its echo memory finds the arc '
                             'free (at most carry.back_cos: never)', low=-1.0, high=1.0,
                             dynamic=True)
    swing_check_m: float = param(1.5, 'length of the arc ahead of a swinging leader that must '
                                 'be free in its echo memory (and inside the area)', unit='m',
                                 low=0.0, low_open=True, dynamic=True)
    team_keep_off_m: float = param(0.3, 'once the lead has changed hands, a carrying leader '
                                   'whose way goes back along the object at an angle and that '
                                   'finds no room to swing plans again around its own team '
                                   'before it holds: the cells this close to the object, from '
                                   'its end effector to the far carrier, are echo cells '
                                   '(inflated like any) in its plans for the rest of its lead '
                                   '(a pair of carriers; 0: never, it holds)', unit='m',
                                   low=0.0, dynamic=True)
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
    share_echoes_s: float = param(1.0, 'while carrying, the echoes this robot saw itself go to '
                                  'its partners (/team/echoes) this often, and theirs are kept '
                                  'apart from the echo memory, for the straddle check; 0: '
                                  'neither',
                                  unit='s', low=0.0, dynamic=True)
    partner_echo_memory_s: float = param(10.0, "the partners' echoes (kept apart) are "
                                         'remembered this long',
                                         unit='s', low=0.0, low_open=True, dynamic=True)

    def __post_init__(self) -> None:
        """Validate every field (errors name ``carry.<field>``)."""
        validate(self, 'carry')


@dataclass(frozen=True)
class DockParams:
    """Docking the carried object at the delivery goal."""

    radius_m: float = param(2.0, 'with the object centre this close to the goal, a '
                            'carrying end leader steers the object like a trailer: it '
                            'heads beyond the goal on the line from the far end through '
                            'it', unit='m', low=0.0, dynamic=True)
    shift_max_m: float = param(0.5, 'where the team does not fit around the delivery goal '
                               '(the object centred on it, the end carriers inside the '
                               'area and off remembered echoes, in a band of headings '
                               '20 degrees wide), the leader docks the object centre at '
                               'the nearest place at most this far from the goal where '
                               'it fits (keep it '
                               "under the negotiation's goal_tolerance_m; a scenario "
                               'caps it at 0.8 times its goal tolerance; 0: never)',
                               unit='m', low=0.0, dynamic=True)
    place_keep_deg: float = param(22.5, 'a leading end carrier whose place about the '
                                  'goal must turn to fit keeps the place it chose '
                                  'last while one of the turns of its renewed offset '
                                  'within this angle of it fits, instead of the '
                                  'smallest turn (which, the formation turning as the '
                                  'leader goes, can flip to the other side of the goal '
                                  'and back); not while docking (0: never)',
                                  unit='deg', low=0.0, high=180.0, dynamic=True)

    def __post_init__(self) -> None:
        """Validate every field (errors name ``dock.<field>``)."""
        validate(self, 'dock')


@dataclass(frozen=True)
class LeadOutParams:
    """A new leader's first moves after the lead changed hands."""

    distance_m: float = param(3.0, "the first robot taking over a transport's lead first leads "
                              'the team this far straight away from its partners (out of what '
                              'blocked the old leader), then plans to the goal; not when '
                              'the object is already this close to the goal', unit='m',
                              low=0.0, dynamic=True)
    turn_deg: float = param(45.0, 'where the way straight out leaves free space (the '
                            'area margin map.inflate_m, remembered echoes) before '
                            'lead_out.distance_m, the lead-out turns by up to this much '
                            '(15 degree steps) to a way that stays free, or goes the '
                            'longest free way (0: straight out, as far as it is free)',
                            unit='deg', low=0.0, high=90.0, dynamic=True)

    def __post_init__(self) -> None:
        """Validate every field (errors name ``lead_out.<field>``)."""
        validate(self, 'lead_out')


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
    goal_tolerance_m: float = param(0.25, 'the platform is at its fixed target within this',
                                    unit='m', low=0.01, dynamic=True)
    control_mode: str = param('kinematic', 'control mode while moving',
                              choices=('kinematic', 'dynamic'), dynamic=True)
    announce: str = param('at_end', 'when to announce an object on the team topic',
                          choices=('found', 'at_end', 'off'), dynamic=True)
    motion: MotionParams = field(default_factory=MotionParams)
    search: SearchParams = field(default_factory=SearchParams)
    keep_off: KeepOffParams = field(default_factory=KeepOffParams)
    avoid: AvoidParams = field(default_factory=AvoidParams)
    map: MapParams = field(default_factory=MapParams)  # noqa: A003 (the group's name)
    approach: ApproachParams = field(default_factory=ApproachParams)
    grasp: GraspParams = field(default_factory=GraspParams)
    carry: CarryParams = field(default_factory=CarryParams)
    dock: DockParams = field(default_factory=DockParams)
    lead_out: LeadOutParams = field(default_factory=LeadOutParams)

    def __post_init__(self) -> None:
        """Validate every field and the lengths of the optional points."""
        validate(self)
        for name in ('goal_xy', 'delivery_goal_xy'):
            if len(getattr(self, name)) not in (0, 2):
                raise ConfigError(
                    f'{name}: expected [] or [x, y], got {list(getattr(self, name))}')
