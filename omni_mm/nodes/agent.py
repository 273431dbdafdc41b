# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The composed agent: every node of one robot in one process, on one executor.

The same node classes as the standalone executables (``ros2 run omni_mm perception`` ...), so a
robot runs composed or as separate processes without change; ``--ros-args`` (namespace,
``-p``, ``--params-file``) apply to every node. Add a node to the agent by appending its class
to :data:`NODE_CLASSES`.
"""

import sys
from typing import List, Sequence, Type

from omni_mm.nodes.action_selection_node import ActionSelectionNode
from omni_mm.nodes.impedance_control_node import ImpedanceControlNode
from omni_mm.nodes.perception_node import PerceptionNode
from omni_mm.params import ConfigError
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

#: the nodes of one agent, started in this order (the team layer appends its two)
NODE_CLASSES: List[Type[Node]] = [PerceptionNode, ActionSelectionNode, ImpedanceControlNode]


def make_nodes(classes: Sequence[Type[Node]] = None, **kwargs) -> List[Node]:
    """Create one instance of every agent node class (``kwargs`` go to every constructor)."""
    return [cls(**kwargs) for cls in (NODE_CLASSES if classes is None else classes)]


def main(args=None) -> int:
    """Run every node of one agent in one process."""
    rclpy.init(args=args)
    nodes: List[Node] = []
    try:
        nodes = make_nodes()
    except ConfigError as error:
        print(f'error: {error}', file=sys.stderr)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        return 2
    executor = SingleThreadedExecutor()
    for node in nodes:
        executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for node in nodes:
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
