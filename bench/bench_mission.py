# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Benchmark whole missions: composed vs ``--processes``, against the simulator alone.

Each layout runs ``mission --scenario S --time-limit T`` (lockstep, as fast as possible) as a
child process and reports simulated time, wall time, real-time factor (sim / wall) and the CPU
time of the runner and every node it started (user + system, from ``RUSAGE_CHILDREN``: the runner
reaps its children, so theirs is included). CPU per simulated second is the figure that holds on
a shared machine; wall time depends on what else runs. Ratios are against the simulator alone
(``--nodes none``: no agents, no lockstep) measured in the same run.

``--payloads`` also times the JSON payload validation: jsonschema against the compiled fast path
of :mod:`omni_mm.io.payloads`, per payload of the shipped kinds.

Run: ``ROS_DOMAIN_ID=N .venv/bin/python bench/bench_mission.py [--time-limit 20]
[--layouts composed,processes,simulator] [--repeat 1] [--payloads]``.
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
               config: str = '') -> dict:
    """Run one mission; return sim/wall time, real-time factor and CPU seconds."""
    report = folder / f'{layout}.json'
    argv = [mission_executable(), '--scenario', scenario, '--time-limit', str(time_limit),
            '--report', str(report), '--log-dir', str(folder / f'{layout}_logs'), '--quiet']
    argv += LAYOUTS[layout] + (['--config', config] if config else [])
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    load = os.getloadavg()[0]
    t0 = time.monotonic()
    code = subprocess.run(argv, env=env, stdout=subprocess.DEVNULL).returncode
    wall = time.monotonic() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    data = json.loads(report.read_text()) if report.exists() else {}
    sim = float(data.get('sim_time_s', 0.0))
    return {'layout': layout, 'exit': code, 'sim_s': sim,
            'wall_s': float(data.get('wall_time_s', wall)), 'total_wall_s': wall,
            'rtf': float(data.get('real_time_factor', 0.0)), 'cpu_s': cpu,
            'cpu_per_sim_s': cpu / sim if sim > 0 else float('inf'), 'load': load,
            'outcome': data.get('outcome', '?')}


def bench_payloads(reps: int = 200) -> None:
    """Print jsonschema vs fast-path validation time per payload kind."""
    import numpy as np
    from omni_mm.io import payloads
    from omni_mm.world.params import SimulatorParams
    from omni_mm.world.scenario import load_scenario
    from omni_mm.world.world import load_default_robot_params, World
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))
    from test_params_payloads import _generate
    radius = load_default_robot_params('two_link').body_radius_m
    world = World(load_scenario('carry_bar_2robots', body_radius_m=radius), SimulatorParams())
    samples = {'world_state': world.world_state(), 'detections': world.detections('robot1')}
    rng = np.random.default_rng(1)
    for kind in ('perception', 'team_message', 'behaviour_state', 'reference', 'assignment'):
        compiled = payloads._validator(kind)
        for _ in range(500):
            data = _generate(compiled.schema, compiled.schema, rng)
            if compiled.validator.is_valid(data) and len(json.dumps(data)) > 200:
                samples[kind] = data
                break
    print(f'{"kind":16} {"bytes":>6} {"jsonschema us":>14} {"fast us":>8} {"ratio":>6} '
          f'{"json.dumps us":>14}')
    for kind, data in samples.items():
        compiled = payloads._validator(kind)
        timings = []
        for check in (compiled.validator.is_valid, compiled.fast,
                      lambda d: json.dumps(d, separators=(',', ':'))):
            t0 = time.perf_counter()
            for _ in range(reps):
                check(data)
            timings.append((time.perf_counter() - t0) / reps * 1e6)
        print(f'{kind:16} {len(json.dumps(data)):6d} {timings[0]:14.1f} {timings[1]:8.1f} '
              f'{timings[0] / timings[1]:6.1f} {timings[2]:14.1f}')


def main() -> int:
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--scenario', default='carry_bar_2robots')
    parser.add_argument('--time-limit', type=float, default=20.0)
    parser.add_argument('--layouts', default='simulator,composed,processes')
    parser.add_argument('--repeat', type=int, default=1)
    parser.add_argument('--config', default='', help="the runner's parameters (mission.yaml)")
    parser.add_argument('--payloads', action='store_true', help='also time payload validation')
    opts = parser.parse_args()
    if opts.payloads:
        bench_payloads()
    layouts = [name.strip() for name in opts.layouts.split(',') if name.strip()]
    rows = []
    with tempfile.TemporaryDirectory(prefix='bench_mission_') as tmp:
        for _ in range(opts.repeat):
            for layout in layouts:
                rows.append(run_layout(layout, opts.scenario, opts.time_limit, Path(tmp),
                                       opts.config))
                r = rows[-1]
                print(f'# {layout}: {r["outcome"]}, exit {r["exit"]}', file=sys.stderr)
    base = {}
    for r in rows:
        if r['layout'] == 'simulator':
            base.setdefault('rtf', r['rtf'])
            base.setdefault('cpu', r['cpu_per_sim_s'])
    print(f'{opts.scenario}, --time-limit {opts.time_limit:g}, lockstep, as fast as possible')
    print(f'{"layout":10} {"sim s":>6} {"wall s":>7} {"rtf":>6} {"CPU s":>7} {"CPU/sim":>8} '
          f'{"rtf/sim":>8} {"CPU/sim ratio":>14} {"load":>5}')
    for r in rows:
        rtf_ratio = r['rtf'] / base['rtf'] if base.get('rtf') else float('nan')
        cpu_ratio = r['cpu_per_sim_s'] / base['cpu'] if base.get('cpu') else float('nan')
        print(f'{r["layout"]:10} {r["sim_s"]:6.1f} {r["wall_s"]:7.1f} {r["rtf"]:6.2f} '
              f'{r["cpu_s"]:7.1f} {r["cpu_per_sim_s"]:8.2f} {rtf_ratio:8.2f} {cpu_ratio:14.2f} '
              f'{r["load"]:5.1f}')
    return 0 if all(r['exit'] in (0, 1) for r in rows) else 1


if __name__ == '__main__':
    sys.exit(main())
