# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
One process' simulated clock, and its part in the simulator's lockstep round.

:class:`ProcessClock` is what every executable's ``main`` attaches to the nodes it runs (see
:func:`omni_mm.nodes.runner.run_nodes`):

* **One ``/clock`` subscription per process.** rclpy gives every node with ``use_sim_time``
  its own ``TimeSource`` and ``/clock`` subscription, so a composed agent took five deliveries
  of every simulator step. Here one subscription sets every node's clock, as rclpy's
  ``TimeSource`` does (the nodes keep ``use_sim_time`` true: ``ros2 param get`` says so).
* **The ticks, run in step.** The nodes' timers on simulated time (perception, behaviour,
  negotiation and watchdog ticks) are taken over: each clock message runs those that have come
  due, in the nodes' order, at the timers' own period and phase
  (:meth:`ProcessClock._take_timers`).
* **The lockstep report.** Once the due ticks of a step have returned, the process publishes
  on ``/sim/lockstep`` (``sensor_msgs/TimeReference``: ``header.stamp``
  = the simulated time whose work is done, ``time_ref`` = the next simulated time at which one
  of its timers is due, ``source`` = the participant's name). The simulator does not publish
  the next step before every participant with work due has reported
  (:class:`omni_mm.world.lockstep.LockstepBarrier`). Messages go out only in rounds with work
  due (20 Hz ticks: about 20 a simulated second per process), plus one when the process
  starts (transient local, so a simulator started later still hears it).

Outside lockstep nothing waits for the reports; they cost a message per tick.
"""

import os
import sys
from typing import List, Optional, Sequence

from builtin_interfaces.msg import Time
from omni_mm.nodes.interfaces import CLOCK_QOS, CLOCK_TOPIC, LOCKSTEP_QOS, LOCKSTEP_TOPIC
from omni_mm.world.lockstep import NEVER_NS
from rclpy.node import Node
from rclpy.time_source import TimeSource
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import TimeReference


def to_time_msg(ns: int) -> Time:
    """Return ``ns`` as a ``builtin_interfaces/Time`` (clamped to what it can hold)."""
    ns = max(0, min(int(ns), (2 ** 31 - 1) * 1_000_000_000))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def time_ns(stamp: Time) -> int:
    """Return a ``builtin_interfaces/Time`` as integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def participant_name(nodes: Sequence[Node]) -> str:
    """Return the process' lockstep name: its namespace, its executable and its pid."""
    namespace = nodes[0].get_namespace().rstrip('/')
    exe = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else 'python'
    return f'{namespace}/{exe}[{os.getpid()}]'


class _Tick:
    """A node timer on simulated time, run by :class:`ProcessClock` instead of the executor."""

    __slots__ = ('callback', 'period_ns', 'next_ns', 'timer')

    def __init__(self, timer, now_ns: int) -> None:
        self.timer = timer
        self.callback = timer.callback
        self.period_ns = int(timer.timer_period_ns)
        self.next_ns = now_ns + max(0, int(timer.time_until_next_call() or 0))


class ProcessClock:
    """The one ``/clock`` subscription of a process, its timers' schedule and its reports."""

    def __init__(self, nodes: Sequence[Node], name: Optional[str] = None) -> None:
        """
        Take over the simulated clock and the simulated-time timers of ``nodes``.

        Does nothing when no node uses simulated time.
        """
        self.nodes: List[Node] = [n for n in nodes if n.get_parameter('use_sim_time').value]
        self.name = name or (participant_name(nodes) if nodes else '')
        self.reports = 0
        self.ticks: List[_Tick] = []
        self._now_ns = 0
        self._declared_ns = -1
        if not self.nodes:
            self.source = None
            return
        self.source = TimeSource()
        self.source.ros_time_is_active = True
        for node in self.nodes:
            node._time_source.detach_node()     # drops the node's own /clock subscription
            self.source.attach_clock(node.get_clock())
        host = self.nodes[0]
        host.create_subscription(Clock, CLOCK_TOPIC, self._on_clock, CLOCK_QOS)
        self._pub = host.create_publisher(TimeReference, LOCKSTEP_TOPIC, LOCKSTEP_QOS)
        self._take_timers()
        self._report(done_ns=0)

    def _take_timers(self) -> None:
        """
        Move every active timer of the nodes into :attr:`ticks` (the rclpy timer is cancelled).

        rclpy's timers on simulated time are run by the executor whenever it notices the time
        jump; the events executor noticed some only after a wall-clock wait of its own, and
        nothing tells which have run. Here each clock message runs the due ticks itself, in the
        nodes' order, at the same phase and period as the timer (a tick overdue by several
        periods runs once, as rcl's timers do).
        """
        for node in self.nodes:
            for timer in node.timers:
                if not timer.is_canceled():
                    self.ticks.append(_Tick(timer, self._now_ns))
                    timer.cancel()

    def next_due_ns(self) -> int:
        """Return the simulated time (ns) at which the process' next tick is due."""
        return min((t.next_ns for t in self.ticks), default=NEVER_NS)

    def _on_clock(self, msg: Clock) -> None:
        self.source.clock_callback(msg)
        now = self._now_ns = time_ns(msg.clock)
        self._take_timers()     # timers created (or reset) since the last step
        ran = False
        for tick in self.ticks:
            if tick.next_ns <= now:
                if tick.period_ns > 0:
                    tick.next_ns += ((now - tick.next_ns) // tick.period_ns + 1) * tick.period_ns
                tick.callback()
                ran = True
        if ran or self._declared_ns <= now:
            self._report(now)

    def _report(self, done_ns: int) -> None:
        msg = TimeReference()
        msg.header.stamp = to_time_msg(done_ns)
        self._declared_ns = self.next_due_ns()
        msg.time_ref = to_time_msg(self._declared_ns)
        msg.source = self.name
        self._pub.publish(msg)
        self.reports += 1
