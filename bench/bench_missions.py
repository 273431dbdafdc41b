# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Benchmark the team missions: success rate and mission time over randomised layouts.

For every scenario family (a scenario file of ``config/scenarios/``) and every seed, a variant
is written with the robots, the objects and (within bounds) the goal moved at random (seeded),
checked with the simulator's own validation (an impossible layout is redrawn), and run by the
``mission`` executable::

    mission --scenario VARIANT.yaml --seed N --report R.json --quiet [--processes|--composed]

Each report is classified: ``success`` or a failure class (below), so every failure is
explained in the output; a failure's line (and its ``detail`` in the summary) also lists its
collisions and the objects over the force bound, with their simulated times. Prints one table
(success, median mission time of the clean runs, the range of the runs' internal-force peaks,
the median and largest number of role switches of a run, failing seeds) and writes
``summary.json`` in ``--out``: after every run (``complete`` false, so an interrupted sweep
keeps what it measured) and at the end (``complete`` true). ``--record failures`` keeps an
MCAP recording (``mission --record``) of every run that is not a success beside its report
(``--record all``: of every run); the runs are not repeatable, so a failure seen once may only
be explained by its own recording.

A delivered run counts as a success only when clean (no robot and no carried object touched
anything, the force under its bound); otherwise it is ``delivered+collision``
and/or ``delivered+force``. Failure classes: ``bad_input`` (exit code 2), ``hung`` (wall
time-out, killed), ``no_report``,
``collision``, ``node_exited``, ``startup_timeout``, ``stalled``, ``interrupted``, ``error`` (the
mission's outcomes), and for ``time_limit`` the least advanced object: ``not_found`` (nobody saw
it), ``not_negotiated`` (seen, no team formed), ``not_delivered`` (a team formed, the transport
did not finish); a ``+watchdog`` suffix when the e-stop tripped during the run, ``+force`` when an
object's internal force exceeded ``--force-bound``. In a family whose scenario forces a role
switch (:data:`SWITCH_FORCED`) the clean runs without one are listed apart (``no_switch`` in
the summary): they delivered, but did not measure the switch.

Run (the target is >= 95 % success, >= 20 seeds per family)::

    .venv/bin/python bench/bench_missions.py --seeds 20 [--families a,b] [--processes]
    .venv/bin/python bench/bench_missions.py --dry-run   # only draw and validate the layouts
    .venv/bin/python bench/bench_missions.py --jobs 4    # the load test: four missions at once

``--jobs N`` runs N missions at once, each on its own ROS domain; on a 2-core host four at once
is the load test (in lockstep a mission's outcome must not depend on how busy the host is; the
summary counts the lockstep rounds that timed out).

