# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Faults of a mission: injecting them, the respawn policy, and the timeline the report keeps.

``mission --inject ACTION:TARGET@TIME`` sends a signal to one node process when the simulated
time reaches ``TIME`` (``kill`` = SIGKILL, ``term`` = SIGTERM, ``stop`` = SIGSTOP, ``cont`` =
SIGCONT). ``TIME`` is simulated seconds, optionally followed by ``+Ww``: ``W`` seconds of wall
time after that (``cont:simulator@60+3w``: a simulator paused at 60 s cannot advance the
simulated time to its own resumption). ``TARGET`` is a child's name: ``robot2/negotiation`` with
``--processes``, ``robot2/agent`` composed, ``simulator``.

What happens when a node exits is the ``--on-node-exit`` policy: ``respawn`` (start it again
with the same command line, at most :attr:`RespawnPolicy.max_respawns` times per node, after a
back-off doubling each time), ``continue`` (only record it) or ``fail`` (end the mission).

:class:`FaultTimeline` gathers, for every fault, what the runner observes: the signal and the
exit, each robot's watchdog trips and clears (``watchdog_state`` stamps, simulated time), what
each robot tells the team of a fault of its own (team messages: how a robot whose watchdog is
lost says so), the simulator's e-stop of each robot (``world_state``), the respawn, and the
runner's own wall-clock detection of a simulator that publishes no world state
(:meth:`FaultTimeline.simulator_stalled`: in lockstep the simulated time stops with the
simulator, so no agent can see it). Pure Python: no ROS import.
"""

import dataclasses
import math
import re
import signal
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

#: the ``--inject`` actions and their signals
ACTIONS = {'kill': signal.SIGKILL, 'term': signal.SIGTERM, 'stop': signal.SIGSTOP,
           'cont': signal.SIGCONT}
#: the ``--on-node-exit`` policies
ON_NODE_EXIT = ('respawn', 'continue', 'fail')
#: simulated time after a stalled simulator resumed within which the robots' trips are its own
STALL_AFTERMATH_S = 1.0

#: the silence a watchdog fault reports: 'silent for 0.213 s', 'no heartbeat for 0.240 s'
_SILENCE = re.compile(r'for ([0-9.]+) s')
_INJECT = re.compile(r'^(?P<action>[a-z]+):(?P<target>[A-Za-z0-9_/]+)@(?P<sim>[0-9.]+)'
                     r'(?:\+(?P<wall>[0-9.]+)w)?$')


class FaultError(ValueError):
    """A bad ``--inject`` or ``--on-node-exit`` value (one line naming it)."""


@dataclasses.dataclass(frozen=True)
class Injection:
    """One planned fault: ``action`` on ``target`` at ``at_s`` simulated (+ ``wall_delay_s``)."""

    action: str
    target: str
    at_s: float
    wall_delay_s: float = 0.0
    text: str = ''

    @property
    def signum(self) -> int:
        """Return the signal this injection sends."""
        return int(ACTIONS[self.action])


def _seconds(text: str, what: str, spec: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise FaultError(f'--inject {spec}: {what} {text!r} is not a number of seconds') from None
    if not math.isfinite(value) or value < 0.0:
        raise FaultError(f'--inject {spec}: {what} {text!r} must be finite and >= 0')
    return value


def parse_injection(spec: str) -> Injection:
    """
    Parse ``ACTION:TARGET@TIME[+Ww]``.

    :raises FaultError: naming what is wrong
    """
    match = _INJECT.match(spec.strip())
    if match is None:
        raise FaultError(f'--inject {spec}: expected ACTION:TARGET@TIME (e.g. '
                         'kill:robot2/negotiation@60, cont:simulator@60+3w)')
    action = match.group('action')
    if action not in ACTIONS:
        raise FaultError(f'--inject {spec}: unknown action {action!r} (known: '
                         f'{", ".join(ACTIONS)})')
    at_s = _seconds(match.group('sim'), 'time', spec)
    wall = _seconds(match.group('wall'), 'wall delay', spec) if match.group('wall') else 0.0
    return Injection(action, match.group('target').strip('/'), at_s, wall, spec.strip())


def parse_injections(specs: Sequence[str], targets: Sequence[str]) -> List[Injection]:
    """
    Parse every ``--inject`` and check that each target is a child of this mission.

    :param targets: the children's names (``simulator``, ``robot1/perception``, ...)
    :raises FaultError: naming the first bad one
    """
    injections = [parse_injection(s) for s in specs]
    for inj in injections:
        if inj.target not in targets:
            near = [t for t in targets if t.split('/')[-1] == inj.target.split('/')[-1]
                    or t.split('/')[0] == inj.target.split('/')[0]]
            raise FaultError(f'--inject {inj.text}: no node {inj.target!r} in this mission '
                             f'(nodes: {", ".join(near or targets) or "none"})')
    return sorted(injections, key=lambda i: (i.at_s, i.wall_delay_s))


@dataclasses.dataclass(frozen=True)
class RespawnPolicy:
    """
    When an exited node is started again.

    :param max_respawns: respawns per node at most; then it stays down (recorded)
    :param backoff_s: wall time before the first respawn; doubled at each next one
    """

    max_respawns: int = 3
    backoff_s: float = 0.5

    def __post_init__(self) -> None:
        """Check the bounds."""
        if self.max_respawns < 0:
            raise FaultError(f'max_respawns must be >= 0, got {self.max_respawns}')
        if not (math.isfinite(self.backoff_s) and self.backoff_s >= 0.0):
            raise FaultError(f'backoff_s must be finite and >= 0, got {self.backoff_s}')

    def delay_s(self, done: int) -> Optional[float]:
        """Return the wait before the next respawn after ``done`` respawns (``None``: no more)."""
        if done >= self.max_respawns:
            return None
        return self.backoff_s * (2.0 ** done)


def robot_of(node: str) -> Optional[str]:
    """Return the robot of a child's name (``robot2/negotiation`` -> ``robot2``), else ``None``."""
    return node.split('/')[0] if '/' in node else None


