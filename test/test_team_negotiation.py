# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Negotiation as a pure state machine: several robots over an in-memory bus, no ROS.

The bus serialises every message through the ``team_message`` schema and can lose, duplicate,
delay (hence reorder) messages with a seeded generator. A kinematic fake world moves each robot
to its assigned grasp point, grasps when there, and carries the object with the leader; the
followers comply (move with the object). Invariants are checked at every step.
"""

from dataclasses import dataclass, field
import heapq
from typing import Dict, List, Optional, Set, Tuple

import numpy as np
from omni_mm.agent import team_messages as tm
from omni_mm.agent.negotiation import Negotiation
from omni_mm.agent.negotiation_params import NegotiationParams
from omni_mm.agent.negotiation_rules import best_assignment, choose_leader, choose_new_leader
from omni_mm.agent.negotiation_types import (Assignment, behaviour_from_payload, BehaviourInput,
                                             PHASES, ROLES, Sighting, sightings_from_perception)
from omni_mm.params import ConfigError, from_mapping, load_node_params
from omni_mm.resources import config_path
import pytest

GOAL = (10.0, 0.0)
SPEED = 1.0
DT = 0.05


@dataclass
class Bar:
    object_id: str
    center: np.ndarray
    length: float = 1.6
    carriers: int = 2
    delivered_at: Optional[float] = None

    def grasp_points(self) -> Tuple[Tuple[float, float], ...]:
        half = self.length / 2.0
        xs = np.linspace(-half, half, max(self.carriers, 2))
        return tuple((float(self.center[0] + x), float(self.center[1])) for x in xs)

    def sighting(self) -> Sighting:
        return Sighting(self.object_id, (float(self.center[0]), float(self.center[1]), 0.0),
                        self.grasp_points(), self.carriers)


@dataclass
class TeamSim:
    """Robots, bars and a bus; :meth:`run` steps everything with a fixed step."""

    robots: Dict[str, Tuple[float, float]]
    bars: List[Bar]
    seed: int = 0
    loss: float = 0.0
    duplicate: float = 0.0
    delay_s: Tuple[float, float] = (0.002, 0.02)
    sensor_range_m: float = 4.0
    overrides: Dict[str, object] = field(default_factory=dict)
    now: float = 0.0

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.seed)
        self.cores = {r: Negotiation(NegotiationParams(robot_id=r, goal_xy=GOAL, goal_set=True,
                                                       **self.overrides))
                      for r in self.robots}
        self.pos = {r: np.array(p, float) for r, p in self.robots.items()}
        self.holding: Dict[str, Optional[str]] = dict.fromkeys(self.robots)
        self.dead: Set[str] = set()
        self.mute: Set[str] = set()
        self.blocked: Dict[str, Tuple[float, float]] = {}
        self.blind: Set[str] = set()
        self.queue: List[Tuple[float, int, str, str]] = []
        self.sent: List[tm.TeamMessage] = []
        self.history: List[Dict[str, Assignment]] = []
        self.count = 0
        self.unheld_moves = 0

    # ---------------------------------------------------------------- bus
    def post(self, message: tm.TeamMessage) -> None:
        text = tm.encode(message)  # every message must satisfy the schema
        self.sent.append(message)
        if message.sender in self.mute:
            return
        for robot in self.robots:
            if robot == message.sender or self.rng.random() < self.loss:
                continue
            copies = 2 if self.rng.random() < self.duplicate else 1
            for _ in range(copies):
                self.count += 1
                delay = self.rng.uniform(*self.delay_s)
                heapq.heappush(self.queue, (self.now + delay, self.count, robot, text))

    def deliver(self) -> None:
        while self.queue and self.queue[0][0] <= self.now:
            _, _, robot, text = heapq.heappop(self.queue)
            if robot not in self.dead and robot not in self.mute:
                self.cores[robot].receive(tm.decode(text), self.now)

    # ---------------------------------------------------------------- world
    def bar(self, object_id: Optional[str]) -> Optional[Bar]:
        return next((b for b in self.bars if b.object_id == object_id), None)

    def is_blocked(self, robot: str) -> bool:
        window = self.blocked.get(robot)
        return window is not None and window[0] <= self.now < window[1]

    def move(self, robot: str, a: Assignment) -> BehaviourInput:
        bar = self.bar(a.object_id)
        commanded = False
        at_end = False
        if a.phase in ('approach', 'grasp') and self.holding[robot] is None:
            target = np.array(a.grasp_point)
            step = target - self.pos[robot]
            dist = float(np.linalg.norm(step))
            at_end = dist < 0.05 and bar is not None and bar.delivered_at is None
            if at_end and a.phase == 'grasp':  # like action_selection: grasp when told
                self.holding[robot] = bar.object_id
            elif dist >= 0.05:
                self.pos[robot] += step / dist * min(dist, SPEED * DT)
        elif a.phase == 'transport' and a.role == 'leader' and bar is not None:
            commanded = True
            to_goal = np.array(GOAL) - bar.center
            dist = float(np.linalg.norm(to_goal))
            if dist <= NegotiationParams().goal_tolerance_m:
                bar.delivered_at = bar.delivered_at or self.now
            elif sum(h == bar.object_id for h in self.holding.values()) < bar.carriers:
                self.unheld_moves += 1  # a leader commanded to move a bar not fully held
            elif not self.is_blocked(robot):
                delta = to_goal / dist * min(dist, SPEED * DT)
                bar.center = bar.center + delta
                for r, held in self.holding.items():
                    if held == bar.object_id:
                        self.pos[r] += delta  # the followers comply
        elif a.phase in ('release', 'idle'):
            held = self.bar(self.holding[robot])
            if held is not None and float(np.linalg.norm(np.array(GOAL) - held.center)) <= (
                    NegotiationParams().goal_tolerance_m + 1e-9):
                held.delivered_at = held.delivered_at or self.now  # put down at the goal
            self.holding[robot] = None
        held = self.holding[robot]
        blocked = commanded and self.is_blocked(robot)
        return BehaviourInput(state=a.phase, object_id=held or a.object_id, at_end=at_end,
                              grasped=held is not None, blocked=blocked)

    def sightings(self, robot: str) -> List[Sighting]:
        if robot in self.blind:
            return []
        return [b.sighting() for b in self.bars if b.delivered_at is None
                and float(np.linalg.norm(b.center - self.pos[robot])) <= self.sensor_range_m]

    # ---------------------------------------------------------------- loop
    def step(self) -> None:
        self.now = round(self.now + DT, 9)
        self.deliver()
        for robot in sorted(self.robots):
            if robot in self.dead:
                continue
            core = self.cores[robot]
            state = self.move(robot, core.assignment)
            core.observe(self.sightings(robot), self.now, pose=(*self.pos[robot], 0.0))
            core.behaviour(state, self.now)
            core.tick(self.now)
            for message in core.take_outbox():
                self.post(message)
        self.history.append({r: c.assignment for r, c in self.cores.items()})
        self.check_invariants()

    def live(self) -> List[str]:
        return [r for r in self.robots if r not in self.dead and r not in self.mute]

    def check_invariants(self) -> None:
        holders: Dict[Tuple[str, int], str] = {}
        for robot in self.live():
            a = self.cores[robot].assignment
            assert a.phase in PHASES and a.role in ROLES
            if a.phase == 'idle':
                assert a.role == 'none' and a.object_id is None
                continue
            assert a.robot not in a.partners
            if self.holding[robot] is not None:
                key = (self.holding[robot], a.grasp_index)
                assert key not in holders, f'{robot} and {holders[key]} hold one end {key}'
                holders[key] = robot

    def run(self, until_s: float, stop=None) -> None:
        while self.now < until_s:
            self.step()
            if stop is not None and stop(self):
                return

    def all_delivered(self) -> bool:
        return all(b.delivered_at is not None for b in self.bars)

    def kinds(self, sender: Optional[str] = None) -> Set[str]:
        return {m.kind for m in self.sent if sender is None or m.sender == sender}

    def settled(self) -> bool:
        return self.all_delivered() and all(
            self.cores[r].assignment.phase == 'idle' for r in self.live())


def _roles_during_transport(sim: TeamSim, object_id: str) -> Set[Tuple[str, str]]:
    return {(r, a.role) for h in sim.history for r, a in h.items()
            if a.object_id == object_id and a.phase == 'transport'}


# -------------------------------------------------------------------- pure helpers
@pytest.mark.parametrize('bids, carriers, expected', [
    ({'r1': (1.0, 3.0), 'r2': (3.0, 1.0)}, 2, (('r1', 0), ('r2', 1))),
    ({'r1': (3.0, 1.0), 'r2': (1.0, 3.0)}, 2, (('r2', 0), ('r1', 1))),
    ({'r1': (2.0, 2.0), 'r2': (2.0, 2.0)}, 2, (('r1', 0), ('r2', 1))),  # tie: ids in order
    ({'r2': (2.0, 2.0), 'r1': (2.0, 2.0)}, 2, (('r1', 0), ('r2', 1))),  # dict order irrelevant
    ({'r1': (1.0, 1.2), 'r2': (5.0, 5.0), 'r3': (1.1, 1.0)}, 2, (('r1', 0), ('r3', 1))),
    ({'r1': (1.0, None), 'r2': (0.5, None)}, 2, None),                   # one end unreachable
    ({'r1': (1.0, 2.0)}, 2, None),                                        # too few robots
    ({'a': (1, 2, 3), 'b': (3, 1, 2), 'c': (2, 3, 1), 'd': (0.1, 0.1, 0.1)}, 3,
     (('a', 0), ('b', 1), ('d', 2))),  # 2.1 = d, b, c too: ids in grasp order break the tie
    ({'a': (1, 2, 3), 'b': (3, 1, 2), 'c': (2, 3, 1), 'd': (0.1, 5.0, 0.1)}, 3,
     (('a', 0), ('b', 1), ('d', 2))),
    ({'r1': (4.0, 1.0, 9.0)}, 1, (('r1', 1),)),                           # best point of three
])
def test_best_assignment_table(bids, carriers, expected):
    team = best_assignment(bids, carriers)
    if expected is None:
        assert team is None
    else:
        assert tuple((c.robot, c.grasp_index) for c in team) == expected


def test_leader_choice_is_the_end_nearest_the_goal_then_cost_then_id():
    carriers = (tm.Carrier('r2', 0, 1.0), tm.Carrier('r1', 1, 3.0))
    points = ((0.0, 0.0), (1.0, 0.0))
    assert choose_leader(carriers, points, (5.0, 0.0)) == 'r1'
    assert choose_leader(carriers, points, (-5.0, 0.0)) == 'r2'
    assert choose_leader(carriers, points, None) == 'r2'
    assert choose_new_leader(carriers, 'r1', set()) == 'r2'
    assert choose_new_leader(carriers, 'r1', {'r2'}) is None


def test_parameters_validate_and_yaml_matches():
    with pytest.raises(ConfigError, match='bid_window_s'):
        NegotiationParams(bid_window_s=0.0)
    with pytest.raises(ConfigError, match='robot_id'):
        NegotiationParams(robot_id='*')
    with pytest.raises(ConfigError, match='unknown'):
        from_mapping(NegotiationParams, {'bid_window': 1.0})
    params = load_node_params(NegotiationParams, config_path('negotiation.yaml'), 'negotiation')
    assert params == NegotiationParams()


# -------------------------------------------------------------------- scenarios
def two_robot_sim(**kwargs) -> TeamSim:
    return TeamSim(robots={'robot1': (0.0, 1.5), 'robot2': (2.0, -1.5)},
                   bars=[Bar('bar1', np.array([1.0, 0.0]))], **kwargs)


def test_two_robots_take_one_end_each_and_deliver():
    sim = two_robot_sim()
    sim.run(40.0, stop=TeamSim.settled)
    assert sim.settled(), {r: c.assignment for r, c in sim.cores.items()}
    assert sim.unheld_moves == 0  # the leader never pulled a bar its partner did not hold
    # every kind of the protocol but the trouble kinds was used
    assert {'object_found', 'call_for_proposals', 'bid', 'award', 'accept', 'ready',
            'start_transport', 'done', 'heartbeat'} <= sim.kinds()
    roles = _roles_during_transport(sim, 'bar1')
    assert roles == {('robot2', 'leader'), ('robot1', 'follower')}  # robot2 holds the front end
    ends = {h['robot1'].grasp_index for h in sim.history if h['robot1'].object_id} | {
        h['robot2'].grasp_index for h in sim.history if h['robot2'].object_id}
    assert ends == {0, 1}
    for robot in sim.robots:
        assert sim.cores[robot].delivered == {'bar1'}
    # the assignment tells the partners and the goal
    transport = next(h for h in sim.history if h['robot1'].phase == 'transport')
    assert transport['robot1'].partners == ('robot2',) and transport['robot1'].goal == GOAL
    assert transport['robot1'].leader == 'robot2'


def test_phases_follow_the_documented_order():
    sim = two_robot_sim()
    sim.run(40.0, stop=TeamSim.settled)
    for robot in sim.robots:
        phases = [h[robot].phase for h in sim.history]
        compact = [p for i, p in enumerate(phases) if i == 0 or phases[i - 1] != p]
        assert compact == ['idle', 'approach', 'grasp', 'transport', 'release', 'idle']


def test_three_robots_one_object_releases_the_extra_robot():
    sim = TeamSim(robots={'robot1': (0.0, 1.0), 'robot2': (2.0, -1.0), 'robot3': (1.0, 3.5)},
                  bars=[Bar('bar1', np.array([1.0, 0.0]))])
    sim.run(40.0, stop=TeamSim.settled)
    assert sim.settled()
    assert all(h['robot3'].phase == 'idle' and h['robot3'].role == 'none' for h in sim.history)
    rejects = [m for m in sim.sent if m.kind == 'reject' and m.receiver == 'robot3']
    assert any(m.body.reason == 'not_selected' for m in rejects)


def test_two_robots_that_find_the_object_together_get_one_manager_and_distinct_ends():
    # both are at the same distance of both ends: both would claim the same nearest end
    sim = TeamSim(robots={'robot1': (1.0, 2.0), 'robot2': (1.0, -2.0)},
                  bars=[Bar('bar1', np.array([1.0, 0.0]))])
    sim.run(40.0, stop=TeamSim.settled)
    assert sim.settled()
    cfps = {m.body.cfp_id for m in sim.sent if m.kind == 'call_for_proposals'}
    managers = {cfp.split('/')[0] for cfp in cfps}
    assert 'robot1' in managers  # the lower id manages; a duplicate manager yields
    awards = [m for m in sim.sent if m.kind == 'award']
    assert {m.body.cfp_id.split('/')[0] for m in awards} == {'robot1'}
    ends = {(r, a.grasp_index) for h in sim.history for r, a in h.items() if a.object_id}
    assert sorted(ends) == [('robot1', 0), ('robot2', 1)]  # the tie is broken by id
    assert len(managers) == 2  # both started: the conflict really happened


def test_duplicate_manager_yields_when_it_hears_the_lower_id():
    p1 = Negotiation(NegotiationParams(robot_id='robot1'))
    p2 = Negotiation(NegotiationParams(robot_id='robot2'))
    bar = Bar('bar1', np.array([1.0, 0.0])).sighting()
    p1.observe([bar], 0.0, pose=(0.0, 1.0, 0.0))
    p2.observe([bar], 0.0, pose=(2.0, 1.0, 0.0))
    cfp1 = next(m for m in p1.take_outbox() if m.kind == 'call_for_proposals')
    cfp2 = next(m for m in p2.take_outbox() if m.kind == 'call_for_proposals')
    p1.receive(cfp2, 0.01)
    assert [(m.kind, m.body.reason) for m in p1.take_outbox()] == [
        ('reject', 'duplicate_manager')]
    assert p1.state == 'managing'
    p2.receive(cfp1, 0.01)
    out = p2.take_outbox()
    assert p2.state == 'bidding' and [m.kind for m in out] == ['bid']
    assert out[0].receiver == 'robot1'


def test_three_robots_and_two_objects_are_both_delivered_one_after_the_other():
    sim = TeamSim(robots={'robot1': (0.0, 1.0), 'robot2': (5.0, 0.5), 'robot3': (9.0, 1.0)},
                  bars=[Bar('bar1', np.array([1.0, 0.0])), Bar('bar2', np.array([8.0, -1.0]))],
                  sensor_range_m=2.0)
    sim.run(120.0, stop=TeamSim.settled)
    assert sim.settled(), [(b.object_id, b.delivered_at) for b in sim.bars]
    for h in sim.history:  # one robot, one task; one end, one robot
        busy = [(a.object_id, a.grasp_index) for a in h.values() if a.phase != 'idle']
        assert len(busy) == len(set(busy))


@pytest.mark.parametrize('seed', range(4))
def test_three_robots_two_objects_seen_at_once_resolve_deterministically(seed):
    robots = {'robot1': (0.0, 1.0), 'robot2': (4.5, 0.0), 'robot3': (9.0, 1.0)}
    bars = [Bar('bar1', np.array([1.0, 0.0])), Bar('bar2', np.array([8.0, 0.0]))]
    sim = TeamSim(robots=robots, bars=bars, sensor_range_m=5.0, seed=seed)
    sim.run(120.0, stop=TeamSim.settled)
    assert sim.settled()
    assert bars[0].delivered_at < bars[1].delivered_at  # the lower object id goes first


def test_a_robot_silent_after_bidding_is_replaced():
    sim = TeamSim(robots={'robot1': (0.0, 1.0), 'robot2': (2.0, -0.5), 'robot3': (2.5, 3.0)},
                  bars=[Bar('bar1', np.array([1.0, 0.0]))])

    def first_bid(s):
        return any(m.kind == 'bid' and m.sender == 'robot2' for m in s.sent)

    sim.run(5.0, stop=first_bid)
    sim.mute.add('robot2')  # answers nothing from now on (its radio died)
    sim.run(60.0, stop=lambda s: s.all_delivered() and all(
        s.cores[r].assignment.phase == 'idle' for r in ('robot1', 'robot3')))
    assert sim.all_delivered()
    assert {r for r, _ in _roles_during_transport(sim, 'bar1')} == {'robot1', 'robot3'}
    awards = [m for m in sim.sent if m.kind == 'award' and m.receiver == 'robot2']
    assert len(awards) == 1 + NegotiationParams().award_retries


@pytest.mark.parametrize('seed', range(6))
def test_lost_duplicated_and_reordered_messages(seed):
    sim = TeamSim(robots={'robot1': (0.0, 1.5), 'robot2': (2.0, -1.5), 'robot3': (1.0, 3.5)},
                  bars=[Bar('bar1', np.array([1.0, 0.0]))], seed=seed, loss=0.2,
                  duplicate=0.2, delay_s=(0.0, 0.3))
    sim.run(90.0, stop=TeamSim.settled)
    assert sim.settled(), {r: c.assignment for r, c in sim.cores.items()}
    dropped = sum(c.counters['duplicate'] for c in sim.cores.values())
    assert dropped > 0
    # a team that breaks up on lost contact tells its partners: the leader stops within 1 s
    assert sim.unheld_moves <= int(1.0 / DT)


def test_role_switch_when_the_leader_is_blocked():
    sim = two_robot_sim()
    sim.run(40.0, stop=lambda s: any(h['robot2'].phase == 'transport' for h in s.history[-1:]))
    start = sim.now
    sim.blocked['robot2'] = (start + 0.5, start + 1000.0)  # the leader is stuck for good
    sim.run(80.0, stop=TeamSim.settled)
    assert sim.settled()
    switch = [m for m in sim.sent if m.kind == 'role_switch']
    assert switch and (switch[0].body.old_leader, switch[0].body.new_leader) == (
        'robot2', 'robot1')
    assert any(m.kind == 'blocked' and m.sender == 'robot2' for m in sim.sent)
    t_switch = switch[0].stamp_s
    assert t_switch - (start + 0.5) >= NegotiationParams().blocked_switch_s - 1e-9
    assert _roles_during_transport(sim, 'bar1') == {
        ('robot2', 'leader'), ('robot1', 'follower'), ('robot2', 'follower'), ('robot1', 'leader')}
    assert sim.cores['robot1'].role_switches == 1 and sim.cores['robot2'].role_switches == 1
    assert sim.unheld_moves == 0


def test_a_short_block_does_not_switch_roles():
    sim = two_robot_sim()
    sim.run(40.0, stop=lambda s: s.history[-1]['robot2'].phase == 'transport')
    sim.blocked['robot2'] = (sim.now, sim.now + 0.5 * NegotiationParams().blocked_switch_s)
    sim.run(80.0, stop=TeamSim.settled)
    assert sim.settled() and not any(m.kind == 'role_switch' for m in sim.sent)


@pytest.mark.parametrize('extra', [0, 1])
def test_an_object_that_needs_three_carriers(extra):
    robots = {'robot1': (-1.0, 1.0), 'robot2': (1.0, 1.5), 'robot3': (2.0, -1.0)}
    if extra:
        robots['robot4'] = (1.0, 3.9)
    sim = TeamSim(robots=robots, bars=[Bar('bar1', np.array([1.0, 0.0]), length=2.0,
                                           carriers=3)])
    sim.run(60.0, stop=TeamSim.settled)
    assert sim.settled()
    team = {r for r, _ in _roles_during_transport(sim, 'bar1')}
    assert team == {'robot1', 'robot2', 'robot3'}
    leaders = {r for r, role in _roles_during_transport(sim, 'bar1') if role == 'leader'}
    assert leaders == {'robot3'}  # the end nearest the goal
    assert sim.unheld_moves == 0
    if extra:
        assert all(h['robot4'].phase == 'idle' for h in sim.history)


def test_not_enough_robots_retries_then_abandons_for_a_while():
    sim = TeamSim(robots={'robot1': (0.0, 1.0)},
                  bars=[Bar('bar1', np.array([1.0, 0.0]), carriers=2)])
    p = NegotiationParams()
    sim.run(p.cfp_max_rounds * (p.bid_window_s + p.cfp_retry_s) + 1.0)
    cfps = [m for m in sim.sent if m.kind == 'call_for_proposals']
    assert [m.body.attempt for m in cfps] == list(range(1, p.cfp_max_rounds + 1))
    assert sim.cores['robot1'].assignment.phase == 'idle'
    sim.run(sim.now + p.abandon_cooldown_s + 1.0)
    assert len([m for m in sim.sent if m.kind == 'call_for_proposals']) > len(cfps)


def test_a_carrier_lost_during_transport_breaks_the_team_and_the_object_is_renegotiated():
    sim = TeamSim(robots={'robot1': (0.0, 1.5), 'robot2': (2.0, -1.5), 'robot3': (1.0, 3.9)},
                  bars=[Bar('bar1', np.array([1.0, 0.0]))])
    sim.run(40.0, stop=lambda s: s.history[-1]['robot2'].phase == 'transport')
    sim.dead.add('robot2')  # the leader dies
    sim.holding['robot2'] = None
    t_dead = sim.now
    sim.run(t_dead + 2.0 * NegotiationParams().peer_timeout_s)
    assert sim.cores['robot1'].assignment.phase in ('release', 'idle')
    sim.run(150.0, stop=lambda s: s.all_delivered() and all(
        s.cores[r].assignment.phase == 'idle' for r in ('robot1', 'robot3')))
    assert sim.all_delivered()
    assert {r for h in sim.history[int(t_dead / DT) + 60:] for r, a in h.items()
            if a.phase == 'transport' and r not in sim.dead} == {'robot1', 'robot3'}


# -------------------------------------------------------------------- single-instance cases
def _core(robot='robot1', **kw) -> Negotiation:
    return Negotiation(NegotiationParams(robot_id=robot, goal_xy=GOAL, goal_set=True, **kw))


def _msg(sender, body, seq, stamp, receiver='*'):
    return tm.TeamMessage(sender=sender, receiver=receiver, seq=seq, stamp_s=stamp, body=body)


def _cfp(manager='robot2', attempt=1, object_id='bar1'):
    return tm.CallForProposals(f'{manager}/{object_id}/{attempt}', attempt, object_id,
                               (1.0, 0.0, 0.0), ((0.2, 0.0), (1.8, 0.0)), 2, GOAL, 0.5)


def test_duplicate_and_late_messages_are_dropped_and_counted():
    core = _core()
    core.set_pose((0.0, 0.0, 0.0))
    message = _msg('robot2', _cfp(), 1, 0.0)
    assert core.receive(message, 0.01)
    assert [m.kind for m in core.take_outbox()] == ['bid']
    assert not core.receive(message, 0.02)
    assert core.take_outbox() == [] and core.counters['duplicate'] == 1
    late = _msg('robot3', _cfp('robot3'), 1, 0.0)
    assert not core.receive(late, 0.0 + NegotiationParams().max_message_age_s + 1.0)
    assert core.counters['late'] == 1


def test_own_echo_and_messages_for_others_are_ignored():
    core = _core()
    core.set_pose((0.0, 0.0, 0.0))
    assert not core.receive(_msg('robot1', _cfp('robot1'), 1, 0.0), 0.0)
    assert not core.receive(_msg('robot2', tm.Accept('robot2/bar1/1', 'bar1', 0, 0), 1, 0.0,
                                 receiver='robot3'), 0.0)
    assert core.take_outbox() == [] and core.counters['not_for_us'] == 1


def test_an_older_round_arriving_late_does_not_replace_a_newer_bid():
    core = _core()
    core.set_pose((0.0, 0.0, 0.0))
    core.receive(_msg('robot2', _cfp(attempt=2), 5, 1.0), 1.0)
    core.take_outbox()
    core.receive(_msg('robot2', _cfp(attempt=1), 3, 0.5), 1.01)
    assert core.take_outbox() == [] and core._bid.cfp_id == 'robot2/bar1/2'


def test_a_withdrawn_award_arriving_late_is_ignored():
    core = _core()
    core.set_pose((0.0, 0.0, 0.0))
    core.receive(_msg('robot2', _cfp(), 1, 0.0), 0.0)
    core.take_outbox()
    award = tm.Award('robot2/bar1/1', 'bar1', 0, 0, (0.2, 0.0), 'follower', 'robot2',
                     (tm.Carrier('robot1', 0, 0.2), tm.Carrier('robot2', 1, 1.0)), GOAL)
    core.receive(_msg('robot2', tm.Reject('robot2/bar1/1', 'bar1', 'cancelled', None), 2, 0.6),
                 0.6)
    core.receive(_msg('robot2', award, 3, 0.5), 0.61)  # reordered: sent before the cancel
    assert core.assignment.phase == 'idle' and core.take_outbox() == []


def test_a_busy_robot_refuses_with_what_it_is_busy_with_and_a_tripped_one_declines():
    core = _core()
    core.set_pose((0.0, 0.0, 0.0))
    core.receive(_msg('robot2', _cfp(), 1, 0.0), 0.0)
    core.take_outbox()
    core.receive(_msg('robot3', _cfp('robot3', object_id='bar2'), 1, 0.0), 0.0)
    (reply,) = core.take_outbox()
    assert (reply.kind, reply.body.reason, reply.body.busy_with) == ('reject', 'busy', 'bar1')
    fresh = _core()
    fresh.set_pose((0.0, 0.0, 0.0))
    fresh.watchdog(tripped=True, blocked=False, now_s=0.0)
    fresh.receive(_msg('robot2', _cfp(), 1, 0.0), 0.0)
    (reply,) = fresh.take_outbox()
    assert (reply.kind, reply.body.reason) == ('reject', 'declined')


def test_late_accept_after_reassignment_is_told_reassigned():
    sim = TeamSim(robots={'robot1': (0.0, 1.0), 'robot2': (2.0, -0.5), 'robot3': (2.5, 3.0)},
                  bars=[Bar('bar1', np.array([1.0, 0.0]))])
    sim.run(5.0, stop=lambda s: any(m.kind == 'bid' and m.sender == 'robot2' for m in s.sent))
    sim.mute.add('robot2')
    sim.run(10.0, stop=lambda s: any(m.kind == 'award' and m.receiver == 'robot3'
                                     for m in s.sent))
    manager = sim.cores['robot1']
    award = next(m for m in sim.sent if m.kind == 'award' and m.receiver == 'robot2')
    manager.take_outbox()
    manager.receive(_msg('robot2', tm.Accept(award.body.cfp_id, 'bar1', 0,
                                             award.body.grasp_index), 99, sim.now), sim.now)
    replies = [m for m in manager.take_outbox() if m.receiver == 'robot2']
    assert [(m.kind, m.body.reason) for m in replies] == [('reject', 'reassigned')]


def test_heartbeats_carry_the_state_and_time_out():
    core = _core(heartbeat_period_s=0.2, peer_timeout_s=1.0)
    core.tick(0.0)
    (hb,) = core.take_outbox()
    assert hb.kind == 'heartbeat' and hb.body.state == 'idle'
    assert hb.body.position is None      # not known before the first perception
    core.receive(_msg('robot2', tm.Heartbeat(None, 'idle', None, 'none', False, False), 1, 0.0),
                 0.0)
    assert core.alive_peers(0.5) == ['robot2'] and core.alive_peers(1.5) == []
    core.tick(0.1)
    assert core.take_outbox() == []
    core.set_pose((2.5, -1.0, 0.3))
    core.tick(0.2)
    (hb,) = core.take_outbox()
    assert hb.kind == 'heartbeat' and hb.body.position == (2.5, -1.0)   # where it is


def test_perception_and_behaviour_payloads_are_read_defensively():
    data = {'pose': [1.0, 2.0, 0.5], 'objects': [
        {'id': 'bar1', 'pose': [3.0, 4.0, 0.0], 'carriers': 3,
         'grasp_points': [[2.0, 4.0], [3.0, 4.0], [4.0, 4.0]]},
        {'id': 'bad', 'pose': [0.0, 0.0, 0.0], 'grasp_points': 'nope'},
        {'id': 'empty', 'grasp_points': []}]}
    sightings, pose = sightings_from_perception(data, default_carriers=2)
    assert pose == (1.0, 2.0, 0.5)
    assert [(s.object_id, s.carriers, len(s.grasp_points)) for s in sightings] == [
        ('bar1', 3, 3)]
    assert sightings_from_perception({}, 2) == ([], None)
    b = behaviour_from_payload({'state': 'at_end', 'object_id': 'bar1', 'grasped': False,
                                'progress_ok': True})
    assert b.at_end and not b.grasped and not b.blocked and b.object_id == 'bar1'
    assert behaviour_from_payload({'state': 'avoid', 'progress_ok': False}).blocked
    assert behaviour_from_payload({'state': 'carry', 'delivered': True}).delivered


def test_a_parallel_team_under_a_higher_manager_id_gives_way():
    core = _core('robot3')
    core.set_pose((0.0, 0.0, 0.0))
    core.receive(_msg('robot4', _cfp('robot4'), 1, 0.0), 0.0)
    award = tm.Award('robot4/bar1/1', 'bar1', 0, 0, (0.2, 0.0), 'follower', 'robot4',
                     (tm.Carrier('robot3', 0, 0.2), tm.Carrier('robot4', 1, 1.0)), GOAL)
    core.receive(_msg('robot4', award, 2, 0.1), 0.1)
    assert core.assignment.phase == 'approach'
    core.take_outbox()
    # a heartbeat from robot2 working on bar1 under robot1's call: the lower manager id wins
    core.receive(_msg('robot2', tm.Heartbeat('robot1/bar1/1', 'approach', 'bar1', 'leader',
                                             False, False), 1, 0.2), 0.2)
    assert core.assignment.phase == 'idle'
    # the other way round nothing happens
    other = _core('robot3')
    other.set_pose((0.0, 0.0, 0.0))
    other.receive(_msg('robot1', _cfp('robot1'), 1, 0.0), 0.0)
    award1 = tm.Award('robot1/bar1/1', 'bar1', 0, 0, (0.2, 0.0), 'follower', 'robot1',
                      (tm.Carrier('robot3', 0, 0.2), tm.Carrier('robot1', 1, 1.0)), GOAL)
    other.receive(_msg('robot1', award1, 2, 0.1), 0.1)
    other.receive(_msg('robot5', tm.Heartbeat('robot4/bar1/1', 'approach', 'bar1', 'leader',
                                              False, False), 1, 0.2), 0.2)
    assert other.assignment.phase == 'approach'


def test_a_follower_that_missed_done_releases_with_its_leader():
    core = _core('robot1')
    core.set_pose((0.0, 0.0, 0.0))
    core.receive(_msg('robot2', _cfp(), 1, 0.0), 0.0)
    award = tm.Award('robot2/bar1/1', 'bar1', 0, 0, (0.2, 0.0), 'follower', 'robot2',
                     (tm.Carrier('robot1', 0, 0.2), tm.Carrier('robot2', 1, 1.0)), GOAL)
    core.receive(_msg('robot2', award, 2, 0.1), 0.1)
    core.behaviour(BehaviourInput(state='grasp', object_id='bar1', at_end=True, grasped=True),
                   0.2)
    core.receive(_msg('robot2', tm.StartTransport('robot2/bar1/1', 'bar1', 'robot2',
                                                  ('robot1', 'robot2'), GOAL), 3, 0.3), 0.3)
    assert core.assignment.phase == 'transport'
    core.receive(_msg('robot2', tm.Heartbeat('robot2/bar1/1', 'release', 'bar1', 'leader',
                                             False, False), 4, 0.4), 0.4)
    assert core.assignment.phase == 'release'


def test_a_new_leader_keeps_the_lead_for_the_hold_time():
    sim = two_robot_sim()
    sim.run(40.0, stop=lambda s: s.history[-1]['robot2'].phase == 'transport')
    start = sim.now
    sim.blocked['robot2'] = (start, start + 1000.0)
    sim.blocked['robot1'] = (start, start + 1000.0)  # both stuck: the lead would ping-pong
    hold = NegotiationParams().switch_hold_s
    sim.run(start + 2.0 * hold + 1.0)
    switches = []  # (stamp, (old, new)) without the repeated copies
    for m in sim.sent:
        if m.kind == 'role_switch':
            key = (m.body.old_leader, m.body.new_leader)
            if not switches or switches[-1][1] != key:
                switches.append((m.stamp_s, key))
    switches = [t for t, _ in switches]
    assert len(switches) >= 2
    assert all(b - a >= hold - 1e-6 for a, b in zip(switches, switches[1:]))
