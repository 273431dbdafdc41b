# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
``mission``: run a scenario end to end and show what happened.

usage: ``mission --scenario FILE [--processes] [--remote-robots] [--realtime] [--seed N]
[--report FILE.json] [--record FILE.mcap] [--plot FILE.png] [--quiet] [--time-limit S]
[--domain-id N]``

It checks every input first (a bad one is one ``error: ...`` line and exit code 2, before any
process starts), then starts the simulator and every robot's agent nodes as child processes the
way ``ros2 run`` starts them (``<prefix>/lib/omni_mm/<exe> --ros-args ...``), watches
``/sim/world_state`` and the team until the scenario's success criterion holds, its time limit
passes, a node exits, or the user presses Ctrl-C; then it stops every child (SIGINT, SIGTERM,
SIGKILL, bounded waits), writes the report, the recording and the picture, and exits 0 (success)
or 1 (mission failure). See docs/mission.md.

Why one file past 600 lines: it is the command line (every option, checked before anything
starts) and the wiring of one run; the work is in pure modules (:mod:`omni_mm.mission`: the
children's supervision, the faults, the trace and report, the agents' facts) and in the
monitor node (:mod:`omni_mm.nodes.mission_monitor`).
"""

import argparse
import faulthandler
import os
from pathlib import Path
import signal
import sys
import tempfile
import time
from typing import Any, Dict, List, Optional, Sequence

from omni_mm.mission import config as mission_config
from omni_mm.mission.progress import Progress, status_text
from omni_mm.mission.report import (
    build_report, CRITERIA, default_criterion, MissionTrace, ScenarioFacts, summary_line)
from omni_mm.mission.supervisor import ChildSpec, Supervisor
from omni_mm.params import ConfigError

PACKAGE = 'omni_mm'
EXIT_SUCCESS, EXIT_FAILURE, EXIT_USAGE = 0, 1, 2
PLOT_FORMATS = ('.png', '.pdf', '.svg')
#: wall time the runner's own ROS shut-down may take once the outputs are written, s
SHUTDOWN_TIMEOUT_S = 10.0
#: the parameter files (config/<name>.yaml) of the nodes that the composed `agent` runs
AGENT_CONFIGS = ('perception', 'action_selection', 'impedance_control', 'watchdog',
                 'negotiation')


class UsageError(Exception):
    """Bad input: reported as one ``error: ...`` line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # noqa: D102 (argparse API)
        raise UsageError(message)


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a number of seconds, got {text!r}') from None
    if not value > 0.0 or value == float('inf'):
        raise argparse.ArgumentTypeError(f'must be a positive number of seconds, got {text!r}')
    return value


def _natural(high: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'expected an integer, got {text!r}') from None
        if not 0 <= value <= high:
            raise argparse.ArgumentTypeError(f'{value} is out of range [0, {high}]')
        return value
    return parse