def kind_of(returncode: Optional[int]) -> Optional[str]:
    """Return ``signal SIGKILL`` or ``exit code 1`` for a child's return code."""
    if returncode is None:
        return None
    if returncode < 0:
        try:
            return f'signal {signal.Signals(-returncode).name}'
        except ValueError:
            return f'signal {-returncode}'
    return f'exit code {returncode}'


def _r(value: Optional[float]) -> Optional[float]:
    return None if value is None else round(value, 3)


@dataclasses.dataclass
class Fault:
    """One fault and what followed (times: ``*_wall_s`` since the start, ``*_sim_s``)."""

    node: str
    action: str                         # kill/term/stop/cont, or exit (nobody injected it)
    signal: Optional[str]
    injected_wall_s: Optional[float]
    injected_sim_s: float
    pid: Optional[int] = None
    exit_kind: Optional[str] = None
    exited_wall_s: Optional[float] = None
    exited_sim_s: Optional[float] = None
    respawned_wall_s: Optional[float] = None
    respawned_sim_s: Optional[float] = None
    respawn_pid: Optional[int] = None
    respawns: int = 0
    gave_up: bool = False
    policy: str = ''
    #: the runner's own detection of a simulator fault (wall clock: no new world state)
    stall_wall_s: Optional[float] = None
    stall_sim_s: Optional[float] = None
    stall_silent_s: Optional[float] = None
    resumed_wall_s: Optional[float] = None
    resumed_sim_s: Optional[float] = None


