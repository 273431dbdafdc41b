# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The composed agent: every node of one robot in one process, on one executor.

The same node classes as the standalone executables (``ros2 run omni_mm perception`` ...), so a
robot runs composed or as separate processes without change; ``--ros-args`` (namespace,
``-p``, ``--params-file``) apply to every node. Add a node to the agent by appending its class
to :data:`NODE_CLASSES`.
"""

from typing import List, Optional, Sequence, Type

from omni_mm.nodes.action_selection_node import ActionSelectionNode
from omni_mm.nodes.impedance_control_node import ImpedanceControlNode
from omni_mm.nodes.negotiation_node import NegotiationNode
from omni_mm.nodes.perception_node import PerceptionNode
from omni_mm.nodes.runner import run_nodes
from omni_mm.nodes.watchdog_node import WatchdogNode
from rclpy.node import Node

#: the nodes of one agent, started in this order
NODE_CLASSES: List[Type[Node]] = [PerceptionNode, ActionSelectionNode, ImpedanceControlNode,
                                  WatchdogNode, NegotiationNode]


def make_nodes(classes: Optional[Sequence[Type[Node]]] = None, **kwargs) -> List[Node]:
    """Create one instance of every agent node class (``kwargs`` go to every constructor)."""
    return [cls(**kwargs) for cls in (NODE_CLASSES if classes is None else classes)]


def main(args=None) -> int:
    """Run every node of one agent in one process (one executor)."""
    return run_nodes(make_nodes, args)
