# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Start, watch and stop the mission's node processes, leaving nothing behind.

Every child runs in its own session (so its own process group): a Ctrl-C typed in the terminal
reaches only the runner, which then stops the children in order: SIGINT to each group (what
``ros2 run`` users expect; rclpy shuts down cleanly), then SIGTERM, then SIGKILL, each with a
bounded wait. A process killed with SIGKILL cannot release its Fast DDS shared-memory files, so
just before that signal the supervisor notes the ``/dev/shm`` files the child holds open (the
``*_el`` lock files of the segments and ports it owns, and its ``fast_datasharing_*`` segments)
and removes them afterwards when no other process still holds their lock. Files of processes that
are not its children are never touched.

Children die with the runner: each is started with ``prctl(PR_SET_PDEATHSIG, SIGTERM)``, so the
kernel sends it SIGTERM when the runner dies, however it dies. With ``watch=True`` a watcher
process (:mod:`omni_mm.mission.watcher`) in its own session follows the children and, if the
runner dies without stopping them (SIGKILL), escalates to SIGKILL and removes the shared-memory
files they left and the runner's temporary files.
"""

import ctypes
import dataclasses
import fcntl
import os
from pathlib import Path
import signal
import subprocess
import sys
import time
from typing import Dict, IO, List, Mapping, Optional, Sequence

SHM_DIR = Path('/dev/shm')


@dataclasses.dataclass(frozen=True)
class ChildSpec:
    """
    How to start one child process.

    :param name: label used in logs and the report, e.g. ``simulator`` or ``robot1/agent``
    :param argv: the command line, executable first
    :param env: the complete environment of the child (``None``: inherit the runner's)
    """

    name: str
    argv: Sequence[str]
    env: Optional[Mapping[str, str]] = None


@dataclasses.dataclass
class Child:
    """A started child and what happened to it."""

    spec: ChildSpec
    process: subprocess.Popen
    log_path: Optional[Path]
    started_s: float
    returncode: Optional[int] = None
    signals: List[str] = dataclasses.field(default_factory=list)
    expected_exit: bool = False
    shm_files: List[str] = dataclasses.field(default_factory=list)

    @property
    def pid(self) -> int:
        """Return the child's process id (also its process group id)."""
        return self.process.pid

    @property
    def name(self) -> str:
        """Return the child's label."""
        return self.spec.name

    def summary(self) -> Dict[str, object]:
        """Return the plain-data record of this child for the report."""
        return {'name': self.name, 'pid': self.pid, 'argv': list(self.spec.argv),
                'exit_code': self.returncode, 'signals': list(self.signals),
                'crashed': self.returncode is not None and not self.expected_exit,
                'log': str(self.log_path) if self.log_path else None}


#: ``prctl(2)`` option: the signal a process gets when its parent dies (Linux)
PR_SET_PDEATHSIG = 1
try:
    _PRCTL = ctypes.CDLL(None, use_errno=True).prctl
except (AttributeError, OSError):   # not Linux: no parent-death signal
    _PRCTL = None


def _default_signals() -> None:
    """Reset SIGINT and SIGTERM to their default actions (in a child, before exec)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _child_setup(parent: int, reset_signals: bool) -> None:
    """
    Prepare a child between fork and exec: die with the parent; default signal actions.

    Runs in the forked child, so it only makes system calls (the prctl function was looked up in
    the parent). A parent that died before the prctl took effect is caught by ``getppid``.
    """
    if reset_signals:
        _default_signals()
    if _PRCTL is not None:
        _PRCTL(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
        if os.getppid() != parent:
            os.kill(os.getpid(), signal.SIGTERM)


def _signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return str(signum)


def owned_shm_files(pid: int, shm_dir: Path = SHM_DIR) -> List[str]:
    """
    Return the Fast DDS shared-memory file names that process ``pid`` owns.

    A Fast DDS participant keeps the ``_el`` lock file of each segment and port it created open
    for its whole life; data-sharing writers keep their ``fast_datasharing_*`` segment open or
    mapped. Reading ``/proc/<pid>/fd`` and ``/proc/<pid>/maps`` finds exactly those.

    :returns: base names in ``shm_dir`` (empty when the process is gone or not readable)
    """
    names = set()
    prefix = f'{shm_dir}/'
    fd_dir = f'/proc/{pid}/fd'
    try:
        entries = os.listdir(fd_dir)
    except OSError:
        entries = []
    for entry in entries:
        try:
            target = os.readlink(f'{fd_dir}/{entry}')
        except OSError:
            continue
        if target.startswith(prefix) and \
                target[len(prefix):].startswith(('fastdds_', 'fast_datasharing_')):
            names.add(target[len(prefix):])
    try:
        with open(f'/proc/{pid}/maps', encoding='utf-8', errors='replace') as handle:
            maps = handle.read()
    except OSError:
        maps = ''
    # a process maps a thousand files: look only at the lines naming a data-sharing segment
    needle = prefix + 'fast_datasharing_'
    start = maps.find(needle)
    while start >= 0:
        end = maps.find('\n', start)
        name = maps[start + len(prefix):end if end >= 0 else len(maps)].strip()
        if name and '/' not in name and ' ' not in name:
            names.add(name)
        start = maps.find(needle, start + len(needle))
    return sorted(names)


def _is_locked(path: Path) -> bool:
    """Return whether some live process holds the lock of ``path`` (as ``fastdds shm clean``)."""
    try:
        with open(path, 'ab') as handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                return True
            fcntl.flock(handle, fcntl.LOCK_UN)
            return False
    except OSError:
        return False


def remove_shm_files(names: Sequence[str], shm_dir: Path = SHM_DIR) -> List[str]:
    """
    Remove the segments, ports and data-sharing files behind ``names`` when no longer in use.

    For a lock file ``X_el`` (or ``X_sl``) the segment ``X``, both lock files and, for a port, its
    semaphore ``sem.X_mutex`` are removed, but only when no live process holds the lock, so a
    port shared with a process that is still running survives.

    :param names: base names as returned by :func:`owned_shm_files`
    :returns: the base names removed
    """
    removed = []
    for name in names:
        if name.endswith(('_el', '_sl')):
            base = name[:-3]
            lock = shm_dir / name
            if lock.exists() and _is_locked(lock):
                continue
            group = [base, base + '_el', base + '_sl']
            if base.startswith('fastdds_port'):
                group.append(f'sem.{base}_mutex')
        elif name.startswith('fast_datasharing_'):
            group = [name]
        else:
            continue
        for item in group:
            try:
                (shm_dir / item).unlink()
                removed.append(item)
            except FileNotFoundError:
                pass
            except OSError:
                pass
    return removed


class Supervisor:
    """
    Own a set of child processes: start them, report exits, stop them all.

    Use as a context manager so that the children are stopped whatever happens::

        with Supervisor(log_dir=folder) as supervisor:
            supervisor.start(ChildSpec('simulator', [exe, '--ros-args']))
            ...

    :param log_dir: folder for one ``<name>.log`` per child (stdout and stderr); ``None`` lets
        the children write to the runner's stdout/stderr
    :param sigint_wait_s: how long the children get to exit after SIGINT
    :param sigterm_wait_s: how long after SIGTERM
    :param sigkill_wait_s: how long after SIGKILL (the kernel needs a moment to reap)
    :param poll_s: polling period while waiting for exits
    :param shm_dir: where Fast DDS keeps its shared memory
    :param watch: start a watcher process (:mod:`omni_mm.mission.watcher`) with the first child,
        which stops the children and cleans up after them if this process dies first
    """

    def __init__(self, *, log_dir: Optional[Path] = None, sigint_wait_s: float = 5.0,
                 sigterm_wait_s: float = 3.0, sigkill_wait_s: float = 2.0,
                 poll_s: float = 0.02, shm_dir: Path = SHM_DIR, watch: bool = False) -> None:
        self.log_dir = Path(log_dir) if log_dir else None
        self.sigint_wait_s = sigint_wait_s
        self.sigterm_wait_s = sigterm_wait_s
        self.sigkill_wait_s = sigkill_wait_s
        self.poll_s = poll_s
        self.shm_dir = shm_dir
        self.children: List[Child] = []
        self.removed_shm: List[str] = []
        self._logs: List[IO[bytes]] = []
        self._reported: set = set()
        self.hurry = False
        self.watch = watch
        self.watcher: Optional[subprocess.Popen] = None

    def __enter__(self) -> 'Supervisor':
        """Return the supervisor."""
        return self

    def __exit__(self, *exc_info: object) -> None:
        """Stop every child, whatever brought us here."""
        self.stop_all()

    def start(self, spec: ChildSpec, *, append: bool = False) -> Child:
        """
        Start one child in its own session and process group.

        :param append: add to the child's log file instead of starting a new one (a respawn)
        :raises OSError: when the executable cannot be started
        """
        log_path = None
        out = None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            log_path = self.log_dir / (spec.name.strip('/').replace('/', '.') + '.log')
            out = open(log_path, 'ab' if append else 'wb')
            self._logs.append(out)
        # A runner started in the background of a non-interactive shell has SIGINT ignored,
        # and an ignored signal is inherited across exec: its children would then stop only at
        # SIGTERM. Give them the default dispositions back (only then: the hook runs between
        # fork and exec, and only calls signal()).
        ignored = signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        if self.watch and self.watcher is None:
            self._start_watcher()
        parent = os.getpid()
        process = subprocess.Popen(
            list(spec.argv), env=dict(spec.env) if spec.env is not None else None,
            stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT if out else None,
            start_new_session=True, preexec_fn=lambda: _child_setup(parent, ignored))
        child = Child(spec=spec, process=process, log_path=log_path, started_s=time.monotonic())
        self.children.append(child)
        self._tell(f'child {child.pid}')
        return child

    def restart(self, child: Child) -> Child:
        """
        Start an exited child again with the same command line and environment (a respawn).

        The shared-memory files the dead process left are removed first; its log goes on in the
        same file. The old :class:`Child` stays in :attr:`children` (the report lists both).
        """
        self.clean_dead()
        return self.start(child.spec, append=True)

    def send(self, child: Child, signum: int) -> None:
        """Send ``signum`` to a child's process group (fault injection), noting it."""
        if signum in (signal.SIGKILL, signal.SIGSTOP):
            child.shm_files = owned_shm_files(child.pid, self.shm_dir) or child.shm_files
        self._signal([child], signum)

    def _start_watcher(self) -> None:
        """Start the watcher in its own session, its stdin a pipe from this process."""
        self.watcher = subprocess.Popen(
            [sys.executable, '-m', 'omni_mm.mission.watcher', '--term-wait',
             str(self.sigterm_wait_s), '--shm-dir', str(self.shm_dir)],
            stdin=subprocess.PIPE, start_new_session=True, close_fds=True)

    def _tell(self, line: str) -> None:
        """Send one line to the watcher (a watcher that is gone is ignored)."""
        if self.watcher is None or self.watcher.stdin is None:
            return
        try:
            self.watcher.stdin.write(line.encode('utf-8') + b'\n')
            self.watcher.stdin.flush()
        except (BrokenPipeError, OSError, ValueError):
            pass

    def watch_file(self, path: Path, watched: bool = True) -> None:
        """Have the watcher remove ``path`` if this process dies (``watched=False``: no more)."""
        if self.watch and self.watcher is None:
            self._start_watcher()
        self._tell(f'{"tmp" if watched else "kept"} {path}')

    def _stop_watcher(self) -> None:
        """Tell the watcher every child is stopped; wait for it to exit."""
        if self.watcher is None:
            return
        self._tell('done')
        try:
            if self.watcher.stdin is not None:
                self.watcher.stdin.close()
        except OSError:
            pass
        try:
            self.watcher.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            self.watcher.kill()
            self.watcher.wait()
        self.watcher = None

    def poll(self) -> List[Child]:
        """Return the children that exited since the last call (each reported once)."""
        exited = []
        for child in self.children:
            if child.returncode is None:
                child.returncode = child.process.poll()
            if child.returncode is not None and child.pid not in self._reported:
                self._reported.add(child.pid)
                self._tell(f'gone {child.pid}')
                exited.append(child)
        return exited

    def running(self) -> List[Child]:
        """Return the children still running."""
        self.poll()
        return [c for c in self.children if c.returncode is None]

    def _signal(self, children: Sequence[Child], signum: int) -> None:
        for child in children:
            child.signals.append(_signal_name(signum))
            try:
                os.killpg(child.pid, signum)
            except ProcessLookupError:
                pass
            except PermissionError:
                pass

    def _wait(self, children: Sequence[Child], timeout_s: float) -> List[Child]:
        """Wait up to ``timeout_s`` for ``children`` to exit; return those still running."""
        deadline = time.monotonic() + timeout_s
        pending = list(children)
        while pending:
            pending = [c for c in pending if c.process.poll() is None]
            if not pending or time.monotonic() >= deadline or self.hurry:
                break
            time.sleep(self.poll_s)
        for child in children:
            if child.returncode is None:
                child.returncode = child.process.poll()
        return [c for c in pending if c.returncode is None]

    def stop_all(self, *, fast: bool = False) -> None:
        """
        Stop every running child: SIGINT, then SIGTERM, then SIGKILL, each waited for.

        Also sends SIGKILL to each child's process group at the end, so that grandchildren of a
        child that exited cannot outlive the runner.

        :param fast: skip the SIGINT stage (a second Ctrl-C); setting :attr:`hurry` while this
            runs (from a signal handler) cuts every remaining wait short
        """
        pending = self.running()
        for child in pending:
            child.expected_exit = True
        stages = [(signal.SIGTERM, self.sigterm_wait_s)]
        if not fast:
            stages.insert(0, (signal.SIGINT, self.sigint_wait_s))
        for signum, wait_s in stages:
            if not pending:
                break
            self._signal(pending, signum)
            for child in pending:       # a stopped (SIGSTOP) child acts on it only when resumed
                try:
                    os.killpg(child.pid, signal.SIGCONT)
                except (ProcessLookupError, PermissionError):
                    pass
            pending = self._wait(pending, wait_s)
        if pending:
            for child in pending:
                child.shm_files = owned_shm_files(child.pid, self.shm_dir)
            self._signal(pending, signal.SIGKILL)
            pending = self._wait(pending, self.sigkill_wait_s)
        for child in self.children:
            try:
                os.killpg(child.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            if child.returncode is None:
                try:
                    child.returncode = child.process.wait(timeout=self.sigkill_wait_s)
                except subprocess.TimeoutExpired:
                    pass
        self.clean_dead()
        for handle in self._logs:
            handle.close()
        self._logs = []
        if all(c.returncode is not None for c in self.children):
            self._stop_watcher()

    def note_shm(self) -> None:
        """
        Refresh the list of shared-memory files each running child owns.

        Called now and then while the mission runs, so that the files of a child that dies from
        SIGKILL sent by someone else (the OOM killer) can be removed too.
        """
        for child in self.children:
            if child.returncode is None:
                names = owned_shm_files(child.pid, self.shm_dir)
                if names:
                    child.shm_files = names

    def clean_dead(self) -> List[str]:
        """
        Remove the shared-memory files of children that died from a signal they could not catch.

        :returns: the base names removed
        """
        removed = []
        for child in self.children:
            if child.returncode is not None and child.returncode < 0 and child.shm_files:
                removed += remove_shm_files(child.shm_files, self.shm_dir)
                child.shm_files = []
        self.removed_shm += removed
        return removed

    def log_tail(self, child: Child, lines: int = 20) -> List[str]:
        """Return the last ``lines`` lines a child wrote (empty without a log file)."""
        if child.log_path is None:
            return []
        for handle in self._logs:
            try:
                handle.flush()
            except ValueError:
                pass
        try:
            text = child.log_path.read_bytes()[-64 * 1024:].decode('utf-8', 'replace')
        except OSError:
            return []
        return text.splitlines()[-lines:]
