# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Benchmark the team at scale: real-time factor and CPU per robot for 1 to 64 robots.

Every run goes through the installed ``mission`` command (lockstep, as fast as possible,
composed unless ``--layouts`` says otherwise) on a team world of N robots: the shipped
``single_find_object`` for one robot, ``carry_bar_2robots`` for two, and for more a generated
world of N/2 copies of the two-robot carry (a pair of robots and a bar in every cell of a grid,
one goal). ``sim`` runs the simulator alone (``--nodes none``: no agents, no commands).

Per run it prints the stepping real-time factor (simulated over wall time from the first world
state past t = 0, from the report's ``timing``; start-up apart), the CPU seconds per simulated
second of the simulator, of all agents (and per robot) and of the runner, sampled from
``/proc`` while the run goes on (user + system, every 0.2 s; the last sample before a process
ends is within that of its total), and the peak resident memory of the agents per robot and of
the simulator.

The baseline, measured in the same run, is raw rclpy on this machine: one process publishing
``std_msgs/String`` (200 bytes) to one subscription of its own, the events executor, CPU per
publish/deliver pair. ``--deliveries`` also counts, from the graph, the messages delivered to
each robot's nodes per simulated second (a probe node subscribes raw to every topic for 5
simulated seconds and weighs each topic's rate by its subscribers in the robots' namespaces),
and prints the agents' CPU per delivered message against that baseline.

``--mission`` and ``--baseline`` take two ``mission`` executables (e.g. two checkouts' ``.venv``):
their runs alternate, each figure printed with its ratio.

Run: ``.venv/bin/python bench/bench_scale.py [--robots 1,2,4,8,16,32] [--time-limit 60]
[--sim-robots 16,64] [--layouts composed] [--deliveries] [--baseline OTHER/.venv/bin/mission]``.
"""

import argparse
import importlib
import json
import math
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time
from typing import Dict, List, Optional

import yaml

HERE = Path(__file__).resolve().parent
SHIPPED = {1: 'single_find_object', 2: 'carry_bar_2robots'}
#: side of one grid cell of a generated team world, m
CELL_M = 8.0


def mission_executable() -> str:
    """Return the ``mission`` console script next to this interpreter (or on PATH)."""
    here = Path(sys.executable).with_name('mission')
    return str(here) if here.exists() else 'mission'


def team_scenario(n_robots: int, folder: Path, seed: int = 1) -> str:
    """Return a scenario for ``n_robots``: a shipped one for 1 and 2, else a generated grid."""
    if n_robots in SHIPPED:
        return SHIPPED[n_robots]
    pairs = n_robots // 2
    cols = math.ceil(math.sqrt(pairs))
    rows = math.ceil(pairs / cols)
    size = [cols * CELL_M, rows * CELL_M + 4.0]
    robots, objects, obstacles = [], [], []
    for k in range(pairs):
        x0, y0 = (k % cols) * CELL_M, (k // cols) * CELL_M
        robots += [{'id': f'robot{2 * k + 1}', 'pose': [x0 + 1.0, y0 + 1.0, 0.0]},
                   {'id': f'robot{2 * k + 2}', 'pose': [x0 + 1.0, y0 + 3.0, 0.0]}]
        objects.append({'id': f'bar{k + 1}', 'pose': [x0 + 5.0, y0 + 3.0, 0.8],
                        'length_m': 1.6, 'mass_kg': 6.0, 'carriers': 2})
        pillar = {'center': [x0 + 3.5, y0 + 6.0], 'radius': 0.4}
        obstacles.append({'id': f'pillar{k + 1}', 'circle': pillar})
    if n_robots % 2:
        robots.append({'id': f'robot{n_robots}', 'pose': [1.0, size[1] - 1.5, 0.0]})
    data = {'name': f'team_{n_robots}', 'seed': seed, 'time_limit_s': 600,
            'description': f'{n_robots} robots, {pairs} bars: the two-robot carry, tiled',
            'world': {'size_m': size, 'obstacles': obstacles}, 'robots': robots,
            'objects': objects,
            'goal': {'position': [size[0] / 2.0, size[1] - 1.5], 'tolerance_m': 0.5}}
    path = folder / f'team_{n_robots}.yaml'
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding='utf-8')
    return str(path)


def _cpu_of(pid: int) -> Optional[float]:
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except (OSError, IndexError):
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _rss_mb(pid: int) -> Optional[float]:
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    except (OSError, ValueError, IndexError):
        return None
    return None


def _children(pid: int) -> List[int]:
    try:
        text = Path(f'/proc/{pid}/task/{pid}/children').read_text()
    except OSError:
        return []
    return [int(p) for p in text.split()]


def _role(pid: int) -> str:
    try:
        argv = Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
    except OSError:
        return 'other'
    text = ' '.join(a.decode(errors='replace') for a in argv)
    if 'omni_mm/simulator' in text:
        return 'simulator'
    return 'agents' if '/lib/omni_mm/' in text else 'other'


def run_mission(mission: str, scenario: str, n_robots: int, time_limit: float, layout: str,
                folder: Path, tag: str, deliveries: bool = False) -> Dict[str, float]:
    """Run one mission, sampling its processes' CPU; return its figures."""
    report = folder / f'{tag}.json'
    domain = 150 + (os.getpid() % 50)
    argv = [mission, '--scenario', scenario, '--time-limit', str(time_limit), '--quiet',
            '--report', str(report), '--log-dir', str(folder / f'{tag}_logs'),
            '--domain-id', str(domain)]
    argv += ['--nodes', 'none'] if layout == 'sim' else [f'--{layout}']
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    cpu: Dict[int, float] = {}
    rss: Dict[int, float] = {}
    roles: Dict[int, str] = {}
    probe = None
    t0 = time.monotonic()
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL)
    while proc.poll() is None:
        for pid in [proc.pid] + _children(proc.pid):
            value = _cpu_of(pid)
            if value is not None:
                cpu[pid] = value
                roles.setdefault(pid, 'runner' if pid == proc.pid else _role(pid))
                mem = _rss_mb(pid)
                if mem is not None:
                    rss[pid] = max(rss.get(pid, 0.0), mem)
        if deliveries and probe is None and time.monotonic() - t0 > 2.0:
            probe = count_deliveries(domain, n_robots)
        time.sleep(0.2)
    data = json.loads(report.read_text()) if report.exists() else {}
    timing = data.get('timing') or {}
    sim = float(data.get('sim_time_s') or 0.0)
    out = {'exit': proc.returncode, 'sim_s': sim,
           'rtf': float(timing.get('stepping_real_time_factor') or data.get(
               'real_time_factor') or 0.0),
           'rtf_all': float(data.get('real_time_factor') or 0.0),
           'startup_s': float(timing.get('startup_s') or float('nan')),
           'load': os.getloadavg()[0]}
    for role in ('simulator', 'agents', 'runner'):
        total = sum(v for pid, v in cpu.items() if roles.get(pid) == role)
        out[f'{role}_cpu'] = total / sim if sim > 0 else float('nan')
        out[f'{role}_rss_mb'] = sum(v for pid, v in rss.items() if roles.get(pid) == role)
    out['agent_cpu_per_robot'] = out['agents_cpu'] / n_robots if layout != 'sim' else 0.0
    out['agent_rss_per_robot'] = out['agents_rss_mb'] / n_robots if layout != 'sim' else 0.0
    if probe is not None:
        out['deliveries_per_robot'] = probe
    return out