def make_parser() -> argparse.ArgumentParser:
    """Return the command-line parser (errors raise :class:`UsageError`)."""
    parser = _Parser(prog='mission', description='Run an omni_mm scenario end to end: the '
                     "simulator and every robot's agent nodes; report, picture, recording.",
                     allow_abbrev=False)
    parser.add_argument('--scenario', required=True, metavar='FILE',
                        help='scenario YAML file, or the name of one in config/scenarios/')
    layout = parser.add_mutually_exclusive_group()
    layout.add_argument('--processes', action='store_const', const='processes', dest='mode',
                        help='every node in its own OS process')
    layout.add_argument('--composed', action='store_const', const='composed', dest='mode',
                        help='one process per robot (the `agent` executable)')
    parser.add_argument('--nodes', metavar='LIST',
                        help='comma-separated agent executables to start per robot (implies '
                        '--processes); "none" runs the simulator alone')
    parser.add_argument('--remote-robots', action='store_true',
                        help="start no agent: every robot's agent runs elsewhere (another "
                        'host or network namespace) and lockstep waits for it; see '
                        'docs/mission.md')
    parser.add_argument('--realtime', action='store_true',
                        help='run at wall-clock pace (default: as fast as possible)')
    parser.add_argument('--seed', type=_natural(2 ** 31 - 1), metavar='N',
                        help="seed of every random choice (default: the scenario's)")
    parser.add_argument('--report', type=Path, metavar='FILE.json', help='write the report')
    parser.add_argument('--record', type=Path, metavar='FILE.mcap',
                        help='record every topic to a ROS 2 MCAP file')
    parser.add_argument('--plot', type=Path, metavar='FILE.png', help='draw the picture')
    parser.add_argument('--quiet', action='store_true', help='no progress, no summary line')
    parser.add_argument('--sim-param', action='append', default=[], metavar='NAME:=VALUE',
                        help='a simulator parameter (repeatable), e.g. step_s:=0.05; '
                             'see config/simulator.yaml')
    parser.add_argument('--time-limit', type=_positive, metavar='S',
                        help="simulated time limit, s (default: the scenario's time_limit_s)")
    parser.add_argument('--domain-id', type=_natural(232), metavar='N',
                        help='ROS_DOMAIN_ID of every process (default: $ROS_DOMAIN_ID or 0)')
    parser.add_argument('--success', choices=CRITERIA,
                        help='success criterion (default: all_delivered when the scenario has '
                        'objects, else goal_reached)')
    parser.add_argument('--config', type=Path, metavar='FILE',
                        help='mission parameters (default: the installed config/mission.yaml)')
    parser.add_argument('--log-dir', type=Path, metavar='DIR',
                        help="folder for the nodes' output (default: a new temporary folder)")
    parser.add_argument('--on-node-exit', choices=('respawn', 'continue', 'fail'),
                        help='when a node exits: start it again (bounded), go on without it, '
                        'or end the mission (default: on_node_exit in config/mission.yaml)')
    parser.add_argument('--inject', action='append', default=[], metavar='ACTION:NODE@T',
                        help='fault injection (repeatable): kill, term, stop or cont of a node '
                        'at simulated time T, e.g. kill:robot2/negotiation@60 (docs/mission.md)')
    parser.add_argument('--exe-dir', type=Path, metavar='DIR', help=argparse.SUPPRESS)
    return parser


def _check_output(path: Optional[Path], what: str, suffixes: Sequence[str] = ()) -> None:
    if path is None:
        return
    if suffixes and path.suffix.lower() not in suffixes:
        raise UsageError(f'--{what} {path}: expected a file ending in {" or ".join(suffixes)}')
    if path.is_dir():
        raise UsageError(f'--{what} {path}: is a directory')
    parent = path.parent if str(path.parent) else Path('.')
    try:
        parent.mkdir(parents=True, exist_ok=True)  # like `mkdir -p`: out/report.json works
    except OSError as error:
        raise UsageError(f'--{what} {path}: cannot create folder {parent} '
                         f'({error.strerror})') from None
    try:
        if path.exists():
            with open(path, 'ab'):
                pass
        else:
            with tempfile.NamedTemporaryFile(dir=parent, prefix=f'.{path.name}.'):
                pass
    except OSError as error:
        raise UsageError(f'--{what} {path}: not writable ({error.strerror})') from None


def _executable_dir(exe_dir: Optional[Path]) -> Path:
    """Return ``<prefix>/lib/omni_mm``: from the ament index, else this environment's prefix."""
    if exe_dir is not None:
        return exe_dir
    try:
        from ament_index_python.packages import get_package_prefix
        return Path(get_package_prefix(PACKAGE)) / 'lib' / PACKAGE
    except (ImportError, LookupError, OSError, ValueError):
        pass
    fallback = Path(sys.prefix) / 'lib' / PACKAGE
    if fallback.is_dir():
        return fallback
    raise UsageError(f'package {PACKAGE} is not on AMENT_PREFIX_PATH: source your workspace or '
                     'run scripts/setup.sh')


def _available(launcher: str) -> bool:
    """Return whether the module a generated launcher imports exists (node not written yet)."""
    import importlib.util
    import re
    try:
        text = Path(launcher).read_text(encoding='utf-8', errors='replace')[:4096]
    except OSError:
        return False
    match = re.search(r'^from ([\w.]+) import', text, re.MULTILINE)
    if match is None:
        return True
    try:
        return importlib.util.find_spec(match.group(1)) is not None
    except (ImportError, ValueError):
        return False


def _resolve(folder: Path, exe: str) -> str:
    path = folder / exe
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise UsageError(f'executable {exe!r} not found in {folder} '
                         '(run scripts/setup.sh, or colcon build)')
    return str(path)


