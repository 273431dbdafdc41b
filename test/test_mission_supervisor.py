# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""The mission's process supervisor against plain fake children (no ROS needed)."""

import fcntl
import os
from pathlib import Path
import signal
import subprocess
import sys
import textwrap
import time

from omni_mm.mission.supervisor import ChildSpec, owned_shm_files, Supervisor
import pytest

SLEEPER = textwrap.dedent("""
    import os, signal, subprocess, sys, time
    mode = sys.argv[1]
    if mode in ('ignore_int', 'ignore_all'):
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    if mode == 'ignore_all':
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if mode == 'grandchild':
        child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'])
        print('grandchild', child.pid, flush=True)
    if mode == 'crash':
        sys.exit(3)
    print('ready', flush=True)
    try:
        time.sleep(60)
    except KeyboardInterrupt:
        sys.exit(0)
""")

SHM_HOLDER = textwrap.dedent("""
    import fcntl, os, signal, sys, time
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    shm = sys.argv[1]
    held = []
    for name in ('fastdds_0123456789abcdef', 'fastdds_port7777', 'fastdds_port8888'):
        open(os.path.join(shm, name), 'w').close()
        lock = open(os.path.join(shm, name + '_el'), 'a')
        fcntl.flock(lock, fcntl.LOCK_SH | fcntl.LOCK_NB)
        held.append(lock)
    open(os.path.join(shm, 'sem.fastdds_port7777_mutex'), 'w').close()
    held.append(open(os.path.join(shm, 'fast_datasharing_01.0f.aa.bb_0.0.1.2'), 'w'))
    print('ready', flush=True)
    time.sleep(60)
""")