class FaultTimeline:
    """
    The faults of one mission and the observations that time them.

    :param robots: every robot of the mission
    """

    def __init__(self, robots: Sequence[str]) -> None:
        self.robots = list(robots)
        self.faults: List[Fault] = []
        #: per robot: (simulated s, tripped, causes, silence) at each change of its watchdog;
        #: silence = the longest silence a cause reports (s), what the watchdog's budget bounds
        self.watchdog: Dict[str, List[Tuple[float, bool, Tuple[str, ...], Optional[float]]]] = {
            r: [] for r in robots}
        #: per robot: (simulated s, stopped) at each change of the simulator's e-stop
        self.stopped: Dict[str, List[Tuple[float, bool]]] = {r: [] for r in robots}
        #: per robot: (simulated s, fault) at each change of what its team messages tell of a
        #: fault of its own (heartbeats; a robot whose watchdog is lost tells it so too)
        self.told: Dict[str, List[Tuple[float, bool]]] = {r: [] for r in robots}
        self._partners: Dict[str, Tuple[str, ...]] = {}

    # --- observations ---

    def watchdog_state(self, robot: str, data: Mapping[str, Any]) -> None:
        """Take one ``<robot>/watchdog_state``: keep its changes of ``tripped``."""
        series = self.watchdog.setdefault(robot, [])
        tripped = bool(data.get('tripped'))
        if series and series[-1][1] == tripped:
            return
        faults = [f for f in data.get('faults') or () if isinstance(f, Mapping)]
        causes = tuple(str(f.get('name')) for f in faults)
        ages = [float(m.group(1)) for m in (_SILENCE.search(str(f.get('reason', '')))
                                            for f in faults) if m]
        series.append((float(data.get('stamp_s', 0.0)), tripped, causes,
                       max(ages) if ages else None))

    def world_estop(self, robot: str, stopped: bool, sim_s: float) -> None:
        """Take a robot's e-stop as the simulator applies it (``world_state``)."""
        series = self.stopped.setdefault(robot, [])
        if (not series and stopped) or (series and series[-1][1] != stopped):
            series.append((sim_s, bool(stopped)))

    def team_message(self, robot: str, kind: str, body: Any, stamp_s: float) -> None:
        """
        Take one admitted team message of ``robot``: keep the changes of its own fault.

        A heartbeat says it (``fault``); a ``blocked`` for a fault says it at once.
        """
        if kind == 'heartbeat':
            fault = bool(getattr(body, 'fault', False))
        elif kind == 'blocked' and getattr(body, 'reason', None) == 'fault' and \
                getattr(body, 'blocked', False):
            fault = True
        else:
            return
        series = self.told.setdefault(robot, [])
        if (not series and fault) or (series and series[-1][1] != fault):
            series.append((float(stamp_s), fault))

    def partners(self, robot: str, partners: Sequence[str]) -> None:
        """Set the carrying partners of ``robot`` (from its assignment)."""
        if partners:
            self._partners[robot] = tuple(p for p in partners if p != robot)

    # --- the faults ---

    def injected(self, inj: Injection, pid: Optional[int], wall_s: float, sim_s: float,
                 policy: str) -> Fault:
        """Record that ``inj`` was sent to process ``pid``."""
        fault = Fault(inj.target, inj.action, signal.Signals(inj.signum).name, wall_s, sim_s,
                      pid=pid, policy=policy)
        self.faults.append(fault)
        return fault

    def exited(self, node: str, pid: int, returncode: int, wall_s: float, sim_s: float,
               policy: str) -> Fault:
        """Record that ``node`` exited: the fault injected into it, or a new one."""
        for fault in reversed(self.faults):
            if fault.node == node and fault.pid == pid and fault.exit_kind is None and \
                    fault.action != 'cont':
                break
        else:
            fault = Fault(node, 'exit', None, None, sim_s, pid=pid, policy=policy)
            self.faults.append(fault)
        fault.exit_kind = kind_of(returncode)
        fault.exited_wall_s, fault.exited_sim_s = wall_s, sim_s
        return fault

    def simulator_stalled(self, wall_s: float, sim_s: float, silent_s: float) -> Fault:
        """
        Record that no world state came for ``silent_s`` of wall time (the runner's budget).

        It is the outcome of a ``stop``/``kill``/``term`` sent to the simulator and not yet
        answered by a stall; otherwise a new fault (``action`` ``stall``) that nobody injected.
        """
        for fault in reversed(self.faults):
            if fault.node == 'simulator' and fault.action in ('stop', 'kill', 'term') and \
                    fault.stall_wall_s is None and fault.exit_kind is None:
                break
        else:
            fault = Fault('simulator', 'stall', None, None, sim_s)
            self.faults.append(fault)
        fault.stall_wall_s, fault.stall_sim_s, fault.stall_silent_s = wall_s, sim_s, silent_s
        return fault

    def simulator_resumed(self, wall_s: float, sim_s: float) -> None:
        """Record that world states come again after a stall."""
        for fault in reversed(self.faults):
            if fault.stall_wall_s is not None and fault.resumed_wall_s is None:
                fault.resumed_wall_s, fault.resumed_sim_s = wall_s, sim_s
                return

    def respawned(self, fault: Fault, pid: int, wall_s: float, sim_s: float,
                  respawns: int) -> None:
        """Record that the node of ``fault`` was started again as ``pid``."""
        fault.respawned_wall_s, fault.respawned_sim_s = wall_s, sim_s
        fault.respawn_pid, fault.respawns = pid, respawns

    # --- the report ---

    def _first(self, robot: str, tripped: bool, after_s: float
               ) -> Optional[Tuple[float, Tuple[str, ...], Optional[float]]]:
        for t, value, causes, silence in self.watchdog.get(robot, ()):
            if value == tripped and t >= after_s - 1e-9:
                return t, causes, silence
        return None

    def _first_told(self, robot: str, fault: bool, after_s: float) -> Optional[float]:
        for t, value in self.told.get(robot, ()):
            if value == fault and t >= after_s - 1e-9:
                return t
        return None

    def _first_stop(self, robot: str, after_s: float) -> Optional[float]:
        for t, value in self.stopped.get(robot, ()):
            if value and t >= after_s - 1e-9:
                return t
        return None

    def _robot_view(self, robot: str, since_s: float, until_s: Optional[float]
                    ) -> Dict[str, Any]:
        trip = self._first(robot, True, since_s)
        if trip is not None and until_s is not None and trip[0] > until_s:
            trip = None
        clear = self._first(robot, False, trip[0]) if trip is not None else None
        stop = self._first_stop(robot, since_s)
        told = self._first_told(robot, True, since_s)
        if told is not None and until_s is not None and told > until_s:
            told = None
        told_clear = self._first_told(robot, False, told) if told is not None else None
        return {'robot': robot,
                'tripped_sim_s': _r(trip[0]) if trip else None,
                'detection_latency_s': _r(trip[0] - since_s) if trip else None,
                'causes': list(trip[1]) if trip else [],
                'silent_s': _r(trip[2]) if trip else None,
                'stopped_sim_s': _r(stop),
                'cleared_sim_s': _r(clear[0]) if clear else None,
                'told_sim_s': _r(told), 'told_cleared_sim_s': _r(told_clear)}

    def report(self) -> List[Dict[str, Any]]:
        """Return the report's ``faults`` list (msg_schemas/mission_report.schema.json)."""
        out = []
        ordered = sorted(self.faults, key=lambda f: f.injected_sim_s)
        for i, fault in enumerate(ordered):
            # a later fault's trips are its own
            nxt = next((f.injected_sim_s for f in ordered[i + 1:]
                        if f.action != 'cont' and f.injected_sim_s > fault.injected_sim_s),
                       None)
            robot = robot_of(fault.node)
            affected = [robot] if robot else list(self.robots)
            since = fault.injected_sim_s
            entry: Dict[str, Any] = {
                'node': fault.node, 'robot': robot, 'action': fault.action,
                'signal': fault.signal, 'pid': fault.pid, 'policy': fault.policy,
                'injected_wall_s': _r(fault.injected_wall_s), 'injected_sim_s': _r(since),
                'exit': fault.exit_kind, 'exited_wall_s': _r(fault.exited_wall_s),
                'exited_sim_s': _r(fault.exited_sim_s),
                'respawned_wall_s': _r(fault.respawned_wall_s),
                'respawned_sim_s': _r(fault.respawned_sim_s), 'respawn_pid': fault.respawn_pid,
                'respawns': fault.respawns, 'gave_up': fault.gave_up}
            if fault.action == 'cont':
                entry.update({'watchdogs': [], 'detected_sim_s': None,
                              'detection_latency_s': None, 'recovered_sim_s': None,
                              'runner': None, 'result': 'resumed'})
                out.append(entry)
                continue
            if fault.resumed_sim_s is not None:
                # a stalled simulator: the robots' reaction shows within a watchdog budget of
                # the simulated time moving again; a later trip is not this fault's
                end = fault.resumed_sim_s + STALL_AFTERMATH_S
                nxt = end if nxt is None else min(nxt, end)
            views = [self._robot_view(r, since, nxt) for r in affected]
            partners = sorted({p for r in affected for p in self._partners.get(
                r, [x for x in self.robots if x != r]) if p not in affected})
            views += [self._robot_view(p, since, nxt) for p in partners]
            # the faulty robot's watchdog trip, or what it told the team first (a lost
            # watchdog: its negotiation's dead man's switch; a frozen one trips on resuming)
            trips = [t for v in views[:len(affected)] for t in (v['tripped_sim_s'],
                                                                v['told_sim_s'])
                     if t is not None]
            detected = min(trips) if trips else None
            ends = [(v['tripped_sim_s'], v['cleared_sim_s']) for v in views] + [
                (v['told_sim_s'], v['told_cleared_sim_s']) for v in views]
            ends = [end for start, end in ends if start is not None]
            recovered = None
            if ends and all(end is not None for end in ends):
                recovered = max(ends)
            entry.update({
                'watchdogs': views, 'detected_sim_s': detected,
                'detection_latency_s': _r(detected - since) if detected is not None else None,
                'recovered_sim_s': recovered})
            if detected is None:
                result = 'not detected'
            elif recovered is not None:
                result = 'recovered'
            elif fault.exit_kind is not None and fault.respawned_sim_s is None:
                result = 'stopped, node stays down'
            else:
                result = 'stopped'
            entry['runner'] = self._runner_view(fault)
            if entry['runner'] is not None:
                # the runner's wall clock detects it (agents: the simulated time stopped too)
                entry['detected_sim_s'] = entry['runner']['detected_sim_s']
                entry['detection_latency_s'] = None
                result = 'resumed' if fault.resumed_wall_s is not None else 'mission ended'
            entry['result'] = result
            out.append(entry)
        return out

    @staticmethod
    def _runner_view(fault: Fault) -> Optional[Dict[str, Any]]:
        """Return what the runner saw of a simulator fault (wall clock), else ``None``."""
        if fault.node != 'simulator':
            return None
        if fault.stall_wall_s is not None:
            kind, wall, sim = 'no world state', fault.stall_wall_s, fault.stall_sim_s
        elif fault.exit_kind is not None:
            kind, wall, sim = 'exited', fault.exited_wall_s, fault.exited_sim_s
        else:
            return None
        since = fault.injected_wall_s
        return {'kind': kind, 'detected_wall_s': _r(wall), 'detected_sim_s': _r(sim),
                'detection_latency_wall_s': _r(wall - since) if since is not None else None,
                'silent_wall_s': _r(fault.stall_silent_s),
                'resumed_wall_s': _r(fault.resumed_wall_s),
                'resumed_sim_s': _r(fault.resumed_sim_s)}


