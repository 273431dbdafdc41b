# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Shared test fixtures: DDS isolation, rclpy contexts and bounded waits.

Every test process holds its own ``ROS_DOMAIN_ID`` (an exclusive lock file per id, so parallel
test runs on one host never share a domain) and restricts discovery to this host. ROS tests use
a private :class:`rclpy.context.Context` per test and :func:`spin_until` with a monotonic deadline
instead of sleeps.
"""

import fcntl
import os
from pathlib import Path
import tempfile
import time
from typing import Callable, Iterator

import pytest

_LOCK_DIR = Path(tempfile.gettempdir()) / 'omni_mm_test_domains'
_held = []


def _claim_domain() -> int:
    """Claim a free ROS domain id (1..100) for this process, exclusively, until it exits."""
    _LOCK_DIR.mkdir(exist_ok=True)
    start = os.getpid() % 100
    for offset in range(100):
        domain = 1 + (start + offset) % 100
        handle = open(_LOCK_DIR / f'{domain}.lock', 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _held.append(handle)
        return domain
    raise RuntimeError('no free ROS domain id in 1..100')


def pytest_configure(config: pytest.Config) -> None:
    """Isolate this test process on its own ROS domain, on this host only."""
    if 'OMNI_MM_TEST_DOMAIN' not in os.environ:
        os.environ['OMNI_MM_TEST_DOMAIN'] = str(_claim_domain())
    os.environ['ROS_DOMAIN_ID'] = os.environ['OMNI_MM_TEST_DOMAIN']
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    os.environ.setdefault('MPLBACKEND', 'Agg')


def spin_until(executor, predicate: Callable[[], bool], timeout_s: float,
               step_s: float = 0.01) -> bool:
    """
    Spin ``executor`` until ``predicate()`` holds or ``timeout_s`` (monotonic) passes.

    :returns: whether the predicate became true
    """
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=step_s)
    return predicate()


@pytest.fixture
def ros_context() -> Iterator[object]:
    """Yield a private, initialised rclpy context on this process' domain; shut it down after."""
    import rclpy
    from rclpy.context import Context
    context = Context()
    rclpy.init(context=context, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    try:
        yield context
    finally:
        if context.ok():
            rclpy.shutdown(context=context)


@pytest.fixture
def executor(ros_context) -> Iterator[object]:
    """Yield a single-threaded executor bound to :func:`ros_context`."""
    from rclpy.executors import SingleThreadedExecutor
    ex = SingleThreadedExecutor(context=ros_context)
    try:
        yield ex
    finally:
        for node in list(ex.get_nodes()):
            ex.remove_node(node)
            node.destroy_node()
        ex.shutdown()


@pytest.fixture
def ros_env() -> dict:
    """Return the environment for a child process on this test's isolated domain."""
    env = dict(os.environ)
    env['PYTHONUNBUFFERED'] = '1'
    return env
