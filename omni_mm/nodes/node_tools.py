# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
What every agent node does the same way: read its clock in seconds, decode or drop its input.

A mixin for :class:`rclpy.node.Node` subclasses (perception, action_selection,
impedance_control, watchdog, negotiation). Dropped inputs are counted per kind in
``self.dropped`` (a dict, read by tests and diagnostics) and logged, throttled: a malformed
payload never stops a node.
"""

from typing import Any, Callable, Dict, Optional

from omni_mm import msgs
from omni_mm.msgs import PayloadError

#: one warning per kind of dropped input at most this often, s
LOG_THROTTLE_S = 5.0


def robot_id_of(node: Any, configured: str) -> str:
    """Return the configured robot id, else the node namespace's last part, else 'robot'."""
    return configured or node.get_namespace().strip('/').split('/')[-1] or 'robot'


def decode_behaviour(text: str) -> Dict[str, Any]:
    """
    Decode a ``behaviour_state`` payload into its mapping shape.

    :raises PayloadError: when the text is not a valid behaviour state
    """
    return msgs.decode_dict('behaviour_state', text)


class ChangeLog:
    """
    Say a changing value at most once per ``period_s``, and never lose the latest change.

    rclpy's ``throttle_duration_sec`` drops a line said within the period of the one before
    and never says it later: of a reason that changed twice in 0.5 s the log kept the first,
    and a leader that then led for 36 s still read "holding" in it. Here a change within the
    period waits, and :meth:`due` returns it on the first call after the period if it still
    differs from what was said last.
    """

    def __init__(self, period_s: float) -> None:
        if not float(period_s) >= 0.0:
            raise ValueError(f'ChangeLog: period_s must be a number >= 0 s, got {period_s!r}')
        self.period_s = float(period_s)
        self._said: Optional[str] = None
        self._said_s = -float('inf')

    def said(self, now_s: float, value: str) -> None:
        """Record ``value`` as said at ``now_s`` (by another line, e.g. a state change)."""
        self._said, self._said_s = value, now_s

    def due(self, now_s: float, value: str) -> Optional[str]:
        """Return ``value`` if it is to be said now (and record it), else None."""
        if value == self._said or now_s - self._said_s < self.period_s:
            return None
        self.said(now_s, value)
        return value


class AgentNodeTools:
    """Mixin: ``_now()`` in seconds (simulated time with ``use_sim_time``), ``_drop()``."""

    dropped: Dict[str, int]

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _decode(self, what: str, text: str,
                decode: Optional[Callable[[str], Any]] = None) -> Any:
        """
        Return ``text`` decoded, or None when it is dropped (counted and logged as ``what``).

        :param decode: the decoder (default: the ``what`` payload kind's, into its
            mapping shape, :func:`omni_mm.msgs.decode_dict`); a
            :class:`~omni_mm.msgs.PayloadError` it raises drops the input
        """
        try:
            return decode(text) if decode is not None else msgs.decode_dict(what, text)
        except PayloadError as error:
            self._drop(what, error)
            return None

    def _team_gate(self, **window) -> Any:
        """
        Return the :class:`~omni_mm.agent.team_auth.TeamGate` of this node (from the environment).

        Says once, as a warning, when the team is unauthenticated (no key configured).
        :raises ConfigError: for an unusable key file or team list
        """
        from omni_mm.agent import team_auth
        gate = team_auth.gate_from_environ(**window)
        if gate.key is None:
            self.get_logger().warning(
                f'team unauthenticated: {team_auth.KEY_FILE_ENV} is not set, team messages '
                'are neither signed nor checked (docs/team.md, Trust boundary)')
        else:
            self.get_logger().info(f'team messages signed, key {gate.key.key_id}'
                                   + (f', team {",".join(sorted(gate.robots))}'
                                      if gate.robots else ''))
        return gate

    def _admit_team(self, gate: Any, text: str) -> Any:
        """Return the team message of ``text`` if ``gate`` admits it, else None (counted)."""
        message, reason = gate.admit(text, self._now())
        if message is None:
            self._drop('team message', ValueError(f'{reason} (per reason: {gate.dropped})'))
        return message

    def _drop(self, what: str, error: Exception) -> None:
        if not hasattr(self, 'dropped'):
            self.dropped = {}
        self.dropped[what] = self.dropped.get(what, 0) + 1
        self.get_logger().warning(f'dropped {what} ({self.dropped[what]}): {error}',
                                  throttle_duration_sec=LOG_THROTTLE_S)