def _wait_for(predicate, timeout_s=15.0):
    """Wait (bounded) for a child process to reach a state; return whether it did."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return predicate()


def _alive(pid):
    try:
        state = Path(f'/proc/{pid}/stat').read_text().split(')')[-1].split()[0]
    except OSError:
        return False
    return state != 'Z'


def _ready(child):
    return 'ready' in child.log_path.read_text()


def _spec(tmp_path, name, mode):
    # written once: rewriting it for the next child truncated the file while the previous one
    # was still reading it, and that child ran an empty script (exited at once, log empty:
    # the escalation test failed waiting for 'stubborn' in a full-suite run)
    script = tmp_path / 'sleeper.py'
    if not script.exists():
        script.write_text(SLEEPER)
    return ChildSpec(name, [sys.executable, str(script), mode])


def test_a_crash_is_reported_once_with_its_exit_code(tmp_path):
    with Supervisor(log_dir=tmp_path / 'logs') as sup:
        child = sup.start(_spec(tmp_path, 'robot1/agent', 'crash'))
        assert _wait_for(lambda: child.process.poll() is not None)
        exited = sup.poll()
        assert [c.name for c in exited] == ['robot1/agent'] and exited[0].returncode == 3
        assert sup.poll() == []
        assert child.summary()['crashed'] is True
        assert child.log_path.name == 'robot1.agent.log'


def test_stop_escalates_sigint_sigterm_sigkill_and_leaves_no_process(tmp_path):
    # 3 s of SIGINT grace leaves the polite child room on a loaded 2-core host; the stubborn
    # ones use all of theirs anyway
    sup = Supervisor(log_dir=tmp_path / 'logs', sigint_wait_s=3.0, sigterm_wait_s=1.0,
                     sigkill_wait_s=2.0)
    with sup:
        polite = sup.start(_spec(tmp_path, 'polite', 'normal'))
        stubborn = sup.start(_spec(tmp_path, 'stubborn', 'ignore_int'))
        deaf = sup.start(_spec(tmp_path, 'deaf', 'ignore_all'))
        parent = sup.start(_spec(tmp_path, 'parent', 'grandchild'))
        for child in (polite, stubborn, deaf, parent):
            assert _wait_for(lambda c=child: _ready(c)), child.name
        grandchild = int(parent.log_path.read_text().split()[1])
        assert _alive(grandchild)
        started = time.monotonic()
        sup.stop_all()
        elapsed = time.monotonic() - started
    assert polite.signals == ['SIGINT'] and polite.returncode == 0
    assert stubborn.signals == ['SIGINT', 'SIGTERM'] and stubborn.returncode == -15
    assert deaf.signals == ['SIGINT', 'SIGTERM', 'SIGKILL'] and deaf.returncode == -9
    for child in (polite, stubborn, deaf, parent):
        assert not _alive(child.pid), child.name
        assert child.summary()['crashed'] is False
    assert _wait_for(lambda: not _alive(grandchild), 5.0), 'grandchild outlived the runner'
    assert elapsed < 3.0 + 1.0 + 2.0 + 3.0  # bounded by the configured waits (plus slack)


def test_sigkilled_child_leaves_no_shared_memory_but_shared_ports_survive(tmp_path):
    shm = tmp_path / 'shm'
    shm.mkdir()
    script = tmp_path / 'holder.py'
    script.write_text(SHM_HOLDER)
    stranger_lock = None
    stranger_file = shm / 'fastdds_fedcba9876543210_el'
    stranger_file.write_text('')
    sup = Supervisor(log_dir=tmp_path / 'logs', sigint_wait_s=0.2, sigterm_wait_s=0.2,
                     shm_dir=shm)
    with sup:
        child = sup.start(ChildSpec('holder', [sys.executable, str(script), str(shm)]))
        assert _wait_for(lambda: _ready(child))
        # Another live process (here: this test) also holds port 8888, as a second
        # participant on the same port would.
        stranger_lock = open(shm / 'fastdds_port8888_el', 'a')
        fcntl.flock(stranger_lock, fcntl.LOCK_SH | fcntl.LOCK_NB)
        owned = owned_shm_files(child.pid, shm)
        assert 'fastdds_0123456789abcdef_el' in owned
        assert 'fast_datasharing_01.0f.aa.bb_0.0.1.2' in owned
        assert 'fastdds_fedcba9876543210_el' not in owned
        sup.stop_all()
    try:
        assert child.returncode == -9
        left = sorted(p.name for p in shm.iterdir())
        assert left == ['fastdds_fedcba9876543210_el', 'fastdds_port8888', 'fastdds_port8888_el']
        assert 'sem.fastdds_port7777_mutex' in sup.removed_shm
    finally:
        stranger_lock.close()


def test_owned_shm_files_of_a_dead_process_is_empty():
    proc = subprocess.Popen([sys.executable, '-c', 'pass'])
    proc.wait()
    assert owned_shm_files(proc.pid) == []
    assert os.path.isdir('/proc/self/fd')


@pytest.mark.parametrize('fast', [False, True])
def test_hurry_cuts_the_waits_short(tmp_path, fast):
    sup = Supervisor(log_dir=tmp_path / 'logs', sigint_wait_s=30.0, sigterm_wait_s=30.0)
    with sup:
        deaf = sup.start(_spec(tmp_path, 'deaf', 'ignore_all'))
        assert _wait_for(lambda: _ready(deaf))
        sup.hurry = True
        started = time.monotonic()
        sup.stop_all(fast=fast)
        assert time.monotonic() - started < 10.0
    assert deaf.returncode == -9
    assert ('SIGINT' in deaf.signals) is (not fast)


def test_children_stop_at_sigint_even_when_the_runner_ignores_it(tmp_path):
    # a runner started in the background of a non-interactive shell has SIGINT ignored, which
    # its children would inherit (and so stop only at SIGTERM)
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        sup = Supervisor(log_dir=tmp_path / 'logs', sigint_wait_s=5.0, sigterm_wait_s=1.0,
                         sigkill_wait_s=2.0)
        with sup:
            polite = sup.start(_spec(tmp_path, 'polite', 'normal'))
            assert _wait_for(lambda: _ready(polite))
            sup.stop_all()
    finally:
        signal.signal(signal.SIGINT, previous)
    assert polite.signals == ['SIGINT'] and polite.returncode == 0


RUNNER = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from omni_mm.mission.supervisor import ChildSpec, Supervisor
    folder, mode, watch, shm, tmp = sys.argv[1:6]
    sup = Supervisor(log_dir=Path(folder) / 'logs', sigterm_wait_s=0.5, watch=watch == '1',
                     shm_dir=Path(shm))
    args = [sys.executable, str(Path(folder) / 'script.py')]
    a = sup.start(ChildSpec('a', args + [shm if mode == 'shm' else mode]))
    sup.watch_file(Path(tmp))
    print(a.pid, flush=True)
    time.sleep(60)
""")


def _runner(tmp_path, mode, watch, shm=None):
    """Start a runner (a Supervisor in a process of its own); return it and its child's pid."""
    (tmp_path / 'script.py').write_text(SHM_HOLDER if mode == 'shm' else SLEEPER)
    (tmp_path / 'runner.py').write_text(RUNNER)
    tmp = tmp_path / '.run.mcap.x.tmp'
    tmp.write_text('half')
    runner = subprocess.Popen(
        [sys.executable, str(tmp_path / 'runner.py'), str(tmp_path), mode, '1' if watch else '0',
         str(shm or tmp_path), str(tmp)], stdout=subprocess.PIPE, text=True)
    pid = int(runner.stdout.readline())
    assert _wait_for(lambda: 'ready' in (tmp_path / 'logs' / 'a.log').read_text())
    return runner, pid, tmp


