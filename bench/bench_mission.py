# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Benchmark whole missions: composed vs ``--processes``, against the simulator alone.

Each layout runs ``mission --scenario S --time-limit T`` (lockstep, as fast as possible) as a
child process and reports simulated time, wall time, real-time factor (sim / wall) and the CPU
time of the runner and every node it started (user + system, from ``RUSAGE_CHILDREN``: the runner
reaps its children, so theirs is included). CPU per simulated second is the figure that holds on
a shared machine; wall time depends on what else runs. Ratios are against the simulator alone
(``--nodes none``: no agents, no lockstep) measured in the same run.

``--executors events,single`` runs every layout with each executor (``OMNI_MM_EXECUTOR`` in the
children's environment, see :mod:`omni_mm.nodes.runner`) and prints, per layout, the ratio of
their CPU time per simulated second.

``--payloads`` also times the payload codec per kind (:mod:`omni_mm.msgs` against the JSON
Schema path it replaced): the table of ``bench/bench_payloads.py``.

Run: ``ROS_DOMAIN_ID=N .venv/bin/python bench/bench_mission.py [--time-limit 20]
[--layouts composed,processes,simulator] [--executors events] [--repeat 1] [--payloads]``.
"""

import argparse
import json
import os
from pathlib import Path
import resource
import subprocess
import sys
import tempfile
import time

LAYOUTS = {'simulator': ['--nodes', 'none'], 'composed': ['--composed'],
           'processes': ['--processes']}


def mission_executable() -> str:
    """Return the ``mission`` console script next to this interpreter (or on PATH)."""
    here = Path(sys.executable).with_name('mission')
    return str(here) if here.exists() else 'mission'


def run_layout(layout: str, scenario: str, time_limit: float, folder: Path,
               config: str = '', executor: str = '') -> dict:
    """Run one mission; return sim/wall time, real-time factor and CPU seconds."""
    name = f'{layout}_{executor}' if executor else layout
    report = folder / f'{name}.json'
    argv = [mission_executable(), '--scenario', scenario, '--time-limit', str(time_limit),
            '--report', str(report), '--log-dir', str(folder / f'{name}_logs'), '--quiet']
    argv += LAYOUTS[layout] + (['--config', config] if config else [])
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    if executor:
        env['OMNI_MM_EXECUTOR'] = executor
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    load = os.getloadavg()[0]
    t0 = time.monotonic()
    code = subprocess.run(argv, env=env, stdout=subprocess.DEVNULL).returncode
    wall = time.monotonic() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    data = json.loads(report.read_text()) if report.exists() else {}
    sim = float(data.get('sim_time_s', 0.0))
    return {'layout': layout, 'executor': data.get('executor', executor or '?'),
            'exit': code, 'sim_s': sim,
            'wall_s': float(data.get('wall_time_s', wall)), 'total_wall_s': wall,
            'rtf': float(data.get('real_time_factor', 0.0)), 'cpu_s': cpu,
            'cpu_per_sim_s': cpu / sim if sim > 0 else float('inf'), 'load': load,
            'outcome': data.get('outcome', '?')}


def bench_payloads(reps: int = 300) -> None:
    """Print the payload codec table of bench/bench_payloads.py (old path vs msgspec)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import bench_payloads
    bench_payloads.main(['--reps', str(reps)])


def main() -> int:
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--scenario', default='carry_bar_2robots')
    parser.add_argument('--time-limit', type=float, default=20.0)
    parser.add_argument('--layouts', default='simulator,composed,processes')
    parser.add_argument('--executors', default='',
                        help='comma-separated OMNI_MM_EXECUTOR values (default: the default)')
    parser.add_argument('--repeat', type=int, default=1)
    parser.add_argument('--config', default='', help="the runner's parameters (mission.yaml)")
    parser.add_argument('--payloads', action='store_true', help='also time the payload codec')
    opts = parser.parse_args()
    if opts.payloads:
        bench_payloads()
    layouts = [name.strip() for name in opts.layouts.split(',') if name.strip()]
    executors = [name.strip() for name in opts.executors.split(',') if name.strip()] or ['']
    rows = []
    with tempfile.TemporaryDirectory(prefix='bench_mission_') as tmp:
        for _ in range(opts.repeat):
            for layout in layouts:
                for executor in executors:   # paired: one after the other, same load
                    rows.append(run_layout(layout, opts.scenario, opts.time_limit, Path(tmp),
                                           opts.config, executor))
                    r = rows[-1]
                    print(f'# {layout} ({r["executor"]}): {r["outcome"]}, exit {r["exit"]}',
                          file=sys.stderr)
    base = {}
    for r in rows:
        if r['layout'] == 'simulator':
            base.setdefault('rtf', r['rtf'])
            base.setdefault('cpu', r['cpu_per_sim_s'])
    print(f'{opts.scenario}, --time-limit {opts.time_limit:g}, lockstep, as fast as possible')
    print(f'{"layout":10} {"executor":8} {"sim s":>6} {"wall s":>7} {"rtf":>6} {"CPU s":>7} '
          f'{"CPU/sim":>8} {"rtf/sim":>8} {"CPU/sim ratio":>14} {"load":>5}')
    for r in rows:
        rtf_ratio = r['rtf'] / base['rtf'] if base.get('rtf') else float('nan')
        cpu_ratio = r['cpu_per_sim_s'] / base['cpu'] if base.get('cpu') else float('nan')
        print(f'{r["layout"]:10} {r["executor"]:8} {r["sim_s"]:6.1f} {r["wall_s"]:7.1f} '
              f'{r["rtf"]:6.2f} {r["cpu_s"]:7.1f} {r["cpu_per_sim_s"]:8.2f} {rtf_ratio:8.2f} '
              f'{cpu_ratio:14.2f} {r["load"]:5.1f}')
    if len(executors) > 1:
        first, *others = executors
        for layout in layouts:
            def mean_cpu(ex):
                vals = [r['cpu_per_sim_s'] for r in rows
                        if r['layout'] == layout and r['executor'] == ex]
                return sum(vals) / len(vals) if vals else float('nan')
            for other in others:
                print(f'{layout}: CPU per simulated s, {first} / {other}: '
                      f'{mean_cpu(first) / mean_cpu(other):.2f}')
    return 0 if all(r['exit'] in (0, 1) for r in rows) else 1


if __name__ == '__main__':
    sys.exit(main())
