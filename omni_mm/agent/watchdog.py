# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The watchdog (the thesis' malfunction detector): pure logic with an injected clock.

It is told when each watched stream delivered a message (:meth:`Watchdog.heard`), when a
carrying partner's team heartbeat arrived, who the partners are, where the robot is and whether
it is commanded to move. :meth:`Watchdog.check` then gives the verdict:

* a **fault** is a watched stream silent longer than its time-out once it has been heard (a dead
  sibling node such as perception or impedance_control, or a stale sensor such as odom or
  sonar), a carrying partner whose heartbeat is older than ``partner_timeout_s``, or a partner
  that reports a fault itself; any fault **trips** the latched e-stop;
* **blocked** is "commanded to move but less than ``min_progress_m`` of progress over
  ``no_progress_s``": it does not trip (the team switches roles instead) unless
  ``trip_on_blocked``.

A partner's heartbeat counts by its arrival, if it is fresh: one stamped more than
``partner_timeout_s`` before the receiver's clock (a paused partner's backlog, a replay) is
dropped (:attr:`Watchdog.stale_heartbeats`) and does not make the partner look alive. Which
robot a heartbeat is from is established before (the signature, :mod:`omni_mm.agent.team_auth`);
its ``fault`` is about that robot only, and only a carrying partner's counts.

A trip stays latched until :meth:`Watchdog.reset` is called while no fault is active (or, when
``auto_reset_s`` > 0, until no fault has been active for that long). The worst detection latency
is a stream's time-out plus the check period; the defaults keep it at 0.25 s.

Nobody watches the watchdog itself with this class: its node renews ``e_stop`` at every check,
and the nodes that act on it keep a :class:`DeadMansSwitch` on those renewals (the impedance
controller holds the robot still, negotiation tells the team of a fault), so that a dead or
frozen watchdog stops its robot within their own budget in simulated time.