It needs the ``mission`` executable (``.venv/bin/mission``); each run takes minutes of wall time
on a loaded 2-core host, so a full sweep is an overnight job.
"""

import argparse
from concurrent.futures import ThreadPoolExecutor
import json
import os
from pathlib import Path
import queue
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from typing import Any, Dict, List, Mapping, Optional, Tuple

import numpy as np
from omni_mm.resources import config_path
from omni_mm.world.scenario import ScenarioError
from omni_mm.world.world import load_checked_scenario
import yaml

#: every shipped scenario is a family (a scenario file added is swept the day it is added)
FAMILIES = tuple(sorted(p.stem for p in config_path('scenarios').glob('*.yaml')))
ROBOT_JITTER_M = 1.0
OBJECT_JITTER_M = 1.0
OBJECT_YAW_JITTER_RAD = 0.6
GOAL_JITTER_M = 0.5
#: families whose scenario forces a role switch: a clean run without one is listed apart
#: (``no_switch``), since it did not measure what the family is for. In leader_blocked a
#: pen wall waits while a robot or the bar stands where it goes (docs/simulator.md); placed
#: late, it may not close the leader in (about 1 layout in 10)
SWITCH_FORCED = ('leader_blocked',)
MAX_DRAWS = 50
#: the end-to-end tests' simulator settings (coarser control step, as fast as possible)
E2E_SIM_PARAMS = ('step_s:=0.05', 'physics_dt_s:=0.005', 'markers_rate_hz:=0.0')


def randomised(data: Mapping[str, Any], rng: np.random.Generator) -> Dict[str, Any]:
    """Return a copy of a scenario mapping with robots, objects and goal moved at random."""
    out = json.loads(json.dumps(data))
    size = out['world']['size_m']

    def clamp(x: float, axis: int, margin: float = 0.6) -> float:
        return float(min(max(x, margin), size[axis] - margin))

    for robot in out['robots']:
        x, y, yaw = robot['pose']
        robot['pose'] = [clamp(x + rng.uniform(-ROBOT_JITTER_M, ROBOT_JITTER_M), 0),
                         clamp(y + rng.uniform(-ROBOT_JITTER_M, ROBOT_JITTER_M), 1),
                         float(rng.uniform(-np.pi, np.pi))]
    for obj in out.get('objects', []):
        x, y, yaw = obj['pose']
        margin = 0.5 * float(obj.get('length_m', 1.0)) + 0.6
        obj['pose'] = [clamp(x + rng.uniform(-OBJECT_JITTER_M, OBJECT_JITTER_M), 0, margin),
                       clamp(y + rng.uniform(-OBJECT_JITTER_M, OBJECT_JITTER_M), 1, margin),
                       float(yaw + rng.uniform(-OBJECT_YAW_JITTER_RAD, OBJECT_YAW_JITTER_RAD))]
    goal = out['goal']['position']
    out['goal']['position'] = [clamp(goal[0] + rng.uniform(-GOAL_JITTER_M, GOAL_JITTER_M), 0),
                               clamp(goal[1] + rng.uniform(-GOAL_JITTER_M, GOAL_JITTER_M), 1)]
    return out


def make_variant(family: str, seed: int, folder: Path) -> Path:
    """
    Write a valid randomised variant of ``family`` for ``seed``; return its path.

    :raises ScenarioError: when no valid layout was drawn in :data:`MAX_DRAWS` tries
    """
    source = config_path('scenarios', f'{family}.yaml')
    data = yaml.safe_load(source.read_text(encoding='utf-8'))
    rng = np.random.default_rng([seed, sum(map(ord, family))])
    last = None
    for draw in range(MAX_DRAWS):
        variant = randomised(data, rng)
        variant['name'] = f'{family}_s{seed}'
        variant['seed'] = int(seed)
        path = folder / f'{family}_s{seed}.yaml'
        path.write_text(yaml.safe_dump(variant, sort_keys=False), encoding='utf-8')
        try:
            load_checked_scenario(path)    # what the mission will accept
            return path
        except ScenarioError as error:
            last = error
    raise ScenarioError(f'{family} seed {seed}: no valid layout in {MAX_DRAWS} draws: {last}')


def _over_bound(report: Mapping[str, Any], force_bound_n: float) -> List[Tuple[str, Any]]:
    """Return the (id, entry) of the report's objects whose internal force exceeded the bound."""
    return [(oid, obj) for oid, obj in sorted((report.get('objects') or {}).items())
            if obj.get('max_internal_force_n', 0.0) > force_bound_n]


def classify(report: Optional[Mapping[str, Any]], returncode: Optional[int],
             force_bound_n: float) -> str:
    """Return ``success`` or the failure class of one run (see the module documentation)."""
    if returncode is None:
        return 'hung'
    if returncode == 2:
        return 'bad_input'
    if report is None:
        return 'no_report'
    if report.get('success'):
        # delivered, but only a clean run counts: no collision, the force under its bound
        # (a robot's touches, and a carried object's: it passes through what it meets)
        hits = sum(int(r.get('collisions') or 0) for r in (report.get('robots') or {}).values())
        hits += sum(int(o.get('collisions') or 0)
                    for o in (report.get('objects') or {}).values())
        over = bool(_over_bound(report, force_bound_n))
        if not hits and not over:
            return 'success'
        return 'delivered' + ('+collision' if hits else '') + ('+force' if over else '')
    outcome = report.get('outcome', 'error')
    label = outcome
    if outcome == 'time_limit':
        label = 'not_delivered'
        order = {'not_found': 0, 'not_negotiated': 1, 'not_delivered': 2}
        for obj in (report.get('objects') or {}).values():
            if obj.get('delivered'):
                continue
            state = ('not_found' if obj.get('found_s') is None else
                     'not_negotiated' if obj.get('negotiated_s') is None else 'not_delivered')
            if order[state] < order[label]:
                label = state
    if report.get('watchdog_trips', 0):
        label += '+watchdog'
    if _over_bound(report, force_bound_n):
        label += '+force'
    return label