def _sim_params(items: Sequence[str]) -> List[str]:
    """Check ``NAME:=VALUE`` simulator parameters against SimulatorParams; return them."""
    from omni_mm.params import from_mapping, parse_assignments
    from omni_mm.world.params import SimulatorParams
    try:
        values = parse_assignments(items, '--sim-param')
    except ConfigError as error:
        raise UsageError(str(error)) from None
    try:
        from_mapping(SimulatorParams, values, where='sim')
    except ConfigError as error:
        raise UsageError(f'--sim-param {str(error)[len("sim."):]}') from None
    return list(items)


def _params_files(exe_name: str) -> List[str]:
    """Return ``--params-file`` arguments with the installed config of one executable."""
    from omni_mm.resources import config_path
    names = (AGENT_CONFIGS if exe_name == 'agent' else (exe_name,))
    args: List[str] = []
    for name in names:
        path = config_path(f'{name}.yaml')
        if path.is_file():
            args += ['--params-file', str(path)]
    return args


def _facts(path: str, criterion: Optional[str]) -> ScenarioFacts:
    # The simulator's own validation (schema and geometry, with its robots' body radius), so
    # that what the runner accepts is what the simulator accepts.
    from omni_mm.world.scenario import ScenarioError
    from omni_mm.world.world import load_checked_scenario
    try:
        sc = load_checked_scenario(path)
    except (ScenarioError, ConfigError) as error:
        raise UsageError(str(error)) from None
    chosen = criterion or getattr(sc, 'success', None) or default_criterion(
        [o.carriers for o in sc.objects], len(sc.robots))
    if chosen == 'all_delivered' and not sc.objects:
        raise UsageError(f'{sc.source}: success criterion all_delivered needs objects')
    obstacles = tuple({'id': o.id, 'kind': o.kind, 'center': list(o.center), 'radius': o.radius,
                       'size': list(o.size), 'yaw': o.yaw} for o in sc.obstacles)
    return ScenarioFacts(
        name=sc.name, source=str(Path(sc.source).resolve()), seed=sc.seed,
        time_limit_s=sc.time_limit_s, robots=tuple(r.id for r in sc.robots),
        objects=tuple((o.id, o.carriers) for o in sc.objects), goal=tuple(sc.goal.position),
        goal_tolerance_m=sc.goal.tolerance_m, criterion=chosen, world_size_m=tuple(sc.size_m),
        obstacles=obstacles, object_poses=tuple(o.pose for o in sc.objects),
        object_lengths_m=tuple(o.length_m for o in sc.objects),
        robot_poses=tuple(r.pose for r in sc.robots))


