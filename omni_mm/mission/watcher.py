# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Stop a runner's children, and clean up after them, when the runner dies without doing it.

A runner killed with SIGKILL (or by the OOM killer) cannot stop its children, and they run in
their own sessions, so nothing else would. The :class:`~omni_mm.mission.supervisor.Supervisor`
of ``mission`` therefore starts this small watcher (``python -m omni_mm.mission.watcher``) in a
session of its own, with a pipe on its stdin, and tells it one line at a time:

``child PID``
    a child started, in its own process group ``PID``
``gone PID``
    the runner reaped that child
``tmp PATH`` / ``kept PATH``
    a temporary file (the recording's) to remove if the runner dies / no longer to remove
``done``
    the runner stopped every child itself: exit

While it waits it notes the Fast DDS shared-memory files each live child holds
(:func:`~omni_mm.mission.supervisor.owned_shm_files`): a new child every ``--scan-period``, then
less and less often while its files stay the same (they are made at start-up; reading a
process's memory map is the costly part), at most ``--scan-max`` apart; and every live child
once more before the clean-up. End of file without ``done`` means
the runner died: each child's process group gets SIGTERM, then after ``--term-wait`` seconds
SIGKILL; then the shared-memory files of those children are removed where no live process holds
their lock (:func:`~omni_mm.mission.supervisor.remove_shm_files`), and the temporary files too.
A child is recognised by its pid *and* its start time, so a reused pid is never signalled.
"""

import argparse
import os
from pathlib import Path
import select
import signal
import sys
import time
from typing import Dict, List, Optional, Sequence, Set, Tuple

from omni_mm.mission.supervisor import owned_shm_files, remove_shm_files, SHM_DIR


def start_time(pid: int) -> Optional[str]:
    """Return a process's start time (``/proc/<pid>/stat`` field 22), ``None`` when gone."""
    try:
        text = Path(f'/proc/{pid}/stat').read_text()
    except OSError:
        return None
    fields = text.rsplit(')', 1)[-1].split()
    if len(fields) < 20 or fields[0] == 'Z':
        return None
    return fields[19]


class Watch:
    """What the watcher knows: the children, their shared-memory files, the temporary files."""

    def __init__(self, shm_dir: Path = SHM_DIR) -> None:
        self.shm_dir = shm_dir
        self.children: Dict[int, Optional[str]] = {}
        self.shm: Dict[int, List[str]] = {}
        self.tmp: Set[str] = set()
        self.done = False
        #: per child: (when it is scanned next, the interval that led there), monotonic s
        self._schedule: Dict[int, Tuple[float, float]] = {}

    def line(self, text: str) -> None:
        """Apply one line of the protocol (unknown lines are ignored)."""
        word, _, rest = text.strip().partition(' ')
        if word == 'child' and rest.isdigit():
            pid = int(rest)
            self.children[pid] = start_time(pid)
            self.scan([pid])
        elif word == 'gone' and rest.isdigit():
            self.children.pop(int(rest), None)
            self._schedule.pop(int(rest), None)
        elif word == 'tmp' and rest:
            self.tmp.add(rest)
        elif word == 'kept' and rest:
            self.tmp.discard(rest)
        elif word == 'done':
            self.done = True

    def scan(self, pids: Optional[Sequence[int]] = None) -> None:
        """Note the shared-memory files of live children (a dead one's list is kept)."""
        for pid in list(self.children) if pids is None else pids:
            if self._same(pid):
                names = owned_shm_files(pid, self.shm_dir)
                if names:
                    self.shm[pid] = names

    def scan_due(self, now_s: float, period_s: float, max_period_s: float) -> List[int]:
        """
        Scan the children due at ``now_s``; return their pids.

        A child is scanned ``period_s`` after it was registered, then each interval doubles
        while its files stay the same (up to ``max_period_s``) and falls back to ``period_s``
        when they change.
        """
        due = []
        for pid in list(self.children):
            when, interval = self._schedule.get(pid, (now_s, period_s / 2.0))
            if when > now_s:
                continue
            before = self.shm.get(pid)
            self.scan([pid])
            interval = min(max_period_s, interval * 2.0) \
                if self.shm.get(pid) == before else period_s
            self._schedule[pid] = (now_s + interval, interval)
            due.append(pid)
        return due

    def _same(self, pid: int) -> bool:
        """Return whether ``pid`` is still the child that was registered (not a reused pid)."""
        known = self.children.get(pid)
        return known is not None and start_time(pid) == known

    def alive(self) -> List[int]:
        """Return the registered children that still run."""
        return [pid for pid in self.children if self._same(pid)]

    def _signal(self, pids: Sequence[int], signum: int) -> None:
        for pid in pids:
            try:
                os.killpg(pid, signum)
            except (ProcessLookupError, PermissionError):
                pass

    def clean_up(self, term_wait_s: float, kill_wait_s: float = 2.0,
                 poll_s: float = 0.02) -> List[str]:
        """Stop every child left (SIGTERM, then SIGKILL); remove their files; return those."""
        self.scan()
        pending = self.alive()
        self._signal(pending, signal.SIGTERM)
        pending = self._wait(pending, term_wait_s, poll_s)
        if pending:
            self.scan(pending)
            self._signal(pending, signal.SIGKILL)
            self._wait(pending, kill_wait_s, poll_s)
        # grandchildren left in the group of a child that has exited go too; a pid alive with
        # another start time is a stranger (while a group lives, its id is never reused)
        self._signal([pid for pid, known in self.children.items()
                      if known is not None and start_time(pid) in (None, known)],
                     signal.SIGKILL)
        removed = []
        for names in self.shm.values():
            removed += remove_shm_files(names, self.shm_dir)
        for path in sorted(self.tmp):
            try:
                os.unlink(path)
                removed.append(path)
            except OSError:
                pass
        return removed

    def _wait(self, pids: Sequence[int], timeout_s: float, poll_s: float) -> List[int]:
        deadline = time.monotonic() + timeout_s
        pending = list(pids)
        while pending and time.monotonic() < deadline:
            time.sleep(poll_s)
            pending = [pid for pid in pending if self._same(pid)]
        return pending


def watch(stream, watch_state: Watch, *, scan_period_s: float, term_wait_s: float,
          scan_max_s: float = 4.0) -> int:
    """Follow the runner's lines until ``done`` or end of file; clean up on the latter."""
    fd = stream.fileno()
    buffer = b''
    next_scan = time.monotonic() + scan_period_s
    while True:
        ready, _, _ = select.select([fd], [], [], max(0.0, next_scan - time.monotonic()))
        if ready:
            chunk = os.read(fd, 65536)
            if not chunk:
                break
            buffer += chunk
            *lines, buffer = buffer.split(b'\n')
            for line in lines:
                watch_state.line(line.decode('utf-8', 'replace'))
            if watch_state.done:
                return 0
        if time.monotonic() >= next_scan:
            watch_state.scan_due(time.monotonic(), scan_period_s, scan_max_s)
            next_scan = time.monotonic() + scan_period_s
    if buffer:
        watch_state.line(buffer.decode('utf-8', 'replace'))
    if watch_state.done:
        return 0
    removed = watch_state.clean_up(term_wait_s)
    if removed:
        print(f'mission watcher: the runner died; removed {len(removed)} files it left',
              file=sys.stderr)
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run the watcher on stdin (see the module's text)."""
    parser = argparse.ArgumentParser(prog='python -m omni_mm.mission.watcher')
    parser.add_argument('--scan-period', type=float, default=0.25, metavar='S')
    parser.add_argument('--scan-max', type=float, default=4.0, metavar='S')
    parser.add_argument('--term-wait', type=float, default=2.0, metavar='S')
    parser.add_argument('--shm-dir', type=Path, default=SHM_DIR)
    opts = parser.parse_args(argv)
    for signum in (signal.SIGINT, signal.SIGHUP, signal.SIGPIPE):
        signal.signal(signum, signal.SIG_IGN)   # only the end of its pipe stops it
    return watch(sys.stdin.buffer, Watch(opts.shm_dir), scan_period_s=opts.scan_period,
                 term_wait_s=opts.term_wait, scan_max_s=opts.scan_max)


if __name__ == '__main__':
    sys.exit(main())
