# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The ``main()`` shared by every node executable: init, build, spin, shut down, exit code.

A node is built from a factory so that a bad parameter or scenario (``ConfigError``, of
which ``ScenarioError`` is a kind) becomes one ``error:`` line and exit code 2, and Ctrl-C at
any moment — even while the nodes are still being constructed — ends the process cleanly
with exit code 0.
"""

import signal
import sys
from typing import Callable, List, Optional, Sequence, Tuple, Type

from omni_mm.params import ConfigError
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node


def run_nodes(factory: Callable[[], Sequence[Node]], args: Optional[List[str]] = None,
              errors: Tuple[Type[BaseException], ...] = (ConfigError,)) -> int:
    """
    Run the nodes that ``factory`` builds in one single-threaded executor until shutdown.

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
    executor: Optional[SingleThreadedExecutor] = None
    code = 0
    try:
        nodes = list(factory())
        executor = SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        executor.spin()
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