class Plan:
    """Everything checked and decided before the first process starts."""

    def __init__(self, opts: argparse.Namespace) -> None:
        try:
            self.params = mission_config.load(opts.config)
        except ConfigError as error:
            raise UsageError(str(error)) from None
        self.opts = opts
        from omni_mm.nodes.runner import executor_choice
        try:
            self.executor = executor_choice()   # the runner's, and (inherited) its children's
        except ConfigError as error:
            raise UsageError(str(error)) from None
        self.facts = _facts(opts.scenario, opts.success)
        for path, what, suffixes in ((opts.report, 'report', ('.json',)),
                                     (opts.record, 'record', ('.mcap',)),
                                     (opts.plot, 'plot', PLOT_FORMATS)):
            _check_output(path, what, suffixes)
        if opts.log_dir is not None and opts.log_dir.exists() and not opts.log_dir.is_dir():
            raise UsageError(f'--log-dir {opts.log_dir}: is not a directory')
        if opts.nodes is not None:
            nodes = [] if opts.nodes.strip() == 'none' else \
                [n.strip() for n in opts.nodes.split(',') if n.strip()]
            self.mode = 'processes'
        else:
            self.mode = opts.mode or self.params.mode
            nodes = list(self.params.agent_nodes) if self.params.start_agents else []
        if self.mode == 'composed' and (opts.nodes is None and self.params.start_agents):
            nodes = [self.params.agent_executable]
        self.domain_id = opts.domain_id if opts.domain_id is not None else \
            int(os.environ.get('ROS_DOMAIN_ID', '0') or 0)
        if not 0 <= self.domain_id <= 232:
            raise UsageError(f'ROS_DOMAIN_ID {self.domain_id} is out of range [0, 232]')
        folder = _executable_dir(opts.exe_dir)
        self.simulator = _resolve(folder, self.params.simulator_executable)
        self.agent_exes = [(n, _resolve(folder, n)) for n in nodes]
        self.skipped: List[str] = []
        if opts.nodes is None and self.mode == 'processes':
            # The default list names every agent node; start those that are installed.
            self.skipped = [n for n, exe in self.agent_exes if not _available(exe)]
            self.agent_exes = [(n, exe) for n, exe in self.agent_exes if n not in self.skipped]
        #: what every remote robot runs itself: counted by lockstep, never started here
        self.remote_exes: List[tuple] = []
        if opts.remote_robots:
            self.remote_exes, self.agent_exes = self.agent_exes, []
        self.time_limit_s = opts.time_limit or self.facts.time_limit_s
        self.seed = opts.seed if opts.seed is not None else self.facts.seed
        self.sim_params = _sim_params(opts.sim_param)
        from omni_mm.mission.faults import FaultError, parse_injections
        self.on_node_exit = opts.on_node_exit or self.params.on_node_exit
        targets = ['simulator'] + [f'{r}/{n}' for r in self.facts.robots
                                   for n, _ in self.agent_exes]
        try:
            self.injections = parse_injections(opts.inject, targets)
        except FaultError as error:
            raise UsageError(str(error)) from None

    def env(self) -> Dict[str, str]:
        """Return the children's environment: isolated domain, this host only."""
        env = dict(os.environ)
        env['ROS_DOMAIN_ID'] = str(self.domain_id)
        env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', self.discovery_range())
        env.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
        env['PYTHONUNBUFFERED'] = '1'
        return env

    def discovery_range(self) -> str:
        """Return the default ``ROS_AUTOMATIC_DISCOVERY_RANGE``: the subnet for remote robots."""
        return 'SUBNET' if self.opts.remote_robots else 'LOCALHOST'

    def children(self, log_dir: Path) -> List[ChildSpec]:
        """Return the simulator's and every agent's command line."""
        env = self.env()
        env['ROS_LOG_DIR'] = str(log_dir / 'ros')
        from omni_mm.agent import team_auth   # the mission's key (run() writes it) and team
        env[team_auth.KEY_FILE_ENV] = str(log_dir / team_auth.KEY_FILE_NAME)
        env[team_auth.ROBOTS_ENV] = ','.join(self.facts.robots)
        scenario = self.facts.source
        lockstep = self.params.lockstep and bool(self.agent_exes or self.remote_exes)
        rtf = 1.0 if self.opts.realtime else self.params.fast_real_time_factor
        sim = [self.simulator, '--ros-args', *_params_files('simulator'),
               '-p', f'scenario:={scenario}',
               '-p', f'lockstep:={str(lockstep).lower()}', '-p', f'real_time_factor:={rtf}',
               '-p', f'seed:={self.seed}']
        if lockstep and not self.opts.realtime:
            # At rtf 0 a lockstep step is taken in the callback of the last answer; the
            # simulator's timer only times a round out (measured: 1 ms polls ~40 % of a core).
            sim += ['-p', f'poll_period_s:={self.params.fast_poll_period_s}']
        if lockstep:
            # the first step waits until every agent process is heard on /sim/lockstep
            count = len(self.facts.robots) * len(self.agent_exes or self.remote_exes)
            sim += ['-p', f'lockstep_participants:={count}']
        if self.params.hold_start_s > 0.0:
            sim += ['-p', 'start_paused:=true']   # resumed once the runner hears it (_watch)
        for item in self.sim_params:
            sim += ['-p', item]
        specs = [ChildSpec('simulator', sim, env)]
        from omni_mm.mission.agent_facts import agent_parameter_file
        for rid in self.facts.robots:
            # what the agent knows of its mission: its robot model, the goal, the search area
            mission_file = str(agent_parameter_file(log_dir / 'params' / f'{rid}.yaml',
                                                    scenario, rid)) if self.agent_exes else ''
            for name, exe in self.agent_exes:
                argv = [exe, '--ros-args', '-r', f'__ns:=/{rid}', *_params_files(name),
                        '--params-file', mission_file,
                        '-p', 'use_sim_time:=true', '-p', f'seed:={self.seed}']
                specs.append(ChildSpec(f'{rid}/{name}', argv, env))
        return specs