def count_deliveries(domain: int, n_robots: int, window_sim_s: float = 5.0) -> float:
    """Return messages delivered per simulated second per robot to the robots' nodes."""
    import rclpy
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor
    from rosgraph_msgs.msg import Clock

    def get_message(type_name: str):
        package, _, name = type_name.split('/')
        return getattr(importlib.import_module(f'{package}.msg'), name)
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    try:
        node = rclpy.create_node('bench_delivery_probe', context=context)
        executor = EventsExecutor(context=context)
        executor.add_node(node)
        clock = [0.0]
        node.create_subscription(Clock, '/clock', lambda m: clock.__setitem__(
            0, m.clock.sec + 1e-9 * m.clock.nanosec), 10)
        deadline = time.monotonic() + 60.0
        while clock[0] <= 0.0 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        topics = node.get_topic_names_and_types()
        counts: Dict[str, int] = {}
        for name, types in topics:
            if name.startswith('/rosout') or name == '/parameter_events':
                continue
            counts[name] = 0
            node.create_subscription(get_message(types[0]), name,
                                     lambda _m, n=name: counts.__setitem__(n, counts[n] + 1),
                                     10, raw=True)
        start = clock[0]
        while clock[0] < start + 0.5 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        start, base = clock[0], dict(counts)
        while clock[0] < start + window_sim_s and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        span = clock[0] - start
        total = 0.0
        for name in counts:
            agents = sum(1 for info in node.get_subscriptions_info_by_topic(name)
                         if info.node_namespace.startswith('/robot'))
            total += (counts[name] - base[name]) / span * agents if span > 0 else 0.0
        return total / n_robots
    finally:
        rclpy.shutdown(context=context)


