# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
What every agent node does the same way: read its clock in seconds, drop bad input.

A mixin for :class:`rclpy.node.Node` subclasses (perception, action_selection,
impedance_control, watchdog, negotiation). Dropped inputs are counted per kind in
``self.dropped`` (a dict, read by tests and diagnostics) and logged, throttled: a malformed
payload never stops a node.
"""

from typing import Dict

#: one warning per kind of dropped input at most this often, s
LOG_THROTTLE_S = 5.0


class AgentNodeTools:
    """Mixin: ``_now()`` in seconds (simulated time with ``use_sim_time``), ``_drop()``."""

    dropped: Dict[str, int]

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _drop(self, what: str, error: Exception) -> None:
        if not hasattr(self, 'dropped'):
            self.dropped = {}
        self.dropped[what] = self.dropped.get(what, 0) + 1
        self.get_logger().warning(f'dropped {what} ({self.dropped[what]}): {error}',
                                  throttle_duration_sec=LOG_THROTTLE_S)
