# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The ``main()`` shared by every node executable: init, build, spin, shut down, exit code.

A node is built from a factory so that a bad parameter or scenario (``ConfigError``, of
which ``ScenarioError`` is a kind) becomes one ``error:`` line and exit code 2, and Ctrl-C at
any moment — even while the nodes are still being constructed — ends the process cleanly
with exit code 0.

The executor is rclpy's ``EventsExecutor`` (``rclpy.experimental``) unless the environment
variable ``OMNI_MM_EXECUTOR`` says ``single`` (rclpy's ``SingleThreadedExecutor``). Both run
every callback in the spinning thread, one at a time. The events executor dispatches from C++
instead of rebuilding a Python wait set for every callback: a lockstep mission needed about
half the CPU time per simulated second with it (0.52, docs/benchmarks.md). It is spun in
bounded slices (:func:`spin_until_shutdown`): in the rclpy 9.1 wheels, its ``spin()`` — an
unbounded wait — neither ran a lone node's timers nor returned on Ctrl-C, while bounded waits
do both.
"""

import os
import signal
import sys
import time
from typing import Callable, List, Optional, Sequence, Tuple, Type

from omni_mm.nodes.lockstep import ProcessClock
from omni_mm.params import ConfigError
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node

#: the environment variable that chooses the executor: ``events`` (default) or ``single``
EXECUTOR_ENV = 'OMNI_MM_EXECUTOR'
EXECUTORS = ('events', 'single')
#: longest wait of one slice of :func:`spin_until_shutdown`, s (wall time)
SPIN_SLICE_S = 0.5


def executor_choice() -> str:
    """Return the executor named by :data:`EXECUTOR_ENV`; raise ``ConfigError`` if unknown."""
    choice = os.environ.get(EXECUTOR_ENV, '').strip().lower() or EXECUTORS[0]
    if choice not in EXECUTORS:
        raise ConfigError(f'{EXECUTOR_ENV}={os.environ.get(EXECUTOR_ENV)!r}: expected one of '
                          f'{", ".join(EXECUTORS)}')
    return choice


def make_executor(context=None):
    """Return the executor :func:`executor_choice` names, for ``context`` (default: global)."""
    if executor_choice() == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def spin_for(executor, seconds: float) -> None:
    """
    Run the callbacks that become ready within ``seconds`` of wall time, then return.

    One ``spin_once`` at a time, the clock read after each (one callback; for the events
    executor one ready event, which runs the messages queued on a subscription, at most its
    queue depth): the caller's checks run every slice however many callbacks keep coming.
    (``spin_until_future_complete`` with a never-done future and
    a timeout, used before, returns on time from rclpy's ``SingleThreadedExecutor`` but not
    from its ``EventsExecutor``, which first runs every queued event: 3000 queued messages of a
    2 ms callback held a 0.05 s slice for 8.5 s. Under load the mission's verdict then came
    hundreds of simulated seconds after the delivery or the time limit, the robots still
    moving and counted.)
    """
    end = time.monotonic() + max(0.0, seconds)
    while True:
        left = end - time.monotonic()
        if left <= 0.0:
            return
        executor.spin_once(timeout_sec=left)


def spin_until_shutdown(executor, context=None) -> None:
    """Spin until ``context`` (default: the global one) shuts down, in bounded slices."""
    from rclpy.utilities import get_default_context
    context = context or get_default_context()
    while context.ok():
        spin_for(executor, SPIN_SLICE_S)


def run_nodes(factory: Callable[[], Sequence[Node]], args: Optional[List[str]] = None,
              errors: Tuple[Type[BaseException], ...] = (ConfigError,)) -> int:
    """
    Run the nodes that ``factory`` builds in one executor (:func:`make_executor`) until shutdown.

    :param factory: builds the nodes (after ``rclpy.init``)
    :param args: command-line arguments for ``rclpy.init`` (``None``: ``sys.argv``)
    :param errors: exception types that mean bad input: printed as ``error: ...``, exit code 2
    :returns: the process exit code
    """
    # Ctrl-C is rclpy's to handle: its signal handler shuts the context down and the executor
    # returns. Python's own handler would also raise KeyboardInterrupt at an arbitrary line —
    # inside rclpy's Task constructor it leaves a half-built Task whose __del__ prints a
    # traceback at exit — so the handler rclpy chains to is made a no-op.
    signal.signal(signal.SIGINT, lambda signum, frame: None)
    rclpy.init(args=args)
    nodes: List[Node] = []
    executor = None
    code = 0
    try:
        executor = make_executor()
        nodes = list(factory())
        ProcessClock(nodes)   # one /clock subscription and the lockstep reports (kept by them)
        for node in nodes:
            executor.add_node(node)
        spin_until_shutdown(executor)
    except errors as error:
        print(f'error: {error}', file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except _rclpy.RCLError:
        # SIGTERM/SIGINT shut the context down while a callback was publishing: that is the
        # shutdown we were asked for, not a failure. Any other RCLError is a real error.
        if rclpy.ok():
            raise
    finally:
        if executor is not None:
            executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
