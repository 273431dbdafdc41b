# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Report, picture and recording are written atomically: the old file or the new, never half."""

import json
import os
from pathlib import Path
import signal
import stat
import subprocess
import sys
import textwrap

from matplotlib.figure import Figure
from mcap.reader import make_reader
from omni_mm.mission import atomic
from omni_mm.mission.atomic import atomic_write, AtomicFile, write_bytes
from omni_mm.mission.plot import draw
from omni_mm.mission.recorder import McapRecorder
from omni_mm.mission.report import build_report, MissionTrace, ScenarioFacts
from omni_mm.nodes import mission
import pytest

OLD = b'the previous file\n'


class Crash(RuntimeError):
    """Raised by a writer half-way."""


def _leftovers(folder: Path):
    return sorted(p.name for p in folder.iterdir() if p.name.endswith('.tmp'))


@pytest.mark.parametrize('previous', [True, False])
def test_a_writer_that_raises_mid_way_leaves_the_previous_file_or_none(tmp_path, previous):
    target = tmp_path / 'out.bin'
    if previous:
        target.write_bytes(OLD)
    with pytest.raises(Crash):
        with atomic_write(target) as stream:
            stream.write(b'x' * 100_000)
            raise Crash()
    assert (target.read_bytes() == OLD) if previous else not target.exists()
    assert _leftovers(tmp_path) == []
    write_bytes(target, b'new')
    assert target.read_bytes() == b'new' and _leftovers(tmp_path) == []


def test_a_failed_fsync_or_rename_leaves_the_previous_file(tmp_path, monkeypatch):
    target = tmp_path / 'out.json'
    target.write_bytes(OLD)

    def no_space(fd):
        raise OSError(28, 'No space left on device')

    monkeypatch.setattr(atomic.os, 'fsync', no_space)
    with pytest.raises(OSError):
        write_bytes(target, b'{"half": ')
    assert target.read_bytes() == OLD and _leftovers(tmp_path) == []


def test_permissions_are_kept_or_follow_the_umask(tmp_path):
    target = tmp_path / 'kept.json'
    target.write_bytes(OLD)
    target.chmod(0o640)
    write_bytes(target, b'1')
    assert stat.S_IMODE(target.stat().st_mode) == 0o640
    fresh = tmp_path / 'fresh.json'
    old_mask = os.umask(0o027)
    try:
        write_bytes(fresh, b'1')
    finally:
        os.umask(old_mask)
    assert stat.S_IMODE(fresh.stat().st_mode) == 0o640


def test_a_writer_killed_mid_way_leaves_the_previous_file(tmp_path):
    target = tmp_path / 'big.json'
    target.write_bytes(OLD)
    code = textwrap.dedent(f"""
        import os, signal
        from pathlib import Path
        from omni_mm.mission.atomic import atomic_write
        with atomic_write(Path({str(target)!r})) as stream:
            stream.write(b'{{"half": "' + b'x' * 1_000_000)
            stream.flush()
            os.kill(os.getpid(), signal.SIGKILL)
    """)
    proc = subprocess.run([sys.executable, '-c', code], timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert target.read_bytes() == OLD
    assert len(_leftovers(tmp_path)) == 1   # the hidden temporary file, never the target


def test_commit_twice_is_an_error(tmp_path):
    handle = AtomicFile(tmp_path / 'a')
    handle.stream.write(b'1')
    handle.commit()
    with pytest.raises(ValueError):
        handle.commit()
    handle.discard()
    assert (tmp_path / 'a').read_bytes() == b'1'


def _facts():
    return ScenarioFacts(name='tiny', source='tiny.yaml', seed=3, time_limit_s=20.0,
                         robots=('robot1',), objects=(('bar1', 1),), goal=(8.0, 8.0),
                         goal_tolerance_m=0.5, criterion='all_delivered',
                         world_size_m=(10.0, 10.0), obstacles=(),
                         object_poses=((3.0, 3.0, 0.0),), object_lengths_m=(1.6,))


def test_the_report_writer_is_atomic(tmp_path, monkeypatch):
    trace = MissionTrace(_facts())
    report = build_report(trace, outcome='interrupted', reason='interrupted by SIGINT',
                          wall_time_s=1.0, time_limit_s=20.0)
    target = tmp_path / 'report.json'
    mission._write_json(target, report)
    assert json.loads(target.read_text())['outcome'] == 'interrupted'
    before = target.read_bytes()
    real_replace = os.replace

    def crash(src, dst):
        raise Crash()

    monkeypatch.setattr(atomic.os, 'replace', crash)
    with pytest.raises(Crash):
        mission._write_json(target, dict(report, outcome='error'))
    assert target.read_bytes() == before and _leftovers(tmp_path) == []
    monkeypatch.setattr(atomic.os, 'replace', real_replace)


def test_the_picture_is_atomic(tmp_path, monkeypatch):
    trace = MissionTrace(_facts())
    report = build_report(trace, outcome='time_limit', reason='r', wall_time_s=1.0,
                          time_limit_s=20.0)
    target = tmp_path / 'm.png'
    target.write_bytes(OLD)
    real = Figure.savefig

    def half(self, stream, **kwargs):
        stream.write(b'\x89PNG\r\n\x1a\n half a picture')
        raise Crash()

    monkeypatch.setattr(Figure, 'savefig', half)
    with pytest.raises(Crash):
        draw(trace, report, target)
    assert target.read_bytes() == OLD and _leftovers(tmp_path) == []
    monkeypatch.setattr(Figure, 'savefig', real)
    draw(trace, report, target)
    assert target.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    draw(trace, report, tmp_path / 'm.svg')
    assert b'<svg' in (tmp_path / 'm.svg').read_bytes()[:1000]


def test_the_recording_appears_only_complete(tmp_path):
    from omni_mm.nodes.mission_monitor import share_dirs
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String
    target = tmp_path / 'run.mcap'
    target.write_bytes(OLD)
    recorder = McapRecorder(target, share_dirs())
    recorder.add_topic('/chatter', 'std_msgs/msg/String')
    for k in range(50):
        recorder.write('/chatter', serialize_message(String(data=f'm{k}')), 1000 + k)
    assert target.read_bytes() == OLD   # while recording, the previous file is untouched
    assert recorder.temporary_path.parent == tmp_path
    assert recorder.temporary_path.name.startswith('.run.mcap.')
    assert recorder.close() == {'/chatter': 50}
    with open(target, 'rb') as stream:
        assert make_reader(stream).get_summary().statistics.message_count == 50
    assert _leftovers(tmp_path) == []
    # a recording dropped (or whose finishing fails) leaves the complete previous one
    complete = target.read_bytes()
    dropped = McapRecorder(target, share_dirs())
    dropped.add_topic('/chatter', 'std_msgs/msg/String')
    dropped.write('/chatter', serialize_message(String(data='x')), 1)
    dropped.discard()
    assert target.read_bytes() == complete and _leftovers(tmp_path) == []
    failing = McapRecorder(target, share_dirs())

    def broken_finish():
        raise Crash()

    failing._writer.finish = broken_finish
    with pytest.raises(Crash):
        failing.close()
    assert target.read_bytes() == complete and _leftovers(tmp_path) == []
