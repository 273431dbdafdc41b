# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The lockstep barrier: who must report before the simulator publishes its next step.

In lockstep the simulator publishes the state of step k (simulated time t_k), waits for every
robot's commands stamped t_k, integrates to t_k+1, and publishes that state only once every
agent process (a *participant*) with work due at or before t_k has done it. A participant
reports on ``/sim/lockstep`` the simulated time whose work it has done and the next simulated
time at which it has work due (its next timer); the simulator waits for it only in the rounds
where that time has come. So a perception or behaviour tick due at t_k always runs before the
world moves on, however busy the host (docs/simulator.md, "Lockstep").

A participant that does not report within the round's time-out is marked *late*: the round
goes on without it, the time-out is counted, and it is not waited for again until it reports
(a frozen or dead process stalls the world once, for one time-out, then its robot's watchdog
and its partners deal with it). Pure Python: the node converts messages to these calls.
"""

from typing import Dict, List, Set

#: "no work due ever" (a participant without timers), in ns
NEVER_NS = 2 ** 62


class LockstepBarrier:
    """The participants' next due times, and which of them the round waits for."""

    def __init__(self) -> None:
        """Start with no participant."""
        self.next_due_ns: Dict[str, int] = {}
        self.done_ns: Dict[str, int] = {}
        self.late: Set[str] = set()
        self.timeouts: Dict[str, int] = {}

    def report(self, name: str, done_ns: int, next_due_ns: int) -> None:
        """
        Record that ``name`` has done its work up to ``done_ns``, next due at ``next_due_ns``.

        A report older than one already heard (reordered delivery) is ignored; a report brings
        a late participant back.
        """
        if done_ns < self.done_ns.get(name, -1):
            return
        self.done_ns[name] = int(done_ns)
        self.next_due_ns[name] = int(next_due_ns)
        self.late.discard(name)

    def waiting(self, t_ns: int) -> List[str]:
        """Return the participants (not late) with work due at or before ``t_ns`` not yet done."""
        return sorted(name for name, due in self.next_due_ns.items()
                      if due <= t_ns and name not in self.late)

    def time_out(self, names: List[str]) -> None:
        """Mark ``names`` late (not waited for until they report again) and count it."""
        for name in names:
            self.late.add(name)
            self.timeouts[name] = self.timeouts.get(name, 0) + 1

    @property
    def participants(self) -> int:
        """Return how many participants have reported at least once."""
        return len(self.next_due_ns)