@pytest.mark.parametrize('mode', ['plain', 'ignore_int'])
def test_children_die_with_a_sigkilled_runner_by_the_parent_death_signal(tmp_path, mode):
    runner, pid, tmp = _runner(tmp_path, mode, watch=False)
    assert _alive(pid)
    runner.kill()
    runner.wait()
    try:
        assert _wait_for(lambda: not _alive(pid), 5.0), 'the child outlived its runner'
    finally:
        if _alive(pid):
            os.killpg(pid, signal.SIGKILL)
    assert tmp.exists()   # without a watcher nothing removes the runner's temporary file


def test_the_watcher_kills_a_stubborn_child_and_removes_what_it_left(tmp_path):
    shm = tmp_path / 'shm'
    shm.mkdir()
    runner, pid, tmp = _runner(tmp_path, 'shm', watch=True, shm=shm)
    time.sleep(0.6)   # the watcher has noted the child's files (every 0.25 s)
    assert owned_shm_files(pid, shm)
    runner.kill()
    runner.wait()
    try:
        # SIGTERM (ignored by the holder), then SIGKILL after --term-wait 0.5 s
        assert _wait_for(lambda: not _alive(pid), 5.0), 'the child outlived its runner'
    finally:
        if _alive(pid):
            os.killpg(pid, signal.SIGKILL)
    assert _wait_for(lambda: not tmp.exists(), 5.0)
    assert _wait_for(lambda: sorted(p.name for p in shm.iterdir()) == [], 5.0), \
        sorted(p.name for p in shm.iterdir())


def test_the_watcher_exits_after_a_normal_stop_and_never_signals_a_stranger(tmp_path):
    from omni_mm.mission.watcher import start_time, Watch
    with Supervisor(log_dir=tmp_path, watch=True, sigint_wait_s=1.0) as supervisor:
        child = supervisor.start(_spec(tmp_path, 'a', 'plain'))
        assert _wait_for(lambda: _ready(child))
        watcher = supervisor.watcher
        assert watcher is not None and watcher.poll() is None
    assert watcher.wait(timeout=5.0) == 0 and supervisor.watcher is None
    # a pid registered with another start time (a reused pid) is not the child: left alone
    stranger = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(30)'],
                                start_new_session=True)
    try:
        assert start_time(stranger.pid) is not None
        watch = Watch(tmp_path)
        watch.children[stranger.pid] = 'not its start time'
        assert watch.alive() == []
        watch.clean_up(term_wait_s=0.1, kill_wait_s=0.1)
        time.sleep(0.2)
        assert stranger.poll() is None
    finally:
        stranger.kill()
        stranger.wait()


def test_the_watcher_scans_a_child_less_often_while_its_files_stay_the_same(monkeypatch):
    # reading a process's memory map is the costly part: a settled child is scanned every few
    # seconds, a child whose files change again every scan period
    from omni_mm.mission import watcher as watcher_module
    files = {'now': []}
    scans = []

    def owned(pid, shm_dir):
        scans.append(clock['t'])
        return list(files['now'])

    clock = {'t': 0.0}
    monkeypatch.setattr(watcher_module, 'owned_shm_files', owned)
    monkeypatch.setattr(watcher_module, 'start_time', lambda pid: 'started')
    watch = watcher_module.Watch(Path('/nonexistent'))
    watch.line('child 4242')
    scans.clear()
    while clock['t'] < 20.0:
        clock['t'] = round(clock['t'] + 0.25, 2)
        if clock['t'] == 10.0:
            files['now'] = ['fastdds_port7000_el']      # a late participant
        watch.scan_due(clock['t'], 0.25, 4.0)
    assert scans[:5] == [0.25, 0.5, 1.0, 2.0, 4.0]      # doubling while nothing changes
    assert all(b - a <= 4.0 for a, b in zip(scans, scans[1:]))
    noticed = next(t for t in scans if t >= 10.0)
    assert watch.shm[4242] == ['fastdds_port7000_el'] and noticed <= 12.0
    assert scans[scans.index(noticed) + 1] == noticed + 0.25   # changed: back to the period
    assert len(scans) < 20                              # against 80 at a fixed 0.25 s
    watch.line('gone 4242')
    assert watch.scan_due(30.0, 0.25, 4.0) == []