def failure_detail(report: Optional[Mapping[str, Any]], force_bound_n: float) -> str:
    """Say where a run went wrong: its collisions and over-bound forces, with simulated times."""
    if not report:
        return ''
    parts = [f'{e.get("text")} at {e.get("t_s")} s' for e in report.get('events') or ()
             if e.get('kind') == 'collision']
    parts += [f'{oid} {obj["max_internal_force_n"]:.0f} N at {obj.get("max_internal_force_s")} s'
              for oid, obj in _over_bound(report, force_bound_n)]
    return '; '.join(parts)


def run_one(mission: str, scenario: Path, seed: int, out: Path, mode: str, wall_timeout_s: float,
            domain_id: int, time_limit_s: Optional[float],
            sim_params: Tuple[str, ...] = (),
            record: Optional[Path] = None) -> Tuple[Optional[dict], Optional[int], float]:
    """Run one mission; return (report or None, exit code or None when killed, wall s)."""
    report_path = out / f'{scenario.stem}.json'
    argv = [mission, '--scenario', str(scenario), '--seed', str(seed), '--report',
            str(report_path), '--quiet', f'--{mode}', '--domain-id', str(domain_id),
            '--log-dir', str(out / f'{scenario.stem}_logs')]
    if record is not None:
        argv += ['--record', str(record)]
    if time_limit_s:
        argv += ['--time-limit', str(time_limit_s)]
    for item in sim_params:
        argv += ['--sim-param', item]
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    start = time.monotonic()
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    try:
        _, _ = proc.communicate(timeout=wall_timeout_s)
        code: Optional[int] = proc.returncode
    except subprocess.TimeoutExpired:
        proc.terminate()
        try:
            proc.communicate(timeout=20.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
        code = None
    wall = time.monotonic() - start
    try:
        report = json.loads(report_path.read_text(encoding='utf-8'))
    except (OSError, ValueError):
        report = None
    return report, code, wall


def peak_force(report: Optional[Mapping[str, Any]]) -> Optional[float]:
    """Return the largest internal force of a run over its objects, N (None: no report)."""
    forces = [float(obj.get('max_internal_force_n', 0.0))
              for obj in ((report or {}).get('objects') or {}).values()]
    return max(forces) if forces else None


def role_switches(report: Optional[Mapping[str, Any]]) -> Optional[int]:
    """
    Return how many times a run's leadership changed hands (None: no report).

    The objects' ``role_switches`` (each switch once); a report without them (older) counts
    the ``role_switch`` messages, which include the negotiation's repeated copies.
    """
    if not report:
        return None
    objects = (report.get('objects') or {}).values()
    if objects and all('role_switches' in o for o in objects):
        return sum(int(o['role_switches']) for o in objects)
    return int(((report.get('messages') or {}).get('by_kind') or {}).get('role_switch', 0))


def lockstep_timeouts(report: Optional[Mapping[str, Any]]) -> Optional[int]:
    """Return how many lockstep rounds of a run timed out waiting for a robot (None: unknown)."""
    counts = [r.get('lockstep_timeouts') for r in ((report or {}).get('robots') or {}).values()]
    counts = [int(c) for c in counts if c is not None]
    return sum(counts) if counts else None


def summarise(rows: List[Dict[str, Any]]) -> Dict[str, Any]:
    """Return per-family success rate, mission times, force peaks, switches, failure classes."""
    families: Dict[str, Any] = {}
    for row in rows:
        fam = families.setdefault(row['family'], {'runs': 0, 'success': 0, 'sim_times_s': [],
                                                  'forces_n': [], 'switches': [],
                                                  'failures': {}, 'lockstep_timeouts': 0})
        fam['runs'] += 1
        fam['lockstep_timeouts'] += row.get('lockstep_timeouts') or 0
        if row['family'] in SWITCH_FORCED:
            fam.setdefault('no_switch', [])
            if row['class'] == 'success' and row.get('role_switches') == 0:
                fam['no_switch'].append(row['seed'])
        if row.get('max_internal_force_n') is not None:
            fam['forces_n'].append(row['max_internal_force_n'])
        if row.get('role_switches') is not None:
            fam['switches'].append(row['role_switches'])
        if row['class'] == 'success':
            fam['success'] += 1
            if row['sim_time_s'] is not None:
                fam['sim_times_s'].append(row['sim_time_s'])
        else:
            fam['failures'].setdefault(row['class'], []).append(row['seed'])
    for fam in families.values():
        times = fam.pop('sim_times_s')
        forces = fam.pop('forces_n')
        switches = fam.pop('switches')
        # how often the lead changed hands in a run (every run with a report): a team that
        # holds in turn shows here before it shows as a failure
        fam['role_switches'] = ({'median': statistics.median(switches), 'max': max(switches)}
                                if switches else None)
        # the range over the runs of each run's peak (every run, failed ones too)
        fam['max_internal_force_n'] = ({'min': min(forces), 'max': max(forces)}
                                       if forces else None)
        fam['success_rate'] = fam['success'] / fam['runs'] if fam['runs'] else 0.0
        fam['mission_time_s'] = ({'median': statistics.median(times), 'max': max(times),
                                  'mean': statistics.fmean(times)} if times else None)
    return families


def write_summary(path: Path, mode: str, sim_params: Tuple[str, ...],
                  rows: List[Dict[str, Any]], complete: bool) -> Dict[str, Any]:
    """Write the sweep so far to ``path`` (``complete`` false while running); return it."""
    summary = summarise(rows)
    path.write_text(json.dumps({'mode': mode, 'sim_params': sim_params, 'complete': complete,
                                'runs': rows, 'families': summary}, indent=2))
    return summary


def main(argv=None) -> int:
    """Run the sweep; return 0 when every family reaches the target success rate."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--families', default=','.join(FAMILIES))
    parser.add_argument('--seeds', type=int, default=20)
    parser.add_argument('--first-seed', type=int, default=1)
    layout = parser.add_mutually_exclusive_group()
    layout.add_argument('--processes', action='store_const', const='processes', dest='mode')
    layout.add_argument('--composed', action='store_const', const='composed', dest='mode')
    parser.add_argument('--out', type=Path, default=None, help='output folder (default: temp)')
    parser.add_argument('--wall-timeout', type=float, default=1800.0, help='per run, s')
    parser.add_argument('--time-limit', type=float, default=None, help='simulated s per run')
    parser.add_argument('--domain-id', type=int, default=int(os.environ.get('ROS_DOMAIN_ID',
                                                                            '0') or 0))
    parser.add_argument('--jobs', type=int, default=1,
                        help='missions run at once, each on its own ROS domain (--domain-id, '
                        '--domain-id + 1, ...); 4 on a 2-core host is the load test')
    parser.add_argument('--force-bound', type=float, default=100.0,
                        help='internal force bound, N (see docs/team.md)')
    parser.add_argument('--target', type=float, default=0.95)
    parser.add_argument('--dry-run', action='store_true', help='draw and validate layouts only')
    parser.add_argument('--record', choices=('none', 'failures', 'all'), default='none',
                        help='keep an MCAP recording (F_sN.mcap) of the failed runs, or all')
    parser.add_argument('--sim-param', action='append', default=None, metavar='NAME:=VALUE',
                        help='simulator parameter passed to mission (repeatable; default: the '
                        "end-to-end tests' " + ' '.join(E2E_SIM_PARAMS) + ')')
    opts = parser.parse_args(argv)
    if opts.jobs < 1 or opts.domain_id + opts.jobs - 1 > 232:
        parser.error(f'--jobs {opts.jobs}: needs 1 or more ROS domains from --domain-id '
                     f'{opts.domain_id} up to 232')
    sim_params = tuple(opts.sim_param) if opts.sim_param is not None else E2E_SIM_PARAMS
    mode = opts.mode or 'composed'
    families = [f.strip() for f in opts.families.split(',') if f.strip()]
    unknown = [f for f in families if not config_path('scenarios', f'{f}.yaml').is_file()]
    if unknown or not families:
        known = sorted(p.stem for p in config_path('scenarios').glob('*.yaml'))
        print(f'error: --families: no scenario named {", ".join(unknown) or "(none given)"} '
              f'(config/scenarios/ has {", ".join(known)})', file=sys.stderr)
        return 2
    out = opts.out or Path(tempfile.mkdtemp(prefix='bench_missions_'))
    out.mkdir(parents=True, exist_ok=True)
    mission = shutil.which('mission') or str(Path(sys.prefix) / 'bin' / 'mission')
    if not opts.dry_run and not Path(mission).exists():
        print(f'error: no mission executable ({mission})', file=sys.stderr)
        return 2
    rows: List[Dict[str, Any]] = []
    seeds = range(opts.first_seed, opts.first_seed + opts.seeds)
    runs = []
    for family in families:
        for seed in seeds:
            try:
                scenario = make_variant(family, seed, out)
            except (ScenarioError, OSError) as error:
                rows.append({'family': family, 'seed': seed, 'class': 'bad_layout',
                             'sim_time_s': None, 'wall_s': 0.0, 'reason': str(error)})
                continue
            if opts.dry_run:
                rows.append({'family': family, 'seed': seed, 'class': 'layout_ok',
                             'sim_time_s': None, 'wall_s': 0.0, 'reason': 'layout only'})
                continue
            runs.append((family, seed, scenario))
    # one ROS domain per concurrent run, so that runs at once never hear each other
    free_domains: 'queue.Queue[int]' = queue.Queue()
    for slot in range(opts.jobs):
        free_domains.put(opts.domain_id + slot)
    lock = threading.Lock()

    def sweep_one(family: str, seed: int, scenario: Path) -> None:
        record = out / f'{scenario.stem}.mcap' if opts.record != 'none' else None
        domain = free_domains.get()
        try:
            report, code, wall = run_one(mission, scenario, seed, out, mode, opts.wall_timeout,
                                         domain, opts.time_limit, sim_params, record)
        finally:
            free_domains.put(domain)
        label = classify(report, code, opts.force_bound)
        if record is not None and label == 'success' and opts.record == 'failures':
            record.unlink(missing_ok=True)
        detail = failure_detail(report, opts.force_bound)
        row = {'family': family, 'seed': seed, 'class': label, 'wall_s': round(wall, 1),
               'sim_time_s': report.get('sim_time_s') if report else None,
               'max_internal_force_n': peak_force(report),
               'role_switches': role_switches(report),
               'lockstep_timeouts': lockstep_timeouts(report),
               'reason': report.get('reason') if report else None,
               'detail': detail}
        with lock:
            rows.append(row)
            print(f'{family:28s} seed {seed:3d}: {label:24s} {wall:7.1f} s wall'
                  + (f'  ({row["reason"]}{"; " if detail else ""}{detail})'
                     if label != 'success' else ''), flush=True)
            # after every run, so that an interrupted sweep keeps what it measured
            write_summary(out / 'summary.json', mode, sim_params, rows, complete=False)

    with ThreadPoolExecutor(max_workers=opts.jobs) as pool:
        for future in [pool.submit(sweep_one, *run) for run in runs]:
            future.result()
    rows.sort(key=lambda r: (families.index(r['family']), r['seed']))
    summary = write_summary(out / 'summary.json', mode, sim_params, rows, complete=True)
    if opts.dry_run:
        # nothing ran: layouts drawn and valid, or not (not successes)
        for family, fam in summary.items():
            bad = fam['failures'].get('bad_layout', [])
            print(f'{family:28s} {fam["runs"] - len(bad):3d}/{fam["runs"]:<3d} layouts valid'
                  + (f', bad: seeds {bad}' if bad else ''))
        print(f'\nlayouts and summary: {out}')
        return 1 if any(r['class'] == 'bad_layout' for r in rows) else 0
    print(f'\n{"family":28s} {"success":>9s} {"median t_s":>10s} {"peak force N":>13s} '
          f'{"switches":>9s}  failures')
    ok = True
    for family, fam in summary.items():
        t, f = fam['mission_time_s'], fam['max_internal_force_n']
        force = f'{f["min"]:.0f}-{f["max"]:.0f}' if f else '-'
        sw = fam['role_switches']
        switched = f'{sw["median"]:g}/{sw["max"]}' if sw else '-'
        print(f'{family:28s} {fam["success"]:3d}/{fam["runs"]:<3d}  '
              f'{(t["median"] if t else float("nan")):10.1f} {force:>13s} {switched:>9s}  '
              + ', '.join(f'{k}: seeds {v}' for k, v in sorted(fam['failures'].items()))
              + (f'{"; " if fam["failures"] else ""}clean without a role switch: seeds '
                 f'{fam["no_switch"]}' if fam.get('no_switch') else '')
              + (f'; {fam["lockstep_timeouts"]} lockstep rounds timed out'
                 if fam['lockstep_timeouts'] else ''))
        ok = ok and fam['success_rate'] >= opts.target
    print(f'\nsummary: {out / "summary.json"}')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