def raw_pair_cost(n: int = 3000) -> float:
    """Return CPU µs of one raw rclpy publish/deliver pair (String, events executor)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    context = Context()
    rclpy.init(context=context, domain_id=149)
    try:
        node = rclpy.create_node('bench_raw_pair', context=context)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        pub = node.create_publisher(String, 'bench_raw_pair', qos)
        got = [0]
        node.create_subscription(String, 'bench_raw_pair',
                                 lambda m: got.__setitem__(0, got[0] + 1), qos)
        executor = EventsExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + 5.0
        while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        msg = String(data='x' * 200)
        c0 = time.process_time()
        for i in range(n):
            pub.publish(msg)
            while got[0] <= i and time.monotonic() < deadline + 60.0:
                executor.spin_once(timeout_sec=0.1)
        return (time.process_time() - c0) / n * 1e6
    finally:
        rclpy.shutdown(context=context)


def _ints(text: str) -> List[int]:
    return [int(v) for v in text.split(',') if v.strip()]


def main() -> int:
    """Run the benchmark and print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--robots', default='1,2,4,8,16,32', help='team sizes with agents')
    parser.add_argument('--sim-robots', default='16,64', help='team sizes, simulator alone')
    parser.add_argument('--time-limit', type=float, default=60.0, help='simulated s per run')
    parser.add_argument('--sim-time-limit', type=float, default=20.0,
                        help='simulated s per simulator-alone run')
    parser.add_argument('--layouts', default='composed', help='composed and/or processes')
    parser.add_argument('--mission', default=mission_executable())
    parser.add_argument('--baseline', default='', help='a second mission executable')
    parser.add_argument('--deliveries', action='store_true')
    opts = parser.parse_args()
    pair_us = raw_pair_cost()
    print(f'baseline: raw rclpy publish/deliver pair {pair_us:.1f} CPU µs (String, events)')
    missions = [('new', opts.mission)] + ([('base', opts.baseline)] if opts.baseline else [])
    runs = [(layout, n) for layout in opts.layouts.split(',') if layout.strip()
            for n in _ints(opts.robots)] + [('sim', n) for n in _ints(opts.sim_robots)]
    rows = []
    with tempfile.TemporaryDirectory(prefix='bench_scale_') as tmp:
        folder = Path(tmp)
        for layout, n in runs:
            scenario = team_scenario(n, folder)
            limit = opts.sim_time_limit if layout == 'sim' else opts.time_limit
            for tag, mission in missions:   # paired: one after the other, same load
                r = run_mission(mission, scenario, n, limit, layout, folder,
                                f'{tag}_{layout}_{n}', opts.deliveries and layout != 'sim')
                r.update(tag=tag, layout=layout, robots=n)
                rows.append(r)
                print(f'# {tag} {layout} {n} robots: rtf {r["rtf"]:.2f}, exit {r["exit"]}',
                      file=sys.stderr, flush=True)
    print(f'{"run":5} {"layout":9} {"robots":>6} {"sim s":>6} {"start s":>7} {"rtf":>6} '
          f'{"rtf all":>7} '
          f'{"sim CPU/s":>9} {"agents CPU/s":>12} {"per robot":>9} {"runner":>7} '
          f'{"MB/robot":>8} {"sim MB":>6} '
          f'{"deliv/s/robot":>13} {"CPU/deliv µs":>12} {"/pair":>6} {"load":>5}')
    for r in rows:
        deliv = r.get('deliveries_per_robot', float('nan'))
        per = r['agent_cpu_per_robot'] / deliv * 1e6 if deliv == deliv and deliv > 0 else \
            float('nan')
        print(f'{r["tag"]:5} {r["layout"]:9} {r["robots"]:6d} {r["sim_s"]:6.1f} '
              f'{r["startup_s"]:7.2f} {r["rtf"]:6.2f} {r["rtf_all"]:7.2f} '
              f'{r["simulator_cpu"]:9.3f} '
              f'{r["agents_cpu"]:12.3f} {r["agent_cpu_per_robot"]:9.3f} '
              f'{r["runner_cpu"]:7.3f} {r["agent_rss_per_robot"]:8.0f} '
              f'{r["simulator_rss_mb"]:6.0f} {deliv:13.0f} {per:12.1f} {per / pair_us:6.2f} '
              f'{r["load"]:5.1f}')
    if opts.baseline:
        for layout, n in runs:
            new = [r for r in rows if (r['tag'], r['layout'], r['robots']) == ('new', layout, n)]
            base = [r for r in rows if (r['tag'], r['layout'], r['robots']) ==
                    ('base', layout, n)]
            if new and base and base[0]['rtf_all'] > 0:
                cpu = new[0]['agent_cpu_per_robot'] / max(base[0]['agent_cpu_per_robot'], 1e-9)
                print(f'{layout} {n} robots: rtf (start-up included) new / base '
                      f'{new[0]["rtf_all"] / base[0]["rtf_all"]:.2f}; agent CPU per robot '
                      f'new / base {cpu:.2f}')
    return 0 if all(r['exit'] in (0, 1) for r in rows) else 1


if __name__ == '__main__':
    sys.exit(main())
