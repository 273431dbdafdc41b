# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Check the installed layout the way ``ros2 run`` resolves it, from the real install.

``ros2 run omni_mm <exe>`` looks up the package prefix in the ament index
(``AMENT_PREFIX_PATH``) and starts ``<prefix>/lib/omni_mm/<exe>``. These tests ask the ament
index, not the source tree, for every path.
"""

import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time

import pytest

ROOT = Path(__file__).resolve().parent.parent
PREFIX = Path(sys.prefix)


@pytest.fixture(autouse=True)
def _ament_prefix(monkeypatch):
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(PREFIX))


def _executables():
    namespace = {}
    text = (ROOT / 'setup.py').read_text(encoding='utf-8')
    start = text.index('EXECUTABLES = {')
    exec(text[start:text.index('}', start) + 1], namespace)  # noqa: S102 - our own literal
    return namespace['EXECUTABLES']


def test_share_directory_is_installed():
    from ament_index_python.packages import get_package_prefix, get_package_share_directory
    share = Path(get_package_share_directory('omni_mm'))
    assert share.parent.parent == Path(get_package_prefix('omni_mm'))
    assert (share / 'package.xml').is_file()
    assert (share / 'config' / 'robot.yaml').is_file()
    assert (share / 'msg_schemas').is_dir()
    assert str(share).startswith(str(PREFIX))


def test_installed_entry_points_match_setup():
    from omni_mm.ament_layout import console_scripts
    assert console_scripts() == _executables()


@pytest.mark.parametrize('name', sorted(_executables()))
def test_executable_where_ros2_run_looks(name):
    from ament_index_python.packages import get_package_prefix
    exe = Path(get_package_prefix('omni_mm')) / 'lib' / 'omni_mm' / name
    assert exe.is_file() and os.access(exe, os.X_OK), f'{exe} missing or not executable'
    shebang = exe.read_text(encoding='utf-8').splitlines()[0]
    assert shebang == f'#!{sys.executable}', f'{exe}: shebang {shebang!r}'
    on_path = shutil.which(name, path=str(PREFIX / 'bin'))
    assert on_path is not None, f'{name} is not on PATH ({PREFIX / "bin"})'


@pytest.mark.ros
@pytest.mark.parametrize('name, sig', [(name, signal.SIGINT)
                                       for name in sorted(set(_executables()) - {'mission'})]
                         + [('simulator', signal.SIGTERM), ('agent', signal.SIGTERM)])
def test_node_executable_starts_and_stops_on_a_signal(name, sig, ros_env):
    """Start ``lib/omni_mm/<exe>``, wait for its node in the ROS graph, stop it with a signal."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from ament_index_python.packages import get_package_prefix
    exe = Path(get_package_prefix('omni_mm')) / 'lib' / 'omni_mm' / name
    namespace = '/install_check'
    proc = subprocess.Popen([str(exe), '--ros-args', '-r', f'__ns:={namespace}'],
                            env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True)
    context = Context()
    rclpy.init(context=context, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    node = rclpy.create_node('install_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + 30.0
        names = []
        while time.monotonic() < deadline and proc.poll() is None:
            names = node.get_node_names_and_namespaces()
            if any(ns.startswith(namespace) or ns.startswith('/sim') for _, ns in names):
                break
            executor.spin_once(timeout_sec=0.1)  # bounded wait for discovery
        assert proc.poll() is None, f'{name} exited early:\n{proc.stdout.read().decode()}'
        assert any(ns.startswith(namespace) or ns.startswith('/sim') for _, ns in names), \
            f'{name} never appeared in the ROS graph: {names}'
        executor.spin_once(timeout_sec=1.0)  # let it run its timers for a moment
        proc.send_signal(sig)
        code = proc.wait(timeout=15.0)
        output = proc.stdout.read().decode()
        assert code == 0, f'{name} exited with {code} on {sig.name}:\n{output}'
        assert 'Traceback' not in output, output
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)


def test_mission_help_exits_zero():
    from ament_index_python.packages import get_package_prefix
    exe = Path(get_package_prefix('omni_mm')) / 'lib' / 'omni_mm' / 'mission'
    result = subprocess.run([str(exe), '--help'], capture_output=True, timeout=60, text=True)
    assert result.returncode == 0, result.stderr
    assert '--scenario' in result.stdout
