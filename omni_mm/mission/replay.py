# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Replay one robot's behaviour layer on the inputs a mission recording kept of it.

``python -m omni_mm.mission.replay RECORDING.mcap --robot robot2 --scenario S.yaml`` feeds a
fresh :class:`~omni_mm.agent.behaviour.BehaviourMachine` what that robot's action_selection
received (``/<robot>/perception``, ``/<robot>/assignment``, its partners' ``/team/echoes``,
the other robots' ``/team/messages``: claims and positions, read as the node reads them,
:class:`~omni_mm.agent.team_view.TeamView`), steps it at the stamp of every
``/<robot>/behaviour_state`` it published, and compares the replayed state and reason with the
recorded ones. With the code and parameters of the run it
reproduces the run's decisions; with a change (new code, ``-p name:=value``) the first
difference is the first decision the change makes differently, and a failure that needs no
changed decision before it happened is not caused by the change. The machine's ``grasped``
flag is taken from the recording (the grasp service's answers are not recorded). A message
is taken at the stamp of the last ``behaviour_state`` before it in the recording, which is not
always the order the node received them in: a long replay can drift (``--from`` compares from
a later time on).
"""

import argparse
import dataclasses
import math
from pathlib import Path
import sys
from typing import List, Optional, Sequence, Tuple

from omni_mm import msgs
from omni_mm.agent import team_messages
from omni_mm.agent.behaviour import ActionSelectionParams, Assignment, BehaviourMachine
from omni_mm.agent.perception import snapshot_from_payload
from omni_mm.agent.team_view import TeamView
from omni_mm.mission.agent_facts import scenario_params
from omni_mm.mission.recorder import recorded_messages
from omni_mm.params import ConfigError, load_node_params, parse_assignments, replace_values
from omni_mm.resources import config_path
from omni_mm.world.scenario import load_scenario


@dataclasses.dataclass
class Difference:
    """One tick whose replayed decision differs from the recorded one."""

    t_s: float
    recorded: Tuple[str, str]     #: (state, reason)
    replayed: Tuple[str, str]


@dataclasses.dataclass
class ReplayResult:
    """What a replay found: ticks stepped, and the differences within the window."""

    ticks: int = 0
    compared: int = 0
    differences: List[Difference] = dataclasses.field(default_factory=list)

    @property
    def first_difference_s(self) -> Optional[float]:
        """Return the time of the first difference in the window (None: none)."""
        return self.differences[0].t_s if self.differences else None


def replay(path: Path, robot: str, params: ActionSelectionParams, start_s: float = 0.0,
           end_s: float = math.inf) -> ReplayResult:
    """
    Replay ``robot``'s behaviour machine on the recording at ``path``.

    :raises ValueError: when the recording holds no ``behaviour_state`` of ``robot`` or is not
        a readable MCAP file
    """
    machine = BehaviourMachine(params, robot)
    team = TeamView(robot)
    topics = [f'/{robot}/perception', f'/{robot}/assignment', f'/{robot}/behaviour_state',
              '/team/echoes', '/team/messages']
    out = ReplayResult()
    percept, assignment, now = None, None, 0.0
    for topic, msg in recorded_messages(path, set(topics).__contains__):
        text = msg.data
        try:
            if topic == topics[0]:
                percept = snapshot_from_payload(msgs.decode('perception', text))
            elif topic == topics[1]:
                assignment = Assignment.from_payload(msgs.decode('assignment', text))
            elif topic == topics[3]:
                data = msgs.decode_dict('shared_echoes', text)
                if assignment is not None and \
                        assignment.from_partner(data['sender'], data['object_id']):
                    machine.add_shared_echoes(now, data['object_id'], data['points'])
            elif topic == topics[4]:
                team.on_message(now, team_messages.decode(text), machine)
            else:
                state = msgs.decode_dict('behaviour_state', text)
        except msgs.PayloadError:
            continue    # the node drops it too (and counts it)
        if topic != topics[2]:
            continue
        now = float(state['stamp_s'])
        if percept is None:
            continue
        machine.on_grasp_result(now, bool(state['grasped']), True)   # as recorded
        machine.claimed = team.claimed(now)
        decided = machine.step(now, percept, assignment).state
        out.ticks += 1
        if start_s <= now <= end_s:
            out.compared += 1
            rec = (state['state'], state['reason'])
            rep = (decided['state'], decided['reason'])
            if rec != rep:
                out.differences.append(Difference(now, rec, rep))
    if out.ticks == 0:
        raise ValueError(f'{path}: no /{robot}/behaviour_state (with perception before it)')
    return out


def replay_params(scenario: str, overrides: Sequence[str] = ()) -> ActionSelectionParams:
    """
    Return the parameters of a run's action_selection: the shipped config, the scenario's.

    The scenario gives the search area, the goal and the seed (a mission run with another
    ``--seed`` than its scenario's: ``-p seed:=N``).

    ``overrides``: ``NAME:=VALUE`` items (YAML values) applied last; a grouped parameter by
    its dotted ROS name (``-p carry.team_keep_off_m:=0.0``).
    :raises ConfigError: on an unknown name, a bad value or an unreadable scenario
    """
    params = load_node_params(ActionSelectionParams, config_path('action_selection.yaml'),
                              'action_selection')
    params = scenario_params(params, scenario)
    # the mission's seed (its --seed, by default the scenario's, which the mission benchmark
    # sets to the run's): the robots' search patterns
    params = dataclasses.replace(params, seed=load_scenario(scenario).seed)
    if not overrides:
        return params
    values = parse_assignments(overrides, '-p')
    try:
        return replace_values(params, values)
    except ConfigError as error:
        raise ConfigError(f'action_selection.{error}') from None


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Replay from the command line; exit 0 without differences, 1 with, 2 on bad input."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('recording', type=Path, help='MCAP file (mission --record)')
    parser.add_argument('--robot', required=True, help='robot id, e.g. robot2')
    parser.add_argument('--scenario', required=True,
                        help='the scenario of the run (search area, goal), file or name')
    parser.add_argument('-p', '--param', action='append', default=[], metavar='NAME:=VALUE',
                        help='action_selection parameter changed for the replay (repeatable)')
    parser.add_argument('--from', dest='start_s', type=float, default=0.0,
                        help='compare from this simulated time, s')
    parser.add_argument('--to', dest='end_s', type=float, default=math.inf,
                        help='compare up to this simulated time, s')
    parser.add_argument('--show', type=int, default=5, help='differences printed')
    args = parser.parse_args(argv)
    try:
        params = replay_params(args.scenario, args.param)
        result = replay(args.recording, args.robot, params, args.start_s, args.end_s)
    except (ConfigError, ValueError, OSError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    print(f'{args.robot}: {result.ticks} ticks replayed, {result.compared} compared, '
          f'{len(result.differences)} differ')
    for d in result.differences[:args.show]:
        print(f'  {d.t_s:8.2f} s  recorded {d.recorded[0]}: {d.recorded[1]}\n'
              f'             replayed {d.replayed[0]}: {d.replayed[1]}')
    return 1 if result.differences else 0


if __name__ == '__main__':
    raise SystemExit(main())
