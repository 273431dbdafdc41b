# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Build the package in a colcon workspace, as a ROS 2 user would, and check the install tree."""

import os
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parent.parent
COLCON = Path(sys.prefix) / 'bin' / 'colcon'


def _tracked_files():
    result = subprocess.run(['git', 'ls-files'], cwd=ROOT, capture_output=True, text=True,
                            timeout=60)
    if result.returncode != 0:
        pytest.fail(f'git ls-files failed: {result.stderr}')
    return [line for line in result.stdout.splitlines() if line]


@pytest.mark.slow
def test_colcon_build_installs_the_ament_layout(tmp_path):
    assert COLCON.is_file(), 'colcon is a test requirement (requirements/test.txt)'
    source = tmp_path / 'ws' / 'src' / 'omni_mm'
    for rel in _tracked_files():
        target = source / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        if (ROOT / rel).is_file():
            shutil.copy2(ROOT / rel, target)
    env = dict(os.environ)
    env.pop('AMENT_PREFIX_PATH', None)
    result = subprocess.run([str(COLCON), 'build', '--event-handlers', 'console_direct-'],
                            cwd=tmp_path / 'ws', capture_output=True, text=True, timeout=300,
                            env=env)
    assert result.returncode == 0, result.stdout + result.stderr
    install = tmp_path / 'ws' / 'install' / 'omni_mm'
    assert (install / 'share' / 'ament_index' / 'resource_index' / 'packages' /
            'omni_mm').is_file()
    assert (install / 'share' / 'omni_mm' / 'package.xml').is_file()
    assert (install / 'share' / 'omni_mm' / 'config' / 'robot.yaml').is_file()
    for exe in ('simulator', 'agent', 'mission'):
        assert os.access(install / 'lib' / 'omni_mm' / exe, os.X_OK), exe
    env['AMENT_PREFIX_PATH'] = str(install)
    probe = subprocess.run(
        [sys.executable, '-c', 'from ament_index_python.packages import get_package_prefix;'
         'print(get_package_prefix("omni_mm"))'],
        capture_output=True, text=True, env=env, timeout=60)
    assert probe.stdout.strip() == str(install), probe.stderr