class FaultDriver:
    """
    Send the planned injections and apply the ``--on-node-exit`` policy, once per runner poll.

    :param supervisor: the mission's :class:`omni_mm.mission.supervisor.Supervisor`
    :param injections: from :func:`parse_injections`
    :param policy: one of :data:`ON_NODE_EXIT`
    :param respawn: the respawn bounds
    :param timeline: where every fault is recorded
    :param wall0: the runner's start (``time.monotonic()``), origin of the ``*_wall_s`` times
    :param say: prints one progress line
    """

    def __init__(self, supervisor: Any, injections: Sequence[Injection], policy: str,
                 respawn: RespawnPolicy, timeline: FaultTimeline, wall0: float,
                 say: Any = None) -> None:
        if policy not in ON_NODE_EXIT:
            raise FaultError(f'--on-node-exit {policy}: expected one of {", ".join(ON_NODE_EXIT)}')
        self.supervisor = supervisor
        self.pending = list(injections)
        self.policy = policy
        self.respawn = respawn
        self.timeline = timeline
        self.wall0 = wall0
        self.say = say or (lambda text: None)
        self._reached: Dict[int, float] = {}
        self._due: List[Tuple[float, Any, Fault]] = []
        self._respawns: Dict[str, int] = {}

    def _current(self, name: str) -> Any:
        """Return the newest child called ``name`` (a respawned node's latest process)."""
        for child in reversed(self.supervisor.children):
            if child.name == name:
                return child
        return None

    def due(self, now: float, sim_s: float) -> bool:
        """Return whether an injection is to be sent now (the runner catches up first)."""
        return any(sim_s + 1e-9 >= inj.at_s and now - self._reached.get(id(inj), now)
                   >= inj.wall_delay_s for inj in self.pending)

    def inject(self, now: float, sim_s: float) -> None:
        """Send every injection whose time has come."""
        for inj in list(self.pending):
            if sim_s + 1e-9 < inj.at_s:
                continue
            key = id(inj)
            first = self._reached.setdefault(key, now)
            if now - first < inj.wall_delay_s:
                continue
            self.pending.remove(inj)
            child = self._current(inj.target)
            pid = child.pid if child is not None and child.returncode is None else None
            if pid is not None:
                self.supervisor.send(child, inj.signum)
            self.timeline.injected(inj, pid, now - self.wall0, sim_s, self.policy)
            self.say(f'fault injected: {inj.action} {inj.target} at t = {sim_s:.2f} s'
                     + ('' if pid is not None else ' (not running: nothing sent)'))

    def exited(self, child: Any, now: float, sim_s: float) -> Optional[str]:
        """
        Apply the policy to a child that exited; return the reason to end the mission, if any.

        The simulator's exit always ends it (a new simulator would start the world again).
        """
        fault = self.timeline.exited(child.name, child.pid, child.returncode, now - self.wall0,
                                     sim_s, self.policy)
        what = f'node {child.name} (pid {child.pid}) exited with {kind_of(child.returncode)}'
        if self.policy == 'fail' or child.name == 'simulator':
            return what
        if self.policy == 'respawn':
            done = self._respawns.get(child.name, 0)
            delay = self.respawn.delay_s(done)
            if delay is not None:
                self._due.append((now + delay, child, fault))
                self.say(f'{what}: respawning it in {delay:g} s')
                return None
            fault.gave_up = True
            self.say(f'{what}: {done} respawns already, it stays down')
            return None
        self.say(f'{what}: continuing without it')
        return None

    def respawn_due(self, now: float, sim_s: float) -> None:
        """Start again every exited node whose back-off has passed."""
        for item in list(self._due):
            when, child, fault = item
            if now < when:
                continue
            self._due.remove(item)
            new = self.supervisor.restart(child)
            count = self._respawns.get(child.name, 0) + 1
            self._respawns[child.name] = count
            self.timeline.respawned(fault, new.pid, now - self.wall0, sim_s, count)
            self.say(f'respawned {child.name} as pid {new.pid} at t = {sim_s:.2f} s')