Pure Python: no ROS import here.
"""

from collections import deque
from dataclasses import dataclass
import math
from typing import Deque, Dict, List, Optional, Sequence, Tuple

from omni_mm.params import ConfigError, param, validate


@dataclass(frozen=True)
class WatchdogParams:
    """Parameters of the watchdog (``config/watchdog.yaml``)."""

    robot_id: str = param('', 'id of the watched robot; empty = the node namespace')
    check_period_s: float = param(0.05, 'period of the checks', unit='s', low=0.001, high=10.0)
    status_period_s: float = param(0.5, 'period of diagnostics and watchdog_state (and on '
                                   'every change)', unit='s', low=0.01, high=60.0)
    streams: Tuple[str, ...] = param(
        ('odom', 'joint_states', 'sonar', 'perception', 'behaviour_state', 'joint_commands',
         'negotiation'),
        'watched topics (relative names, in the robot namespace; negotiation = own team '
        'heartbeats)', min_length=0)
    stream_timeouts_s: Tuple[float, ...] = param(
        (0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2), 'silence after which each stream is a fault',
        unit='s', low=0.001, high=600.0, min_length=0)
    partner_timeout_s: float = param(0.2, 'a carrying partner silent this long is lost',
                                     unit='s', low=0.001, high=600.0)
    trip_on_partner_fault: bool = param(True, 'a partner reporting a fault trips this robot too')
    no_progress_s: float = param(2.0, 'window over which a commanded robot must progress',
                                 unit='s', low=0.01, high=600.0)
    min_progress_m: float = param(0.05, 'progress expected over no_progress_s', unit='m',
                                  low=0.0, high=100.0)
    trip_on_blocked: bool = param(False, 'a blocked robot trips the e-stop (else only reported)')
    auto_reset_s: float = param(0.5, 'reset by itself once no fault for this long (0 = only by '
                                'the reset service)',
                                unit='s', low=0.0, high=3600.0)

    def __post_init__(self) -> None:
        """Validate every field and the pairing of streams with time-outs."""
        validate(self)
        if len(self.streams) != len(self.stream_timeouts_s):
            raise ConfigError(f'stream_timeouts_s: {len(self.stream_timeouts_s)} values for '
                              f'{len(self.streams)} streams')
        if len(set(self.streams)) != len(self.streams):
            raise ConfigError(f'streams: duplicate names in {list(self.streams)}')

    @property
    def worst_latency_s(self) -> float:
        """Return the worst detection latency (s): largest time-out plus one check period."""
        timeouts = list(self.stream_timeouts_s) + [self.partner_timeout_s]
        return max(timeouts) + self.check_period_s


@dataclass(frozen=True)
class Fault:
    """One active cause: a ``name`` (``stream/odom``, ``partner/robot2``) and a reason."""

    name: str
    reason: str


@dataclass(frozen=True)
class WatchdogStatus:
    """The verdict of one check."""

    stamp_s: float
    tripped: bool
    blocked: bool
    faults: Tuple[Fault, ...]
    trip_causes: Tuple[Fault, ...]

    def to_dict(self, robot: str) -> Dict[str, object]:
        """Return the JSON-ready ``watchdog_state`` payload."""
        return {'version': 1, 'stamp_s': float(max(self.stamp_s, 0.0)), 'robot': robot,
                'tripped': self.tripped, 'blocked': self.blocked,
                'faults': [{'name': f.name, 'reason': f.reason} for f in self.faults]}


class Watchdog:
    """Latched malfunction detector for one robot (see the module documentation)."""

    def __init__(self, params: WatchdogParams, now_s: float = 0.0) -> None:
        """Start with nothing heard, not tripped, at time ``now_s`` (s)."""
        self.params = params
        self._timeouts = dict(zip(params.streams, params.stream_timeouts_s))
        self._last: Dict[str, float] = {}
        self._partners: Tuple[str, ...] = ()
        self._partners_since_s = now_s
        self._partner_last: Dict[str, float] = {}
        self._partner_fault: Dict[str, bool] = {}
        self._track: Deque[Tuple[float, float, float]] = deque()
        self._commanded_since: Optional[float] = None
        self._tripped = False
        self._causes: Tuple[Fault, ...] = ()
        self._clear_since: Optional[float] = None
        self.trips = 0
        self.stale_heartbeats = 0

    # ------------------------------------------------------------------ inputs
    def heard(self, stream: str, now_s: float) -> None:
        """Record that ``stream`` delivered a message at ``now_s``; unknown names are ignored."""
        if stream in self._timeouts:
            self._last[stream] = max(now_s, self._last.get(stream, -math.inf))

    def set_partners(self, partners: Sequence[str], now_s: float) -> None:
        """Set the carrying partners to watch (empty when not carrying)."""
        partners = tuple(sorted(set(partners)))
        if partners != self._partners:
            self._partners_since_s = now_s
            self._partners = partners
            self._partner_last = {r: t for r, t in self._partner_last.items() if r in partners}

    def partner_heartbeat(self, robot: str, fault: bool, now_s: float,
                          stamp_s: Optional[float] = None) -> bool:
        """
        Record a team heartbeat from ``robot`` (any robot; only partners matter).

        :param stamp_s: the sender's stamp; older than ``partner_timeout_s``: dropped as stale
        :returns: whether it was taken
        """
        if stamp_s is not None and now_s - stamp_s > self.params.partner_timeout_s:
            self.stale_heartbeats += 1
            return False
        if robot not in self._partners and robot not in self._partner_last and \
                len(self._partner_last) >= 64:
            return False   # not a partner, and enough robots remembered already
        self._partner_last[robot] = max(now_s, self._partner_last.get(robot, -math.inf))
        self._partner_fault[robot] = bool(fault)
        return True

    def odom(self, x: float, y: float, now_s: float) -> None:
        """Record the robot position (m, map) for the progress check."""
        self._track.append((now_s, float(x), float(y)))
        horizon = now_s - self.params.no_progress_s - self.params.check_period_s
        while len(self._track) > 2 and self._track[1][0] <= horizon:
            self._track.popleft()

    def commanded(self, moving: bool, now_s: float) -> None:
        """Record whether the robot is commanded to move (progress expected)."""
        if moving and self._commanded_since is None:
            self._commanded_since = now_s
        elif not moving:
            self._commanded_since = None

    # ------------------------------------------------------------------ verdict
    def active_faults(self, now_s: float) -> Tuple[Fault, ...]:
        """Return the faults active at ``now_s`` (sorted by name)."""
        faults = []
        for stream, last in self._last.items():
            age = now_s - last
            if age > self._timeouts[stream]:
                faults.append(Fault(f'stream/{stream}', f'silent for {age:.3f} s '
                                    f'(limit {self._timeouts[stream]:.3f} s)'))
        for robot in self._partners:
            last = self._partner_last.get(robot, self._partners_since_s)
            last = max(last, self._partners_since_s)
            age = now_s - last
            if age > self.params.partner_timeout_s:
                faults.append(Fault(f'partner/{robot}', f'no heartbeat for {age:.3f} s '
                                    f'(limit {self.params.partner_timeout_s:.3f} s)'))
            elif self.params.trip_on_partner_fault and self._partner_fault.get(robot, False):
                faults.append(Fault(f'partner/{robot}', 'partner reports a fault'))
        return tuple(sorted(faults, key=lambda f: f.name))

    def blocked(self, now_s: float) -> bool:
        """Return whether the robot is commanded but made no progress over the window."""
        since = self._commanded_since
        if since is None or now_s - since < self.params.no_progress_s or not self._track:
            return False
        start = None
        for t, x, y in self._track:
            if t <= now_s - self.params.no_progress_s:
                start = (x, y)
        if start is None:
            return False
        _, x, y = self._track[-1]
        return math.hypot(x - start[0], y - start[1]) < self.params.min_progress_m

    def check(self, now_s: float) -> WatchdogStatus:
        """Evaluate every condition at ``now_s``; trip (latched) on any fault."""
        faults = self.active_faults(now_s)
        blocked = self.blocked(now_s)
        causes = faults + ((Fault('progress', 'no progress while commanded'),)
                           if blocked and self.params.trip_on_blocked else ())
        if causes:
            if not self._tripped:
                self.trips += 1
                self._causes = causes
            self._tripped = True
            self._clear_since = None
        elif self._tripped:
            if self._clear_since is None:
                self._clear_since = now_s
            if self.params.auto_reset_s > 0 and (
                    now_s - self._clear_since >= self.params.auto_reset_s):
                self._tripped = False
                self._causes = ()
        return WatchdogStatus(stamp_s=now_s, tripped=self._tripped, blocked=blocked,
                              faults=faults, trip_causes=self._causes)

    @property
    def tripped(self) -> bool:
        """Return whether the e-stop is latched."""
        return self._tripped

    def reset(self, now_s: float) -> Tuple[bool, str]:
        """Clear the trip if no fault is active; return (success, message)."""
        faults = self.active_faults(now_s)
        if self.blocked(now_s) and self.params.trip_on_blocked:
            faults += (Fault('progress', 'no progress while commanded'),)
        if faults:
            return False, 'cannot reset, still active: ' + '; '.join(
                f'{f.name}: {f.reason}' for f in faults)
        was = self._tripped
        self._tripped = False
        self._causes = ()
        self._clear_since = None
        return True, 'reset' if was else 'not tripped'

    def report(self, now_s: float) -> List[Tuple[str, int, str]]:
        """Return (name, level 0 ok / 1 warn / 2 error, message) for every watched item."""
        active = {f.name: f.reason for f in self.active_faults(now_s)}
        items = []
        for stream in self.params.streams:
            name = f'stream/{stream}'
            if name in active:
                items.append((name, 2, active[name]))
            elif stream in self._last:
                items.append((name, 0, f'age {now_s - self._last[stream]:.3f} s'))
            else:
                items.append((name, 1, 'not heard yet'))
        for robot in self._partners:
            name = f'partner/{robot}'
            items.append((name, 2, active[name]) if name in active else (name, 0, 'in contact'))
        blocked = self.blocked(now_s)
        items.append(('progress', (2 if self.params.trip_on_blocked else 1) if blocked else 0,
                      'no progress while commanded' if blocked else 'ok'))
        items.append(('e_stop', 2 if self._tripped else 0, 'tripped: ' + '; '.join(
            f.name for f in self._causes) if self._tripped else 'clear'))
        return items

    def forget(self, stream: str) -> None:
        """Stop watching ``stream`` until it is heard again (a node stopped on purpose)."""
        self._last.pop(stream, None)


class DeadMansSwitch:
    """
    The permission to move, renewed by every ``e_stop`` the watchdog publishes (one per check).

    Armed by the first renewal heard (a robot run without a watchdog is not held); from then
    on, no renewal for longer than ``timeout_s`` means that the watchdog is lost (killed,
    frozen): :meth:`silent_s` returns the silence, and the node holds its robot still until the
    renewals come back (a respawned watchdog). A renewal heard before the node's clock runs
    (``now_s`` ``None``: the latched value of a node started mid-mission) counts from the
    first time the switch is asked. Times are the node's (simulated) time, in s.

    :param timeout_s: the stated budget; ``0`` turns the switch off
    """

    def __init__(self, timeout_s: float) -> None:
        """Start disarmed: nothing heard."""
        if not (math.isfinite(timeout_s) and timeout_s >= 0.0):
            raise ConfigError(f'watchdog_timeout_s must be finite and >= 0, got {timeout_s}')
        self.timeout_s = float(timeout_s)
        self._last: Optional[float] = None
        self._pending = False
        self.lapses = 0
        self._lapsed = False

    @property
    def armed(self) -> bool:
        """Return whether a renewal was heard (and the switch is on)."""
        return self.timeout_s > 0.0 and (self._last is not None or self._pending)

    def heard(self, now_s: Optional[float]) -> None:
        """Record a renewal arriving at ``now_s`` (``None``: the clock does not run yet)."""
        if now_s is None:
            self._pending = self._last is None
            return
        self._last = max(now_s, self._last if self._last is not None else -math.inf)

    def silent_s(self, now_s: float) -> Optional[float]:
        """Return the silence of the watchdog at ``now_s`` if over budget, else ``None``."""
        if not self.armed:
            return None
        if self._last is None:      # heard before the clock ran: from now
            self._last, self._pending = now_s, False
        age = now_s - self._last
        lapsed = age > self.timeout_s
        if lapsed and not self._lapsed:
            self.lapses += 1
        self._lapsed = lapsed
        return age if lapsed else None
