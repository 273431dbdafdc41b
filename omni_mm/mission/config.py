# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Parameters of the mission runner (``config/mission.yaml``, section ``mission``)."""

import dataclasses
from pathlib import Path
from typing import Optional, Tuple

from omni_mm.params import ConfigError, load_node_params, param, validate

AGENT_NODES = ('perception', 'action_selection', 'impedance_control', 'watchdog', 'negotiation')


@dataclasses.dataclass(frozen=True)
class MissionParams:
    """How the mission runner starts, watches, judges and stops a mission."""

    mode: str = param('composed', 'default process layout: composed = one agent process per '
                      'robot, processes = one process per node', choices=('composed', 'processes'))
    simulator_executable: str = param('simulator', 'executable of the simulator node')
    agent_executable: str = param('agent', 'executable running all nodes of one robot (composed)')
    agent_nodes: Tuple[str, ...] = param(
        AGENT_NODES, 'executables started per robot with --processes; empty = simulator only')
    start_agents: bool = param(True, "start the robots' agent nodes (false: simulator alone)")
    lockstep: bool = param(True, 'run the simulator in lockstep with the agents (when agents run)')
    fast_real_time_factor: float = param(
        0.0, 'simulator real-time factor without --realtime (0 = as fast as possible)', low=0.0)
    fast_poll_period_s: float = param(
        0.05, 'simulator poll_period_s without --realtime: in lockstep at real-time factor 0 '
        'the step is taken when the last answer arrives, the poll only times out a round; '
        'its default 1 ms poll would burn ~40 % of a core while waiting', unit='s', low=0.0,
        low_open=True)
    hold_start_s: float = param(
        10.0, 'the simulator starts paused and is resumed once the runner hears it (its '
        'world state, and every topic it publishes when recording), or after this much wall '
        'time: nothing is stepped before the report and the recording listen (0: not held)',
        unit='s', low=0.0)
    startup_timeout_s: float = param(
        60.0, 'wall time allowed until the first world state arrives', unit='s', low=0.0,
        low_open=True)
    stall_timeout_s: float = param(
        30.0, 'wall time without simulated time advancing before the mission is declared '
        'stalled', unit='s', low=0.0, low_open=True)
    world_state_timeout_s: float = param(
        3.0, 'once world states come, none for this long of wall time is a simulator fault '
        '(frozen, dead, starved: in lockstep the simulated time stops with it, so no agent '
        'can see it), recorded in the report; resumed if they come again, the mission ends '
        'after stall_timeout_s; more than lockstep_timeout_s (a round waiting for a dead '
        'agent) and less than stall_timeout_s', unit='s', low=0.0, low_open=True)
    collision_policy: str = param(
        'record', 'record = count collisions in the report; fail = the first collision ends '
        'the mission as a failure', choices=('record', 'fail'))
    reach_tolerance_m: float = param(
        0.15, 'end-effector distance to an object end that counts as reaching it '
        '(success criterion object_reached)', unit='m', low=0.0, low_open=True)
    trace_period_s: float = param(
        0.1, 'simulated time between two samples kept for the picture', unit='s', low=0.0)
    drain_s: float = param(
        0.5, 'wall time the runner keeps receiving (and recording) after the verdict, so that '
        'messages in flight are counted', unit='s', low=0.0)
    sigint_wait_s: float = param(5.0, 'wait after SIGINT before SIGTERM', unit='s', low=0.0)
    sigterm_wait_s: float = param(3.0, 'wait after SIGTERM before SIGKILL', unit='s', low=0.0)
    sigkill_wait_s: float = param(2.0, 'wait after SIGKILL', unit='s', low=0.0)
    spin_period_s: float = param(
        0.05, "longest wait of one spin of the runner's executor", unit='s', low=0.0,
        low_open=True)
    progress_period_s: float = param(
        0.25, 'wall time between two progress bar refreshes', unit='s', low=0.0, low_open=True)
    log_period_s: float = param(
        5.0, 'wall time between two progress lines when the terminal is not a TTY', unit='s',
        low=0.0, low_open=True)
    shm_scan_period_s: float = param(
        2.0, "wall time between two scans of the children's shared-memory files", unit='s',
        low=0.0, low_open=True)
    discovery_period_s: float = param(
        0.5, 'wall time between two looks for new topics to record', unit='s', low=0.0,
        low_open=True)
    record_depth: int = param(
        1000, "history depth of the recorder's subscriptions", low=1)
    log_tail_lines: int = param(
        20, "lines of a crashed node's output quoted in the report", low=0)
    on_node_exit: str = param(
        'respawn', 'what a node exiting during the mission leads to: respawn = start it again '
        '(bounded), continue = record it only, fail = end the mission',
        choices=('respawn', 'continue', 'fail'))
    max_respawns: int = param(3, 'respawns per node at most (on_node_exit respawn)', low=0)
    respawn_backoff_s: float = param(
        0.5, 'wall time before the first respawn of a node, doubled at each next one',
        unit='s', low=0.0)

    def __post_init__(self) -> None:
        """Validate every field, and the simulator's budget against the stall's."""
        validate(self)
        if self.world_state_timeout_s >= self.stall_timeout_s:
            raise ConfigError(f'world_state_timeout_s: {self.world_state_timeout_s:g} s must be '
                              f'less than stall_timeout_s ({self.stall_timeout_s:g} s)')


def load(path: Optional[Path] = None) -> MissionParams:
    """
    Load the ``mission`` section of ``path`` (default: the installed config/mission.yaml).

    :raises omni_mm.params.ConfigError: for a missing file or an invalid value
    """
    if path is None:
        from omni_mm.resources import config_path
        path = config_path('mission.yaml')
    return load_node_params(MissionParams, Path(path), 'mission')