class _Signals:
    """Turn SIGINT/SIGTERM/SIGHUP into flags; a second one hurries the shutdown."""

    def __init__(self) -> None:
        self.count = 0
        self.name = ''
        self.supervisor: Optional[Supervisor] = None
        self._old = {}

    def __enter__(self) -> '_Signals':
        for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            self._old[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc_info: object) -> None:
        for signum, handler in self._old.items():
            signal.signal(signum, handler)

    def _handle(self, signum: int, frame: object) -> None:
        self.count += 1
        self.name = self.name or signal.Signals(signum).name
        if self.count > 1 and self.supervisor is not None:
            self.supervisor.hurry = True


class _Ros:
    """The runner's own ROS side: context, monitor node (and recorder), executor."""

    def __init__(self) -> None:
        self.context = self.node = self.executor = self.recorder = None

    def start(self, plan: Plan, trace: MissionTrace, supervisor: Supervisor,
              key=None, faults=None) -> None:
        """Start rclpy on the plan's domain, the monitor node (checking ``key``), recorder."""
        import rclpy
        from rclpy.context import Context
        from rclpy.signals import SignalHandlerOptions

        from omni_mm.mission.recorder import McapRecorder
        from omni_mm.nodes.mission_monitor import MissionMonitorNode, share_dirs
        from omni_mm.nodes.runner import make_executor
        p, opts = plan.params, plan.opts
        if opts.record:
            self.recorder = McapRecorder(opts.record, share_dirs())
            supervisor.watch_file(self.recorder.temporary_path)
        os.environ['ROS_DOMAIN_ID'] = str(plan.domain_id)
        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', plan.discovery_range())
        self.context = Context()
        rclpy.init(context=self.context, domain_id=plan.domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = MissionMonitorNode(trace, recorder=self.recorder, context=self.context,
                                       discovery_period_s=p.discovery_period_s,
                                       record_depth=p.record_depth, key=key, faults=faults)
        self.executor = make_executor(context=self.context)
        self.executor.add_node(self.node)

    def drain(self, p) -> None:
        """Keep receiving for ``drain_s`` so that messages in flight are counted."""
        from omni_mm.nodes.runner import spin_for
        until = time.monotonic() + p.drain_s
        while time.monotonic() < until:
            spin_for(self.executor, min(p.spin_period_s, p.drain_s))

    def stop_recording(self) -> Dict[str, int]:
        """Finish the recording (put in place atomically); return the counts per topic."""
        if self.node is not None:
            return self.node.stop_recording()
        if self.recorder is not None:
            return self.recorder.close()
        return {}

    def unrecordable(self) -> Dict[str, str]:
        """Return the topics that could not be recorded."""
        return dict(self.node.unrecordable) if self.node is not None else {}

    def finish_recording(self) -> Optional[Dict[str, int]]:
        """Finish a recording still open; return its counts (``None``: none was open)."""
        counts = None
        if self.recorder is not None and (self.node is None or self.node.recording):
            try:
                counts = self.stop_recording()
            except Exception as error:  # noqa: B902 - keep the previous file, say why
                self.recorder.discard()
                print(f'error: --record {self.recorder.path}: {error}', file=sys.stderr)
        return counts

    def close(self, timeout_s: float = SHUTDOWN_TIMEOUT_S) -> None:
        """
        Destroy the node and shut rclpy down, within ``timeout_s`` of wall time.

        Fast DDS can deadlock destroying a data writer (a timer's unregistration waits on its
        event thread); the outputs are written before this, and a C-level timer that needs no
        Python lock ends the process (exit 1, the threads' stacks on stderr) when the shut-down
        hangs, so that ``mission`` always exits.
        """
        faulthandler.dump_traceback_later(timeout_s, exit=True)
        try:
            self._close()
        finally:
            faulthandler.cancel_dump_traceback_later()

    def _close(self) -> None:
        if self.executor is not None:
            self.executor.shutdown(timeout_sec=1.0)
        if self.node is not None:
            self.node.destroy_node()
        if self.context is not None and self.context.ok():
            import rclpy
            rclpy.shutdown(context=self.context)


def _write_json(path: Path, data: dict) -> None:
    import json
    from omni_mm.mission.atomic import write_bytes
    write_bytes(path, (json.dumps(data, indent=2, allow_nan=False) + '\n').encode('utf-8'))


def _catch_up(executor, trace: MissionTrace, limit_s: float = 0.2) -> None:
    """Take the world states already received (at most ``limit_s`` of wall time)."""
    end = time.monotonic() + limit_s
    while time.monotonic() < end:
        seen = trace.world_states
        executor.spin_once(timeout_sec=0.0)
        if trace.world_states == seen:
            executor.spin_once(timeout_sec=0.0)
            if trace.world_states == seen:
                return


def _watch(plan: Plan, executor, node, trace: MissionTrace, supervisor: Supervisor,
           signals: _Signals, progress: Progress, wall0: float, first_step: list, faults):
    """
    Spin until the mission is decided; return ``(outcome, reason, failure or None)``.

    :param first_step: filled with ``(wall s, sim s)`` of the first world state past time 0
    """
    from omni_mm.nodes.runner import spin_for
    p = plan.params
    last_sim, last_advance = -1.0, time.monotonic()
    # the simulator's liveness by the wall clock: in lockstep no agent can see it stop
    seen_states, last_state, stalled = 0, time.monotonic(), False
    next_shm = time.monotonic()
    held, warned, resumed_at = p.hold_start_s > 0.0, False, None
    while True:
        spin_for(executor, p.spin_period_s)
        now = time.monotonic()
        if held:
            heard = node.simulator_heard()
            hold_s = p.hold_start_s
            if plan.remote_exes:
                # held until every remote agent process publishes on /sim/lockstep
                hold_s = p.startup_timeout_s
                heard = heard and node.count_publishers('/sim/lockstep') >= \
                    len(plan.facts.robots) * len(plan.remote_exes)
            late = now - wall0 > hold_s
            if late and not heard and not warned:
                warned = True
                what = ('the simulator or a remote agent', 'startup_timeout_s') \
                    if plan.remote_exes else ('the simulator', 'hold_start_s')
                progress.message(f'{what[0]} was not heard within {what[1]} '
                                 f'({hold_s:g} s): resuming it anyway')
            if (heard or late) and node.resume_simulator():
                held, resumed_at = False, now
        elif resumed_at is not None and trace.world_states == 0 and now - resumed_at > 2.0:
            node.resume_simulator()     # the request was lost: again (a resume is idempotent)
            resumed_at = now
        if signals.count:
            return 'interrupted', f'interrupted by {signals.name}', None
        if faults.due(now, trace.sim_time_s):
            _catch_up(executor, trace)   # time the fault by the newest world state
            now = time.monotonic()
        faults.inject(now, trace.sim_time_s)
        for child in supervisor.poll():
            reason = faults.exited(child, now, trace.sim_time_s)
            if reason is not None:
                return 'node_exited', reason, {
                    'node': child.name, 'pid': child.pid, 'exit_code': child.returncode,
                    'log_tail': supervisor.log_tail(child, p.log_tail_lines)}
        faults.respawn_due(now, trace.sim_time_s)
        verdict = trace.verdict(plan.time_limit_s, p.collision_policy)
        if verdict is not None:
            return verdict[0], verdict[1], None
        if trace.sim_time_s > last_sim:
            last_sim, last_advance = trace.sim_time_s, now
            if not first_step and trace.sim_time_s > 0.0:
                first_step.extend((now, trace.sim_time_s))
        if trace.world_states != seen_states:
            seen_states, last_state = trace.world_states, now
            if stalled:
                stalled = False
                faults.timeline.simulator_resumed(now - wall0, trace.sim_time_s)
                progress.message(f'world states again at t = {trace.sim_time_s:.2f} s: the '
                                 'simulator resumed')
        elif seen_states and not stalled and now - last_state > p.world_state_timeout_s:
            stalled = True
            faults.timeline.simulator_stalled(now - wall0, trace.sim_time_s, now - last_state)
            progress.message(f'no world state for {now - last_state:.1f} s of wall time (budget '
                             f'world_state_timeout_s {p.world_state_timeout_s:g} s): the '
                             f'simulator is stalled at t = {trace.sim_time_s:.2f} s; the '
                             f'mission ends after stall_timeout_s ({p.stall_timeout_s:g} s)')
        if trace.world_states == 0 and now - wall0 > p.startup_timeout_s:
            return 'startup_timeout', (f'no /sim/world_state within {p.startup_timeout_s:g} s '
                                       'of wall time'), None
        if trace.world_states and now - last_advance > p.stall_timeout_s:
            return 'stalled', (f'simulated time stuck at {trace.sim_time_s:.2f} s for '
                               f'{p.stall_timeout_s:g} s of wall time'), None
        if now >= next_shm:
            supervisor.note_shm()
            next_shm = now + p.shm_scan_period_s
        progress.update(now, trace.sim_time_s, status_text(
            trace.phase(), trace.delivered(), len(trace.objects), trace.roles()))


def _timing(wall0: float, wall_end: float, first_step: Sequence[float], sim_end: float) -> dict:
    """Return the report's ``timing``: start-up, then the stepping span and its rtf."""
    if not first_step:
        return {'startup_s': None, 'stepping_wall_s': 0.0, 'stepping_sim_s': 0.0,
                'stepping_real_time_factor': None}
    wall, sim = max(0.0, wall_end - first_step[0]), max(0.0, sim_end - first_step[1])
    return {'startup_s': round(first_step[0] - wall0, 3), 'stepping_wall_s': round(wall, 3),
            'stepping_sim_s': round(sim, 3),
            'stepping_real_time_factor': round(sim / wall, 3) if wall > 0.0 else None}


def run(plan: Plan, signals: Optional[_Signals] = None) -> int:
    """
    Run the planned mission; return the exit code (0 success, 1 failure).

    However the run ends (the verdict, Ctrl-C, SIGTERM or SIGHUP, even before the first process
    started, a node's exit, an error of the runner itself) every child is stopped and the
    report says how it ended (``outcome``, ``reason``).

    :param signals: the runner's signal flags, installed by :func:`main` before the plan was
        made (``None``: installed here)
    """
    if signals is None:
        with _Signals() as own:
            return run(plan, own)
    p, opts = plan.params, plan.opts
    log_dir = opts.log_dir or Path(tempfile.mkdtemp(prefix='omni_mm_mission_'))
    log_dir.mkdir(parents=True, exist_ok=True)
    trace = MissionTrace(plan.facts, trace_period_s=p.trace_period_s,
                         reach_tolerance_m=p.reach_tolerance_m)
    progress = Progress(plan.time_limit_s, enabled=not opts.quiet,
                        bar_period_s=p.progress_period_s, log_period_s=p.log_period_s)
    supervisor = Supervisor(log_dir=log_dir, sigint_wait_s=p.sigint_wait_s,
                            sigterm_wait_s=p.sigterm_wait_s, sigkill_wait_s=p.sigkill_wait_s,
                            watch=True)
    signals.supervisor = supervisor
    outcome, reason, failure = 'error', 'the runner stopped unexpectedly', None
    record_counts: Dict[str, int] = {}
    wall0 = time.monotonic()
    wall_end = None
    first_step: List[float] = []
    ros = _Ros()
    from omni_mm.mission.faults import FaultDriver, FaultTimeline, RespawnPolicy
    timeline = FaultTimeline(plan.facts.robots)
    try:
        with supervisor:
            try:
                if signals.count:
                    outcome = 'interrupted'
                    reason = f'interrupted by {signals.name} before any process started'
                else:
                    from omni_mm.agent import team_auth   # a fresh key per mission
                    key = team_auth.new_key_file(str(log_dir / team_auth.KEY_FILE_NAME),
                                                 replace=True)
                    ros.start(plan, trace, supervisor, key, timeline)
                    wall0 = time.monotonic()
                    faults = FaultDriver(
                        supervisor, plan.injections, plan.on_node_exit,
                        RespawnPolicy(p.max_respawns, p.respawn_backoff_s), timeline, wall0,
                        progress.message)
                    for spec in plan.children(log_dir):
                        if signals.count:
                            break
                        supervisor.start(spec)
                    progress.message(f'mission {plan.facts.name}: {len(supervisor.children)} '
                                     f'processes ({plan.mode}), domain {plan.domain_id}, '
                                     f'logs in {log_dir}')
                    for name, _ in plan.remote_exes:
                        progress.message(f'waiting for remote {name} processes of '
                                         f'{", ".join(plan.facts.robots)} (docs/mission.md)')
                    if plan.skipped:
                        progress.message('not installed, not started: '
                                         f'{", ".join(plan.skipped)}')
                    outcome, reason, failure = _watch(plan, ros.executor, ros.node, trace,
                                                      supervisor, signals, progress, wall0,
                                                      first_step, faults)
                    if outcome == 'interrupted' and not supervisor.children:
                        reason += ' before any process started'
                    wall_end = time.monotonic()
                    ros.drain(p)
                    progress.update(wall_end, trace.sim_time_s, status_text(
                        trace.phase(), trace.delivered(), len(trace.objects), trace.roles()),
                        force=True)
                    progress.close()
                    record_counts = ros.stop_recording()
            except Exception as error:  # noqa: B902 - any bug still ends in a report
                import traceback
                traceback.print_exc()
                outcome, reason = 'error', f'internal error of the runner: {error!r}'
            wall_end = wall_end or time.monotonic()
            supervisor.stop_all(fast=signals.count > 1)
    finally:
        progress.close()
        record_counts = ros.finish_recording() or record_counts
    try:
        return _finish(plan, trace, supervisor, timeline, ros, outcome, reason, failure,
                       record_counts, log_dir, wall0, wall_end, first_step)
    finally:
        ros.close()


def _finish(plan: Plan, trace: MissionTrace, supervisor: Supervisor, timeline: Any, ros: _Ros,
            outcome: str, reason: str, failure: Optional[dict], record_counts: Dict[str, int],
            log_dir: Path, wall0: float, wall_end: Optional[float],
            first_step: Sequence[float]) -> int:
    """Write the report and the picture, print the summary; return the exit code."""
    opts = plan.opts
    wall_time_s = (wall_end or time.monotonic()) - wall0
    extra = {'mode': plan.mode, 'realtime': bool(opts.realtime), 'executor': plan.executor,
             'domain_id': plan.domain_id,
             'nodes': [c.summary() for c in supervisor.children], 'logs_dir': str(log_dir),
             'removed_shm_files': list(supervisor.removed_shm)}
    extra['on_node_exit'] = plan.on_node_exit
    extra['faults'] = timeline.report()
    extra['timing'] = _timing(wall0, wall_end or time.monotonic(), first_step, trace.sim_time_s)
    if failure is not None:
        extra['failure'] = failure
    if opts.record:
        extra['recording'] = {'file': str(opts.record), 'topics': record_counts,
                              'unrecordable': ros.unrecordable()}
    if opts.plot:
        extra['plot'] = str(opts.plot)
    report = build_report(trace, outcome=outcome, reason=reason, wall_time_s=wall_time_s,
                          time_limit_s=plan.time_limit_s, extra=extra)
    written = True
    if opts.report:
        try:
            _write_json(opts.report, report)
        except OSError as error:
            written = False
            print(f'error: --report {opts.report}: cannot write it ({error.strerror or error})',
                  file=sys.stderr)
    if opts.plot:
        from omni_mm.mission.plot import draw
        try:
            draw(trace, report, opts.plot)
        except Exception as error:  # noqa: B902 - the report is written; say what failed
            written = False
            print(f'error: --plot {opts.plot}: cannot draw it ({error})', file=sys.stderr)
    if not opts.quiet:
        print(summary_line(report), flush=True)
        if failure is not None and failure['log_tail']:
            print(f'last lines of {failure["node"]}:', file=sys.stderr)
            for line in failure['log_tail']:
                print(f'  {line}', file=sys.stderr)
    return EXIT_SUCCESS if report['success'] and written else EXIT_FAILURE


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run the ``mission`` command; return its exit code (0 success, 1 failure, 2 bad input)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if '--ros-args' in argv:  # `ros2 run ... --ros-args ...`: the runner itself has none
        argv = argv[:argv.index('--ros-args')]
    # The signal flags from the start: a Ctrl-C while the inputs are checked ends in a report
    # (outcome interrupted, no process started), never in a traceback.
    with _Signals() as signals:
        try:
            opts = make_parser().parse_args(argv)
            plan = Plan(opts)
        except UsageError as error:
            print('error: ' + ' '.join(str(error).splitlines()), file=sys.stderr)
            return EXIT_USAGE
        return run(plan, signals)


if __name__ == '__main__':
    sys.exit(main())
